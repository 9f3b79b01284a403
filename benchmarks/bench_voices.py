"""Voices: a 16-note melody with up to 8 notes sounding, per preset (docs/instrument.md).

For glockenspiel-bar, pinned-strip and steel-string: real-time factor of the
Instrument on one thread and on all cores, the 99th-percentile block time against the
block budget, the share of voice-time spent nonlinear / linear / free, the error against
the same melody with every voice kept nonlinear (the worst partial below 5 kHz in cents,
the largest difference in dB of the peak, overall and in the tail), the speed of one
linear voice alone, and every note's pitch against its target (linear model, and
measured from a solo render's spectrum at velocity 1).

Run: ``cd <repo> && PYTHONPATH=. python3 benchmarks/bench_voices.py [--quick]``
"""
from __future__ import annotations

import argparse
import math
import os
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import RESULTS, write_result  # noqa: E402

import reissner_audio as ra  # noqa: E402

FS, BLOCK = 48_000, 256
MELODY_STEPS = (0, 4, 7, 12, 11, 7, 9, 12, 14, 12, 11, 7, 5, 4, 2, 0)  # semitones above the base note
BASE = {"glockenspiel-bar": 79, "pinned-strip": 50, "steel-string": 55}
STEP_S, HOLD_S, TAIL_S = 0.125, 1.0, 1.0  # a note every 1/8 s held 1 s: 8 sound at once


def melody(base: int):
    ev = []
    for i, st in enumerate(MELODY_STEPS):
        t = i * STEP_S
        ev.append((round(t * FS), "note_on", (base + st, 60 + (37 * i) % 60)))
        ev.append((round((t + HOLD_S) * FS), "note_off", (base + st,)))
    return sorted(ev, key=lambda e: e[0])


def play(inst, events, frames):
    """Render with events at their frames; ``(audio, block wall times s)``."""
    out = np.zeros((frames, inst.n_channels))
    pending, done, times = list(events), 0, []
    while done < frames:
        m = min(BLOCK, frames - done)
        while pending and pending[0][0] < done + m:
            f, name, args = pending.pop(0)
            getattr(inst, name)(*args, offset_frames=f - done)
        t0 = time.perf_counter()
        inst.process(m, out=out[done : done + m])
        times.append(time.perf_counter() - t0)
        done += m
    return out, np.array(times)


def peaks_hz(x, f_max=5000.0, rel=1e-3):
    X = np.abs(np.fft.rfft(x * np.hanning(len(x))))
    f = np.fft.rfftfreq(len(x), 1 / FS)
    i = np.flatnonzero((X[1:-1] > X[:-2]) & (X[1:-1] >= X[2:]) & (X[1:-1] > rel * X.max())) + 1
    return f[i[f[i] < f_max]]


def refine_hz(x, f0, half_band=15.0):
    n = 1 << 21
    X = np.log(np.abs(np.fft.rfft(x * np.hanning(len(x)), n)) + 1e-300)
    f = np.fft.rfftfreq(n, 1 / FS)
    band = np.flatnonzero((f > f0 - half_band) & (f < f0 + half_band))
    i = band[np.argmax(X[band])]
    d = 0.5 * (X[i - 1] - X[i + 1]) / (X[i - 1] - 2 * X[i] + X[i + 1])
    return f[i] + d * (f[1] - f[0])


def cents(a, b):
    return 1200 * math.log2(a / b)


