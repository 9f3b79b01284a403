"""Voices: a 16-note melody with up to 8 notes sounding, per preset (docs/instrument.md).

For glockenspiel-bar, pinned-strip and steel-string: real-time factor of the
Instrument on one thread and on all cores, the 99th-percentile block time against the
block budget, the share of voice-time spent nonlinear / KC (tension-modulated, docs/theory.md
§10.6) / linear / free, the same melody on one thread without the KC phase, one voice's
cost per phase of its life, the same melody with every voice's K planned at velocity 127
(``instrument.velocity_class_db = 0``, when the velocity classes change a K; docs/instrument.md,
"K per velocity") and each note-on's K, the error against
the same melody with every voice kept nonlinear on the same steps (the worst partial below 5 kHz in cents,
each note's alone in each window between its events, :func:`partial_cents`, with the partials one render
lacks listed; the largest difference in dB of the peak, overall, in the tail and per note), the speed of one
linear voice through the Instrument over a 60 s decay (a free beam's preset strike that
turns it: its carried voice, then the rest-frame voice of a strike at its middle; the
median and p99 block), and every note's pitch against
its target (linear model, and measured from a solo render's spectrum at velocity 1 with
``instrument.velocity_range_db`` = 100: the tuning is defined at small amplitude, and the
pinned strip at the preset's 30 dB range still glides about 11 cents at velocity 1).

Run: ``cd <repo> && PYTHONPATH=. python3 benchmarks/bench_voices.py [--presets P ...]
[--no-reference] [--decay-only] [--mesh planned] [--compare-meshes] [--set KEY=VALUE]`` (writes
``benchmarks/results/voices.json``).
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


def _padded_log_spectrum(x, n=1 << 21):
    """The Hann-windowed log magnitude of ``x`` zero-padded to ``n`` and its bin spacing (Hz)."""
    return np.log(np.abs(np.fft.rfft(x * np.hanning(len(x)), n)) + 1e-300), FS / n


def _interior_peak_hz(X, df, f0, half_band):
    """The largest bin of ``X`` within ``f0 ± half_band`` refined by a parabola, or None when it
    is at the band's edge (the skirt of a larger neighbour, not a peak of its own)."""
    lo, hi = max(int((f0 - half_band) / df), 1), min(int((f0 + half_band) / df) + 1, len(X) - 1)
    i = lo + int(np.argmax(X[lo:hi]))
    if i in (lo, hi - 1):
        return None
    return (i + 0.5 * (X[i - 1] - X[i + 1]) / (X[i - 1] - 2 * X[i] + X[i + 1])) * df


def worst_partial_cents(a, b, f_max=5000.0) -> float:
    """The largest frequency difference (cents) between the peaks of ``b`` below ``f_max`` (within
    60 dB of its largest) and the same peaks of ``a``. Each peak is refined inside its own main
    lobe (±0.5 Hz about the unpadded peak, both renders in the same band, on one padded spectrum each): a
    local maximum of a 4 s melody's spectrum that is only the skirt of a louder neighbour is not
    a partial (a ±5 Hz band then picked the band's edge or the neighbour: the "4.13 cents" of
    docs/instrument.md). A peak of ``a`` that moved out of that lobe is looked for within ±5 Hz
    (and counts 5 Hz off if it is not there)."""
    Xa, df = _padded_log_spectrum(a)
    Xb, _ = _padded_log_spectrum(b)
    worst = 0.0
    for f in peaks_hz(b, f_max):
        fb = _interior_peak_hz(Xb, df, f, 0.5)
        if fb is None:
            continue
        fa = _interior_peak_hz(Xa, df, f, 0.5) or _interior_peak_hz(Xa, df, f, 5.0) or fb + 5.0
        worst = max(worst, abs(cents(fa, fb)))
    return worst


def _window_partials_hz(X, df, T, f_max, rel_db):
    """The partials of one window's padded log spectrum ``X`` (bin ``df`` Hz, window ``T`` s):
    local maxima within ``rel_db`` of its largest, below ``f_max``, each the largest within
    ±3/T (a Hann window's sidelobes, ±2.5/T and beyond, are not partials), refined in ±1/T."""
    floor = X.max() - rel_db / 20 * math.log(10)
    step = max(int(round(1 / (T * df))), 1)  # one unpadded bin
    Y = X[::step]
    i = np.flatnonzero((Y[1:-1] > Y[:-2]) & (Y[1:-1] >= Y[2:]) & (Y[1:-1] > floor)) + 1
    out = []
    for f in i * step * df:
        if f >= f_max:
            break
        fr = _interior_peak_hz(X, df, f, 1 / T)
        if fr is None:
            continue
        lo, hi = max(int((fr - 3 / T) / df), 0), min(int((fr + 3 / T) / df) + 1, len(X))
        if X[lo:hi].max() > X[int(round(fr / df))] + 1e-9:
            continue  # a sidelobe, or the skirt of a louder partial
        if not out or fr - out[-1] > 1 / T:
            out.append(fr)
    return out


