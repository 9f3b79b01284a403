"""The floored filter as the cure of the folded stiff modes, measured against the fold-free K
(docs/theory.md §15.11, §15.12). At one step per sample a floored filter keeps a stiff mode
at ``x φ(x) → F`` (``filter_floor=F``), so it sounds at ``arccos(1 − F/2)/(2πΔt)`` instead of
folding down: no extra steps, but a stability margin of ``4 − F`` against the geometric shift
of a loud note. For each bar preset and floor, at K = 1 with the β planned for K = 1:

* ``lowest_fold_hz``: the lowest sounding frequency of an in-plane (planar scene) or any (3D) mesh mode above Nyquist
  (``cos θ = 1 − x φ(x)/2`` of the floored φ, the linear modes);
* the render (the preset's strike, 0.3 s, physical units) on ``lgvi-filtered`` with the floor
  (3D: the planar twin has no numerator; a planar motion steps the same, §15.9), its spectral
  peaks below 20 kHz within 80 dB of the loudest partial that have neither a ``lgvi-planar``
  partner (same mesh) nor an exact Timoshenko partial within 5 cents, and the largest error
  of its partials below 5 kHz against exact Timoshenko (cents);
* ``spectrum``: the eigenvalues of the K = 1 step linearised about the loud states of the
  preset's strike (at ``--scales`` × its hammer speed: 1 = velocity 127, the loudest the
  Instrument plays), ``Δt² M⁻¹ K_eff`` (``filtered_floor.frozen_spectrum``, node 0 held): a
  real eigenvalue outside [0, 4] is a leapfrog instability;
* the real-time factors of the floored render and of the preset on its fold-free plan (K > 1).

Run from the repository root (the memo off; a few minutes)::

    PYTHONPATH=. python3 benchmarks/floor_vs_fold.py [--presets glockenspiel-bar] [--floors 0,3,3.5,3.73]
"""
import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ["REISSNER_AUDIO_CACHE_DIR"] = "off"  # (read per call) no floored or K = 1 plan memoised

import argparse  # noqa: E402
import dataclasses  # noqa: E402
import math  # noqa: E402
import sys  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402
from _common import RESULTS, write_result  # noqa: E402
from filtered_floor import frozen_spectrum  # noqa: E402
from folded_modes import AUDIBLE_HZ, INPLANE, exact_partials_hz  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tests"))

import reissner_audio as ra  # noqa: E402
import reissner_audio.schemes.filtered as filtered  # noqa: E402
from _spectra import unpartnered_peaks  # noqa: E402
from reissner_audio.engine.planner import nonlinear_choice, planar_equivalent  # noqa: E402
from reissner_audio.model.linear import linear_model  # noqa: E402
from reissner_audio.schemes.base import SCHEMES  # noqa: E402
from reissner_audio.studies.analysis import spectrum_peaks_db  # noqa: E402

PRESETS = ("steel-bar", "chime-tube", "glockenspiel-bar")
SHIPPED = SCHEMES["lgvi-filtered"]


def floored(floor: float):
    class Floored(SHIPPED):
        def __init__(self, *args, **kw):
            super().__init__(*args, filter_floor=floor, **kw)

    return Floored


def k1_plan(scene):
    """The plan before the fold-free K (K = 1, its β)."""
    real = filtered.FOLD_FLOOR_HZ
    filtered.FOLD_FLOOR_HZ = 0.0
    try:
        return nonlinear_choice(scene)
    finally:
        filtered.FOLD_FLOOR_HZ = real


def lowest_fold_hz(scene, beta, floor, oversample=1):
    fs = scene.render.sample_rate_hz
    dt = 1.0 / (oversample * fs)
    moved = planar_equivalent(scene)
    w = np.asarray(linear_model((moved or scene).beam).modes(components=INPLANE if moved else None)[0])
    a, b, c = filtered.floor_coefficients(beta, floor)
    x = (w[w > math.pi * fs] * dt) ** 2
    th = np.arccos(1.0 - 0.5 * x * filtered.filter_gain(x, b, c, a))
    return float(th.min() / (2 * math.pi * dt)) if len(th) else None


def on_floor(scene, beta, floor, oversample=1):
    """``scene`` (in the x–y plane if it is planar) on lgvi-filtered at ``oversample`` with β
    (``floor``: :func:`render_with` registers it)."""
    moved = planar_equivalent(scene) or scene
    return dataclasses.replace(moved, render=dataclasses.replace(moved.render, scheme="lgvi-filtered", oversample=oversample,
                                                                 filter_beta=beta))  # fmt: skip


def render_with(scene, floor):
    SCHEMES["lgvi-filtered"] = floored(floor)
    try:
        return ra.render(scene)
    finally:
        SCHEMES["lgvi-filtered"] = SHIPPED


def partial_error_cents(x, fs, exact, f_max=5000.0, floor_db=-60.0):
    """Largest |cents| of a peak within 2 % of an exact partial below ``f_max``."""
    f, _ = spectrum_peaks_db(x, fs, fmin_hz=20.0, fmax_hz=f_max * 1.05, floor_db=floor_db)
    worst = 0.0
    for e in exact[exact < f_max]:
        near = f[np.abs(f / e - 1) < 0.02]
        if len(near):
            worst = max(worst, float(np.min(np.abs(1200 * np.log2(near / e)))))
    return worst


