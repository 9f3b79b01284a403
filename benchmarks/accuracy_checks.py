"""The accuracy figures the README quotes outside the work–precision and stability
examples, each recomputed here (one run, printed, and written to
``benchmarks/results/accuracy_checks.json``):

``intrinsic-options``
    The intrinsic scheme's large-step, large-amplitude drift and what each option does:
    stability-map cells of the pinned strip (N = 8) with the defaults, ``time_map =
    "pade23"``, ``midpoint_iters = 3`` and both (pade23, 2 iterations); the pinned strip
    at its full strike (N = 32), partials against ``lgvi`` at K = 1, 2, 4; the (2,3)
    Padé map's T60 at one and two steps per sample.
``glide-mesh``
    The mesh error of the pinned strip's gliding fundamental at its full strike
    (``lgvi``, N = 32, 64 against 128): its frequency period by period, from the zero
    crossings of the band-passed pickup over 0.02–0.38 s.
``sample-rate-step``
    What ``validate``'s sample-rates check sees on the pinned strip: the fitted
    fundamental (the check's own fit and window) at 48 kHz for K, 2K, 4K, and at each
    rate's own step.

Run from the repository root (about 2 minutes for all; one section by name)::

    PYTHONPATH=. python3 benchmarks/accuracy_checks.py [intrinsic-options|glide-mesh|sample-rate-step]
"""
import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse  # noqa: E402
import datetime  # noqa: E402
import json  # noqa: E402
import math  # noqa: E402

import numpy as np  # noqa: E402
from _common import RESULTS, environment  # noqa: E402

import reissner_audio as ra  # noqa: E402

ROBUST = {"time_map": "pade23", "midpoint_iters": 2}


def intrinsic_options() -> dict:
    from reissner_audio.studies.partials import match_partials, measure_partials
    from reissner_audio.studies.stability import stability_map

    out = {"cells": {}, "full_strike": {}, "pade23_t60_s": {}}
    variants = {"defaults": {}, "pade23": {"time_map": "pade23"}, "midpoint_iters=3": {"midpoint_iters": 3}, "both": ROBUST}
    print("stability-map cells, pinned strip N = 8 (largest pitch error against the step-converged reference, cents)")
    print(f"  {'ω_maxΔt, strength':<18}" + "".join(f"{v:>18}" for v in variants))
    cells = ((16.0, 0.3), (32.0, 0.1), (32.0, 0.3))
    errs = {}
    for name, opts in variants.items():
        m = stability_map("pinned-strip", "intrinsic", omega_dt=(16.0, 32.0), strengths=(0.1, 0.3),
                          overrides={"beam.elements": 8}, force_refused=False, scheme_options=opts)  # fmt: skip
        errs[name] = {f"{x:g}/{a:g}": m.cell(x, a).error_cents for x, a in cells}
    for x, a in cells:
        key = f"{x:g}/{a:g}"
        print(f"  {key:<18}" + "".join(f"{errs[v][key]:>18.3g}" for v in variants))
    out["cells"] = errs

    print("pinned strip at its full strike, N = 32: partials (cents) against lgvi; and the render's wall time")
    base = {"render.duration_s": 0.3, "render.normalize": "none"}
    ref = ra.render(ra.load_preset("pinned-strip", {**base, "render.scheme": "lgvi"}))
    fs = ref.sample_rate_hz
    p = measure_partials(ref.audio[:, 0], fs, 4000.0, n_max=6)
    print(f"  lgvi partials (Hz): {np.round(p.freqs_hz, 1)}")
    for name, opts in (("defaults", {}), ("midpoint_iters=2", {"midpoint_iters": 2}), ("both", ROBUST)):
        for k in (1, 2, 4):
            over = {**base, "render.scheme": "intrinsic", "render.oversample": k,
                    **{f"render.scheme_options.{o}": v for o, v in opts.items()}}  # fmt: skip
            r = ra.render(ra.load_preset("pinned-strip", over))
            e = match_partials(p.freqs_hz, r.audio[:, 0], fs, 4000.0)
            out["full_strike"][f"{name} K={k}"] = [float(x) for x in e]
            print(f"  {name:<17} K = {k}: {np.round(e, 1)}  ({r.wall_time_s:.2f} s)")

    print("(2,3) Padé: T60 of a partial from its damping per step, |R(iωΔt)|")
    for k in (1, 2):
        for f in (5000.0, 10000.0, 15000.0):
            z = 1j * 2 * math.pi * f / (k * 48000.0)
            r = abs((1 + 2 * z / 5 + z * z / 20) / (1 - 3 * z / 5 + 3 * z * z / 20 - z**3 / 60))
            t60 = -6.9078 / (math.log(r) * k * 48000.0)
            out["pade23_t60_s"][f"K={k} {f:g} Hz"] = t60
            print(f"  K = {k}, {f / 1000:g} kHz: T60 {t60:.3g} s")
    return out


