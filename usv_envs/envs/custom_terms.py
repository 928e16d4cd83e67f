"""Observation entries and reward terms of the user's own, added to an env at construction.

An :class:`ObservationTerm` or :class:`RewardTerm` is a name and a numpy function of a
:class:`TermContext`, evaluated for the whole (envs, vessels) batch after the built-in terms
(:mod:`usv_envs.envs.terms`) at every reset and step. Pass them as
``observation_terms=[...]`` and ``reward_terms=[...]`` to any env: the observation space,
``observation_names``, the reward, the ``reward_<name>`` info entries and the vector env's
batched infos all include them. Observation values are clipped to [-10, 10] (NaN to 0) like
the built-in ones; a reward term is its weight times the function's value.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any, NamedTuple

import numpy as np

from usv_envs.envs.term_kernels import OBS_LIMIT
from usv_envs.envs.terms import REWARD_TERMS


class TermContext(NamedTuple):
    """What a custom term reads, for the whole batch of B envs x N vessels.

    ``sim`` is the :class:`usv_envs.FormationSim`: ``sim.state`` holds the state arrays
    (``eta`` (B, N, 3) x [m], y [m], psi [rad]; ``nu`` (B, N, 3) u, v [m/s], r [rad/s];
    ``theta`` (B, N) path parameters [m]; ``time`` (B,) [s]; ...), ``sim.ctrl(name)`` a
    quantity of the reference controller at the current state (``"y_e"``, ``"x_e"``,
    ``"u_d"``, ... : ``usv_envs.control.CTRL_FIELDS``) and ``sim.formation_error`` (B, N) [m].
    Read them; do not write them.
    """

    sim: Any  # FormationSim
    last_action: np.ndarray  # (B, N, 2) the actions of the last step (0 after a reset) [-]
    action_change: np.ndarray  # (B, N, 2) those actions minus the ones before [-]
    energy_rate: np.ndarray  # (B, N) mean (tau_u/max_thrust)^2 + (tau_r/max_torque)^2 [-]
    terminated: np.ndarray  # (B,) bool: the env terminates at this step


class ObservationTerm(NamedTuple):
    """``size`` observation entries named ``name`` (size 1) or ``name_0`` .. ``name_{size-1}``;
    ``function(ctx)`` returns them as an array of shape (B, N, size) (or (B, N) for size 1),
    already normalised to about [-1, 1]."""

    name: str
    function: Callable[[TermContext], np.ndarray]
    size: int = 1
    meaning: str = ""

    @property
    def entries(self) -> list[str]:
        if self.size == 1:
            return [self.name]
        return [f"{self.name}_{j}" for j in range(self.size)]


class RewardTerm(NamedTuple):
    """A reward term ``weight * function(ctx)``, the function returning shape (B, N); it is
    reported in ``info["reward_<name>"]`` and added to the reward."""

    name: str
    function: Callable[[TermContext], np.ndarray]
    weight: float = 1.0
    meaning: str = ""


def check_terms(config: Any, builtin_names: list[str]) -> str | None:
    """Why the custom terms of ``config`` are not valid (None if they are).
    ``builtin_names``: the built-in observation entries of that config."""
    taken = set(builtin_names)
    for kind, terms, cls in (
        ("observation_terms", config.observation_terms, ObservationTerm),
        ("reward_terms", config.reward_terms, RewardTerm),
    ):
        if not isinstance(terms, tuple) or isinstance(terms, ObservationTerm | RewardTerm):
            return f"{kind} must be a list or tuple of {cls.__name__}, got {terms!r:.60}"
        names = taken if cls is ObservationTerm else set(REWARD_TERMS)
        for term in terms:
            if not isinstance(term, cls):
                return f"{kind} holds {type(term).__name__}, not {cls.__name__}"
            if not term.name.isidentifier():
                return f"{kind}: name {term.name!r} is not an identifier"
            if not callable(term.function):
                return f"{kind}: {term.name}.function is not callable"
            if cls is ObservationTerm:
                if isinstance(term.size, bool) or not isinstance(term.size, int) or term.size < 1:
                    return f"{kind}: {term.name}.size must be a positive int, got {term.size!r}"
                new = term.entries
            else:
                weight = term.weight
                if isinstance(weight, bool) or not isinstance(weight, int | float):
                    return f"{kind}: {term.name}.weight must be a number, got {weight!r}"
                if not math.isfinite(weight):
                    return f"{kind}: {term.name}.weight must be finite, got {weight!r}"
                new = [term.name]
            clash = sorted(names.intersection(new))
            if clash:
                return f"{kind}: {clash[0]!r} is already a name of this env's terms"
            names.update(new)
    return None


class CustomTerms:
    """The custom terms of one env (B envs x N vessels), evaluated after the built-in ones."""

    def __init__(self, config: Any, n_envs: int, first_entry: int) -> None:
        self.observations = config.observation_terms
        self.rewards = config.reward_terms
        self.first_entry = first_entry  # observation column of the first custom entry
        self.names = [e for term in self.observations for e in term.entries]
        self.reward_keys = tuple(f"reward_{term.name}" for term in self.rewards)
        self.values = np.zeros((n_envs, config.n_vessels, len(self.rewards)))

    def __bool__(self) -> bool:
        return bool(self.observations or self.rewards)

    def apply(self, ctx: TermContext, obs: np.ndarray, terms: np.ndarray) -> None:
        """Write the custom observation entries into ``obs`` (B, N, obs_dim), the reward
        terms into :attr:`values` and add them to the total (``terms[..., -1]``)."""
        b, n = obs.shape[:2]
        k = self.first_entry
        for term in self.observations:
            value = np.asarray(term.function(ctx), dtype=np.float64)
            if term.size == 1 and value.shape == (b, n):
                value = value[..., None]
            if value.shape != (b, n, term.size):
                raise ValueError(
                    f"observation term {term.name!r} returned shape {value.shape}, "
                    f"expected {(b, n, term.size)}"
                )
            value = np.nan_to_num(value, nan=0.0, posinf=OBS_LIMIT, neginf=-OBS_LIMIT)
            obs[..., k : k + term.size] = np.clip(value, -OBS_LIMIT, OBS_LIMIT)
            k += term.size
        for j, term in enumerate(self.rewards):
            value = np.asarray(term.function(ctx), dtype=np.float64)
            if value.shape != (b, n):
                raise ValueError(
                    f"reward term {term.name!r} returned shape {value.shape}, expected {(b, n)}"
                )
            self.values[..., j] = term.weight * value
            terms[..., -1] += self.values[..., j]
