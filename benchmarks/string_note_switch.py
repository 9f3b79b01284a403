"""One steel-string note with switching against the same note kept nonlinear (issue 15, item 3).

Plays ``--note`` (default C4, 60) at ``--velocity`` through ``Instrument.from_preset("steel-string",
voices=1)`` for ``--seconds``, with switching and with ``switching=False``, with the KC phase
(the preset's) and without it (``instrument.kc_shift_cents = 0``: the voice goes straight to
the linear model); prints the largest difference per 0.1 s window in dB of the peak and the
voice's mode at each window's end. Run from the repository root (or with another tree first
on PYTHONPATH to measure it, e.g. the commit before this work)::

    PYTHONPATH=. python3 benchmarks/string_note_switch.py [--note 60] [--velocity 127] [--seconds 1.0] [--pluck-m 3e-3] [--tolerance-cents 1]
"""
import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse  # noqa: E402

import numpy as np  # noqa: E402

import reissner_audio as ra  # noqa: E402

FS, BLOCK, WINDOW_S = 48000, 480, 0.1


def render(overrides, note, velocity, seconds, switching):
    inst = ra.Instrument.from_preset("steel-string", overrides, voices=1, threads=1, switching=switching)
    inst.prepare(FS, BLOCK)
    inst.note_on(note, velocity)
    n = int(seconds * FS)
    out, modes = np.zeros((n, inst.n_channels)), []
    for start in range(0, n, BLOCK):
        inst.process(min(BLOCK, n - start), out=out[start:start + BLOCK])
        if (start + BLOCK) % int(WINDOW_S * FS) == 0:
            modes.append(",".join(sorted({v.mode for v in inst._voices.values()})) or "-")
    return out, modes


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--note", type=int, default=60)
    ap.add_argument("--velocity", type=int, default=127)
    ap.add_argument("--seconds", type=float, default=1.0)
    ap.add_argument("--pluck-m", type=float, default=None, help="the pluck's displacement (m; the preset's 3e-3)")
    ap.add_argument("--tolerance-cents", type=float, default=None, help="render.tolerance_cents (the preset's: 1)")
    args = ap.parse_args()
    base = {} if args.pluck_m is None else {"excitation[0].displacement_m": args.pluck_m}
    if args.tolerance_cents is not None:
        base["render.tolerance_cents"] = args.tolerance_cents
    ref, _ = render(base, args.note, args.velocity, args.seconds, False)
    peak = np.abs(ref).max()
    w = int(WINDOW_S * FS)
    for label, over in (("with the KC phase", {}), ("without it (kc_shift_cents = 0)", {"instrument.kc_shift_cents": 0.0})):
        sw, modes = render({**base, **over}, args.note, args.velocity, args.seconds, True)
        d = np.abs(sw - ref).max(axis=1)
        per = [20 * np.log10(max(d[i:i + w].max(), 1e-300) / peak) for i in range(0, len(d) - w + 1, w)]
        print(f"note {args.note} v{args.velocity}, {label}: difference per {WINDOW_S:g} s (dB of the peak)")
        print("  " + " ".join(f"{x:6.1f}" for x in per))
        print("  mode " + " ".join(f"{m:>6}" for m in modes))


if __name__ == "__main__":
    main()
