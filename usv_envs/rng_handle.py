"""numpy Generators in compiled code without numba's per-call unboxing.

Passing an ``np.random.Generator`` to a compiled function costs about 6.5 us per call: numba
reads the bit generator's ctypes interface and casts its three function pointers through
``ctypes.cast`` every time. The sea noise is drawn per env in chunks, so with many envs this
was paid once per env and refill. Here the same addresses are read once per generator
(:func:`generator_addresses`) and a compiled function rebuilds the Generator from them
(:func:`generator_at`): the numbers and the generator's state afterwards are exactly those
of numba's (and numpy's) ``standard_normal``.

The addresses are only valid while the Generator object lives; callers keep a reference to
it for as long as they use its row (:class:`GeneratorTable`).
"""

from __future__ import annotations

import ctypes

import numpy as np
from numba import types
from numba.core import cgutils, config
from numba.extending import intrinsic

# Columns of an address row, in the order of numba's bit-generator data model.
ADDRESS_FIELDS = ("state_address", "state", "next_uint64", "next_uint32", "next_double", "bitgen")
N_ADDRESS = len(ADDRESS_FIELDS)


# With NUMBA_DISABLE_JIT=1 the kernels run as Python and find each Generator by its address.
_BY_ADDRESS: dict[int, np.random.Generator] = {}


def generator_addresses(rng: np.random.Generator) -> np.ndarray:
    """The (N_ADDRESS,) uint64 row of ``rng``'s bit generator (see ADDRESS_FIELDS)."""
    c = rng.bit_generator.ctypes
    if config.DISABLE_JIT:
        _BY_ADDRESS[c.state_address] = rng
    as_int = [ctypes.cast(f, ctypes.c_void_p).value for f in (c.next_uint64, c.next_uint32)]
    next_double = ctypes.cast(c.next_double, ctypes.c_void_p).value
    row = [c.state_address, c.state.value, *as_int, next_double, c.bit_generator.value]
    return np.array(row, dtype=np.uint64)


def _python_generator_at(row: np.ndarray) -> np.random.Generator:
    return _BY_ADDRESS[int(row[0])]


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


generator_at = _python_generator_at if config.DISABLE_JIT else _compiled_generator_at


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
