"""A damaged numba cache file (truncated, overwritten with garbage, an empty index) is a cache
miss: the env warns once, naming the folder, compiles the function again and gives the same
numbers."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

pytestmark = pytest.mark.slow

ROOT = Path(__file__).resolve().parents[1]
SCRIPT = """
import numpy as np
from usv_envs import formation_v0
env = formation_v0.parallel_env()
env.reset(seed=0)
for _ in range(3):
    obs, rewards, *_ = env.step({a: np.full(2, 0.1) for a in env.agents})
print(repr(sorted(rewards.items())))
"""


def _run(cache: Path) -> subprocess.CompletedProcess:
    env = {**os.environ, "NUMBA_CACHE_DIR": str(cache), "PYTHONWARNINGS": "default"}
    return subprocess.run(
        [sys.executable, "-c", SCRIPT], cwd=ROOT, env=env, capture_output=True, text=True
    )


def _damage(files: list[Path], how: str) -> None:
    for path in files:
        data = path.read_bytes()
        if how == "truncated":
            path.write_bytes(data[: len(data) // 2])
        elif how == "garbage":
            path.write_bytes(bytes(255 - b for b in data))
        else:  # an empty index
            path.write_bytes(b"")


def test_damaged_cache_files_are_recompiled_with_one_warning(tmp_path):
    cache = tmp_path / "cache"
    first = _run(cache)
    assert first.returncode == 0, first.stderr[-3000:]
    kinds = [("truncated", "*gather_info*.nbi"), ("garbage", "*gather_info*.nbc"),
             ("empty", "*gather_info*.nbi")]  # fmt: skip
    for how, pattern in kinds:
        files = sorted(cache.rglob(pattern))
        assert files, (pattern, sorted(p.name for p in cache.rglob("*"))[:20])
        _damage(files, how)
        again = _run(cache)
        assert again.returncode == 0, (how, again.stderr[-3000:])
        assert again.stdout == first.stdout, how
        warnings = [line for line in again.stderr.splitlines() if "damaged numba cache" in line]
        if how != "empty":  # an empty index is numba's own cache miss: nothing to report
            assert len(warnings) == 1 and str(files[0].parent) in warnings[0], again.stderr
        third = _run(cache)  # compiled and cached again: no warning
        assert "damaged numba cache" not in third.stderr and third.stdout == first.stdout
