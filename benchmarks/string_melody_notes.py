"""Where bench_voices.py's steel-string melody differs from its all-nonlinear render: per note, per peak.

The melody of ``bench_voices.py`` (16 notes, 9 distinct, 8 voices, none stolen: each voice is one
beam of its own), played note by note: each note's own events (its note-ons and note-offs) through
one Instrument with switching and one with ``switching=False`` (``reset()`` between notes), so the
melody is the sum of the notes (checked against the whole melody rendered at once). Prints

* per note: its difference from the all-nonlinear note in dB of the melody's peak (the largest, and
  per 0.125 s window), and the mode (nonlinear / kc / linear) of its voice per window;
* per note and window (from each of its events to the next, at most 0.5 s): its partials below 5 kHz
  in both renders, ``bench_voices.partial_cents`` (missing and extra partials listed as such);
* per note-on: the switched note's level over the all-nonlinear one's before and after it (a
  re-strike of a ringing KC or linear voice comes out louder, docs/instrument.md "Caveats");
* the melody's peaks as ``bench_voices.worst_partial_cents`` reads them (``--peaks``): the largest
  ``--rows`` differences with the branch that gave each (``lobe``: both renders' maximum within
  ±0.5 Hz; ``5Hz``: the switched render's within ±5 Hz; ``missing``: none, counted 5 Hz off).

``--note N`` renders only note N (both ways) and prints, per window, each partial ``partial_cents`` counts:
its level in dB of the note's largest partial and of the window's, both renders' refined frequencies,
the reading counted, and the raw reading with the difference's bound where that held it (the strip's
"10.035 cents", docs/instrument.md: ``--preset pinned-strip --note 50``, about 1.5 min).

Run: ``PYTHONPATH=. python3 benchmarks/string_melody_notes.py [--preset steel-string] [--cache FILE.npz] [--peaks]
[--note N]`` (``--cache``: the renders kept in FILE and read from it on the next run).
"""
from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import bench_voices as bv  # noqa: E402

import reissner_audio as ra  # noqa: E402

WINDOW_S = 0.125


def note_events(events, note):
    """The melody's events that concern ``note``."""
    return [e for e in events if e[2][0] == note]


def render_notes(preset: str, overrides: dict):
    """``(notes, switched (notes, frames, ch), reference (notes, frames, ch), modes (notes, windows), melody pair)``."""
    events = bv.melody(bv.BASE[preset])
    notes = sorted({e[2][0] for e in events if e[1] == "note_on"})
    vels = sorted({e[2][1] for e in events if e[1] == "note_on"})
    frames = round((len(bv.MELODY_STEPS) * bv.STEP_S + bv.HOLD_S + bv.TAIL_S) * bv.FS)
    sw = ra.Instrument.from_preset(preset, overrides, voices=8, threads=1)
    ref = ra.Instrument.from_preset(preset, overrides, voices=8, threads=1, switching=False)
    for inst in (sw, ref):
        inst.prepare(bv.FS, bv.BLOCK)
        inst.preload(notes, vels)
    out = {}
    for name, inst in (("sw", sw), ("ref", ref)):
        per, modes = [], []
        for n in notes:
            inst.reset()
            y, m = _play_modes(inst, note_events(events, n), frames, n)
            per.append(y)
            modes.append(m)
        inst.reset()
        whole, _ = bv.play(inst, events, frames)
        out[name] = (np.array(per), modes, whole)
    return notes, out


def _play_modes(inst, events, frames, note):
    """``bv.play`` that also records the mode of ``note``'s voice at the end of each window."""
    y = np.zeros((frames, inst.n_channels))
    pending, done, modes = list(events), 0, []
    w = round(WINDOW_S * bv.FS)
    while done < frames:
        m = min(bv.BLOCK, frames - done, w - done % w)
        while pending and pending[0][0] < done + m:
            f, name, args = pending.pop(0)
            getattr(inst, name)(*args, offset_frames=f - done)
        inst.process(m, out=y[done : done + m])
        done += m
        if done % w == 0:
            modes.append(inst.voice(note).mode)
    return y, modes


