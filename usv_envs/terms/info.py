"""Per-agent diagnostics of the formation env's ``info`` dicts, gathered in one compiled call.

Building a dozen dict entries per agent from numpy reads cost more than the physics of a
step; the scalars are gathered here into one (B, N, K) array, and the env turns each row
into a dict with one ``tolist``.
"""

from __future__ import annotations

import math

import numpy as np

from usv_envs.core.layout import column_index
from usv_envs.core.state import (
    CONDITION_NAMES,
    KIN,
    N_CONDITION_VALUES,
    N_RECORD,
    RECORD,
    condition_values,
    conditions_at,
)
from usv_envs.jit.boundary import kernel
from usv_envs.model.conditions import CONDITIONS, FAULT_KEYS
from usv_envs.model.control import C
from usv_envs.model.dynamics import earth_velocity_under
from usv_envs.terms.tables import REWARD_TERMS

# Scalar info entries, in the column order of :func:`gather_info`; reward terms follow.
INFO_SCALARS = (
    "time",  # [s]
    "cross_track_error",  # y_e [m]
    "along_track_error",  # x_e [m]
    "formation_error",  # distance to the leader's structure point [m]
    "heading_error",  # psi - psi_ref [rad]
    "speed",  # |(u, v)|, through the water [m/s]
    "speed_over_ground",  # |(x_dot, y_dot)|: through the water plus the current [m/s]
    "control_energy",  # int (tau_u/max_thrust)^2 + (tau_r/max_torque)^2 dt so far, commanded [s]
)
_S = column_index(INFO_SCALARS)
_TIME, _CROSS, _ALONG, _FORMATION = (
    _S["time"],
    _S["cross_track_error"],
    _S["along_track_error"],
    _S["formation_error"],
)
_HEADING, _SPEED, _SOG, _ENERGY = (
    _S["heading_error"],
    _S["speed"],
    _S["speed_over_ground"],
    _S["control_energy"],
)
# Every scalar key of a step's info, in the column order of the gathered array.
INFO_KEYS = (*INFO_SCALARS, *(f"reward_{name}" for name in REWARD_TERMS))
# InfoGatherer's vector block per vessel: the simulator's record (RECORD_FIELDS) up to the
# external force, the reference input and the position, then, only in the block of an env
# that reports conditions (EnvConfig.reported_conditions), the rest of the record (the
# commanded input, the external force's parts) and each condition's entries for the vessel
# (condition_values). An env without conditions copies no column it does not report.
_BASE = RECORD["ext_r"] + 1  # the record's columns every env reports
_REF, _POS = _BASE, _BASE + 2
_REST = _BASE + 4  # with conditions: record column c at _REST + c - _BASE
_CONDITIONS = _REST + N_RECORD - _BASE
N_INFO_VECTOR = _CONDITIONS + N_CONDITION_VALUES
# Vector entries: (key, first, last + 1) columns of the vector block: the input applied to
# the hull [N, N m], the lumped disturbance the observer targets, the observer's estimate and
# the external forces [N, N, N m], the reference controller's input [N, N m], the position
# [m, earth frame]; with conditions, the input commanded [N, N m], the waves' and the wind's
# parts of the external force [N, N, N m] and each condition under
# its row's info key (model/conditions.py::CONDITIONS: the current [m/s, earth frame], the
# actuators' effectiveness (thrust, torque) [-]).
INFO_VECTOR_SLICES = (
    ("tau", RECORD["tau_u"], RECORD["tau_r"] + 1),
    ("disturbance", RECORD["lumped_u"], RECORD["lumped_r"] + 1),
    ("disturbance_estimate", RECORD["hat_u"], RECORD["hat_r"] + 1),
    ("external_disturbance", RECORD["ext_u"], RECORD["ext_r"] + 1),
    ("tau_reference", _REF, _REF + 2),
    ("position", _POS, _POS + 2),
)


# The rest of the record, each entry with the conditions that make it worth reporting: the
# commanded input where an actuator condition can act, the external force's parts where a
# sea-state code or a wind can.
_ACTUATORS = (*dict.fromkeys(name for name, _ in FAULT_KEYS.values()), "stuck")
RECORD_EXTRAS = (
    ("tau_commanded", "cmd_u", "cmd_r", _ACTUATORS),
    ("wave_force", "wave_u", "wave_r", ("sea_state", "wind")),
    ("wind_force", "wind_u", "wind_r", ("sea_state", "wind")),
)


def _condition_slices() -> dict[str, tuple[str, int, int]]:
    """Each condition's (info key, first, last + 1) columns of the vector block, by name."""
    slices, at = {}, _CONDITIONS
    for condition in CONDITIONS:
        width = condition.shape[-1]  # entries per vessel (core.state.condition_values)
        slices[condition.name] = (condition.info, at, at + width)
        at += width
    return slices


CONDITION_VECTOR_SLICES = _condition_slices()


