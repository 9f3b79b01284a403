"""``block-sizes``: Bit-identical output for block sizes 1, 2, 3, 7, 31, 32, 33, 64, 127, 128, 512, 1024, 8193, the
whole excerpt in one call and random partitions with zero-length blocks (``out=`` for blocks above
``max_block`` = 512), with a live strike at a fixed frame."""
from __future__ import annotations

import threading

import numpy as np

from ..engine.synth import Synth
from ._context import BLOCK_SIZES, CheckResult, Context, _Tally, _first_diff, _frames, _same, _strike_spec


def _partitions(n: int, rng: np.random.Generator, n_random: int) -> list[tuple[str, list[int]]]:
    parts = []
    for b in BLOCK_SIZES:
        sizes = [b] * (n // b) + ([n % b] if n % b else [])
        parts.append((str(b), sizes))
    parts.append(("whole", [n]))
    choices = np.array([0, 0, 0, 1, 2, 5, 31, 32, 33, 100, 257, 511, 512, 513, 1500, 9000])
    choices = choices[choices <= max(1, n // 3)]  # at least three blocks with samples
    for i in range(n_random):
        sizes: list[int] = []
        while sum(sizes) < n:
            sizes.append(min(int(rng.choice(choices)), n - sum(sizes)))
        sizes.insert(int(rng.integers(0, len(sizes) + 1)), 0)  # at least one empty block
        sizes.append(0)
        parts.append((f"random{i}", sizes))
    return parts


def _render_partition(synth: Synth, sizes: list[int], n: int, strike_at: int, spec) -> np.ndarray:
    pos, d, imp = spec
    out = np.zeros((n, synth.n_channels))
    done, struck = 0, False
    for m in sizes:
        if not struck and done + m > strike_at:
            synth.strike(pos, imp, d, offset_frames=strike_at - done)
            struck = True
        if m > synth.max_block:
            synth.process(m, out=out[done : done + m])
        else:
            out[done : done + m] = synth.process(m)
        done += m
    return out


def check_block_sizes(ctx: Context) -> CheckResult:
    """Bit-identical output however the excerpt is cut into blocks (as-is)."""
    scene = ctx.scene
    n = _frames(scene, ctx.excerpt_s)
    parts = _partitions(n, ctx.rng("blocks"), 2 + ctx.strictness)
    spec = _strike_spec(scene)
    strike_at = n // 3
    ref_synth = ctx.new_synth(scene)
    ref = _render_partition(ref_synth, [n], n, strike_at, spec)
    tally = _Tally()
    results: dict[str, np.ndarray] = {}
    lock = threading.Lock()
    work = list(parts)

    def worker(synth: Synth) -> None:
        while True:
            with lock:
                if not work:
                    return
                label, sizes = work.pop(0)
            synth.reset()
            try:
                y = _render_partition(synth, sizes, n, strike_at, spec)
            except Exception as exc:  # reported as the case's failure
                y = exc
            with lock:
                results[label] = y

    synths = [ref_synth] + [ctx.new_synth(scene) for _ in range(ctx.jobs - 1)]
    threads = [threading.Thread(target=worker, args=(s,), daemon=True) for s in synths]
    for th in threads:
        th.start()
    for th in threads:
        th.join()
    worst = ""
    for label, _ in parts:
        y = results[label]
        if isinstance(y, Exception):
            tally.case(False, f"blocks {label}: {type(y).__name__}: {y}")
        elif not tally.case(_same(y, ref), f"blocks {label}: {_first_diff(y, ref)}"):
            worst = worst or label
    finite = bool(np.all(np.isfinite(ref)))
    tally.case(finite and np.abs(ref).max() > 0, "the reference render is silent or not finite")
    big = [b for b in BLOCK_SIZES if b >= n]
    note = f"blocks ≥ {big[0]} are the whole excerpt in one call" if big else ""
    figure = f"{len(parts)} partitions of {n} frames (live strike at frame {strike_at}): {tally.failures} differ"
    return tally.result("block-sizes", figure, f"as-is ({scene.beam.elements} elements, K={ref_synth.oversample})", note)
