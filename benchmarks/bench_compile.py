"""Start-up time of a fresh process: with an empty numba cache (compiling) and a warm one.

``python -m benchmarks.bench_compile [--repeat 2] [--plain]`` prints JSON. Each run is a new
Python process that imports ``usv_envs``, builds ``formation_v0.parallel_env()``, resets it
and takes one step, timing each part; ``cold`` runs use a fresh ``NUMBA_CACHE_DIR``, the
``warm`` run reuses the last cold run's cache. ``vector_cold`` does the same for a 4-env
``FormationVectorEnv`` on 2 threads (build and reset, then two steps). ``--plain`` measures
the plain numba fallback (``USV_ENVS_PLAIN_NUMBA=1``).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from typing import Any

_SINGLE = """
import json, time
t0 = time.perf_counter()
import numpy as np
from usv_envs import formation_v0
t1 = time.perf_counter()
env = formation_v0.parallel_env()
env.reset(seed=0)
t2 = time.perf_counter()
env.step({a: np.zeros(2) for a in env.agents})
t3 = time.perf_counter()
print(json.dumps({"import": t1 - t0, "reset": t2 - t1, "first_step": t3 - t2, "total": t3 - t0}))
"""

_VECTOR = """
import json, time
t0 = time.perf_counter()
import numpy as np
from usv_envs import FormationVectorEnv
env = FormationVectorEnv(4, num_threads=2)
env.reset(seed=0)
t1 = time.perf_counter()
for _ in range(2):
    env.step(np.zeros((4, 3, 2)))
t2 = time.perf_counter()
print(json.dumps({"import_build_reset": t1 - t0, "first_steps": t2 - t1, "total": t2 - t0}))
"""


def _run(script: str, cache: str, plain: bool) -> dict[str, float]:
    env = {**os.environ, "NUMBA_CACHE_DIR": cache, "USV_ENVS_PLAIN_NUMBA": "1" if plain else "0"}
    out = subprocess.run(
        [sys.executable, "-c", script], env=env, capture_output=True, text=True, check=True
    )
    times = json.loads(out.stdout.strip().splitlines()[-1])
    return {key: round(value, 2) for key, value in times.items()}


def main(argv: list[str] | None = None) -> dict[str, Any]:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=2, help="cold runs of each kind")
    parser.add_argument("--plain", action="store_true", help="the plain numba fallback")
    args = parser.parse_args(argv)
    result: dict[str, Any] = {"cold": [], "vector_cold": []}
    with tempfile.TemporaryDirectory() as root:
        for k in range(args.repeat):
            cache = os.path.join(root, f"single{k}")
            result["cold"].append(_run(_SINGLE, cache, args.plain))
        result["warm"] = _run(_SINGLE, cache, args.plain)
        for k in range(args.repeat):
            cache = os.path.join(root, f"vector{k}")
            result["vector_cold"].append(_run(_VECTOR, cache, args.plain))
    print(json.dumps(result, indent=1))
    return result


if __name__ == "__main__":
    main()
