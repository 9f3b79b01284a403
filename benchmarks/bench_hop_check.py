"""A free beam's hop check: the in-place split (``_split_kernels``) against the exact one.

While a glockenspiel note is nonlinear its voice estimates, every 128 frames, the shift
of its elastic partials from the state split into rigid and elastic motion
(docs/instrument.md, "What process() allocates"). This times one estimate both ways, in
one run (the shared machine is noisy: read the ratio), with the bytes tracemalloc sees
during one call: ``RigidFrame.split`` + the numpy spin shift (before), and
``Voice._split_now`` + ``spin_shift`` (now).

Run: ``cd <repo> && PYTHONPATH=. python3 benchmarks/bench_hop_check.py [--quick] [--elements 24]``
(writes ``benchmarks/results/hop_check.json``).
"""
from __future__ import annotations

import argparse
import sys
import time
import tracemalloc
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import RESULTS, write_result  # noqa: E402

import reissner_audio as ra  # noqa: E402
from reissner_audio.engine._split_kernels import EST_OMEGA_B, spin_shift  # noqa: E402
sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
from reference_solutions import spin_cents  # noqa: E402  (the NumPy reference)


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="fewer repeats (smoke test)")
    ap.add_argument("--elements", type=int, default=24)
    ap.add_argument("--out", default=str(RESULTS / "hop_check.json"))
    args = ap.parse_args(argv)
    inst = ra.Instrument.from_preset("glockenspiel-bar", {"beam.elements": args.elements}, voices=1, threads=1)
    inst.prepare(48_000, 128)
    inst.note_on(81, 127)
    inst.process(40)
    v = inst.voice(81)

    def exact():
        sp = v.frame.split(*v._scheme_now())
        qm, vm = v.m_phi.T @ sp.delta.ravel(), v.m_phi.T @ sp.ddelta.ravel()
        qm[~v.elastic] = vm[~v.elastic] = 0.0
        return spin_cents(sp, v.omega[v.elastic], v._coriolis_el)

    def in_place():
        v._split_now()
        return spin_shift(v._est[EST_OMEGA_B:], v._coriolis_el, v._w2_el, v._G_el)

    n = 200 if args.quick else 2000
    result = {"preset": "glockenspiel-bar", "elements": args.elements, "calls": n}
    for name, f in (("exact_split", exact), ("in_place", in_place)):
        f()
        best = float("inf")
        for _ in range(5):
            t0 = time.perf_counter()
            for _ in range(n):
                f()
            best = min(best, (time.perf_counter() - t0) / n)
        tracemalloc.start()
        f()
        tracemalloc.reset_peak()
        c = tracemalloc.get_traced_memory()[0]
        f()
        peak = tracemalloc.get_traced_memory()[1] - c
        tracemalloc.stop()
        result[name] = {"us_per_call": 1e6 * best, "peak_bytes": peak}
        print(f"{name:12s} {1e6 * best:8.1f} us per estimate (best of 5 x {n}), tracemalloc peak {peak} B")
    result["ratio"] = result["exact_split"]["us_per_call"] / result["in_place"]["us_per_call"]
    print(f"in place {result['ratio']:.1f}x faster")
    write_result(result, args.out, "bench_hop_check.py", argv)


if __name__ == "__main__":
    main()
