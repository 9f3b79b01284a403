"""The sweep-structured lgvi kernel against the fused single-pass kernel it replaced.

Same cases as bench_lgvi.py (reference bar L = 0.5 m, r = 5 mm steel, free-free,
Δt = 0.85 µs or 1.6/ω_max; N = 16, 32, 64; n_iter = 2, 3), single thread. The two
kernels are timed alternately, each ``repeats`` times on its own copy of one state,
best (and median) of the repeats, so that the noise of a shared machine hits both
alike. Also checks that both end in the very same state. The reference is the copy
kept for the equivalence test (tests/_lgvi_reference_kernel.py).

Run from the repository root:  python3 benchmarks/compare_lgvi_kernels.py [--quick]
"""
import os

os.environ["NUMBA_NUM_THREADS"] = "1"
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # idle BLAS threads spin on a small machine

import argparse
import statistics
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))

import _lgvi_reference_kernel as ref  # noqa: E402
import reissner_audio as ra  # noqa: E402
from reissner_audio.schemes.lgvi import LieGroupScheme  # noqa: E402

DESIGN_DT_S = 0.85e-6


def reference_advance(s, scratch, n_steps, signals, rec_out):
    b = s.beam
    node_force, node_loaded = scratch
    out = ref.lgvi_advance(
        s.q, s.r, s.xi, s.strain_prev, node_force, node_loaded,
        n_steps, s.dt_s, b.spacing_m, s._inv_hw, s._J, s._C, s._eps0,
        s._kv_over_dt, s._drag, s._bc[0], s._bc[1], s.n_iter, b.strain_map_code,
        s.loads.node, s.loads.vec, s.loads.chan, signals,
        s.step_count, s.ham_node, s.ham_w, s.ham_dir, s.ham_par, s.ham_state,
        s.record_nodes, rec_out,
    )  # fmt: skip
    s.step_count += n_steps
    return out


def case(n_el, n_iter, repeats, target_s):
    beam = ra.Beam(length_m=0.5, section=ra.Section.circle(radius_m=0.005), material=ra.Material.steel(), elements=n_el, inertia_lumping="point")
    w_max = ra.linear_model(beam).omega_max
    dt = DESIGN_DT_S if DESIGN_DT_S * w_max < 2.0 else 1.6 / w_max
    v = np.zeros((n_el + 1, 6))
    v[1, 5] = 0.1
    schemes = []
    for _ in range(2):
        s = LieGroupScheme(beam, dt, n_iter=n_iter)
        s.set_velocity(v)
        schemes.append(s)
    new, old = schemes
    scratch = (np.zeros((n_el + 1, 6)), np.zeros(n_el + 1, np.bool_))
    sig = np.zeros((1, 1))
    rec = np.zeros((1, 0, 13))

    def run_new(k):
        out = new._advance(k, sig, rec)
        new.step_count += k
        return out

    def run_old(k):
        return reference_advance(old, scratch, k, sig, rec)

    # calibrate k on the old kernel (the slower one) for ~target_s per timing
    k = 1000
    run_old(10)
    while True:
        sig = np.zeros((1, k))
        rec = np.zeros((k, 0, 13))
        t0 = time.perf_counter()
        run_old(k)
        t = time.perf_counter() - t0
        if t > 0.2 * target_s:
            break
        k *= 4
    k = max(1, int(k * target_s / t))
    sig = np.zeros((1, k))
    rec = np.zeros((k, 0, 13))
    new.set_state(old.state())  # both from the same state
    run_new(10)
    run_old(10)
    times = {"new": [], "old": []}
    for _ in range(repeats):
        for name, fn in (("old", run_old), ("new", run_new)):
            t0 = time.perf_counter()
            fn(k)
            times[name].append(time.perf_counter() - t0)
    same = all(np.array_equal(getattr(new, a), getattr(old, a)) for a in ("q", "r", "xi", "strain_prev"))
    rate = {n: k * (n_el + 1) / min(t) for n, t in times.items()}
    med = {n: k * (n_el + 1) / statistics.median(t) for n, t in times.items()}
    return rate, med, same, k


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="2 repeats, short timings (smoke test)")
    args = ap.parse_args(argv)
    repeats, target = (2, 0.05) if args.quick else (7, 0.3)
    hdr = f"{'N':>4} {'iter':>4} {'old Mnode-st/s':>15} {'new Mnode-st/s':>15} {'ratio best':>10} {'ratio med':>10}  same state"
    print(f"lgvi kernel, sweeps (new) vs fused pass (old), single thread, best/median of {repeats}\n{hdr}\n{'-' * len(hdr)}")
    for n_el in (16, 32, 64):
        for n_iter in (2, 3):
            rate, med, same, k = case(n_el, n_iter, repeats, target)
            print(f"{n_el:>4} {n_iter:>4} {rate['old'] / 1e6:>15.2f} {rate['new'] / 1e6:>15.2f} "
                  f"{rate['new'] / rate['old']:>10.2f} {med['new'] / med['old']:>10.2f}  {same}", flush=True)


if __name__ == "__main__":
    main()
