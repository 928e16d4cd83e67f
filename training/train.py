"""``usv-envs train``: SB3 PPO/SAC on the formation env with a shared policy over vessels
(``--framework rllib``: MAPPO on Ray RLlib, :mod:`training.rllib_train`).

Each run directory holds ``config.yaml`` (the resolved configuration), ``command.txt``,
``model.zip``, ``vecnormalize.pkl`` (observation/reward normalisation statistics),
``checkpoints/``, ``eval/`` (EvalCallback on held-out seeds: best model, evaluations.npz) and
``tb/`` (TensorBoard logs). Every file is written atomically (``training.run_files``); a
non-empty ``--out`` is refused unless ``--overwrite``. Ctrl-C or SIGTERM saves the model;
``--resume RUN`` continues a run. An update that makes the policy non-finite stops the run
with the last finite policy saved (exit status 1).
"""

from __future__ import annotations

import argparse
import importlib
import shlex
import sys
import time
from pathlib import Path as FsPath
from typing import Any

from training.configs_io import (
    MAX_N_ENVS,
    ConfigFileError,
    as_schedule,
    load_run_config,
    one_line,
    parse_rate,
    resolve_schedules,
)
from training.run_files import (
    interruptible,
    run_dir,
    save_yaml,
    signals_held,
    write_text_atomically,
)

ALGOS = ("ppo", "sac")
MODES = ("residual", "full")
# Seeds: training formation env b starts at seed + b; EvalCallback envs at EVAL_SEED_BASE +
# 100 seed + b; `usv-envs evaluate` defaults to TEST_SEED_BASE + 1, + 2, ... (disjoint from
# the training seeds for seed + n_envs <= 100).
EVAL_SEED_BASE = 50_000
TEST_SEED_BASE = 100


FRAMEWORKS = {  # framework: (modules it imports, the extra that installs them)
    "sb3": (("torch", "stable_baselines3"), "train"),
    "rllib": (("torch", "ray.rllib"), "rllib"),
}


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--framework",
        choices=tuple(FRAMEWORKS),
        default="sb3",
        help="sb3 (default) or rllib (MAPPO: shared actor, centralised critic)",
    )
    parser.add_argument("--algo", choices=ALGOS, default=None, help="default: ppo")
    parser.add_argument("--action-mode", choices=MODES, default=None, help="default: residual")
    parser.add_argument(
        "--config",
        type=FsPath,
        default=None,
        help="YAML hyperparameters keyed by action mode (default: training/configs/ALGO.yaml)",
    )
    parser.add_argument(
        "--total-timesteps",
        type=int,
        default=1_000_000,
        help="vessel-steps to train (each vessel of each env counts)",
    )
    parser.add_argument("--n-envs", type=int, default=None, help="formation envs (default: config)")
    parser.add_argument("--seed", type=int, default=None, help="default: 0")
    parser.add_argument(
        "--out", type=FsPath, default=None, help="run directory (default runs/ALGO_MODE_SEED)"
    )
    parser.add_argument(
        "--resume", type=FsPath, default=None, help="continue the run in this directory"
    )
    parser.add_argument(
        "--overwrite",
        action="store_true",
        help="replace the run in --out (by default a non-empty --out is refused)",
    )
    parser.add_argument(
        "--eval-freq", type=int, default=50_000, help="vessel-steps between evaluations"
    )
    parser.add_argument("--eval-episodes", type=int, default=4)
    parser.add_argument(
        "--checkpoint-freq", type=int, default=250_000, help="vessel-steps between checkpoints"
    )
    parser.add_argument(
        "--learning-rate",
        default=None,
        help="override the config's learning rate: a number or lin_X (linear decay from X to "
        "0 over this call); with --resume it applies to the continued part (fine-tuning)",
    )
    parser.add_argument("--threads", type=int, default=1, help="torch intra-op threads")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    rllib = parser.add_argument_group("rllib")
    rllib.add_argument(
        "--num-env-runners",
        type=int,
        default=0,
        help="Ray env-runner actors sampling in parallel (0: sample in the driver)",
    )
    rllib.add_argument(
        "--address",
        default=None,
        help="join this Ray cluster (e.g. auto, or HOST:6379) instead of starting a local one",
    )


RESUME_FIXED = ("algo", "action_mode", "n_envs", "seed", "out", "config", "overwrite")


def _check(args: argparse.Namespace, parser: argparse.ArgumentParser) -> None:
    if args.framework == "rllib":
        _check_rllib(args, parser)
    elif args.num_env_runners or args.address is not None:
        parser.error("--num-env-runners and --address are for --framework rllib")
    for name in ("total_timesteps", "eval_freq", "eval_episodes", "checkpoint_freq", "threads"):
        if getattr(args, name) < 1:
            parser.error(f"--{name.replace('_', '-')} must be >= 1")
    if args.seed is not None and args.seed < 0:
        parser.error("--seed must be >= 0")
    if args.n_envs is not None and not 1 <= args.n_envs <= MAX_N_ENVS:
        parser.error(f"--n-envs must be in [1, {MAX_N_ENVS}]")
    if args.resume is not None:
        given = [name for name in RESUME_FIXED if getattr(args, name) not in (None, False)]
        if given:
            flags = ", ".join(f"--{name.replace('_', '-')}" for name in given)
            parser.error(f"--resume continues a run as it was configured; drop {flags}")
        if not (args.resume / "model.zip").is_file():
            parser.error(f"--resume {args.resume}: no model.zip there")
    if args.learning_rate is not None:
        try:
            args.learning_rate = parse_rate(args.learning_rate)
        except ConfigFileError as exc:
            parser.error(str(exc))
    args.algo = args.algo or "ppo"
    args.action_mode = args.action_mode or "residual"
    args.seed = 0 if args.seed is None else args.seed


