"""The allocation measure of the no-allocation tests (tracing on: ``tracemalloc.start()``)."""
from __future__ import annotations

import tracemalloc


def traced_peak(call) -> int:
    """The peak of memory traced during ``call()`` above what was traced before it (bytes)."""
    tracemalloc.reset_peak()
    before = tracemalloc.get_traced_memory()[0]
    call()
    return tracemalloc.get_traced_memory()[1] - before
