"""The tension-modulated (KC) voice against the all-nonlinear one (docs/theory.md §10.6,
docs/instrument.md "KC"): one note per preset and strength, the voice entering the KC
model at an estimated shift S (cents), its partials below 5 kHz over time against the
full scheme's. Prints a table and writes benchmarks/results/kc_accuracy.json.

    PYTHONPATH=. python3 benchmarks/kc_accuracy.py --presets pinned-strip steel-string
    PYTHONPATH=. python3 benchmarks/kc_accuracy.py --presets pinned-strip --shifts 700 --without softening damping
"""
from __future__ import annotations

import argparse
import json
import math
import os
import time

import numpy as np

import reissner_audio as ra
from reissner_audio.validate.instrument import play

FS, BLOCK = 48_000, 256
WINDOW, HOP = 4096, 2048
MATCH_CENTS = 50.0  # nearest peaks this close are the same partial
NOTES = {"pinned-strip": 50, "steel-string": 55}
SECONDS = {"pinned-strip": 2.5, "steel-string": 1.2}
#: ``--without``: the module switches of engine/kc_voice.py
TERMS = {"softening": "GEOMETRIC_SOFTENING", "damping": "STRETCH_DAMPING", "exact-stretch": "EXACT_STRETCH"}


def window_peaks(x: np.ndarray, f_max: float = 5000.0, rel_db: float = -40.0) -> tuple[np.ndarray, np.ndarray]:
    """Frequencies (Hz, parabolic) and levels (dB) of the spectral peaks of one window."""
    n = 8 * len(x)
    X = 20 * np.log10(np.abs(np.fft.rfft(x * np.hanning(len(x)), n)) + 1e-300)
    f = np.fft.rfftfreq(n, 1 / FS)
    i = np.flatnonzero((X[1:-1] > X[:-2]) & (X[1:-1] >= X[2:]) & (X[1:-1] > X.max() + rel_db) & (f[1:-1] < f_max)) + 1
    r = 3 * 8  # a partial is the largest within ±3 bins of the window (its side lobes are not partials)
    i = np.array([k for k in i if X[k] >= X[max(k - r, 0) : k + r + 1].max()], dtype=int)
    d = 0.5 * (X[i - 1] - X[i + 1]) / (X[i - 1] - 2 * X[i] + X[i + 1])
    return f[i] + d * (f[1] - f[0]), X[i]


def partial_errors(a: np.ndarray, b: np.ndarray, start: int, stop: int) -> dict:
    """Worst error (cents) of the fundamental and of every partial below 5 kHz of ``a``
    against the reference ``b``, window by window from ``start`` to ``stop`` (frames)
    while ``b`` is within 60 dB of its peak."""
    pk = np.abs(b).max()
    worst_f1 = worst_all = 0.0
    worst_missing, lacked = -math.inf, set()
    track = []
    for s in range(start, min(stop, len(b)) - WINDOW + 1, HOP):
        wa, wb = a[s : s + WINDOW], b[s : s + WINDOW]
        if np.abs(wb).max() < 1e-3 * pk:
            break
        fb, lb = window_peaks(wb)
        fa, _ = window_peaks(wa)
        if len(fb) == 0 or len(fa) == 0:
            continue
        errs = [1200 * math.log2(fa[np.argmin(np.abs(fa - x))] / x) for x in fb]
        # a partial of the full scheme 50 cents from any of a's is one a lacks (its level, dB re the window's peak)
        missing = [(float(x), float(lv - lb.max())) for x, e, lv in zip(fb, errs, lb) if abs(e) >= MATCH_CENTS]
        if missing:
            worst_missing = max(worst_missing, max(lv for _, lv in missing))
            lacked.update(round(x, -1) for x, _ in missing)
        errs = [e for e in errs if abs(e) < MATCH_CENTS]
        if not errs:
            continue
        track.append(((s + WINDOW / 2) / FS, float(fb[0]), errs[0]))
        worst_f1 = max(worst_f1, abs(errs[0]))
        worst_all = max(worst_all, max(abs(e) for e in errs))
    return {"worst_fundamental_cents": worst_f1, "worst_partial_cents": worst_all, "track": track,
            "lacked_partials_hz": sorted(lacked), "lacked_partials_db": worst_missing}


