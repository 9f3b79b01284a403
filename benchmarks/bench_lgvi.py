"""Throughput benchmark of the explicit Lie-group variational integrator (scheme "lgvi").

Measures, single-threaded, how fast ``LieGroupScheme.advance`` runs on the docs/theory.md §4
reference bar (L = 0.5 m, r = 5 mm circular steel, free-free, Δt = 0.85 µs) for
N = 16, 32, 64 elements and n_iter = 2, 3 fixed-point iterations. For each case it warms
up (compilation, untimed), picks k steps so one ``advance(k)`` takes ~0.3 s, times it 7
times with ``time.perf_counter`` and reports the best and the median of

* node-steps per second  = k (N+1) / t
* real-time factor       = k Δt / t  (simulated seconds per wall-clock second)

If the design step violates ω_max Δt < 2 (possible for N = 64) the step 1.6/ω_max is
used instead; the step used and ω_max Δt are reported per case. The machine is shared
and noisy, which is why best and median of 7 repeats are given (best ≈ achievable speed).

Run from the repository root:  PYTHONPATH=. python3 benchmarks/bench_lgvi.py [--quick] [--out PATH]
``--quick`` (2 repeats, ~0.05 s timings) is a smoke test; results go to
``benchmarks/results/lgvi.json`` unless ``--out`` is given.
"""
import os

os.environ["NUMBA_NUM_THREADS"] = "1"  # before numba is imported (via reissner_audio)
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # idle BLAS threads steal a core on a 2-core machine


import numpy as np
from _common import calibrate, time_calls, timing_args, write_result

import reissner_audio as ra
from reissner_audio.schemes.lgvi import LieGroupScheme

DESIGN_DT_S = 0.85e-6
ELEMENTS = (16, 32, 64)
N_ITERS = (2, 3)


def bench_case(n_el, n_iter, repeats, target_s):
    beam = ra.Beam(length_m=0.5, section=ra.Section.circle(radius_m=0.005),
                   material=ra.Material.steel(), elements=n_el)
    w_max = ra.linear_model(beam).omega_max
    dt, step = (DESIGN_DT_S, "design") if DESIGN_DT_S * w_max < 2.0 else (1.6 / w_max, "1.6/omega_max")
    s = LieGroupScheme(beam, dt, n_iter=n_iter)
    v = np.zeros((n_el + 1, 6))
    v[1, 5] = 0.1  # small transverse kick near one end
    s.set_velocity(v)
    s.advance(10)  # warm-up: triggers compilation, not timed
    k = calibrate(s.advance, target_s)
    times, best, med = time_calls(s.advance, k, repeats)
    return {
        "elements": n_el, "nodes": n_el + 1, "n_iter": n_iter, "dt_s": dt, "dt_choice": step,
        "omega_max_rad_s": w_max, "omega_max_dt": w_max * dt, "steps_per_timing": k,
        "times_s": times,
        "node_steps_per_s": {"best": k * (n_el + 1) / best, "median": k * (n_el + 1) / med},
        "realtime_factor": {"best": k * dt / best, "median": k * dt / med},
    }


def main(argv=None):
    args, repeats, target = timing_args(__doc__, "lgvi.json", argv, repeats=7)
    cases = []
    hdr = (f"{'N':>4} {'iter':>4} {'dt [us]':>8} {'w*dt':>6} {'k':>8} "
           f"{'Mnode-st/s best':>15} {'median':>8} {'RTF best':>9} {'median':>8}")
    print(f"LieGroupScheme.advance, single thread, best/median of {repeats}\n{hdr}\n{'-' * len(hdr)}")
    for n_el in ELEMENTS:
        for n_iter in N_ITERS:
            c = bench_case(n_el, n_iter, repeats, target)
            cases.append(c)
            print(f"{n_el:>4} {n_iter:>4} {c['dt_s'] * 1e6:>8.4f} {c['omega_max_dt']:>6.3f} "
                  f"{c['steps_per_timing']:>8} {c['node_steps_per_s']['best'] / 1e6:>15.2f} "
                  f"{c['node_steps_per_s']['median'] / 1e6:>8.2f} {c['realtime_factor']['best']:>9.3f} "
                  f"{c['realtime_factor']['median']:>8.3f}" + ("" if c["dt_choice"] == "design"
                                                              else "  (dt = 1.6/omega_max)"), flush=True)
    result = {
        "benchmark": "lgvi advance throughput, reference bar L=0.5 m r=5 mm steel free-free",
        "design_dt_s": DESIGN_DT_S, "repeats": repeats, "target_timing_s": target, "quick": args.quick,
        "cases": cases,
    }
    write_result(result, args.out, "bench_lgvi.py", argv)


if __name__ == "__main__":
    main()
