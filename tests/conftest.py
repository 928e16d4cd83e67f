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
