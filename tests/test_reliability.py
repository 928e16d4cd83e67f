"""Determinism across processes, RNG independence, and a short soak."""

import subprocess
import sys

import numpy as np
import pytest

from baselines.soak import soak
from usv_envs import FormationVectorEnv, formation_v0

HASH_SCRIPT = """
import hashlib, numpy as np
from usv_envs import formation_v0
env = formation_v0.parallel_env(scenario="random", action_mode="residual")
obs, _ = env.reset(seed=2024)
rng = np.random.default_rng(0)
h = hashlib.sha256()
for k in range(10_000):
    if not env.agents:
        obs, _ = env.reset()
    obs, rew, *_ = env.step({a: rng.uniform(-1, 1, 2) for a in env.agents})
    for a in sorted(obs):
        h.update(obs[a].tobytes()); h.update(np.float64(rew[a]).tobytes())
print(h.hexdigest())
"""


@pytest.mark.slow
def test_10000_step_rollout_hashes_the_same_in_two_fresh_processes():
    digests = [
        subprocess.run(
            [sys.executable, "-c", HASH_SCRIPT],
            capture_output=True,
            text=True,
            timeout=300,
            check=True,
        ).stdout.strip()
        for _ in range(2)
    ]
    assert len(digests[0]) == 64 and digests[0] == digests[1]


def test_rng_streams_are_independent_per_vessel_and_sub_env():
    env = FormationVectorEnv(3, scenario="random")
    env.reset(seed=[7, 7, 8])
    sea = env.sim.state.sea
    np.testing.assert_array_equal(sea[0], sea[1])  # same seed, same sub-env stream
    assert not np.allclose(sea[0], sea[2])
    assert not np.allclose(sea[0, 0], sea[0, 1])  # vessels draw their own sea
    single = formation_v0.parallel_env(scenario="random")
    single.reset(seed=8)
    np.testing.assert_array_equal(single.sim.state.sea[0], sea[2])


def test_short_soak_on_rough_seas_with_random_actions():
    result = soak(120_000, num_envs=64, sea_scale=5.0, seed=3)
    assert result["non_finite_observations"] == 0
    assert result["non_finite_rewards"] == 0
    assert result["terminations_without_reason"] == 0
    assert sum(result["terminations"].values()) > 0  # random torque does spin vessels out


@pytest.mark.train
@pytest.mark.slow
def test_gymnasium_envs_run_in_sb3_subprocesses():
    import gymnasium
    from stable_baselines3.common.vec_env import SubprocVecEnv

    def make(seed):
        def thunk():
            env = gymnasium.make("usv_envs:USVFormation-v0", scenario="random", max_cycles=20)
            env.reset(seed=seed)
            return env

        return thunk

    venv = SubprocVecEnv([make(0), make(1)], start_method="fork")
    try:
        venv.seed(5)
        obs = venv.reset()
        assert obs.shape == (2, venv.observation_space.shape[0])
        for _ in range(25):  # crosses an episode end: auto-reset in the workers
            obs, rewards, _, _ = venv.step(np.zeros((2, 6), np.float32))
        assert np.all(np.isfinite(obs)) and np.all(np.isfinite(rewards))
    finally:
        venv.close()


def test_random_starts_project_onto_the_start_of_the_path():
    """A global projection would start some vessels on a later leg that passes near the start
    (seeds 50006, 50011, 50118, 50169 and 50191 draw such paths): the vessel would then chase a
    structure point kilometres away. Every vessel must start near s = 0."""
    venv = FormationVectorEnv(200, scenario="random")
    venv.reset(seed=50000)
    theta = venv.sim.state.theta
    spread = venv.cfg.random_position_spread
    assert np.abs(theta).max() < 2 * spread + 50.0
    assert np.abs(venv.sim.ctrl("x_e")).max() < 5.0  # a true (local) projection


CACHE_SCRIPT = """
import sys, hashlib, json, numpy as np
from numba.core import event
from usv_envs import FormationVectorEnv
with event.install_recorder("numba:compile") as compiled:
    venv = FormationVectorEnv(4, scenario="random", num_threads=int(sys.argv[1]))
    venv.reset(seed=0)
    for _ in range(20):
        obs, *_ = venv.step(np.full((4, 3, 2), 0.1))
names = sorted({e.data["dispatcher"].py_func.__qualname__ for _, e in compiled.buffer})
print(json.dumps([hashlib.sha256(obs.tobytes()).hexdigest(), names]))
"""