def _check_rllib(args: argparse.Namespace, parser: argparse.ArgumentParser) -> None:
    if args.resume is not None:
        parser.error("--resume continues SB3 runs; an RLlib run starts anew")
    if args.algo not in (None, "ppo"):
        parser.error("--framework rllib trains ppo (MAPPO) only")
    if args.num_env_runners < 0:
        parser.error("--num-env-runners must be >= 0")


def missing_framework(framework: str) -> str | None:
    """A one-line message if ``framework``'s packages are not installed, else None."""
    modules, extra = FRAMEWORKS[framework]
    for name in modules:
        try:
            importlib.import_module(name)
        except ImportError:
            return (
                f"--framework {framework} needs {name.split('.')[0]}: "
                f'pip install -e ".[{extra}]" (or pip install "usv-envs[{extra}]")'
            )
    return None


def make_vec_envs(run_cfg: dict[str, Any], seed: int, n_envs: int | None = None):
    """(train VecNormalize, eval VecNormalize) over SharedPolicyVecEnv, per the run config."""
    from stable_baselines3.common.vec_env import VecMonitor, VecNormalize

    from training.vec_bridge import SharedPolicyVecEnv

    env_kwargs = run_cfg["env"]
    n_envs = n_envs or run_cfg["n_envs"]
    norm = run_cfg.get("normalize", {})
    train = SharedPolicyVecEnv(n_envs, seed=seed, **env_kwargs)
    train = VecNormalize(VecMonitor(train), gamma=run_cfg["hyperparams"].get("gamma", 0.99), **norm)
    evaluation = SharedPolicyVecEnv(2, seed=EVAL_SEED_BASE + seed * 100, **env_kwargs)
    evaluation = VecNormalize(
        VecMonitor(evaluation),
        training=False,
        norm_reward=False,
        clip_obs=norm.get("clip_obs", 10.0),
    )
    return train, evaluation


def _algo_class(name: str):
    from stable_baselines3 import PPO, SAC

    return {"ppo": PPO, "sac": SAC}[name]


class TrainingDiverged(RuntimeError):
    """An update made the policy non-finite; the last finite policy was saved."""


def train(args: argparse.Namespace) -> FsPath:
    """Run (or resume) training; returns the run directory."""
    import torch

    torch.set_num_threads(args.threads)
    if args.framework == "rllib":
        from training.rllib_train import train_rllib

        return train_rllib(args, _new_run_config(args))
    out, run_cfg = _open_run(args)
    with run_dir(out, args.overwrite, resume=args.resume is not None):
        return _train_in(args, out, run_cfg)


