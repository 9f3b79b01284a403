"""The one place that holds the numba settings of the package.

Every kernel is compiled with ``cache=True`` (compiled code is kept beside the
source, so a second process starts at once) and ``fastmath=False``: the
conservation tests check round-off-level invariants, and reassociation would
break the discrete Noether identity (docs/theory.md §3) at the 1e-13 level.

The one exception, :data:`CONTRACT` (:data:`contract_kernel`, :func:`twin`): the 3D
``"lgvi-filtered"`` step may fuse a multiply and an add into one FMA instruction (LLVM's
``contract`` flag only: no reassociation, no ``nnan``/``ninf``/``nsz``/``arcp``). Each fused
operation rounds once instead of twice, a deliberate round-off change of that scheme's
outputs (its conservation measured unchanged: docs/performance.md §9, session 11); every
other kernel keeps ``fastmath`` off, bit for bit.

numba makes each dispatcher's on-disk cache when it decorates the function (a folder
check and a temporary file: ~0.3 ms each, 30 ms for the ~110 dispatchers a render
imports, most of which it never runs); here it is made at the dispatcher's first
compilation or cache load instead (:class:`_LazyFunctionCache`), numba's
``numba.core.caching.FunctionCache`` as ``cache=True`` makes, less one cost of a load
(:class:`_LoadingCache`): numba refreshes its whole typing and lowering registries before
every cache load (~0.3 s for the first, and they import ``scipy.linalg`` and its
``array_api_compat``, ~0.25 s more), which only typing and lowering read; a loaded
nopython kernel needs only numba's runtime (NRT) set up. A compilation still refreshes them
first (``numba.core.compiler.compile_extra``).
"""
from __future__ import annotations

import os
import types

import numba
from numba.core.caching import FunctionCache, NullCache
from numba.core.runtime import rtsys


def _source_stamp(py_func) -> tuple[float, int] | None:
    """numba's stamp of a function's source file: its modification time and size."""
    try:
        st = os.stat(py_func.__code__.co_filename)
    except OSError:
        return None
    return st.st_mtime, st.st_size


class _LoadingCache(FunctionCache):
    """numba's ``FunctionCache`` whose load sets up numba's runtime only, not the typing
    and lowering registries (module doc): every kernel of the package is nopython (no
    object mode, no lifted loop, no parfor initialiser), so a loaded one calls nothing that
    the registries install; each compilation refreshes them itself."""

    def load_overload(self, sig, target_context):
        rtsys.initialize(target_context)  # what the refresh did that a loaded kernel needs
        with self._guard_against_spurious_io_errors():
            try:
                return self._load_overload(sig, target_context)
            except Exception:  # (a load that needs the registries after all: numba's own way)
                target_context.refresh()
                return self._load_overload(sig, target_context)


#: The load without the registries relies on two private members of numba's ``FunctionCache``
#: (numba ≥ 0.59); a numba without them gets its own ``FunctionCache`` (the registries refreshed).
_CACHE_CLASS = _LoadingCache if all(hasattr(FunctionCache, a) for a in ("_guard_against_spurious_io_errors",
                                                                         "_load_overload")) else FunctionCache  # fmt: skip


class _LazyFunctionCache:
    """The :class:`_LoadingCache` of ``py_func``, made when the dispatcher first uses it;
    none (numba's ``NullCache``) if the source file changed since the decoration (what
    runs is the code imported before: it must not be stored under the new file's stamp)."""

    def __init__(self, py_func) -> None:
        self._py_func = py_func
        self._stamp = _source_stamp(py_func)
        self._cache = None

    def __getattr__(self, name: str):
        if name in ("_py_func", "_stamp", "_cache"):  # not set yet (a copy being made): no recursion
            raise AttributeError(name)
        if self._cache is None:
            same = self._stamp is not None and _source_stamp(self._py_func) == self._stamp
            self._cache = _CACHE_CLASS(self._py_func) if same else NullCache()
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

#: The fast-math flags of the 3D filtered step (module doc): FMA contraction, nothing else.
CONTRACT = frozenset({"contract"})

#: :data:`kernel` with :data:`CONTRACT` (the 3D ``"lgvi-filtered"`` kernels only).
contract_kernel = _cached_njit(fastmath=set(CONTRACT), nogil=True, error_model="numpy")


def twin(dispatcher, name: str, decorate=contract_kernel):
    """A second compiled function of ``dispatcher``'s Python source, named ``name`` (so numba
    caches it apart: its cache is keyed on the qualified name, not on the flags), compiled by
    ``decorate``: one source for a kernel that one scheme runs with :data:`CONTRACT` and the
    others without. Its helpers (``inline="always"``) are inlined into it and compiled with its
    flags; the kernels it calls keep their own."""
    f = dispatcher.py_func
    g = types.FunctionType(f.__code__, f.__globals__, name, f.__defaults__, f.__closure__)
    g.__qualname__, g.__module__, g.__doc__ = name, f.__module__, f.__doc__
    return decorate(g)
