"""Closed-loop rollouts of the simulation core with a scripted policy, logged per step."""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass

import numpy as np

from usv_envs.core.sim import FormationSim, SimConfig
from usv_envs.core.state import RECORD_FIELDS
from usv_envs.model.control import CTRL_FIELDS

Policy = Callable[[FormationSim], np.ndarray]


@dataclass
class Trajectory:
    """Per-physics-step logs of one env, arrays of shape (T, N, ...).

    ``ctrl`` quantities are evaluated at the state at ``time``; ``record`` quantities
    (applied input, disturbances, observer estimate) belong to the step that starts there.
    """

    config: SimConfig
    time: np.ndarray  # (T,) [s]
    eta: np.ndarray  # (T, N, 3)
    nu: np.ndarray  # (T, N, 3)
    theta: np.ndarray  # (T, N) [m]
    ctrl: np.ndarray  # (T, N, len(CTRL_FIELDS))
    record: np.ndarray  # (T, N, len(RECORD_FIELDS))

    def c(self, name: str) -> np.ndarray:
        return self.ctrl[..., CTRL_FIELDS.index(name)]

    def r(self, name: str) -> np.ndarray:
        return self.record[..., RECORD_FIELDS.index(name)]

    @property
    def formation_error(self) -> np.ndarray:
        return np.hypot(self.c("form_x"), self.c("form_y"))


def rollout(
    config: SimConfig,
    seed: int,
    horizon: float,
    eta0: np.ndarray,
    nu0: np.ndarray,
    policy: Policy,
    conditions: Mapping[str, np.ndarray] | None = None,
) -> Trajectory:
    """Run one env of ``config`` for ``horizon`` seconds under ``policy`` (full mode), in
    ``conditions`` (usv_envs.model.conditions; None: the defaults)."""
    rng = np.random.default_rng(seed)
    sim = FormationSim(config, n_envs=1)
    given = None if conditions is None else [conditions]
    sim.reset([rng], np.asarray(eta0)[None], np.asarray(nu0)[None], conditions=given)
    n_steps = round(horizon / config.dt)
    n = config.n_vessels
    st = sim.state
    time = np.empty(n_steps)
    eta = np.empty((n_steps, n, 3))
    nu = np.empty((n_steps, n, 3))
    theta = np.empty((n_steps, n))
    ctrl = np.empty((n_steps, n, st.ctrl.shape[-1]))
    record = np.empty((n_steps, n, st.record.shape[-1]))
    for k in range(n_steps):
        time[k] = st.time[0]
        eta[k] = st.eta[0]
        nu[k] = st.nu[0]
        theta[k] = st.theta[0]
        ctrl[k] = st.ctrl[0]
        sim.step(policy(sim), False, 1, [rng])
        record[k] = st.record[0]
    return Trajectory(config, time, eta, nu, theta, ctrl, record)
