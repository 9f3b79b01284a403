"""The one place that holds the numba settings of the package.

Every kernel is compiled with ``cache=True`` (compiled code is kept beside the
source, so a second process starts at once) and ``fastmath=False``: the
conservation tests check round-off-level invariants, and reassociation would
break the discrete Noether identity (docs/theory.md §3) at the 1e-13 level.

numba makes each dispatcher's on-disk cache when it decorates the function (a folder
check and a temporary file: ~0.3 ms each, 30 ms for the ~110 dispatchers a render
imports, most of which it never runs); here it is made at the dispatcher's first
compilation or cache load instead (:class:`_LazyFunctionCache`), the same
``numba.core.caching.FunctionCache`` as ``cache=True`` makes.
"""
from __future__ import annotations

import numba
from numba.core.caching import FunctionCache


class _LazyFunctionCache:
    """numba's ``FunctionCache`` of ``py_func``, made when the dispatcher first uses it."""

    def __init__(self, py_func) -> None:
        self._py_func = py_func
        self._cache = None

    def __getattr__(self, name: str):
        if self._cache is None:
            self._cache = FunctionCache(self._py_func)
        return getattr(self._cache, name)


def _cached_njit(**options):
    """``numba.njit(cache=True, **options)``, its cache made lazily (module doc)."""
    jit = numba.njit(cache=False, **options)

    def decorate(py_func):
        dispatcher = jit(py_func)
        dispatcher._cache = _LazyFunctionCache(py_func)  # what Dispatcher.enable_caching sets, deferred
        return dispatcher

    return decorate


#: Decorator for all compiled kernels of the package.
kernel = _cached_njit(fastmath=False, nogil=True, error_model="numpy")

#: Decorator for small helpers called from kernels (inlined by LLVM).
helper = _cached_njit(fastmath=False, nogil=True, error_model="numpy", inline="always")
