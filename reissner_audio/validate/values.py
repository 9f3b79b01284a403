"""``values``: No NaN, Inf or subnormal in the output or any state array (scheme and Synth, every 8 blocks) over a
decaying tail of 0.5 s × strictness; the time per 256-frame block at the end within
``SLOWDOWN_LIMIT`` (1.5) × the start (the fastest of 8 blocks, re-run from snapshots three times,
interleaved). A far-tail probe (rest shape, velocities scaled to 1e-300) reports its speed and the
subnormals the arithmetic produces; it is not judged (no render reaches it within the 600 s limit)."""
from __future__ import annotations

import math
import time
from collections.abc import Iterable

import numpy as np

from ._context import CheckResult, Context, SLOWDOWN_LIMIT, _Tally, _frames, _measurement_scene, _state_arrays, _subnormals


def _bad_values(arrays: Iterable[tuple[str, np.ndarray]]) -> tuple[int, int, list[str]]:
    nonfinite = sub = 0
    where = []
    for name, a in arrays:
        nf = int(np.count_nonzero(~np.isfinite(a)))
        sn = _subnormals(a[np.isfinite(a)])
        if nf or sn:
            where.append(f"{name} ({nf} non-finite, {sn} subnormal)")
        nonfinite += nf
        sub += sn
    return nonfinite, sub, where


def check_values(ctx: Context) -> CheckResult:
    """No NaN/Inf/subnormal and no slowdown over a decaying tail (cost-capped)."""
    T = 0.5 * ctx.strictness
    scene, note = _measurement_scene(ctx, 5e6 * ctx.strictness / T, {})
    block = 256
    synth = ctx.new_synth(scene, max_block=block)
    n_blocks = max(32, _frames(scene, T) // block)
    tally = _Tally()
    out_nf = out_sub = 0
    state_checks = state_bad = 0
    state_where: list[str] = []
    peak_first = peak_last = 0.0
    snap_first = snap_last = None
    for b in range(n_blocks):
        if b == 1:
            snap_first = synth.get_state()
        if b == n_blocks - 9:
            snap_last = synth.get_state()
        y = synth.process(block)
        nf, sn, _ = _bad_values([("out", y)])
        out_nf += nf
        out_sub += sn
        fin = np.abs(y[np.isfinite(y)])
        if b < 9:
            peak_first = max(peak_first, float(fin.max(initial=0)))
        if b >= n_blocks - 8:
            peak_last = max(peak_last, float(fin.max(initial=0)))
        if b % 8 == 7 or b == n_blocks - 1:
            arrays = list(_state_arrays(synth._scheme.get_state(), "scheme.")) + list(_state_arrays(synth.get_state(), "synth."))
            nf, sn, where = _bad_values(arrays)
            state_checks += 1
            state_bad += not tally.case(nf == 0 and sn == 0, f"block {b}: state " + ", ".join(where))
            state_where += where
    tally.case(out_nf == 0, f"{out_nf} non-finite output samples")
    tally.case(out_sub == 0, f"{out_sub} subnormal output samples")

    def timed(snap) -> float:
        """Fastest of 8 blocks from a snapshot (min: robust to a busy machine)."""
        synth.set_state(snap)
        best = math.inf
        for _ in range(8):
            t0 = time.perf_counter()
            synth.process(block)
            best = min(best, time.perf_counter() - t0)
        return best

    # far-tail probe: the rest shape with the tail's velocities scaled to 1e-300 (the
    # arithmetic of a tail that decayed for ever); reported, not judged
    st = synth._scheme.get_state()
    vel_key = "xi" if "xi" in st else ("vm" if "vm" in st else None)
    probe = None
    probe_sub = 0
    if vel_key is not None:
        v = st[vel_key].copy()
        scale = float(np.abs(v).max())
        synth.reset()
        st0 = synth._scheme.state()
        st0[vel_key] = v * (1e-300 / scale) if scale > 0 else np.full_like(v, 1e-300)
        synth._scheme.set_state(st0)
        probe = synth.get_state()
        for b in range(8):
            y = synth.process(block)
            probe_sub += _bad_values([("out", y)])[1]
        probe_sub += _bad_values(_state_arrays(synth._scheme.get_state()))[1]
    firsts, lasts, probes = [], [], []
    for _ in range(3):  # interleaved, so that a change of machine load hits all alike
        firsts.append(timed(snap_first))
        lasts.append(timed(snap_last))
        if probe is not None:
            probes.append(timed(probe))
    first = min(firsts)
    slow = min(lasts) / first
    probe_ratio = min(probes) / first if probes else math.nan
    tally.case(slow <= SLOWDOWN_LIMIT, f"tail blocks {slow:.2f}× slower than the first")
    decay_db = 20 * math.log10(peak_last / peak_first) if peak_first > 0 and peak_last > 0 else -math.inf
    figure = (f"{n_blocks} blocks of {block} ({n_blocks * block / scene.render.sample_rate_hz:.2f} s, tail {decay_db:.1f} dB): "
              f"{out_nf} non-finite, {out_sub} subnormal out, state clean in {state_checks - state_bad}/{state_checks} "
              f"snapshots; tail/start block time {slow:.2f}× (≤ {SLOWDOWN_LIMIT:g}); far-tail probe {probe_ratio:.2f}×, "
              f"{probe_sub} subnormals (reported, not judged)")  # fmt: skip
    extra = "state arrays: " + ", ".join(sorted(set(state_where))) if state_where else ""
    return tally.result("values", figure, note, extra)
