"""The one place that holds the numba settings of the package.

Every kernel is compiled with ``cache=True`` (compiled code is kept beside the
source, so a second process starts at once) and ``fastmath=False``: the
conservation tests check round-off-level invariants, and reassociation would
break the discrete Noether identity (docs/theory.md §3) at the 1e-13 level.
"""
from __future__ import annotations

import numba

#: Decorator for all compiled kernels of the package.
kernel = numba.njit(cache=True, fastmath=False, nogil=True, error_model="numpy")

#: Decorator for small helpers called from kernels (inlined by LLVM).
helper = numba.njit(cache=True, fastmath=False, nogil=True, error_model="numpy", inline="always")
