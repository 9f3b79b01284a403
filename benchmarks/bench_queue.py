"""Live strikes queued far ahead: the cost of queuing one, and of a block, against the queue's length.

"Every accepted input runs in bounded time and memory": a Synth with ``n`` strikes
queued ahead (in time order, and in reverse, the list insert's worst case), a strike due
every 20 frames; the block time must not grow with ``n`` (docs/engine-reliability.md).

Run: ``cd <repo> && PYTHONPATH=. python3 benchmarks/bench_queue.py [--quick]`` (writes
``benchmarks/results/queue.json``).
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import RESULTS, write_result  # noqa: E402

import reissner_audio as ra  # noqa: E402

BLOCK, SPACING = 64, 20  # frames


def run(n: int, reverse: bool, blocks: int) -> dict:
    s = ra.Synth.from_preset("steel-bar", {"beam.elements": 6})
    s.prepare(48_000, BLOCK)
    t0 = time.perf_counter()
    for i in range(n):
        s.strike(0.1, 1e-5, offset_frames=4 * BLOCK + SPACING * ((n - i) if reverse else i))
    t1 = time.perf_counter()
    out = np.zeros((BLOCK, s.n_channels))
    for _ in range(8):
        s.process(BLOCK, out=out)
    t2 = time.perf_counter()
    for _ in range(blocks):
        s.process(BLOCK, out=out)
    t3 = time.perf_counter()
    return {"queued": n, "reverse": reverse, "us_per_strike": 1e6 * (t1 - t0) / n, "us_per_block": 1e6 * (t3 - t2) / blocks}


def push_cost(n: int, reverse: bool) -> float:
    """µs per ``StrikeQueue.push`` alone (no Strike's checks), ``n`` strikes queued in
    time order or in reverse (a list insert's worst case)."""
    from types import SimpleNamespace

    from reissner_audio.engine.strike_queue import StrikeQueue

    xs = [SimpleNamespace(time_s=float(n - i if reverse else i), end_s=float(n - i if reverse else i) + 1e-3) for i in range(n)]
    q = StrikeQueue()
    t0 = time.perf_counter()
    for x in xs:
        q.push(x)
    return 1e6 * (time.perf_counter() - t0) / n


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="10^3 and 10^4 strikes (smoke test)")
    ap.add_argument("--out", default=str(RESULTS / "queue.json"))
    ap.add_argument("--push-only", action="store_true", help="StrikeQueue.push alone (no Synth)")
    args = ap.parse_args(argv)
    sizes = (1_000, 10_000) if args.quick else (1_000, 100_000)
    pushes = [{"queued": n, "reverse": rev, "us_per_push": push_cost(n, rev)} for n in (10_000, 100_000)
              for rev in (False, True)]  # fmt: skip
    for r in pushes:
        print(f"{r['queued']:>7} pushed ({'reverse' if r['reverse'] else 'in order'}): {r['us_per_push']:6.2f} us per push alone")
    if args.push_only:
        return
    rows = [run(n, rev, 200) for n in sizes for rev in (False, True)]
    for r in rows:
        print(f"{r['queued']:>7} queued ({'reverse' if r['reverse'] else 'in order'}): {r['us_per_strike']:6.1f} us per "
              f"strike queued, {r['us_per_block']:7.0f} us per {BLOCK}-frame block (a strike due every {SPACING} frames)")  # fmt: skip
    write_result({"rows": rows, "pushes": pushes}, args.out, "bench_queue.py", argv)


if __name__ == "__main__":
    main()
