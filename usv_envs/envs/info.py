"""Per-agent diagnostics of the formation env's ``info`` dicts, gathered in one compiled call.

Building a dozen dict entries per agent from numpy reads cost more than the physics of a
step; the scalars are gathered here into one (B, N, K) array, and the env turns each row
into a dict with one ``tolist``.
"""

from __future__ import annotations

import math

import numpy as np

from usv_envs.control import C
from usv_envs.envs.features import REWARD_TERMS
from usv_envs.numba_ext import kernel
from usv_envs.sim_state import N_RECORD, RECORD

# Scalar info entries, in the column order of :func:`gather_info`; reward terms follow.
INFO_SCALARS = (
    "time",  # [s]
    "cross_track_error",  # y_e [m]
    "along_track_error",  # x_e [m]
    "formation_error",  # distance to the leader's structure point [m]
    "heading_error",  # psi - psi_ref [rad]
    "speed",  # |(u, v)| [m/s]
    "control_energy",  # int (tau_u/max_thrust)^2 + (tau_r/max_torque)^2 dt so far [s]
)
# Every scalar key of a step's info, in the column order of the gathered array.
INFO_KEYS = (*INFO_SCALARS, *(f"reward_{name}" for name in REWARD_TERMS))
# Vector entries: (key, first, last + 1) columns of InfoGatherer's vector block (the
# simulator's record, then the reference input): the applied input [N, N m], the lumped
# disturbance the observer targets, the observer's estimate and the sea forces [N, N, N m].
INFO_VECTOR_SLICES = (
    ("tau", RECORD["tau_u"], RECORD["tau_r"] + 1),
    ("disturbance", RECORD["lumped_u"], RECORD["lumped_r"] + 1),
    ("disturbance_estimate", RECORD["hat_u"], RECORD["hat_r"] + 1),
    ("external_disturbance", RECORD["ext_u"], RECORD["ext_r"] + 1),
    ("tau_reference", N_RECORD, N_RECORD + 2),  # reference controller input [N, N m]
)
_XE, _YE, _PSIT, _FX, _FY = C["x_e"], C["y_e"], C["psi_t"], C["form_x"], C["form_y"]
_TAU_U, _TAU_R = C["tau_u"], C["tau_r"]  # the reference input


@kernel
def gather_info(
    time, ctrl, nu, energy, record, terms, n_terms, out, out_vec
):  # pragma: no cover - compiled
    """out (B, N, len(INFO_SCALARS) + n_terms): the scalars, then the first n_terms columns
    of terms (B, N, T) (n_terms = 0 at reset, when there are no rewards yet); out_vec
    (B, N, N_RECORD + 2): the records, then the reference input."""
    k0 = len(INFO_SCALARS)
    n_rec = record.shape[2]
    for b in range(ctrl.shape[0]):
        for i in range(ctrl.shape[1]):
            for k in range(n_rec):
                out_vec[b, i, k] = record[b, i, k]
            out_vec[b, i, n_rec] = ctrl[b, i, _TAU_U]
            out_vec[b, i, n_rec + 1] = ctrl[b, i, _TAU_R]
            o = out[b, i]
            o[0] = time[b]
            o[1] = ctrl[b, i, _YE]
            o[2] = ctrl[b, i, _XE]
            o[3] = math.hypot(ctrl[b, i, _FX], ctrl[b, i, _FY])
            o[4] = ctrl[b, i, _PSIT]
            o[5] = math.hypot(nu[b, i, 0], nu[b, i, 1])
            o[6] = energy[b, i]
            for k in range(n_terms):
                o[k0 + k] = terms[b, i, k]


class InfoGatherer:
    """The info entries of a (B, N) batch at the current simulation state."""

    def __init__(self, n_envs: int, n_vessels: int, custom_keys: tuple[str, ...] = ()) -> None:
        # The custom reward terms' entries (usv_envs.envs.custom_terms) follow INFO_KEYS.
        self.keys = (*INFO_KEYS, *custom_keys)
        self._buf = np.zeros((n_envs, n_vessels, len(self.keys)))
        self._vec = np.zeros((n_envs, n_vessels, N_RECORD + 2))
        self._no_terms = np.zeros((n_envs, n_vessels, len(REWARD_TERMS) + 1))

    def gather(self, state, terms: np.ndarray | None) -> tuple[np.ndarray, tuple, np.ndarray]:
        """(scalars (B, N, K), their keys, vectors (B, N, N_RECORD + 2)).

        ``scalars`` is an internal buffer (valid until the next call; copy to keep it) whose
        columns are ``keys`` (INFO_KEYS, then the custom reward terms'). ``terms`` None (at
        reset) gives reward entries of 0, so that infos have the same keys after a reset as
        after a step. ``vectors`` is a
        fresh copy of the records and the reference input, sliced by INFO_VECTOR_SLICES.
        """
        n_terms = len(REWARD_TERMS)
        terms = self._no_terms if terms is None else terms
        gather_info(
            state.time,
            state.ctrl,
            state.nu,
            state.energy,
            state.record,
            terms,
            n_terms,
            self._buf,
            self._vec,
        )
        if terms is self._no_terms:
            self._buf[..., len(INFO_KEYS) :] = 0.0
        return self.results()

    def set_rewards(self, terms: np.ndarray) -> None:
        """The built-in reward entries from ``terms`` (B, N, T + 1), after a custom
        termination changed some of them."""
        self._buf[..., len(INFO_SCALARS) : len(INFO_KEYS)] = terms[..., : len(REWARD_TERMS)]

    def set_custom(self, values: np.ndarray) -> None:
        """The custom reward terms' entries of this step: ``values`` (B, N, n_custom)."""
        self._buf[..., len(INFO_KEYS) :] = values

    @property
    def buffers(self) -> tuple[np.ndarray, np.ndarray]:
        """(scalars, vectors): the buffers :func:`gather_info` fills (``out``, ``out_vec``)."""
        return self._buf, self._vec

    def results(self) -> tuple[np.ndarray, tuple, np.ndarray]:
        """What :meth:`gather` returns, from the buffers :func:`gather_info` last filled."""
        return self._buf, self.keys, self._vec.copy()
