"""Rendering of the formation envs (matplotlib, imported lazily).

``rgb_array`` draws off-screen with the Agg canvas and returns uint8 H x W x 3, so it works
headless. ``human`` shows the same picture in a window when matplotlib has an interactive
backend and a display; without one it draws off-screen and shows nothing (headless-safe).
"""

from __future__ import annotations

from typing import Any

import numpy as np

COLORS = ("tab:blue", "tab:red", "tab:green", "tab:orange", "tab:purple", "tab:brown")
VIEW_MARGIN = 150.0  # [m] around the formation
HULL_SCREEN_FRACTION = 0.035  # hull drawn this fraction of the view wide, for visibility


class FormationRenderer:
    """Draws path, offset paths, trails, hulls with heading, structure points and a HUD."""

    def __init__(self, mode: str, size_px: int = 600, dpi: int = 100) -> None:
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure

        self.mode = mode
        self._window = None
        if mode == "human":
            self._window = self._open_window(size_px / dpi, dpi)
        if self._window is not None:
            self.fig = self._window
        else:
            self.fig = Figure(figsize=(size_px / dpi, size_px / dpi), dpi=dpi)
            FigureCanvasAgg(self.fig)
        self.ax = self.fig.add_axes((0.08, 0.07, 0.9, 0.88))
        self._path_key: Any = None
        self._path_lines: list[np.ndarray] = []

    @staticmethod
    def _open_window(size_in: float, dpi: int):
        import matplotlib

        backend = matplotlib.get_backend().lower()
        if backend in ("agg", "pdf", "ps", "svg", "cairo", "template") or "inline" in backend:
            return None
        try:
            import matplotlib.pyplot as plt

            fig = plt.figure(figsize=(size_in, size_in), dpi=dpi)
            plt.ion()
            fig.show()
            return fig
        except Exception:  # no display: fall back to off-screen drawing
            return None

    def _paths(self, env) -> list[np.ndarray]:
        sim = env.sim
        path = sim.paths[0]
        key = (id(path), path.n_segments, float(path.segments[0, 2]), float(path.segments[0, 3]))
        if key != self._path_key:
            frame = env.cfg.frame
            s = np.linspace(0.0, path.length, 2500)
            lines = []
            for offset in sim.state.offsets[0]:
                ev = path.evaluate(s, offset, frame)
                lines.append(np.stack([ev["x"], ev["y"]], -1))
            base = path.evaluate(s)
            self._path_lines = [np.stack([base["x"], base["y"]], -1), *lines]
            self._path_key = key
        return self._path_lines

    def draw(self, env) -> np.ndarray | None:
        sim = env.sim
        st = sim.state
        ax = self.ax
        ax.clear()
        base, *offset_lines = self._paths(env)
        ax.plot(base[:, 0], base[:, 1], color="0.75", lw=1.0, ls=":")
        pos = st.eta[0, :, :2]
        psi = st.eta[0, :, 2]
        centre = np.nan_to_num(pos.mean(axis=0))
        half = max(VIEW_MARGIN, float(np.nan_to_num(np.ptp(pos, axis=0).max())) / 2 + VIEW_MARGIN)
        hull = HULL_SCREEN_FRACTION * 2 * half
        trail = np.array(env._trail) if env._trail else pos[None]
        for i in range(sim.n_vessels):
            color = COLORS[i % len(COLORS)]
            line = offset_lines[i]
            ax.plot(line[:, 0], line[:, 1], color=color, lw=0.8, ls="--", alpha=0.5)
            ax.plot(trail[:, i, 0], trail[:, i, 1], color=color, lw=1.2)
            c, s = np.cos(psi[i]), np.sin(psi[i])
            shape = np.array([[1.0, 0.0], [-0.6, 0.45], [-0.4, 0.0], [-0.6, -0.45]]) * hull
            pts = shape @ np.array([[c, s], [-s, c]]) + pos[i]
            ax.fill(pts[:, 0], pts[:, 1], color=color, alpha=0.9, zorder=3)
            target = pos[i] - np.array([sim.ctrl("form_x")[0, i], sim.ctrl("form_y")[0, i]])
            ax.plot(*target, marker="+", color=color, ms=9, mew=1.5, zorder=4)
        ax.set_xlim(centre[0] - half, centre[0] + half)
        ax.set_ylim(centre[1] - half, centre[1] + half)
        ax.set_aspect("equal", adjustable="box")
        ax.set_xlabel("x (east) [m]", fontsize=8)
        ax.set_ylabel("y (north) [m]", fontsize=8)
        ax.tick_params(labelsize=7)
        y_e = np.abs(sim.ctrl("y_e")[0])
        form = sim.formation_error[0]
        hud = (
            f"t {st.time[0]:6.1f} s | max |y_e| {np.nanmax(y_e):6.2f} m | "
            f"mean formation err {np.nanmean(form):6.2f} m | {env.cfg.action_mode}"
        )
        ax.set_title(hud, fontsize=8, family="monospace")
        ax.grid(alpha=0.25)
        canvas = self.fig.canvas
        canvas.draw()
        if self._window is not None:
            canvas.flush_events()
        if self.mode == "rgb_array":
            return np.asarray(canvas.buffer_rgba())[..., :3].copy()
        return None

    def close(self) -> None:
        if self._window is not None:
            import matplotlib.pyplot as plt

            plt.close(self._window)
            self._window = None