def linear_voice_decay(preset: str, overrides: dict, note: int, seconds: int = 60) -> dict:
    """One linear voice over a ``seconds`` decay (never freed; its flush on, and off):
    real-time factor of ``Voice.process`` per 10 s window, and through the Instrument."""
    from reissner_audio.engine._voice_kernels import linear_voice_advance
    from reissner_audio.engine.voice import HOP_FRAMES

    out = {}
    for flush in (True, False):
        inst = ra.Instrument.from_preset(preset, overrides, voices=1, threads=1)
        inst.prepare(FS, BLOCK)
        inst.note_on(note, 127)
        v = inst.voice(note)
        while v.mode != "linear":
            inst.process(BLOCK)
        if not flush:
            v.level[0] = 0.0
        v.level[1] = -1.0  # never freed (an exactly silent voice would be)
        buf = np.zeros((BLOCK, inst.n_channels))
        rtf, frame = [], 0
        for _ in range(seconds // 10):
            t0 = time.perf_counter()
            for _ in range(10 * FS // BLOCK):
                linear_voice_advance(v.qm, v.vm, v.A, v.wq, v.wv, BLOCK, buf, v.hp, v.has_hp, v.hp_state, v.omega2,
                                     v.level, frame, HOP_FRAMES)  # fmt: skip
                frame += BLOCK
            rtf.append(10 / (time.perf_counter() - t0))
        tiny = sum(int(np.count_nonzero((a != 0) & (np.abs(a) < np.finfo(float).tiny))) for a in (v.qm, v.vm, v.hp_state))
        out["linear_voice_rtf_per_10s" + ("" if flush else "_no_flush")] = rtf
        out["linear_voice_subnormal_values_after" + ("" if flush else "_no_flush")] = tiny
    inst = ra.Instrument.from_preset(preset, overrides, voices=1, threads=1)
    inst.prepare(FS, BLOCK)
    inst.note_on(note, 1)
    v = inst.voice(note)
    while v.mode != "linear":
        inst.process(BLOCK)
    t0 = time.perf_counter()
    for _ in range(2 * FS // BLOCK):
        v.process(BLOCK, 0)
    out["rtf_one_linear_voice_process"] = 2 / (time.perf_counter() - t0)
    t0 = time.perf_counter()
    for _ in range(2 * FS // BLOCK):
        inst.process(BLOCK)
    out["rtf_one_linear_voice_instrument"] = 2 / (time.perf_counter() - t0)
    out["linear_voice_modes"] = len(v.omega)
    return out


def bench(preset: str, overrides: dict, reference: bool) -> dict:
    events = melody(BASE[preset])
    notes = sorted({e[2][0] for e in events if e[1] == "note_on"})
    frames = round((len(MELODY_STEPS) * STEP_S + HOLD_S + TAIL_S) * FS)
    res = {"preset": preset, "overrides": overrides, "notes": notes, "audio_s": frames / FS, "block": BLOCK}
    t0 = time.perf_counter()
    inst1 = ra.Instrument.from_preset(preset, overrides, voices=8, threads=1)
    inst1.prepare(FS, BLOCK)
    inst1.preload(notes)
    res["tune_and_build_s"] = time.perf_counter() - t0
    res["max_cents_linear_model"] = max(abs(inst1.tuned(n).cents_off) for n in notes)
    cores = os.cpu_count() or 1
    instn = ra.Instrument.from_preset(preset, overrides, voices=8, threads=cores)
    instn.prepare(FS, BLOCK)
    instn.preload(notes)
    a1, t1 = play(inst1, events, frames)
    an, tn = play(instn, events, frames)
    res["bit_identical_1_vs_all_cores"] = bool(np.array_equal(a1, an))
    budget = BLOCK / FS
    res["rtf_1_thread"] = frames / FS / t1.sum()
    res["rtf_all_cores"] = frames / FS / tn.sum()
    res["cores"] = cores
    res["p99_block_ms_1_thread"] = 1e3 * float(np.percentile(t1, 99))
    res["p99_block_ms_all_cores"] = 1e3 * float(np.percentile(tn, 99))
    res["block_budget_ms"] = 1e3 * budget
    share = inst1.voice_time_s()
    slots = 8 * frames / FS
    res["voice_time_share"] = {"nonlinear": share["nonlinear"] / slots, "linear": share["linear"] / slots,
                               "free": 1 - (share["nonlinear"] + share["linear"]) / slots}  # fmt: skip
    res.update(linear_voice_decay(preset, overrides, notes[0]))
    # pitch of every note, measured from a solo render at velocity 1 (0.5 s)
    worst = 0.0
    for n in notes:
        s = ra.Instrument.from_preset(preset, overrides, voices=1, threads=1)
        s.prepare(FS, BLOCK)
        y, _ = play(s, [(0, "note_on", (n, 1))], FS // 2)
        target = 440.0 * 2 ** ((n - 69) / 12)
        worst = max(worst, abs(cents(refine_hz(y[2000:, 0] + y[2000:, -1], target), target)))
    res["max_cents_measured"] = worst
    if reference:
        ref = ra.Instrument.from_preset(preset, overrides, voices=8, threads=cores, switching=False)
        ref.prepare(FS, BLOCK)
        ref.preload(notes)
        b, tb = play(ref, events, frames)
        res["rtf_all_nonlinear_all_cores"] = frames / FS / tb.sum()
        pk = np.abs(b).max()
        res["diff_db_overall"] = 20 * math.log10(np.abs(a1 - b).max() / pk)
        tail = round((len(MELODY_STEPS) * STEP_S + HOLD_S) * FS)
        res["diff_db_tail"] = 20 * math.log10(np.abs(a1 - b)[tail:].max() / pk)
        worst = 0.0
        for f in peaks_hz(b[:, 0]):
            worst = max(worst, abs(cents(refine_hz(a1[:, 0], f, 5.0), refine_hz(b[:, 0], f, 5.0))))
        res["worst_partial_cents_vs_all_nonlinear"] = worst
    return res


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--presets", nargs="*", default=list(BASE))
    ap.add_argument("--no-reference", action="store_true", help="skip the all-nonlinear render (slow)")
    ap.add_argument("--decay-only", action="store_true", help="only the 60 s linear-voice decay")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    ap.add_argument("-o", "--output", default=str(RESULTS / "bench_voices.json"))
    args = ap.parse_args(argv)
    from reissner_audio.presets.loader import parse_override

    overrides = dict(parse_override(s) for s in args.set)
    rows = []
    if args.decay_only:
        for p in args.presets:
            r = linear_voice_decay(p, overrides, BASE[p])
            print(p, {k: (np.round(v, 1).tolist() if isinstance(v, list) else round(v, 1)) for k, v in r.items()}, flush=True)
            rows.append({"preset": p, **r})
        write_result({"benchmark": "voices-decay", "rows": rows}, args.output, "bench_voices.py", argv)
        return
    for p in args.presets:
        r = bench(p, overrides, not args.no_reference)
        rows.append(r)
        sh = r["voice_time_share"]
        print(f"{p:<17} notes {r['notes'][0]}-{r['notes'][-1]}: RTF {r['rtf_1_thread']:.2f}x (1 thread), "
              f"{r['rtf_all_cores']:.2f}x ({r['cores']} cores; bit-identical {r['bit_identical_1_vs_all_cores']}); "
              f"p99 block {r['p99_block_ms_1_thread']:.2f} / {r['p99_block_ms_all_cores']:.2f} ms of {r['block_budget_ms']:.2f}; "
              f"voice-time nonlinear {sh['nonlinear']:.1%} linear {sh['linear']:.1%} free {sh['free']:.1%}; "
              f"one linear voice {r['rtf_one_linear_voice_process']:.0f}x ({r['linear_voice_modes']} modes; "
              f"{r['rtf_one_linear_voice_instrument']:.0f}x through the Instrument; over 60 s, per 10 s: "
              f"{min(r['linear_voice_rtf_per_10s']):.0f}-{max(r['linear_voice_rtf_per_10s']):.0f}x, without the flush "
              f"{min(r['linear_voice_rtf_per_10s_no_flush']):.0f}-{max(r['linear_voice_rtf_per_10s_no_flush']):.0f}x, "
              f"subnormal values {r['linear_voice_subnormal_values_after']} / {r['linear_voice_subnormal_values_after_no_flush']}); "
              f"pitch: linear model {r['max_cents_linear_model']:.3f} c, measured {r['max_cents_measured']:.3f} c; "
              f"tune+build {r['tune_and_build_s']:.1f} s", flush=True)  # fmt: skip
        if "diff_db_tail" in r:
            print(f"{'':<17} vs all-nonlinear ({r['rtf_all_nonlinear_all_cores']:.2f}x): worst partial "
                  f"{r['worst_partial_cents_vs_all_nonlinear']:.3f} c, difference {r['diff_db_overall']:.1f} dB overall, "
                  f"{r['diff_db_tail']:.1f} dB in the tail", flush=True)  # fmt: skip
    write_result({"benchmark": "voices", "rows": rows}, args.output, "bench_voices.py", argv)


if __name__ == "__main__":
    main()
