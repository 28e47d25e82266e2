"""numba's njit for the core, with an on-disk cache keyed on the core's sources.

numba's cache of a function is keyed on its own file only: a function that calls (and inlines)
a function of another module keeps its stale machine code when only that other module changes.
The core spans several modules, so every cached kernel lives in a cache directory named after a
hash of all of crane_sim/model's sources (``cache_dir()``): change any of them and the kernels
compile afresh into a new directory; old directories are left for the user to delete.

The base directory is $NUMBA_CACHE_DIR when the user sets it, else
$XDG_CACHE_HOME/crane_sim/numba (default ~/.cache/crane_sim/numba). Where it cannot be
written the kernels compile at every start instead of caching (numba would otherwise fall back
to __pycache__ beside the sources, keyed per file: the stale case above). Without numba (or
with NUMBA_DISABLE_JIT=1) the same source runs as plain Python.

Two costs of numba's arrays dominate small kernels such as the right-hand side (measured:
1.2 us of 1.5 us per evaluation): allocating an array (50 to 100 ns with its release) and the
reference counting of every array passed to a function or sliced (an atomic operation each).
``local(n)`` and ``local_matrix(n, m)`` are zeroed scratch arrays on the stack of the compiled
function that asks for them (np.zeros without numba); ``borrow(a)`` is a view of ``a``
without its reference count, which the integrators take of every array they pass down.
Neither may outlive the array or function it lives in: they are never returned or stored.
An array a function allocates itself is never borrowed as its last use: numba releases an array
after its last use, so ``f(borrow(work))`` frees ``work`` before ``f`` runs; pass it as is.
Kernels compile with numpy's error model (a division by zero gives inf or nan, caught as a
model failure, instead of raising).
"""
from __future__ import annotations

import hashlib
import os
from pathlib import Path
from typing import Any

import numpy as np

MODEL_DIR = Path(__file__).resolve().parent


def source_hash() -> str:
    """sha256 (16 hex digits) over the path and bytes of every .py file of crane_sim/model."""
    digest = hashlib.sha256()
    for path in sorted(MODEL_DIR.rglob('*.py')):
        digest.update(str(path.relative_to(MODEL_DIR)).encode())
        digest.update(path.read_bytes())
    return digest.hexdigest()[:16]


def cache_base() -> Path:
    """Where the hashed cache directories live."""
    given = os.environ.get('NUMBA_CACHE_DIR')
    if given:
        return Path(given)
    xdg = os.environ.get('XDG_CACHE_HOME') or str(Path.home() / '.cache')
    return Path(xdg) / 'crane_sim' / 'numba'


def cache_dir() -> Path:
    """The cache directory of this version of the core's sources."""
    return cache_base() / f'core-{source_hash()}'


numba: Any
try:
    import numba
    from numba import njit as _numba_njit
except ImportError:  # pragma: no cover - exercised on installs without numba
    numba = None


def _point_cache_at_sources() -> bool:
    """Point numba's cache at cache_dir(); False when it cannot be written there."""
    # numba picks a function's cache locator when it is decorated, from config.CACHE_DIR:
    # set it before the first kernel module is imported (they all import njit from here).
    if numba is None:
        return False
    folder = cache_dir()
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError:
        return False
    if not os.access(folder, os.W_OK):
        return False
    numba.config.CACHE_DIR = str(folder)
    return True


CACHING = _point_cache_at_sources()
"""True when the kernels are cached on disk (in cache_dir())."""


def python_function(kernel: Any) -> Any:
    """The plain Python function of a compiled kernel (the kernel itself without numba): the
    same source and arithmetic, for a caller in a loop that must not wait for a first
    compilation (from an empty cache, 0.6 s for the smallest kernel at load 4)."""
    return getattr(kernel, 'py_func', kernel)


def njit(*args: Any, **kwargs: Any) -> Any:
    """numba.njit, cached in cache_dir() where it can be, or the plain function without
    numba."""
    if numba is None:
        if args and callable(args[0]):
            return args[0]
        return lambda fun: fun
    kwargs.setdefault('cache', CACHING)
    kwargs.setdefault('error_model', 'numpy')
    return _numba_njit(*args, **kwargs)


def _python_local(n: int) -> Any:
    """A scratch vector (n,) without numba: np.zeros."""
    return np.zeros(n)


def _python_local_matrix(n: int, m: int) -> Any:
    """A scratch matrix (n, m) without numba: np.zeros."""
    return np.zeros((n, m))


def _stack_intrinsics() -> tuple[Any, Any, Any]:
    """numba intrinsics: local, local_matrix (zeroed float64 C arrays of literal shape on the
    stack) and borrow."""
    from numba import types
    from numba.core import cgutils
    from numba.extending import intrinsic
    from numba.np.arrayobj import make_array, populate_array

    def build(context: Any, builder: Any, aryty: Any, shape: tuple[int, ...]) -> Any:
        size = int(np.prod(shape))
        ptr = cgutils.alloca_once(builder, context.get_value_type(types.float64), size=size)
        cgutils.memset(builder, ptr, context.get_constant(types.intp, 8 * size), 0)
        strides = [8 * int(np.prod(shape[i + 1:])) for i in range(len(shape))]
        ary = make_array(aryty)(context, builder)
        intp = [context.get_constant(types.intp, x) for x in (*shape, *strides, 8)]
        populate_array(ary, data=ptr, shape=cgutils.pack_array(builder, intp[:len(shape)]),
                       strides=cgutils.pack_array(builder, intp[len(shape):-1]),
                       itemsize=intp[-1], meminfo=None)
        return ary._getvalue()

    @intrinsic
    def vector(typingctx: Any, n: Any) -> Any:
        if not isinstance(n, types.IntegerLiteral):
            return None
        aryty = types.Array(types.float64, 1, 'C')
        return aryty(n), lambda ctx, b, sig, args: build(ctx, b, aryty, (n.literal_value,))

    @intrinsic
    def matrix(typingctx: Any, n: Any, m: Any) -> Any:
        if not (isinstance(n, types.IntegerLiteral) and isinstance(m, types.IntegerLiteral)):
            return None
        aryty = types.Array(types.float64, 2, 'C')
        shape = (n.literal_value, m.literal_value)
        return aryty(n, m), lambda ctx, b, sig, args: build(ctx, b, aryty, shape)

    @intrinsic
    def borrow(typingctx: Any, arr: Any) -> Any:
        if not isinstance(arr, types.Array):
            return None

        def codegen(context: Any, builder: Any, sig: Any, args: Any) -> Any:
            ary = make_array(arr)(context, builder, value=args[0])
            ary.meminfo = cgutils.get_null_value(ary.meminfo.type)
            ary.parent = cgutils.get_null_value(ary.parent.type)
            return ary._getvalue()
        return arr(arr), codegen

    return vector, matrix, borrow


def _python_borrow(arr: Any) -> Any:
    """The array itself (without numba)."""
    return arr


local: Any
local_matrix: Any
borrow: Any
if numba is None or numba.config.DISABLE_JIT:
    local, local_matrix, borrow = _python_local, _python_local_matrix, _python_borrow
else:
    local, local_matrix, borrow = _stack_intrinsics()
