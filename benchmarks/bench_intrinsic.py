"""Throughput of the intrinsic scheme (docs/theory.md §6, scheme "intrinsic") against the
explicit Lie-group integrator ("lgvi") on the same bar.

Reference bar (L = 0.5 m, r = 5 mm circular steel, free–free), N = 16, 32, 64. The
intrinsic scheme runs at one step per sample, Δt = 1/48 kHz, for every time map
(``cn``, ``pade22``, ``pade23``) with ``midpoint_iters`` 0 (extrapolated quadratic
part: one solve per step) and 1 (the default: two solves per step); "lgvi" runs at its
own default step (0.8 × its stability limit), n_iter = 2. Each case starts from random
velocities (1e-3 m/s: every component of the state non-zero, as in a real sound),
warms up (compilation, untimed), calibrates k steps to ~0.3 s and reports the best
(and median) of 5 timings of ``advance(k)``, single-threaded:

* steps per second      = k / t
* real-time factor      = k Δt / t  (simulated seconds per wall-clock second)

The machine is shared and noisy: the best of 5 is the achievable speed.

Run from the repository root:  PYTHONPATH=. python3 benchmarks/bench_intrinsic.py [--quick] [--out PATH]
"""
import os

os.environ["NUMBA_NUM_THREADS"] = "1"  # before numba is imported (via reissner_audio)
os.environ.setdefault("OMP_NUM_THREADS", "1")


import numpy as np
from _common import calibrate, time_calls, timing_args, write_result

import reissner_audio as ra
from reissner_audio.schemes.intrinsic import IntrinsicScheme
from reissner_audio.schemes.lgvi import LieGroupScheme

FS = 48_000.0
ELEMENTS = (16, 32, 64)


def bar(n):
    return ra.Beam(0.5, ra.Section.circle(0.005), ra.Material.steel(), elements=n)


def time_scheme(s, dt, repeats, target_s):
    rng = np.random.default_rng(0)
    s.set_velocity(1e-3 * rng.normal(size=(s.beam.nodes, 6)))
    s.set_recording([0, s.beam.elements // 2])
    s.advance(10)  # compile, untimed
    k = calibrate(s.advance, target_s, k=256, fastest_of=1)
    times, best, med = time_calls(s.advance, k, repeats)
    return {
        "dt_s": dt, "steps_per_timing": k, "times_s": times,
        "steps_per_s": {"best": k / best, "median": k / med},
        "realtime_factor": {"best": k * dt / best, "median": k * dt / med},
    }  # fmt: skip


def main(argv=None):
    args, repeats, target = timing_args(__doc__, "intrinsic.json", argv)
    cases = []
    hdr = f"{'N':>4} {'scheme':>10} {'map':>7} {'iters':>5} {'dt [us]':>8} {'steps/s best':>13} {'median':>9} {'RTF best':>9} {'median':>7}"
    print(f"single thread, best/median of {repeats}\n{hdr}\n{'-' * len(hdr)}")
    for n in ELEMENTS:
        beam = bar(n)
        rows = [("lgvi", None, None)] + [("intrinsic", m, i) for m in ("cn", "pade22", "pade23") for i in (0, 1)]
        for scheme, time_map, iters in rows:
            if scheme == "lgvi":
                dt = LieGroupScheme.default_step_s(beam)
                s = LieGroupScheme(beam, dt, n_iter=2)
            else:
                dt = 1.0 / FS
                s = IntrinsicScheme(beam, dt, time_map=time_map, midpoint_iters=iters)
            c = time_scheme(s, dt, repeats, target)
            c.update({"elements": n, "scheme": scheme, "time_map": time_map, "midpoint_iters": iters,
                      "omega_max_dt": ra.linear_model(beam).omega_max * dt})  # fmt: skip
            cases.append(c)
            print(f"{n:>4} {scheme:>10} {time_map or '-':>7} {'-' if iters is None else iters:>5} {dt * 1e6:>8.3f} "
                  f"{c['steps_per_s']['best']:>13.0f} {c['steps_per_s']['median']:>9.0f} "
                  f"{c['realtime_factor']['best']:>9.3f} {c['realtime_factor']['median']:>7.3f}", flush=True)  # fmt: skip
    result = {
        "benchmark": "intrinsic vs lgvi advance throughput, reference bar L=0.5 m r=5 mm steel free-free",
        "sample_rate_hz": FS, "repeats": repeats, "target_timing_s": target, "quick": args.quick, "cases": cases,
    }  # fmt: skip
    write_result(result, args.out, "bench_intrinsic.py", argv)


if __name__ == "__main__":
    main()
