"""Stiff modes folded into the audible band by the step-filtered schemes (docs/theory.md
§15.12), measured: each preset the planner runs on ``lgvi-planar-filtered`` is rendered at
its shipped defaults (cut at ``--duration`` s, physical units) on the planned filtered
scheme and on ``lgvi-planar`` (explicit: its stiff modes lie above Nyquist and the
decimator removes them) on the same mesh. Every spectral peak below 20 kHz of the filtered
render within ``--floor-db`` of its loudest partial that has no partner within
``--cents`` in the explicit render, nor an exact Timoshenko partial (bending in both
planes, torsion), is listed with its level (dB relative to the loudest partial, per
pickup) and the nearest predicted folded mode: each in-plane mesh mode whose true ω lies
above the output Nyquist sounds at its filtered phase θ/Δt, cos θ = 1 − xφ(x)/2 (§15.4),
x = (ωΔt)² with the planned β, and the level ``engine/fold_level.predicted_folds`` predicts
for it over the same window (the planner's criterion, §15.12).

Run from the repository root (a few minutes; the pilot of the pinned strip is most of it)::

    PYTHONPATH=. python3 benchmarks/folded_modes.py                      # the shipped plans
    PYTHONPATH=. python3 benchmarks/folded_modes.py --fold-floor-hz 0    # the plans before §15.12
"""
import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse  # noqa: E402
import dataclasses  # noqa: E402
import math  # noqa: E402
import sys  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402
from _common import RESULTS, write_result  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tests"))  # the closed-form references

import reissner_audio as ra  # noqa: E402
from _spectra import unpartnered_peaks  # noqa: E402
from reissner_audio.engine.fold_level import predicted_folds  # noqa: E402
from reissner_audio.engine.planner import planar_equivalent  # noqa: E402
from reissner_audio.model.linear import linear_model  # noqa: E402
from reissner_audio.schemes.filtered import filter_coefficients, numerical_phase  # noqa: E402

PRESETS = ("steel-bar", "chime-tube", "glockenspiel-bar", "pinned-strip")
AUDIBLE_HZ = 20000.0
INPLANE = (2, 3, 4)  # bending about e3, axial, shear along e2 (§15.9)


def exact_partials_hz(beam) -> np.ndarray:
    import test_preset_tuning as tpt

    out = []
    for fam in ("bend2", "bend3", "torsion"):
        try:
            out.append(tpt.exact_frequencies_hz(beam, fam, 60))
        except Exception:  # a family the closed forms do not cover
            pass
    f = np.concatenate(out) if out else np.zeros(0)
    return f[(f > 0) & (f < 2 * AUDIBLE_HZ)]


def folded_modes(scene, oversample: int, beta):
    """(true Hz, sounding Hz) of the in-plane mesh modes above the output Nyquist whose
    filtered phase sounds below 20 kHz (§15.4: cos θ = 1 − xφ(x)/2)."""
    moved = planar_equivalent(scene) or scene
    fs = scene.render.sample_rate_hz
    dt = 1.0 / (oversample * fs)
    w, _ = linear_model(moved.beam).modes(components=INPLANE)
    w = np.asarray(w)
    b, c = filter_coefficients(beta)
    f_true = w / (2 * math.pi)
    f_sound = numerical_phase(w * dt, b, c) / (2 * math.pi * dt)
    keep = (f_true > fs / 2) & (f_sound < AUDIBLE_HZ)
    return f_true[keep], f_sound[keep]


