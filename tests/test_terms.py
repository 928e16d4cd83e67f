"""The declared term tables (usv_envs.terms.tables) are the ones both backends compute."""

from __future__ import annotations

import numpy as np
import pytest

from usv_envs import FormationVectorEnv
from usv_envs.model.control import C
from usv_envs.terms.features import Features
from usv_envs.terms.tables import (
    OBSERVATIONS,
    REWARD_TERMS,
    TERMINATION_REASONS,
    TERMINATIONS,
    observation_names,
)

# A state that meets each condition on vessel 1 (and none of the later ones).
_TRIGGERS = {
    "corridor": lambda st: st.ctrl.__setitem__((0, 1, C["y_e"]), 30.0),
    "spin_out": lambda st: st.nu.__setitem__((0, 1, 2), 2.0),
    "overspeed": lambda st: st.nu.__setitem__((0, 1, 0), 30.0),
    "non_finite": lambda st: st.mu.__setitem__((0, 1, 1), np.nan),
}


def test_every_termination_row_has_a_trigger():
    assert set(_TRIGGERS) == {row.name for row in TERMINATIONS}


@pytest.mark.parametrize("backend", ["numba", "numpy"])
@pytest.mark.parametrize("name", list(_TRIGGERS))
def test_each_termination_row_reports_its_code(backend, name):
    env = FormationVectorEnv(1, corridor=20.0)
    env.reset(seed=0)
    _TRIGGERS[name](env.sim.state)
    features = Features(env.cfg, 1, backend=backend)
    _, terms, terminated, reason, vessel = features.compute(env.sim, np.zeros((1, 3, 2)))
    assert terminated[0] and reason[0] == TERMINATION_REASONS.index(name) and vessel[0] == 1
    assert terms[0, 0, REWARD_TERMS.index("termination")] == -env.cfg.termination_penalty


def test_observation_rows_cover_every_option():
    env = FormationVectorEnv(
        1,
        observe_coordination=True,
        observe_disturbance_estimate=True,
        observe_weather=True,
        lookahead=(0.0, 50.0),
    )
    names = observation_names(env.cfg)
    assert names == env.observation_names and len(names) == env.obs_dim
    for row in OBSERVATIONS:  # every row is present here, its entries in row order
        first = row.entries[0].format(d="0", k=1)
        assert first in names, row


def test_row_functions_are_called_with_the_inputs_they_name():
    from numba import njit

    from usv_envs.terms import kernel as features_kernel
    from usv_envs.terms.tables import ObservationRow

    @njit
    def reads_unknown(gusts, b, i, o, k):  # pragma: no cover - not compiled
        return k

    @njit
    def bad_tail(ctrl, b, i):  # pragma: no cover - not compiled
        return 0.0

    with pytest.raises(ValueError, match=r"unknown inputs \['gusts'\]"):
        features_kernel._call("obs", 0, ObservationRow(("w",), "", "", reads_unknown), "k")
    with pytest.raises(ValueError, match=r"must end with the parameters"):
        features_kernel._call("obs", 0, ObservationRow(("w",), "", "", bad_tail), "k")
    call = features_kernel._call("obs", 3, OBSERVATIONS[0], "k")
    assert call == "obs3(ctrl, scales, lim, b, i, o, k)"
