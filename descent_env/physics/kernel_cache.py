"""Where the compiled kernels are cached, keyed by every source they compile.

numba's own cache (``cache=True``) checks a compiled function only against the file that
defines it: a kernel of :mod:`descent_env.physics.kernels` that inlines the state equations of
:mod:`descent_env.physics.dynamics` would silently keep the old physics after an edit of
``dynamics.py``. Here each set of sources gets its own cache folder, named by a hash of
their contents (and numba's version): an edit of any of them compiles anew. Where that
folder cannot be written, the kernels compile in every process (about 10 s) and nothing
stale can be read.
"""

from __future__ import annotations

import hashlib
import os
import tempfile
from collections.abc import Callable
from pathlib import Path

import numba

from descent_env.paths import cache_root

_HERE = Path(__file__).resolve().parent
#: The files whose code the kernels compile (numba freezes module constants too: params).
SOURCES = ("kernels.py", "dynamics.py", "params.py", "kernel_cache.py")


def source_key(folder: Path = _HERE) -> str:
    """A hash of :data:`SOURCES` in ``folder`` and numba's version."""
    h = hashlib.sha256(numba.__version__.encode())
    for name in SOURCES:
        h.update(name.encode() + b"\0" + (folder / name).read_bytes())
    return h.hexdigest()[:20]


def kernel_cache_dir() -> Path | None:
    """The cache folder of the current sources (under ``$DESCENT_KERNEL_CACHE``, else the
    package's cache root), or None where it cannot be written."""
    root = (
        Path(os.environ["DESCENT_KERNEL_CACHE"]) if os.environ.get("DESCENT_KERNEL_CACHE") else cache_root()
    )
    path = root / "numba" / source_key()
    try:
        path.mkdir(parents=True, exist_ok=True)
        tempfile.TemporaryFile(dir=path).close()
    except OSError:
        return None
    return path


_DIR = kernel_cache_dir()


def njit(fn: Callable) -> Callable:
    """``numba.njit(error_model="numpy")`` of ``fn``, cached in :func:`kernel_cache_dir`.

    numba picks a function's cache folder when it is decorated, from ``config.CACHE_DIR``
    (the documented ``NUMBA_CACHE_DIR``): it is set for this decoration only, so other
    numba code in the process keeps its own."""
    if _DIR is None or os.environ.get("NUMBA_DISABLE_JIT") == "1":
        return numba.njit(error_model="numpy")(fn)
    saved = numba.config.CACHE_DIR
    numba.config.CACHE_DIR = str(_DIR)
    try:
        return numba.njit(cache=True, error_model="numpy")(fn)
    finally:
        numba.config.CACHE_DIR = saved
