"""Everything of usv_envs that reaches into numba's internals, with a plain fallback.

Speed-ups that depend on how numba lays out arrays and Generators in compiled code, and
compile-time savings that depend on how it builds, links and counts references in compiled
functions:

- ``borrowed_block(buf, offset, shape)``: a C-contiguous view of a flat buffer, built from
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
reshaped, ``@inlined`` and ``@kernel`` plain ``njit(cache=True)`` (which counts
references), ``@inline_jitable`` numba's ``register_jitable(inline="always")``, and the sea
noise is drawn in Python by numpy (:data:`COMPILED_GENERATORS` is False). It gives the same
numbers, more slowly. It is used when ``USV_ENVS_PLAIN_NUMBA=1`` is set before ``usv_envs``
is imported, when the internals this module needs are missing from the installed numba, and
with ``NUMBA_DISABLE_JIT=1`` (then every kernel runs as Python). Its compiled kernels are
cached in ``usv_envs-plain`` under ``NUMBA_CACHE_DIR`` (or ``~/.cache``), apart from the fast
ones.
"""

from __future__ import annotations

import ctypes
import hashlib
import os
import types as types_module
import warnings

import numpy as np
from numba import njit
from numba.core import config
from numba.extending import register_jitable


def _internals_available() -> bool:
    try:
        from numba.core import cgutils, types  # noqa: F401
        from numba.core.registry import CPUDispatcher  # noqa: F401
        from numba.extending import intrinsic, lower_builtin, type_callable  # noqa: F401
        from numba.np.arrayobj import populate_array  # noqa: F401

        types.NumPyRandomGeneratorType, types.NumPyRandomBitGeneratorType  # noqa: B018
    except (ImportError, AttributeError):
        return False
    return True


PLAIN = os.environ.get("USV_ENVS_PLAIN_NUMBA", "0") not in ("", "0")
if not PLAIN and not config.DISABLE_JIT and not _internals_available():
    warnings.warn(
        "this numba lacks the internals usv_envs uses for speed; using the plain fallback",
        RuntimeWarning,
        stacklevel=2,
    )
    PLAIN = True
FAST = not PLAIN and not config.DISABLE_JIT
if PLAIN and not config.DISABLE_JIT:
    # numba's disk cache does not see which mode compiled a kernel: the plain one keeps its
    # own directory, so that neither mode loads the other's kernels.
    config.CACHE_DIR = os.path.join(
        config.CACHE_DIR or os.path.join(os.path.expanduser("~"), ".cache"), "usv_envs-plain"
    )
# Compiled code can rebuild Generators from addresses (else the noise is drawn in Python).
COMPILED_GENERATORS = FAST


# The jit options of compiled code that counts no references (see the module docstring), and
# of code that does. Every compiled function of the package sets one: a function that sets
# neither is compiled with the setting of whichever caller compiles it first. Neither builds
# numba's C wrapper, the entry for C callers and first-class function values, which the
# package has none of (numba builds one for every compiled function unless told not to).
UNCOUNTED = {"_nrt": False, "no_cfunc_wrapper": True} if FAST else {}
COUNTED = {"_nrt": True, "no_cfunc_wrapper": True} if FAST else {}
# The options of an inlined law: LLVM inlines it (forceinline), and it has no entry for Python
# or C callers (the wrappers are what they would call).
_INLINED_OPTIONS = {"nopython": True, "forceinline": True, "no_cpython_wrapper": True, **UNCOUNTED}
# Every @kernel, for the test of their signatures.
KERNELS: list = []


def package_stamp(root: str | None = None) -> str:
    """A digest of the source of every module of the package (under ``root``)."""
    root = os.path.dirname(os.path.abspath(__file__)) if root is None else root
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
    dispatcher._cache = cache
    return dispatcher


def jit(**options):
    """``numba.njit(**options)``, cached on disk with :func:`cached`."""

    def decorate(function):
        if config.DISABLE_JIT:
            return function
        return cached(njit(**options)(function))

    return decorate


def kernel(function):
    """``function`` compiled (and cached) as a kernel that counts no references: it must
    allocate no array, return no array, and take no Generator (see the module docstring)."""
    if config.DISABLE_JIT:
        return function
    compiled = jit(**UNCOUNTED)(function)
    KERNELS.append(compiled)
    return compiled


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


if FAST:
    from numba.core.registry import CPUDispatcher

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
    """Compile ``function`` as a law that compiled callers inline (see the module docstring).

    Called from Python, it runs compiled all the same (a twin with numba's wrappers)."""
    if config.DISABLE_JIT:
        return function
    if PLAIN:
        return jit()(function)
    law = InlinedLaw(py_func=function, locals={}, targetoptions=dict(_INLINED_OPTIONS))
    return cached(law)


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
    if PLAIN:
        return register_jitable(inline="always")(function)
    options = {"nopython": True, "inline": "always"}
    return InlineJitable(py_func=function, locals={}, targetoptions=options)


def borrowed_block(buf, offset, shape):
    """``buf[offset : offset + prod(shape)]`` (a flat C-contiguous array) seen as a
    C-contiguous array of ``shape``.

    In Python and in the plain fallback this is that slice, reshaped. Compiled, it is a
    borrowed view built directly (data pointer, shape, strides), without numba's slice and
    reshape helpers: those cost about 30 ns per view, and the kernels cut a dozen views of
    the state buffer per call (most of the fixed cost of a single-env step). Compiled, the
    block is not bounds-checked: the caller's layout must fit in ``buf``
    (``sim_state.state_size`` sizes it).
    """
    size = 1
    for n in shape:
        size *= n
    return buf[offset : offset + size].reshape(shape)


# Columns of an address row, in the order of numba's bit-generator data model.
ADDRESS_FIELDS = ("state_address", "state", "next_uint64", "next_uint32", "next_double", "bitgen")
N_ADDRESS = len(ADDRESS_FIELDS)


# Without compiled Generators, Python finds each Generator by its address.
_BY_ADDRESS: dict[int, np.random.Generator] = {}


def generator_addresses(rng: np.random.Generator) -> np.ndarray:
    """The (N_ADDRESS,) uint64 row of ``rng``'s bit generator (see ADDRESS_FIELDS)."""
    c = rng.bit_generator.ctypes
    if not COMPILED_GENERATORS:
        _BY_ADDRESS[c.state_address] = rng
    as_int = [ctypes.cast(f, ctypes.c_void_p).value for f in (c.next_uint64, c.next_uint32)]
    next_double = ctypes.cast(c.next_double, ctypes.c_void_p).value
    row = [c.state_address, c.state.value, *as_int, next_double, c.bit_generator.value]
    return np.array(row, dtype=np.uint64)


def _python_generator_at(row: np.ndarray) -> np.random.Generator:
    return _BY_ADDRESS[int(row[0])]


def _python_draw_normals(rng: np.random.Generator, out: np.ndarray, start: int, stop: int):
    """out[start:stop] = standard normals of ``rng`` (numpy fills them one after another,
    so these are the numbers of the compiled loop)."""
    out[start:stop] = rng.standard_normal(stop - start)


@inline_jitable
def _compiled_draw_normals(rng, out, start, stop):  # pragma: no cover - compiled
    for k in range(start, stop):
        out[k] = rng.standard_normal()


if FAST:
    from numba.core import cgutils, types
    from numba.extending import intrinsic, lower_builtin, type_callable
    from numba.np.arrayobj import populate_array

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

    generator_at = _compiled_generator_at
    draw_normals = _compiled_draw_normals
else:
    if not config.DISABLE_JIT:
        register_jitable(borrowed_block)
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
