"""Does a note on its planned mesh glide as on the preset's mesh? (docs/instrument.md, "The mesh").

For each bench preset, the melody's loudest note (``bench_voices.py``: velocity 116, the
base note + 14) rendered alone, every voice kept nonlinear (``switching=False``), on three
meshes, each tuned to the same target: the note's planned mesh (``mesh="planned"``), the
preset's mesh and twice the preset's elements (the converged reference). The first three
partials the pickups hear below 5 kHz are tracked through the render (windows of 2048
frames, hop 512, from the quiet end backwards, each window's peak refined on a padded
spectrum) and compared window by window: the worst difference in cents while the
partial is within 40 dB of the window's largest peak.

Run: ``cd <repo> && PYTHONPATH=. python3 benchmarks/mesh_glide.py [--presets P ...] [--seconds 0.8]``
(writes ``benchmarks/results/mesh_glide.json``).
"""
from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import RESULTS, write_result  # noqa: E402

import reissner_audio as ra  # noqa: E402

FS, BLOCK = 48_000, 256
LOUDEST = {"glockenspiel-bar": 93, "pinned-strip": 64, "steel-string": 69}  # bench_voices: base + 14 at velocity 116
VELOCITY = 116
WINDOW, HOP, PAD = 2048, 512, 1 << 16


def render(preset: str, overrides: dict, mesh: str, note: int, seconds: float):
    inst = ra.Instrument.from_preset(preset, overrides, voices=1, threads=1, switching=False, mesh=mesh)
    inst.prepare(FS, BLOCK)
    inst.note_on(note, VELOCITY)
    v = inst.voice(note)
    y = np.concatenate([inst.process(BLOCK).copy() for _ in range(int(seconds * FS) // BLOCK)])
    return y.sum(axis=1), v.synth.scene.beam.elements, v.synth.oversample, inst.tuned(note)


def linear_partials_hz(tuned, n: int = 3, f_max: float = 5000.0) -> list[float]:
    """The first ``n`` elastic partials the pickups hear below ``f_max`` (the linear model)."""
    from reissner_audio.engine.tuning import pickup_mode_weights
    from reissner_audio.model.linear import linear_model

    beam = tuned.scene.beam
    lm = linear_model(beam)
    f = lm.angular_frequencies / (2 * math.pi)
    W = np.abs(pickup_mode_weights(beam, tuned.scene.pickups)).max(axis=0)
    heard = np.flatnonzero((W > 1e-6 * W.max()) & (f > 1.0) & (f < f_max))
    out = []
    for i in heard:  # distinct partials (a degenerate pair counts once)
        if not out or f[i] > out[-1] * 1.001:
            out.append(float(f[i]))
    return out[:n]


def _spectrum(x, start):
    seg = x[start : start + WINDOW] * np.hanning(WINDOW)
    return np.log(np.abs(np.fft.rfft(seg, PAD)) + 1e-300)


def _peak(X, f0, rel_band):
    df = FS / PAD
    lo, hi = max(int(f0 * (1 - rel_band) / df), 1), min(int(f0 * (1 + rel_band) / df) + 1, len(X) - 1)
    i = lo + int(np.argmax(X[lo:hi]))
    d = 0.5 * (X[i - 1] - X[i + 1]) / (X[i - 1] - 2 * X[i] + X[i + 1])
    return (i + d) * df, X[i]


def tracks(ref, others, f_lin):
    """Per partial: the reference's track (Hz) and each other render's difference (cents),
    windows where the partial is within 40 dB of the window's largest."""
    starts = list(range(0, len(ref) - WINDOW, HOP))[::-1]
    out = []
    for k, f_end in enumerate(f_lin):
        # the partial in the last window: the largest peak between its linear frequency and
        # half way to the next partial's (a held beam glides upwards: it has not come down yet)
        hi = 0.5 * (f_end + f_lin[k + 1]) if k + 1 < len(f_lin) else 1.3 * f_end
        f, rows = 0.5 * (0.99 * f_end + hi), []
        first_band = (hi - 0.99 * f_end) / (hi + 0.99 * f_end)
        for i, s in enumerate(starts):
            Xr = _spectrum(ref, s)
            f, level = _peak(Xr, f, first_band if i == 0 else 0.06)
            audible = level > Xr.max() - math.log(100.0)
            diffs = [1200 * math.log2(_peak(_spectrum(o, s), f, 0.02)[0] / f) for o in others]
            rows.append((s / FS, f, audible, diffs))
        out.append(rows[::-1])
    return out


def measure(preset: str, overrides: dict, seconds: float) -> dict:
    note = LOUDEST[preset]
    base = ra.load_preset(preset, overrides).beam.elements
    t0 = time.perf_counter()
    runs = {
        "planned": render(preset, overrides, "planned", note, seconds),
        "preset": render(preset, overrides, "preset", note, seconds),
        "fine": render(preset, {**overrides, "beam.elements": 2 * base}, "preset", note, seconds),
    }
    f_lin = linear_partials_hz(runs["fine"][3])
    tr = tracks(runs["fine"][0], [runs["planned"][0], runs["preset"][0]], f_lin)
    res = {"preset": preset, "note": note, "velocity": VELOCITY, "seconds": seconds, "wall_s": time.perf_counter() - t0,
           "elements": {k: r[1] for k, r in runs.items()}, "oversample": {k: r[2] for k, r in runs.items()},
           "partials_hz_linear": f_lin, "partials": []}  # fmt: skip
    for f_end, rows in zip(f_lin, tr):
        aud = [r for r in rows if r[2]]
        # planned vs preset: their difference; each against the fine mesh
        pl_fine = max((abs(r[3][0]) for r in aud), default=float("nan"))
        pr_fine = max((abs(r[3][1]) for r in aud), default=float("nan"))
        pl_pr = max((abs(r[3][0] - r[3][1]) for r in aud), default=float("nan"))
        glide = 1200 * math.log2(max(r[1] for r in aud) / min(r[1] for r in aud)) if aud else float("nan")
        res["partials"].append({"linear_hz": f_end, "glide_cents": glide, "windows": len(aud),
                                "track": [[round(r[0], 4), round(r[1], 3), bool(r[2]), [round(x, 3) for x in r[3]]] for r in rows],
                                "planned_vs_preset_cents": pl_pr, "planned_vs_fine_cents": pl_fine,
                                "preset_vs_fine_cents": pr_fine})  # fmt: skip
    return res


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--presets", nargs="*", default=list(LOUDEST))
    ap.add_argument("--seconds", type=float, default=0.8)
    ap.add_argument("-o", "--output", default=str(RESULTS / "mesh_glide.json"))
    args = ap.parse_args(argv)
    rows = []
    for p in args.presets:
        r = measure(p, {}, args.seconds)
        rows.append(r)
        write_result({"benchmark": "mesh-glide", "rows": rows}, args.output, "mesh_glide.py", argv)
        print(f"{p:<17} note {r['note']} v{VELOCITY}: elements planned/preset/fine {r['elements']}, K {r['oversample']} "
              f"({r['wall_s']:.0f} s)", flush=True)
        for q in r["partials"]:
            print(f"{'':<17} partial {q['linear_hz']:8.1f} Hz (glide {q['glide_cents']:6.1f} c over {q['windows']} windows): "
                  f"planned-preset {q['planned_vs_preset_cents']:.3f} c, planned-fine {q['planned_vs_fine_cents']:.3f} c, "
                  f"preset-fine {q['preset_vs_fine_cents']:.3f} c", flush=True)  # fmt: skip


if __name__ == "__main__":
    main()
