"""The env step shared by the PettingZoo env and the vector env.

Per step: actions in [-1, 1] become the applied offset (full thrust/torque or the residual
on the reference), the simulation advances ``steps_per_action`` physics steps, the mean
normalised effort over the step is taken from the energy integral, and the features give
observations, reward terms and terminations (and, on request, the info scalars).

With the numba backend and a serial kernel all of this is one compiled call
(:func:`usv_envs.envs.step_kernel.env_step`); otherwise (threaded kernel, numpy reference
features) the same functions are called one by one. Both give the same numbers.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from usv_envs.envs.actions import energy_rate_since, finite_then_clip, record_actions
from usv_envs.envs.config import EnvConfig
from usv_envs.envs.features import REWARD_TERMS, Features
from usv_envs.envs.info import InfoGatherer
from usv_envs.envs.step_kernel import (
    STEP_BAD_ACTION,
    STEP_NOISE_SHORT,
    action_buffer_size,
    action_views,
    env_step,
    pack_step_constants,
)
from usv_envs.formation_sim import FormationSim

StepOutput = tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]


class StepPipeline:
    """Action bookkeeping and the per-step calls for a (B, N) batch.

    Attributes:
        last_action: (B, N, 2) the previous (clipped) actions, observed by the agents.
        tau: (B, N, 2) offset applied over the step [N, N m].
        change: (B, N, 2) action minus previous action (for the action-rate term).
        info: the info gatherer whose buffers the step fills when asked.
    """

    def __init__(self, cfg: EnvConfig, sim: FormationSim, features: Features) -> None:
        b, n = sim.n_envs, sim.n_vessels
        self.sim = sim
        self.features = features
        self.residual = cfg.action_mode == "residual"
        limits = np.array([cfg.max_thrust, cfg.max_torque])
        self.action_scale = limits * (np.array(cfg.residual_scales) if self.residual else 1.0)
        self.steps_per_action = cfg.steps_per_action
        self.inv_period = 1.0 / cfg.agent_period  # [1/s]
        # last_action, tau, change, energy_prev, energy_rate: views of one buffer (one kernel
        # argument instead of five); _bind cuts them.
        self._action_buf = np.zeros(action_buffer_size(b, n))
        self.info = InfoGatherer(b, n, features.custom.reward_keys, cfg.has_conditions)
        self._fused = features.backend == "numba" and not sim.parallel
        self._n_terms = len(REWARD_TERMS)  # reward columns of the info scalars
        self._constants = pack_step_constants(
            self.steps_per_action,
            sim.config.dt,
            self.residual,
            n,
            sim.state.max_segments,
            self.inv_period,
            self.action_scale,
            features.constants,
        )
        self._bind()

    def _bind(self) -> None:
        """Cut the views of the action buffer and collect env_step's fixed arguments."""
        sim, features = self.sim, self.features
        (
            self.last_action,
            self.tau,
            self.change,
            self.energy_prev,  # energy integral at the step start [s]
            self.energy_rate,  # its mean rate over the step [1]
        ) = action_views(self._action_buf, sim.n_envs, sim.n_vessels)
        nseg, active, buf, work = sim.kernel_args()[:4]
        # env_step's arguments after the first four: the same arrays every step (the
        # simulation state, the noise excepted, is never reallocated).
        self._fixed_args = (
            self._constants,
            self._action_buf,
            sim.packed_params,
            nseg,
            active,
            buf,
            work,
            *features.outputs,
            *self.info.buffers,
        )

    def __getstate__(self) -> dict:
        state = self.__dict__.copy()
        for name in ("last_action", "tau", "change", "energy_prev", "energy_rate", "_fixed_args"):
            del state[name]  # pickled apart, the views would stop sharing the buffer
        return state

    def __setstate__(self, state: dict) -> None:
        self.__dict__.update(state)
        self._bind()

    def restart(self, envs: np.ndarray | slice) -> None:
        """Forget the previous actions and effort of ``envs`` (after their reset)."""
        self.last_action[envs] = 0.0
        self.energy_prev[envs] = 0.0

    def observe(self) -> np.ndarray:
        """Observations at the current state (after a reset: zero effort and action change)."""
        return self.features.compute(self.sim, self.last_action)[0]

    def step(
        self, action: np.ndarray, rngs: Sequence[np.random.Generator], gather_info: bool
    ) -> StepOutput | None:
        """Apply (B, N, 2) float64 actions (shape checked; clipped to [-1, 1] here) for one
        env step.

        Returns (obs, terms, reason, vessel) as :meth:`Features.compute`, but all four are
        the buffers of ``features.outputs`` (valid until the next step: copy what you keep).
        With ``gather_info`` the info buffers hold this step's entries (:meth:`infos`).
        Returns None, having changed nothing, if an action is not finite.
        """
        sim, features = self.sim, self.features
        if self._fused:
            info_terms = self._n_terms if gather_info else -1
            args = self._fixed_args
            status = env_step(action, *sim.noise_buffers, info_terms, *args)
            if status == STEP_NOISE_SHORT:  # refill (from each env's generator), then step
                sim.noise_for(self.steps_per_action, rngs)
                status = env_step(action, *sim.noise_buffers, info_terms, *args)
            if status == STEP_BAD_ACTION:
                return None
            if features.has_custom:
                features.apply_custom(sim, self.last_action, self.energy_rate, self.change)
                if gather_info:
                    self._set_custom_infos()
            return features.outputs
        if not finite_then_clip(action, 1.0):
            return None
        record_actions(action, self.action_scale, self.last_action, self.tau, self.change)
        sim.step(self.tau, self.residual, self.steps_per_action, rngs)
        energy_rate_since(sim.state.energy, self.energy_prev, self.inv_period, self.energy_rate)
        obs, terms, _, reason, vessel = features.compute(
            sim, self.last_action, self.energy_rate, self.change
        )
        outputs = features.outputs
        if features.backend == "numpy":  # the reference returns fresh arrays: into the buffers
            for buffer, result in zip(outputs, (obs, terms, reason, vessel), strict=True):
                buffer[...] = result
        if gather_info:
            self.info.gather(sim.state, terms)
            if features.has_custom:
                self._set_custom_infos()
        return outputs

    def _set_custom_infos(self) -> None:
        """The info entries of the custom terms (a custom termination may have changed the
        built-in reward terms too)."""
        custom = self.features.custom
        if custom.terminations:
            self.info.set_rewards(self.features.outputs[1])
        self.info.set_custom(custom.values)

    def infos(self, after_step: bool = True) -> tuple[np.ndarray, tuple, np.ndarray]:
        """(scalars, keys, vectors) as :meth:`InfoGatherer.gather`: those the last
        ``step(gather_info=True)`` filled, or (``after_step=False``) gathered now, with
        reward entries of 0 (at reset)."""
        if after_step:
            return self.info.results()
        return self.info.gather(self.sim.state, None)