def _periods(x: np.ndarray, fs: float, lo: float, hi: float, t0: float, t1: float):
    """Period-by-period frequency (Hz) of the band-passed ``x`` from its upward zero
    crossings over ``[t0, t1]`` s. (Not :func:`reissner_audio.studies.analysis.instantaneous_frequency`:
    its Hilbert phase needs one partial alone in the band, and over this glide it swings
    by up to 1800 cents where the periods move smoothly.)"""
    from scipy.signal import butter, sosfiltfilt

    y = sosfiltfilt(butter(4, [lo, hi], "bandpass", fs=fs, output="sos"), x)
    i0, i1 = int(t0 * fs), int(t1 * fs)
    z = np.where((y[i0 : i1 - 1] < 0) & (y[i0 + 1 : i1] >= 0))[0] + i0
    tz = (z + (-y[z] / (y[z + 1] - y[z]))) / fs
    return tz[:-1], 1.0 / np.diff(tz)


def glide_mesh() -> dict:
    base = {"render.duration_s": 0.4, "render.normalize": "none", "render.highpass_hz": 0.0, "render.scheme": "lgvi"}
    tracks = {}
    for n in (32, 64, 128):
        r = ra.render(ra.load_preset("pinned-strip", {**base, "beam.elements": n}))
        tracks[n] = _periods(r.audio[:, 0], r.sample_rate_hz, 90.0, 260.0, 0.02, 0.38)
        f = tracks[n][1]
        print(f"  N = {n:>3} (K = {r.oversample}): fundamental {f[0]:.1f} Hz → {f[-1]:.1f} Hz over {len(f)} periods")
    out = {}
    tr, fr = tracks[128]
    for n in (32, 64):
        fi = np.interp(tr, *tracks[n])
        m = (tr > 0.03) & (tr < 0.37)
        c = np.abs(1200 * np.log2(fi[m] / fr[m]))
        out[f"N={n}"] = {"median_cents": float(np.median(c)), "max_cents": float(c.max())}
        print(f"  N = {n} against N = 128: median {np.median(c):.2f} cents, worst {c.max():.2f}")
    return out


def sample_rate_step() -> dict:
    import dataclasses

    from reissner_audio.validate import _fit as V
    from reissner_audio.engine.renderer import render

    over = {"render.normalize": "none", "render.highpass_hz": 0.0, "render.duration_s": 0.225}
    t_a, t_b = 3.0e-3, 219.3e-3  # the check's window for this preset at strictness 5
    scene = ra.load_preset("pinned-strip", over)

    def fit(fs, k):
        sc = dataclasses.replace(scene, render=dataclasses.replace(scene.render, sample_rate_hz=fs, oversample=k))
        y, fr = V._analysis_rate(render(sc).audio[:, 0], fs, 50.9)
        t = np.arange(len(y)) / fr
        w = (t >= t_a) & (t < t_b)
        f, a = V._fit_first(t[w], y[w], V._guesses(y[w], fr, 25.0))
        return f, sc.oversampling()

    f0, (k0, _) = fit(48000.0, "auto")
    out = {}
    cases = [(48000.0, 2 * k0), (48000.0, 4 * k0)] + [(fs, "auto") for fs in (22050.0, 44100.0, 96000.0)]
    print(f"  48 kHz, K = {k0} (the reference): {f0:.4f} Hz")
    for fs, k in cases:
        f, (kk, dt) = fit(fs, k)
        c = 1200 * math.log2(f / f0)
        out[f"{fs:g} Hz K={kk}"] = c
        print(f"  {fs / 1000:g} kHz, K = {kk} (Δt {dt * 1e6:.4f} µs): {f:.4f} Hz, {c:+.3f} cent")
    return out


SECTIONS = {"intrinsic-options": intrinsic_options, "glide-mesh": glide_mesh, "sample-rate-step": sample_rate_step}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("section", nargs="*", choices=[*SECTIONS, []], help="sections to run (default: all)")
    args = ap.parse_args()
    names = args.section or list(SECTIONS)
    result = {}
    for name in names:
        print(f"== {name}")
        result[name] = SECTIONS[name]()
    result["env"] = environment()
    result["date"] = datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds")
    out = RESULTS / "accuracy_checks.json"
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(result, indent=1) + "\n")
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
