"""One BLAS thread for the calling thread, for the duration of a block.

The eigen-solves of the linear model are small and memory bound: OpenBLAS's threads
only contend for the cores (10× slower on a loaded 2-core machine). OpenBLAS's
``openblas_set_num_threads_local`` sets the count for the calling thread only, so other
threads keep theirs. Without an OpenBLAS in the process this does nothing.

The lazy SciPy (reissner_audio/_lazy.py) maps SciPy's own OpenBLAS at its first use, often
inside a block: its import calls :func:`note_loaded`, so that library runs one thread there too.
"""
from __future__ import annotations

import ctypes
import threading
from contextlib import contextmanager
from functools import lru_cache

#: Bumped when a library may have been mapped (:func:`note_loaded`): a block compares it.
_generation = 0
#: This thread's blocks: their depth, the generation they have seen, each setter's count to restore.
_local = threading.local()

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
    """``(path, setter)`` of every OpenBLAS mapped now: read at each call, since
    SciPy's own OpenBLAS is mapped only once SciPy's ``linalg`` is imported (lazily:
    reissner_audio/_lazy.py)."""
    try:
        with open("/proc/self/maps") as f:
            paths = {line.split()[-1] for line in f if "openblas" in line and line.rstrip().endswith(".so")}
    except OSError:
        return ()
    return tuple((path, _setter(path)) for path in sorted(paths) if _setter(path) is not None)


def _state():
    st = _local.__dict__
    if not st:
        _local.depth, _local.seen, _local.previous = 0, -1, {}
    return _local


def _catch_up(st) -> None:
    """One thread for every OpenBLAS mapped now that this thread's block has not set yet."""
    st.seen = _generation
    for path, fn in _setters():
        if path not in st.previous:
            st.previous[path] = fn, fn(1)


def note_loaded() -> None:
    """A library may have been mapped (the lazy SciPy's import, reissner_audio/_lazy.py): a
    block active in this thread sets it to one thread now, one in another thread at its next
    :func:`catch_up`."""
    global _generation
    _generation += 1
    catch_up()


def catch_up() -> None:
    """Inside a block: the OpenBLAS libraries mapped since it last looked at one thread too
    (a lazy SciPy's attribute read calls it when the generation moved since this thread's
    ``seen``; outside a block only ``seen`` is brought up, a block's entry reads them all)."""
    st = _state()
    if st.seen == _generation:
        return
    if st.depth:
        _catch_up(st)
    else:
        st.seen = _generation


@contextmanager
def single_threaded_blas():
    """Run the block with one BLAS thread in this thread (restored after the outermost
    block): every OpenBLAS mapped at its entry, and those the lazy SciPy maps inside it."""
    st = _state()
    st.depth += 1
    try:
        _catch_up(st)  # (a nested block too: what a plain import mapped since)
        yield
    finally:
        st.depth -= 1
        if st.depth == 0:
            for fn, p in st.previous.values():
                fn(p)
            st.previous.clear()
