"""The batched vector env agrees exactly with single envs and validates its input."""

import numpy as np
import pytest

from usv_envs import FormationVectorEnv, formation_v0

# The conditions away from their defaults: the exactness tests run with and without them.
CONDITIONS_ON = {
    "observe_weather": True,  # the sensors of the weather (an observation option)
    "sea_state": 4,
    "wind_speed": 12.0,
    "wind_direction": 200.0,
    "wind_gusts": {"intensity": 0.2, "time_constant": 5.0},
    "current_variation": {"speed_std": 0.2, "direction_std": 20.0, "time_constant": 30.0},
    "randomize": {"mass_factor": (0.8, 1.2), "damping_factor": (0.9, 1.1), "wind_speed": (5, 15)},
    "current_speed": 0.8,
    "current_direction": 60.0,
    "actuator_faults": {
        "usv_0": {"thrust_effectiveness": 0.6, "torque_effectiveness": 0.8},
        "usv_1": {"thrust_bias": 300.0, "torque_saturation": 0.5, "onset": 1.0},
        "usv_2": {"thrust_stuck_at": 3000.0, "period": 0.6, "duty": 0.5, "end": 4.0},
    },
}
CONDITIONS = pytest.mark.parametrize("conditions", [{}, CONDITIONS_ON], ids=["default", "on"])


def _for_vessels(conditions: dict, n_vessels: int) -> dict:
    """``conditions`` with the faults of the vessels an env of ``n_vessels`` has."""
    faults = conditions.get("actuator_faults")
    if faults is None:
        return conditions
    kept = {a: f for a, f in faults.items() if int(a.removeprefix("usv_")) < n_vessels}
    return {**conditions, "actuator_faults": kept}


def _single_rollout(kwargs, seed, actions):
    env = formation_v0.parallel_env(**kwargs)
    obs, _ = env.reset(seed=seed)
    out_obs, out_rew, out_done = [np.stack(list(obs.values()))], [], []
    for a in actions:
        if not env.agents:
            obs, _ = env.reset()
            out_obs[-1] = (out_obs[-1], np.stack(list(obs.values())))
        obs, rew, term, trunc, _ = env.step({ag: a[i] for i, ag in enumerate(env.agents)})
        out_obs.append(np.stack(list(obs.values())))
        out_rew.append(np.array(list(rew.values())))
        out_done.append(any(term.values()) or any(trunc.values()))
    return out_obs, np.array(out_rew), np.array(out_done)


@CONDITIONS
@pytest.mark.parametrize("mode", ["full", "residual"])
@pytest.mark.parametrize("scenario", ["paper", "random"])
def test_sub_envs_equal_single_envs_seeded_seed_plus_i(mode, scenario, conditions):
    kwargs = {"scenario": scenario, "action_mode": mode, "max_cycles": 25, **conditions}
    n_envs, n_steps = 3, 60
    actions = np.random.default_rng(1).uniform(-1, 1, size=(n_steps, n_envs, 3, 2)) * 0.5
    venv = FormationVectorEnv(n_envs, **kwargs)
    obs, _ = venv.reset(seed=100)
    v_obs, v_final, v_rew, v_done = [obs], [], [], []
    for k in range(n_steps):
        obs, rew, term, trunc, info = venv.step(actions[k])
        v_obs.append(obs)
        v_final.append(info.get("final_obs"))
        v_rew.append(rew)
        v_done.append(term | trunc)
    for b in range(n_envs):
        s_obs, s_rew, s_done = _single_rollout(kwargs, 100 + b, actions[:, b])
        np.testing.assert_array_equal(s_rew, np.array(v_rew)[:, b])
        np.testing.assert_array_equal(s_done, np.array(v_done)[:, b])
        np.testing.assert_array_equal(
            s_obs[0] if not isinstance(s_obs[0], tuple) else s_obs[0][0], v_obs[0][b]
        )
        for k in range(n_steps):
            single = s_obs[k + 1]
            if isinstance(single, tuple):  # episode ended here: final obs, then the reset obs
                np.testing.assert_array_equal(single[0], v_final[k][b])
                np.testing.assert_array_equal(single[1], v_obs[k + 1][b])
            else:
                np.testing.assert_array_equal(single, v_obs[k + 1][b])
    assert np.array(v_done).any()  # auto-reset was exercised


