"""The bar of issue 5, measured: the ``steel-bar`` scene, nonlinear, its partials below
5 kHz within 1 cent of the converged model, faster than real time on one core.

The planner (``plan(scene, tolerance_cents=1, allow_linear=False)``) picks the model:
the scene moves in the x–z plane, so it is turned about x and run by the planar
scheme, with the mesh and oversampling the tolerance asks for. The converged
reference is the 3D explicit scheme ("lgvi") on a much finer mesh (two of them, to show
the reference itself has converged). Partial frequencies are least-squares fits of
damped sinusoids to the first pickup (the same estimator for every render), started
from the reference's spectral peaks; they are also compared with the exact Timoshenko
frequencies (tests/reference_solutions.py), an independent check. Real-time factor and
the 99th-percentile time per 64-sample block come from rendering block by block
(``reissner_audio.engine.timing.block_timing``), in the same run for every model listed.

Run: ``PYTHONPATH=. python3 benchmarks/bench_bar.py`` (about 2 minutes); writes
``benchmarks/results/bar.json``.
"""
from __future__ import annotations

import argparse
import dataclasses
import json
import os
import sys
import time
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # one core, and no idle BLAS threads

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent / "tests"))

import reference_solutions as ref  # noqa: E402
import reissner_audio as ra  # noqa: E402
from reissner_audio.studies.analysis import fit_sinusoids, spectral_peaks  # noqa: E402
from reissner_audio.engine.planner import plan  # noqa: E402
from reissner_audio.engine.timing import block_timing  # noqa: E402

BAND_HZ = 5000.0


def scene_with(base: ra.Scene, **render) -> ra.Scene:
    return dataclasses.replace(base, render=dataclasses.replace(base.render, **render))


def fitted_partials(audio: np.ndarray, fs: float, guesses: np.ndarray) -> np.ndarray:
    t = np.arange(len(audio)) / fs
    f, _ = fit_sinusoids(t, audio, guesses, damped=True)
    return f


def cents(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return 1200.0 * np.log2(a / b)


def exact_partials(beam: ra.Beam, n: int) -> np.ndarray:
    m, s = beam.material, beam.section
    return np.asarray(ref.timoshenko_bending_frequencies(
        "free-free", n, beam.length_m, m.density_kg_m3, m.young_pa, m.shear_modulus_pa,
        s.area_m2, s.second_moments_m4[1], s.shear_coefficient(m.poisson),
    ))  # fmt: skip


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seconds", type=float, default=1.0, help="audio rendered for the partials (s)")
    ap.add_argument("--reference-elements", type=int, nargs=2, default=(96, 128))
    ap.add_argument("--timing-seconds", type=float, default=2.0)
    ap.add_argument("--json", default=str(HERE / "results" / "bar.json"))
    args = ap.parse_args(argv)

    base = ra.load_preset("steel-bar", overrides={"render.duration_s": args.seconds, "render.normalize": "none"})
    fs = base.render.sample_rate_hz
    planned = plan(base, tolerance_cents=1.0, band_hz=BAND_HZ, allow_linear=False)
    print(f"plan: {planned.scheme}, {planned.elements} elements, oversample {planned.oversample}")
    for r in planned.reasons:
        print("  -", r)

    exact = exact_partials(base.beam, 10)
    exact = exact[exact < BAND_HZ]
    models = {
        "planned": planned.scene,
        "lgvi N=32 (preset)": scene_with(base, scheme="lgvi"),
        "lgvi N=32 point lumping": dataclasses.replace(
            scene_with(base, scheme="lgvi"), beam=dataclasses.replace(base.beam, inertia_lumping="point")
        ),
    }
    for n in args.reference_elements:
        models[f"reference lgvi N={n}"] = dataclasses.replace(
            scene_with(base, scheme="lgvi"), beam=dataclasses.replace(base.beam, elements=n)
        )
    audio, wall = {}, {}
    for name, sc in models.items():
        t0 = time.perf_counter()
        audio[name] = ra.render(sc).audio[:, 0]
        wall[name] = time.perf_counter() - t0
    ref_name = f"reference lgvi N={args.reference_elements[1]}"
    # start each fit at the reference's spectral peak nearest an exact partial (a weak
    # partial without a peak of its own near it starts at the exact frequency)
    peaks = spectral_peaks(audio[ref_name], fs, 40, fmin_hz=50.0, rel_height=1e-7)
    near = [peaks[np.argmin(abs(peaks - e))] for e in exact]
    guesses = np.array([p if abs(p / e - 1) < 2e-3 else e for p, e in zip(near, exact)])
    f_ref = fitted_partials(audio[ref_name], fs, guesses)
    rows = {}
    print(f"\npartials below {BAND_HZ:g} Hz (cents against the N={args.reference_elements[1]} reference; "
          "and against exact Timoshenko)")  # fmt: skip
    print("  reference (Hz):", np.round(f_ref, 2))
    for name in models:
        own = spectral_peaks(audio[name], fs, 40, fmin_hz=50.0, rel_height=1e-7)  # its own peaks near the reference's
        start = np.array([own[np.argmin(abs(own - g))] if abs(own[np.argmin(abs(own - g))] / g - 1) < 2e-2 else g for g in guesses])
        f = f_ref if name == ref_name else fitted_partials(audio[name], fs, start)
        c_ref, c_ex = cents(f, f_ref), cents(f, exact)
        rows[name] = {
            "partials_hz": f.tolist(), "cents_vs_reference": c_ref.tolist(), "cents_vs_exact": c_ex.tolist(),
            "max_abs_cents_vs_reference": float(np.abs(c_ref).max()), "render_wall_s": wall[name],
        }  # fmt: skip
        print(f"  {name:28s} max |Δ| {np.abs(c_ref).max():6.3f} c (exact: {np.abs(c_ex).max():6.3f} c)  "
              + " ".join(f"{c:+.2f}" for c in c_ref))  # fmt: skip
    print(f"\nreal-time factor, 64-sample blocks, {args.timing_seconds:g} s, one run:")
    for name in ("planned", "lgvi N=32 (preset)", "lgvi N=32 point lumping"):
        block_timing(scene_with(models[name], duration_s=0.05), seconds=0.02)  # compile / warm up
        bt = block_timing(models[name], seconds=args.timing_seconds)
        rows[name].update(realtime_factor=bt.realtime_factor, p99_ms=bt.p99_ms, budget_ms=bt.budget_ms,
                          scheme=bt.scheme, oversample=bt.oversample)  # fmt: skip
        print(f"  {name:28s} {bt.scheme:12s} K={bt.oversample:3d}  RTF {bt.realtime_factor:5.2f}  "
              f"p99 {bt.p99_ms:.3f} ms (budget {bt.budget_ms:.3f} ms)")  # fmt: skip
    p = rows["planned"]
    met = bool(p["max_abs_cents_vs_reference"] < 1.0 and p["realtime_factor"] >= 1.0)
    print(f"\nbar (within 1 cent below 5 kHz at RTF >= 1): {'met' if met else 'NOT met'}")
    out = Path(args.json)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps({"plan": {"scheme": planned.scheme, "elements": planned.elements,
                                        "oversample": planned.oversample}, "exact_hz": exact.tolist(),
                               "models": rows, "bar_met": met}, indent=2))  # fmt: skip
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
