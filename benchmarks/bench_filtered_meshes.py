"""What a coarser mesh would buy ``lgvi-filtered`` (docs/theory.md §15.7): its real-time
factor on the forced-3D steel bar at K = 1 and on ``whirling-rod`` at K = 2 over the
meshes that the filter's warp offset (``benchmarks/filter_warp_offset.py``) would bring
within 1 cent, in one run.

``bench_realtime.py``'s scenes and timing (``render()`` of the scene as shipped, losses
on, compile untimed), the meshes changed; and the bare step: ``advance(k)`` of the
scheme on the scene's beam at its step, from a small kick, k calibrated to ~0.2 s
(``step_us``). The cases are timed in alternation, ``--repeats`` rounds, best kept, so
that a noisy neighbour hits all alike. Compare within the run: the machine is shared.

Run from the repository root:
    PYTHONPATH=. python3 benchmarks/bench_filtered_meshes.py [--duration 0.5] [--repeats 3] [--out PATH]
"""
import os

os.environ["NUMBA_NUM_THREADS"] = "1"  # before numba is imported (via reissner_audio)
os.environ.setdefault("OMP_NUM_THREADS", "1")

import argparse  # noqa: E402
import dataclasses  # noqa: E402

import bench_realtime as br  # noqa: E402
import numpy as np  # noqa: E402
from _common import RESULTS, calibrate, time_calls, write_result  # noqa: E402

import reissner_audio as ra  # noqa: E402
from reissner_audio.schemes.filtered import FilteredLieGroupScheme  # noqa: E402


def _rod(elements: int):
    def scene():
        sc = ra.load_preset("whirling-rod")
        return dataclasses.replace(sc, beam=dataclasses.replace(sc.beam, elements=elements))

    return scene


#: (scene, K): the bar at 24, 32 (shipped) and 48 (what K = 1 needs for 1 cent today); the rod at 64 and 88 (shipped)
CASES = {
    "steel-bar-3d N=24": (lambda: br.forced_3d_steel_bar(24), 1),
    "steel-bar-3d N=32": (lambda: br.forced_3d_steel_bar(32), 1),
    "steel-bar-3d N=48": (lambda: br.forced_3d_steel_bar(48), 1),
    "whirling-rod N=64": (_rod(64), 2),
    "whirling-rod N=88": (_rod(88), 2),
}


def bare_step(scene, k: int):
    """``(advance, dt_s)`` of the scheme on the scene's beam at ``K = k``, kicked."""
    beam = scene.beam
    dt = 1.0 / (scene.render.sample_rate_hz * k)
    s = FilteredLieGroupScheme(beam, dt)
    v = np.zeros((beam.nodes, 6))
    v[beam.nodes // 3, 4] = v[beam.nodes // 2, 5] = 0.05  # a small kick in both planes
    s.set_velocity(v)
    s.advance(100)  # compile, untimed
    return s.advance, dt


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=0.5, help="audio seconds per render (default 0.5)")
    ap.add_argument("--repeats", type=int, default=3, help="rounds over all cases (best kept)")
    ap.add_argument("--out", default=str(RESULTS / "filtered_meshes.json"))
    args = ap.parse_args(argv)
    for name, (scene, _) in CASES.items():
        br.SCENES[name] = scene
    runs = {name: [] for name in CASES}
    steps = {name: bare_step(scene(), k) for name, (scene, k) in CASES.items()}
    calls = {name: calibrate(adv, 0.2) for name, (adv, _) in steps.items()}
    step_s = {name: [] for name in CASES}
    for _ in range(args.repeats):
        for name, (_, k) in CASES.items():
            runs[name].append(br.timing(name, "lgvi-filtered", k, args.duration, 1))
            step_s[name].append(time_calls(steps[name][0], calls[name], 1)[1] / calls[name])
    result = {"cases": {}}
    for name, ts in runs.items():
        ok = [t for t in ts if "realtime_factor" in t]
        best = max(ok, key=lambda t: t["realtime_factor"]) if ok else ts[0]
        best["step_us"] = 1e6 * min(step_s[name])
        result["cases"][name] = best
        rtf = best.get("realtime_factor")
        print(f"{name:>20}  K = {best.get('oversample', '?')}  " + (f"{rtf:6.2f}x real time" if rtf else best["failed"])
              + f"   bare step {best['step_us']:6.2f} µs")  # fmt: skip
    write_result(result, args.out, "bench_filtered_meshes.py", argv)


if __name__ == "__main__":
    main()
