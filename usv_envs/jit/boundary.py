"""The numba boundary of usv_envs: the decorators every compiled function uses, the fast
internals when they pass their trial, and a plain fallback.

Speed-ups that depend on how numba lays out arrays and Generators in compiled code, and
compile-time savings that depend on how it builds, links and counts references in compiled
functions:

- ``fast_borrowed_block(buf, offset, shape)`` (:func:`usv_envs.core.layout.borrowed_block`
  uses it): a C-contiguous view of a flat buffer, built from
  its data pointer, without numba's slice and reshape (and without a reference count: it
  must not outlive the buffer, and the kernels use it only inside the call that received
  the buffer).
- ``generator_at(row)``: a numpy Generator rebuilt in compiled code from the addresses of its
  bit generator. Passing an ``np.random.Generator`` to a compiled function costs about 6.5 us
  per call: numba reads the bit generator's ctypes interface and casts its three function
  pointers through ``ctypes.cast`` every time. The sea noise is drawn per env in chunks, so
  with many envs this was paid once per env and refill. Here the addresses are read once per
  generator (:func:`generator_addresses`); the numbers and the generator's state afterwards
  are exactly those of numpy's ``standard_normal``. The addresses are only valid while the
  Generator object lives; :class:`GeneratorTable` keeps a reference to it.

- ``@inlined``: a law compiled once per signature, with no Python or C entry of its own,
  that LLVM inlines into each compiled caller (numba's ``forceinline``). numba's own
  ``inline="always"`` copies the law's IR into every call site and types and lowers each
  copy: for the physics and path laws, that was a third of a cold start. numba builds a
  Python and a C wrapper for every compiled function, another sixth of a cold start when
  laws are compiled on their own; only compiled code calls a law, so it gets neither. A call
  from Python (tests, debugging, a path's set-up) goes to a twin compiled with numba's
  wrappers on first use, cached under a name of its own.
- ``@inline_jitable``: a small helper (the generated views and record readers, a chunk's
  bounds) that numba copies into each compiled caller and never compiles on its own; Python
  calls the function as it is.
- ``@kernel`` (and the laws, and the generated features code): compiled without numba's
  reference counting (its ``_nrt`` option off). numba counts a reference for each array a
  function binds, packs into a tuple, passes or lets go: at run time a call each (an atomic
  increment or decrement for an array that owns a reference), and on a cold start
  instructions for every field of every array of every tuple, a third of the LLVM IR of one
  env step's kernels (98 k lines, 65 k without it). A kernel therefore only reads and
  writes arrays it is given: it allocates none, returns no array (numba could not hand one
  to Python without a reference), and takes no Generator from Python (numba counts a
  reference to unbox one). ``tests/test_reliability.py`` checks the signatures of every
  kernel. Without reference counts nothing frees what a kernel does not own, and the arrays
  it is given stay owned by its caller for the whole call.

The **plain fallback** uses none of numba's internals: ``borrowed_block`` is a slice
reshaped (``fast_borrowed_block`` is None), ``@inlined`` and ``@kernel`` plain
``njit(cache=True)`` (which counts references), ``@inline_jitable`` numba's
``register_jitable(inline="always")``, and the sea noise is drawn in Python by numpy
(:data:`COMPILED_GENERATORS` is False). It gives the same numbers, more slowly. It is used
when ``USV_ENVS_PLAIN_NUMBA=1`` is set before ``usv_envs`` is imported, when the fast
internals (:mod:`usv_envs.jit.fast`, the only module that touches numba's internals) fail
their trial build at import (any exception, from an import to a wrong number: a warning says
what failed), and with ``NUMBA_DISABLE_JIT=1`` (then every kernel runs as Python). Its
compiled kernels are cached in ``usv_envs-plain`` under ``NUMBA_CACHE_DIR`` (or
``~/.cache``), apart from the fast ones.
"""

from __future__ import annotations

import os
import warnings

import numba
import numpy as np
from numba.core import config
from numba.extending import register_jitable

from usv_envs.jit.base import N_ADDRESS, address_row, jit

PLAIN = os.environ.get("USV_ENVS_PLAIN_NUMBA", "0") not in ("", "0")
FAST = False  # set below, once the fast internals have passed their trial
# The jit options of compiled code that counts no references (see the module docstring), and
# of code that does. Every compiled function of the package sets one: a function that sets
# neither is compiled with the setting of whichever caller compiles it first. Neither builds
# numba's C wrapper, the entry for C callers and first-class function values, which the
# package has none of (numba builds one for every compiled function unless told not to).
# Empty in the plain fallback (numba's defaults); see the end of this module.
UNCOUNTED: dict = {}
COUNTED: dict = {}
# Every @kernel, for the test of their signatures.
KERNELS: list = []


def kernel(function):
    """``function`` compiled (and cached) as a kernel that counts no references: it must
    allocate no array, return no array, and take no Generator (see the module docstring)."""
    if config.DISABLE_JIT:
        return function
    compiled = jit(**UNCOUNTED)(function)
    KERNELS.append(compiled)
    return compiled