def one(preset: str, velocity: int, shifts, seconds: float, without=()) -> list[dict]:
    note, n = NOTES[preset], int(seconds * FS)
    ev = [(0, "note_on", (note, velocity))]
    ref = ra.Instrument.from_preset(preset, voices=1, threads=1, switching=False)
    ref.prepare(FS, BLOCK)
    ref.voice(note)
    t = time.perf_counter()
    b = play(ref, n, ev, BLOCK)[:, 0]
    t_ref = time.perf_counter() - t
    pk = np.abs(b).max()
    rows = []
    for S in shifts:
        inst = ra.Instrument.from_preset(preset, {"instrument.kc_shift_cents": float(S)}, voices=1, threads=1)
        inst.prepare(FS, BLOCK)
        inst.voice(note)
        t = time.perf_counter()
        a = play(inst, n, ev, BLOCK)[:, 0]
        t_kc = time.perf_counter() - t
        share = inst.voice_time_s()
        sw = int(round(share["nonlinear"] * FS))
        lin = int(round((share["nonlinear"] + share["kc"]) * FS))
        e = partial_errors(a, b, sw, lin)  # the KC phase
        e_lin = partial_errors(a, b, lin, len(b))  # after it (the linear voice, as without KC)
        rows.append({"preset": preset, "velocity": velocity, "S_kc_cents": S, "audio_s": seconds, "without": without,
                     "nonlinear_s": share["nonlinear"], "kc_s": share["kc"], "linear_s": share["linear"],
                     "tail_diff_db": 20 * math.log10(max(np.abs(a - b)[sw:].max(), 1e-300) / pk),
                     "rtf_switching": seconds / t_kc, "rtf_all_nonlinear": seconds / t_ref, **e,
                     "linear_phase_worst_partial_cents": e_lin["worst_partial_cents"],
                     "linear_phase_lacked_partials_db": e_lin["lacked_partials_db"]})  # fmt: skip
        r = rows[-1]
        print(f"{preset:<13} vel {velocity:>3} S {S:>6g}: nonlinear {r['nonlinear_s']:.2f} s, KC {r['kc_s']:.2f} s, "
              f"linear {r['linear_s']:.2f} s; KC phase: fundamental {r['worst_fundamental_cents']:.2f} c, "
              f"partials<5k {r['worst_partial_cents']:.2f} c (lacks {len(r['lacked_partials_hz'])} up to "
              f"{r['lacked_partials_db']:.0f} dB re peak); linear phase {r['linear_phase_worst_partial_cents']:.2f} c "
              f"(lacks up to {r['linear_phase_lacked_partials_db']:.0f} dB); "
              f"tail diff {r['tail_diff_db']:.1f} dB; "
              f"RTF {r['rtf_switching']:.2f}x vs all-nonlinear {r['rtf_all_nonlinear']:.2f}x", flush=True)  # fmt: skip
    return rows


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--presets", nargs="*", default=list(NOTES))
    ap.add_argument("--velocities", nargs="*", type=int, default=[127, 90])
    ap.add_argument("--shifts", nargs="*", type=float, default=[1, 5, 20, 100, 400])
    ap.add_argument("--without", nargs="*", default=[], choices=sorted(TERMS),
                    help="leave these terms beyond Kirchhoff–Carrier out (docs/theory.md §10.6), to measure what each buys")
    ap.add_argument("-o", "--output", default=os.path.join(os.path.dirname(__file__), "results", "kc_accuracy.json"))
    args = ap.parse_args()
    from reissner_audio.engine import kc_voice

    for term in args.without:
        setattr(kc_voice, TERMS[term], False)
    rows = []
    for p in args.presets:
        for v in args.velocities:
            rows += one(p, v, args.shifts, SECONDS[p], list(args.without))
    with open(args.output, "w") as fh:
        json.dump(rows, fh, indent=1)
    print("wrote", args.output)


if __name__ == "__main__":
    main()
