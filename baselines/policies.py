"""Scripted policies over the simulation core.

A policy here maps a :class:`~usv_envs.FormationSim` to the thrust/torque it applies in full
mode, shape (B, N, 2) [N, N m]. The reference controller itself lives in
:mod:`usv_envs.model.control` (residual mode needs it inside the env); these classes only choose
which of its outputs to apply.
"""

from __future__ import annotations

import numpy as np

from usv_envs.core.sim import FormationSim


class ReferencePolicy:
    """The paper's controller (LOS + observer + surge and heading laws), docs/model.md.

    Which gains and options it runs with (observer on/off, coordination gain, ...) is part of
    the simulated configuration, so that residual mode and this policy share one evaluation.
    """

    name = "reference"

    def __call__(self, sim: FormationSim) -> np.ndarray:
        return np.array(sim.reference_tau)


class EnvReferencePolicy:
    """The reference controller as actions for a formation env (SB3-style ``predict``).

    In full mode it returns tau_ref normalised by the actuator limits; in residual mode a zero
    residual (the env adds tau_ref itself). It reads tau_ref from the env's simulation, so it
    is bound to one env instance.
    """

    name = "reference"

    def __init__(self, env) -> None:
        self.env = env.unwrapped if hasattr(env, "unwrapped") else env
        cfg = self.env.cfg
        self._full = cfg.action_mode == "full"
        self._limits = np.array([cfg.max_thrust, cfg.max_torque])

    def action_array(self) -> np.ndarray:
        """(N, 2) normalised actions for every vessel."""
        if self._full:
            return np.clip(self.env.sim.reference_tau[0] / self._limits, -1.0, 1.0)
        return np.zeros((self.env.sim.n_vessels, 2))

    def actions(self) -> dict[str, np.ndarray]:
        a = self.action_array()
        return {
            agent: a[i]
            for i, agent in enumerate(self.env.possible_agents)
            if agent in self.env.agents
        }

    def predict(self, observation, state=None, episode_start=None, deterministic: bool = True):
        """SB3's signature; returns the (N, 2) actions of the bound env and no state."""
        return self.action_array().astype(np.float32), None
