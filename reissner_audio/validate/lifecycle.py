"""``lifecycle``: ``reset()``, a second ``prepare()`` (other ``max_block``; and via another rate),
``get_state()``/``set_state()`` mid-render (same and a fresh instance; the state re-read byte-
identical), and two instances in two threads: all equal a fresh render."""
from __future__ import annotations

import threading
import time
from collections.abc import Mapping

import numpy as np

from ..engine.synth import Synth
from ._context import CheckResult, Context, _Tally, _first_diff, _frames, _same, _strike_spec


def check_lifecycle(ctx: Context) -> CheckResult:
    """reset, second prepare, state round trips and threads against a fresh render (as-is)."""
    scene = ctx.scene
    fs = scene.render.sample_rate_hz
    n = _frames(scene, ctx.excerpt_s)
    half = n // 2
    pos, d, imp = _strike_spec(scene)
    tally = _Tally()

    def play(synth: Synth, start: int = 0, stop: int = n, block: int = 100) -> np.ndarray:
        """Frames start…stop; a live strike at frame half//2 (before the snapshot)."""
        out = np.zeros((stop - start, synth.n_channels))
        done = start
        while done < stop:
            m = min(block, stop - done)
            if done <= half // 2 < done + m:
                synth.strike(pos, imp, d, offset_frames=half // 2 - done)
            synth.process(m, out=out[done - start : done - start + m])
            done += m
        return out

    fresh = ctx.new_synth(scene)
    ref = play(fresh)
    tally.case(bool(np.all(np.isfinite(ref))) and np.abs(ref).max() > 0, "the fresh render is silent or not finite")
    # reset
    fresh.reset()
    tally.case(_same(play(fresh), ref), "reset(): " + "differs from a fresh instance")
    # second prepare, another max_block
    fresh.prepare(fs, 128)
    y = play(fresh, block=128)
    tally.case(_same(y, ref), f"second prepare(fs, 128): {_first_diff(y, ref)}")
    # prepare at another rate, then back
    other = 44_100.0 if fs != 44_100.0 else 48_000.0
    fresh.prepare(other, 256)
    fresh.process(37)
    fresh.prepare(fs, 256)
    y = play(fresh, block=256)
    tally.case(_same(y, ref), f"prepare({other:g}) then prepare({fs:g}): {_first_diff(y, ref)}")
    # state round trip mid-render
    a = ctx.new_synth(scene)
    first = play(a, 0, half)
    snap = a.get_state()
    second = play(a, half, n)
    tally.case(_same(np.concatenate([first, second]), ref), "a render cut by get_state() differs")
    a.process(51)  # move on, then go back
    a.set_state(snap)
    reread = a.get_state()
    same_state = _state_equal(snap, reread)
    tally.case(same_state, "get_state() after set_state() is not byte-identical to the snapshot")
    again = play(a, half, n)
    tally.case(_same(again, second), f"set_state() mid-render, same instance: {_first_diff(again, second)}")
    b = ctx.new_synth(scene, max_block=64)
    b.process(13)
    b.set_state(snap)
    other_inst = play(b, half, n, block=64)
    tally.case(_same(other_inst, second), f"set_state() into another instance: {_first_diff(other_inst, second)}")
    # threads
    n_threads = 2 if ctx.strictness < 6 else 3
    outs: list[object] = [None] * n_threads
    synths = [ctx.new_synth(scene) for _ in range(n_threads)]
    barrier = threading.Barrier(n_threads)

    def run(i: int) -> None:
        try:
            barrier.wait()
            outs[i] = play(synths[i], block=64)
        except Exception as exc:
            outs[i] = exc

    threads = [threading.Thread(target=run, args=(i,), daemon=True) for i in range(n_threads)]
    t0 = time.perf_counter()
    for th in threads:
        th.start()
    for th in threads:
        th.join()
    wall = time.perf_counter() - t0
    for i, y in enumerate(outs):
        if isinstance(y, Exception):
            tally.case(False, f"thread {i}: {type(y).__name__}: {y}")
        else:
            tally.case(_same(y, ref), f"thread {i}: {_first_diff(y, ref)}")
    figure = (f"{tally.cases} comparisons over {n} frames (reset, 2 re-prepares, 4 state round trips, "
              f"{n_threads} threads in {wall:.2f} s): {tally.failures} differ")  # fmt: skip
    return tally.result("lifecycle", figure, f"as-is ({scene.beam.elements} elements)")


def _state_equal(a: object, b: object) -> bool:
    if isinstance(a, Mapping):
        return isinstance(b, Mapping) and set(a) == set(b) and all(_state_equal(a[k], b[k]) for k in a)
    if isinstance(a, np.ndarray):
        return isinstance(b, np.ndarray) and a.shape == b.shape and a.dtype == b.dtype and a.tobytes() == b.tobytes()
    if isinstance(a, (list, tuple)):
        return isinstance(b, (list, tuple)) and len(a) == len(b) and all(_state_equal(x, y) for x, y in zip(a, b))
    return a == b
