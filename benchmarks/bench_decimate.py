"""Time per 64-frame output block of the decimating FIR (docs/theory.md §8.4): the kernel
against the per-channel kernel it replaced (tests/_decimate_reference_kernel.py), in one
run, two channels (a stereo pickup pair), K = 9 (the planar steel bar at 48 kHz).

Best of 7 timings of 2000 blocks each; outputs checked bit for bit.

Run from the repository root:  PYTHONPATH=. python3 benchmarks/bench_decimate.py [--K 9] [--out PATH]
"""
import os

os.environ["NUMBA_NUM_THREADS"] = "1"

import argparse
import sys
import time
from pathlib import Path

import numpy as np
from _common import RESULTS, write_result

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
from _decimate_reference_kernel import decimate_block as reference_block  # noqa: E402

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
    t_ref, y_ref = time_kernel(reference_block, x, h, args.K, args.channels, 2000, 7)
    same = bool(np.array_equal(y_new, y_ref))
    print(f"K = {args.K}, L = {h.shape[0]} taps, {args.channels} channels, 64 output frames per block")
    print(f"per-channel kernel (reference): {1e6 * t_ref:7.2f} µs/block")
    print(f"kernel:                         {1e6 * t_new:7.2f} µs/block  ({t_ref / t_new:.2f}× faster, bit-identical: {same})")
    write_result(
        {"K": args.K, "taps": int(h.shape[0]), "channels": args.channels, "us_per_block": {"reference": 1e6 * t_ref, "kernel": 1e6 * t_new},
         "bit_identical": same},
        args.out, "bench_decimate.py", argv,
    )


if __name__ == "__main__":
    main()
