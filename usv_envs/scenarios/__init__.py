"""Scenarios: what an env is built with and what each reset draws (the :class:`Scenario`
base class), and the built-in ``paper`` and ``random`` ones."""

from usv_envs.scenarios.base import Scenario
from usv_envs.scenarios.paper import PaperScenario
from usv_envs.scenarios.random import RANDOM_OPTIONS, RandomScenario

# The scenarios the envs' ``scenario`` argument names.
BUILT_IN: dict[str, Scenario] = {"paper": PaperScenario(), "random": RandomScenario()}

__all__ = ["BUILT_IN", "RANDOM_OPTIONS", "PaperScenario", "RandomScenario", "Scenario"]
