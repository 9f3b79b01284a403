"""SciPy imported at its first use, not at the package's import.

Any SciPy subpackage imports ``scipy._lib._util``, whose ``array_api_compat`` clones
NumPy's namespace and so imports ``numpy.f2py``, ``numpy.ma`` and ``numpy.testing``:
0.2–0.3 s of a warm render that, with its results memoised (``_memo``), calls no SciPy
function at all (docs/performance.md §7, session 11). A module that needs SciPy writes

    scipy = lazy_scipy("scipy.linalg", "scipy.sparse")

and uses ``scipy.linalg.solve`` as before: the first attribute read imports the listed
subpackages (all of them, so ``scipy.sparse.linalg`` etc. are there as after the plain
imports) and returns SciPy's own attribute; no wrapper is left in any call.
"""
from __future__ import annotations

import importlib

from . import _blas


class LazySciPy:
    """Stands for the ``scipy`` package; imports ``modules`` at the first attribute read."""

    __slots__ = ("_modules", "_scipy")

    def __init__(self, modules: tuple[str, ...]) -> None:
        self._modules = modules
        self._scipy = None

    def __getattr__(self, name: str):
        scipy = self._scipy
        if scipy is None:
            for module in self._modules:
                importlib.import_module(module)
            scipy = self._scipy = importlib.import_module("scipy")
            _blas.note_loaded()  # (SciPy's own OpenBLAS: one thread now if inside a block)
        elif _blas._generation != getattr(_blas._local, "seen", _blas._generation):
            _blas.catch_up()  # (another thread's import, inside this one's block)
        return getattr(scipy, name)


def lazy_scipy(*modules: str) -> LazySciPy:
    """A stand-in for ``scipy`` whose first attribute read imports ``modules`` (each
    ``"scipy.<subpackage>"``)."""
    for module in modules:
        if module.split(".")[0] != "scipy":
            raise ValueError(f"lazy_scipy imports SciPy's subpackages only, not {module!r}")
    return LazySciPy(tuple(modules))
