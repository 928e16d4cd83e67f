"""Gymnasium views of the formation env, for single-agent code.

``USVPathFollowing-v0``: one vessel (the formation env with ``n_vessels=1``).
``USVFormation-v0``: all vessels under one joint action, for single-agent algorithms.
Both take the formation env's keyword arguments where they apply.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from usv_envs.envs.formation import FormationParallelEnv
from usv_envs.terms.features import OBS_LIMIT


class _SingleVessel(FormationParallelEnv):
    _fixed = {"n_vessels": 1}


class _ParallelBacked(gym.Env):
    """A Gymnasium env backed by a formation ParallelEnv ``self.par`` (one RNG: the env's)."""

    par: FormationParallelEnv

    @property
    def np_random(self) -> np.random.Generator:
        return self.par.np_random if self.par.np_random is not None else super().np_random

    @np_random.setter
    def np_random(self, value: np.random.Generator) -> None:
        self.par.np_random = value

    def render(self):
        return self.par.render()

    def close(self) -> None:
        self.par.close()


class USVPathFollowingEnv(_ParallelBacked):
    """## Description

    One underactuated vessel follows a path (paper path by default) under the sea and model
    error of the formation env; same physics, observations (without neighbours) and reward
    terms as ``usv_formation_v0`` with ``n_vessels=1``.

    ## Action Space
    ``Box(-1, 1, (2,), float32)``: normalised (thrust, torque); full or residual mode.

    ## Observation Space
    ``Box(-10, 10, (obs_dim,), float32)``: the formation env's per-agent observation.

    ## Rewards
    The formation env's named terms (``info["reward_<term>"]``), summed.

    ## Starting State
    As the formation env's (``scenario`` paper or random).

    ## Episode End
    As the formation env's: truncation at ``max_cycles``; termination with
    ``info["termination_reason"]``.

    ## Arguments
    The formation env's keyword arguments except ``n_vessels`` (fixed to 1).

    ## Version History
    * v0: initial release.
    """

    metadata = {"render_modes": ["human", "rgb_array"], "render_fps": 4}

    def __init__(self, **kwargs: Any) -> None:
        self.par = _SingleVessel(**kwargs)
        self.render_mode = self.par.render_mode
        self.metadata = {**type(self).metadata, "render_fps": self.par.metadata["render_fps"]}
        self.observation_space = self.par.observation_space("usv_0")
        self.action_space = self.par.action_space("usv_0")

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        obs, infos = self.par.reset(seed=seed, options=options)
        return obs["usv_0"], infos["usv_0"]

    def step(self, action):
        obs, rew, term, trunc, infos = self.par.step({"usv_0": action})
        return obs["usv_0"], rew["usv_0"], term["usv_0"], trunc["usv_0"], infos["usv_0"]


class USVFormationEnv(_ParallelBacked):
    """## Description

    The whole formation as one agent: the joint action of all vessels, the concatenated
    observations, and the mean of the vessels' rewards (for single-agent algorithms).

    ## Action Space
    ``Box(-1, 1, (2 n_vessels,), float32)``: (thrust, torque) of usv_0, usv_1, ...

    ## Observation Space
    ``Box(-10, 10, (n_vessels obs_dim,), float32)``: per-agent observations, concatenated.

    ## Rewards
    Mean over vessels of the per-agent reward; ``info["agents"]`` holds each vessel's info
    (with its ``reward_<term>`` entries); ``info["reward_<term>"]`` are the vessel means.

    ## Starting State
    As the formation env's.

    ## Episode End
    As the formation env's; ``info["termination_reason"]`` when terminated.

    ## Arguments
    The formation env's keyword arguments.

    ## Version History
    * v0: initial release.
    """

    metadata = {"render_modes": ["human", "rgb_array"], "render_fps": 4}

    def __init__(self, **kwargs: Any) -> None:
        self.par = FormationParallelEnv(**kwargs)
        self.render_mode = self.par.render_mode
        self.metadata = {**type(self).metadata, "render_fps": self.par.metadata["render_fps"]}
        self.agents = list(self.par.possible_agents)
        n = len(self.agents)
        dim = self.par.features.obs_dim
        self._dim = dim
        self.observation_space = spaces.Box(-OBS_LIMIT, OBS_LIMIT, (n * dim,), np.float32)
        self.action_space = spaces.Box(-1.0, 1.0, (2 * n,), np.float32)

    def _flat(self, obs: dict) -> np.ndarray:
        return np.concatenate([obs[a] for a in self.agents]).astype(np.float32)

    def _info(self, infos: dict) -> dict:
        first = infos[self.agents[0]]
        info: dict[str, Any] = {"agents": infos, "termination_reason": first["termination_reason"]}
        if "time" not in first:  # diagnostics=False: nothing to average
            return info
        info["time"] = first["time"]
        for key in ("cross_track_error", "formation_error"):
            info[f"mean_abs_{key}"] = np.mean([abs(infos[a][key]) for a in self.agents])
        for key in first:
            if key.startswith("reward_"):
                info[key] = np.mean([infos[a][key] for a in self.agents])
        return info

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        obs, infos = self.par.reset(seed=seed, options=options)
        return self._flat(obs), self._info(infos)

    def step(self, action):
        a = np.asarray(action, dtype=np.float64)
        if a.shape != self.action_space.shape:
            raise ValueError(
                f"joint action must have shape {self.action_space.shape}, got {a.shape}"
            )
        actions = {agent: a[2 * i : 2 * i + 2] for i, agent in enumerate(self.agents)}
        obs, rew, term, trunc, infos = self.par.step(actions)
        reward = float(np.mean([rew[agent] for agent in self.agents]))
        done_t = any(term.values())
        done_tr = any(trunc.values())
        return self._flat(obs), reward, done_t, done_tr, self._info(infos)
