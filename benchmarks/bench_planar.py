"""Throughput of the planar scheme "lgvi-planar" against the 3D "lgvi", in one run.

The docs/theory.md §4 reference bar (L = 0.5 m, r = 5 mm circular steel, free-free, N = 32,
Δt = 0.85 µs), kicked in-plane (a small transverse velocity near one end, along e2),
advanced single-threaded by both schemes with the default n_iter = 8 (the node solve
stops at round-off, after 2–3 iterations at this step). For each scheme: warm-up
(compilation, untimed), k steps calibrated so one ``advance(k)`` takes ~0.3 s, then best
and median of 5 timings with ``time.perf_counter``, reported as node-steps per second
``k (N+1)/t`` and real-time factor ``k Δt/t``. The two schemes are timed in alternation
(3D, planar, 3D, planar, …) so a noisy neighbour on the shared machine hits both alike.

It also checks that both schemes end in the same state (they are bit-identical on planar
motion) and reports the in-plane and 3D stability limits of the bar and of a flat bar
bent edgewise (where the planar scheme also takes a larger step).

Run from the repository root:  PYTHONPATH=. python3 benchmarks/bench_planar.py [--quick] [--out PATH]
``--quick`` (2 repeats, ~0.05 s timings) is a smoke test; results go to
``benchmarks/results/planar.json`` unless ``--out`` is given.
"""
import os

os.environ["NUMBA_NUM_THREADS"] = "1"  # before numba is imported (via reissner_audio)

import statistics
import time

import numpy as np
from _common import calibrate, timing_args, write_result

import reissner_audio as ra
from reissner_audio.schemes.lgvi import LieGroupScheme
from reissner_audio.schemes.planar import PlanarLieGroupScheme, inplane_omega_max

DT_S = 0.85e-6
ELEMENTS = 32


def reference_bar(section=None) -> ra.Beam:
    return ra.Beam(length_m=0.5, section=section or ra.Section.circle(radius_m=0.005),
                   material=ra.Material.steel(), elements=ELEMENTS)  # fmt: skip


def make(cls, beam):
    s = cls(beam, DT_S)
    v = np.zeros((beam.nodes, 6))
    v[1, 4] = 0.1  # small in-plane transverse kick near one end (along e2 = y)
    s.set_velocity(v)
    s.advance(10)  # warm-up: compilation, not timed
    return s


def limits(beam):
    w3, wp = ra.linear_model(beam).omega_max, inplane_omega_max(beam)
    return {
        "omega_max_3d_rad_s": w3, "omega_max_inplane_rad_s": wp,
        "limit_3d_s": LieGroupScheme.stability_limit_s(beam), "limit_planar_s": PlanarLieGroupScheme.stability_limit_s(beam),
        "step_ratio": PlanarLieGroupScheme.stability_limit_s(beam) / LieGroupScheme.stability_limit_s(beam),
    }  # fmt: skip


def main(argv=None):
    args, repeats, target = timing_args(__doc__, "planar.json", argv)
    beam = reference_bar()
    schemes = {"lgvi": make(LieGroupScheme, beam), "lgvi-planar": make(PlanarLieGroupScheme, beam)}
    ks = {name: calibrate(s.advance, target) for name, s in schemes.items()}
    times = {name: [] for name in schemes}
    for _ in range(repeats):
        for name, s in schemes.items():
            t0 = time.perf_counter()
            s.advance(ks[name])
            times[name].append(time.perf_counter() - t0)
    # the same trajectory from rest: both schemes must agree bit for bit
    a, b = (make(cls, beam) for cls in (LieGroupScheme, PlanarLieGroupScheme))
    a.advance(20_000)
    b.advance(20_000)
    identical = bool(np.array_equal(a.r, b.r) and np.array_equal(a.q, b.q) and np.array_equal(a.xi, b.xi))
    cases = {}
    nodes = beam.nodes
    print(f"reference bar N = {ELEMENTS}, dt = {DT_S * 1e6:g} us, single thread, best/median of {repeats}")
    print(f"{'scheme':>12} {'k':>8} {'Mnode-st/s best':>15} {'median':>8} {'RTF best':>9} {'median':>8}")
    for name in schemes:
        best, med = min(times[name]), statistics.median(times[name])
        k = ks[name]
        cases[name] = {
            "steps_per_timing": k, "times_s": times[name],
            "node_steps_per_s": {"best": k * nodes / best, "median": k * nodes / med},
            "realtime_factor": {"best": k * DT_S / best, "median": k * DT_S / med},
        }
        c = cases[name]
        print(f"{name:>12} {k:>8} {c['node_steps_per_s']['best'] / 1e6:>15.2f} {c['node_steps_per_s']['median'] / 1e6:>8.2f} "
              f"{c['realtime_factor']['best']:>9.3f} {c['realtime_factor']['median']:>8.3f}")  # fmt: skip
    ratio = {q: cases["lgvi-planar"]["node_steps_per_s"][q] / cases["lgvi"]["node_steps_per_s"][q] for q in ("best", "median")}
    print(f"planar / 3D speed: best {ratio['best']:.2f}x, median {ratio['median']:.2f}x; "
          f"same state after 2e4 steps: {identical}")  # fmt: skip
    lim = {
        "reference_bar": limits(beam),
        "flat_bar_30x5mm_edgewise": limits(reference_bar(ra.Section.rectangle(width_m=0.03, thickness_m=0.005))),
        "flat_bar_5x30mm_flatwise": limits(reference_bar(ra.Section.rectangle(width_m=0.005, thickness_m=0.03))),
    }
    for name, d in lim.items():
        print(f"{name}: omega_max 3D {d['omega_max_3d_rad_s']:.6g}, in-plane {d['omega_max_inplane_rad_s']:.6g} rad/s "
              f"-> planar step limit {d['step_ratio']:.3f}x the 3D one")  # fmt: skip
    result = {
        "benchmark": "lgvi-planar vs lgvi advance throughput, reference bar L=0.5 m r=5 mm steel free-free, in-plane kick",
        "elements": ELEMENTS, "nodes": nodes, "dt_s": DT_S, "n_iter": 8, "repeats": repeats, "target_timing_s": target,
        "quick": args.quick, "cases": cases, "speed_ratio_planar_over_3d": ratio, "bit_identical_after_20000_steps": identical,
        "stability_limits": lim,
    }  # fmt: skip
    write_result(result, args.out, "bench_planar.py", argv)


if __name__ == "__main__":
    main()
