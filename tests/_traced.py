"""The allocation measure of the no-allocation tests (tracing on: ``tracemalloc.start()``)."""
from __future__ import annotations

import threading
import tracemalloc

from reissner_audio.engine.synth import WARM_3D_THREAD


def traced_peak(call) -> int:
    """The peak of memory traced during ``call()`` above what was traced before it (bytes).

    Every ``prepare()``'s 3D warm-up still running is waited for first: it is prepare()'s
    work, and tracemalloc traces every thread (a compile, or a load from numba's cache,
    under a measured block added 30–240 kB to it)."""
    for t in threading.enumerate():
        if t.name == WARM_3D_THREAD:
            t.join()
    tracemalloc.reset_peak()
    before = tracemalloc.get_traced_memory()[0]
    call()
    return tracemalloc.get_traced_memory()[1] - before