def _train_in(args: argparse.Namespace, out: FsPath, run_cfg: dict[str, Any]) -> FsPath:
    """:func:`train` in the claimed run directory ``out``."""
    from training.callbacks import FiniteGuard, StopOnRequest, learn_guarded, saving_callbacks

    algo, seed = run_cfg["algo"], int(run_cfg["seed"])
    train_env, eval_env = make_vec_envs(run_cfg, seed)
    if args.resume is not None:
        model = _resumed_model(algo, out, train_env, args.learning_rate)
    else:
        model = _new_model(algo, run_cfg, train_env, out, seed)
        save_yaml(out / "config.yaml", run_cfg)
    done_before = model.num_timesteps
    _append_command(out)
    guard = FiniteGuard()
    callbacks = saving_callbacks(
        out,
        eval_env,
        every=max(args.checkpoint_freq // train_env.num_envs, 1),
        eval_every=max(args.eval_freq // train_env.num_envs, 1),
        eval_episodes=args.eval_episodes * eval_env.num_envs,
    )
    start = time.perf_counter()
    interrupted = False
    try:
        with interruptible() as stop:
            learn_guarded(
                model,
                guard,
                total_timesteps=args.total_timesteps,
                callback=[*callbacks, StopOnRequest(stop)],
                reset_num_timesteps=args.resume is None,
                progress_bar=not args.no_progress and _has_progress_bar(),
                tb_log_name=f"{algo}_{run_cfg['action_mode']}",
            )
    except KeyboardInterrupt:
        interrupted = True
    wall = time.perf_counter() - start
    interrupted = _save_run(
        args, model, out, guard, done_before, wall, interrupted or stop.requested
    )
    if guard.failed:
        raise TrainingDiverged(
            f"stopped at {model.num_timesteps} vessel-steps: an update made the policy "
            f"non-finite (a NaN or infinite loss); {out / 'model.zip'} holds the last finite one"
        )
    what = "interrupted; saved" if interrupted else "saved"
    print(
        f"{what} {out / 'model.zip'} after {model.num_timesteps} vessel-steps "
        f"({wall:.0f} s this call)"
    )
    return out


def _open_run(args: argparse.Namespace) -> tuple[FsPath, dict[str, Any]]:
    """The run directory and its configuration: the resumed run's, or a new one's."""
    if args.resume is not None:
        return args.resume, load_run_config(args.resume / "config.yaml", None)
    run_cfg = _new_run_config(args)
    out = args.out or FsPath("runs") / f"{args.algo}_{args.action_mode}_{args.seed}"
    return out, run_cfg


def _append_command(out: FsPath) -> None:
    """Add this call's command line to the run's command.txt."""
    command = shlex.join(["usv-envs", "train", *sys.argv[2:]]) + "\n"
    old = (out / "command.txt").read_text() if (out / "command.txt").is_file() else ""
    write_text_atomically(out / "command.txt", old + command)


def _save_run(args, model, out, guard, done_before, wall: float, interrupted: bool) -> bool:
    """Save the model and append this call to train_log.yaml, another Ctrl-C (or SIGTERM)
    waiting until both are written; returns whether the call was interrupted."""
    from training.callbacks import save_run_state

    with signals_held() as late:
        save_run_state(model, out)
        log = {
            "timesteps": int(model.num_timesteps),
            "timesteps_this_call": int(model.num_timesteps - done_before),
            "wall_time_s": round(wall, 1),
            "interrupted": interrupted or bool(late),
        }
        if args.learning_rate is not None:
            log["learning_rate"] = args.learning_rate
        if guard.failed:
            log["diverged"] = True
        save_yaml(out / "train_log.yaml", log, append=True)
    return interrupted or bool(late)


def _new_run_config(args: argparse.Namespace) -> dict[str, Any]:
    config_path = args.config or FsPath(__file__).parent / "configs" / f"{args.algo}.yaml"
    run_cfg = load_run_config(config_path, args.action_mode)
    run_cfg.update(algo=args.algo, action_mode=args.action_mode, seed=args.seed)
    if args.n_envs is not None:
        run_cfg["n_envs"] = args.n_envs
    if args.learning_rate is not None:
        run_cfg["hyperparams"]["learning_rate"] = args.learning_rate
    return run_cfg


def _new_model(algo: str, run_cfg: dict[str, Any], train_env, out: FsPath, seed: int):
    try:
        return _algo_class(algo)(
            run_cfg.get("policy", "MlpPolicy"),
            train_env,
            policy_kwargs=run_cfg.get("policy_kwargs"),
            tensorboard_log=str(out / "tb"),
            seed=seed,
            device="cpu",
            verbose=0,
            **resolve_schedules(run_cfg["hyperparams"]),
        )
    except (TypeError, ValueError, AssertionError) as exc:
        raise ConfigFileError(
            f"bad {algo} hyperparameters or policy settings: {one_line(exc)}"
        ) from None


def _resumed_model(algo: str, out: FsPath, train_env, learning_rate: float | str | None):
    """The run's model on ``train_env`` with its saved normalisation statistics; a run that
    cannot be continued is a ConfigFileError saying why, in one line."""
    from stable_baselines3.common.vec_env import VecNormalize

    stats = out / "vecnormalize.pkl"
    if not stats.is_file():
        raise ConfigFileError(f"--resume {out}: no vecnormalize.pkl there (an incomplete run)")
    try:
        train_env = VecNormalize.load(str(stats), train_env.venv)
    except Exception as exc:  # a truncated or foreign pickle, another observation layout
        raise ConfigFileError(
            f"--resume {out}: vecnormalize.pkl does not fit the run's env: {one_line(exc)}"
        ) from None
    try:
        model = _algo_class(algo).load(out / "model.zip", env=train_env, device="cpu")
    except Exception as exc:  # a truncated zip, another algorithm, other spaces
        raise ConfigFileError(
            f"--resume {out}: model.zip is not a {algo} model for the run's env: {one_line(exc)}"
        ) from None
    if learning_rate is not None:
        model.learning_rate = as_schedule(learning_rate)
        model._setup_lr_schedule()
    return model


def _has_progress_bar() -> bool:
    try:
        import rich  # noqa: F401
        import tqdm  # noqa: F401
    except ImportError:
        return False
    return sys.stderr.isatty()


def main(args: argparse.Namespace, parser: argparse.ArgumentParser) -> int:
    _check(args, parser)
    missing = missing_framework(args.framework)
    if missing is not None:
        print(f"usv-envs train: {missing}", file=sys.stderr)
        return 2
    try:
        train(args)
    except ConfigFileError as exc:
        print(f"usv-envs train: {exc}", file=sys.stderr)
        return 2
    except TrainingDiverged as exc:
        print(f"usv-envs train: {exc}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        return 130
    return 0


__all__ = ["ALGOS", "EVAL_SEED_BASE", "MODES", "TEST_SEED_BASE", "add_arguments", "main"]
