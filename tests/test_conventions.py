"""Info conventions the frameworks rely on: numeric values (numpy scalars and arrays) and
integer termination codes with an exported name table."""

import gymnasium
import numpy as np
import pytest

import usv_envs
from usv_envs import TERMINATION_REASONS, formation_v0, termination_reason


def _assert_numeric(info):
    for key, value in info.items():
        assert isinstance(value, np.generic | np.ndarray), (key, type(value))
        assert value.dtype.kind in "fiu", (key, value.dtype)


@pytest.mark.parametrize("diagnostics", [True, False])
def test_parallel_env_infos_are_numpy_numbers(diagnostics):
    env = formation_v0.parallel_env(scenario="random", corridor=15.0, diagnostics=diagnostics)
    _, infos = env.reset(seed=3)
    for info in infos.values():
        _assert_numeric(info)
    codes = set()
    for _ in range(300):
        _, _, terms, _, infos = env.step({a: np.ones(2) for a in env.agents})
        for info in infos.values():
            _assert_numeric(info)
            assert isinstance(info["termination_reason"], np.int64)
            codes.add(int(info["termination_reason"]))
        if not env.agents:
            assert all(terms.values())
            by = infos["usv_0"]["terminated_by"]
            assert 0 <= by < len(env.possible_agents)
            break
    assert codes - {0}, "the corridor should have ended the episode"


@pytest.mark.parametrize("env_id", usv_envs.ENV_IDS)
def test_gymnasium_infos_are_numpy_numbers(env_id):
    env = gymnasium.make(env_id)
    _, info = env.reset(seed=0)
    info.pop("agents", None)
    _assert_numeric(info)
    _, _, _, _, info = env.step(env.action_space.sample())
    info.pop("agents", None)
    _assert_numeric(info)


def test_termination_reason_names_every_code():
    assert TERMINATION_REASONS[0] == ""
    assert [termination_reason(c) for c in range(len(TERMINATION_REASONS))] == list(
        TERMINATION_REASONS
    )
    assert termination_reason(np.int64(1)) == "corridor"
    for bad in (-1, len(TERMINATION_REASONS), True):
        with pytest.raises(ValueError, match="codes are"):
            termination_reason(bad)


def test_vector_env_codes_match_the_parallel_env():
    vec = usv_envs.FormationVectorEnv(2, corridor=20.0, action_mode="full", sea_state="calm")
    par = formation_v0.parallel_env(corridor=20.0, action_mode="full", sea_state="calm")
    vec.reset(seed=0)
    par.reset(seed=0)
    *_, vinfo = vec.step(np.zeros((2, 3, 2)))
    *_, pinfo = par.step({a: np.zeros(2) for a in par.agents})
    final = vinfo["final_info"]  # the ended episodes' (the top level has the new ones')
    assert final["termination_reason"].dtype == np.int64
    assert final["termination_reason"][0] == pinfo["usv_0"]["termination_reason"]
    assert final["terminated_by"][0] == pinfo["usv_0"]["terminated_by"]
    assert termination_reason(final["termination_reason"][0]) == "corridor"
    assert vinfo["termination_reason"][0] == 0 and vinfo["terminated_by"][0] == -1