def test_batched_infos_and_spaces():
    venv = FormationVectorEnv(4, scenario="random")
    obs, info = venv.reset(seed=0)
    assert obs.shape == (4, 3, venv.obs_dim) and obs.dtype == np.float32
    assert venv.observation_space.contains(obs)
    obs, rew, term, trunc, info = venv.step(np.zeros((4, 3, 2), np.float32))
    assert rew.shape == (4, 3) and term.shape == (4,) and trunc.shape == (4,)
    assert info["formation_error"].shape == (4, 3) and info["tau"].shape == (4, 3, 2)
    total = sum(info[k] for k in info if k.startswith("reward_"))
    np.testing.assert_allclose(total, rew, atol=1e-12)


@pytest.mark.parametrize(
    ("actions", "message"),
    [
        (np.zeros((2, 3, 2)), r"shape \(4, 3, 2\)"),
        (np.zeros((4, 3)), r"shape \(4, 3, 2\)"),
        (np.full((4, 3, 2), np.nan), "env 0, agent usv_0"),
        ("go", "numeric"),
        (None, "numeric with shape .*got None"),
        (np.zeros((4, 3, 2), complex), "complex128"),
        (np.zeros((4, 3, 2)).astype(str), "real numbers only"),
        (np.ma.zeros((4, 3, 2)), "masked array"),
    ],
)
def test_bad_actions_raise_and_change_nothing(actions, message):
    venv = FormationVectorEnv(4, scenario="random")
    venv.reset(seed=0)
    before = {k: np.array(v) for k, v in venv.sim.state._asdict().items()}
    nan = isinstance(actions, np.ndarray) and actions.dtype == np.float64
    if nan and actions.shape == (4, 3, 2) and np.isnan(actions).all():
        actions = np.zeros((4, 3, 2))
        actions[2, 1, 0] = np.inf
        message = "env 2, agent usv_1"
    with pytest.raises(ValueError, match=message):
        venv.step(actions)
    for k, v in venv.sim.state._asdict().items():
        np.testing.assert_array_equal(before[k], v)


def test_actions_in_any_memory_layout_step_alike():
    """A Fortran-ordered or strided action array steps like its C-ordered copy (the
    compiled step needs C order; a Fortran-ordered copy once raised inside numba)."""
    actions = np.random.default_rng(3).uniform(-1, 1, size=(4, 3, 2)).astype(np.float32)
    layouts = {
        "C": actions,
        "Fortran": np.asfortranarray(actions),
        "transposed view": np.transpose(actions.transpose(2, 1, 0).copy(), (2, 1, 0)),
        "strided view": np.repeat(actions, 2, axis=2)[..., ::2],
    }
    results = {}
    for name, a in layouts.items():
        np.testing.assert_array_equal(a, actions)
        venv = FormationVectorEnv(4, scenario="random")
        venv.reset(seed=0)
        results[name] = venv.step(a)[:2]
    for name, (obs, rew) in results.items():
        np.testing.assert_array_equal(obs, results["C"][0], err_msg=name)
        np.testing.assert_array_equal(rew, results["C"][1], err_msg=name)


def test_seed_list_and_rng_independence():
    a = FormationVectorEnv(2, scenario="random")
    obs_a, _ = a.reset(seed=[5, 9])
    b = FormationVectorEnv(1, scenario="random")
    obs_b, _ = b.reset(seed=9)
    np.testing.assert_array_equal(obs_a[1], obs_b[0])
    assert not np.array_equal(obs_a[0], obs_a[1])
    with pytest.raises(ValueError, match="need 2 seeds"):
        a.reset(seed=[1, 2, 3])
    with pytest.raises(ValueError, match="num_envs"):
        FormationVectorEnv(0)


@pytest.mark.parametrize("mode", ["full", "residual"])
@pytest.mark.parametrize("n_vessels", [1, 3])
@pytest.mark.parametrize("coordination", [False, True])
@CONDITIONS
def test_numba_backend_agrees_with_the_numpy_reference(mode, n_vessels, coordination, conditions):
    kwargs = {
        **_for_vessels(conditions, n_vessels),
        "observe_coordination": coordination,
        "error_obs_scale": 5.0 if coordination else 50.0,
        "scenario": "random",
        "action_mode": mode,
        "n_vessels": n_vessels,
        "max_cycles": 30,
        "observe_disturbance_estimate": True,
        "w_team": 0.3,
        "w_action_rate": 0.5,
        "w_alive": 1.0,
    }
    fast = FormationVectorEnv(4, backend="numba", **kwargs)
    ref = FormationVectorEnv(4, backend="numpy", **kwargs)
    o1, _ = fast.reset(seed=3)
    o2, _ = ref.reset(seed=3)
    np.testing.assert_allclose(o1, o2, rtol=0, atol=1e-6)
    actions = np.random.default_rng(0).uniform(-1, 1, size=(80, 4, n_vessels, 2))
    actions[40:, 1] = 1.0  # drive one sub-env into a spin-out termination
    for a in actions:
        o1, r1, t1, _tr1, i1 = fast.step(a)
        o2, r2, t2, _tr2, i2 = ref.step(a)
        np.testing.assert_allclose(o1, o2, rtol=0, atol=1e-6)
        np.testing.assert_allclose(r1, r2, rtol=1e-12, atol=1e-12)
        np.testing.assert_array_equal(t1, t2)
        np.testing.assert_array_equal(i1["termination_reason"], i2["termination_reason"])
        np.testing.assert_array_equal(i1["terminated_by"], i2["terminated_by"])


