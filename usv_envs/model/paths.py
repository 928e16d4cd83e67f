"""Arc-length parametrised piecewise paths of lines and circular arcs (docs/model.md#path-errors).

A path is a table of segments, one row each: ``[s0, length, x0, y0, chi0, kappa]`` (start arc
length [m], length [m], start point [m], start tangent heading [rad], signed curvature [1/m],
0 for a line). Positions are continuous within a segment; a jump of heading between segments is
a kink. Before its start and after its end the path continues along its first and last
segment, so a path parameter that runs past the end stays well defined.

Vessel i follows its own copy of the path shifted by a formation offset L_i
(docs/model.md#formation-and-coordination):
``earth`` frame: p(s) + L_i; ``path`` frame: p(s) + R(chi(s)) L_i with L_i = (along, left).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from usv_envs.jit.boundary import inlined, kernel

S0, LENGTH, X0, Y0, CHI0, KAPPA = range(6)
SEGMENT_FIELDS = 6
# The compiled functions read a segment *table*: the six fields, then cos(chi0) and
# sin(chi0). On a line these are the whole tangent, so evaluating a line costs no
# trigonometry (the kernel evaluates a path point five times per vessel and physics step).
COS0, SIN0 = 6, 7
TABLE_FIELDS = 8


def segment_table(segments: np.ndarray) -> np.ndarray:
    """(n, TABLE_FIELDS) table of (n, SEGMENT_FIELDS) segments: adds cos and sin of chi0.

    ``math.cos``/``math.sin`` give the same numbers the compiled code's own calls would.
    """
    seg = np.asarray(segments, dtype=np.float64)
    table = np.zeros((seg.shape[0], TABLE_FIELDS))
    table[:, :SEGMENT_FIELDS] = seg
    for j in range(seg.shape[0]):
        table[j, COS0] = math.cos(seg[j, CHI0])
        table[j, SIN0] = math.sin(seg[j, CHI0])
    return table


@inlined
def wrap(a: float) -> float:
    """Wrap an angle to [-pi, pi)."""
    if -math.pi <= a < math.pi:  # the common case: no fmod (it is slow and rounds)
        return a
    return (a + math.pi) % (2.0 * math.pi) - math.pi


@inlined
def _norm(a: float, b: float) -> float:
    """sqrt(a^2 + b^2) for the O(1) components of dp/ds: libm's hypot guards against
    overflow that cannot happen here and costs about ten times as much."""
    return math.sqrt(a * a + b * b)


@inlined
def segment_index(seg: np.ndarray, nseg: int, s: float) -> int:
    """Index of the segment that holds arc length s [m] (first/last beyond the ends)."""
    j = 0
    for k in range(1, nseg):
        if s >= seg[k, S0]:
            j = k
        else:
            break
    return j


@inlined
def curvature_at(seg: np.ndarray, nseg: int, s: float) -> float:
    """Signed base-path curvature at s [1/m] (path_point's last entry, without the point)."""
    kappa = seg[segment_index(seg, nseg, s), KAPPA]
    return kappa if kappa != 0.0 else 0.0  # +0.0 on lines, as path_point gives


@inlined
def offset_speed_factor(
    seg: np.ndarray, nseg: int, s: float, ox: float, oy: float, frame: int
) -> float:
    """|dp_i/ds| of the offset path at s (offset_path_point's last entry, without the point:
    no trigonometry). 1 for earth-frame offsets."""
    if frame == 0:
        return 1.0
    kappa = curvature_at(seg, nseg, s)
    return _norm(1.0 - oy * kappa, ox * kappa)


@inlined
def base_point(
    seg: np.ndarray, nseg: int, s: float
) -> tuple[float, float, float, float, float, float]:
    """(x, y [m], chi [rad], kappa [1/m], cos chi, sin chi) of the base path at s [m]."""
    j = segment_index(seg, nseg, s)
    ds = s - seg[j, S0]
    chi0 = seg[j, CHI0]
    kappa = seg[j, KAPPA]
    c0 = seg[j, COS0]
    s0 = seg[j, SIN0]
    if kappa == 0.0:
        return seg[j, X0] + ds * c0, seg[j, Y0] + ds * s0, chi0, 0.0, c0, s0
    chi = chi0 + kappa * ds
    c = math.cos(chi)
    sn = math.sin(chi)
    return seg[j, X0] + (sn - s0) / kappa, seg[j, Y0] - (c - c0) / kappa, chi, kappa, c, sn


@kernel
def path_point(seg: np.ndarray, nseg: int, s: float) -> tuple[float, float, float, float]:
    """Position [m], tangent heading [rad] and signed curvature [1/m] at arc length s [m].

    ``seg`` is a segment table (:func:`segment_table`).
    """
    x, y, chi, kappa, _, _ = base_point(seg, nseg, s)
    return x, y, chi, kappa


@inlined
def _offset_tangent(
    x: float, y: float, kappa: float, c: float, sn: float, ox: float, oy: float, frame: int
) -> tuple[float, float, float, float, float, float, float]:
    """The offset point and unit tangent of a base-path point (x, y, kappa, cos/sin chi):
    (px, py, cos chi_i, sin chi_i, |dp_i/ds|, along, lateral), where (along, lateral) is
    dp_i/ds in the base path's tangent frame."""
    if frame == 0:
        return x + ox, y + oy, c, sn, 1.0, 1.0, 0.0
    along = 1.0 - oy * kappa  # tangent component of dp_i/ds
    lateral = ox * kappa  # normal component of dp_i/ds
    sf = _norm(along, lateral)
    ca, sa = (along / sf, lateral / sf) if sf > 0.0 else (1.0, 0.0)  # atan2(0, 0) = 0
    px = x + ox * c - oy * sn
    py = y + ox * sn + oy * c
    return px, py, c * ca - sn * sa, sn * ca + c * sa, sf, along, lateral


@inlined
def offset_path_frame(
    seg: np.ndarray, nseg: int, s: float, ox: float, oy: float, frame: int
) -> tuple[float, float, float, float, float, float, float]:
    """Point, tangent angle and unit tangent of a vessel's offset path at parameter s.

    Returns (x, y [m], chi [rad], dchi/ds [1/m], |dp/ds| [-], cos chi, sin chi). ``frame``
    0: earth-fixed offset (ox, oy) [m]; 1: path-fixed offset (along, left) [m]. On a
    constant-curvature piece dchi/ds of the offset path equals the base curvature in both
    frames. cos/sin chi are those of :func:`offset_path_tangent` (equal to cos/sin of the
    angle up to rounding; exactly so for earth-frame offsets).
    """
    x, y, chi, kappa, c, sn = base_point(seg, nseg, s)
    px, py, ct, st, sf, along, lateral = _offset_tangent(x, y, kappa, c, sn, ox, oy, frame)
    if frame != 0:
        chi = chi + math.atan2(lateral, along)
    return px, py, chi, kappa, sf, ct, st


@inlined
def offset_path_point(
    seg: np.ndarray, nseg: int, s: float, ox: float, oy: float, frame: int
) -> tuple[float, float, float, float, float]:
    """Point of a vessel's offset path at parameter s: the first five entries of
    :func:`offset_path_frame`, (x, y [m], chi [rad], dchi/ds [1/m], |dp/ds| [-])."""
    x, y, chi, kappa, sf, _, _ = offset_path_frame(seg, nseg, s, ox, oy, frame)
    return x, y, chi, kappa, sf


@inlined
def offset_path_tangent(
    seg: np.ndarray, nseg: int, s: float, ox: float, oy: float, frame: int
) -> tuple[float, float, float, float, float]:
    """(x, y [m], cos chi, sin chi, abs(dp/ds)) of the offset path at s: the point and unit
    tangent of :func:`offset_path_frame` without the tangent angle, so no atan2. The RK4
    stages need only these.
    """
    x, y, _, kappa, c, sn = base_point(seg, nseg, s)
    px, py, ct, st, sf, _, _ = _offset_tangent(x, y, kappa, c, sn, ox, oy, frame)
    return px, py, ct, st, sf


@inlined
def offset_point(
    x: float, y: float, c: float, sn: float, ox: float, oy: float, frame: int
) -> tuple[float, float]:
    """A base-path point (x, y [m], tangent cos/sin c, sn) shifted by the offset (ox, oy) [m]."""
    if frame == 0:
        return x + ox, y + oy
    return x + ox * c - oy * sn, y + ox * sn + oy * c


@kernel
def _evaluate(seg, nseg, s, ox, oy, frame, out):  # pragma: no cover - compiled
    for k in range(s.shape[0]):
        x, y, chi, kappa, sf = offset_path_point(seg, nseg, s[k], ox, oy, frame)
        out[k, 0] = x
        out[k, 1] = y
        out[k, 2] = chi
        out[k, 3] = kappa
        out[k, 4] = sf


@kernel
def _project(seg, nseg, grid, px, py, ox, oy, frame, lo, hi):  # pragma: no cover - compiled
    """Path.project: the grid point nearest to (px, py), then four along-track Newton steps
    clipped to [lo, hi] (one call: the numpy version cost about 45 us per projection)."""
    best, best_d2 = 0, np.inf
    for k in range(grid.shape[0]):
        x, y, _, _, _ = offset_path_point(seg, nseg, grid[k], ox, oy, frame)
        d2 = (x - px) ** 2 + (y - py) ** 2
        if d2 != d2:  # np.argmin's choice: the first NaN, else the first minimum
            best = k
            break
        if d2 < best_d2:
            best, best_d2 = k, d2
    s = grid[best]
    for _ in range(4):
        x, y, chi, _, sf = offset_path_point(seg, nseg, s, ox, oy, frame)
        along = math.cos(chi) * (px - x) + math.sin(chi) * (py - y)
        s = min(max(s + along / max(sf, 1e-6), lo), hi)
    return s


class Path:
    """A piecewise line/arc path with arc-length parameter s [m].

    Args:
        segments: array (n_segments, 6) of ``[s0, length, x0, y0, chi0, kappa]`` rows, as
            built by :meth:`from_pieces`.
        name: label used in configs and figures.
    """

    def __init__(self, segments: np.ndarray, name: str = "custom") -> None:
        seg = np.ascontiguousarray(segments, dtype=np.float64)
        if seg.ndim != 2 or seg.shape[1] != SEGMENT_FIELDS or seg.shape[0] < 1:
            raise ValueError(
                f"segments must have shape (n >= 1, {SEGMENT_FIELDS}), got {seg.shape}"
            )
        if not np.all(np.isfinite(seg)):
            raise ValueError("segments must be finite")
        if np.any(seg[:, LENGTH] <= 0):
            raise ValueError("every segment must have positive length")
        seg.setflags(write=False)
        self.segments = seg
        # What the compiled functions read. They get the writable array: a read-only one is
        # another array type to numba, and every path law would compile a second time.
        self._table = segment_table(seg)
        self.table = self._table.view()
        self.table.setflags(write=False)
        self.name = name

    @classmethod
    def from_pieces(
        cls,
        start: Sequence[float],
        heading: float,
        pieces: Sequence[tuple[float, float] | tuple[float, float, float]],
        name: str = "custom",
    ) -> Path:
        """Chain pieces ``(length [m], curvature [1/m])`` from ``start`` with ``heading`` [rad].

        A third element in a piece is a heading jump [rad] applied before it (a kink).
        """
        rows = []
        x, y = float(start[0]), float(start[1])
        chi = float(heading)
        s0 = 0.0
        for piece in pieces:
            length, kappa = float(piece[0]), float(piece[1])
            if len(piece) > 2:
                chi += float(piece[2])
            rows.append([s0, length, x, y, chi, kappa])
            x, y, chi, _ = path_point(segment_table(np.array(rows[-1:])), 1, s0 + length)
            s0 += length
        return cls(np.array(rows), name=name)

    @property
    def length(self) -> float:
        """Nominal length [m]; the path continues along its last segment beyond it."""
        return float(self.segments[-1, S0] + self.segments[-1, LENGTH])

    @property
    def n_segments(self) -> int:
        return self.segments.shape[0]

    def evaluate(
        self,
        s: np.ndarray | float,
        offset: Sequence[float] = (0.0, 0.0),
        frame: str = "earth",
    ) -> dict[str, np.ndarray]:
        """Evaluate the (offset) path at arc lengths s [m].

        Returns a dict of arrays shaped like s: ``x``, ``y`` [m], ``chi`` [rad] (tangent
        heading), ``kappa`` [1/m] (signed base curvature), ``speed_factor`` (|dp/ds|).
        """
        s_arr = np.atleast_1d(np.asarray(s, dtype=np.float64))
        flat = np.ascontiguousarray(s_arr.reshape(-1))
        out = np.empty((flat.shape[0], 5))
        frame_code = _frame_code(frame)
        _evaluate(
            self._table,
            self.n_segments,
            flat,
            float(offset[0]),
            float(offset[1]),
            frame_code,
            out,
        )
        shape = np.shape(s)
        keys = ("x", "y", "chi", "kappa", "speed_factor")
        return {k: out[:, i].reshape(shape) for i, k in enumerate(keys)}

    def kinks(self) -> list[tuple[float, float]]:
        """(s [m], heading jump [rad]) at every non-smooth segment boundary."""
        found = []
        for j in range(1, self.n_segments):
            prev = self.segments[j - 1]
            chi_end = prev[CHI0] + prev[KAPPA] * prev[LENGTH]
            jump = float(wrap(self.segments[j, CHI0] - chi_end))
            if abs(jump) > 1e-9:
                found.append((float(self.segments[j, S0]), jump))
        return found

    def project(
        self,
        point: Sequence[float],
        offset: Sequence[float] = (0.0, 0.0),
        frame: str = "earth",
        s_range: tuple[float, float] | None = None,
        resolution: float = 1.0,
    ) -> float:
        """Arc length s [m] of the point of the offset path nearest to ``point``.

        A grid search over ``s_range`` (default: the nominal length) at ``resolution`` [m],
        refined with along-track Newton steps.
        """
        lo, hi = (0.0, self.length) if s_range is None else s_range
        grid = np.arange(lo, hi + resolution, resolution)
        px, py = float(point[0]), float(point[1])
        ox, oy = float(offset[0]), float(offset[1])
        frame_code = _frame_code(frame)
        return _project(
            self._table, self.n_segments, grid, px, py, ox, oy, frame_code, float(lo), float(hi)
        )

    def __repr__(self) -> str:
        return f"Path(name={self.name!r}, segments={self.n_segments}, length={self.length:.1f} m)"

    def __eq__(self, other: object) -> bool:
        return isinstance(other, Path) and np.array_equal(self.segments, other.segments)

    def __hash__(self) -> int:
        return hash(self.segments.tobytes())

    def __reduce__(self):
        return (Path, (np.array(self.segments), self.name))


def _frame_code(frame: str) -> int:
    if frame not in ("earth", "path"):
        raise ValueError(f"offset frame {frame!r} is not one of ['earth', 'path']")
    return 0 if frame == "earth" else 1


@kernel
def curvature_preview(seg, nseg, theta, lookahead, out):  # pragma: no cover - compiled
    """Base-path curvature [1/m] at theta + each look-ahead distance [m].

    seg (B, S, TABLE_FIELDS), nseg (B,), theta (B, N), lookahead (L,) -> out (B, N, L).
    """
    for b in range(theta.shape[0]):
        for i in range(theta.shape[1]):
            for k in range(lookahead.shape[0]):
                out[b, i, k] = curvature_at(seg[b], nseg[b], theta[b, i] + lookahead[k])


@kernel
def speed_factor_preview(
    seg, nseg, theta, offsets, frame, lookahead, out
):  # pragma: no cover - compiled
    """|dp_i/ds| - 1 of each vessel's offset path at theta + each look-ahead distance [m].

    seg (B, S, TABLE_FIELDS), nseg (B,), theta (B, N), offsets (B, N, 2) -> out (B, N, L).
    Positive on the outside of a turn: the vessel must run that much faster than its
    structure point.
    """
    for b in range(theta.shape[0]):
        for i in range(theta.shape[1]):
            ox, oy = offsets[b, i, 0], offsets[b, i, 1]
            for k in range(lookahead.shape[0]):
                s = theta[b, i] + lookahead[k]
                out[b, i, k] = offset_speed_factor(seg[b], nseg[b], s, ox, oy, frame) - 1.0
