"""The state of a batch of formation simulations (B envs x N vessels) and the packed
parameters of a kernel call.

Every per-vessel float field of :class:`SimState` is a view of one flat float64 buffer, cut by
:func:`state_views` in Python and inside the kernels alike; the kernels take the buffer whole.
The plant, model, gains and sea of a call travel as one float64 array (:func:`pack_params`).
Both layouts are declared once, as blocks (:mod:`usv_envs.core.layout`), and the views, sizes,
packing and unpacking are generated from them.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import NamedTuple

import numpy as np

from usv_envs.core.layout import (
    Block,
    column_index,
    fill_defaults,
    pack_record,
    picker,
    record_blocks,
    record_reader,
    record_size,
    records_reader,
    size_function,
    vessel_entries,
    views_function,
)
from usv_envs.model.conditions import CONDITIONS
from usv_envs.model.control import N_CTRL
from usv_envs.model.params import ControllerParams, VesselParams
from usv_envs.model.paths import TABLE_FIELDS
from usv_envs.model.weather import WeatherKernelParams, weather_params
from usv_envs.model.wind import WindParams

# Per-physics-step records (written at the start of each step).
RECORD_FIELDS = (
    "tau_u",  # applied surge force [N]
    "tau_r",  # applied yaw moment [N m]
    "lumped_u",  # lumped disturbance the observer targets [N]
    "lumped_v",  # [N]
    "lumped_r",  # [N m]
    "hat_u",  # observer estimate at the step start [N]
    "hat_v",  # [N]
    "hat_r",  # [N m]
    "ext_u",  # external (sea) disturbance at the step start [N]
    "ext_v",  # [N]
    "ext_r",  # [N m]
    "cmd_u",  # commanded surge force, before the actuators [N]
    "cmd_r",  # commanded yaw moment [N m]
    "wave_u",  # the waves' part of ext [N]
    "wave_v",  # [N]
    "wave_r",  # [N m]
    "wind_u",  # the wind's part of ext [N]
    "wind_v",  # [N]
    "wind_r",  # [N m]
)
N_RECORD = len(RECORD_FIELDS)
# Per-vessel geometry at the current state: written with the controller evaluation and read by
# the first RK4 stage of the next physics step, which needs exactly these numbers at exactly
# this state (so it computes no trigonometry).
KIN_FIELDS = (
    "cos_psi",  # cos(psi) [-]
    "sin_psi",  # sin(psi) [-]
    "x_d",  # the vessel's offset-path point at theta [m]
    "y_d",  # [m]
    "cos_chi_d",  # unit tangent of the offset path at theta [-]
    "sin_chi_d",  # [-]
    "speed_factor",  # |dp_i/ds| at theta [-]
)
N_KIN = len(KIN_FIELDS)
# The per-vessel states RK4 integrates, in the order of its state vector.
DYN_FIELDS = (
    "x",  # [m]
    "y",  # [m]
    "psi",  # [rad]
    "u",  # [m/s]
    "v",  # [m/s]
    "r",  # [rad/s]
    "mu0",  # observer states [N]
    "mu1",  # [N]
    "mu2",  # [N m]
    "theta",  # path parameter [m]
)
N_DYN = len(DYN_FIELDS)
DYN = column_index(DYN_FIELDS)

# The unit normals one vessel draws per physics step: the blocks of its row of the noise
# buffer (B envs, rows, N vessels, NOISE_WIDTH), drawn in this order from its env's
# generator. A random process of its own (a gust filter, a lossy link) adds a block.
# The weather block follows only in the rows of a simulation whose slow processes run
# (noise_width): without them every draw is what it would be without the block.
NOISE_BLOCKS = (
    Block("sea", (2, 3, 2), "wave filters: half step, axis (u, v, r), filter input [-]"),
    Block("weather", (3,), "current speed, current direction, gusts (vessel 0's row) [-]"),
)
NOISE_AT = {
    block.name: sum(record_size((b,)) for b in NOISE_BLOCKS[:k])
    for k, block in enumerate(NOISE_BLOCKS)
}  # first column of each block
NOISE_WIDTH = NOISE_AT["weather"]  # a row without the weather block


def noise_width(weather: bool) -> int:
    """The width of a noise row: with the weather block or without it."""
    return record_size(NOISE_BLOCKS) if weather else NOISE_WIDTH


# Columns of the per-vessel kin and record rows (the kernels read them as constants).
KIN = column_index(KIN_FIELDS)
RECORD = column_index(RECORD_FIELDS)

# The sea's constants of a kernel call, in the form the kernel uses (see usv_envs.model.sea).
SEA_BLOCKS = (
    Block("enabled", (), "the sea acts", kind=bool),
    Block("phi", (2, 2), "wave-filter transition over a half step"),
    Block("chol", (2, 2), "Cholesky factor of its unit noise covariance"),
    Block("sqrt_q", (3,), "sqrt of the white-noise intensity per axis"),
    Block("force_gain", (3,), "scale * m_jj * g_j * K_w [N or N m per unit x2]"),
    Block("force_bias", (3,), "scale * m_jj * b_j [N, N, N m]"),
)
SeaKernelParams = NamedTuple(
    "SeaKernelParams", [(b.name, bool if b.kind is bool else np.ndarray) for b in SEA_BLOCKS]
)
SeaKernelParams.__doc__ = "Sea parameters in the form the kernel uses (SEA_BLOCKS)."

# The packed parameters of a kernel call, in this order (pack_params, unpack_params): each
# record's fields as layout blocks, and its offset in the packed array.
_VESSEL_BLOCKS = record_blocks(VesselParams)
_GAIN_BLOCKS = record_blocks(ControllerParams)
PARAM_RECORDS = (
    ("plant", VesselParams, _VESSEL_BLOCKS),
    ("model", VesselParams, _VESSEL_BLOCKS),
    ("gains", ControllerParams, _GAIN_BLOCKS),
    ("sea", SeaKernelParams, SEA_BLOCKS),
    ("weather", WeatherKernelParams, record_blocks(WeatherKernelParams)),
    ("wind", WindParams, record_blocks(WindParams)),
)
N_VESSEL_PARAMS = record_size(_VESSEL_BLOCKS)
N_GAINS = record_size(_GAIN_BLOCKS)
# (plant, model, gains, sea, weather, wind) records from a pack_params array (the sea's
# arrays are views of it, borrowed: the caller keeps it alive while it uses them). Generated
# and inlined: a kernel would build, at every cold start, a Python wrapper that boxes them.
unpack_params = records_reader("unpack_params", PARAM_RECORDS)


SEA_SIZE = record_size(SEA_BLOCKS)
SEA_TABLE_AT = sum(record_size(blocks) for _, _, blocks in PARAM_RECORDS)
# The sea of WMO code c (model/sea_states.py), packed after the records:
# sea_row(params, SEA_TABLE_AT + c * SEA_SIZE) (jitable, inlined; arrays borrowed).
sea_row = record_reader("sea_row", SeaKernelParams, SEA_BLOCKS)


def pack_params(
    plant: VesselParams,
    model: VesselParams,
    gains: ControllerParams,
    sea: SeaKernelParams,
    sea_table: Sequence[SeaKernelParams] = (),
    weather: WeatherKernelParams | None = None,
    wind: WindParams | None = None,
) -> np.ndarray:
    """Every constant of a kernel call in one float64 array, the records of PARAM_RECORDS
    in order, then the seas of the WMO codes in ``sea_table`` (code 0 first; an env's code
    must have its row).

    numba's dispatcher types a NamedTuple argument field by field (about 1 us each call for
    these records); one array argument costs a few tens of ns. The kernel rebuilds the
    records with :func:`unpack_params`.
    """
    weather = weather_params(1.0) if weather is None else weather  # None: no process runs
    wind = WindParams() if wind is None else wind
    records = {"plant": plant, "model": model, "gains": gains, "sea": sea, "weather": weather,
               "wind": wind}  # fmt: skip
    parts = [pack_record(records[n], b) for n, _, b in PARAM_RECORDS]
    parts += [pack_record(row, SEA_BLOCKS) for row in sea_table]
    return np.concatenate(parts)


# Every per-vessel float field of SimState: one block of the state buffer each.
_DIMS = ("n_envs", "n_vessels", "max_segments")
_B, _N, _S = _DIMS
STATE_BLOCKS = (
    Block("eta", (_B, _N, 3), "x [m], y [m], psi [rad]"),
    Block("nu", (_B, _N, 3), "u [m/s], v [m/s] through the water, r [rad/s]"),
    Block("mu", (_B, _N, 3), "observer states [N, N, N m]"),
    Block("theta", (_B, _N), "path parameters (arc length) [m]"),
    Block("filt", (_B, _N, 2), "r_d filter states"),
    Block("sea", (_B, _N, 3, 2), "wave-filter states"),
    Block("time", (_B,), "[s]"),
    Block("energy", (_B, _N), "int (tau_u/max_thrust)^2 + (tau_r/max_torque)^2 dt [s]"),
    Block("ctrl", (_B, _N, N_CTRL), "controller output at the current state (CTRL_FIELDS)"),
    Block("kin", (_B, _N, N_KIN), "geometry at the current state (KIN_FIELDS)"),
    Block("record", (_B, _N, N_RECORD), "records of the last physics step (RECORD_FIELDS)"),
    Block("segments", (_B, _S, TABLE_FIELDS), "path segment tables (paths.segment_table)"),
    Block("offsets", (_B, _N, 2), "formation offsets [m]"),
    Block("current_mean", (_B, 2), "the current the conditions set, before its variation [m/s]"),
    Block("wind_mean", (_B, 2), "the wind the conditions set, before its gusts [m/s]"),
    Block("weather", (_B, 3), "current speed [m/s] and direction [rad] deviations, gusts [-]"),
    # The conditions a scenario sets at reset (usv_envs.model.conditions), with their defaults.
    *(
        Block(c.name, (_B, *(_N if d == "n_vessels" else d for d in c.shape)), c.doc,
              default=c.default)
        for c in CONDITIONS
    ),
)  # fmt: skip
STATE_FIELDS = tuple(b.name for b in STATE_BLOCKS)
# One vessel's conditions as the kernel's laws read them, by name: a record of one tuple per
# condition (its entries for that vessel, or for its env), read from the conditions' views
# (condition_views) by a generated reader; condition_values gives the same entries flat.
CONDITION_NAMES = tuple(c.name for c in CONDITIONS)
_CONDITION_BLOCKS = tuple(b for b in STATE_BLOCKS if b.name in CONDITION_NAMES)
Conditions = NamedTuple("Conditions", [(name, tuple) for name in CONDITION_NAMES])
Conditions.__doc__ = "One vessel's conditions (model/conditions.py::CONDITIONS), by name."
conditions_at = vessel_entries("conditions_at", _CONDITION_BLOCKS, Conditions)
condition_values = vessel_entries("condition_values", _CONDITION_BLOCKS)
N_CONDITION_VALUES = sum(b.shape[-1] for b in _CONDITION_BLOCKS)
state_views = views_function(
    "state_views",
    STATE_BLOCKS,
    _DIMS,
    "The float fields of SimState (STATE_BLOCKS) as views of one flat float64 buffer of "
    "state_size entries. Python and the kernels cut the same views with this one function.",
)
state_size = size_function(STATE_BLOCKS, _DIMS)


def state_picker(*names: str):
    """A jitable ``f(views)`` returning the named :func:`state_views` entries, in order."""
    return picker(STATE_BLOCKS, names)


condition_views = state_picker(*CONDITION_NAMES)  # the conditions' views, for conditions_at
CONDITION_AT = {name: k for k, name in enumerate(CONDITION_NAMES)}  # positions in them


_SimStateFields = NamedTuple(
    "_SimStateFields",
    [(name, np.ndarray) for name in STATE_FIELDS]
    + [("n_segments", np.ndarray), ("buf", np.ndarray)],
)


class SimState(_SimStateFields):
    """All mutable arrays of a batch of formation simulations (B envs x N vessels).

    The float fields (``STATE_BLOCKS``: eta, nu, mu, theta, filt, sea, time, energy, ctrl,
    kin, record, segments, offsets and the conditions current and effectiveness) are views
    of ``buf`` (:func:`state_views`), which is what the kernels receive: build states with
    :meth:`empty` or :meth:`copy`, and write into the fields. ``n_segments`` (B,) int64
    counts each env's path segments.

    ``ctrl`` and ``kin`` always describe the current state: :func:`initialise` and every
    :func:`advance` leave them so, and the next advance starts from them. Change positions,
    velocities or theta only through those two functions.
    """

    __slots__ = ()

    @classmethod
    def empty(cls, n_envs: int, n_vessels: int, max_segments: int) -> SimState:
        buf = np.zeros(state_size(n_envs, n_vessels, max_segments))
        views = state_views(buf, n_envs, n_vessels, max_segments)
        fill_defaults(views, STATE_BLOCKS)
        return cls(*views, n_segments=np.ones(n_envs, dtype=np.int64), buf=buf)

    @classmethod
    def from_buffer(cls, buf: np.ndarray, n_segments: np.ndarray, n_vessels: int) -> SimState:
        """The state whose float fields are views of ``buf`` (B envs, ``n_vessels`` each)."""
        n_envs = n_segments.shape[0]
        per_env = state_size(1, n_vessels, 0)
        max_segments = (buf.shape[0] // n_envs - per_env) // TABLE_FIELDS
        assert buf.shape == (state_size(n_envs, n_vessels, max_segments),)
        views = state_views(buf, n_envs, n_vessels, max_segments)
        return cls(*views, n_segments=n_segments, buf=buf)

    def __reduce__(self) -> tuple:
        # Pickled field by field, the views would come back as separate arrays: the kernels
        # (which read buf) and Python (which reads the fields) would no longer share a state.
        return SimState.from_buffer, (self.buf, self.n_segments, self.eta.shape[1])

    @property
    def max_segments(self) -> int:
        return self.segments.shape[1]

    def copy(self) -> SimState:
        b, n = self.eta.shape[:2]
        new = SimState.empty(b, n, self.max_segments)
        new.buf[:] = self.buf
        new.n_segments[:] = self.n_segments
        return new


# Scratch space of the physics kernel, per env.
WORK_BLOCKS = (
    Block("y", (_B, 2, N_DYN), "RK4 start and stage states"),
    Block("k", (_B, 4, N_DYN), "RK4 stage derivatives"),
    Block("forces", (_B, 3, 3), "the external force sampled at t, t + dt/2, t + dt [N, N, N m]"),
)
work_views = views_function(
    "work_views", WORK_BLOCKS, (_B,), "The kernel's scratch (WORK_BLOCKS) as views of work."
)
_work_size = size_function(WORK_BLOCKS, (_B,))


def work_arrays(n_envs: int) -> np.ndarray:
    """Scratch space of :func:`advance` for n_envs envs (flat; :func:`work_views`)."""
    return np.zeros(_work_size(n_envs))
