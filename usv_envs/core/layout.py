"""Flat float64 layouts declared once: the views, sizes, packing and unpacking that the
compiled kernels and Python share are generated from the declaration.

A layout is a tuple of :class:`Block` rows. Each row names one array (or scalar) and gives
its shape, whose entries are numbers or the names of the dimensions the generated function
takes (``"n_envs"``, ``"n_vessels"``, ...). From the rows this module writes small Python
functions (their source is kept in :mod:`linecache`, so tracebacks and numba's messages show
it) and marks them jitable, to be inlined into the kernels:

- :func:`views_function`: ``f(buf, *dims)`` cuts the blocks, in order, as borrowed views of
  ``buf`` (:func:`usv_envs.jit.boundary.borrowed_block`) and returns them as a tuple;
- :func:`size_function`: the buffer length those views need;
- :func:`record_reader`: rebuilds a parameter record (a NamedTuple) from a packed float64
  array at an offset, with bool and int fields converted back; :func:`records_reader` reads
  several records packed one after another;
- :func:`pack_record`: the record's fields as float64 numbers, in the order the reader reads.

It also says how a batch is cut: :func:`borrowed_block` (a block of a flat buffer seen as an
array) and :func:`chunk_bounds` (the envs each thread of a threaded kernel takes).
"""

from __future__ import annotations

import linecache
import math
import typing
from collections.abc import Callable, Sequence
from typing import Any, NamedTuple

import numpy as np

from usv_envs.jit import boundary
from usv_envs.jit.boundary import inline_jitable

Dim = int | str


def plain_borrowed_block(buf, offset, shape):
    """``buf[offset : offset + prod(shape)]`` (a flat C-contiguous array) seen as a
    C-contiguous array of ``shape``.

    In Python and in numba's plain fallback this is that slice, reshaped. With numba's fast
    internals (:mod:`usv_envs.jit.fast`) the compiled block is a borrowed view built directly
    (data pointer, shape, strides), without numba's slice and reshape helpers: those cost
    about 30 ns per view, and the kernels cut a dozen views of the state buffer per call
    (most of the fixed cost of a single-env step). Compiled, the block is not
    bounds-checked: the caller's layout must fit in ``buf`` (:func:`size_function` sizes it).
    """
    size = 1
    for n in shape:
        size *= n
    return buf[offset : offset + size].reshape(shape)


borrowed_block = boundary.fast_borrowed_block or boundary.jitable(plain_borrowed_block)

# The threaded features' chunks: enough to balance dozens of threads, few enough that a
# chunk's call costs nothing next to its work. The physics kernel takes one chunk per thread
# instead (advance._advance_parallel): each of its calls unpacks the parameters and cuts
# the views.
THREAD_CHUNKS = 64


@inline_jitable
def chunk_bounds(c: int, n_envs: int, n_chunks: int) -> tuple[int, int]:
    """Envs lo .. hi - 1 of chunk c of n_chunks (sizes differ by at most one): a threaded
    kernel loops in parallel over contiguous chunks of envs and runs the serial kernel on
    each, so it gives the serial kernel's numbers from the same compilation."""
    return c * n_envs // n_chunks, (c + 1) * n_envs // n_chunks


class Block(NamedTuple):
    """One array of a flat layout: its name, shape (numbers or dimension names) and meaning
    (with its unit)."""

    name: str
    shape: tuple[Dim, ...]
    doc: str = ""
    kind: type = float  # float, bool or int: how a packed record field reads back
    default: float = 0.0  # the value a new buffer starts with


def generated_function(name: str, source: str, namespace: dict[str, Any]) -> Callable:
    """The function ``name`` defined by ``source`` (run in ``namespace``), its source kept in
    :mod:`linecache` for tracebacks and numba's messages."""
    filename = f"<usv_envs.core.layout {name}>"
    linecache.cache[filename] = (len(source), None, source.splitlines(True), filename)
    exec(compile(source, filename, "exec"), namespace)
    return namespace[name]


def fill_defaults(views: Sequence[np.ndarray], blocks: Sequence[Block]) -> None:
    """Set each view of a :func:`views_function` tuple to its block's declared default."""
    for view, block in zip(views, blocks, strict=True):
        if block.default != 0.0:
            view[...] = block.default


def _product(shape: Sequence[Dim]) -> str:
    return " * ".join(str(d) for d in shape) if shape else "1"


def _dims_used(blocks: Sequence[Block], dims: Sequence[str]) -> None:
    for block in blocks:
        for d in block.shape:
            if isinstance(d, str) and d not in dims:
                raise ValueError(f"block {block.name!r} uses dimension {d!r}, not in {dims}")


def views_function(name: str, blocks: Sequence[Block], dims: Sequence[str], doc: str) -> Callable:
    """``name(buf, *dims)``: the blocks as consecutive C-contiguous views of the flat
    float64 ``buf``, returned as a tuple in declaration order (jitable, inlined)."""
    _dims_used(blocks, dims)
    lines = [f"def {name}(buf, {', '.join(dims)}):", f"    {doc!r}", "    o = 0"]
    for block in blocks:
        shape = "".join(f"{d}, " for d in block.shape)
        lines.append(f"    {block.name} = borrowed_block(buf, o, ({shape}))")
        lines.append(f"    o += {_product(block.shape)}")
    lines.append(f"    return ({''.join(b.name + ', ' for b in blocks)})")
    function = generated_function(name, "\n".join(lines) + "\n", {"borrowed_block": borrowed_block})
    return inline_jitable(function)


