"""One BLAS thread for the calling thread, for the duration of a block.

The eigen-solves of the linear model are small and memory bound: OpenBLAS's threads
only contend for the cores (10× slower on a loaded 2-core machine). OpenBLAS's
``openblas_set_num_threads_local`` sets the count for the calling thread only, so other
threads keep theirs. Without an OpenBLAS in the process this does nothing.
"""
from __future__ import annotations

import ctypes
from contextlib import contextmanager
from functools import lru_cache


@lru_cache(maxsize=None)
def _setter(path: str):
    """``openblas_set_num_threads_local`` of the OpenBLAS at ``path``, or None."""
    try:
        fn = ctypes.CDLL(path).openblas_set_num_threads_local
    except (OSError, AttributeError):
        return None
    fn.argtypes, fn.restype = [ctypes.c_int], ctypes.c_int
    return fn


def _setters() -> tuple:
    """The thread-count setters of every OpenBLAS mapped now: read at each call, since
    SciPy's own OpenBLAS is mapped only once SciPy's ``linalg`` is imported (lazily:
    reissner_audio/_lazy.py)."""
    try:
        with open("/proc/self/maps") as f:
            paths = {line.split()[-1] for line in f if "openblas" in line and line.rstrip().endswith(".so")}
    except OSError:
        return ()
    return tuple(fn for fn in map(_setter, sorted(paths)) if fn is not None)


@contextmanager
def single_threaded_blas():
    """Run the block with one BLAS thread in this thread (restored after)."""
    setters = _setters()
    previous = [fn(1) for fn in setters]
    try:
        yield
    finally:
        for fn, p in zip(setters, previous):
            fn(p)
