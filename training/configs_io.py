"""Safe loading and validation of the YAML training configs, and YAML writing."""

from __future__ import annotations

import math
from pathlib import Path as FsPath
from typing import Any

from usv_envs.envs.config import EnvConfig, short_repr

SECTION_KEYS = {"n_envs", "env", "policy", "policy_kwargs", "normalize", "hyperparams"}
RUN_KEYS = {"algo", "action_mode", "seed", "framework", "num_env_runners"}  # a saved run
NORMALIZE_KEYS = {"norm_obs", "norm_reward", "clip_obs", "clip_reward", "epsilon"}
# Hyperparameters SB3 accepts as a schedule (a function of the remaining progress, 1 -> 0).
SCHEDULE_KEYS = ("learning_rate", "clip_range")
LINEAR_PREFIX = "lin_"
MAX_N_ENVS = 4096
# (low, high, kind) of the hyperparameters we know; SB3 rejects unknown names itself.
# kind: "number", "int", "rate" (a number or lin_X), "ent" (a number or auto[_X]).
HYPERPARAM_RULES = {
    "learning_rate": (0.0, math.inf, "rate"),
    "clip_range": (0.0, math.inf, "rate"),
    "gamma": (0.0, 1.0, "number"),
    "gae_lambda": (0.0, 1.0, "number"),
    "ent_coef": (0.0, math.inf, "ent"),
    "vf_coef": (0.0, math.inf, "number"),
    "max_grad_norm": (0.0, math.inf, "number"),
    "tau": (0.0, 1.0, "number"),
    "target_kl": (0.0, math.inf, "number"),
    "n_steps": (1, 10**7, "int"),
    "batch_size": (1, 10**7, "int"),
    "n_epochs": (1, 10**4, "int"),
    "buffer_size": (1, 10**8, "int"),
    "learning_starts": (0, 10**9, "int"),
    "gradient_steps": (-1, 10**4, "int"),
    "train_freq": (1, 10**7, "int"),
}
# Bounds that are open at the low end (a gamma of 0 or a learning rate of 0 is no run).
OPEN_LOW = {"learning_rate", "clip_range", "gamma", "max_grad_norm", "tau", "target_kl"}
NORMALIZE_RULES = {
    "norm_obs": (0, 1, "bool"),
    "norm_reward": (0, 1, "bool"),
    "clip_obs": (0.0, math.inf, "number"),
    "clip_reward": (0.0, math.inf, "number"),
    "epsilon": (0.0, 1.0, "number"),
}


class ConfigFileError(ValueError):
    """A training config that cannot be used; the message says where and why."""


def one_line(exc: BaseException) -> str:
    """An exception's message as one short line, for the command's one-line errors."""
    lines = str(exc).strip().splitlines()
    line = lines[0] if lines else type(exc).__name__
    return line if len(line) <= 200 else line[:197] + "..."


def _yaml():
    import yaml

    return yaml


def load_run_config(path: FsPath, mode: str | None) -> dict[str, Any]:
    """Load ``path`` and return the section for ``mode`` (None: a saved run config), validated."""
    try:
        text = FsPath(path).read_text()
    except OSError as exc:
        raise ConfigFileError(f"cannot read config {path}: {exc.strerror or exc}") from None
    data = safe_yaml(text, f"config {path}")
    if not isinstance(data, dict):
        raise ConfigFileError(f"config {path} must be a mapping, got {type(data).__name__}")
    if mode is not None:
        if mode not in data:
            raise ConfigFileError(f"config {path} has no section {mode!r} (has {sorted(data)})")
        section = data[mode]
    else:
        section = data
    return validate_section(section, f"{path}" + (f" [{mode}]" if mode else ""), mode)


MAX_YAML_BYTES = 1 << 20
MAX_YAML_ALIASES = 16  # nested aliases multiply: 16 of them cannot expand beyond 2^16 nodes


def safe_yaml(text: str, where: str) -> Any:
    """``yaml.safe_load`` of a document of bounded size and few aliases (a small document
    with nested aliases can expand to billions of nodes)."""
    yaml = _yaml()
    if len(text) > MAX_YAML_BYTES:
        raise ConfigFileError(f"{where} is larger than {MAX_YAML_BYTES} bytes")
    try:
        aliases = sum(isinstance(token, yaml.AliasToken) for token in yaml.scan(text))
        if aliases > MAX_YAML_ALIASES:
            raise ConfigFileError(
                f"{where} has {aliases} YAML aliases (at most {MAX_YAML_ALIASES} are allowed)"
            )
        return yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise ConfigFileError(f"{where} is not valid YAML: {_yaml_problem(exc)}") from None


def _yaml_problem(exc: Exception) -> str:
    """A YAML error in one line: the problem and where it is."""
    problem = getattr(exc, "problem", None) or one_line(exc)
    mark = getattr(exc, "problem_mark", None)
    return f"{problem} (line {mark.line + 1}, column {mark.column + 1})" if mark else problem