def size_function(blocks: Sequence[Block], dims: Sequence[str]) -> Callable[..., int]:
    """``f(*dims)``: the length of the buffer :func:`views_function` cuts."""
    _dims_used(blocks, dims)

    def size(*values: int) -> int:
        named = dict(zip(dims, values, strict=True))
        return sum(math.prod(named.get(d, d) for d in b.shape) for b in blocks)

    return size


def record_blocks(record: type) -> tuple[Block, ...]:
    """The scalar blocks of a NamedTuple record of float, bool and int fields."""
    kinds = {float: float, bool: bool, int: int}
    hints = typing.get_type_hints(record)
    return tuple(Block(f, (), kind=kinds[hints[f]]) for f in record._fields)


def record_size(blocks: Sequence[Block]) -> int:
    return sum(math.prod(b.shape) for b in blocks)


def _record_expression(record: str, blocks: Sequence[Block], offset: str) -> str:
    """Source of ``record(...)`` built from the packed array ``a`` at ``offset``."""
    fields, k = [], 0
    for block in blocks:
        if block.shape:
            fields.append(f"borrowed_block(a, {offset} + {k}, {tuple(block.shape)!r})")
        elif block.kind is bool:
            fields.append(f"bool(a[{offset} + {k}] != 0.0)")
        elif block.kind is int:
            fields.append(f"int(a[{offset} + {k}])")
        else:
            fields.append(f"a[{offset} + {k}]")
        k += math.prod(block.shape)
    return f"{record}({', '.join(fields)})"


def record_reader(name: str, record: type, blocks: Sequence[Block]) -> Callable:
    """``name(a, o)``: ``record`` rebuilt from the packed float64 array ``a`` at offset
    ``o`` (array fields are borrowed views of ``a``; jitable, inlined)."""
    lines = [f"def {name}(a, o):", f"    'A {record.__name__} read from a packed array.'"]
    lines.append(f"    return {_record_expression('Record', blocks, 'o')}")
    namespace = {"borrowed_block": borrowed_block, "Record": record}
    return inline_jitable(generated_function(name, "\n".join(lines) + "\n", namespace))


def records_reader(name: str, records: Sequence[tuple[str, type, Sequence[Block]]]) -> Callable:
    """``name(a)``: the tuple of the ``(name, record, blocks)`` records packed one after
    another in ``a`` (as :func:`pack_record` of each, concatenated; jitable, inlined)."""
    namespace: dict[str, Any] = {"borrowed_block": borrowed_block}
    parts, offset = [], 0
    for _, record, blocks in records:
        namespace[record.__name__] = record
        parts.append(f"        {_record_expression(record.__name__, blocks, str(offset))},")
        offset += record_size(blocks)
    names = ", ".join(r for r, _, _ in records)
    lines = [
        f"def {name}(a):",
        f"    'The records ({names}) packed in a.'",
        "    return (",
        *parts,
        "    )",
    ]
    return inline_jitable(generated_function(name, "\n".join(lines) + "\n", namespace))


def pack_record(record: NamedTuple, blocks: Sequence[Block]) -> np.ndarray:
    """The fields of ``record`` as one float64 array, in the order :func:`record_reader`
    reads them (arrays raveled)."""
    parts = []
    for block in blocks:
        value = np.asarray(getattr(record, block.name), dtype=np.float64)
        if value.shape != tuple(block.shape):
            raise ValueError(f"{block.name} has shape {value.shape}, expected {block.shape}")
        parts.append(value.ravel())
    return np.concatenate(parts)


def vessel_entries(name: str, blocks: Sequence[Block], record: type | None = None) -> Callable:
    """``name(views, b, i)``: the entries of vessel i of env b in each of ``blocks``, from
    their views (in order): a block shaped ``("n_envs", k)`` gives env b's k entries,
    ``("n_envs", "n_vessels", k)`` vessel i's. As a ``record`` with one tuple per block, or
    without one as one flat tuple (jitable, inlined)."""
    parts = []
    for n, block in enumerate(blocks):
        *axes, width = block.shape
        if axes not in (["n_envs"], ["n_envs", "n_vessels"]) or not isinstance(width, int):
            raise ValueError(
                f"{block.name}: shape {block.shape} is not (n_envs, k) or (n_envs, n_vessels, k)"
            )
        index = "b, i" if len(axes) == 2 else "b"
        parts.append([f"views[{n}][{index}, {k}]" for k in range(width)])
    if record is None:
        body = "(" + "".join(f"{e}, " for part in parts for e in part) + ")"
        namespace: dict[str, Any] = {}
    else:
        body = "Record(" + ", ".join("(" + "".join(f"{e}, " for e in p) + ")" for p in parts) + ")"
        namespace = {"Record": record}
    source = f"def {name}(views, b, i):\n    return {body}\n"
    return inline_jitable(generated_function(name, source, namespace))


def column_index(names: Sequence[str]) -> dict[str, int]:
    """Column of each named entry of a per-vessel row (the kernels read them as constants)."""
    return {name: k for k, name in enumerate(names)}


def picker(blocks: Sequence[Block], names: Sequence[str]) -> Callable:
    """``f(views)``: the named entries of a :func:`views_function` tuple, in the order of
    ``names`` (jitable, inlined), so kernels select views by name, not by position."""
    order = [b.name for b in blocks]
    for name in names:
        if name not in order:
            raise ValueError(f"no block {name!r}; the layout has {order}")
    picks = "".join(f"views[{order.index(n)}], " for n in names)
    source = f"def pick(views):\n    return ({picks})\n"
    return inline_jitable(generated_function("pick", source, {}))