def restrike_levels(notes, sw, ref, events):
    """Per note-on: the switched note's level over the all-nonlinear one's (dB, mean square) in the
    50 ms before it and 10–110 ms after it (a re-strike of a ringing voice: both non-empty)."""
    rows = []
    for k, n in enumerate(notes):
        a, b = sw[k][:, 0], ref[k][:, 0]
        for f, kind, args in note_events(events, n):
            if kind != "note_on":
                continue
            pre, post = slice(max(f - 2400, 0), f), slice(f + 480, f + 5280)
            ms = lambda s: 10 * math.log10((a[s] ** 2).mean() / (b[s] ** 2).mean()) if f > 0 and (b[s] ** 2).mean() > 0 else math.nan  # noqa: E731
            rows.append((n, f / bv.FS, args[1], ms(pre), ms(post)))
    return rows


def peak_rows(a, b, rows: int):
    """The melody's peaks as ``bench_voices.worst_partial_cents`` reads them, worst first."""
    Xa, df = bv._padded_log_spectrum(a)
    Xb, _ = bv._padded_log_spectrum(b)
    top = Xb.max()
    out = []
    for f in bv.peaks_hz(b):
        fb = bv._interior_peak_hz(Xb, df, f, 0.5)
        if fb is None:
            continue
        fa1, fa5 = bv._interior_peak_hz(Xa, df, f, 0.5), bv._interior_peak_hz(Xa, df, f, 5.0)
        branch = "lobe" if fa1 else "5Hz" if fa5 else "missing"
        fa = fa1 or fa5 or fb + 5.0
        lev = 20 / math.log(10) * (Xb[round(fb / df)] - top)
        out.append((abs(bv.cents(fa, fb)), fb, fa, branch, lev))
    out.sort(reverse=True)
    return out[:rows]


