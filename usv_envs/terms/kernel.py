"""Compiled backend of :mod:`usv_envs.terms.features`: observations, reward terms and
termination checks for all (env, vessel) pairs in one call, without temporaries.

The per-vessel work is the rows of :mod:`usv_envs.terms.tables`, each a compiled function of
:mod:`usv_envs.terms.rows`; the functions that call them in row order are generated
from the tables here (:func:`_observation_writer`, ...). :class:`usv_envs.terms.features.
Features` is the reference implementation (numpy); tests check that both agree.
"""

from __future__ import annotations

import inspect
import math

import numpy as np
from numba import prange
from numba.extending import register_jitable

from usv_envs.core.layout import THREAD_CHUNKS, chunk_bounds, generated_function
from usv_envs.jit.boundary import COUNTED, UNCOUNTED, inline_jitable, jit
from usv_envs.terms.rows import ENV_INPUTS, INPUT_NAMES, INPUTS, formation_cost
from usv_envs.terms.tables import FEATURE_FLAGS, OBSERVATIONS, OPTIONS, REWARDS, TERMINATIONS

_TRAILING = {"obs": ("b", "i", "o", "k"), "reward": ("b", "i", "w"), "end": ("b", "i")}


def _call(kind: str, r: int, row, last: str) -> str:
    """The call of row r's kernel: its inputs by name, then its fixed trailing arguments
    (``last`` replaces the final one)."""
    kernel = getattr(row.kernel, "py_func", row.kernel)  # a plain function without the JIT
    params = list(inspect.signature(kernel).parameters)
    trailing = _TRAILING[kind]
    if tuple(params[-len(trailing) :]) != trailing:
        raise ValueError(f"{row.kernel.__name__} must end with the parameters {trailing}")
    inputs = params[: -len(trailing)]
    unknown = sorted(set(inputs) - set(INPUT_NAMES) - set(ENV_INPUTS))
    if unknown:
        raise ValueError(f"{row.kernel.__name__} reads unknown inputs {unknown}")
    return f"{kind}{r}({', '.join([*inputs, *trailing[:-1], last])})"


def _jitable(name: str, lines: list[str], namespace: dict):
    source = "\n".join(lines) + "\n"
    # inline="never" (numba's default) keeps the decorator form when UNCOUNTED is empty.
    return register_jitable(inline="never", **UNCOUNTED)(
        generated_function(name, source, namespace)
    )


def _observation_lines(namespace: dict) -> list[str]:
    lines = []
    for r, row in enumerate(OBSERVATIONS):
        namespace[f"obs{r}"] = row.kernel
        call = f"k = {_call('obs', r, row, 'k')}"
        if row.option:
            lines += [f"if {OPTIONS[row.option][1]}:", f"    {call}"]
        else:
            lines.append(call)
    return lines


def _reward_lines(namespace: dict) -> list[str]:
    lines = []
    for r, row in enumerate(REWARDS):
        namespace[f"reward{r}"] = row.kernel
        lines.append(f"t[{r}] = {_call('reward', r, row, f'weights[{r}]')}")
    return lines


def _termination_lines(namespace: dict) -> list[str]:
    """code, who: the last row any vessel meets (code = row + 1) and the first vessel that
    meets it; (0, -1) when none does."""
    lines = ["code = 0", "who = -1"]
    for r, row in enumerate(TERMINATIONS):
        namespace[f"end{r}"] = row.kernel
        lines += [
            "for i in range(n):",
            f"    if {_call('end', r, row, 'i')}:",
            f"        code = {r + 1}",
            "        who = i",
            "        break",
        ]
    return lines


def _indented(lines: list[str], depth: int) -> list[str]:
    return [" " * (4 * depth) + line for line in lines]


def _inputs_gatherer():
    """``gather_inputs(state, actions, constants, cos_psi, sin_psi)``: the rows' inputs, in
    INPUTS order, from their declared sources."""
    sources = "".join(f"{source}, " for _, source, _ in INPUTS)
    source = (
        f"def gather_inputs(state, actions, constants, cos_psi, sin_psi):\n    return ({sources})\n"
    )
    # Copied into its caller (it returns arrays: compiled on its own without reference
    # counts, it would hand its counting caller references it never took).
    return inline_jitable(generated_function("gather_inputs", source, {}))


_gather_inputs = _inputs_gatherer()


