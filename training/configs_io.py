"""Safe loading and validation of the YAML training configs, and YAML writing."""

from __future__ import annotations

from pathlib import Path as FsPath
from typing import Any

SECTION_KEYS = {"n_envs", "env", "policy", "policy_kwargs", "normalize", "hyperparams"}
RUN_KEYS = {"algo", "action_mode", "seed"}
NORMALIZE_KEYS = {"norm_obs", "norm_reward", "clip_obs", "clip_reward", "epsilon"}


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
    out = dict(section)
    out["env"] = env
    out["n_envs"] = n_envs
    out.setdefault("normalize", {})
    return out


def save_yaml(path: FsPath, data: dict[str, Any], append: bool = False) -> None:
    yaml = _yaml()
    text = yaml.safe_dump([data] if append else data, sort_keys=False)
    with open(path, "a" if append else "w") as fh:
        fh.write(text)
