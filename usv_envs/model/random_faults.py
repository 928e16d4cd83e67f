"""Actuator faults drawn per episode: the ``faults`` key of ``randomize``
(docs/environment.md#domain-randomisation).

``{"probability": p, "onset": (lo, hi), "thrust_effectiveness": (lo, hi), ...}``: at each
reset every vessel, in order, has a fault with probability p; a faulted vessel draws its
onset [s] and each magnitude key's value uniformly from its range, in the order of
:data:`DRAWN_KEYS`, from the env's generator. A vessel without a drawn fault keeps what
``actuator_faults`` sets.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from usv_envs.model.conditions import BY_NAME, FAULT_KEYS, STUCK_KEYS, faults_of

# The keys a drawn fault can have, besides probability and onset: the magnitudes, and the
# end, period and duty of an intermittent fault.
DRAWN_KEYS = tuple(key for key in FAULT_KEYS if key != "onset")
_EXAMPLE = '{"probability": 0.3, "onset": (0.0, 100.0), "thrust_effectiveness": (0.2, 0.8)}'


def check_fault_draws(check: Any, name: str, spec: Any) -> None:
    """``spec`` (``randomize["faults"]``): a mapping with a probability in [0, 1], an onset
    range and magnitude ranges within their conditions' bounds."""
    if not isinstance(spec, Mapping):
        check.fail(name, f"faults must be a mapping, e.g. {_EXAMPLE}")
    probability = check.plain(spec.get("probability"))
    if isinstance(probability, bool) or not isinstance(probability, int | float):
        check.fail(name, "faults needs a probability in [0, 1]")
    if not 0.0 <= probability <= 1.0:
        check.fail(name, "faults: probability must be in [0, 1]")
    for key, bounds in spec.items():
        if key == "probability":
            continue
        if key not in FAULT_KEYS:
            keys = ["probability", *FAULT_KEYS]
            check.fail(name, f"faults: unknown key {check.short_repr(key)}; keys: {keys}")
        row = BY_NAME[FAULT_KEYS[key][0]]
        check.entry_range(name, f"faults: {key}", bounds, row.low, row.high)


def drawn_fault_names(spec: Mapping[str, Any]) -> set[str]:
    """The conditions a ``faults`` spec draws."""
    names = {FAULT_KEYS[key][0] for key in spec if key in FAULT_KEYS}
    names |= {"fault_onset"} | ({"stuck"} if set(STUCK_KEYS) & spec.keys() else set())
    return names


def drawn_faults(cfg: Any, spec: Mapping[str, Any], rng: np.random.Generator) -> dict:
    """The fault conditions of one episode: ``cfg.actuator_faults``, with the vessels that
    draw a fault (probability ``spec["probability"]`` each) replaced by their draws."""
    values = faults_of(cfg.actuator_faults, cfg.n_vessels)
    for i in range(cfg.n_vessels):
        if rng.random() >= spec["probability"]:
            continue
        for name in values:  # a drawn fault replaces the argument's
            values[name][i] = BY_NAME[name].default
        onset = spec.get("onset", (0.0, 0.0))
        values["fault_onset"][i, 0] = rng.uniform(*onset)
        for key in DRAWN_KEYS:
            if key not in spec:
                continue
            name, column = FAULT_KEYS[key]
            values[name][i, column] = rng.uniform(*spec[key])
            if key in STUCK_KEYS:
                values["stuck"][i, column] = 1.0
    return values
