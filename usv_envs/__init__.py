"""usv_envs: formation control of underactuated surface vessels as PettingZoo/Gymnasium envs."""

# The numba boundary first: its plain fallback moves numba's cache before any kernel exists.
from usv_envs.jit import boundary  # noqa: F401, I001
from usv_envs import formation_v0
from usv_envs.model.conditions import CONDITIONS, current_velocity
from usv_envs.envs import (
    ConfigError,
    EnvConfig,
    FormationParallelEnv,
    USVFormationEnv,
    USVPathFollowingEnv,
)
from usv_envs.envs.agent_vector import AgentVectorEnv
from usv_envs.terms.custom import ObservationTerm, RewardTerm, TermContext, TerminationTerm
from usv_envs.terms.features import TERMINATION_REASONS, termination_reason
from usv_envs.scenarios import PaperScenario, RandomScenario, Scenario
from usv_envs.envs.vector import FormationVectorEnv
from usv_envs.core.sim import FormationSim, SimConfig, default_offsets
from usv_envs.model.params import ControllerParams, VesselParams, controller_params, model_pair
from usv_envs.model.path_library import line_path, make_path, paper_path, uturn_path, waypoint_path
from usv_envs.model.paths import Path
from usv_envs.registration import ENV_IDS, register_envs
from usv_envs.model.sea import SeaParams, sea_params

__version__ = "0.1.0"

register_envs()

__all__ = [
    "CONDITIONS",
    "ENV_IDS",
    "TERMINATION_REASONS",
    "AgentVectorEnv",
    "ConfigError",
    "ControllerParams",
    "EnvConfig",
    "FormationParallelEnv",
    "FormationSim",
    "FormationVectorEnv",
    "ObservationTerm",
    "PaperScenario",
    "Path",
    "RandomScenario",
    "RewardTerm",
    "Scenario",
    "SeaParams",
    "SimConfig",
    "TermContext",
    "TerminationTerm",
    "USVFormationEnv",
    "USVPathFollowingEnv",
    "VesselParams",
    "controller_params",
    "current_velocity",
    "default_offsets",
    "formation_v0",
    "line_path",
    "make_path",
    "model_pair",
    "paper_path",
    "sea_params",
    "termination_reason",
    "uturn_path",
    "waypoint_path",
]
