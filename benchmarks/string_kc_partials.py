"""One string note's KC phase against its full scheme, partial by partial; and a re-strike's phase.

Default: ``--note`` at ``--velocity`` through ``Instrument.from_preset(--preset, voices=1)`` with
switching (the voice is KC from ~10 ms on) and with ``switching=False``, for 0.6 s, with the
KC voice's axial answer (docs/theory.md §10.6, "A string's axial modes") and without it
(``kc_voice.GEOMETRIC_SOFTENING = False``: the string's KC voice before session 11): every
partial below 5 kHz (``bench_voices.partial_cents``) over the first 0.1 s and 0.5 s, in cents
(switched minus all-nonlinear), and the largest difference per 0.1 s in dB of the peak.

``--restrike-phase``: the note struck at ``--velocity``, re-struck at ``--restrike`` velocity after
``--at`` s, the re-strike moved by 0–2 ms: both renders' level 10–110 ms after it (docs/instrument.md,
"Caveats": a re-strike's level depends on the phase it lands on).

Run: ``PYTHONPATH=. python3 benchmarks/string_kc_partials.py [--preset steel-string] [--note 69] [--velocity 116]``,
``... --preset hammered-string --note 60 --velocity 127``,
``... --restrike-phase --note 66 --velocity 88 --restrike 70 --at 0.75``.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import bench_voices as bv  # noqa: E402

import reissner_audio as ra  # noqa: E402
from reissner_audio.engine import kc_voice  # noqa: E402

FS, BLOCK = bv.FS, bv.BLOCK


def render(inst, note, velocity, frames, restrike=None):
    """``frames`` of ``note`` struck at ``velocity`` (and ``restrike = (frame, velocity)``), channel 0."""
    inst.reset()
    y = np.zeros((frames, inst.n_channels))
    inst.note_on(note, velocity)
    for done in range(0, frames, BLOCK):
        m = min(BLOCK, frames - done)
        if restrike is not None and done <= restrike[0] < done + m:
            inst.note_on(note, restrike[1], offset_frames=restrike[0] - done)
        inst.process(m, out=y[done : done + m])
    return y[:, 0]


def partials(preset, note, velocity, seconds=0.6):
    ref = ra.Instrument.from_preset(preset, voices=1, threads=1, switching=False)
    ref.prepare(FS, BLOCK)
    b = render(ref, note, velocity, int(seconds * FS))
    pk = np.abs(b).max()
    for label, on in (("without the axial answer", False), ("with it", True)):
        kc_voice.GEOMETRIC_SOFTENING = on  # (read when a voice's KC model is built)
        try:
            sw = ra.Instrument.from_preset(preset, voices=1, threads=1)
            sw.prepare(FS, BLOCK)
            a = render(sw, note, velocity, int(seconds * FS))
        finally:
            kc_voice.GEOMETRIC_SOFTENING = True
        print(f"{preset} note {note} v{velocity}, {label}:")
        for t1 in (0.1, 0.5):
            r = bv.partial_cents(a[: int(t1 * FS)], b[: int(t1 * FS)])
            print(f"  0-{t1:g} s: worst {r['worst_cents']:.3f} cents (missing {len(r['missing'])}, extra {len(r['extra'])}); "
                  + " ".join(f"{f:.0f}:{c:+.2f}" for f, c in r["found"]))
        w = int(0.1 * FS)
        print("  difference per 0.1 s (dB of the peak): "
              + " ".join(f"{20 * np.log10(np.abs(a[i:i + w] - b[i:i + w]).max() / pk):.1f}" for i in range(0, len(a), w)))


def restrike_phase(preset, note, velocity, restrike, at_s):
    insts = {}
    for sw in (True, False):
        insts[sw] = ra.Instrument.from_preset(preset, voices=1, threads=1, switching=sw)
        insts[sw].prepare(FS, BLOCK)
    for shift in (0, 12, 24, 48, 96):
        f2 = int(at_s * FS) + shift
        lv = {}
        for sw, inst in insts.items():
            x = render(inst, note, velocity, f2 + int(0.12 * FS), (f2, restrike))
            lv[sw] = (10 * np.log10((x[f2 + 480 : f2 + 5280] ** 2).mean()), 10 * np.log10((x[f2 - 2400 : f2] ** 2).mean()))
        print(f"re-strike moved by {shift / FS * 1e3:.2f} ms: level after it, all-nonlinear {lv[False][0]:.2f} dB, switched "
              f"minus it {lv[True][0] - lv[False][0]:+.2f} dB (50 ms before: {lv[True][1] - lv[False][1]:+.3f})", flush=True)  # fmt: skip


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--preset", default="steel-string")
    ap.add_argument("--note", type=int, default=69)
    ap.add_argument("--velocity", type=int, default=116)
    ap.add_argument("--restrike-phase", action="store_true")
    ap.add_argument("--restrike", type=int, default=70)
    ap.add_argument("--at", type=float, default=0.75)
    args = ap.parse_args(argv)
    if args.restrike_phase:
        restrike_phase(args.preset, args.note, args.velocity, args.restrike, args.at)
    else:
        partials(args.preset, args.note, args.velocity)


if __name__ == "__main__":
    main()