def measure(name: str, duration_s: float, floor_db: float, cents: float) -> dict:
    base = {"render.duration_s": duration_s, "render.tail": "cut", "render.normalize": "none"}
    filt = ra.render(name, base)
    scene = ra.load_preset(name)
    moved = planar_equivalent(ra.load_preset(name, base))  # the plane the filtered render runs in
    expl = ra.render(dataclasses.replace(moved, render=dataclasses.replace(moved.render, scheme="lgvi-planar")))
    fs = scene.render.sample_rate_hz
    from reissner_audio.engine.planner import nonlinear_choice

    choice = nonlinear_choice(scene)  # the renders' own plan (memoised)
    beta = choice[2] if choice is not None and choice[2] is not None else scene.render.filter_beta_value
    exact = exact_partials_hz(scene.beam)
    f_true, f_sound = folded_modes(scene, filt.oversample, beta)
    res = {"preset": name, "scheme": filt.scheme, "oversample": filt.oversample, "filter_beta": beta,
           "explicit_scheme": expl.scheme, "explicit_oversample": expl.oversample, "elements": scene.beam.elements,
           "realtime_factor": filt.realtime_factor, "explicit_realtime_factor": expl.realtime_factor,
           "predicted_folded": [{"true_hz": float(a), "sounds_hz": float(b)} for a, b in zip(f_true, f_sound)],
           "pickups": []}  # fmt: skip
    # the level the planner's criterion predicts for each fold (engine/fold_level.py, §15.12)
    pred = predicted_folds(moved or scene, filt.oversample, fs, beta, filt.scheme, duration_s)
    res["predicted_loudest_db"] = None if pred is None else pred.loudest_db
    for ch in range(filt.audio.shape[1]):
        extra = []
        for f, lvl in unpartnered_peaks(filt.audio[:, ch], expl.audio[:, ch], fs, exact, floor_db, cents, AUDIBLE_HZ):
            j = int(np.argmin(np.abs(f_sound - f))) if len(f_sound) else None
            jp = int(np.argmin(np.abs(pred.sounds_hz - f))) if pred is not None and len(pred.sounds_hz) else None
            extra.append({"hz": f, "db": lvl, "predicted_db": None if jp is None else float(pred.levels_db[ch, jp]),
                          "nearest_folded_true_hz": None if j is None else float(f_true[j]),
                          "nearest_folded_off_cents": None if j is None else float(1200 * math.log2(f / f_sound[j]))})  # fmt: skip
        below16 = [e["db"] for e in extra if e["hz"] < 16000.0]
        res["pickups"].append({"pickup": ch, "extra_peaks": extra, "loudest_extra_below_16k_db": max(below16, default=None)})
    return res


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--presets", nargs="*", default=list(PRESETS))
    ap.add_argument("--duration", type=float, default=1.0, help="render length (s)")
    ap.add_argument("--floor-db", type=float, default=-80.0, help="peaks within this of the loudest partial")
    ap.add_argument("--cents", type=float, default=5.0, help="partner window (cents)")
    ap.add_argument("--fold-floor-hz", type=float, default=None,
                    help="replace schemes.filtered.FOLD_FLOOR_HZ (0: the plans before the fold floor; the memo is off)")
    ap.add_argument("--out", default=str(RESULTS / "folded_modes.json"))
    args = ap.parse_args(argv)
    if args.fold_floor_hz is not None:
        import reissner_audio.schemes.filtered as filtered

        os.environ["REISSNER_AUDIO_CACHE_DIR"] = "off"  # no plan memoised under the shipped floor
        filtered.FOLD_FLOOR_HZ = args.fold_floor_hz
    rows = []
    for name in args.presets:
        r = measure(name, args.duration, args.floor_db, args.cents)
        rows.append(r)
        print(f"\n{name}: {r['scheme']} K = {r['oversample']} (beta {r['filter_beta']}), explicit {r['explicit_scheme']} "
              f"K = {r['explicit_oversample']}, N = {r['elements']} (real time x{r['realtime_factor']:.2f} / "
              f"x{r['explicit_realtime_factor']:.2f}, one run; loudest fold predicted {r['predicted_loudest_db']} dB); {len(r['predicted_folded'])} in-plane modes above "
              f"Nyquist fold below 20 kHz: " + ", ".join(f"{p['true_hz'] / 1e3:.0f}k->{p['sounds_hz']:.0f}" for p in r["predicted_folded"][:12]))  # fmt: skip
        for p in r["pickups"]:
            print(f"  pickup {p['pickup']}: {len(p['extra_peaks'])} peaks without a partner, loudest below 16 kHz "
                  f"{p['loudest_extra_below_16k_db']} dB")  # fmt: skip
            for e in sorted(p["extra_peaks"], key=lambda e: -e["db"])[:8]:
                fold = "" if e["nearest_folded_true_hz"] is None else (
                    f"  nearest fold: {e['nearest_folded_true_hz'] / 1e3:.1f} kHz ({e['nearest_folded_off_cents']:+.0f} c)")
                said = "" if e["predicted_db"] is None else f", predicted {e['predicted_db']:.1f} dB"
                print(f"    {e['hz']:9.1f} Hz {e['db']:7.1f} dB{fold}{said}")
    result = {"duration_s": args.duration, "fold_floor_hz": args.fold_floor_hz, "floor_db": args.floor_db, "cents": args.cents, "presets": rows}
    write_result(result, args.out, __file__, sys.argv if argv is None else argv)
    return result


if __name__ == "__main__":
    main()
