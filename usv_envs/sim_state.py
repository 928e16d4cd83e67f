"""The state of a batch of formation simulations (B envs x N vessels) and the packed
parameters of a kernel call.

Every per-vessel float field of :class:`SimState` is a view of one flat float64 buffer, cut by
:func:`state_views` in Python and inside the kernels alike; the kernels take the buffer whole.
The plant, model, gains and sea of a call travel as one float64 array (:func:`pack_params`).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit
from numba.extending import register_jitable

from usv_envs.control import N_CTRL
from usv_envs.numba_ext import borrowed_block
from usv_envs.params import ControllerParams, VesselParams
from usv_envs.paths import TABLE_FIELDS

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
N_DYN = 10  # integrated per-vessel states: x, y, psi, u, v, r, mu0, mu1, mu2, theta


class SeaKernelParams(NamedTuple):
    """Sea parameters in the form the kernel uses (see :mod:`usv_envs.sea`)."""

    enabled: bool
    phi: np.ndarray  # (2, 2)
    chol: np.ndarray  # (2, 2)
    sqrt_q: np.ndarray  # (3,)
    force_gain: np.ndarray  # (3,) scale * m_jj * g_j * K_w [N or N m per unit x2]
    force_bias: np.ndarray  # (3,) scale * m_jj * b_j [N, N, N m]


N_VESSEL_PARAMS = len(VesselParams._fields)
N_GAINS = len(ControllerParams._fields)
N_SEA_PARAMS = 1 + 4 + 4 + 3 + 3 + 3  # enabled, phi, chol, sqrt_q, force_gain, force_bias


def pack_params(
    plant: VesselParams, model: VesselParams, gains: ControllerParams, sea: SeaKernelParams
) -> np.ndarray:
    """Every constant of a kernel call in one float64 array: [plant, model, gains, sea].

    numba's dispatcher types a NamedTuple argument field by field (about 1 us each call for
    these records); one array argument costs a few tens of ns. The kernel rebuilds the
    records with :func:`_unpack_params`.
    """
    packed = np.concatenate(
        [
            np.asarray(plant, dtype=np.float64),
            np.asarray(model, dtype=np.float64),
            np.asarray(gains, dtype=np.float64),
            [1.0 if sea.enabled else 0.0],
            np.asarray(sea.phi, dtype=np.float64).ravel(),
            np.asarray(sea.chol, dtype=np.float64).ravel(),
            sea.sqrt_q,
            sea.force_gain,
            sea.force_bias,
        ]
    )
    assert packed.shape == (2 * N_VESSEL_PARAMS + N_GAINS + N_SEA_PARAMS,)
    return packed


@njit(cache=True, inline="always")
def _vessel_params(a, o):  # pragma: no cover - compiled
    return VesselParams(
        a[o], a[o + 1], a[o + 2], a[o + 3], a[o + 4], a[o + 5], a[o + 6], a[o + 7], a[o + 8],
        a[o + 9],
    )  # fmt: skip


@njit(cache=True)
def unpack_params(a):  # pragma: no cover - compiled
    """(plant, model, gains, sea) records from a :func:`pack_params` array."""
    plant = _vessel_params(a, 0)
    model = _vessel_params(a, N_VESSEL_PARAMS)
    o = 2 * N_VESSEL_PARAMS
    gains = ControllerParams(
        a[o], a[o + 1], a[o + 2], a[o + 3], a[o + 4], a[o + 5], a[o + 6], a[o + 7], a[o + 8],
        a[o + 9], a[o + 10], a[o + 11], a[o + 12], a[o + 13], a[o + 14], a[o + 15], a[o + 16],
        a[o + 17] != 0.0, int(a[o + 18]), int(a[o + 19]), int(a[o + 20]),
    )  # fmt: skip
    o += N_GAINS
    # Views of the packed array, which the caller owns for the whole call: borrowed.
    phi = borrowed_block(a, o + 1, (2, 2))
    chol = borrowed_block(a, o + 5, (2, 2))
    sqrt_q = borrowed_block(a, o + 9, (3,))
    force_gain = borrowed_block(a, o + 12, (3,))
    force_bias = borrowed_block(a, o + 15, (3,))
    sea = SeaKernelParams(a[o] != 0.0, phi, chol, sqrt_q, force_gain, force_bias)
    return plant, model, gains, sea


@register_jitable(inline="always")
def state_views(buf, n_envs, n_vessels, max_segments):  # pragma: no cover - also compiled
    """The float fields of :class:`SimState` (in its order, eta .. offsets) as views of one
    flat float64 buffer of :func:`state_size` entries. Python and the kernels cut the same
    views with this one function."""
    b, n, s = n_envs, n_vessels, max_segments
    o = 0
    eta = borrowed_block(buf, o, (b, n, 3))
    o += b * n * 3
    nu = borrowed_block(buf, o, (b, n, 3))
    o += b * n * 3
    mu = borrowed_block(buf, o, (b, n, 3))
    o += b * n * 3
    theta = borrowed_block(buf, o, (b, n))
    o += b * n
    filt = borrowed_block(buf, o, (b, n, 2))
    o += b * n * 2
    sea = borrowed_block(buf, o, (b, n, 3, 2))
    o += b * n * 6
    time = borrowed_block(buf, o, (b,))
    o += b
    energy = borrowed_block(buf, o, (b, n))
    o += b * n
    ctrl = borrowed_block(buf, o, (b, n, N_CTRL))
    o += b * n * N_CTRL
    kin = borrowed_block(buf, o, (b, n, N_KIN))
    o += b * n * N_KIN
    record = borrowed_block(buf, o, (b, n, N_RECORD))
    o += b * n * N_RECORD
    segments = borrowed_block(buf, o, (b, s, TABLE_FIELDS))
    o += b * s * TABLE_FIELDS
    offsets = borrowed_block(buf, o, (b, n, 2))
    return eta, nu, mu, theta, filt, sea, time, energy, ctrl, kin, record, segments, offsets


def state_size(n_envs: int, n_vessels: int, max_segments: int) -> int:
    """Length of the buffer :func:`state_views` cuts."""
    per_vessel = 3 + 3 + 3 + 1 + 2 + 6 + 1 + N_CTRL + N_KIN + N_RECORD + 2
    return n_envs * (n_vessels * per_vessel + 1 + max_segments * TABLE_FIELDS)


class SimState(NamedTuple):
    """All mutable arrays of a batch of formation simulations (B envs x N vessels).

    The float fields are views of ``buf`` (:func:`state_views`), which is what the kernels
    receive: build states with :meth:`empty` or :meth:`copy`, and write into the fields.

    ``ctrl`` and ``kin`` always describe the current state: :func:`initialise` and every
    :func:`advance` leave them so, and the next advance starts from them. Change positions,
    velocities or theta only through those two functions.
    """

    eta: np.ndarray  # (B, N, 3) x [m], y [m], psi [rad]
    nu: np.ndarray  # (B, N, 3) u [m/s], v [m/s], r [rad/s]
    mu: np.ndarray  # (B, N, 3) observer states [N, N, N m]
    theta: np.ndarray  # (B, N) path parameters (arc length) [m]
    filt: np.ndarray  # (B, N, 2) r_d filter states
    sea: np.ndarray  # (B, N, 3, 2) wave-filter states
    time: np.ndarray  # (B,) [s]
    energy: np.ndarray  # (B, N) int (tau_u/max_thrust)^2 + (tau_r/max_torque)^2 dt [s]
    ctrl: np.ndarray  # (B, N, N_CTRL) controller output at the current state
    kin: np.ndarray  # (B, N, N_KIN) geometry at the current state (KIN_FIELDS)
    record: np.ndarray  # (B, N, N_RECORD) records of the last physics step
    segments: np.ndarray  # (B, S, TABLE_FIELDS) path segment tables (padded; paths.segment_table)
    offsets: np.ndarray  # (B, N, 2) formation offsets [m]
    n_segments: np.ndarray  # (B,) int64
    buf: np.ndarray  # every float field above, flat

    @classmethod
    def empty(cls, n_envs: int, n_vessels: int, max_segments: int) -> SimState:
        buf = np.zeros(state_size(n_envs, n_vessels, max_segments))
        views = state_views(buf, n_envs, n_vessels, max_segments)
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


@register_jitable(inline="always")
def work_views(work, n_envs):  # pragma: no cover - also compiled
    """Scratch space of the kernel per env: RK4 start and stage states (B, 2, N_DYN), stage
    derivatives (B, 4, N_DYN) and sea forces at t, t + dt/2, t + dt (B, 3, 3)."""
    b = n_envs
    y = borrowed_block(work, 0, (b, 2, N_DYN))
    k = borrowed_block(work, b * 2 * N_DYN, (b, 4, N_DYN))
    te = borrowed_block(work, b * 6 * N_DYN, (b, 3, 3))
    return y, k, te


def work_arrays(n_envs: int) -> np.ndarray:
    """Scratch space of :func:`advance` for n_envs envs (flat; :func:`work_views`)."""
    return np.zeros(n_envs * (6 * N_DYN + 9))
