"""Safe loading and validation of the YAML training configs, and YAML writing."""

from __future__ import annotations

from pathlib import Path as FsPath
from typing import Any

SECTION_KEYS = {"n_envs", "env", "policy", "policy_kwargs", "normalize", "hyperparams"}
RUN_KEYS = {"algo", "action_mode", "seed"}
NORMALIZE_KEYS = {"norm_obs", "norm_reward", "clip_obs", "clip_reward", "epsilon"}
# Hyperparameters SB3 accepts as a schedule (a function of the remaining progress, 1 -> 0).
SCHEDULE_KEYS = ("learning_rate", "clip_range")
LINEAR_PREFIX = "lin_"


class ConfigFileError(ValueError):
    """A training config that cannot be used; the message says where and why."""


def _yaml():
    import yaml

    return yaml


def load_run_config(path: FsPath, mode: str | None) -> dict[str, Any]:
    """Load ``path`` and return the section for ``mode`` (None: a saved run config), validated."""
    yaml = _yaml()
    try:
        text = FsPath(path).read_text()
    except OSError as exc:
        raise ConfigFileError(f"cannot read config {path}: {exc.strerror or exc}") from None
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise ConfigFileError(f"config {path} is not valid YAML: {exc}") from None
    if not isinstance(data, dict):
        raise ConfigFileError(f"config {path} must be a mapping, got {type(data).__name__}")
    if mode is not None:
        if mode not in data:
            raise ConfigFileError(f"config {path} has no section {mode!r} (has {sorted(data)})")
        section = data[mode]
    else:
        section = data
    return validate_section(section, f"{path}" + (f" [{mode}]" if mode else ""), mode)


def validate_section(section: Any, where: str, mode: str | None) -> dict[str, Any]:
    from usv_envs.envs.config import EnvConfig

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
    if isinstance(n_envs, bool) or not isinstance(n_envs, int) or n_envs < 1:
        raise ConfigFileError(f"{where}: n_envs must be an integer >= 1, got {n_envs!r}")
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
    policy_kwargs = section.get("policy_kwargs", {})
    if policy_kwargs is not None and not isinstance(policy_kwargs, dict):
        raise ConfigFileError(f"{where}: policy_kwargs must be a mapping")
    for key in SCHEDULE_KEYS:
        value = section["hyperparams"].get(key)
        if isinstance(value, str):
            _linear_start(value, f"{where}: hyperparams.{key}")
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
    if not start > 0.0:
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
    if not value > 0.0:
        raise ConfigFileError(f"--learning-rate must be positive, got {text}")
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


def save_yaml(path: FsPath, data: dict[str, Any], append: bool = False) -> None:
    yaml = _yaml()
    text = yaml.safe_dump([data] if append else data, sort_keys=False)
    with open(path, "a" if append else "w") as fh:
        fh.write(text)
