import importlib.util
import os
import subprocess

import pytest

os.environ.setdefault("MPLBACKEND", "Agg")
os.environ.setdefault("SDL_VIDEODRIVER", "dummy")


@pytest.fixture
def cli(capsys):
    """Run ``usv-envs ARGV...`` in this process; returns a CompletedProcess (exit status,
    stdout, stderr), as a subprocess would, without a fresh interpreter's start-up."""

    def run(*argv: str) -> subprocess.CompletedProcess:
        from training.cli import main

        capsys.readouterr()
        try:
            code = main(list(argv))
        except SystemExit as exc:  # argparse's own errors
            code = exc.code if isinstance(exc.code, int) else 1
        out, err = capsys.readouterr()
        return subprocess.CompletedProcess(["usv-envs", *argv], code, out, err)

    return run


TRAIN_EXTRA = ("torch", "stable_baselines3", "yaml")  # what `pip install -e ".[train]"` brings


def pytest_collection_modifyitems(config, items):
    """Tests marked ``train`` need the train extra; without it they are skipped, naming it."""
    missing = [name for name in TRAIN_EXTRA if importlib.util.find_spec(name) is None]
    if not missing:
        return
    skip = pytest.mark.skip(reason=f"needs the train extra (missing: {', '.join(missing)})")
    for item in items:
        if "train" in item.keywords:
            item.add_marker(skip)