def inlined(function):
    """Compile ``function`` as a law that compiled callers inline (see the module docstring).

    Called from Python, it runs compiled all the same (a twin with numba's wrappers)."""
    if config.DISABLE_JIT:
        return function
    if not FAST:
        return jit()(function)
    return _fast.inlined(function)


def inline_jitable(function):
    """``function`` for compiled callers to inline at numba's first stage (each caller types
    and lowers its copy), and for Python to call as it is: for small helpers such as the
    generated views and record readers.

    numba's public form, ``register_jitable(inline="always")``, also compiles the helper on
    its own and types it a second time for every signature before inlining it: for the
    dozen helpers of one env step, a tenth of a cold start. A dispatcher with
    ``inline="always"`` is only inlined, but a Python call would compile it.
    """
    if config.DISABLE_JIT:
        return function
    if not FAST:
        return register_jitable(inline="always")(function)
    return _fast.inline_jitable(function)


def jitable(function):
    """``function`` made callable from compiled code as numba compiles it on its own
    (``register_jitable``); unchanged with ``NUMBA_DISABLE_JIT=1``."""
    if config.DISABLE_JIT:
        return function
    return register_jitable(function)


# Without compiled Generators, Python finds each Generator by its address.
_BY_ADDRESS: dict[int, np.random.Generator] = {}


def generator_addresses(rng: np.random.Generator) -> np.ndarray:
    """The (N_ADDRESS,) uint64 row of ``rng``'s bit generator (see ADDRESS_FIELDS)."""
    if not COMPILED_GENERATORS:
        _BY_ADDRESS[rng.bit_generator.ctypes.state_address] = rng
    return address_row(rng)


def _python_generator_at(row: np.ndarray) -> np.random.Generator:
    return _BY_ADDRESS[int(row[0])]


def _python_draw_normals(rng: np.random.Generator, out: np.ndarray, start: int, stop: int):
    """out[start:stop] = standard normals of ``rng`` (numpy fills them one after another,
    so these are the numbers of the compiled loop)."""
    out[start:stop] = rng.standard_normal(stop - start)


def _try_fast_internals():
    """The fast internals module if it imports and passes its trial, else None (with a
    warning naming what failed)."""
    try:
        from usv_envs.jit import fast

        fast.trial()
    except Exception as exc:  # any failure of numba's internals: the plain fallback
        warnings.warn(
            f"usv_envs cannot use numba's internals with this numba ({numba.__version__}): "
            f"{type(exc).__name__}: {str(exc)[:200]}; using the plain fallback (the same "
            "numbers, more slowly)",
            RuntimeWarning,
            stacklevel=3,
        )
        return None
    return fast


_fast = None if PLAIN or config.DISABLE_JIT else _try_fast_internals()
FAST = _fast is not None
PLAIN = not FAST and not config.DISABLE_JIT
if PLAIN:
    # numba's disk cache does not see which mode compiled a kernel: the plain one keeps its
    # own directory, so that neither mode loads the other's kernels.
    config.CACHE_DIR = os.path.join(
        config.CACHE_DIR or os.path.join(os.path.expanduser("~"), ".cache"), "usv_envs-plain"
    )
# Compiled code can rebuild Generators from addresses (else the noise is drawn in Python).
COMPILED_GENERATORS = FAST
if FAST:
    UNCOUNTED.update(_fast.UNCOUNTED)
    COUNTED.update(_fast.COUNTED)
    fast_borrowed_block = _fast.borrowed_block
    generator_at = _fast.generator_at
    draw_normals = _fast.draw_normals
else:
    fast_borrowed_block = None  # usv_envs.core.layout cuts plain slices instead
    generator_at = _python_generator_at
    draw_normals = _python_draw_normals


class GeneratorTable:
    """Address rows of one Generator per slot (env), read once per Generator object.

    ``rows(rngs, slots)`` returns the (B, N_ADDRESS) table with the rows of ``slots`` set to
    those generators; it holds a reference to each generator it has a row of, so the
    addresses stay valid while the slot keeps that generator.
    """

    def __init__(self, n_slots: int) -> None:
        self._rows = np.zeros((n_slots, N_ADDRESS), dtype=np.uint64)
        self._owners: list[np.random.Generator | None] = [None] * n_slots

    def update(self, slot: int, rng: np.random.Generator) -> None:
        if self._owners[slot] is not rng:
            self._rows[slot] = generator_addresses(rng)
            self._owners[slot] = rng

    @property
    def rows(self) -> np.ndarray:
        return self._rows

    def __getstate__(self) -> dict:
        # Addresses are meaningless in another process (or after the copy): read them again.
        return {"n_slots": len(self._owners)}

    def __setstate__(self, state: dict) -> None:
        self.__init__(state["n_slots"])
