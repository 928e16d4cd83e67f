"""``usv-envs train --framework rllib``: MAPPO (PPO, a shared actor, a centralised critic) on
Ray RLlib, locally or on a Ray cluster (``--address``).

The run takes its environment, network sizes and PPO hyperparameters from the same config
section as the SB3 run (``training/configs/ppo.yaml``), so the two compare at equal settings:
one update per ``n_steps x n_envs`` env steps (``n_vessels`` vessel-steps each), minibatches
of ``batch_size`` vessel-steps, ``n_epochs`` passes. The run directory holds ``config.yaml``
(``framework: rllib``), ``command.txt``, ``train_log.yaml`` (one entry per iteration),
``checkpoint/`` (RLlib's, of the last iteration; ``checkpoints/iter_K/`` every
``--checkpoint-freq`` vessel-steps) and ``policy.pt`` (the actor alone, which
``usv-envs evaluate --policy RUN_DIR`` loads without Ray).
"""

from __future__ import annotations

import argparse
import math
import os
import shlex
import socket
import sys
import time
from pathlib import Path as FsPath
from typing import Any

from training.configs_io import ConfigFileError
from training.run_files import (
    interruptible,
    run_dir,
    save_yaml,
    saving,
    signals_held,
    write_text_atomically,
)

POLICY = "shared"  # every vessel maps to one module: parameter sharing


def train_rllib(args: argparse.Namespace, run_cfg: dict[str, Any]) -> FsPath:
    """Train until ``args.total_timesteps`` vessel-steps; returns the run directory."""
    out = args.out or FsPath("runs") / f"rllib_ppo_{args.action_mode}_{args.seed}"
    with run_dir(out, args.overwrite):
        return _train_in(args, out, run_cfg)


def _train_in(args: argparse.Namespace, out: FsPath, run_cfg: dict[str, Any]) -> FsPath:
    """:func:`train_rllib` in the claimed run directory ``out``."""
    import ray

    run_cfg = {**run_cfg, "framework": "rllib", "num_env_runners": args.num_env_runners}
    save_yaml(out / "config.yaml", run_cfg)
    command = shlex.join(["usv-envs", "train", *sys.argv[2:]]) + "\n"
    write_text_atomically(out / "command.txt", command)
    started_here = args.address is None
    if started_here:
        ray.init(num_cpus=os.cpu_count(), include_dashboard=False, log_to_driver=False)
    else:
        _check_reachable(args.address)
        ray.init(address=args.address, log_to_driver=False)
    try:
        _check_runners(args.num_env_runners, ray.cluster_resources())
        algo = _build(run_cfg, args)
        _loop(algo, out, args)
        algo.stop()
    finally:
        if started_here:
            ray.shutdown()
    return out


CONNECT_TIMEOUT = 10.0  # [s] to reach a Ray cluster's address before giving up


def _check_reachable(address: str, timeout: float = CONNECT_TIMEOUT) -> None:
    """Refuse (ConfigFileError, one line) a ``host:port`` (or ``ray://host:port``) address
    that accepts no connection within ``timeout`` seconds: ray.init would retry for
    minutes. ``auto`` and other forms are left to Ray."""
    target = address.removeprefix("ray://")
    host, sep, port = target.rpartition(":")
    if not sep or not port.isdigit():
        return
    try:
        with socket.create_connection((host or "127.0.0.1", int(port)), timeout=timeout):
            pass
    except OSError as exc:
        raise ConfigFileError(
            f"--address {address}: no Ray cluster answers there within {timeout:g} s "
            f"({exc.strerror or type(exc).__name__})"
        ) from None


def _check_runners(runners: int, resources: dict[str, float]) -> None:
    """Refuse env runners the cluster cannot place, one CPU each (RLlib would start those
    it can and wait for the others forever)."""
    cpus = int(resources.get("CPU", 0))
    if runners > cpus:
        raise ConfigFileError(
            f"--num-env-runners {runners} needs {runners} CPUs (one per runner); the Ray "
            f"cluster has {cpus}"
        )