def _batch_writer():
    """``features_of_envs(inputs, state, constants, lo, hi, obs, terms, reason, vessel)``:
    for each env b in lo .. hi - 1, the termination rows, then each vessel's observation
    rows into ``obs[b, i]`` and reward rows into ``terms[b, i]`` (with their sum last). One
    call per batch: a call per vessel, with these arguments, cost more than the rows."""
    namespace = {"math": math, "formation_cost": formation_cost}
    params = "inputs, state, constants, lo, hi, obs, terms, reason, vessel"
    head = f"def features_of_envs({params}):"
    env_lines = [
        "for i in range(n):",
        "    cos_psi[i] = math.cos(eta[b, i, 2])",
        "    sin_psi[i] = math.sin(eta[b, i, 2])",
        "team = 0.0",
        "for i in range(n):",
        "    team += formation_cost(ctrl, scales, b, i)",
        "team /= n",
        "theta_mean = 0.0",
        "for i in range(n):",
        "    theta_mean += theta[b, i]",
        "theta_mean /= n",
        "seg_b = seg[b]",
        "nseg_b = nseg[b]",
        *_termination_lines(namespace),
        "reason[b] = code",
        "vessel[b] = who",
        "terminated = code > 0",
        "for i in range(n):",
        "    o = obs[b, i]",
        "    t = terms[b, i]",
        "    k = 0",
        *_indented(_observation_lines(namespace), 1),
        *_indented(_reward_lines(namespace), 1),
        "    total = 0.0",
        "    for m in range(n_terms):",
        "        total += t[m]",
        "    t[n_terms] = total",
    ]
    lines = [
        head,
        f"    {', '.join(INPUT_NAMES)} = inputs",
        "    seg = state.segments",
        "    nseg = state.n_segments",
        "    weights = constants.weights",
        *(f"    {flag} = constants.{flag}" for flag in FEATURE_FLAGS),
        "    n = eta.shape[1]",
        "    n_terms = terms.shape[2] - 1",
        "    for b in range(lo, hi):",
        *_indented(env_lines, 2),
    ]
    return _jitable("features_of_envs", lines, namespace)


_features_of_envs = _batch_writer()
# What the generated functions call, in order: part of compute_features' closure, so that
# numba's disk cache (keyed by a function's code and closure) keeps one compilation per table.
# One string: a tuple of strings is a value compiled code builds, counts references of and
# frees at every call (a third of compute_features' own code).
_TABLE_KEY = " ".join(
    f"{row.kernel.__name__}:{getattr(row, 'option', '')}"
    for row in (*OBSERVATIONS, *REWARDS, *TERMINATIONS)
)


def _compiled_features(table_key: str):
    def compute_features(state, actions, constants, outputs, lo, hi):  # pragma: no cover
        """Features of envs lo .. hi - 1 of the batch, into ``outputs`` = (obs (B, N, D)
        float32, terms (B, N, T + 1) (last column: total), reason (B,), vessel (B,)). The
        bounds are int64 from Python and from the fused step alike: one compilation serves
        both (a literal bound would compile another).

        ``state`` a :class:`~usv_envs.terms.rows.FeatureState`, ``actions`` a
        :class:`~usv_envs.terms.rows.FeatureActions` and ``constants`` the
        :class:`~usv_envs.terms.tables.FeatureConstants` (``Features.constants``); the rows
        read them by name (``terms.rows.INPUTS``).
        """
        obs, terms, reason, vessel = outputs
        _ = table_key  # read here, so that it is part of the closure (see above)
        n = state.eta.shape[1]
        cos_psi = np.empty(n)  # each vessel's heading, once per env (neighbours reuse it)
        sin_psi = np.empty(n)
        inputs = _gather_inputs(state, actions, constants, cos_psi, sin_psi)
        _features_of_envs(inputs, state, constants, lo, hi, obs, terms, reason, vessel)

    return jit(**COUNTED)(compute_features)


compute_features = _compiled_features(_TABLE_KEY)


@jit(parallel=True, **COUNTED)
def compute_features_parallel(state, actions, constants, outputs):  # pragma: no cover
    """:func:`compute_features` of every env on numba's threads, over chunks of envs
    (usv_envs.core.layout): the same numbers, for the threaded vector env (where the serial
    features took a seventh of a step). A parallel compilation of the body itself took 35 s
    more on a cold cache."""
    n_envs = state.eta.shape[0]
    n_chunks = min(n_envs, THREAD_CHUNKS)
    for c in prange(n_chunks):
        lo, hi = chunk_bounds(c, n_envs, n_chunks)
        compute_features(state, actions, constants, outputs, lo, hi)