def loud_spectra(scene, beta, floor, scale, times_s, oversample=1):
    """``[min, max]`` of the real eigenvalues of the floored step about the states of the
    floored run of ``scene`` (hammer speed × ``scale``) at ``times_s``."""
    sc = on_floor(scene, beta, floor, oversample)
    ex = tuple(dataclasses.replace(e, speed_m_s=e.speed_m_s * scale) if getattr(e, "speed_m_s", None) else e for e in sc.excitations)
    sc = dataclasses.replace(sc, excitations=ex)
    SCHEMES["lgvi-filtered"] = floored(floor)
    try:
        s = ra.Synth(sc)
        s.prepare(sc.render.sample_rate_hz, 64)
        done, out = 0, []
        for t in times_s:
            n = int(round(t * sc.render.sample_rate_hz)) - done
            if n > 0:
                s.process(n)
                done += n
            sch = s._scheme
            probe = SHIPPED(sch.beam, sch.dt_s, check_stability=False, filter_beta=beta, filter_floor=floor)
            lam = frozen_spectrum(probe, sch.q, sch.r).real
            out.append({"t_s": t, "re_min": float(lam.min()), "re_max": float(lam.max())})
        return out
    finally:
        SCHEMES["lgvi-filtered"] = SHIPPED


def measure(name, floors, scales, times_s, duration_s, oversample=1):
    base = {"render.duration_s": duration_s, "render.tail": "cut", "render.normalize": "none"}
    scene = ra.load_preset(name, base)
    fs = scene.render.sample_rate_hz
    _, k1, beta = k1_plan(scene)
    if oversample != 1:  # the fold-free plan's β
        beta = nonlinear_choice(scene)[2]
    moved = planar_equivalent(scene)
    ref = moved or scene  # the explicit reference: its stiff modes above Nyquist are decimated
    expl = ra.render(dataclasses.replace(ref, render=dataclasses.replace(ref.render, scheme="lgvi-planar" if moved else "lgvi")))
    fold_free = ra.render(scene)  # the shipped plan: fold-free K
    exact = exact_partials_hz(scene.beam)
    row = {"preset": name, "k1_beta": beta, "k1_planned": k1, "fold_free_scheme": fold_free.scheme,
           "fold_free_oversample": fold_free.oversample, "fold_free_realtime": fold_free.realtime_factor,
           "fold_free_partial_error_cents": partial_error_cents(fold_free.audio[:, 0], fs, exact), "floors": []}  # fmt: skip
    print(f"\n{name}: beta {beta} (K = 1 plan{'' if oversample == 1 else ', fold-free plan'}); fold-free plan {fold_free.scheme} K = {fold_free.oversample} "
          f"x{fold_free.realtime_factor:.2f} real time, partials <= {row['fold_free_partial_error_cents']:.3f} c", flush=True)
    for fl in floors:
        res = render_with(on_floor(scene, beta, fl, oversample), fl)
        extra = [unpartnered_peaks(res.audio[:, ch], expl.audio[:, ch], fs, exact, -80.0, 5.0, AUDIBLE_HZ)
                 for ch in range(res.audio.shape[1])]  # fmt: skip
        r = {"floor": fl, "oversample": res.oversample, "realtime": res.realtime_factor,
             "lowest_fold_hz": lowest_fold_hz(scene, beta, fl, oversample),
             "extra_peaks": [[(round(f, 1), round(d, 1)) for f, d in e] for e in extra],
             "loudest_extra_below_16k_db": max((d for e in extra for f, d in e if f < 16000), default=None),
             "loudest_extra_below_20k_db": max((d for e in extra for f, d in e), default=None),
             "partial_error_cents": partial_error_cents(res.audio[:, 0], fs, exact),
             "spectra": {str(s): loud_spectra(scene, beta, fl, s, times_s, oversample) for s in scales}}  # fmt: skip
        row["floors"].append(r)
        spec = "; ".join(f"x{s}: " + " ".join(f"[{d['re_min']:.3f}, {d['re_max']:.3f}]" for d in v) for s, v in r["spectra"].items())
        print(f"  F = {fl:g}: K = {r['oversample']} x{r['realtime']:.2f} real time, lowest fold {r['lowest_fold_hz']:.0f} Hz, "
              f"unpartnered peaks {[len(e) for e in extra]} (loudest: {[max(e, key=lambda p: p[1], default=None) for e in r['extra_peaks']]}), loudest <16k {r['loudest_extra_below_16k_db']} dB, <20k "
              f"{r['loudest_extra_below_20k_db']} dB; partials <= {r['partial_error_cents']:.3f} c; spectra {spec}", flush=True)  # fmt: skip
    return row


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--presets", nargs="*", default=list(PRESETS))
    ap.add_argument("--floors", default="0,3,3.5,3.73")
    ap.add_argument("--scales", default="1,3", help="hammer speeds (× the preset's) of the linearised states")
    ap.add_argument("--times", default="0.0002,0.0005,0.001,0.003", help="times (s) of the linearised states")
    ap.add_argument("--duration", type=float, default=0.3)
    ap.add_argument("--oversample", type=int, default=1, help="K of the floored renders (> 1: the fold-free plan's β)")
    ap.add_argument("--out", default=str(RESULTS / "floor_vs_fold.json"))
    args = ap.parse_args()
    floors = [float(f) for f in args.floors.split(",")]
    scales = [float(s) for s in args.scales.split(",")]
    times = [float(t) for t in args.times.split(",")]
    rows = [measure(n, floors, scales, times, args.duration, args.oversample) for n in args.presets]
    write_result({"duration_s": args.duration, "oversample": args.oversample, "times_s": times, "rows": rows}, args.out,
                 __file__, sys.argv)  # fmt: skip


if __name__ == "__main__":
    main()
