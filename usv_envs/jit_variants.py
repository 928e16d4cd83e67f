"""Serial and threaded compilations of one function body.

A body written with ``prange`` over envs runs serially under a plain ``njit`` and on numba's
threads under ``njit(parallel=True)``. Both are compiled from copies of the body under their
own names (:func:`renamed`), because numba's disk cache is keyed by the qualified name.
"""

from __future__ import annotations

import sys
import types
from collections.abc import Callable
from typing import Any


def renamed(fn: Callable, name: str, **replace_globals: Any) -> Callable:
    """A copy of ``fn`` under another name (and optionally other globals). numba names a cache
    file after the function's qualified name and line: two jits of one function (serial and
    parallel) would share it and each load the other's machine code (the threaded kernel
    then runs serially, and the serial one crashes, in the second process that uses the
    cache)."""
    fields = {"co_name": name}
    if sys.version_info >= (3, 11):  # code objects carry a qualified name since 3.11
        fields["co_qualname"] = name
    code = fn.__code__.replace(**fields)
    namespace = {**fn.__globals__, **replace_globals} if replace_globals else fn.__globals__
    clone = types.FunctionType(code, namespace, name, fn.__defaults__, fn.__closure__)
    clone.__qualname__ = name
    clone.__module__ = fn.__module__
    return clone
