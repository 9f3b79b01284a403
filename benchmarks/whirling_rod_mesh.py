"""The mesh and filter of ``whirling-rod`` on ``lgvi-filtered`` (docs/theory.md §15.8): at
N = 48, 64, 88 and K = 1, 2, the planner's β (``planner.best_filter_beta``) and its
predicted worst partial below 5 kHz (mesh + step, cents), the partials *measured* at
small amplitude (the preset's strikes × 1e-3, lossless, 0.25 s, rendered with that β)
against exact clamped–free Timoshenko (``tests/reference_solutions.py``), and the K the
pilot asks for at the preset's amplitude (``planner.filtered_oversample``, with that β).

Run from the repository root (about a minute)::

    PYTHONPATH=. python3 benchmarks/whirling_rod_mesh.py [--meshes 48,64,88] [--ks 1,2]
"""
import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse  # noqa: E402
import dataclasses  # noqa: E402
import sys  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402
from _common import RESULTS, write_result  # noqa: E402

import reissner_audio as ra  # noqa: E402
from reissner_audio.engine.planner import best_filter_beta, filtered_oversample, space_errors_cents  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
from test_planner_filtered import cents, exact_partials, measured, quiet  # noqa: E402  (the exact references)

BAND_HZ = 5000.0


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--meshes", default="48,64,88", help="elements N (comma-separated)")
    ap.add_argument("--ks", default="1,2", help="steps per sample K (comma-separated)")
    ap.add_argument("--out", default=str(RESULTS / "whirling_rod_mesh.json"))
    args = ap.parse_args()
    rows = {}
    for n in (int(x) for x in args.meshes.split(",")):
        scene = ra.load_preset("whirling-rod", {"beam.elements": n})
        fs = scene.render.sample_rate_hz
        f_band, space = space_errors_cents(scene.beam, BAND_HZ)
        exact = exact_partials(scene.beam, "clamped-free")
        for k in (int(x) for x in args.ks.split(",")):
            beta, predicted = best_filter_beta(2 * np.pi * np.asarray(f_band) / (k * fs), space)
            q = quiet(dataclasses.replace(scene, render=dataclasses.replace(
                scene.render, duration_s=0.25, scheme="lgvi-filtered", oversample=k, filter_beta=beta)))  # fmt: skip
            res = ra.render(q)
            f = measured(res, q, exact, BAND_HZ)
            err = cents(f, exact[: len(f)])
            pilot = filtered_oversample(scene, k, fs, beta)
            rows[f"N={n} K={k}"] = {"beta": beta, "predicted_worst_cents": predicted, "measured_cents": err.tolist(),
                                    "measured_worst_cents": float(np.abs(err).max()), "ran_at_K": res.oversample,
                                    "pilot_K_at_preset_amplitude": pilot}  # fmt: skip
            print(f"N={n:3d} K={k}  beta {beta:.4f}  predicted worst {predicted:.3f} cent  measured worst "
                  f"{np.abs(err).max():.3f} ({len(f)} partials: {np.round(err, 2)})  pilot K at the preset's "
                  f"strikes {pilot}", flush=True)  # fmt: skip
    write_result({"rows": rows}, args.out, "whirling_rod_mesh.py", None)


if __name__ == "__main__":
    main()