def _amplitude_db(X, win_sum):
    """``X`` (a Hann spectrum's log magnitude) as a sinusoid's amplitude in dB (0 dB: amplitude 1)."""
    return 20 / math.log(10) * X + 20 * math.log10(2 / win_sum)


#: A reading counts at most this many times the shift the difference can hold (:func:`partial_cents`),
#: where the difference is small enough for the first order (``rho`` below :data:`LINEAR_RHO`). A
#: frequency step inside the window (a hand-off) reads up to ~7 times that start-of-window bound
#: (3.7 at mid-window, 6.8 at 90 %: tests/test_partial_metric.py); the strip's ill-conditioned
#: readings were 30–18000 times theirs.
SHIFT_MARGIN, LINEAR_RHO = 10.0, 0.5


def peak_partial_db(windows) -> float:
    """The largest partial's amplitude (dB, :func:`_amplitude_db`) over a note's ``windows``."""
    return max(_amplitude_db(np.log(np.abs(np.fft.rfft(y * np.hanning(len(y)))).max() + 1e-300), np.hanning(len(y)).sum())
               for y in windows)  # fmt: skip


#: The lowest frequency a partial is compared at (Hz): the audible band.
AUDIBLE_HZ = 20.0


def partial_cents(a, b, fs=FS, f_max=5000.0, rel_db=40.0, max_cents=25.0, note_peak_db=None, floor_db=60.0,
                  f_min=AUDIBLE_HZ) -> dict:
    """Every partial of ``b`` (the reference window) from ``f_min`` (the audible band: a free
    bar's rigid sway, the glockenspiel's 6 Hz, is no partial) below ``f_max`` within ``rel_db`` of its
    largest — or, given the note's largest partial ``note_peak_db`` (:func:`peak_partial_db`),
    within ``floor_db`` of that (the issue's tail criterion, −60 dB of the peak: a damped
    window's quiet partials do not count, a loud window's −50 dB ones do) — found again in ``a`` (the same window of the other render): ``worst_cents`` (the
    largest |difference| of the found ones, ``worst_hz`` where; ``found``: each ``(f_hz, cents)``), ``missing`` (``(f_hz, level_dB)``
    of ``b``'s partials ``a`` has no peak of its own for within ``max_cents`` — nor nearer to
    another partial of ``b`` — reported as missing, not as a number of cents), ``extra`` (``a``'s
    partials ``b`` lacks, the same way) and ``partials`` (how many ``b`` has). One padded Hann
    spectrum per render; a peak's frequency is refined on the log spectrum (parabola).
    A peak's reading counts at most :data:`SHIFT_MARGIN` times the shift the difference ``a − b``
    can hold there: a shift ``δ`` of a partial from the window's start makes, to first order,
    ``|A − B| / |B| = 2π·δ·t_c`` at the peak (``t_c = |F[t·b]| / |F[b]|``, the partial's centre of
    mass in the window, its decay included; an earlier phase difference, or another partial's
    leakage, only adds to ``|A − B|``, so the bound errs large). Applied only where that ratio is
    below :data:`LINEAR_RHO` (a larger difference: the reading stands). A gliding note's ripple
    peaks, where the two renders agree to −70 dB, are then not read as cents (the strip's "10.035
    cents", docs/instrument.md); such peaks are listed in ``unresolved`` ``(f_hz, reading, bound)``."""
    T = len(b) / fs
    n = 1 << max(int(math.ceil(math.log2(len(b)))) + 4, 16)
    w = np.hanning(len(b))
    Xa, Xb, Xd = (np.log(np.abs(np.fft.rfft(x * w, n)) + 1e-300) for x in (a, b, a - b))
    Xt = np.log(np.abs(np.fft.rfft(b * w * (np.arange(len(b)) / fs), n)) + 1e-300)  # b's first moment in time
    df = fs / n
    if note_peak_db is None:
        floor = (Xb.max() - rel_db / 20 * math.log(10),) * 2
        wide = rel_db + 20.0
    else:  # the note's floor in each spectrum's log units
        floor = ((note_peak_db - floor_db - 20 * math.log10(2 / w.sum())) / 20 * math.log(10),) * 2
        wide = max(floor_db + 20.0 + _amplitude_db(max(Xa.max(), Xb.max()), w.sum()) - note_peak_db, 20.0)

    pa, pb = (_window_partials_hz(X, df, T, f_max + 100.0, wide) for X in (Xa, Xb))  # (the other's candidates)

    def match(fy, fx, Y):
        """``(found, missing)``: the partials ``fy`` (of the spectrum ``Y``) with a partial of the
        other render's ``fx`` within their band (pairs ``(f_other, f)``), or none (``(f, level dB)``)."""
        found, missing = [], []
        for k, f in enumerate(fy):
            gap = min(abs(f - fy[k - 1]) if k else math.inf, abs(fy[k + 1] - f) if k + 1 < len(fy) else math.inf)
            half = min(max(2 / T, f * (2 ** (max_cents / 1200) - 1)), 0.5 * gap)
            near = [g for g in fx if abs(g - f) < half]
            if near:
                found.append((min(near, key=lambda g: abs(g - f)), f))
            else:
                missing.append((f, 20 / math.log(10) * (Y[int(round(f / df))] - Y.max())))
        return found, missing

    fb = [f for f in pb if f_min <= f < f_max and Xb[int(round(f / df))] > floor[1]]
    fa = [f for f in pa if f_min <= f < f_max and Xa[int(round(f / df))] > floor[0]]
    found, missing = match(fb, pa, Xb)
    _, extra = match(fa, pb, Xa)
    worst, worst_hz, read, unresolved = 0.0, None, [], []
    for f_a, f_b in found:
        c = cents(f_a, f_b)
        i = int(round(f_b / df))
        rho = math.exp(Xd[i] - Xb[i])  # |A − B| / |B| at the peak
        bound = abs(cents(f_b + rho / (2 * math.pi * math.exp(Xt[i] - Xb[i])), f_b))
        if rho < LINEAR_RHO and abs(c) > SHIFT_MARGIN * bound:
            unresolved.append((f_b, c, bound))
            c = math.copysign(SHIFT_MARGIN * bound, c)
        read.append((f_b, c))
        if abs(c) > worst:
            worst, worst_hz = abs(c), f_b
    return {"worst_cents": worst, "worst_hz": worst_hz, "missing": missing, "extra": extra, "partials": len(found) + len(missing),
            "found": read, "unresolved": unresolved}  # fmt: skip


