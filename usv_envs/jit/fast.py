"""The fast internals of :mod:`usv_envs.jit.boundary`: everything that reaches into numba's
internals (its array and Generator data models, its dispatcher, its lowering), imported and
tried by :mod:`usv_envs.jit.boundary` alone.

The boundary imports this module and runs :func:`trial` once at import: a tiny kernel built
from every internal used here (a borrowed view, a Generator rebuilt from its addresses, an
LLVM-inlined law, a numba-inlined helper, the kernel options) compiled, cached and checked
against numpy. Anything that fails, from an import to a wrong number, makes the boundary use
its plain fallback instead, with a warning; nothing here is used then.
"""

from __future__ import annotations

import types as types_module

import numpy as np
from numba import njit
from numba.core import cgutils, types
from numba.core.registry import CPUDispatcher
from numba.extending import intrinsic, lower_builtin, type_callable
from numba.np.arrayobj import populate_array

from usv_envs.jit.base import address_row, cached, jit

# The jit options of compiled code that counts no references, and of code that does (see
# the boundary.s docstring); neither builds numba's C wrapper.
UNCOUNTED = {"_nrt": False, "no_cfunc_wrapper": True}
COUNTED = {"_nrt": True, "no_cfunc_wrapper": True}
# The options of an inlined law: LLVM inlines it (forceinline), and it has no entry for Python
# or C callers (the wrappers are what they would call).
INLINED_OPTIONS = {"nopython": True, "forceinline": True, "no_cpython_wrapper": True, **UNCOUNTED}


def _renamed(function, suffix: str):
    """``function`` under another qualified name: numba's disk cache files a function by its
    name and keys entries on neither options nor wrappers, so the twin needs its own name."""
    twin = types_module.FunctionType(
        function.__code__,
        function.__globals__,
        function.__name__,
        function.__defaults__,
        function.__closure__,
    )
    twin.__qualname__ = f"{function.__qualname__}.{suffix}"
    twin.__module__ = function.__module__
    return twin


class InlinedLaw(CPUDispatcher):
    """A compiled law for compiled callers; Python calls go to its wrapped twin."""

    _python_twin = None

    def __call__(self, *args, **kwargs):
        # Without a Python wrapper, numba's own dispatch would jump to a null entry.
        if self._python_twin is None:
            twin = _renamed(self.py_func, "python_entry")
            self._python_twin = jit(**COUNTED)(twin)
        return self._python_twin(*args, **kwargs)


class InlineJitable(CPUDispatcher):
    """Copied by numba into each compiled caller; a plain function to Python."""

    def __call__(self, *args, **kwargs):
        return self.py_func(*args, **kwargs)


def inlined(function):
    """``function`` as an LLVM-inlined law (boundary.inlined), cached."""
    law = InlinedLaw(py_func=function, locals={}, targetoptions=dict(INLINED_OPTIONS))
    return cached(law)


def inline_jitable(function):
    """``function`` for numba to copy into each compiled caller (boundary.inline_jitable)."""
    options = {"nopython": True, "inline": "always"}
    return InlineJitable(py_func=function, locals={}, targetoptions=options)


def borrowed_block(buf, offset, shape):
    """``buf[offset : offset + prod(shape)]`` seen as a C-contiguous array of ``shape``
    (usv_envs.core.layout.borrowed_block); compiled, a borrowed view built from the data pointer."""
    size = 1
    for n in shape:
        size *= n
    return buf[offset : offset + size].reshape(shape)


@type_callable(borrowed_block)
def _type_borrowed_block(context):  # pragma: no cover - compiled
    # Typed and lowered as a builtin: an inlined overload ran numba's front end on its
    # implementation at every call site (75 in the kernels of one env step).
    def typer(buf, offset, shape):
        if not (isinstance(buf, types.Array) and buf.ndim == 1 and buf.layout == "C"):
            return None
        if not isinstance(shape, types.UniTuple) or not isinstance(shape.dtype, types.Integer):
            return None
        if not isinstance(offset, types.Integer):
            return None
        return types.Array(buf.dtype, len(shape), "C")

    return typer


