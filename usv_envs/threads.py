"""How the threaded kernels deal envs out to numba's threads.

A threaded kernel loops in parallel over contiguous chunks of envs and runs the serial
kernel on each chunk: the same numbers as the serial kernel, from the same compilation.
"""

from __future__ import annotations

from usv_envs.numba_ext import inline_jitable

# The threaded features' chunks: enough to balance dozens of threads, few enough that a
# chunk's call costs nothing next to its work. The physics kernel takes one chunk per thread
# instead (simulator._advance_parallel): each of its calls unpacks the parameters and cuts
# the views.
THREAD_CHUNKS = 64


@inline_jitable
def chunk_bounds(c: int, n_envs: int, n_chunks: int) -> tuple[int, int]:
    """Envs lo .. hi - 1 of chunk c of n_chunks (sizes differ by at most one)."""
    return c * n_envs // n_chunks, (c + 1) * n_envs // n_chunks