def note_windows(events, note: int, frames: int, max_s: float = 0.5, min_s: float = 0.1) -> list[tuple[int, int]]:
    """The windows ``(start, end)`` frames a note's partials are compared in: from each of its
    events (note-on, note-off) to its next one, at most ``max_s``, at least ``min_s`` long."""
    t = sorted({e[0] for e in events if e[2][0] == note})
    out = []
    for i, t0 in enumerate(t):
        t1 = min(t[i + 1] if i + 1 < len(t) else frames, t0 + round(max_s * FS), frames)
        if t1 - t0 >= min_s * FS:
            out.append((t0, t1))
    return out


def per_note_partials(sw_notes, ref_notes, notes, events, frames) -> dict:
    """Each note's partials in each of its windows (:func:`note_windows`), switched against all-nonlinear."""
    worst, rows, missing, extra, unresolved = 0.0, [], [], [], []
    for k, n in enumerate(notes):
        windows = [(t0, t1) for t0, t1 in note_windows(events, n, frames) if np.abs(ref_notes[k][t0:t1, 0]).max() > 0]
        if not windows:
            continue
        peak_db = peak_partial_db([ref_notes[k][t0:t1, 0] for t0, t1 in windows])
        for t0, t1 in windows:
            a, b = sw_notes[k][t0:t1, 0], ref_notes[k][t0:t1, 0]
            r = partial_cents(a, b, note_peak_db=peak_db)
            rows.append({"note": n, "window_s": [t0 / FS, t1 / FS], **r})
            missing += [(n, t0 / FS, f, lev) for f, lev in r["missing"]]
            extra += [(n, t0 / FS, f, lev) for f, lev in r["extra"]]
            unresolved += [(n, t0 / FS, f, c, bound) for f, c, bound in r["unresolved"] if abs(c) > 0.1]
            if r["worst_cents"] > worst:
                worst, at = r["worst_cents"], (n, t0 / FS, r["worst_hz"])
    return {"worst_cents": worst, "worst_at": at if worst > 0 else None, "missing": missing, "extra": extra, "windows": rows,
            "unresolved": unresolved}  # fmt: skip


