"""What both modes of the numba boundary share (:mod:`usv_envs.jit.boundary`, and the fast
internals of :mod:`usv_envs.jit.fast`): numba's disk cache keyed on the package's source,
and the address rows of Generators."""

from __future__ import annotations

import contextlib
import ctypes
import hashlib
import os
import warnings

import numpy as np
from numba import njit
from numba.core import config

PACKAGE_ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))  # usv_envs/


def package_stamp(root: str = PACKAGE_ROOT) -> str:
    """A digest of the source of every module of the package (every ``.py`` file under
    ``root``, in every layer)."""
    digest = hashlib.sha256()
    for folder, subfolders, files in os.walk(root):
        subfolders[:] = sorted(d for d in subfolders if d != "__pycache__")
        for name in sorted(f for f in files if f.endswith(".py")):
            path = os.path.join(folder, name)
            digest.update(os.path.relpath(path, root).encode() + b"\0")
            with open(path, "rb") as source:
                digest.update(source.read())
    return digest.hexdigest()


# numba files a cached function under its own source file's stamp, so a kernel whose law
# (inlined from another file) changed would load stale code; the package's compiled
# functions are filed under the stamp of the whole package instead.
PACKAGE_STAMP = package_stamp()


def cached(dispatcher):
    """``dispatcher`` with numba's disk cache, its entries valid while no source file of the
    package changes (numba's own cache checks the function's file only). With a numba whose
    cache classes differ, numba's own cache."""
    if config.DISABLE_JIT:
        return dispatcher
    try:
        from numba.core.caching import FunctionCache

        cache = FunctionCache(dispatcher.py_func)
        index = cache._cache_file
        index._source_stamp = (index._source_stamp, PACKAGE_STAMP)
    except (ImportError, AttributeError, TypeError):  # pragma: no cover - another numba
        dispatcher.enable_caching()
        return dispatcher
    _guard(cache, dispatcher.py_func.__qualname__)
    dispatcher._cache = cache
    return dispatcher


_WARNED: set[str] = set()  # cache folders whose damage was reported


def _guard(cache, name: str) -> None:
    """Make a damaged cache file of ``cache`` (truncated, overwritten, emptied: numba raises
    from pickle then) a cache miss: its files are discarded, with a one-line warning naming
    the folder, and the function is compiled (and cached) again."""
    load, save = cache.load_overload, cache.save_overload

    def guarded_load(sig, target_context):
        try:
            return load(sig, target_context)
        except Exception as exc:  # anything a damaged file makes numba's loader raise
            _discard(cache, name, exc)
            return None

    def guarded_save(sig, data):
        try:
            save(sig, data)
        except Exception as exc:  # reading a damaged index before writing it
            _discard(cache, name, exc)
            save(sig, data)

    cache.load_overload, cache.save_overload = guarded_load, guarded_save


def _discard(cache, name: str, exc: Exception) -> None:
    index = cache._cache_file
    folder = index._cache_path
    base = index._index_name[: -len(".nbi")]
    for file in os.listdir(folder):
        if file == index._index_name or (file.startswith(base + ".") and file.endswith(".nbc")):
            with contextlib.suppress(OSError):
                os.remove(os.path.join(folder, file))
    if folder not in _WARNED:
        _WARNED.add(folder)
        warnings.warn(
            f"usv_envs: a damaged numba cache file in {folder} ({type(exc).__name__}, for "
            f"{name}): discarded, compiling again",
            RuntimeWarning,
            stacklevel=2,
        )


def jit(**options):
    """``numba.njit(**options)``, cached on disk with :func:`cached`."""

    def decorate(function):
        if config.DISABLE_JIT:
            return function
        return cached(njit(**options)(function))

    return decorate


# Columns of an address row, in the order of numba's bit-generator data model.
ADDRESS_FIELDS = ("state_address", "state", "next_uint64", "next_uint32", "next_double", "bitgen")
N_ADDRESS = len(ADDRESS_FIELDS)


def address_row(rng: np.random.Generator) -> np.ndarray:
    """:func:`generator_addresses` without keeping ``rng`` for the plain fallback."""
    c = rng.bit_generator.ctypes
    as_int = [ctypes.cast(f, ctypes.c_void_p).value for f in (c.next_uint64, c.next_uint32)]
    next_double = ctypes.cast(c.next_double, ctypes.c_void_p).value
    row = [c.state_address, c.state.value, *as_int, next_double, c.bit_generator.value]
    return np.array(row, dtype=np.uint64)
