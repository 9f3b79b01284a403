"""Why the pinned strip's loud notes need many substeps, and what a lower filter peak keeps
(docs/theory.md §15.14; engine/pilot.py).

* ``pilots``: for the bench melody's loudest strip notes (the Instrument's tuned scene at the
  note's velocity class), the amplitude pilot (docs/theory.md §15.6) at K = 2 … 12 with the
  shipped filter, the floored one (``filter_floor``, §15.11) and lower peaks (``filter_peak``):
  ``blow`` (the pilot blew up) or its ``(V/V_Δt − 1) θ²`` (kept at ≤ 2e-3); and the K each
  plan keeps (the Instrument's: the shipped ladder, then the lower peak's).
* ``partials``: the note, every voice kept nonlinear, at the lower peak's K, at the shipped K
  and at K = 24 (shipped filter: the converged reference): the three loudest partials below
  5 kHz of the reference tracked in 2048-frame windows (hop 1024, within 40 dB of the
  window's largest), the worst difference in cents.

Run (a few minutes; ``--no-partials``: the pilots only)::

    PYTHONPATH=. python3 benchmarks/filter_peak.py [--seconds 0.6] [--no-partials]

Writes ``benchmarks/results/filter_peak.json``.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import RESULTS, write_result  # noqa: E402

import reissner_audio as ra  # noqa: E402
from reissner_audio.engine import planner  # noqa: E402
from reissner_audio.engine.rigid import excitation_load_map  # noqa: E402
from reissner_audio.engine.synth import Synth  # noqa: E402
from reissner_audio.engine.tuning import louder_scene  # noqa: E402
from reissner_audio.engine.voice import LEAPFROG_SCHEMES, MODAL_SCHEMES  # noqa: E402
from reissner_audio.errors import InstabilityError  # noqa: E402
from reissner_audio.schemes.planar_filtered import PlanarFilteredScheme  # noqa: E402

FS, WIN, HOP = 48000, 2048, 1024
NOTES = ((64, 116), (62, 111), (57, 107), (59, 102), (52, 98), (54, 97))  # the melody's loudest (bench_voices)
KS = (2, 3, 4, 5, 6, 8, 12)
FILTERS = (("shipped", {}), ("floor 2", {"filter_floor": 2.0}), ("peak 3.5", {"filter_peak": 3.5}),
           ("peak 3.0", {"filter_peak": 3.0}), ("peak 2.5", {"filter_peak": 2.5}))  # fmt: skip


def pilot(scene, k, beta, theta, options):
    """``planner._pilot_keeps``'s measure at ``k`` with the scheme's ``options``: None (blew up) or ``(V/V_Δt − 1) θ²``."""
    end = min(max(e.end_s for e in scene.excitations), planner.FILTERED_PILOT_MAX_S - planner.FILTERED_PILOT_AFTER_S)
    dt = 1.0 / (k * FS)
    s = PlanarFilteredScheme(scene.beam, dt, check_stability=False, filter_beta=beta, **options)
    s.set_loads(excitation_load_map(scene.beam, scene.loads))
    s.set_hammers(scene.hammers)
    n = planner.FILTERED_PILOT_SAMPLES
    marks = np.round((end + planner.FILTERED_PILOT_AFTER_S * np.arange(n + 1) / n) / dt).astype(int)
    sig = np.zeros((max(len(scene.loads), 1), marks[-1]))
    for i, e in enumerate(scene.loads):
        e.fill(0, dt, sig[i])
    ratios, done = [], 0
    try:
        for m in marks[1:]:
            s.advance(m - done, sig[:, done:m])
            done = m
            ratios.append(s.hidden_potential_ratio())
    except InstabilityError:
        return None
    return (float(np.mean(ratios)) - 1.0) * theta * theta


def render(scene, gain, lower, k_min, seconds):
    s = Synth(louder_scene(scene, gain), switching=False)
    s.nonlinear_defaults = LEAPFROG_SCHEMES + MODAL_SCHEMES
    s.lower_peak, s.min_oversample = lower, k_min
    s.prepare(FS, 512)
    return s.process(int(seconds * FS))[:, 0], s.oversample, s.filter_peak


def spectra(y):
    w = np.hanning(WIN)
    return np.array([np.abs(np.fft.rfft(y[i * HOP : i * HOP + WIN] * w, 8 * WIN)) for i in range((len(y) - WIN) // HOP + 1)])


def refined(X, f, j):
    a, b, c = np.log(X[j - 1 : j + 2] + 1e-300)
    return f[j] + 0.5 * (a - c) / (a - 2 * b + c) * (f[1] - f[0])


def near(X, f, p, half=40):
    j0 = int(np.argmin(np.abs(f - p)))
    return refined(X, f, max(j0 - half, 1) + int(np.argmax(X[max(j0 - half, 1) : j0 + half])))


def worst_cents(ref, others, f_max=5000.0, top=3, rel_db=40.0):
    """Worst |cents| of each of ``others`` against ``ref`` over the reference's ``top`` loudest
    peaks below ``f_max`` in each window (a peak whose search band holds a louder partial is skipped)."""
    R = spectra(ref)
    O = [spectra(o) for o in others]
    f = np.fft.rfftfreq(8 * WIN, 1 / FS)
    worst = [0.0] * len(others)
    band = (f > 20) & (f < f_max)
    for i, X in enumerate(R):
        Xm = np.where(band, X, 0.0)
        j = np.flatnonzero((Xm[1:-1] > Xm[:-2]) & (Xm[1:-1] >= Xm[2:])) + 1
        j = j[np.argsort(-Xm[j])][:top]
        for jj in j[Xm[j] > Xm.max() * 10 ** (-rel_db / 20)]:
            p = refined(X, f, jj)
            if abs(near(X, f, p) - p) > 0.5:
                continue
            for n, Y in enumerate(O):
                worst[n] = max(worst[n], abs(1200 * np.log2(near(Y[i], f, p) / p)))
    return worst


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=0.6)
    ap.add_argument("--no-partials", action="store_true")
    ap.add_argument("-o", "--output", default=str(RESULTS / "filter_peak.json"))
    args = ap.parse_args(argv)
    inst = ra.Instrument.from_preset("pinned-strip", voices=1, threads=1)
    inst.prepare(FS, 256)
    out = {"pilots": {}, "partials": {}}
    for note, vel in NOTES:
        v = inst.voice(note, vel)
        syn, gain = v.synth, inst.settings.class_gain(inst.settings.velocity_class(vel))
        scene = louder_scene(syn.scene, gain)
        theta, beta = planner.excitation_rotation_rad(scene), syn._scheme.filter_beta
        rows = {}
        for name, options in FILTERS:
            rows[name] = {k: pilot(scene, k, beta, theta, options) for k in KS}
            cells = " ".join(f"K{k}:{'blow' if r is None else f'{r:.1e}'}" for k, r in rows[name].items())
            print(f"note {note} vel {vel} (class gain {gain:.3f}) {name:8s} {cells}", flush=True)
        out["pilots"][note] = {"velocity": vel, "K": v.K, "filter_peak": syn.filter_peak, "rows": rows}
        print(f"  the Instrument plans K = {v.K}, filter_peak {syn.filter_peak}", flush=True)
    if not args.no_partials:
        for note, vel in NOTES[:1] + NOTES[1:2] + NOTES[4:5]:
            gain = inst.settings.class_gain(inst.settings.velocity_class(vel))
            sc = inst.tuned(note).scene
            (y_low, k_low, peak), (y_sh, k_sh, _), (y_ref, _, _) = (render(sc, gain, True, 1, args.seconds),
                                                                    render(sc, gain, False, 1, args.seconds),
                                                                    render(sc, gain, False, 24, args.seconds))  # fmt: skip
            w_low, w_sh = worst_cents(y_ref, [y_low, y_sh])
            (w_ls,) = worst_cents(y_sh, [y_low])
            out["partials"][note] = {"gain": gain, "K_lower": k_low, "peak": peak, "K_shipped": k_sh, "lower_vs_ref_c": w_low,
                                     "shipped_vs_ref_c": w_sh, "lower_vs_shipped_c": w_ls}  # fmt: skip
            print(f"note {note} at class gain {gain:.3f}, {args.seconds} s all-nonlinear: K = {k_low} (peak {peak}) "
                  f"{w_low:.3f} c, K = {k_sh} (shipped) {w_sh:.3f} c from K = 24; the two {w_ls:.3f} c apart", flush=True)
    write_result(out, args.output, "filter_peak.py", argv)


if __name__ == "__main__":
    main()