@lower_builtin(borrowed_block, types.Array, types.Integer, types.UniTuple)
def _lower_borrowed_block(context, builder, signature, args):  # pragma: no cover
    buf_ty, offset_ty, shape_ty = signature.args
    result = signature.return_type
    ndim = result.ndim
    src = context.make_array(buf_ty)(context, builder, value=args[0])
    intp = types.intp
    start = context.cast(builder, args[1], offset_ty, intp)
    dims = [
        context.cast(builder, d, shape_ty.dtype, intp)
        for d in cgutils.unpack_tuple(builder, args[2], ndim)
    ]
    itemsize = context.get_abi_sizeof(context.get_data_type(buf_ty.dtype))
    strides = [context.get_constant(intp, itemsize)]
    for d in reversed(dims[1:]):
        strides.insert(0, builder.mul(strides[0], d))
    dst = context.make_array(result)(context, builder)
    populate_array(
        dst,
        data=cgutils.gep_inbounds(builder, src.data, start),
        shape=dims,
        strides=strides,
        itemsize=context.get_constant(intp, itemsize),
        meminfo=None,
    )
    return dst._getvalue()


@intrinsic
def _compiled_generator_at(typingctx, row):  # pragma: no cover - compiled
    """The np.random.Generator whose bit generator has the address row ``row`` (uint64)."""
    gen_type = types.NumPyRandomGeneratorType("generator")
    bit_type = types.NumPyRandomBitGeneratorType("bit_generator")
    sig = gen_type(row)

    def codegen(context, builder, signature, args):
        arr = context.make_array(signature.args[0])(context, builder, value=args[0])
        uintp = context.get_value_type(types.uintp)

        def field(k):
            ptr = cgutils.gep_inbounds(builder, arr.data, k)
            return builder.bitcast(builder.load(ptr), uintp)

        bit = cgutils.create_struct_proxy(bit_type)(context, builder)
        bit.parent = cgutils.get_null_value(bit.parent.type)
        bit.state_address = field(0)
        bit.state = field(1)
        bit.fnptr_next_uint64 = field(2)
        bit.fnptr_next_uint32 = field(3)
        bit.fnptr_next_double = field(4)
        bit.bit_generator = field(5)
        gen = cgutils.create_struct_proxy(gen_type)(context, builder)
        gen.bit_generator = bit._getvalue()
        gen.meminfo = cgutils.get_null_value(gen.meminfo.type)  # owns nothing
        gen.parent = cgutils.get_null_value(gen.parent.type)
        return gen._getvalue()

    return sig, codegen


@inline_jitable
def draw_normals(rng, out, start, stop):  # pragma: no cover - compiled
    for k in range(start, stop):
        out[k] = rng.standard_normal()


generator_at = _compiled_generator_at


@inlined
def _trial_law(x):  # pragma: no cover - compiled
    return 2.0 * x + 1.0


@inline_jitable
def _trial_helper(buf):  # pragma: no cover - compiled
    return borrowed_block(buf, 2, (2, 3))


def _trial_kernel(buf, row, out):  # pragma: no cover - compiled
    block = _trial_helper(buf)
    block[1, 2] = _trial_law(block[0, 0])  # buf[7] = 2 buf[2] + 1
    draw_normals(generator_at(row), out, 0, out.shape[0])
    return block.strides[0]


def trial() -> None:
    """Compile (or load) and run a kernel that uses every internal of this module; raise
    if anything differs from numpy's numbers."""
    kernel = cached(njit(**UNCOUNTED)(_trial_kernel))
    buf = np.arange(10.0)
    rng, twin = np.random.default_rng(7), np.random.default_rng(7)
    out = np.zeros(5)
    stride = kernel(buf, address_row(rng), out)
    expected = twin.standard_normal(5)
    if stride != 24 or buf[7] != 5.0 or not np.array_equal(out, expected):
        raise RuntimeError(f"the trial kernel gave stride {stride}, {buf[7]}, {out}")
    if _trial_law(1.5) != 4.0:
        raise RuntimeError("an inlined law called from Python gave a wrong number")
