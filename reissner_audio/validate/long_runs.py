"""``long-runs``: 100 live strikes in a row: the fundamental after the last within 1 cent of the one after the first;
a 60 s lossless render keeps the energy within the bound of the package's own energy test (band ≤ 2
% of the mean, drift ≤ 10 % of the band), with the nonlinear scheme on a coarse beam when
affordable, else the linear model."""
from __future__ import annotations

import math
import time

import numpy as np

from ._context import CENTS_LIMIT, CheckResult, Context, ENERGY_BAND_LIMIT, ENERGY_DRIFT_FLOOR, _Tally, _cost, _lowest_elastic_hz, _render, _strike_spec
from ._fit import _analysis_rate, _fit_first, _guesses


def check_long_runs(ctx: Context) -> CheckResult:
    """100 live strikes without pitch drift; 60 s lossless within the energy bound (cost-capped)."""
    tally = _Tally()
    notes = []
    # ---- 100 strikes in a row
    n_strikes = 100
    quiet = {"excitation": [], "render.normalize": "none", "render.highpass_hz": 0.0}
    probe = ctx.derive(quiet)
    f_low = _lowest_elastic_hz(probe)
    cycles = 20 + ctx.strictness  # a string's harmonics leak into 6-cycle fits (1.8–6 cents)
    fs = probe.render.sample_rate_hz
    window = int(round((cycles / f_low + 2e-3) * fs))
    tail = int(round(0.01 * fs))  # rendered past the window: resample_poly's edge
    half = max(1, int(round(fs / (2 * f_low))))
    audio_s = (2 * window + (n_strikes - 2) * half + 0.02 * fs) / fs
    work = 1e7 * ctx.strictness
    scene, note = ctx.reduced(work / audio_s, quiet)
    model = "nonlinear"
    if _cost(scene) * audio_s > 2 * work and scene.render.model == "nonlinear":
        scene, note = ctx.reduced(work / audio_s, {**quiet, "render.model": "linear"})
        model = "linear (nonlinear over budget)"
    pos, d, imp = _strike_spec(scene)
    imp *= 0.05  # tiny: 100 coherent strikes stay in the linear regime
    synth = ctx.new_synth(scene, max_block=1024)
    lead = int(round(synth.latency_frames))

    def strike(i: int) -> None:
        sgn = 1.0 if i % 2 == 0 else -1.0
        synth.strike(pos, imp, tuple(sgn * c for c in d), duration_s=5e-4)

    strike(0)
    w1 = _render(synth, window + tail + lead, 1024)[lead:]
    for i in range(1, n_strikes - 1):
        strike(i)
        _render(synth, half, 1024)
    strike(n_strikes - 1)
    w2 = _render(synth, window + tail + lead, 1024)[lead:]
    drifts = []
    f_first = []
    for c in range(w1.shape[1]):
        y1, fr = _analysis_rate(w1[:, c], fs, f_low)
        y2, _ = _analysis_rate(w2[:, c], fs, f_low)
        t = np.arange(len(y1)) / fr
        win = (t >= 2e-3) & (t < window / fs)  # the strike (0.5 ms) is over
        # every partial kept by the analysis rate is fitted (a string has ~9): an
        # unfitted one leaks into the fundamental's fit differently in each window
        g = _guesses(y1[win], fr, 0.5 * f_low, n=10) if np.abs(y1).max() > 0 else []
        if not g:
            continue
        try:
            fa, _ = _fit_first(t[win], y1[win], g)
            fb, _ = _fit_first(t[win], y2[win], _guesses(y2[win], fr, 0.5 * f_low, n=10, near=g[0]))
        except Exception as exc:
            tally.case(False, f"ch{c}: fit failed ({exc})")
            continue
        cents = 1200 * math.log2(fb / fa)
        drifts.append(abs(cents))
        f_first.append(fa)
        tally.case(abs(cents) < CENTS_LIMIT, f"ch{c}: {fa:.4f} Hz after strike 1, {fb:.4f} Hz after strike {n_strikes} ({cents:+.3f} cent)")
    skipped = 0
    unheard = ""
    if not drifts and not np.any(w1):  # silence, not a bad fit: nothing to judge
        skipped = 1
        unheard = (f"not judged: the live strikes (at {pos:g} m along ({', '.join(f'{c:g}' for c in d)})) reach no pickup "
                   f"(every sample after the first strike is 0): the pickups are across the strike's direction or at its nodes")  # fmt: skip
        notes.append(unheard)
    elif not drifts:
        tally.case(False, "no partial found after the first strike")
    notes.append(f"strikes: {note}, {model}, {audio_s:.2f} s")
    # ---- 60 s lossless: a live strike through the Synth, then its scheme for 60 s
    # (the pickups and the decimator do not feed back into the energy, so they are not run)
    duration = 60.0
    work60 = 3e7 * ctx.strictness
    over = {"excitation": [], "render.normalize": "none", "render.highpass_hz": 0.0}
    sc60, note60 = ctx.reduced(work60 / duration, over, lossless=True)
    model60 = "nonlinear"
    if _cost(sc60) * duration > 1.5 * work60 and sc60.render.model == "nonlinear":
        n_lin = min(ctx.scene.beam.elements, 4 * ctx.strictness)
        sc60, note60 = ctx.reduced(1e12, {**over, "render.model": "linear", "beam.elements": n_lin}, lossless=True)
        note60 = f"elements {ctx.scene.beam.elements}→{n_lin}" if n_lin < ctx.scene.beam.elements else note60
        model60 = "linear model (the nonlinear scheme is over budget)"
    s60 = ctx.new_synth(sc60, max_block=4800)
    p60, d60, i60 = _strike_spec(sc60)
    s60.strike(p60, 5 * i60, d60, duration_s=1e-3)
    s60.process(int(0.01 * fs))  # the strike is over
    scheme = s60._scheme
    scheme.set_recording([])  # nothing listens any more
    steps = int(round(0.01 * fs)) * s60.oversample
    sig = np.zeros((max(1, scheme.loads.n_channels), steps))
    rec = np.zeros((steps, len(scheme.record_nodes), 13))
    n_blocks = int(round(duration / 0.01))
    energy = np.zeros(n_blocks)
    t0 = time.perf_counter()
    for b in range(n_blocks):
        scheme.advance(steps, sig, rec)
        energy[b] = scheme.diagnostics().energy_j
    wall60 = time.perf_counter() - t0
    mean = float(energy.mean())
    band = float(energy.max() - energy.min()) / mean if mean > 0 else math.inf
    k10 = max(1, n_blocks // 10)
    drift = abs(float(energy[-k10:].mean() - energy[:k10].mean())) / mean if mean > 0 else math.inf
    tally.case(bool(np.all(np.isfinite(energy))) and mean > 0, "energy not finite or zero")
    tally.case(band <= ENERGY_BAND_LIMIT, f"60 s lossless: energy band {band:.3g} of the mean (≤ {ENERGY_BAND_LIMIT:g})")
    tally.case(drift <= max(0.1 * band, ENERGY_DRIFT_FLOOR),
               f"60 s lossless: drift {drift:.3g} of the mean (≤ 10 % of the band {band:.3g} or {ENERGY_DRIFT_FLOOR:g})")
    notes.append(f"60 s lossless: {note60}, {model60}, K={s60.oversample}, {n_blocks * steps} steps in {wall60:.1f} s")
    strikes = (f"{n_strikes} strikes: not judged (no pickup hears them)" if skipped else
               f"{n_strikes} strikes: fundamental {', '.join(f'{f:.3f}' for f in f_first)} Hz drifts "
               + (f"{max(drifts):.4f} cent (< {CENTS_LIMIT:g})" if drifts else "(no fit)"))  # fmt: skip
    figure = f"{strikes}; 60 s lossless ({n_blocks} energy samples): band {band:.2e}, drift {drift:.2e} of the mean"
    return tally.result("long-runs", figure, "; ".join(notes), skipped=skipped)