def vector_slices(reported: tuple[str, ...] = ()) -> tuple[tuple[str, int, int], ...]:
    """The vector entries of an env whose infos report the conditions ``reported``
    (EnvConfig.reported_conditions): the default ones, the record's extras those conditions
    call for, and the reported conditions."""
    extras = [
        (key, _REST + RECORD[first] - _BASE, _REST + RECORD[last] + 1 - _BASE)
        for key, first, last, when in RECORD_EXTRAS
        if set(when) & set(reported)
    ]
    named = [CONDITION_VECTOR_SLICES[name] for name in CONDITION_NAMES if name in reported]
    return (*INFO_VECTOR_SLICES, *extras, *named)


_XE, _YE, _PSIT, _FX, _FY = C["x_e"], C["y_e"], C["psi_t"], C["form_x"], C["form_y"]
_TAU_U, _TAU_R = C["tau_u"], C["tau_r"]  # the reference input
_COS_PSI, _SIN_PSI = KIN["cos_psi"], KIN["sin_psi"]  # at the current state


@kernel
def gather_info(
    time, eta, ctrl, kin, nu, energy, record, conditions, terms, n_terms, out, out_vec,
):  # pragma: no cover - compiled  # fmt: skip
    """out (B, N, len(INFO_SCALARS) + n_terms): the scalars, then the first n_terms columns
    of terms (B, N, T) (n_terms = 0 at reset, when there are no rewards yet); out_vec
    (B, N, N_INFO_VECTOR or _CONDITIONS): the records, then the reference input, the position
    and, if out_vec has room for them, the conditions (``conditions``: their views,
    core.state.condition_views)."""
    k0 = len(INFO_SCALARS)
    n_rec = record.shape[2]
    with_conditions = out_vec.shape[2] > _CONDITIONS
    for b in range(ctrl.shape[0]):
        for i in range(ctrl.shape[1]):
            v = out_vec[b, i]
            for k in range(_BASE):
                v[k] = record[b, i, k]
            v[_REF], v[_REF + 1] = ctrl[b, i, _TAU_U], ctrl[b, i, _TAU_R]
            v[_POS], v[_POS + 1] = eta[b, i, 0], eta[b, i, 1]
            if with_conditions:
                for k in range(_BASE, n_rec):
                    v[_REST + k - _BASE] = record[b, i, k]
                values = condition_values(conditions, b, i)
                for k in range(N_CONDITION_VALUES):
                    v[_CONDITIONS + k] = values[k]
            u, w, c, s = nu[b, i, 0], nu[b, i, 1], kin[b, i, _COS_PSI], kin[b, i, _SIN_PSI]
            o = out[b, i]
            o[_TIME] = time[b]
            o[_CROSS] = ctrl[b, i, _YE]
            o[_ALONG] = ctrl[b, i, _XE]
            o[_FORMATION] = math.hypot(ctrl[b, i, _FX], ctrl[b, i, _FY])
            o[_HEADING] = ctrl[b, i, _PSIT]
            o[_SPEED] = math.hypot(u, w)
            x_dot, y_dot, _ = earth_velocity_under(conditions_at(conditions, b, i), c, s, u, w, 0.0)
            o[_SOG] = math.hypot(x_dot, y_dot)
            o[_ENERGY] = energy[b, i]
            for k in range(n_terms):
                o[k0 + k] = terms[b, i, k]


class InfoGatherer:
    """The info entries of a (B, N) batch at the current simulation state."""

    def __init__(
        self,
        n_envs: int,
        n_vessels: int,
        custom_keys: tuple[str, ...] = (),
        reported: tuple[str, ...] = CONDITION_NAMES,
    ) -> None:
        # The custom reward terms' entries (usv_envs.terms.custom) follow INFO_KEYS.
        self.keys = (*INFO_KEYS, *custom_keys)
        self.vector_slices = vector_slices(reported)
        self._buf = np.zeros((n_envs, n_vessels, len(self.keys)))
        width = N_INFO_VECTOR if reported else _CONDITIONS
        self._vec = np.zeros((n_envs, n_vessels, width))
        self._no_terms = np.zeros((n_envs, n_vessels, len(REWARD_TERMS) + 1))

    def gather(self, state, terms: np.ndarray | None) -> tuple[np.ndarray, tuple, np.ndarray]:
        """(scalars (B, N, K), their keys, vectors (B, N, width of the vector block)).

        ``scalars`` is an internal buffer (valid until the next call; copy to keep it) whose
        columns are ``keys`` (INFO_KEYS, then the custom reward terms'). ``terms`` None (at
        reset) gives reward entries of 0, so that infos have the same keys after a reset as
        after a step. ``vectors`` is a
        fresh copy of the records, the reference input, the positions and (with conditions)
        the conditions, sliced by ``vector_slices``.
        """
        n_terms = len(REWARD_TERMS)
        terms = self._no_terms if terms is None else terms
        gather_info(
            state.time,
            state.eta,
            state.ctrl,
            state.kin,
            state.nu,
            state.energy,
            state.record,
            tuple(getattr(state, name) for name in CONDITION_NAMES),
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