def play_notes(inst, events, frames, notes) -> list:
    """Each note's own events alone (``inst.reset()`` before each): the melody note by note."""
    out = []
    for n in notes:
        inst.reset()
        out.append(play(inst, [e for e in events if e[2][0] == n], frames)[0])
    inst.reset()
    return out


#: Losses of the 60 s decay: T60 long enough that the voice still sounds after 60 s.
DECAY_T60 = {"beam.loss.t60_low_s": 60.0, "beam.loss.t60_high_s": 30.0}


def _linear_voice(preset: str, overrides: dict, note: int, flush: bool = True):
    """An Instrument with one voice struck at velocity 127 and run until it is linear;
    ``flush`` False: no mode is ever zeroed (they decay into subnormal floats)."""
    from reissner_audio.engine import voice as voice_mod

    flush_db = voice_mod.FLUSH_DB
    voice_mod.FLUSH_DB = flush_db if flush else math.inf
    try:
        inst = ra.Instrument.from_preset(preset, overrides, voices=1, threads=1, common_latency=COMMON_LATENCY[0])
        inst.prepare(FS, BLOCK)
        inst.note_on(note, 127)
        v = inst.voice(note)
        while v.mode != "linear":
            inst.process(BLOCK)
    finally:
        voice_mod.FLUSH_DB = flush_db
    return inst, v


