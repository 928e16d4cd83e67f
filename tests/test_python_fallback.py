"""The fallbacks give the numbers of the compiled kernels: with NUMBA_DISABLE_JIT=1 the
kernels run as plain Python (for debugging), and with USV_ENVS_PLAIN_NUMBA=1 they are
compiled without numba's internals (usv_envs.jit.boundary)."""

from __future__ import annotations

import os
import subprocess
import sys

import numpy as np
import pytest

SCRIPT = """
import sys, numpy as np
from usv_envs import FormationVectorEnv, formation_v0
out = []
faults = {"usv_2": {"thrust_effectiveness": 0.5, "torque_effectiveness": 0.7},
          "usv_1": {"thrust_bias": 200.0, "torque_saturation": 0.6, "onset": 0.5,
                    "period": 0.4, "duty": 0.5, "end": 3.0}}
conditions = {"sea_state": 5, "current_speed": 0.7, "current_direction": 100.0,
              "actuator_faults": faults, "wind_speed": 9.0, "wind_direction": 30.0,
              "wind_gusts": {"intensity": 0.2, "time_constant": 4.0},
              "current_variation": {"speed_std": 0.1, "time_constant": 20.0}}
for kw in ({}, {"scenario": "random", "action_mode": "full"}, conditions):
    env = formation_v0.parallel_env(**kw)
    env.reset(seed=0)
    for k in range(20):
        o, r, *_ = env.step({a: np.full(2, 0.1 * ((k % 3) - 1)) for a in env.agents})
    out += [np.stack(list(o.values())).ravel(), np.array(list(r.values()))]
for threads in (1, 2):
    v = FormationVectorEnv(3, scenario="random", num_threads=threads, max_cycles=8, **conditions)
    v.reset(seed=1)
    for _ in range(12):  # an auto-reset included
        vo, vr, *_ = v.step(np.full((3, 3, 2), 0.2))
    out += [vo.ravel(), vr.ravel()]
np.save(sys.argv[1], np.concatenate(out))
"""


def _run(path, **variables: str) -> np.ndarray:
    env = {**os.environ, "NUMBA_DISABLE_JIT": "0", "USV_ENVS_PLAIN_NUMBA": "0", **variables}
    proc = subprocess.run(
        [sys.executable, "-c", SCRIPT, str(path)], capture_output=True, text=True, env=env
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    return np.load(path)


def test_envs_run_as_plain_python_with_the_compiled_numbers(tmp_path):
    compiled = _run(tmp_path / "jit.npy")
    python = _run(tmp_path / "python.npy", NUMBA_DISABLE_JIT="1")
    np.testing.assert_array_equal(python, compiled)


@pytest.mark.slow
def test_the_plain_numba_fallback_gives_the_compiled_numbers(tmp_path, request):
    compiled = _run(tmp_path / "jit.npy")
    # NUMBA_CACHE_DIR keeps the compilation out of the user's cache, in pytest's cache
    # folder: a second run of the suite finds the plain kernels compiled (the package's stamp
    # keys them, as it does the compiled ones), a first one compiles them all.
    cache = request.config.cache.mkdir("usv_envs_plain_numba")
    plain = _run(tmp_path / "plain.npy", USV_ENVS_PLAIN_NUMBA="1", NUMBA_CACHE_DIR=str(cache))
    np.testing.assert_array_equal(plain, compiled)
    assert any((cache / "usv_envs-plain").rglob("*.nbi")), "the plain kernels have their own cache"


TRIAL_FAILS = """
import sys, types, warnings
broken = types.ModuleType("usv_envs.jit.fast")
def trial():
    raise RuntimeError("a numba whose internals changed")
broken.trial = trial
sys.modules["usv_envs.jit.fast"] = broken  # what the boundary imports and tries
with warnings.catch_warnings(record=True) as caught:
    warnings.simplefilter("always")
    import usv_envs
from usv_envs.jit import boundary as numba_ext
from usv_envs.model.dynamics import steady_surge_speed
messages = [str(w.message) for w in caught if issubclass(w.category, RuntimeWarning)]
print(numba_ext.FAST, numba_ext.PLAIN, numba_ext.COMPILED_GENERATORS, numba_ext.UNCOUNTED)
print(messages)
print(round(steady_surge_speed(3400.0), 6), usv_envs.model.paths.wrap(7.0))
"""


def test_a_failed_trial_of_the_fast_internals_falls_back_with_a_warning(tmp_path):
    """The numba boundary chooses its mode by a trial build of the fast internals at import: any
    failure there (simulated here by a trial that raises) gives the plain fallback."""
    env = {**os.environ, "NUMBA_DISABLE_JIT": "0", "USV_ENVS_PLAIN_NUMBA": "0"}
    env["NUMBA_CACHE_DIR"] = str(tmp_path)
    proc = subprocess.run(
        [sys.executable, "-c", TRIAL_FAILS], capture_output=True, text=True, env=env
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    state, messages, numbers = proc.stdout.splitlines()
    assert state == "False True False {}"
    assert "cannot use numba's internals" in messages and "internals changed" in messages
    assert numbers.startswith("8.0") and float(numbers.split()[1]) == pytest.approx(0.716815, 1e-5)