@pytest.mark.slow
def test_serial_and_threaded_kernels_share_a_cold_cache_across_processes(tmp_path):
    """Each process after the first loads the kernels from numba's disk cache: once each
    thread count has run, a process compiles nothing (a kernel numba cannot cache compiles
    in every process). The serial and parallel kernels need cache files of their own:
    sharing one, the threaded kernel compiled first fails on a cold cache, then the serial
    kernel crashes and the threaded one runs serially."""
    import json
    import os

    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path)}
    digests, compiled = [], []
    for threads in (2, 1, 2, 1):
        out = subprocess.run(
            [sys.executable, "-c", CACHE_SCRIPT, str(threads)],
            capture_output=True,
            text=True,
            timeout=600,
            env=env,
        )
        assert out.returncode == 0, f"{threads} threads: {out.stderr[-2000:]}"
        digest, names = json.loads(out.stdout.strip().splitlines()[-1])
        digests.append(digest)
        compiled.append(names)
    assert len(digests[0]) == 64 and len(set(digests)) == 1
    assert compiled[0] and compiled[1], "the cache started empty"
    assert compiled[2:] == [[], []], f"compiled with a warm cache: {compiled[2:]}"


def test_borrowed_block_is_the_reshaped_slice_compiled_and_in_python():
    """borrowed_block builds its compiled view from the data pointer: the same entries,
    shape and C strides as the Python slice-and-reshape, and writes land in the buffer."""
    from numba import njit

    from usv_envs.core.layout import borrowed_block

    @njit
    def cut_and_mark(buf):
        a = borrowed_block(buf, 3, (2, 3, 4))
        b = borrowed_block(buf, 27, (5,))
        b[4] = -1.0
        return a.sum(), a[1, 2, 3], a.strides[0], a.strides[1], b[0]

    buf = np.arange(40.0)
    expected = buf[3:27].reshape(2, 3, 4)
    total, last, s0, s1, first = cut_and_mark(buf)
    assert (total, last, first) == (expected.sum(), expected[1, 2, 3], 27.0)
    assert (s0, s1) == expected.strides[:2]
    assert buf[31] == -1.0
    np.testing.assert_array_equal(borrowed_block(buf, 3, (2, 3, 4)), expected)


def test_an_inlined_law_runs_in_compiled_callers_and_from_python():
    """An @inlined law has no Python wrapper of its own: compiled callers inline it, and a
    call from Python goes to its wrapped twin; both give the Python function's numbers."""
    from numba import njit

    from usv_envs.jit.boundary import FAST
    from usv_envs.model.paths import wrap

    @njit
    def wrap_all(angles, out):
        for k in range(angles.shape[0]):
            out[k] = wrap(angles[k])

    angles = np.linspace(-20.0, 20.0, 101)
    compiled = np.empty_like(angles)
    wrap_all(angles, compiled)
    from_python = np.array([wrap(a) for a in angles])
    plain = np.array([getattr(wrap, "py_func", wrap)(a) for a in angles])
    np.testing.assert_array_equal(compiled, plain)
    np.testing.assert_array_equal(from_python, plain)
    if FAST:
        assert not wrap.targetoptions.get("inline")  # LLVM inlines it, not numba's IR pass
        assert wrap.targetoptions["no_cpython_wrapper"] and wrap._python_twin is not None


def test_an_inline_jitable_helper_is_only_inlined_and_plain_to_python():
    """An @inline_jitable helper is copied into each compiled caller and never compiled on
    its own; Python calls the function as it is. Both give the function's numbers."""
    from numba import njit

    from usv_envs.jit.boundary import FAST, inline_jitable

    def halves(total, k):
        return total // 2 + k, total - total // 2

    helper = inline_jitable(halves)

    @njit
    def caller(total):
        return helper(total, 1)

    assert caller(7) == halves(7, 1) == helper(7, 1) == (4, 4)
    if FAST:
        assert helper.targetoptions["inline"] == "always"
        assert helper.signatures == []  # inlined into caller, not compiled for Python


def _holds_a_reference(numba_type) -> bool:
    from numba.core.registry import cpu_target

    return cpu_target.target_context.data_model_manager[numba_type].has_nrt_meminfo()


def test_kernels_that_count_no_references_return_and_take_nothing_counted():
    """A @kernel is compiled without numba's reference counts: what it returns must hold no
    reference (numba could not give Python an array without one), and it must take no
    Generator (unboxing one counts a reference that nothing would release)."""
    from numba.core import types

    from usv_envs.jit.boundary import FAST, KERNELS

    if not KERNELS:
        pytest.skip("NUMBA_DISABLE_JIT: no compiled kernels")
    env = formation_v0.parallel_env(action_mode="residual")
    env.reset(seed=0)
    env.step({a: np.zeros(2) for a in env.agents})
    vec = FormationVectorEnv(2)
    vec.reset(seed=0)
    vec.step(np.zeros((2, 3, 2)))
    compiled = [k for k in KERNELS if k.signatures]
    # Kernels that only compiled callers call have signatures only after a cold compile.
    assert {"env_step", "_advance_range"} <= {k.py_func.__name__ for k in compiled}
    for k in compiled:
        assert k.targetoptions.get("_nrt", True) is not FAST
        for cres in k.overloads.values():
            signature = cres.signature
            assert not _holds_a_reference(signature.return_type), k.py_func.__name__
            generators = [
                a for a in signature.args if isinstance(a, types.NumPyRandomGeneratorType)
            ]
            assert not generators, k.py_func.__name__


