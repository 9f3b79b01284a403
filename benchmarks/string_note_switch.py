"""One steel-string note with switching against the same note kept nonlinear (issue 15, item 3).

Plays ``--note`` (default C4, 60) at ``--velocity`` through ``Instrument.from_preset("steel-string",
voices=1)`` for ``--seconds``, with switching and with ``switching=False``, with the KC phase
(the preset's) and without it (``instrument.kc_shift_cents = 0``: the voice goes straight to
the linear model); prints the largest difference per 0.1 s window in dB of the peak and the
voice's mode at each window's end. Run from the repository root (or with another tree first
on PYTHONPATH to measure it, e.g. the commit before this work)::

    PYTHONPATH=. python3 benchmarks/string_note_switch.py [--note 60] [--velocity 127] [--seconds 1.0] [--pluck-m 3e-3] [--tolerance-cents 1] [--glide --seconds 2.5] [--stretch]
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


def peak_hz(x: np.ndarray, near_hz: float) -> float:
    """The spectral peak of ``x`` (Hann window, 16× zero padding, parabolic on the log) within 3 % of ``near_hz``."""
    n = 16 * len(x)
    X = np.abs(np.fft.rfft(x * np.hanning(len(x)), n))
    f = np.fft.rfftfreq(n, 1.0 / FS)
    i = int(np.argmax(X * ((f > 0.97 * near_hz) & (f < 1.03 * near_hz))))
    y0, y1, y2 = np.log(X[i - 1 : i + 2])
    return float(f[i] + 0.5 * (y0 - y2) / (y0 - 2 * y1 + y2) * (f[1] - f[0]))


def glide_cents(ref: np.ndarray, sw: np.ndarray, windows_s, partials=(1, 2, 4, 8)) -> None:
    """Print how far (cents) the kept-nonlinear note's partials sit above the switched one's in each window."""
    for t0, t1 in windows_s:
        a, b = ref[int(t0 * FS) : int(t1 * FS), 0], sw[int(t0 * FS) : int(t1 * FS), 0]
        f1 = peak_hz(a, 261.63)
        cents = [1200 * np.log2(peak_hz(a, k * f1) / peak_hz(b, k * f1)) for k in partials]
        print(f"  {t0:g}-{t1:g} s, kept nonlinear above switched (cents), partials {partials}: "
              + " ".join(f"{c:+.2f}" for c in cents))


def stretch_ratio(note: int, velocity: int) -> None:
    """At the hand-off (kc_shift_cents = 0): the one-sine estimate (planner.nonlinear_shift_cents of the
    largest modal amplitude, what the voice read before session 10's SHIFT) against the string's whole stretch ``Σ_j A_j² ∫|w_j'|² dx`` over every
    mode, over that one sine's ``(π/L)² L/2 · amp²`` (the tension, hence every partial's shift, is the sum)."""
    from reissner_audio.engine.planner import nonlinear_shift_cents

    inst = ra.Instrument.from_preset("steel-string", {"instrument.kc_shift_cents": 0.0}, voices=1, threads=1)
    inst.prepare(FS, BLOCK)
    inst.note_on(note, velocity)
    out, t = np.zeros((BLOCK, inst.n_channels)), 0
    while t < 10 * FS:
        inst.process(BLOCK, out=out)
        t += BLOCK
        v = next(iter(inst._voices.values()))
        if v.mode == "linear":
            break
    beam = v.scene.beam
    L, h = beam.length_m, beam.spacing_m
    sh = v.phi.reshape(beam.nodes, 6, -1)[:, 4:6, :]  # the modes' transverse translations
    s = ((np.diff(sh, axis=0) / h) ** 2).sum(axis=(0, 1)) * h
    A2 = np.where(v.elastic, v.qm**2 + (v.vm / np.where(v.omega > 0, v.omega, 1.0)) ** 2, 0.0)
    amp = float((np.sqrt(A2) * v.peak_shape).max())
    one_sine = (np.pi / L) ** 2 * L / 2 * amp**2
    from reissner_audio.engine._voice_kernels import stretch_shift

    whole = 1200 * np.log2(1 + stretch_shift(v.qm, v.vm, v.omega, *v._stretch))
    print(f"handed off at {t / FS:.3f} s: one-sine estimate {nonlinear_shift_cents(v.scene, amp):.3f} cents from {amp:.3e} m; "
          f"the whole stretch is {float((s * A2).sum()) / one_sine:.2f}x that one sine's; the voice's estimate "
          f"(its whole stretch, docs/theory.md §10.6) {whole:.3f} cents")


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--note", type=int, default=60)
    ap.add_argument("--velocity", type=int, default=127)
    ap.add_argument("--seconds", type=float, default=1.0)
    ap.add_argument("--pluck-m", type=float, default=None, help="the pluck's displacement (m; the preset's 3e-3)")
    ap.add_argument("--tolerance-cents", type=float, default=None, help="render.tolerance_cents (the preset's: 1)")
    ap.add_argument("--glide", action="store_true", help="also the partials' offset (cents) in 0.6-1.5 s and 1.5-2.5 s (C4 only; --seconds >= 2.5)")
    ap.add_argument("--stretch", action="store_true", help="only the stretch at the hand-off against the shift estimate's")
    args = ap.parse_args()
    if args.stretch:
        return stretch_ratio(args.note, args.velocity)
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
        if args.glide:
            glide_cents(ref, sw, ((0.6, 1.5), (1.5, 2.5)))


if __name__ == "__main__":
    main()