def validate_section(section: Any, where: str, mode: str | None) -> dict[str, Any]:
    if not isinstance(section, dict):
        raise ConfigFileError(f"{where} must be a mapping")
    allowed = SECTION_KEYS | (RUN_KEYS if mode is None else set())
    unknown = sorted(set(section) - allowed)
    if unknown:
        raise ConfigFileError(f"{where}: unknown key(s) {unknown}; valid: {sorted(allowed)}")
    for key in ("env", "hyperparams"):
        if not isinstance(section.get(key), dict):
            raise ConfigFileError(f"{where}: '{key}' must be a mapping")
    n_envs = section.get("n_envs", 8)
    if isinstance(n_envs, bool) or not isinstance(n_envs, int) or not 1 <= n_envs <= MAX_N_ENVS:
        raise ConfigFileError(
            f"{where}: n_envs must be an integer in [1, {MAX_N_ENVS}], got {short_repr(n_envs)}"
        )
    env = dict(section["env"])
    want_mode = mode or section.get("action_mode")
    if want_mode is not None and env.get("action_mode", want_mode) != want_mode:
        raise ConfigFileError(f"{where}: env.action_mode {env['action_mode']!r} != {want_mode!r}")
    if want_mode is not None:
        env["action_mode"] = want_mode
    try:
        EnvConfig.from_kwargs(env)
    except ValueError as exc:
        raise ConfigFileError(f"{where}: env: {exc}") from None
    normalize = section.get("normalize", {})
    if not isinstance(normalize, dict) or set(normalize) - NORMALIZE_KEYS:
        raise ConfigFileError(
            f"{where}: normalize must be a mapping with keys from {sorted(NORMALIZE_KEYS)}"
        )
    for key, value in normalize.items():
        check_value(f"{where}: normalize.{key}", value, NORMALIZE_RULES[key])
    check_hyperparams(section["hyperparams"], f"{where}: hyperparams")
    policy_kwargs = section.get("policy_kwargs", {})
    if policy_kwargs is not None and not isinstance(policy_kwargs, dict):
        raise ConfigFileError(f"{where}: policy_kwargs must be a mapping")
    out = dict(section)
    out["env"] = env
    out["n_envs"] = n_envs
    out.setdefault("normalize", {})
    return out


def _linear_start(text: str, where: str) -> float:
    number = text[len(LINEAR_PREFIX) :] if text.startswith(LINEAR_PREFIX) else None
    try:
        start = float(number) if number is not None else float("nan")
    except ValueError:
        start = float("nan")
    if not 0.0 < start < math.inf:
        raise ConfigFileError(
            f"{where}: {text!r} is neither a number nor '{LINEAR_PREFIX}<positive number>'"
        )
    return start


class LinearSchedule:
    """``start`` times the remaining progress (SB3 passes 1 at the start, 0 at the end)."""

    def __init__(self, start: float) -> None:
        self.start = start

    def __call__(self, progress_remaining: float) -> float:
        return self.start * progress_remaining

    def __repr__(self) -> str:
        return f"{LINEAR_PREFIX}{self.start:g}"


def parse_rate(text: str) -> float | str:
    """A learning rate given on the command line: a positive number, or ``lin_X``."""
    try:
        value = float(text)
    except ValueError:
        _linear_start(text, "--learning-rate")
        return text
    if not 0.0 < value < math.inf:
        raise ConfigFileError(f"--learning-rate must be positive and finite, got {text}")
    return value


def as_schedule(value: float | str) -> float | LinearSchedule:
    """A rate as SB3 takes it: a number stays, ``lin_X`` becomes a linear schedule."""
    if isinstance(value, str):
        return LinearSchedule(_linear_start(value, "schedule"))
    return value


def resolve_schedules(hyperparams: dict[str, Any]) -> dict[str, Any]:
    """Hyperparameters with every ``lin_X`` string (rl-zoo's notation) made a linear schedule.

    The decay runs over the ``total_timesteps`` of the ``learn`` call; the config keeps the
    string, so a saved run config still reads as it was written.
    """
    out = dict(hyperparams)
    for key in SCHEDULE_KEYS:
        if key in out:
            out[key] = as_schedule(out[key])
    return out


def check_hyperparams(hyperparams: dict[str, Any], where: str) -> None:
    for key, value in hyperparams.items():
        if key in HYPERPARAM_RULES and not (key == "target_kl" and value is None):
            check_value(f"{where}.{key}", value, HYPERPARAM_RULES[key], open_low=key in OPEN_LOW)


def check_value(where: str, value: Any, rule: tuple, open_low: bool = True) -> None:
    """``value`` obeys ``rule`` = (low, high, kind), else ConfigFileError naming ``where``."""
    low, high, kind = rule
    if kind == "bool":
        if not isinstance(value, bool):
            raise ConfigFileError(f"{where} must be true or false, got {short_repr(value)}")
        return
    if kind == "rate" and isinstance(value, str):
        _linear_start(value, where)
        return
    if kind == "ent" and isinstance(value, str) and value.startswith("auto"):
        return
    integer = kind == "int"
    types = int if integer else int | float
    if isinstance(value, bool) or not isinstance(value, types):
        what = "an integer" if integer else "a number"
        raise ConfigFileError(f"{where} must be {what}, got {short_repr(value)}")
    below = value <= low if open_low and not integer else value < low
    if not math.isfinite(value) or below or value > high:
        opening = "(" if open_low and not integer else "["
        raise ConfigFileError(f"{where} must be in {opening}{low:g}, {high:g}], got {value!r}")
