"""Observation entries, reward terms and termination conditions of the user's own, added to
an env at construction.

An :class:`ObservationTerm`, :class:`RewardTerm` or :class:`TerminationTerm` is a name and a
numpy function of a :class:`TermContext`, evaluated for the whole (envs, vessels) batch after
the built-in terms (:mod:`usv_envs.terms.tables`) at every reset and step. Pass them as
``observation_terms=[...]``, ``reward_terms=[...]`` and ``termination_terms=[...]`` to any
env: the observation space, ``observation_names``, the reward, the ``reward_<name>`` info
entries, ``termination_reasons`` and the vector env's batched infos all include them.
Observation values are clipped to [-10, 10] (NaN to 0) like the built-in ones; a reward term
is its weight times the function's value.

The terminations come first: a custom condition ends an env where no built-in condition
does (the first custom term that holds is its reason), and that env's reward then is the one
of a terminating step (the built-in rows that read ``terminated``, ``alive`` and
``termination``, are evaluated again). The observation and reward terms see the final
termination flags.
"""

from __future__ import annotations

import inspect
import math
from collections.abc import Callable
from typing import Any, NamedTuple

import numpy as np

from usv_envs.config_checks import MAX_WEIGHT, plain
from usv_envs.terms.rows import OBS_LIMIT
from usv_envs.terms.tables import REWARD_TERMS, REWARDS, TERMINATION_REASONS


class TermContext(NamedTuple):
    """What a custom term reads, for the whole batch of B envs x N vessels.

    ``sim`` is the :class:`usv_envs.FormationSim`: ``sim.state`` holds the state arrays
    (``eta`` (B, N, 3) x [m], y [m], psi [rad]; ``nu`` (B, N, 3) u, v [m/s], r [rad/s];
    ``theta`` (B, N) path parameters [m]; ``time`` (B,) [s]; ...), ``sim.ctrl(name)`` a
    quantity of the reference controller at the current state (``"y_e"``, ``"x_e"``,
    ``"u_d"``, ... : ``usv_envs.model.control.CTRL_FIELDS``) and ``sim.formation_error`` (B, N) [m].
    Read them; do not write them.
    """

    sim: Any  # FormationSim
    last_action: np.ndarray  # (B, N, 2) the actions of the last step (0 after a reset) [-]
    action_change: np.ndarray  # (B, N, 2) those actions minus the ones before [-]
    energy_rate: np.ndarray  # (B, N) mean (tau_u/max_thrust)^2 + (tau_r/max_torque)^2 [-]
    terminated: np.ndarray  # (B,) bool: the env terminates at this step (custom terms included)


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


class TerminationTerm(NamedTuple):
    """A termination condition: ``function(ctx)`` returns a (B, N) bool array, True where a
    vessel meets it; the env terminates when any of its vessels does. Its code in
    ``info["termination_reason"]`` follows the built-in ones (``env.termination_reasons``
    lists them all); ``info["terminated_by"]`` is the first vessel that meets it."""

    name: str
    function: Callable[[TermContext], np.ndarray]
    meaning: str = ""


_KINDS = (
    ("observation_terms", ObservationTerm),
    ("reward_terms", RewardTerm),
    ("termination_terms", TerminationTerm),
)
CUSTOM_TERM_KEYS = tuple(key for key, _ in _KINDS)  # the config's arguments
_TERM_TYPES = tuple(cls for _, cls in _KINDS)  # one term where a sequence belongs: refused


MAX_SIZE = 4096  # observation entries of one term: beyond, a batch's buffers would not fit


def check_terms(config: Any, builtin_names: list[str]) -> str | None:
    """Why the custom terms of ``config`` are not valid (None if they are).
    ``builtin_names``: the built-in observation entries of that config."""
    taken = {
        ObservationTerm: set(builtin_names),
        RewardTerm: set(REWARD_TERMS),
        TerminationTerm: set(TERMINATION_REASONS),
    }
    scenario = config.scenario_object
    for kind, cls in _KINDS:
        terms = getattr(config, kind)
        if not isinstance(terms, tuple) or isinstance(terms, _TERM_TYPES):
            return f"{kind} must be a list or tuple of {cls.__name__}, got {terms!r:.60}"
        own = getattr(scenario, kind)(config)  # the scenario's own terms follow the argument's
        if not isinstance(own, tuple | list) or isinstance(own, _TERM_TYPES):
            where = f"{type(scenario).__name__}.{kind}"
            return f"{where} must return a list or tuple of {cls.__name__}, got {own!r:.60}"
        terms = terms + tuple(own)
        names = taken[cls]
        for term in terms:
            if not isinstance(term, cls):
                return f"{kind} holds {type(term).__name__}, not {cls.__name__}"
            if not isinstance(term.name, str) or not term.name.isidentifier():
                return f"{kind}: name {term.name!r:.60} is not an identifier (a str)"
            if not callable(term.function):
                return f"{kind}: {term.name}.function is not callable"
            if cls is ObservationTerm:
                size = plain(term.size)  # a numpy int counts as an int
                if isinstance(size, bool) or not isinstance(size, int) or not 1 <= size <= MAX_SIZE:
                    return (
                        f"{kind}: {term.name}.size must be a positive int <= {MAX_SIZE}, "
                        f"got {term.size!r:.60}"
                    )
                new = term.entries
            elif cls is TerminationTerm:
                new = [term.name]
            else:
                weight = plain(term.weight)  # a numpy number counts as a number
                if isinstance(weight, bool) or not isinstance(weight, int | float):
                    return f"{kind}: {term.name}.weight must be a number, got {weight!r:.60}"
                if not math.isfinite(weight):
                    return f"{kind}: {term.name}.weight must be finite, got {weight!r}"
                if abs(weight) > MAX_WEIGHT:
                    return (
                        f"{kind}: {term.name}.weight must be within +-{MAX_WEIGHT:g}, as the "
                        f"built-in weights (so that every reward stays finite), got {weight!r}"
                    )
                new = [term.name]
            clash = sorted(names.intersection(new))
            if clash:
                return f"{kind}: {clash[0]!r} is already a name of this env's terms"
            names.update(new)
    return None


