"""``borrowed(a)``: the same array without its reference count, for compiled hot loops.

numba counts references to every array value it binds: each view (``seg[b]``) and each
argument of an inlined function costs an atomic increment and decrement. In the closed-loop
kernel these pairs took a third of the time (measured with perf: NRT_incref/NRT_decref).
A borrowed array has no meminfo, so those calls return at once. It must not outlive the
array it was made from; the kernels use it only inside the call that received the owner.
"""

from __future__ import annotations

from numba.core import cgutils
from numba.extending import intrinsic


@intrinsic
def borrowed(typingctx, arr):  # pragma: no cover - compiled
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
