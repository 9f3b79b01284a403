"""Time per 64-frame output block of the decimating FIR (docs/theory.md §8.4), two
channels (a stereo pickup pair), K = 9 (the planar steel bar at 48 kHz); the output is
checked against ``scipy.signal.lfilter`` followed by keeping every K-th sample.

Best of 7 timings of 2000 blocks each. (The per-channel kernel this one replaced ran
38.5 µs a block against 25.5 µs, bit-identical: docs/performance.md §4; compare another
tree with ``bench_kernel_speed.py --before``.)

Run from the repository root:  PYTHONPATH=. python3 benchmarks/bench_decimate.py [--K 9] [--out PATH]
"""
import os

os.environ["NUMBA_NUM_THREADS"] = "1"

import argparse
import time

import numpy as np
import scipy.signal
from _common import RESULTS, write_result

from reissner_audio.audio._decimate_kernels import decimate_block  # noqa: E402
from reissner_audio.audio.decimate import design_antialias_fir  # noqa: E402


def time_kernel(fn, x, h, K, n_ch, blocks, repeats):
    L = h.shape[0]
    ring = np.zeros((n_ch, 2 * L))
    st = np.array([0, 0, K], np.int64)
    out = np.zeros((64, n_ch))
    fn(x, h, ring, st, out)  # compile
    best = np.inf
    for _ in range(repeats):
        t0 = time.perf_counter()
        for _ in range(blocks):
            fn(x, h, ring, st, out)
        best = min(best, (time.perf_counter() - t0) / blocks)
    return best, out.copy()


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--K", type=int, default=9)
    ap.add_argument("--channels", type=int, default=2)
    ap.add_argument("--out", default=str(RESULTS / "decimate.json"))
    args = ap.parse_args(argv)
    h = design_antialias_fir(args.K, 48_000.0)
    x = np.random.default_rng(0).standard_normal((64 * args.K, args.channels))
    t_new, y_new = time_kernel(decimate_block, x, h, args.K, args.channels, 2000, 7)
    # the last block's outputs against the direct filter of the same repeated input
    xs = np.concatenate([x] * (h.shape[0] // x.shape[0] + 3))
    ref = scipy.signal.lfilter(h, 1.0, xs, axis=0)[:: args.K][-64:]
    err = float(np.max(np.abs(y_new - ref)))
    print(f"K = {args.K}, L = {h.shape[0]} taps, {args.channels} channels, 64 output frames per block")
    print(f"kernel: {1e6 * t_new:7.2f} µs/block; max |kernel - lfilter| = {err:.1e}")
    write_result(
        {"K": args.K, "taps": int(h.shape[0]), "channels": args.channels, "us_per_block": {"kernel": 1e6 * t_new},
         "max_abs_error_vs_lfilter": err},
        args.out, "bench_decimate.py", argv,
    )


if __name__ == "__main__":
    main()