def _termination_columns() -> tuple[tuple[int, Callable], ...]:
    """(column, plain function) of the built-in reward rows that read ``terminated``: a custom
    termination evaluates them again. They must read nothing else (checked here, at import)."""
    columns = []
    for r, row in enumerate(REWARDS):
        function = getattr(row.kernel, "py_func", row.kernel)  # the plain function
        params = list(inspect.signature(function).parameters)
        if "terminated" in params:
            if params != ["terminated", "b", "i", "w"]:
                raise ValueError(f"{function.__name__} reads more than `terminated`: {params}")
            columns.append((r, function))
    return tuple(columns)


_TERMINATION_COLUMNS = _termination_columns()


class CustomTerms:
    """The custom terms of one env (B envs x N vessels), evaluated after the built-in ones."""

    def __init__(self, config: Any, n_envs: int, first_entry: int) -> None:
        self.observations = config.terms("observation_terms")
        self.rewards = config.terms("reward_terms")
        self.terminations = config.terms("termination_terms")
        self.first_entry = first_entry  # observation column of the first custom entry
        self.names = [e for term in self.observations for e in term.entries]
        self.reward_keys = tuple(f"reward_{term.name}" for term in self.rewards)
        self.reasons = (*TERMINATION_REASONS, *(term.name for term in self.terminations))
        self.values = np.zeros((n_envs, config.n_vessels, len(self.rewards)))
        # the built-in weights of the rows a custom termination evaluates again
        self._weights = [getattr(config, REWARDS[r].weight) for r, _ in _TERMINATION_COLUMNS]

    def __bool__(self) -> bool:
        return bool(self.observations or self.rewards or self.terminations)

    def apply(
        self,
        ctx: TermContext,
        obs: np.ndarray,
        terms: np.ndarray,
        reason: np.ndarray,
        vessel: np.ndarray,
    ) -> TermContext:
        """Apply the custom terms to the built-in outputs of a step (or reset): terminations
        into ``reason`` and ``vessel`` (B,) (and the reward rows they change), observation
        entries into ``obs`` (B, N, obs_dim), reward terms into :attr:`values`, added to the
        total (``terms[..., -1]``). Returns ``ctx`` with the final termination flags."""
        if self.terminations:
            self._terminate(ctx, terms, reason, vessel)
            ctx = ctx._replace(terminated=reason > 0)
        self._observe(ctx, obs)
        self._reward(ctx, terms)
        return ctx

    def _terminate(
        self, ctx: TermContext, terms: np.ndarray, reason: np.ndarray, vessel: np.ndarray
    ) -> None:
        b, n = reason.shape[0], ctx.last_action.shape[1]
        ended = np.zeros(b, dtype=bool)  # envs a custom term ends
        for j, term in enumerate(self.terminations):
            hit = np.asarray(term.function(ctx))
            if hit.shape != (b, n) or hit.dtype != np.bool_:
                raise ValueError(
                    f"termination term {term.name!r} returned {hit.dtype} of shape "
                    f"{hit.shape}, expected bool of shape {(b, n)}"
                )
            new = hit.any(axis=1) & (reason == 0)
            reason[new] = len(TERMINATION_REASONS) + j
            vessel[new] = np.argmax(hit[new], axis=1)
            ended |= new
        if not ended.any():
            return
        rows = terms[ended]  # (E, N, T + 1)
        for (r, function), w in zip(_TERMINATION_COLUMNS, self._weights, strict=True):
            rows[..., r] = function(True, 0, 0, w)
        total = np.zeros(rows.shape[:2])
        for m in range(rows.shape[2] - 1):  # in column order, as the compiled sum
            total += rows[..., m]
        rows[..., -1] = total
        terms[ended] = rows

    def _observe(self, ctx: TermContext, obs: np.ndarray) -> None:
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

    def _reward(self, ctx: TermContext, terms: np.ndarray) -> None:
        b, n = terms.shape[:2]
        for j, term in enumerate(self.rewards):
            value = np.asarray(term.function(ctx), dtype=np.float64)
            if value.shape != (b, n):
                raise ValueError(
                    f"reward term {term.name!r} returned shape {value.shape}, expected {(b, n)}"
                )
            weighted = term.weight * value
            if not np.all(np.isfinite(weighted)):
                env, agent = np.argwhere(~np.isfinite(weighted))[0]
                raise ValueError(
                    f"reward term {term.name!r} returned {value[env, agent]} for sub-env "
                    f"{env}, usv_{agent} (weighted: {weighted[env, agent]}): rewards must be "
                    "finite"
                )
            self.values[..., j] = weighted
            terms[..., -1] += self.values[..., j]
            if not np.all(np.isfinite(terms[..., -1])):
                raise ValueError(
                    f"reward term {term.name!r} makes a reward overflow (its value is "
                    f"{np.abs(value).max():.3g} in size): rewards must be finite"
                )
