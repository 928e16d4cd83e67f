"""``borrowed(a)``: the same array without its reference count, for compiled hot loops.

numba counts references to every array value it binds: each view (``seg[b]``) and each
argument of an inlined function costs an atomic increment and decrement. In the closed-loop
kernel these pairs took a third of the time (measured with perf: NRT_incref/NRT_decref).
A borrowed array has no meminfo, so those calls return at once. It must not outlive the
array it was made from; the kernels use it only inside the call that received the owner.
"""

from __future__ import annotations

from numba.core import cgutils, config, types
from numba.extending import intrinsic, overload
from numba.np.arrayobj import populate_array


def _python_borrowed(arr):
    """With NUMBA_DISABLE_JIT=1 the kernels run as Python: the array itself."""
    return arr


@intrinsic
def _compiled_borrowed(typingctx, arr):  # pragma: no cover - compiled
    """A view of ``arr`` (same data, shape, strides and type) that owns no reference."""
    sig = arr(arr)

    def codegen(context, builder, signature, args):
        [aryty] = signature.args
        src = context.make_array(aryty)(context, builder, value=args[0])
        dst = context.make_array(aryty)(context, builder)
        for name in ("nitems", "itemsize", "data", "shape", "strides"):
            setattr(dst, name, getattr(src, name))
        dst.meminfo = cgutils.get_null_value(dst.meminfo.type)
        dst.parent = cgutils.get_null_value(dst.parent.type)
        return dst._getvalue()

    return sig, codegen


borrowed = _python_borrowed if config.DISABLE_JIT else _compiled_borrowed


def borrowed_block(buf, offset, shape):
    """``buf[offset : offset + prod(shape)]`` (a flat C-contiguous array) seen as a
    C-contiguous array of ``shape``.

    In Python this is that slice, reshaped. Compiled, it is a borrowed view built directly
    (data pointer, shape, strides), without numba's slice and reshape helpers: those cost
    about 30 ns per view, and the kernels cut a dozen views of the state buffer per call
    (most of the fixed cost of a single-env step). Compiled, the block is not bounds-checked:
    the caller's layout must fit in ``buf`` (``sim_state.state_size`` sizes it).
    """
    size = 1
    for n in shape:
        size *= n
    return buf[offset : offset + size].reshape(shape)


@intrinsic
def _borrowed_block(typingctx, buf, offset, shape):  # pragma: no cover - compiled
    if not (isinstance(buf, types.Array) and buf.ndim == 1 and buf.layout == "C"):
        return None
    if not isinstance(shape, types.UniTuple) or not isinstance(shape.dtype, types.Integer):
        return None
    ndim = len(shape)
    result = types.Array(buf.dtype, ndim, "C")
    sig = result(buf, offset, shape)

    def codegen(context, builder, signature, args):
        buf_ty, offset_ty, shape_ty = signature.args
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

    return sig, codegen


@overload(borrowed_block, inline="always")
def _borrowed_block_overload(buf, offset, shape):  # pragma: no cover - compiled
    def impl(buf, offset, shape):
        return _borrowed_block(buf, offset, shape)

    return impl
