"""FormationSim: a batch of formation simulations (configuration, state and kernel calls).

This is the one simulation object behind every env and the paper reproduction. It owns no
RNG: callers pass their ``np.random.Generator`` (one per sub-env) to :meth:`reset` and
:meth:`step`.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np

from usv_envs.core.advance import advance, initialise
from usv_envs.core.closed_loop import set_weather
from usv_envs.core.state import (
    CONDITION_NAMES,
    RECORD_FIELDS,
    SeaKernelParams,
    SimState,
    noise_width,
    pack_params,
    work_arrays,
)
from usv_envs.jit.boundary import GeneratorTable
from usv_envs.model.conditions import default_conditions
from usv_envs.model.control import CTRL_FIELDS, C
from usv_envs.model.params import ControllerParams, VesselParams, controller_params, model_pair
from usv_envs.model.path_library import paper_path
from usv_envs.model.paths import Path
from usv_envs.model.sea import (
    SeaParams,
    initial_sea_state,
    refill_noise,
    refill_noise_parallel,
    sea_params,
)
from usv_envs.model.sea_states import MAX_SEA_STATE, sea_state_table
from usv_envs.model.weather import WeatherKernelParams, initial_weather, weather_params
from usv_envs.model.wind import WindParams

PAPER_OFFSETS = ((0.0, 0.0), (0.0, 100.0), (0.0, -100.0))  # L1, L2, L3 of eq. (29) [m]
# Sea noise is drawn per env in chunks of about this many bytes: one generator call then
# serves several env steps (a call costs microseconds, which dominated the batched step).
NOISE_CHUNK_BYTES = 16384


def _use_threads(n: int) -> None:
    """Run the next threaded kernel on n numba threads (numba's setting is per thread)."""
    import numba

    numba.set_num_threads(n)


def default_offsets(n_vessels: int, spacing: float = 100.0) -> tuple[tuple[float, float], ...]:
    """Line-abreast formation: the leader at 0, followers alternating left/right by ``spacing``.

    For n = 3 this is the paper's (0, 0), (0, 100), (0, -100) [m].
    """
    if n_vessels < 1:
        raise ValueError(f"n_vessels must be >= 1, got {n_vessels}")
    offsets = [(0.0, 0.0)]
    for k in range(1, n_vessels):
        rank = (k + 1) // 2
        side = 1.0 if k % 2 == 1 else -1.0
        offsets.append((0.0, side * rank * spacing))
    return tuple(offsets)


class SimCheckpoint(NamedTuple):
    """A :class:`FormationSim`'s mutable state at :meth:`FormationSim.checkpoint`."""

    buf: np.ndarray
    n_segments: np.ndarray
    paths: list
    noise_pos: np.ndarray
    noise_end: np.ndarray
    refill: list  # [noise buffer, [(generator, its state)]] before the first refill, or []


@dataclass(frozen=True)
class SimConfig:
    """Everything that defines the simulated system (SI units).

    Attributes:
        n_vessels: vessels per env; vessel 0 is the formation leader.
        dt: physics step [s]; the reference controller is sampled every step
            (docs/model.md#sampled-control).
        path: the base path the virtual structure follows.
        offsets: formation offsets L_i [m], one (x, y) (earth) or (along, left) (path) each.
        plant: true vessel parameters.
        model: the controller's and observer's nominal model.
        gains: reference controller gains and options (incl. offset frame and limits).
        sea: disturbance parameters (their half step must be dt / 2): the named sea, which
            acts where an env's ``sea_state`` condition is -1.
        sea_states: the wave filters of the WMO codes 0 .. 6 (model/sea_states.py), for the
            envs whose ``sea_state`` condition is a code (same half step).
        weather: the current's variation and the wind's gusts (model/weather.py, same dt).
        wind: the air and the hull's windage (model/wind.py).
    """

    n_vessels: int = 3
    dt: float = 0.05
    path: Path = field(default_factory=paper_path)
    offsets: tuple[tuple[float, float], ...] = PAPER_OFFSETS
    plant: VesselParams = field(default_factory=lambda: model_pair("controller")[0])
    model: VesselParams = field(default_factory=lambda: model_pair("controller")[1])
    gains: ControllerParams = field(default_factory=controller_params)
    sea: SeaParams = field(default_factory=lambda: sea_params(0.05))
    sea_states: tuple[SeaParams, ...] = field(default_factory=lambda: sea_state_table(0.05))
    weather: WeatherKernelParams = field(default_factory=lambda: weather_params(0.05))
    wind: WindParams = field(default_factory=WindParams)

    def __post_init__(self) -> None:
        if self.n_vessels < 1:
            raise ValueError(f"n_vessels must be >= 1, got {self.n_vessels}")
        if not (self.dt > 0 and math.isfinite(self.dt)):
            raise ValueError(f"dt must be positive and finite, got {self.dt}")
        if len(self.offsets) != self.n_vessels:
            raise ValueError(f"need {self.n_vessels} formation offsets, got {len(self.offsets)}")
        if not np.all(np.isfinite(np.asarray(self.offsets, dtype=float))):
            raise ValueError("formation offsets must be finite")
        if len(self.sea_states) != MAX_SEA_STATE + 1:
            raise ValueError(f"need {MAX_SEA_STATE + 1} sea-state filters")
        for sea in (self.sea, *self.sea_states):
            if not math.isclose(sea.half_step, 0.5 * self.dt):
                raise ValueError("sea parameters were discretised for another dt")
        if not math.isclose(self.weather.step, self.dt):
            raise ValueError("weather parameters were discretised for another dt")

    def sea_kernel(self, sea: SeaParams | None = None) -> SeaKernelParams:
        """``sea`` (the named sea by default) in the form the kernel uses: forces on the
        hull of Table 1."""
        table1 = VesselParams()
        masses = np.array([table1.m11, table1.m22, table1.m33])
        s = self.sea if sea is None else sea
        return SeaKernelParams(
            enabled=s.enabled,
            phi=np.ascontiguousarray(s.phi),
            chol=np.ascontiguousarray(s.chol),
            sqrt_q=np.sqrt(np.asarray(s.q, dtype=np.float64)),
            force_gain=s.scale * masses * np.asarray(s.gain) * s.k_w,
            force_bias=s.scale * masses * np.asarray(s.bias),
        )


class FormationSim:
    """``n_envs`` independent formation simulations stepped together.

    Args:
        config: the simulated system.
        n_envs: batch size B.
        max_segments: capacity of the per-env path tables (random paths may differ per env).
        disturbance: replaces the sea of ``config`` (e.g. a constant force for observer tests).
        num_threads: numba threads over envs; 1 (default) keeps the kernel single-threaded,
            which is what a training process that also runs torch should use.

    Attributes:
        noise_buffers: (noise, noise_pos, noise_end) as they stand: env b has rows
            noise_pos[b] .. noise_end[b] - 1 of ``noise`` unread (a calm sea: a zero block
            that never runs short). :meth:`noise_for` refills them (and may replace the
            tuple).
    """

    def __init__(
        self,
        config: SimConfig,
        n_envs: int = 1,
        max_segments: int | None = None,
        disturbance: SeaKernelParams | None = None,
        num_threads: int = 1,
    ) -> None:
        self.config = config
        self.num_threads = int(num_threads)
        self.n_envs = int(n_envs)
        self.n_vessels = config.n_vessels
        cap = max(config.path.n_segments, max_segments or 0)
        self.state = SimState.empty(self.n_envs, self.n_vessels, cap)
        self._sea = config.sea_kernel() if disturbance is None else disturbance
        self._sea_rows = [config.sea, *config.sea_states]  # row 1 + c: the filter of code c
        table = [config.sea_kernel(sea) for sea in config.sea_states]
        self._params = pack_params(
            config.plant, config.model, config.gains, self._sea, table, config.weather,
            config.wind,
        )  # fmt: skip
        # Whether an env draws noise: its waves act (its sea_state condition's row; set at
        # reset) or the weather's processes run.
        self._weather = config.weather
        self._row_draws = np.array([self._sea.enabled] + [s.enabled for s in config.sea_states])
        self._row_draws |= self._weather.enabled
        self._draws = np.full(self.n_envs, self._row_draws[0])
        self._any_draws = bool(self._row_draws[0])
        width = noise_width(self._weather.enabled)
        self._active = np.ones(self.n_envs, dtype=np.bool_)
        self._work = work_arrays(self.n_envs)
        self._zero_offset = np.zeros((self.n_envs, self.n_vessels, 2))
        self._no_noise = np.zeros((self.n_envs, 1, self.n_vessels, width))
        self._no_noise_pos = np.zeros(self.n_envs, dtype=np.int64)
        self._no_noise_end = np.full(self.n_envs, np.iinfo(np.int64).max, dtype=np.int64)
        # Per-env noise stream: rows [pos, end) of the buffer are drawn and not yet used. The
        # stream is a fixed sequence of chunk-row draws from the env's generator, consumed
        # in order whatever the step sizes, and restarted at every reset.
        row_bytes = 8 * width * self.n_vessels
        self.noise_chunk = max(1, NOISE_CHUNK_BYTES // row_bytes)
        self._noise = np.zeros((self.n_envs, self.noise_chunk, self.n_vessels, width))
        self._noise_pos = np.zeros(self.n_envs, dtype=np.int64)
        self._noise_end = np.zeros(self.n_envs, dtype=np.int64)
        self._set_noise_buffers()
        self._generators = GeneratorTable(self.n_envs)  # address rows of the envs' rngs
        self._env0 = np.zeros(1, dtype=np.int64)
        self._default_conditions = default_conditions(self.n_vessels)
        self.paths: list[Path] = [config.path] * self.n_envs
        self._checkpoint: SimCheckpoint | None = None
        for b in range(self.n_envs):
            self.set_path(b, config.path, config.offsets)

    # ------------------------------------------------------------------ undo
    def checkpoint(self) -> SimCheckpoint:
        """What a step or a reset may change, saved so that :meth:`restore` undoes it: the
        state buffer, the path tables' lengths and the paths, the noise positions, and, once
        a noise refill happens before :meth:`release`, the noise buffer and the generators'
        states as they were before it."""
        self._checkpoint = SimCheckpoint(
            self.state.buf.copy(),
            self.state.n_segments.copy(),
            list(self.paths),
            self._noise_pos.copy(),
            self._noise_end.copy(),
            [],
        )
        return self._checkpoint

    def restore(self, saved: SimCheckpoint) -> None:
        """Undo everything since :meth:`checkpoint` returned ``saved``."""
        self.state.buf[:] = saved.buf
        self.state.n_segments[:] = saved.n_segments
        self.paths[:] = saved.paths
        if saved.refill:
            noise, generators = saved.refill
            self._noise = noise
            self._set_noise_buffers()
            for rng, bit_state in generators:
                rng.bit_generator.state = bit_state
        self._noise_pos[:] = saved.noise_pos
        self._noise_end[:] = saved.noise_end
        self._update_draws()
        self._checkpoint = None

    def release(self) -> None:
        """Keep everything since the last :meth:`checkpoint` (stop saving refills)."""
        self._checkpoint = None

    # ------------------------------------------------------------------ set-up
    def set_path(
        self, env: int, path: Path, offsets: Sequence[Sequence[float]] | None = None
    ) -> None:
        """Give env ``env`` its own path (and optionally formation offsets)."""
        seg = self.state.segments
        if path.n_segments > seg.shape[1]:
            raise ValueError(f"path has {path.n_segments} segments; capacity is {seg.shape[1]}")
        seg[env] = 0.0
        seg[env, : path.n_segments] = path.table
        self.state.n_segments[env] = path.n_segments
        self.paths[env] = path
        if offsets is not None:
            self.state.offsets[env] = np.asarray(offsets, dtype=np.float64)

    def reset(
        self,
        rngs: Sequence[np.random.Generator],
        eta0: np.ndarray,
        nu0: np.ndarray,
        envs: Sequence[int] | None = None,
        theta0: np.ndarray | None = None,
        conditions: Sequence[Mapping[str, np.ndarray]] | None = None,
    ) -> None:
        """Place vessels of ``envs`` (all by default) at eta0/nu0 (shape (len(envs), N, 3)).

        theta0 defaults to each vessel's projection onto its own offset path. ``conditions``
        holds one mapping per env of condition names to values (usv_envs.model.conditions, as
        :func:`~usv_envs.model.conditions.checked_conditions` returns them); conditions it leaves
        out, or all with None, take their declared defaults. The sea starts from its
        stationary distribution drawn from that env's generator.
        """
        envs = list(range(self.n_envs)) if envs is None else list(envs)
        st = self.state
        eta0 = np.broadcast_to(np.asarray(eta0, dtype=np.float64), (len(envs), self.n_vessels, 3))
        nu0 = np.broadcast_to(np.asarray(nu0, dtype=np.float64), (len(envs), self.n_vessels, 3))
        frame = "path" if self.config.gains.offset_frame == 1 else "earth"
        for k, b in enumerate(envs):
            st.eta[b] = eta0[k]
            st.nu[b] = nu0[k]
            st.time[b] = 0.0
            st.energy[b] = 0.0
            if theta0 is None:
                path = self.paths[b]
                for i in range(self.n_vessels):
                    st.theta[b, i] = path.project(eta0[k, i, :2], st.offsets[b, i], frame)
            else:
                st.theta[b] = np.asarray(theta0, dtype=np.float64)[k]
            given = {} if conditions is None else conditions[k]
            for name, default in self._default_conditions.items():
                getattr(st, name)[b] = given.get(name, default)
            sea = self._sea_rows[self._sea_row(b)]
            st.sea[b] = initial_sea_state(sea, rngs[k], (self.n_vessels,))
            self._start_weather(b, rngs[k])
            self._noise_pos[b] = 0
            self._noise_end[b] = 0
        self._update_draws()
        config = self.config
        if self.parallel:  # numba's threads are started (and sized) before a threaded kernel
            _use_threads(self.num_threads)
        initialise(
            st, config.model, config.gains, self._params, self._noise, self._noise_pos,
            self._work, np.asarray(envs, dtype=np.int64), self.parallel,
        )  # fmt: skip

    # ------------------------------------------------------------------ stepping
    def step(
        self,
        tau_offset: np.ndarray | None,
        use_reference: bool,
        n_steps: int,
        rngs: Sequence[np.random.Generator],
        active: np.ndarray | None = None,
    ) -> None:
        """Advance ``n_steps`` physics steps, input ``clip(use_reference tau_ref + tau_offset)``.

        ``tau_offset`` has shape (B, N, 2) [N, N m] (None = zero); ``rngs`` holds one generator
        per env (noise is drawn only for active envs, so an env's stream does not depend on
        its neighbours).
        """
        offset = self._zero_offset if tau_offset is None else tau_offset
        active = self._active if active is None else active
        noise, noise_pos = self.noise_for(n_steps, rngs, active)
        parallel = self.parallel
        if parallel:
            _use_threads(self.num_threads)
        advance(
            self.state,
            n_steps,
            self.config.dt,
            self._params,
            offset,
            bool(use_reference),
            noise,
            noise_pos,
            active,
            self._work,
            parallel,
        )

    @property
    def packed_params(self) -> np.ndarray:
        """Plant, model, gains and sea of the kernel calls (:func:`core.state.pack_params`)."""
        return self._params

    @property
    def parallel(self) -> bool:
        """Whether :meth:`step` runs the threaded kernel (num_threads > 1 and several envs)."""
        return self.num_threads > 1 and self.n_envs > 1

    def noise_for(
        self,
        n_steps: int,
        rngs: Sequence[np.random.Generator],
        active: np.ndarray | None = None,
    ) -> tuple[np.ndarray, np.ndarray]:
        """(noise, noise_pos) for a call of ``n_steps`` physics steps: every active env has
        at least n_steps unread rows, drawn from its own generator when it ran short. Calm
        seas get a zero block (its position never advances)."""
        if not self._any_draws:
            return self.noise_buffers[:2]
        # (An env that draws nothing never runs short: _update_draws.)
        if self.n_envs == 1:  # .item(): a numpy scalar read costs twice as much
            if self._noise_end.item() - self._noise_pos.item() >= n_steps or not (
                active is None or active[0]
            ):  # (a single env draws here: _any_draws)
                return self._noise, self._noise_pos
            short = self._env0
        else:
            active = self._active if active is None else active
            short = np.flatnonzero((self._noise_end - self._noise_pos < n_steps) & active)
            if short.size == 0:
                return self._noise, self._noise_pos
        if n_steps + self.noise_chunk - 1 > self._noise.shape[1]:  # a long call: grow
            grown = np.zeros((self.n_envs, n_steps + self.noise_chunk, *self._noise.shape[2:]))
            grown[:, : self._noise.shape[1]] = self._noise
            self._noise = grown
            self._set_noise_buffers()
        saved = self._checkpoint
        if saved is not None and not saved.refill:  # the first refill since the checkpoint
            states = {id(rngs[b]): rngs[b] for b in short.tolist()}
            saved.refill[:] = (
                self._noise.copy(),
                [(rng, rng.bit_generator.state) for rng in states.values()],
            )
        for b in short.tolist():
            self._generators.update(b, rngs[b])
        rows = self._generators.rows
        refill = refill_noise
        # On threads only when no two of these envs share a bit generator (its state address
        # is column 0): one generator drawn from two threads would race.
        if self.parallel and short.size > 1 and np.unique(rows[short, 0]).size == short.size:
            refill = refill_noise_parallel
            _use_threads(self.num_threads)
        refill(
            rows,
            short,
            self._noise,
            self._noise_pos,
            self._noise_end,
            self.noise_chunk,
            n_steps,
        )
        return self._noise, self._noise_pos

    def _start_weather(self, b: int, rng: np.random.Generator) -> None:
        """Env b's means from its current and wind conditions, its processes drawn from
        their stationary distributions, and the current and wind they give at t = 0."""
        st = self.state
        st.current_mean[b] = st.current[b]
        st.wind_mean[b] = st.wind[b]
        st.weather[b] = initial_weather(self._weather, rng)
        if self._weather.enabled:
            conditions = tuple(getattr(st, name) for name in CONDITION_NAMES)
            set_weather(self._weather, st.weather, st.current_mean, st.wind_mean, conditions, b)

    def _sea_row(self, b: int) -> int:
        """Env b's row of _sea_rows: 0 for the named sea, 1 + c for WMO code c."""
        return 1 + int(self.state.sea_state[b, 0])

    def _update_draws(self) -> None:
        rows = 1 + self.state.sea_state[:, 0].astype(np.int64)
        self._draws[:] = self._row_draws[rows]
        self._any_draws = bool(self._draws.any())
        # An env that draws no noise never runs short (as the zero block).
        self._noise_end[~self._draws] = np.iinfo(np.int64).max
        self._set_noise_buffers()

    def _set_noise_buffers(self) -> None:
        # An attribute, not a method: the single-env step reads it every step, and only
        # noise_for reallocates the buffer it names.
        if self._any_draws:
            self.noise_buffers = (self._noise, self._noise_pos, self._noise_end)
        else:  # a zero block that never runs short
            self.noise_buffers = (self._no_noise, self._no_noise_pos, self._no_noise_end)

    def kernel_args(self) -> tuple:
        """The path counts, mask, buffers and sizes of a kernel call, in the order of
        :func:`usv_envs.core.advance.advance`'s kernel (from ``nseg`` on; all envs active)."""
        st = self.state
        return (st.n_segments, self._active, st.buf, self._work, self.n_vessels, st.max_segments)

    # ------------------------------------------------------------------ read-outs
    def ctrl(self, name: str) -> np.ndarray:
        """Controller quantity ``name`` (one of CTRL_FIELDS) at the current state, (B, N)."""
        return self.state.ctrl[..., C[name]]

    def record(self, name: str) -> np.ndarray:
        """Last-physics-step record ``name`` (one of RECORD_FIELDS), (B, N)."""
        return self.state.record[..., RECORD_FIELDS.index(name)]

    @property
    def formation_error(self) -> np.ndarray:
        """Distance to the leader's virtual-structure point P_d(theta_0) + L_i [m], (B, N)."""
        return np.hypot(self.ctrl("form_x"), self.ctrl("form_y"))

    @property
    def reference_tau(self) -> np.ndarray:
        """The reference controller's (saturated) input at the current state, (B, N, 2)."""
        return self.state.ctrl[..., C["tau_u"] : C["tau_r"] + 1]  # adjacent in CTRL_FIELDS


__all__ = [
    "CTRL_FIELDS",
    "PAPER_OFFSETS",
    "RECORD_FIELDS",
    "FormationSim",
    "SimConfig",
    "default_offsets",
]
