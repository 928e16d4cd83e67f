"""An install whose package directory cannot hold numba's cache (a system site-packages)
still compiles each kernel once: the kernels cache in the user's cache directory."""

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

import usv_envs

SCRIPT = """
import hashlib, json, numpy as np
from numba.core import event
import usv_envs
from usv_envs import formation_v0
with event.install_recorder("numba:compile") as compiled:
    env = formation_v0.parallel_env()
    env.reset(seed=0)
    for _ in range(3):
        obs, *_ = env.step({a: np.full(2, 0.1) for a in env.agents})
names = sorted({e.data["dispatcher"].py_func.__qualname__ for _, e in compiled.buffer})
digest = hashlib.sha256(obs["usv_0"].tobytes()).hexdigest()
print(json.dumps([usv_envs.__file__, digest, names]))
"""


def _unwritable_copy(root: Path) -> Path:
    """A copy of the package in which numba cannot make its in-tree cache: every
    ``__pycache__`` is a plain file (the tests may run as root, whom a read-only
    directory does not stop; numba's check of the directory fails on both alike)."""
    package = root / "usv_envs"
    shutil.copytree(
        Path(usv_envs.__file__).parent, package, ignore=shutil.ignore_patterns("__pycache__")
    )
    for directory in [package, *(d for d in package.rglob("*") if d.is_dir())]:
        (directory / "__pycache__").write_text("")
    return package


@pytest.mark.slow
def test_kernels_cache_in_the_user_cache_directory_when_the_package_cannot(tmp_path):
    package = _unwritable_copy(tmp_path / "site")
    env = {k: v for k, v in os.environ.items() if k not in ("NUMBA_CACHE_DIR", "PYTHONPATH")}
    env.update(
        PYTHONPATH=str(package.parent),
        XDG_CACHE_HOME=str(tmp_path / "user_cache"),
        PYTHONDONTWRITEBYTECODE="1",
        USV_ENVS_PLAIN_NUMBA="0",
        NUMBA_DISABLE_JIT="0",
    )
    runs = []
    for _ in range(2):
        out = subprocess.run(
            [sys.executable, "-c", SCRIPT],
            capture_output=True,
            text=True,
            timeout=600,
            env=env,
            cwd=tmp_path,  # not the checkout, whose usv_envs would come first
        )
        assert out.returncode == 0, out.stderr[-2000:]
        runs.append(json.loads(out.stdout.strip().splitlines()[-1]))
    (first_file, first_digest, first_compiled), (_, second_digest, second_compiled) = runs
    assert Path(first_file).parent == package
    assert first_compiled, "the cache started empty"
    assert second_compiled == [], f"compiled with a warm user cache: {second_compiled}"
    assert first_digest == second_digest
    assert any((tmp_path / "user_cache" / "numba").rglob("*.nbi"))


def test_the_cache_key_covers_every_module_of_every_layer(tmp_path):
    """Editing any module of the package (a law in usv_envs/model, the kernel in
    usv_envs/core, a term row) changes the stamp the compiled functions are cached under."""
    import shutil

    import usv_envs
    from usv_envs.jit.base import PACKAGE_ROOT, PACKAGE_STAMP, package_stamp

    root = Path(usv_envs.__file__).parent
    assert Path(PACKAGE_ROOT) == root and package_stamp() == PACKAGE_STAMP
    copy = tmp_path / "usv_envs"
    shutil.copytree(root, copy, ignore=shutil.ignore_patterns("__pycache__"))
    base = package_stamp(str(copy))
    assert base == PACKAGE_STAMP
    for module in ("model/actuators.py", "core/advance.py", "terms/rows.py", "__init__.py"):
        path = copy / module
        text = path.read_text()
        path.write_text(text + "\n# edited\n")
        assert package_stamp(str(copy)) != base, module
        path.write_text(text)
