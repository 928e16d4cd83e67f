"""The paper's scenario (docs/model.md#paper-scenario): the fixed path, start and formation
that ``usv-envs reproduce`` runs."""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from usv_envs.core.sim import PAPER_OFFSETS, default_offsets
from usv_envs.core.sim_config import PAPER_NU0
from usv_envs.model.paths import Path
from usv_envs.scenarios.base import Scenario

if TYPE_CHECKING:
    from usv_envs.core.sim import SimConfig
    from usv_envs.envs.config import EnvConfig


class PaperScenario(Scenario):
    """The paper's scenario (docs/model.md#paper-scenario): every vessel at the start of the
    ``path`` argument with its heading and 10 m/s, earth-fixed line-abreast offsets, 500 s."""

    name = "paper"

    def formation(self, cfg: EnvConfig) -> tuple[tuple[float, float], ...]:
        """The paper's offsets for 3 vessels, otherwise 100 m spacing, narrowed so that the
        outermost vessel starts well inside the corridor (every vessel starts at the path's
        start, so its cross-track error is its offset)."""
        if cfg.n_vessels == 3:
            return PAPER_OFFSETS
        ranks = max(1, math.ceil((cfg.n_vessels - 1) / 2))  # vessels on each side
        corridor = math.inf if cfg.corridor is None else cfg.corridor
        return default_offsets(cfg.n_vessels, min(100.0, 0.8 * corridor / ranks))

    def offset_frame(self, cfg: EnvConfig) -> str:
        return "earth"

    def episode_time(self, cfg: EnvConfig) -> float:
        return 500.0

    def initial_state(
        self, cfg: EnvConfig, sim_cfg: SimConfig, path: Path, rng: np.random.Generator
    ) -> tuple[np.ndarray, np.ndarray]:
        start = path.evaluate(0.0)
        pose = [float(start["x"]), float(start["y"]), float(start["chi"])]
        return np.tile(pose, (cfg.n_vessels, 1)), np.tile(PAPER_NU0, (cfg.n_vessels, 1))