def test_every_compiled_function_sets_whether_it_counts_references():
    """numba compiles a function that leaves reference counting unset with the setting of its
    first compiled caller: which one that is would depend on the order of calls. None builds
    numba's C wrapper (nothing calls one)."""
    import gc

    from numba.core.registry import CPUDispatcher

    from usv_envs.jit import boundary as numba_ext

    if not numba_ext.FAST:
        pytest.skip("only the fast internals switch reference counting off")
    from usv_envs.jit.fast import InlineJitable

    env = formation_v0.parallel_env(action_mode="residual")
    env.reset(seed=0)
    env.step({a: np.zeros(2) for a in env.agents})
    ours = [
        d
        for d in gc.get_objects()
        if issubclass(type(d), CPUDispatcher)  # type(): gc also holds dead weak proxies
        and str(d.py_func.__module__).startswith("usv_envs")
        and not issubclass(type(d), InlineJitable)
        and d.targetoptions.get("inline", "never") == "never"
    ]
    assert len(ours) > 20
    unset = [d.py_func.__qualname__ for d in ours if "_nrt" not in d.targetoptions]
    assert unset == []
    wrapped = [d.py_func.__qualname__ for d in ours if not d.targetoptions.get("no_cfunc_wrapper")]
    assert wrapped == []


NRT_SCRIPT = """
import json, numpy as np
from numba.core.runtime import rtsys
from usv_envs import FormationVectorEnv, formation_v0

def live():
    s = rtsys.get_allocation_stats()
    return [s.alloc - s.free, s.mi_alloc - s.mi_free]

env = formation_v0.parallel_env(scenario="random", action_mode="residual")
vec = FormationVectorEnv(3, scenario="random")
rng = np.random.default_rng(0)
def run(n):
    for k in range(n):
        if not env.agents or k % 50 == 0:
            env.reset(seed=k)
        env.step({a: rng.uniform(-1, 1, 2) for a in env.agents})
        vec.step(rng.uniform(-1, 1, (3, 3, 2)))
vec.reset(seed=0)
run(20)
before = live()
run(300)
print(json.dumps([before, live()]))
"""


@pytest.mark.slow
def test_steps_and_resets_leave_no_compiled_allocation_behind():
    """numba's allocation counts (NUMBA_NRT_STATS) are unchanged over 300 steps and resets
    of both envs: mixing kernels with and without reference counts leaks nothing."""
    import json
    import os

    from numba.core import config

    if config.DISABLE_JIT:
        pytest.skip("NUMBA_DISABLE_JIT: nothing compiled allocates")
    out = subprocess.run(
        [sys.executable, "-c", NRT_SCRIPT],
        capture_output=True,
        text=True,
        timeout=600,
        env={**os.environ, "NUMBA_NRT_STATS": "1"},
    )
    assert out.returncode == 0, out.stderr[-3000:]
    before, after = json.loads(out.stdout.strip().splitlines()[-1])
    assert after == before


def test_a_path_gives_its_kernels_one_array_type():
    """Users see a read-only segment table; the kernels get a writable array with the same
    numbers (numba types a read-only array apart, and each path law compiled twice)."""
    from usv_envs.model.paths import Path

    path = Path.from_pieces((0.0, 0.0), 0.0, [(10.0, 0.0), (5.0, 0.1)])
    assert not path.table.flags.writeable
    with pytest.raises(ValueError):
        path.table[0, 0] = 1.0
    kernel_table = path._table
    assert kernel_table.flags.writeable and np.shares_memory(kernel_table, path.table)
    np.testing.assert_array_equal(kernel_table, path.table)
    assert path.evaluate(12.0)["x"] == pytest.approx(path.evaluate(np.array([12.0]))["x"][0])


def test_state_fields_tile_the_kernel_buffer_and_copies_keep_it():
    """The kernels see a SimState as one buffer (core.state.state_views): every float field
    is a view of it, the fields cover it exactly once, and a copy is a new buffer with the
    same layout."""
    from usv_envs.core.state import SimState, state_size

    st = SimState.empty(3, 4, 5)
    floats = [name for name in SimState._fields if name not in ("n_segments", "buf")]
    assert sum(getattr(st, name).size for name in floats) == st.buf.size == state_size(3, 4, 5)
    for k, name in enumerate(floats):
        view = getattr(st, name)
        assert view.base is st.buf and view.flags.c_contiguous
        view[...] = k + 1.0
    assert np.all(st.buf > 0)  # every entry belongs to some field
    for k, name in enumerate(floats):  # ... and to only one
        assert np.all(getattr(st, name) == k + 1.0), name
    clone = st.copy()
    assert clone.buf is not st.buf and clone.eta.base is clone.buf
    np.testing.assert_array_equal(clone.buf, st.buf)
    clone.eta[0, 0, 0] = -1.0
    assert clone.buf[0] == -1.0 and st.buf[0] == 1.0