def _build(run_cfg: dict[str, Any], args: argparse.Namespace):
    from ray.rllib.algorithms.ppo import PPOConfig
    from ray.rllib.core.rl_module.multi_rl_module import MultiRLModuleSpec
    from ray.rllib.core.rl_module.rl_module import RLModuleSpec

    from training.rllib_env import FormationMultiAgentEnv
    from training.rllib_module import CentralCriticModule

    hp = run_cfg["hyperparams"]
    if isinstance(hp["learning_rate"], str):
        raise ConfigFileError("--framework rllib takes a constant learning rate, not lin_X")
    env_config = {
        **run_cfg["env"],
        "gamma": hp["gamma"],
        "normalize_reward": bool(run_cfg["normalize"].get("norm_reward", True)),
    }
    probe = FormationMultiAgentEnv(env_config)
    n_vessels = len(probe.possible_agents)
    n_envs = int(run_cfg["n_envs"])
    runners = args.num_env_runners
    model = {
        "obs_dim": probe.obs_dim,
        "hidden": list(run_cfg.get("policy_kwargs", {}).get("net_arch", [64, 64])),
        "log_std_init": run_cfg.get("policy_kwargs", {}).get("log_std_init", 0.0),
    }
    module = RLModuleSpec(module_class=CentralCriticModule, model_config=model)
    config = (
        PPOConfig()
        .environment(FormationMultiAgentEnv, env_config=env_config)
        .framework("torch")
        .env_runners(
            num_env_runners=runners,
            num_envs_per_env_runner=math.ceil(n_envs / max(runners, 1)),
        )
        .multi_agent(policies={POLICY}, policy_mapping_fn=_shared)
        .rl_module(rl_module_spec=MultiRLModuleSpec(rl_module_specs={POLICY: module}))
        .training(
            train_batch_size_per_learner=hp["n_steps"] * n_envs,  # env steps
            minibatch_size=max(1, hp["batch_size"] // n_vessels),  # env steps of N vessels
            num_epochs=hp["n_epochs"],
            lr=hp["learning_rate"],
            gamma=hp["gamma"],
            lambda_=hp["gae_lambda"],
            clip_param=hp["clip_range"],
            entropy_coeff=hp.get("ent_coef", 0.0),
            grad_clip=hp.get("max_grad_norm", 0.5),
            vf_clip_param=math.inf,  # rewards are normalised; SB3 does not clip values either
        )
        .debugging(seed=int(run_cfg["seed"]))
    )
    return config.build_algo()


def _shared(agent_id: Any, *args: Any, **kwargs: Any) -> str:
    return POLICY


def _loop(algo, out: FsPath, args: argparse.Namespace) -> None:
    done, next_checkpoint, iteration = 0, args.checkpoint_freq, 0
    start = time.perf_counter()
    interrupted = False
    try:
        with interruptible() as stop:
            while done < args.total_timesteps and not stop.requested:
                result = algo.train()
                iteration += 1
                runners = result["env_runners"]
                done = int(runners["num_module_steps_sampled_lifetime"][POLICY])
                entry = {
                    "iteration": iteration,
                    "timesteps": done,
                    "wall_time_s": round(time.perf_counter() - start, 2),
                    "episode_return_mean": _number(runners.get("episode_return_mean")),
                }
                save_yaml(out / "train_log.yaml", entry, append=True)
                if done >= next_checkpoint:
                    with saving():
                        _save(algo, out / "checkpoints" / f"iter_{iteration}", out)
                    next_checkpoint += args.checkpoint_freq
    except KeyboardInterrupt:
        interrupted = True
    interrupted = interrupted or stop.requested
    with signals_held():  # another Ctrl-C waits for the saves
        _save(algo, out / "checkpoint", out)
    what = "interrupted; saved" if interrupted else "saved"
    wall = time.perf_counter() - start
    print(f"{what} {out / 'policy.pt'} after {done} vessel-steps ({wall:.0f} s)")


def _save(algo, checkpoint: FsPath, policy_dir: FsPath) -> None:
    """RLlib's checkpoint into ``checkpoint``, the actor as ``policy.pt`` into it and into
    ``policy_dir`` (evaluate loads either)."""
    from training.policy_net import save_actor

    algo.save_to_path(str(checkpoint.resolve()))
    module = algo.get_module(POLICY)
    hidden = module.model_config["hidden"]
    for where in (checkpoint, policy_dir):
        save_actor(where / "policy.pt", module.actor, module.obs_dim, hidden)


def _number(value: Any) -> float | None:
    try:
        value = float(value)
    except (TypeError, ValueError):
        return None
    return round(value, 4) if math.isfinite(value) else None
