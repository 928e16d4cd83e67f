"""Which package files (and functions, and their lines) one warm env step enters.

    python -m benchmarks.step_files

Traces a `FormationParallelEnv.step` with numba's JIT off (so that the compiled kernels run as
the Python they are written in) for three configurations (residual, full, `diagnostics=False`)
and prints, per file, the functions the step calls and their source lines, each file put in
one of three kinds: laws (the model and the closed-loop physics), term rows (the compiled
observation, reward and termination functions) and plumbing (everything else). Code that
`usv_envs.core.layout` generates from a declaration counts to that file.
"""

from __future__ import annotations

import os
import subprocess
import sys
from collections import defaultdict

LAWS = ("model/", "core/advance.py", "core/closed_loop.py")
TERM_ROWS = ("terms/rows.py",)
CONFIGS = ({}, {"action_mode": "full"}, {"diagnostics": False})


def kind(path: str) -> str:
    if path.startswith(LAWS):
        return "law"
    if path.startswith(TERM_ROWS):
        return "term rows"
    return "plumbing"


def trace(**kwargs) -> dict[str, dict[str, int]]:
    """{file: {function: source lines}} of one warm step of an env built with ``kwargs``."""
    import numpy as np

    from usv_envs.envs.formation import FormationParallelEnv

    env = FormationParallelEnv(**kwargs)
    env.reset(seed=0)
    action = {agent: np.zeros(2, np.float32) for agent in env.agents}
    for _ in range(3):
        env.step(action)
    seen: dict[str, dict[str, int]] = defaultdict(dict)

    def profile(frame, event, arg):
        if event != "call":
            return
        code = frame.f_code
        name = code.co_filename
        if name.startswith("<usv_envs.core.layout"):
            path = "core/layout.py"  # generated from a declaration there
        elif "/usv_envs/" in name:
            path = name.split("/usv_envs/", 1)[1]
        else:
            return
        lines = {line for _, _, line in code.co_lines() if line is not None}
        seen[path][code.co_name] = len(lines)

    sys.setprofile(profile)
    env.step(action)
    sys.setprofile(None)
    return seen


def report() -> None:
    for kwargs in CONFIGS:
        seen = trace(**kwargs)
        by_kind: dict[str, list[str]] = defaultdict(list)
        for path in seen:
            by_kind[kind(path)].append(path)
        functions = sum(len(f) for f in seen.values())
        lines = sum(sum(f.values()) for f in seen.values())
        print(f"{kwargs or 'defaults'}: {len(seen)} files, {functions} functions, {lines} lines")
        for name in ("plumbing", "law", "term rows"):
            print(f"  {name}: {len(by_kind[name])} files")
            for path in by_kind[name]:
                fns = seen[path]
                print(f"    {path} ({sum(fns.values())} lines): {', '.join(sorted(fns))}")


if __name__ == "__main__":
    if os.environ.get("NUMBA_DISABLE_JIT") != "1":  # numba reads it at import: run again
        env = {**os.environ, "NUMBA_DISABLE_JIT": "1"}
        sys.exit(subprocess.call([sys.executable, "-m", "benchmarks.step_files"], env=env))
    report()
