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
"""
from __future__ import annotations

import hashlib
import os
from pathlib import Path
from typing import Any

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


def njit(*args: Any, **kwargs: Any) -> Any:
    """numba.njit, cached in cache_dir() where it can be, or the plain function without
    numba."""
    if numba is None:
        if args and callable(args[0]):
            return args[0]
        return lambda fun: fun
    kwargs.setdefault('cache', CACHING)
    return _numba_njit(*args, **kwargs)
