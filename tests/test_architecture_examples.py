"""The worked examples of docs/architecture.md run as written, and do what they say."""

from __future__ import annotations

import re
from pathlib import Path
from types import SimpleNamespace

import numpy as np

import usv_envs
from usv_envs import Scenario, formation_v0

DOC = Path(__file__).resolve().parents[1] / "docs" / "architecture.md"


def _example(name: str, doc: Path = DOC) -> str:
    text = doc.read_text()
    match = re.search(
        rf"<!-- example:{name} -->\n```python\n(.*?)```\n<!-- /example -->", text, re.S
    )
    assert match, f"docs/{doc.name} has no example '{name}'"
    return match[1]


def test_conditions_example_draws_a_current_per_episode_and_faults_one_env(capsys):
    namespace: dict = {"__name__": "example"}
    exec(compile(_example("conditions"), str(DOC), "exec"), namespace)
    final, venv = namespace["final"], namespace["venv"]
    speeds = np.hypot(*np.moveaxis(final["current"][:, 0], -1, 0))
    assert np.all(speeds <= 1.0) and len(set(speeds.tolist())) == 4
    ratio = final["tau"][:, 1, 0] / final["tau_commanded"][:, 1, 0]
    np.testing.assert_allclose(ratio, [1.0, 1.0, 0.3, 1.0])
    assert not np.array_equal(venv.sim.state.current[:, 0], final["current"][:, 0, 0])
    assert "usv_1 thrust applied/commanded" in capsys.readouterr().out


def test_environment_conditions_example_runs(capsys):
    namespace: dict = {"__name__": "example"}
    doc = DOC.parent / "environment.md"
    exec(compile(_example("conditions", doc), str(doc), "exec"), namespace)
    np.testing.assert_allclose(namespace["infos"]["usv_1"]["current"], [0.0, 0.5], atol=1e-15)
    assert "[0.5 1. ]" in capsys.readouterr().out


def test_environment_weather_and_randomize_examples_run(capsys):
    doc = DOC.parent / "environment.md"
    namespace: dict = {"__name__": "example"}
    exec(compile(_example("weather", doc), str(doc), "exec"), namespace)
    info = namespace["info"]
    assert info["sea_state"].tolist() == [4.0] and np.all(info["wind_force"] != 0.0)
    namespace = {"__name__": "example"}
    exec(compile(_example("randomize", doc), str(doc), "exec"), namespace)
    codes = namespace["infos"]["sea_state"][:, 0, 0]
    assert set(codes.tolist()) <= {0.0, 1.0, 2.0, 3.0, 4.0, 5.0} and len(set(codes.tolist())) > 1
    assert "[" in capsys.readouterr().out


def test_custom_scenario_example_runs(capsys):
    namespace: dict = {"__name__": "example"}
    exec(compile(_example("scenario"), str(DOC), "exec"), namespace)
    env, venv = namespace["env"], namespace["venv"]
    assert env.cfg.scenario.name == "harbour"
    assert venv.num_envs == 8
    assert "formation error after 250 s" in capsys.readouterr().out


class Shifted(Scenario):
    """The default scenario hooks with the vessels shifted 30 m to the side."""

    def initial_state(self, cfg, sim_cfg, path, rng):
        eta0, nu0 = super().initial_state(cfg, sim_cfg, path, rng)
        eta0[:, 1] += 30.0 + rng.uniform(0.0, 1.0, cfg.n_vessels)
        return eta0, nu0


def test_a_custom_scenario_draws_the_same_episodes_in_every_env_kind():
    single = formation_v0.parallel_env(scenario=Shifted(), path="uturn")
    venv = usv_envs.FormationVectorEnv(3, scenario=Shifted(), path="uturn")
    vobs, _ = venv.reset(seed=7)
    obs, _ = single.reset(seed=8)  # sub-env 1 is seeded 7 + 1
    np.testing.assert_array_equal(np.stack(list(obs.values())), vobs[1])
    assert abs(single.sim.ctrl("y_e")[0, 0]) > 29.0  # the shift is what the vessels see
    for _ in range(5):
        obs, *_ = single.step({a: np.full(2, 0.1) for a in single.agents})
        vobs, *_ = venv.step(np.full((3, 3, 2), 0.1))
    np.testing.assert_array_equal(np.stack(list(obs.values())), vobs[1])


def test_builtin_scenarios_are_scenario_objects():
    for name, cls in (("paper", usv_envs.PaperScenario), ("random", usv_envs.RandomScenario)):
        cfg = formation_v0.parallel_env(scenario=name).cfg
        assert isinstance(cfg.scenario_object, cls) and cfg.scenario_object.name == name


def test_custom_terms_example_runs(capsys):
    namespace: dict = {"__name__": "example"}
    exec(compile(_example("terms"), str(DOC), "exec"), namespace)
    env, venv = namespace["env"], namespace["venv"]
    assert env.observation_names[-1] == "leader_distance"
    assert env.observation_space("usv_0").shape == (len(env.observation_names),)
    assert venv.single_observation_space.shape == (3, len(env.observation_names))
    assert capsys.readouterr().out.startswith("leader_distance ")
    assert env.termination_reasons[-1] == "collision"


def test_the_collision_example_flags_the_close_pair():
    namespace: dict = {"__name__": "example"}
    exec(compile(_example("terms"), str(DOC), "exec"), namespace)
    env = namespace["env"]
    state = env.sim.state
    state.eta[0, 2] = state.eta[0, 0] + [1.0, 0.0, 0.0]  # vessel 2 1 m off vessel 0,
    state.nu[0, 2] = state.nu[0, 0]  # on its heading, at its velocity
    ctx = SimpleNamespace(sim=env.sim)
    np.testing.assert_array_equal(namespace["too_close"](ctx), [[True, False, True]])
    *_, terminations, _, infos = env.step({a: np.zeros(2) for a in env.agents})
    assert all(terminations.values())
    assert env.termination_reasons[infos["usv_0"]["termination_reason"]] == "collision"
    assert infos["usv_0"]["terminated_by"] == 0
