"""Scripted policies over the simulation core.

A policy here maps a :class:`~usv_envs.FormationSim` to the thrust/torque it applies in full
mode, shape (B, N, 2) [N, N m]. The reference controller itself lives in
:mod:`usv_envs.control` (residual mode needs it inside the env); these classes only choose
which of its outputs to apply.
"""

from __future__ import annotations

import numpy as np

from usv_envs.formation_sim import FormationSim


class ReferencePolicy:
    """The paper's controller (LOS + observer + surge and heading laws), SPEC Sec. 4-8.

    Which gains and options it runs with (observer on/off, coordination gain, ...) is part of
    the simulated configuration, so that residual mode and this policy share one evaluation.
    """

    name = "reference"

    def __call__(self, sim: FormationSim) -> np.ndarray:
        return np.array(sim.reference_tau)


class ZeroPolicy:
    """No thrust, no torque (a floor for comparisons)."""

    name = "zero"

    def __call__(self, sim: FormationSim) -> np.ndarray:
        return np.zeros((sim.n_envs, sim.n_vessels, 2))