@CONDITIONS
def test_threaded_kernel_agrees_with_the_serial_one(conditions):
    """Threads run the physics, the sea-noise refills and the features; every output of every
    step (auto-resets and several refills included) is the serial one, bit for bit."""
    kwargs = {"scenario": "random", "max_cycles": 25, **conditions}
    serial = FormationVectorEnv(6, **kwargs, num_threads=1)
    threaded = FormationVectorEnv(6, **kwargs, num_threads=2)
    assert threaded.sim.parallel and not serial.sim.parallel
    o1, _ = serial.reset(seed=5)
    o2, _ = threaded.reset(seed=5)
    np.testing.assert_array_equal(o1, o2)
    for a in np.random.default_rng(0).uniform(-1, 1, size=(60, 6, 3, 2)):
        out1, out2 = serial.step(a), threaded.step(a)
        for x, y in zip(out1[:4], out2[:4], strict=True):
            np.testing.assert_array_equal(x, y)
        _assert_same_infos(out1[4], out2[4])


def _assert_same_infos(a: dict, b: dict) -> None:
    assert a.keys() == b.keys()
    for key in a:
        if isinstance(a[key], dict):  # final_info
            _assert_same_infos(a[key], b[key])
        else:
            _assert_same(a[key], b[key], key)


def _assert_same(x, y, key: str = "") -> None:
    """Equal arrays, or equal object arrays of arrays and None (final_obs)."""
    if isinstance(x, np.ndarray) and x.dtype == np.dtype(object):
        assert x.shape == y.shape, key
        for u, v in zip(x, y, strict=True):
            assert (u is None) == (v is None), key
            if u is not None:
                np.testing.assert_array_equal(u, v, err_msg=key)
    else:
        np.testing.assert_array_equal(x, y, err_msg=key)


def test_threaded_refill_keeps_a_shared_generator_on_one_thread():
    """Envs that share one generator (a caller's choice in FormationSim) draw from it in env
    order, as serially: drawing it from two threads at once would race."""
    from usv_envs.core.sim import FormationSim, SimConfig
    from usv_envs.core.sim_config import paper_initial_state

    def run(num_threads):
        sim = FormationSim(SimConfig(), n_envs=4, num_threads=num_threads)
        shared = np.random.default_rng(3)
        rngs = [shared] * 4
        eta0, nu0 = paper_initial_state(3)
        sim.reset(rngs, np.stack([eta0] * 4), np.stack([nu0] * 4))
        for _ in range(40):
            sim.step(None, True, 5, rngs)
        return sim.state.eta.copy(), shared.bit_generator.state

    (eta1, state1), (eta2, state2) = run(1), run(2)
    np.testing.assert_array_equal(eta1, eta2)
    assert state1 == state2


@pytest.mark.parametrize("calls", [[1] * 120, [5] * 24, [7, 50, 3, 60], [120]])
def test_sea_noise_stream_does_not_depend_on_how_steps_are_grouped(calls):
    """Noise is drawn in chunks; any grouping of physics steps into calls (including one
    longer than a chunk) consumes the same stream and gives the same trajectory."""
    from usv_envs.core.sim import FormationSim, SimConfig
    from usv_envs.core.sim_config import paper_initial_state

    def run(groups):
        sim = FormationSim(SimConfig(), n_envs=2)
        rngs = [np.random.default_rng(4), np.random.default_rng(5)]
        eta0, nu0 = paper_initial_state(3)
        sim.reset(rngs, np.stack([eta0, eta0]), np.stack([nu0, nu0]))
        for n in groups:
            sim.step(None, True, n, rngs)
        return sim.state.eta.copy()

    assert sum(calls) == 120
    np.testing.assert_array_equal(run(calls), run([1] * 120))


