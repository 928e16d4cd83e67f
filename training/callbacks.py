"""SB3 callbacks of ``usv-envs train``: atomic checkpoints and best models, and a guard that
stops training at the first non-finite update, keeping the last good policy."""

from __future__ import annotations

from pathlib import Path as FsPath

from stable_baselines3.common.callbacks import BaseCallback, EvalCallback

from training.run_files import StopRequest, saving, write_atomically


def save_model(model, path: FsPath) -> None:
    write_atomically(path, lambda tmp: model.save(tmp), suffix=".zip")


def save_normalization(venv, path: FsPath) -> None:
    write_atomically(path, lambda tmp: venv.save(str(tmp)))


def save_run_state(model, out: FsPath) -> None:
    """model.zip and vecnormalize.pkl of a run, each written atomically (the caller holds
    SIGINT and SIGTERM around it: see ``training.run_files.signals_held``)."""
    save_model(model, out / "model.zip")
    save_normalization(model.get_vec_normalize_env(), out / "vecnormalize.pkl")


def saving_callbacks(
    out: FsPath, eval_env, every: int, eval_every: int, eval_episodes: int
) -> list[BaseCallback]:
    """A run's checkpoints (every ``every`` calls, in ``out/checkpoints``) and its held-out
    evaluation (every ``eval_every`` calls, ``eval_episodes`` episodes, in ``out/eval``, the
    best model kept)."""
    return [
        AtomicCheckpoints(every, out / "checkpoints"),
        EvalCallback(
            eval_env,
            n_eval_episodes=eval_episodes,
            eval_freq=eval_every,
            callback_on_new_best=SaveBest(out / "eval" / "best_model.zip"),
            log_path=str(out / "eval"),
            deterministic=True,
            verbose=0,
        ),
    ]


class AtomicCheckpoints(BaseCallback):
    """Every ``every`` calls: ``model_{steps}_steps.zip`` and its normalisation statistics
    ``model_vecnormalize_{steps}_steps.pkl`` (SB3's names), each written atomically."""

    def __init__(self, every: int, directory: FsPath) -> None:
        super().__init__()
        self.every, self.directory = every, FsPath(directory)

    def _on_step(self) -> bool:
        if self.n_calls % self.every == 0:
            steps = self.num_timesteps
            with saving():
                save_model(self.model, self.directory / f"model_{steps}_steps.zip")
                venv = self.model.get_vec_normalize_env()
                if venv is not None:
                    path = self.directory / f"model_vecnormalize_{steps}_steps.pkl"
                    save_normalization(venv, path)
        return True


class SaveBest(BaseCallback):
    """EvalCallback's ``callback_on_new_best``: the best model so far, written atomically."""

    def __init__(self, path: FsPath) -> None:
        super().__init__()
        self.path = FsPath(path)

    def _on_step(self) -> bool:
        with saving():
            save_model(self.model, self.path)
        return True


class StopOnRequest(BaseCallback):
    """Ends learning at the next env step once a stop is requested (SIGINT or SIGTERM inside
    ``training.run_files.interruptible``), even where the KeyboardInterrupt was lost."""

    def __init__(self, request: StopRequest) -> None:
        super().__init__()
        self.request = request

    def _on_step(self) -> bool:
        return not self.request.requested


class FiniteGuard(BaseCallback):
    """Stops training when an update leaves a non-finite parameter (a NaN or infinite loss
    does), and puts back the parameters of the last check that found them finite. It checks
    between rollouts, at most once every ``every`` vessel-steps, and at the end; use it
    through :func:`learn_guarded`, which also catches the error torch raises when a policy
    with NaN weights is asked for an action."""

    def __init__(self, every: int = 1000) -> None:
        super().__init__()
        self.every = every
        self.good_state: dict | None = None
        self.failed = False
        self._checked_at = -every

    def finite(self) -> bool:
        import torch

        return all(bool(torch.isfinite(p).all()) for p in self.model.policy.parameters())

    def check(self) -> None:
        """Keep the parameters if finite; else mark the run failed and put back the last
        finite ones."""
        import copy

        if self.finite():
            self.good_state = copy.deepcopy(self.model.policy.state_dict())
            return
        self.failed = True
        if self.good_state is not None:
            self.model.policy.load_state_dict(self.good_state)

    def _on_rollout_start(self) -> None:  # after an update (PPO), between train steps (SAC)
        if not self.failed and self.num_timesteps - self._checked_at >= self.every:
            self._checked_at = self.num_timesteps
            self.check()

    def _on_step(self) -> bool:
        return not self.failed

    def _on_training_end(self) -> None:
        if not self.failed:
            self.check()


def learn_guarded(model, guard: FiniteGuard, **learn_kwargs) -> None:
    """``model.learn`` with ``guard`` among its callbacks; afterwards ``guard.failed`` says
    whether it stopped on a non-finite update (the last finite parameters are back)."""
    callbacks = [*learn_kwargs.pop("callback", []), guard]
    try:
        model.learn(callback=callbacks, **learn_kwargs)
    except ValueError:  # torch's distributions refuse NaN parameters
        if guard.finite():
            raise
        guard.check()
