"""Cost of the string in tune: ``strain_map = "mean6"`` at 48 elements (shipped) and
``"mean4"`` at 64 against the plain mean chart at 72 (what shipped before), in one run.

The steel-string preset's beam, lossy as shipped, stepped by ``lgvi-planar`` and
``lgvi`` at the step the preset's ``oversample = "auto"`` picks for that mesh (its K
per 48 kHz sample), from a small transverse kick. For each configuration: warm-up
(compilation, untimed), k steps calibrated so one ``advance(k)`` takes ~0.3 s, then best
and median of 5 timings, reported as the real-time factor ``k Δt/t`` (simulated seconds
per wall second); the configurations are timed in alternation so a noisy neighbour hits
all alike. Also printed: the worst of the first 20 played partials (cents, both planes)
against the exact pinned pretensioned Timoshenko string
(``tests/test_preset_tuning.py``'s references).

Run from the repository root:  PYTHONPATH=. python3 benchmarks/bench_strings.py [--quick] [--out PATH]
``--quick`` (2 repeats, ~0.05 s timings) is a smoke test; results go to
``benchmarks/results/strings.json`` unless ``--out`` is given.
"""
import os

os.environ["NUMBA_NUM_THREADS"] = "1"  # before numba is imported (via reissner_audio)

import statistics
import sys
import time
from pathlib import Path

import numpy as np
from _common import calibrate, timing_args, write_result

from reissner_audio.presets.loader import load_preset
from reissner_audio.schemes.lgvi import LieGroupScheme
from reissner_audio.schemes.planar import PlanarLieGroupScheme

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tests"))
from test_mean4 import _played_cents  # noqa: E402  (the closed-form references)

CONFIGS = (("mean", 72), ("mean4", 64), ("mean6", 48), ("mean", 48))


def make(cls, scene):
    _, dt = scene.oversampling()
    s = cls(scene.beam, dt)
    v = np.zeros((scene.beam.nodes, 6))
    v[scene.beam.nodes // 3, 4] = 0.01  # small transverse kick (along e2, in the plane)
    s.set_velocity(v)
    s.advance(10)  # warm-up: compilation, not timed
    return s, dt


def main(argv=None):
    args, repeats, target = timing_args(__doc__, "strings.json", argv)
    result = {"configs": {}}
    for cls in (PlanarLieGroupScheme, LieGroupScheme):
        runs = {}
        for chart, n in CONFIGS:
            scene = load_preset("steel-string", {"beam.strain_map": chart, "beam.elements": n})
            s, dt = make(cls, scene)
            runs[(chart, n)] = (s, dt, calibrate(s.advance, target), scene)
        times = {key: [] for key in runs}
        for _ in range(repeats):
            for key, (s, dt, k, _) in runs.items():
                t0 = time.perf_counter()
                s.advance(k)
                times[key].append(time.perf_counter() - t0)
        base = None
        for (chart, n), (s, dt, k, scene) in runs.items():
            rtf = k * dt / min(times[(chart, n)])
            base = base or rtf
            c = _played_cents(scene)
            worst = float(c.flat[np.abs(c).argmax()])
            K = scene.oversampling()[0]
            name = f"{cls.name} {chart} N={n}"
            result["configs"][name] = {
                "K": K, "dt_s": dt, "rtf_best": rtf, "rtf_median": k * dt / statistics.median(times[(chart, n)]),
                "speed_vs_mean72": rtf / base, "worst_of_20_cents": worst,
            }  # fmt: skip
            print(f"{name:28s} K={K:2d}  RTF {rtf:7.3f}  ({rtf / base:.2f}x of mean N=72)  worst of 20: {worst:+.3f} c")
    write_result(result, args.out, "bench_strings.py", argv)


if __name__ == "__main__":
    main()
