"""Rendering of the formation envs, drawn with Pillow (imported lazily).

A frame is rasterised directly (a few milliseconds for three vessels): the view
follows the formation, with the base path dotted, each vessel's offset path dashed in its
colour, its trail, its hull pointing along its heading, a cross at its structure point, a
100 m grid, a scale bar and a one-line status. ``rgb_array`` returns uint8 H x W x 3 and works
headless. ``human`` shows the same frame in a matplotlib window when matplotlib has an
interactive backend and a display; without one it draws nothing (headless-safe).
"""

from __future__ import annotations

import math

import numpy as np

from usv_envs.model.paths import X0, Y0

COLORS = ((31, 119, 180), (214, 39, 40), (44, 160, 44), (255, 127, 14), (148, 103, 189))
COLORS += ((140, 86, 75),)
VIEW_MARGIN = 150.0  # [m] around the formation
HULL_SCREEN_FRACTION = 0.035  # hull drawn this fraction of the view wide, for visibility
HULL = np.array([[1.0, 0.0], [-0.6, 0.45], [-0.4, 0.0], [-0.6, -0.45]])  # unit arrowhead
GRID = 100.0  # [m]
BACKGROUND, GRID_COLOR, PATH_COLOR, TEXT_COLOR = (
    (255, 255, 255),
    (232, 232, 232),
    (160,) * 3,
    (0,) * 3,
)


class FormationRenderer:
    """Draws one env's state into a square RGB frame of ``size_px`` pixels."""

    def __init__(self, mode: str, size_px: int = 600) -> None:
        self.mode = mode
        self.size = size_px
        self._path_key: tuple | None = None
        self._path_lines: list[np.ndarray] = []
        self._window = self._open_window() if mode == "human" else None

    # ------------------------------------------------------------------ geometry
    def _paths(self, env) -> list[np.ndarray]:
        """The base path and each vessel's offset path as (K, 2) points [m], cached per path."""
        sim = env.sim
        path = sim.paths[0]
        key = (id(path), path.n_segments, float(path.segments[0, X0]), float(path.segments[0, Y0]))
        if key != self._path_key:
            s = np.linspace(0.0, path.length, 2500)
            base = path.evaluate(s)
            lines = [np.stack([base["x"], base["y"]], -1)]
            for offset in sim.state.offsets[0]:
                ev = path.evaluate(s, offset, env.cfg.frame)
                lines.append(np.stack([ev["x"], ev["y"]], -1))
            self._path_lines, self._path_key = lines, key
        return self._path_lines

    # ------------------------------------------------------------------ drawing
    def draw(self, env) -> np.ndarray | None:
        from PIL import Image, ImageDraw

        sim, st = env.sim, env.sim.state
        pos, psi = st.eta[0, :, :2], st.eta[0, :, 2]
        centre = np.nan_to_num(pos.mean(axis=0))
        half = max(VIEW_MARGIN, float(np.nan_to_num(np.ptp(pos, axis=0).max())) / 2 + VIEW_MARGIN)
        scale = self.size / (2.0 * half)  # [px/m]
        origin = centre - half

        def pixels(points: np.ndarray) -> list[float]:
            """Flat [x0, y0, x1, y1, ...] pixel coordinates (Pillow's fastest input)."""
            p = (np.nan_to_num(np.asarray(points, dtype=np.float64)) - origin) * scale
            p[:, 1] = self.size - p[:, 1]  # y up
            return p.clip(-1e4, 1e4).ravel().tolist()

        image = Image.new("RGB", (self.size, self.size), BACKGROUND)
        draw = ImageDraw.Draw(image)
        self._grid(draw, origin, half, scale)
        base, *offset_lines = self._paths(env)
        draw.point(pixels(base[::4]), fill=PATH_COLOR)
        trail = np.array(env._trail) if env._trail else pos[None]
        hull = HULL * HULL_SCREEN_FRACTION * 2.0 * half
        for i in range(sim.n_vessels):
            color = COLORS[i % len(COLORS)]
            faint = tuple(int(255 - 0.45 * (255 - c)) for c in color)
            draw.point(pixels(offset_lines[i][::3]), fill=faint)
            if len(trail) > 1:
                draw.line(pixels(trail[:, i]), fill=color, width=2)
            c, s = math.cos(psi[i]), math.sin(psi[i])
            draw.polygon(pixels(hull @ np.array([[c, s], [-s, c]]) + pos[i]), fill=color)
            target = pos[i] - np.array([sim.ctrl("form_x")[0, i], sim.ctrl("form_y")[0, i]])
            (x, y), r = pixels(target[None]), 5
            draw.line([(x - r, y), (x + r, y)], fill=color, width=2)
            draw.line([(x, y - r), (x, y + r)], fill=color, width=2)
        self._legend(draw, env, scale)
        frame = np.asarray(image)
        if self._window is not None:
            self._show(frame)
        return frame if self.mode == "rgb_array" else None

    def _grid(self, draw, origin: np.ndarray, half: float, scale: float) -> None:
        for axis in (0, 1):
            first = math.ceil(origin[axis] / GRID) * GRID
            for value in np.arange(first, origin[axis] + 2 * half, GRID):
                at = (value - origin[axis]) * scale
                if axis == 0:
                    draw.line([(at, 0), (at, self.size)], fill=GRID_COLOR)
                else:
                    draw.line([(0, self.size - at), (self.size, self.size - at)], fill=GRID_COLOR)

    def _legend(self, draw, env, scale: float) -> None:
        sim, st = env.sim, env.sim.state
        y_e = np.abs(sim.ctrl("y_e")[0])
        status = (
            f"t {st.time[0]:6.1f} s   max |y_e| {np.nanmax(y_e):6.2f} m   "
            f"mean formation err {np.nanmean(sim.formation_error[0]):6.2f} m   "
            f"{env.cfg.action_mode}"
        )
        draw.text((8, 6), status, fill=TEXT_COLOR)
        bar = GRID * scale
        y = self.size - 14
        draw.line([(10, y), (10 + bar, y)], fill=TEXT_COLOR, width=2)
        draw.text(
            (14 + bar, y - 6), f"{GRID:.0f} m  (grid {GRID:.0f} m, north up)", fill=TEXT_COLOR
        )

    # ------------------------------------------------------------------ window
    def _open_window(self):
        try:
            import matplotlib

            backend = matplotlib.get_backend().lower()
            if backend in ("agg", "pdf", "ps", "svg", "cairo", "template") or "inline" in backend:
                return None
            import matplotlib.pyplot as plt

            fig = plt.figure(figsize=(self.size / 100, self.size / 100), dpi=100)
            ax = fig.add_axes((0, 0, 1, 1))
            ax.set_axis_off()
            image = ax.imshow(np.zeros((self.size, self.size, 3), np.uint8))
            plt.ion()
            fig.show()
            return fig, image
        except Exception:  # no display: draw nothing on screen
            return None

    def _show(self, frame: np.ndarray) -> None:
        fig, image = self._window
        image.set_data(frame)
        fig.canvas.draw_idle()
        fig.canvas.flush_events()

    def close(self) -> None:
        if self._window is not None:
            import matplotlib.pyplot as plt

            plt.close(self._window[0])
            self._window = None
