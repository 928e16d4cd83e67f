"""``Scenario``: the public extension point that decides what an env is built with and what
each reset draws.

The built-in ``paper`` and ``random`` scenarios (``usv_envs.envs.setup``) are subclasses; a
user's own subclass, written in their code, is passed as ``scenario=MyScenario(...)`` to the
PettingZoo env, the Gymnasium envs and the vector env alike. Every method has a default, so a
subclass overrides only what it changes. Randomness comes only from the generator passed in
(the env's, or the sub-env's, seeded by ``reset(seed=...)``).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

import numpy as np

from usv_envs.core.sim import default_offsets
from usv_envs.model.conditions import argument_conditions
from usv_envs.model.path_library import make_path
from usv_envs.model.paths import KAPPA, Path
from usv_envs.model.randomize import randomized_conditions

if TYPE_CHECKING:
    from usv_envs.core.sim import SimConfig
    from usv_envs.envs.config import EnvConfig
    from usv_envs.terms.custom import ObservationTerm, RewardTerm, TerminationTerm


class Scenario:
    """What a formation env is built with, and what each reset draws.

    At construction: :meth:`path` (the path the simulation starts with), :meth:`max_segments`
    (room for the largest path a reset may draw), :meth:`formation`, :meth:`offset_frame`,
    :meth:`episode_time` and :meth:`tightest_radius`. At each reset, per env, with that env's
    generator: :meth:`reset_path` (a new path, or None to keep the current one), then
    :meth:`initial_state`, :meth:`initial_path_parameters` and :meth:`conditions` (the
    current, the actuators' effectiveness). The env checks what every method returns for
    every sub-env it resets before it changes anything.

    ``cfg`` is the env's validated :class:`~usv_envs.EnvConfig`; ``sim_cfg`` its
    :class:`~usv_envs.SimConfig` (offsets, frame, model).
    """

    name = "custom"

    def path(self, cfg: EnvConfig) -> Path:
        """The path the simulation is built with (default: the ``path`` argument)."""
        return make_path(cfg.path)

    def max_segments(self, cfg: EnvConfig) -> int | None:
        """The most segments a path of :meth:`reset_path` can have (None: that of
        :meth:`path`)."""
        return None

    def formation(self, cfg: EnvConfig) -> Sequence[tuple[float, float]]:
        """The offsets (x, y) [m] of the vessels from the path when the ``formation``
        argument is None (default: line abreast, leader in the middle, 50 m apart)."""
        return default_offsets(cfg.n_vessels, 50.0)

    def offset_frame(self, cfg: EnvConfig) -> str:
        """``earth`` or ``path`` when the ``offset_frame`` argument is None (default: path)."""
        return "path"

    def episode_time(self, cfg: EnvConfig) -> float:
        """Episode length [s] when neither ``episode_time`` nor ``max_cycles`` is given."""
        return 250.0

    def tightest_radius(self, cfg: EnvConfig, path: Path) -> float:
        """The smallest turn radius [m] of any path this scenario uses (path-frame offsets
        must stay inside it)."""
        kappa = np.abs(path.segments[:, KAPPA])
        return float(1.0 / kappa.max()) if kappa.max() > 0 else math.inf

    def reset_path(self, cfg: EnvConfig, rng: np.random.Generator) -> Path | None:
        """A new path for this episode, or None to keep the current one (default)."""
        return None

    def initial_state(
        self, cfg: EnvConfig, sim_cfg: SimConfig, path: Path, rng: np.random.Generator
    ) -> tuple[np.ndarray, np.ndarray]:
        """(eta0, nu0), each (n_vessels, 3): positions and headings [m, m, rad], and body
        velocities [m/s, m/s, rad/s]. Default: every vessel on its own structure point at
        s = 0, along the path, at 8 m/s."""
        eta0 = np.empty((cfg.n_vessels, 3))
        for i, offset in enumerate(sim_cfg.offsets):
            p = path.evaluate(0.0, offset, cfg.frame)
            eta0[i] = float(p["x"]), float(p["y"]), float(p["chi"])
        nu0 = np.zeros((cfg.n_vessels, 3))
        nu0[:, 0] = sim_cfg.gains.u0
        return eta0, nu0

    def conditions(
        self, cfg: EnvConfig, env_index: int, rng: np.random.Generator
    ) -> dict[str, Any]:
        """The conditions of the next episode of sub-env ``env_index`` (0 in a single env),
        drawn from ``rng``, that sub-env's generator: a mapping of condition names
        (``usv_envs.CONDITIONS``) to values, for one env; a condition left out takes its
        declared default. Default: what the constructor's arguments of
        ``usv_envs.model.conditions.CONDITION_ARGUMENTS`` (``current_speed``,
        ``current_direction``, ``wind_speed``, ``wind_direction``, ``actuator_faults``) and
        ``sea_state`` set, with the ranges of ``randomize`` drawn from ``rng``."""
        return {**argument_conditions(cfg), **randomized_conditions(cfg, rng)}

    def observation_terms(self, cfg: EnvConfig) -> Sequence[ObservationTerm]:
        """The scenario's own observation entries, after those of the ``observation_terms``
        argument (default: none). A task in one file: a scenario's draws and its terms."""
        return ()

    def reward_terms(self, cfg: EnvConfig) -> Sequence[RewardTerm]:
        """The scenario's own reward terms, after those of the ``reward_terms`` argument."""
        return ()

    def termination_terms(self, cfg: EnvConfig) -> Sequence[TerminationTerm]:
        """The scenario's own termination conditions, after the ``termination_terms``
        argument's."""
        return ()

    def initial_path_parameters(
        self, cfg: EnvConfig, sim_cfg: SimConfig, path: Path, eta0: np.ndarray
    ) -> np.ndarray | None:
        """theta0 (n_vessels,) [m], or None for each vessel's projection onto its own path."""
        return None
