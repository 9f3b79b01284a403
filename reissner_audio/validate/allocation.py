"""``allocation``: ``process()`` after ``prepare()``: no kernel compiled (nor loaded from numba's cache); numba NRT
allocations inside kernels (the NRT count minus the one MemInfo that unboxing makes per array argument, counted per
kernel call) must be 0; tracemalloc: net < 64 B per call and peak < 8 KiB per call (a 1024-frame output block is
≥ 8 KiB, so any block-sized temporary shows)."""
from __future__ import annotations

import contextlib
import threading
import tracemalloc

import numpy as np

from ._context import CheckResult, Context, NET_BYTES_PER_CALL, PEAK_BYTES_PER_CALL, _Tally, _strike_spec


@contextlib.contextmanager
def _counting_kernels():
    """Count, per package kernel called from Python on this thread, calls, array arguments
    and NRT allocations during the call; and every kernel compiled (or loaded from the
    cache) meanwhile, by whatever thread.

    The dispatcher *class* is wrapped (its ``__call__`` and ``compile``), not the module
    globals: a kernel compiled meanwhile resolves its globals to the real dispatchers
    (patched globals made such a compile fail: NameError in numba's typing)."""
    from numba.core.dispatcher import Dispatcher
    from numba.core.runtime import rtsys

    counts: dict[str, list[int]] = {}  # name -> [calls, array args, nrt allocs]
    compiled: list[str] = []
    me = threading.get_ident()
    call, compile_ = Dispatcher.__call__, Dispatcher.compile  # (the C slot wrapper; a Python method)

    def name(disp) -> str:
        return f"{disp.py_func.__module__.rsplit('.', 1)[-1]}.{disp.py_func.__name__}"

    def counted(disp, *args, **kwargs):
        if threading.get_ident() != me or not disp.py_func.__module__.startswith("reissner_audio"):
            return call(disp, *args, **kwargs)
        before = rtsys.get_allocation_stats().alloc
        try:
            return call(disp, *args, **kwargs)
        finally:
            c = counts.setdefault(name(disp), [0, 0, 0])
            c[0] += 1
            c[1] += sum(isinstance(a, np.ndarray) for a in (*args, *kwargs.values()))
            c[2] += rtsys.get_allocation_stats().alloc - before

    def noted(disp, sig):
        n = len(disp.overloads)
        try:
            return compile_(disp, sig)
        finally:
            if len(disp.overloads) > n:
                compiled.append(name(disp))

    own_call = "__call__" in vars(Dispatcher)  # (no: the C slot of numba's base class)
    Dispatcher.__call__, Dispatcher.compile = counted, noted
    try:
        yield counts, compiled
    finally:
        if own_call:
            Dispatcher.__call__ = call
        else:
            del Dispatcher.__call__
        Dispatcher.compile = compile_


@contextlib.contextmanager
def _nrt_stats():
    from numba.core.runtime import _nrt_python as nrt

    was = nrt.memsys_stats_enabled()
    if not was:
        nrt.memsys_enable_stats()
    try:
        yield
    finally:
        if not was:
            nrt.memsys_disable_stats()


def check_allocation(ctx: Context) -> CheckResult:
    """No allocation in process() after prepare(): NRT and tracemalloc (cost-capped)."""
    from numba.core.runtime import rtsys

    scene, note = ctx.reduced(ctx.budget / 4, {})
    block = 1024
    synth = ctx.new_synth(scene, max_block=block)
    synth._join_warm_up()  # a planar run's 3D twin compiles in a thread: prepare()'s work, not process()'s
    ch = synth.n_channels
    out = np.zeros((block, ch))
    big = np.zeros((block * 2 + 77, ch))
    calls = {
        "process(1024, out)": lambda: synth.process(block, out=out),
        "process(1024)": lambda: synth.process(block),
        f"process({big.shape[0]}, out)": lambda: synth.process(big.shape[0], out=big),
        "process(7)": lambda: synth.process(7),
        "process(0)": lambda: synth.process(0),
    }
    pos, d, imp = _strike_spec(scene)
    synth.strike(pos, imp, d)  # a live event in flight during the measurement
    m = 2 + ctx.strictness
    tally = _Tally()
    internal_total = 0
    args_total = 0
    per_kernel: dict[str, int] = {}
    with _nrt_stats():
        with _counting_kernels() as (_, compiled):  # the first calls after prepare(): nothing may compile
            for f in calls.values():
                f()
        # the total and the per-kernel counts of one window: a free beam's pieces end on a
        # grid of absolute frames, so two windows of the same calls may make a piece more
        a0 = rtsys.get_allocation_stats()
        with _counting_kernels() as (counts, more):
            for f in calls.values():
                for _ in range(m):
                    f()
        a1 = rtsys.get_allocation_stats()
        compiled += more
        for name, (n_calls, n_args, n_alloc) in counts.items():
            extra = n_alloc - n_args
            args_total += n_args
            internal_total += extra
            if extra:
                per_kernel[name] = extra
        n_calls_total = m * len(calls)
    raw = a1.alloc - a0.alloc
    leaked = (a1.alloc - a1.free) - (a0.alloc - a0.free)
    tally.case(not compiled, "kernels compiled in process() after prepare(): " + ", ".join(dict.fromkeys(compiled)))
    tally.case(internal_total == 0, "NRT allocations inside kernels: " + ", ".join(f"{k} {v / n_calls_total:.2g}/process call" for k, v in per_kernel.items()))
    tally.case(raw == args_total + internal_total, f"NRT count {raw} != {args_total} unboxed arguments + {internal_total} inside kernels")
    tally.case(leaked == 0, f"NRT: {leaked} allocations not freed")
    # tracemalloc
    was = tracemalloc.is_tracing()
    if not was:
        tracemalloc.start()
    nets, peaks = {}, {}
    try:
        # once tracing starts, numba's call path grows a bounded store of its own (~400 B a
        # kernel call, saturating near 400 kB after ~1000 calls; any cached kernel of 20
        # arguments shows it): fill it first, with the cheapest call
        for _ in range(1000):
            calls["process(7)"]()
        for label, f in calls.items():
            f()
            cur0 = tracemalloc.get_traced_memory()[0]
            peak = 0
            for _ in range(m * 4):
                tracemalloc.reset_peak()
                c = tracemalloc.get_traced_memory()[0]
                f()
                peak = max(peak, tracemalloc.get_traced_memory()[1] - c)
            nets[label] = (tracemalloc.get_traced_memory()[0] - cur0) / (m * 4)
            peaks[label] = peak
    finally:
        if not was:
            tracemalloc.stop()
    for label in calls:
        tally.case(nets[label] < NET_BYTES_PER_CALL, f"{label}: net {nets[label]:.0f} B per call")
        tally.case(peaks[label] < PEAK_BYTES_PER_CALL, f"{label}: peak {peaks[label]} B during a call")
    figure = (f"{m * len(calls)} calls of 5 kinds: NRT {args_total / n_calls_total:.1f} unboxed array arguments per call (baseline), "
              f"{internal_total / n_calls_total:.2g} allocations inside kernels per call (= 0); tracemalloc net ≤ "
              f"{max(nets.values()):.0f} B/call (< {NET_BYTES_PER_CALL}), peak ≤ {max(peaks.values())} B (< {PEAK_BYTES_PER_CALL})")  # fmt: skip
    return tally.result("allocation", figure, note)