def _rtf_windows(inst, seconds: int, window_s: int, block_times: list | None = None) -> list[float]:
    """Real-time factor per ``window_s`` window of ``seconds`` of 256-frame blocks; each
    block's wall time (s) appended to ``block_times`` if given."""
    buf = np.zeros((BLOCK, inst.n_channels))
    rtf = []
    for _ in range(seconds // window_s):
        t0 = time.perf_counter()
        for _ in range(window_s * FS // BLOCK):
            t1 = time.perf_counter()
            inst.process(BLOCK, out=buf)
            if block_times is not None:
                block_times.append(time.perf_counter() - t1)
        rtf.append(window_s / (time.perf_counter() - t0))
    return rtf


def _subnormal(v) -> int:
    return sum(int(np.count_nonzero((a != 0) & (np.abs(a) < np.finfo(float).tiny))) for a in (v.qm, v.vm, v.hp_state))


def linear_voice_decay(preset: str, overrides: dict, note: int) -> dict:
    """One linear voice through the Instrument (256-frame blocks): real-time factor per
    10 s window over a 60 s decay (:data:`DECAY_T60`), and per 1 s window over the
    first 5 s with the preset's losses, with the flush of docs/instrument.md and
    without it (its upper modes decay into subnormal floats); subnormal state values
    at the end of each."""
    from reissner_audio.engine import voice as voice_mod

    out = {}
    inst, v = _linear_voice(preset, {**overrides, **DECAY_T60}, note)
    times: list[float] = []
    out["linear_voice_rtf_per_10s"] = _rtf_windows(inst, 60, 10, times)
    out["linear_voice_p99_block_ms"] = 1e3 * float(np.percentile(times, 99))
    out["linear_voice_median_block_us"] = 1e6 * float(np.median(times))  # (a loaded machine: less moved by preemption)
    out["linear_voice_carried"] = bool(v.carried)
    out["linear_voice_sounding_after_60s"] = v.mode == "linear"
    out["linear_voice_subnormal_values_after_60s"] = _subnormal(v)
    out["linear_voice_modes"] = len(v.omega)
    free_db = voice_mod.FREE_DB
    voice_mod.FREE_DB = math.inf  # kept (not freed 100 dB down) for the 5 s
    try:
        for flush in (True, False):
            inst, v = _linear_voice(preset, overrides, note, flush)
            tag = "" if flush else "_no_flush"
            out["linear_voice_rtf_per_1s_preset_losses" + tag] = _rtf_windows(inst, 5, 1)
            out["linear_voice_subnormal_values_after_5s" + tag] = _subnormal(v)
    finally:
        voice_mod.FREE_DB = free_db
    return out


def _at_127(overrides: dict) -> dict:
    """The overrides with every voice's K planned at velocity 127 (no velocity classes, as before them)."""
    return {**overrides, "instrument.velocity_class_db": 0.0}


def _kc_off(overrides: dict) -> dict:
    """The overrides with no KC phase (nonlinear → linear at ½·tolerance, as before it)."""
    return {**overrides, "instrument.kc_shift_cents": 0.0}


def phase_costs(preset: str, overrides: dict, note: int, seconds: float = 2.5) -> dict:
    """One voice at velocity 127 on one thread: real-time factor of the blocks it spent
    in each phase of its life (a block counts for the phase it started in)."""
    inst = ra.Instrument.from_preset(preset, overrides, voices=1, threads=1, common_latency=COMMON_LATENCY[0])
    inst.prepare(FS, BLOCK)
    v = inst.voice(note)
    inst.note_on(note, 127)
    buf = np.zeros((BLOCK, inst.n_channels))
    wall, frames = {}, {}
    for _ in range(int(seconds * FS) // BLOCK):
        mode = v.mode
        t0 = time.perf_counter()
        inst.process(BLOCK, out=buf)
        wall[mode] = wall.get(mode, 0.0) + time.perf_counter() - t0
        frames[mode] = frames.get(mode, 0) + BLOCK
    # (the first block starts free: the strike is applied inside it)
    return {m: frames[m] / FS / wall[m] for m in wall if wall[m] > 0 and m != "free"}


def bench(preset: str, overrides: dict, reference: bool, mesh: str = "preset") -> dict:
    events = melody(BASE[preset])
    notes = sorted({e[2][0] for e in events if e[1] == "note_on"})
    velocities = sorted({e[2][1] for e in events if e[1] == "note_on"})
    frames = round((len(MELODY_STEPS) * STEP_S + HOLD_S + TAIL_S) * FS)
    res = {"preset": preset, "overrides": overrides, "mesh": mesh, "notes": notes, "audio_s": frames / FS, "block": BLOCK}
    t0 = time.perf_counter()
    inst1 = ra.Instrument.from_preset(preset, overrides, voices=8, threads=1, mesh=mesh, common_latency=COMMON_LATENCY[0])
    inst1.prepare(FS, BLOCK)
    inst1.preload(notes, velocities)
    res["tune_and_build_s"] = time.perf_counter() - t0
    res["max_cents_linear_model"] = max(abs(inst1.tuned(n).cents_off) for n in notes)
    cores = os.cpu_count() or 1
    instn = ra.Instrument.from_preset(preset, overrides, voices=8, threads=cores, mesh=mesh, common_latency=COMMON_LATENCY[0])
    instn.prepare(FS, BLOCK)
    instn.preload(notes, velocities)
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
    res["voice_time_share"] = {"nonlinear": share["nonlinear"] / slots, "kc": share["kc"] / slots,
                               "linear": share["linear"] / slots,
                               "free": 1 - (share["nonlinear"] + share["kc"] + share["linear"]) / slots}  # fmt: skip
    struck = [(e[2][0], e[2][1]) for e in events if e[1] == "note_on"]
    res["oversample_per_note_on"] = {f"{n}@{v}": inst1.voice(n, v).K for n, v in struck}
    if any(inst1.voice(n, v).K != inst1.voice(n, 127).K for n, v in struck):  # the same melody at 127's K, same run
        inst7 = ra.Instrument.from_preset(preset, _at_127(overrides), voices=8, threads=1, mesh=mesh, common_latency=COMMON_LATENCY[0])
        inst7.prepare(FS, BLOCK)
        inst7.preload(notes)
        _, t7 = play(inst7, events, frames)
        res["rtf_1_thread_k_at_127"] = frames / FS / t7.sum()
        res["oversample_at_127"] = {n: inst7.voice(n).K for n in notes}
        res["nonlinear_share_k_at_127"] = inst7.voice_time_s()["nonlinear"] / slots
    if share["kc"] > 0:  # the same melody without the KC phase, in the same run
        inst0 = ra.Instrument.from_preset(preset, _kc_off(overrides), voices=8, threads=1, mesh=mesh, common_latency=COMMON_LATENCY[0])
        inst0.prepare(FS, BLOCK)
        inst0.preload(notes, velocities)
        _, t0 = play(inst0, events, frames)
        res["rtf_1_thread_without_kc"] = frames / FS / t0.sum()
        res["nonlinear_share_without_kc"] = inst0.voice_time_s()["nonlinear"] / slots
        res["one_voice_rtf_per_phase"] = phase_costs(preset, overrides, notes[0])
    if mesh == "planned":
        res["elements"] = {n: inst1.tuned(n).scene.beam.elements for n in notes}
        res["oversample"] = {n: inst1.voice(n).synth.oversample for n in notes}
    else:
        res.update(linear_voice_decay(preset, overrides, notes[0]))
    # pitch of every note at small amplitude: a solo render at velocity 1, 100 dB below 127 (0.5 s)
    worst = 0.0
    for n in notes:
        quiet = {**(overrides or {}), "instrument.velocity_range_db": 100.0}
        s = ra.Instrument.from_preset(preset, quiet, voices=1, threads=1, mesh=mesh, common_latency=COMMON_LATENCY[0])
        s.prepare(FS, BLOCK)
        y, _ = play(s, [(0, "note_on", (n, 1))], FS // 2)
        target = 440.0 * 2 ** ((n - 69) / 12)
        worst = max(worst, abs(cents(refine_hz(y[2000:, 0] + y[2000:, -1], target), target)))
    res["max_cents_measured"] = worst
    if reference:
        # every voice nonlinear on the same steps (a different K is a different decimator latency:
        # the K per velocity's own sound is tests/test_velocity_k.py's)
        ref = ra.Instrument.from_preset(preset, overrides, voices=8, threads=cores, switching=False, mesh=mesh, common_latency=COMMON_LATENCY[0])
        ref.prepare(FS, BLOCK)
        ref.preload(notes)
        b, tb = play(ref, events, frames)
        res["rtf_all_nonlinear_all_cores"] = frames / FS / tb.sum()
        pk = np.abs(b).max()
        res["diff_db_overall"] = 20 * math.log10(np.abs(a1 - b).max() / pk)
        tail = round((len(MELODY_STEPS) * STEP_S + HOLD_S) * FS)
        res["diff_db_tail"] = 20 * math.log10(np.abs(a1 - b)[tail:].max() / pk)
        # the melody's 4 s spectrum: its local maxima are mostly ripple (re-strikes, dampers, glides), not
        # partials (benchmarks/string_melody_notes.py; docs/instrument.md, "Measured"): kept for comparison
        res["melody_spectrum_peaks_cents"] = worst_partial_cents(a1[:, 0], b[:, 0])
        # each note alone (no voice is stolen in the melody: the notes' sum is the melody), its partials per window
        a_notes, b_notes = play_notes(inst1, events, frames, notes), play_notes(ref, events, frames, notes)
        res["notes_sum_is_the_melody"] = bool(np.array_equal(sum(a_notes), a1) and np.array_equal(sum(b_notes), b))
        pn = per_note_partials(a_notes, b_notes, notes, events, frames)
        res["worst_partial_cents_vs_all_nonlinear"] = pn["worst_cents"]
        res["worst_partial_at"] = pn["worst_at"]
        res["missing_partials"], res["extra_partials"] = pn["missing"], pn["extra"]
        res["unresolved_partials"] = pn["unresolved"]  # (note, window s, Hz, reading, bound): readings > 0.1 c held to the bound
        res["diff_db_per_note"] = {n: 20 * math.log10(max(np.abs(x - y).max(), 1e-300) / pk)
                                   for n, x, y in zip(notes, a_notes, b_notes)}  # fmt: skip
    return res


def compare_meshes(preset: str, overrides: dict) -> dict:
    """The melody on one thread with the preset's mesh and with ``mesh="planned"``, back
    to back (one run: the ratio holds on a loaded machine)."""
    events = melody(BASE[preset])
    notes = sorted({e[2][0] for e in events if e[1] == "note_on"})
    frames = round((len(MELODY_STEPS) * STEP_S + HOLD_S + TAIL_S) * FS)
    res = {}
    for mesh in ("preset", "planned"):
        inst = ra.Instrument.from_preset(preset, overrides, voices=8, threads=1, mesh=mesh, common_latency=COMMON_LATENCY[0])
        inst.prepare(FS, BLOCK)
        inst.preload(notes)
        _, t = play(inst, events, frames)
        elements = [inst.tuned(n).scene.beam.elements for n in notes]
        k = [inst.voice(n).synth.oversample for n in notes]
        res[mesh] = {"rtf_1_thread": frames / FS / t.sum(), "p99_block_ms": 1e3 * float(np.percentile(t, 99)),
                     "elements": [min(elements), max(elements)], "oversample": [min(k), max(k)],
                     "nonlinear_share": inst.voice_time_s()["nonlinear"] / (8 * frames / FS)}  # fmt: skip
        print(f"{preset:<17} mesh {mesh:<8} N {min(elements)}-{max(elements)}, K {min(k)}-{max(k)}: RTF "
              f"{res[mesh]['rtf_1_thread']:.3f}x (1 thread), p99 block {res[mesh]['p99_block_ms']:.1f} ms, "
              f"nonlinear {res[mesh]['nonlinear_share']:.1%} of the voice-time", flush=True)  # fmt: skip
    return {"preset": preset, **res}


def centre_strike(preset: str, overrides: dict) -> dict:
    """Overrides that strike the preset's free beam at its middle: it flies without
    turning, and its linear voice is a rest-frame one."""
    scene = ra.load_preset(preset, overrides)
    mid = 0.5 * scene.beam.length_m
    return {**overrides, **{f"excitation[{i}].position_m": mid for i in range(len(scene.excitations))}}


def decay_rows(preset: str, overrides: dict, note: int) -> list[dict]:
    """The 60 s decay of the preset's own strike (a carried voice if its free beam turns)
    and, for a free beam, of a strike at its middle (a rest-frame voice), one after the
    other (docs/instrument.md, "Speed")."""
    rows = [{"preset": preset, "strike": "preset", **linear_voice_decay(preset, overrides, note)}]
    if rows[0]["linear_voice_carried"]:
        rows.append({"preset": preset, "strike": "centre", **linear_voice_decay(preset, centre_strike(preset, overrides), note)})
    return rows


def print_decay(p: str, r: dict) -> None:
    a = r["linear_voice_rtf_per_10s"]
    b, c = r["linear_voice_rtf_per_1s_preset_losses"], r["linear_voice_rtf_per_1s_preset_losses_no_flush"]
    kind = "carried" if r["linear_voice_carried"] else "rest-frame"
    print(f"{p:<17} one {kind} linear voice ({r['linear_voice_modes']} modes, strike {r.get('strike', 'preset')}) through "
          f"the Instrument, per 10 s of a 60 s decay: {' '.join(f'{x:.0f}' for x in a)}x real time, median block "
          f"{r['linear_voice_median_block_us']:.1f} us ({BLOCK / FS * 1e6 / r['linear_voice_median_block_us']:.0f}x), p99 "
          f"{r['linear_voice_p99_block_ms'] * 1e3:.0f} us of {BLOCK / FS * 1e6:.0f} (sounding after 60 s {r['linear_voice_sounding_after_60s']}, "
          f"{r['linear_voice_subnormal_values_after_60s']} subnormal values); preset losses, per 1 s: "
          f"{' '.join(f'{x:.0f}' for x in b)}x ({r['linear_voice_subnormal_values_after_5s']} subnormal after 5 s), "
          f"without the flush {' '.join(f'{x:.0f}' for x in c)}x ({r['linear_voice_subnormal_values_after_5s_no_flush']})",
          flush=True)  # fmt: skip


#: ``Instrument(common_latency=...)`` of every render (the default True; ``--own-latency``: False).
COMMON_LATENCY = [True]


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--presets", nargs="*", default=list(BASE))
    ap.add_argument("--no-reference", action="store_true", help="skip the all-nonlinear render (slow)")
    ap.add_argument("--decay-only", action="store_true",
                    help="only the 60 s linear-voice decay (a free beam's: its preset strike, carried if it turns, then struck at its middle)")
    ap.add_argument("--mesh", choices=("preset", "planned"), default="preset", help="Instrument(mesh=...): per-note planned mesh")
    ap.add_argument("--compare-meshes", action="store_true", help="only the melody on one thread, preset mesh then planned")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    ap.add_argument("--kc-shift-cents", type=float, default=None,
                    help="the estimated shift below which a held beam's voice leaves the full scheme for the KC one "
                         "(the preset's [instrument] kc_shift_cents; the same as --set instrument.kc_shift_cents=S)")  # fmt: skip
    ap.add_argument("--own-latency", action="store_true",
                    help="Instrument(common_latency=False): each K's own latency, a louder re-strike struck from rest on its own voice")
    ap.add_argument("-o", "--output", default=str(RESULTS / "voices.json"))
    args = ap.parse_args(argv)
    COMMON_LATENCY[0] = not args.own_latency
    from reissner_audio.presets.loader import parse_override

    overrides = dict(parse_override(s) for s in args.set)
    if args.kc_shift_cents is not None:
        overrides["instrument.kc_shift_cents"] = args.kc_shift_cents
    rows = []
    if args.compare_meshes:
        rows = [compare_meshes(p, overrides) for p in args.presets]
        write_result({"benchmark": "voices-meshes", "rows": rows}, args.output, "bench_voices.py", argv)
        return
    if args.decay_only:
        for p in args.presets:
            for r in decay_rows(p, overrides, BASE[p]):
                print_decay(p, r)
                rows.append(r)
        write_result({"benchmark": "voices-decay", "rows": rows}, args.output, "bench_voices.py", argv)
        return
    for p in args.presets:
        r = bench(p, overrides, not args.no_reference, args.mesh)
        rows.append(r)
        write_result({"benchmark": "voices", "rows": rows}, args.output, "bench_voices.py", argv)  # each row as it comes
        sh = r["voice_time_share"]
        print(f"{p:<17} notes {r['notes'][0]}-{r['notes'][-1]}: RTF {r['rtf_1_thread']:.2f}x (1 thread), "
              f"{r['rtf_all_cores']:.2f}x ({r['cores']} threads; bit-identical {r['bit_identical_1_vs_all_cores']}); "
              f"p99 block {r['p99_block_ms_1_thread']:.2f} / {r['p99_block_ms_all_cores']:.2f} ms of {r['block_budget_ms']:.2f}; "
              f"voice-time nonlinear {sh['nonlinear']:.1%} KC {sh['kc']:.1%} linear {sh['linear']:.1%} free {sh['free']:.1%}; "
              f"pitch: linear model {r['max_cents_linear_model']:.3f} c, measured {r['max_cents_measured']:.3f} c; "
              f"tune+build {r['tune_and_build_s']:.1f} s", flush=True)  # fmt: skip
        if "rtf_1_thread_without_kc" in r:
            ph = " ".join(f"{k} {x:.2f}x" for k, x in r["one_voice_rtf_per_phase"].items())
            print(f"{'':<17} without the KC phase: RTF {r['rtf_1_thread_without_kc']:.2f}x (1 thread), nonlinear "
                  f"{r['nonlinear_share_without_kc']:.1%} of the voice-time; one voice per phase: {ph}", flush=True)  # fmt: skip
        if "rtf_1_thread_k_at_127" in r:
            ks = sorted(set(r["oversample_per_note_on"].values()))
            print(f"{'':<17} K per velocity {min(ks)}-{max(ks)}; every K at velocity 127's "
                  f"({min(r['oversample_at_127'].values())}-{max(r['oversample_at_127'].values())}): RTF "
                  f"{r['rtf_1_thread_k_at_127']:.2f}x (1 thread), nonlinear {r['nonlinear_share_k_at_127']:.1%}", flush=True)  # fmt: skip
        if "elements" in r:
            print(f"{'':<17} planned meshes: elements {min(r['elements'].values())}-{max(r['elements'].values())}, "
                  f"oversampling {min(r['oversample'].values())}-{max(r['oversample'].values())}", flush=True)
        else:
            print_decay(p, r)
        if "diff_db_tail" in r:
            n, t, f = r["worst_partial_at"] or (0, 0.0, 0.0)
            per = " ".join(f"{k} {x:.1f}" for k, x in r["diff_db_per_note"].items())
            print(f"{'':<17} vs all-nonlinear ({r['rtf_all_nonlinear_all_cores']:.2f}x): worst partial per note "
                  f"{r['worst_partial_cents_vs_all_nonlinear']:.3f} c (note {n}, window from {t:.3f} s, {f:.0f} Hz), "
                  f"missing {len(r['missing_partials'])}, extra {len(r['extra_partials'])}, held to the difference's bound "
                  f"{len(r['unresolved_partials'])} (largest reading {max((abs(u[3]) for u in r['unresolved_partials']), default=0):.3f} c) "
                  f"(the melody's spectrum peaks: "
                  f"{r['melody_spectrum_peaks_cents']:.3f} c), difference {r['diff_db_overall']:.1f} dB overall, "
                  f"{r['diff_db_tail']:.1f} dB in the tail; per note (dB of the peak): {per}; notes' sum is the melody "
                  f"{r['notes_sum_is_the_melody']}", flush=True)  # fmt: skip


if __name__ == "__main__":
    main()