def note_table(preset: str, overrides: dict, note: int) -> None:
    """``--note``: one note's partials per window, with their levels and the difference's bound."""
    events = bv.melody(bv.BASE[preset])
    vels = sorted({e[2][1] for e in events if e[1] == "note_on"})
    frames = round((len(bv.MELODY_STEPS) * bv.STEP_S + bv.HOLD_S + bv.TAIL_S) * bv.FS)
    ys = []
    for switching in (True, False):
        inst = ra.Instrument.from_preset(preset, overrides, voices=8, threads=1, switching=switching)
        inst.prepare(bv.FS, bv.BLOCK)
        inst.preload([note], vels)
        ys.append(bv.play_notes(inst, events, frames, [note])[0][:, 0])
    a, b = ys
    windows = bv.note_windows(events, note, frames)
    peak_db = bv.peak_partial_db([b[t0:t1] for t0, t1 in windows])
    print(f"{preset} note {note}: events {note_events(events, note)}; its largest partial {peak_db:.1f} dB")
    for t0, t1 in windows:
        x, y = a[t0:t1], b[t0:t1]
        r = bv.partial_cents(x, y, note_peak_db=peak_db)
        T, n = len(y) / bv.FS, 1 << max(int(math.ceil(math.log2(len(y)))) + 4, 16)
        w, df = np.hanning(len(y)), bv.FS / n
        Xa, Xb = (np.log(np.abs(np.fft.rfft(z * w, n)) + 1e-300) for z in (x, y))
        held = {f: (c, bound) for f, c, bound in r["unresolved"]}
        print(f"  window {t0 / bv.FS:.3f}-{t1 / bv.FS:.3f} s: worst {r['worst_cents']:.4f} c, {r['partials']} partials, "
              f"missing {r['missing']}, extra {r['extra']}")  # fmt: skip
        for f, c in r["found"]:
            i = round(f / df)
            fa, fb = (bv._interior_peak_hz(X, df, f, 1 / T) or math.nan for X in (Xa, Xb))
            raw = f"  (reading {held[f][0]:+.3f} c, bound {held[f][1]:.5f} c)" if f in held else ""
            print(f"    {f:9.2f} Hz {bv._amplitude_db(Xb[i], w.sum()) - peak_db:6.1f} dB of the note "
                  f"{20 / math.log(10) * (Xb[i] - Xb.max()):6.1f} of the window; ref {fb:.4f} sw {fa:.4f} Hz; "
                  f"counted {c:+.4f} c{raw}")  # fmt: skip


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--preset", default="steel-string")
    ap.add_argument("--cache", default=None, help="an .npz to keep the renders in (read if it exists)")
    ap.add_argument("--peaks", action="store_true", help="also the melody's peaks as worst_partial_cents reads them")
    ap.add_argument("--rows", type=int, default=12)
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    ap.add_argument("--note", type=int, default=None, help="only this note: its partials per window (levels, bound)")
    args = ap.parse_args(argv)
    from reissner_audio.presets.loader import parse_override

    overrides = dict(parse_override(s) for s in args.set)
    if args.note is not None:
        note_table(args.preset, overrides, args.note)
        return
    events = bv.melody(bv.BASE[args.preset])
    if args.cache and Path(args.cache).exists():
        z = np.load(args.cache, allow_pickle=True)
        notes, sw, ref, msw, whole_sw, whole_ref = (list(z["notes"]), z["sw"], z["ref"], list(z["modes"]), z["whole_sw"],
                                                    z["whole_ref"])  # fmt: skip
    else:
        notes, r = render_notes(args.preset, overrides)
        (sw, msw, whole_sw), (ref, _, whole_ref) = r["sw"], r["ref"]
        if args.cache:
            np.savez(args.cache, notes=notes, sw=sw, ref=ref, modes=np.array(msw, dtype=object), whole_sw=whole_sw,
                     whole_ref=whole_ref)  # fmt: skip
    pk = np.abs(whole_ref).max()
    print(f"{args.preset}: the notes' sum against the melody at once: switched {20 * math.log10(np.abs(sw.sum(0) - whole_sw).max() / pk + 1e-300):.1f} dB, "
          f"all-nonlinear {20 * math.log10(np.abs(ref.sum(0) - whole_ref).max() / pk + 1e-300):.1f} dB of the peak")  # fmt: skip
    d = whole_sw - whole_ref
    print(f"melody: difference {20 * math.log10(np.abs(d).max() / pk):.1f} dB overall, at {np.abs(d).max(axis=1).argmax() / bv.FS:.3f} s")
    w = round(WINDOW_S * bv.FS)
    db = lambda x: 20 * math.log10(max(x, 1e-300) / pk)  # noqa: E731
    print(f"per note, difference (dB of the melody's peak) per {WINDOW_S} s window; modes k/c/l/f (nonlinear/kc/linear/free)")
    for k, n in enumerate(notes):
        dn = np.abs(sw[k] - ref[k]).max(axis=1)
        ons = ", ".join(f"{e[0] / bv.FS:.3f} s v{e[2][1]}" for e in note_events(events, n) if e[1] == "note_on")
        per = " ".join(f"{db(dn[i:i + w].max()):5.0f}" for i in range(0, len(dn), w))
        modes = "".join({"nonlinear": "n", "kc": "c", "linear": "l", "free": "f"}[m] for m in msw[k])
        print(f"  {n}: {db(dn.max()):6.1f} dB at {dn.argmax() / bv.FS:.3f} s (note-ons {ons}; own peak {db(np.abs(ref[k]).max()):.1f} dB)")
        print(f"      {per}\n      modes {modes}")
    pn = bv.per_note_partials(list(sw), list(ref), [int(n) for n in notes], events, sw.shape[1])
    print(f"per note and window (bench_voices.partial_cents, partials within 60 dB of the note's largest): worst "
          f"{pn['worst_cents']:.3f} cents at {pn['worst_at']}; missing {pn['missing']}; extra {pn['extra']}")
    for w in sorted(pn["windows"], key=lambda w: -w["worst_cents"])[: args.rows]:
        print(f"  note {w['note']} {w['window_s'][0]:.3f}-{w['window_s'][1]:.3f} s: {w['worst_cents']:.3f} cents at "
              f"{w['worst_hz'] or 0:.1f} Hz ({w['partials']} partials, {len(w['missing'])} missing, {len(w['extra'])} extra)")
    print("note-ons: the switched note's level over the all-nonlinear one's (dB), 50 ms before / 10-110 ms after")
    for n, t, vel, pre, post in restrike_levels(notes, sw, ref, events):
        print(f"  note {n} on {t:.3f} s v{vel}: before {pre:+.2f}, after {post:+.2f}")
    if args.peaks:
        print("the melody's peaks as bench_voices.worst_partial_cents reads them (cents, f_ref, f_sw, branch, level dB):")
        for c, fb, fa, br, lev in peak_rows(whole_sw[:, 0], whole_ref[:, 0], args.rows):
            print(f"  {c:7.3f} c  {fb:9.3f} Hz  {fa:9.3f} Hz  {br:<8} {lev:6.1f} dB")


if __name__ == "__main__":
    main()
