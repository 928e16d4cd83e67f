"""A damaged numba cache file (truncated, overwritten with garbage, an empty index) is a cache
miss: the package's compiled functions warn once, naming the folder, compile again and give
the same numbers."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
MODULE = """
import numpy as np
from usv_envs.jit.base import jit

@jit()
def twice(a):
    return 2.0 * a.sum()

print(twice(np.arange(4.0)))
"""


def _run(folder: Path, cache: Path) -> subprocess.CompletedProcess:
    env = {**os.environ, "NUMBA_CACHE_DIR": str(cache), "PYTHONWARNINGS": "default"}
    return subprocess.run(
        [sys.executable, str(folder / "kernel_module.py")], cwd=ROOT, env=env,
        capture_output=True, text=True,
    )  # fmt: skip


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
    """A function cached through usv_envs.jit.base (as every compiled function of the
    package is), its cache damaged in each way in turn."""
    (tmp_path / "kernel_module.py").write_text(MODULE)
    cache = tmp_path / "cache"
    first = _run(tmp_path, cache)
    assert first.returncode == 0 and first.stdout.strip() == "12.0", first.stderr[-3000:]
    kinds = (("truncated", "*twice*.nbi"), ("garbage", "*twice*.nbc"), ("empty", "*twice*.nbi"))
    for how, pattern in kinds:
        files = sorted(cache.rglob(pattern))
        assert files, pattern
        _damage(files, how)
        again = _run(tmp_path, cache)
        assert again.returncode == 0 and again.stdout == first.stdout, (how, again.stderr)
        warnings = [line for line in again.stderr.splitlines() if "damaged numba cache" in line]
        if how != "empty":  # an empty index is numba's own cache miss: nothing to report
            assert len(warnings) == 1 and str(files[0].parent) in warnings[0], again.stderr
        third = _run(tmp_path, cache)  # compiled and cached again: no warning
        assert "damaged numba cache" not in third.stderr and third.stdout == first.stdout


def test_the_package_kernels_have_guarded_caches():
    from usv_envs.envs.step import env_step
    from usv_envs.jit.boundary import FAST
    from usv_envs.terms.info import gather_info

    for kernel in (env_step, gather_info):
        if hasattr(kernel, "_cache"):  # compiled (not NUMBA_DISABLE_JIT)
            assert kernel._cache.load_overload.__name__ == "guarded_load", FAST
            assert kernel._cache.save_overload.__name__ == "guarded_save"