@pytest.mark.parametrize("by_constructor", [False, True])
def test_step_without_diagnostics_returns_the_same_arrays_and_final_entries(by_constructor):
    kwargs = {"scenario": "random", "max_cycles": 7}
    full = FormationVectorEnv(3, **kwargs)
    lean = FormationVectorEnv(3, **kwargs, diagnostics=not by_constructor)
    full.reset(seed=4)
    _, reset_info = lean.reset(seed=4)
    assert ("cross_track_error" in reset_info) != by_constructor
    actions = np.random.default_rng(0).uniform(-1, 1, (16, 3, 3, 2))
    ended = 0
    for a in actions:
        out_full = full.step(a)
        out_lean = lean.step(a) if by_constructor else lean.step(a, diagnostics=False)
        for x, y in zip(out_full[:4], out_lean[:4], strict=True):
            np.testing.assert_array_equal(x, y)
        info, short = out_full[4], out_lean[4]
        assert set(short) >= {"termination_reason", "terminated_by", "_termination_reason"}
        assert "cross_track_error" not in short
        for key in ("termination_reason", "terminated_by", "_termination_reason"):
            np.testing.assert_array_equal(info[key], short[key])
        if "final_obs" in info:
            ended += 1
            np.testing.assert_array_equal(info["_final_obs"], short["_final_obs"])
            _assert_same(info["final_obs"], short["final_obs"])
            for key in ("termination_reason", "terminated_by", "formation_error"):
                np.testing.assert_array_equal(info["final_info"][key], short["final_info"][key])
    assert ended == 2
    assert "cross_track_error" in lean.step(actions[0], diagnostics=True)[4]


def _info_equal(a, b):
    assert a.keys() == b.keys()
    for key in a:
        if isinstance(a[key], dict):
            _info_equal(a[key], b[key])
        else:
            _assert_same(a[key], b[key], key)


@CONDITIONS
@pytest.mark.parametrize("mode", ["full", "residual"])
def test_one_call_step_equals_the_separate_calls(mode, conditions):
    """The serial numba step runs as one compiled call (usv_envs.envs.step); it must give
    exactly what the separate input, physics, energy, feature and info calls give."""
    kwargs = {"scenario": "random", "action_mode": mode, "max_cycles": 12, "w_action_rate": 0.5}
    kwargs.update(conditions)
    fused, split = FormationVectorEnv(3, **kwargs), FormationVectorEnv(3, **kwargs)
    assert fused._pipeline._fused
    split._pipeline._fused = False
    _info_equal(fused.reset(seed=8)[1], split.reset(seed=8)[1])
    actions = np.random.default_rng(2).uniform(-1, 1, (30, 3, 3, 2))
    actions[20:, 2] = 1.0  # a spin-out: termination inside the one call
    for k, a in enumerate(actions):
        diagnostics = k % 3 != 2
        out_f, out_s = fused.step(a, diagnostics), split.step(a, diagnostics)
        for x, y in zip(out_f[:4], out_s[:4], strict=True):
            np.testing.assert_array_equal(x, y)
        _info_equal(out_f[4], out_s[4])

    single, single_split = (formation_v0.parallel_env(**kwargs) for _ in range(2))
    single_split._pipeline._fused = False
    _info_equal(single.reset(seed=8)[1], single_split.reset(seed=8)[1])
    for a in actions[:, 0]:
        act = {agent: a[i] for i, agent in enumerate(single.possible_agents)}
        out_f, out_s = single.step(act), single_split.step(act)
        for x, y in zip(out_f, out_s, strict=True):
            _info_equal(x, y)
        if not single.agents:
            break


def test_step_constants_read_back_what_was_packed():
    """The fused step's packed constants give back the step's scalars and every field of
    the features' constants, by name and of its kind, whatever the options."""
    from usv_envs.envs import step
    from usv_envs.envs.formation import FormationParallelEnv

    env = FormationParallelEnv(observe_coordination=True, corridor=None, offset_frame="path")
    fc = env.features.constants
    packed = step.pack_step_constants(5, 0.05, True, 3, 7, 2.0, np.array([1.0, 2.0]), fc)
    *scalars, scale, features = step._step_constants(packed)
    assert scalars == [5, 0.05, True, 3, 7, 2.0]
    np.testing.assert_array_equal(scale, [1.0, 2.0])
    assert features._fields == fc._fields
    for name in fc._fields:
        np.testing.assert_array_equal(getattr(features, name), getattr(fc, name))
    assert features.observe_coord is True and features.observe_dist is False
    assert features.frame == 1 and features.corridor == -1.0
