"""``sample-rates``: 22.05, 44.1, 48, 96, 192 kHz (3 at strictness ≤ 2, 4 at ≤ 4): the fundamental within 1 cent and its
level within 0.5 dB of the 48 kHz render, per channel (physical units, same physical time window
after the excitation, damped variable-projection fit)."""
from __future__ import annotations

import dataclasses
import math

import numpy as np

from ..engine.synth import Synth
from ._context import CENTS_LIMIT, CheckResult, Context, LEVEL_DB_LIMIT, RATES_HZ, _Tally, _excitation_end_s, _frames, _lowest_elastic_hz, _measurement_scene, _render
from ._fit import _analysis_rate, _fit_first, _guesses


def _rates(strictness: int) -> tuple[float, ...]:
    if strictness <= 2:
        return (44_100.0, 48_000.0, 96_000.0)
    if strictness <= 4:
        return (22_050.0, 44_100.0, 48_000.0, 96_000.0)
    return RATES_HZ




def check_sample_rates(ctx: Context) -> CheckResult:
    """The fundamental within 1 cent and its level within 0.5 dB at every rate (cost-capped).

    Each rate runs its own step ``1/(K fs)``, a few per cent from 48 kHz's. Where the
    scene's fundamental itself depends on the step (a strongly nonlinear scene: its
    pitch follows its amplitude, which follows the step's O(Δt²) error), that
    dependence is measured at 48 kHz (K against 2K) and added to the 1-cent limit:
    the check is of the audio path, not of the step. A nearly linear scene measures
    ~0 there, so its limit stays 1 cent.
    """
    from ..engine.renderer import render

    rates = _rates(ctx.strictness)
    scene, note = _measurement_scene(ctx, ctx.budget / len(rates), {"render.normalize": "none", "render.highpass_hz": 0.0})
    f_low = _lowest_elastic_hz(scene)
    t_a = _excitation_end_s(scene) + 2e-3
    cycles = 6 + ctx.strictness
    t_b = t_a + max(cycles / f_low, 0.02)
    tally = _Tally()
    fits: dict[float, list[tuple[float, float]]] = {}
    guesses: list[list[float]] = []
    ref_fs = 48_000.0
    k_ref = dataclasses.replace(scene, render=dataclasses.replace(scene.render, sample_rate_hz=ref_fs)).oversampling()[0]
    halved = (ref_fs, 2 * k_ref)  # 48 kHz at half the step: the step sensitivity
    order = [ref_fs] + [r for r in rates if r != ref_fs] + [halved]
    for key in order:
        fs, k = key if isinstance(key, tuple) else (key, scene.render.oversample)
        sc = dataclasses.replace(scene, render=dataclasses.replace(scene.render, sample_rate_hz=fs, duration_s=t_b + 5e-3, tail="cut",
                                                                   oversample=k))  # fmt: skip
        if ctx.hooks.synth is Synth:
            audio = render(sc).audio
        else:  # the Synth under test, in the same loop as render()
            synth = ctx.new_synth(sc, fs, 1024)
            lead = int(round(synth.latency_frames))
            audio = _render(synth, _frames(sc, t_b + 5e-3) + lead, 1024)[lead:]
        fits[key] = []
        for c in range(audio.shape[1]):
            y, fr = _analysis_rate(audio[:, c], fs, f_low)
            t = np.arange(len(y)) / fr
            win = (t >= t_a) & (t < t_b)
            x = y[win]
            if key == ref_fs:
                guesses.append(_guesses(x, fr, 0.5 * f_low) if np.abs(x).max() > 0 else [])
                g = guesses[c]
            else:
                g = _guesses(x, fr, 0.5 * f_low, near=guesses[c][0]) if guesses[c] and np.abs(x).max() > 0 else []
            if not g:
                fits[key].append((math.nan, math.nan))
                continue
            try:
                fits[key].append(_fit_first(t[win], x, g))
            except Exception as exc:  # a fit that cannot converge
                fits[key].append((math.nan, math.nan))
                tally.case(False, f"{fs / 1000:g} kHz (K = {k}) ch{c}: fit failed ({exc})")

    def cents_db(key, c):
        (f, a), (f0, a0) = fits[key][c], fits[ref_fs][c]
        cents = 1200 * math.log2(f / f0) if f > 0 and f0 > 0 else math.inf
        return cents, (20 * math.log10(a / a0) if a > 0 and a0 > 0 else math.inf)

    # the scene's own step sensitivity (cents), per channel; NaN-free: a failed fit counts as none
    step_c = [abs(cents_db(halved, c)[0]) if guesses[c] else 0.0 for c in range(len(guesses))]
    step_c = [s if math.isfinite(s) else 0.0 for s in step_c]
    worst_c, worst_db = 0.0, 0.0
    for fs in order[1:-1]:
        for c in range(len(fits[fs])):
            if not guesses[c]:
                continue
            cents, db = cents_db(fs, c)
            f, f0 = fits[fs][c][0], fits[ref_fs][c][0]
            worst_c = max(worst_c, abs(cents)) if math.isfinite(cents) else math.inf
            worst_db = max(worst_db, abs(db)) if math.isfinite(db) else math.inf
            tally.case(abs(cents) <= CENTS_LIMIT + step_c[c],
                       f"{fs / 1000:g} kHz ch{c}: {f:.4f} Hz vs {f0:.4f} Hz ({cents:+.3f} cent)")  # fmt: skip
            tally.case(abs(db) <= LEVEL_DB_LIMIT, f"{fs / 1000:g} kHz ch{c}: level {db:+.3f} dB")
    if not any(guesses):
        tally.case(False, "no partial found in the 48 kHz render")
    f_ref = ", ".join(f"{f:.3f}" for f, _ in fits[ref_fs])
    limit_c = CENTS_LIMIT + max(step_c, default=0.0)
    figure = (f"{len(rates)} rates ({', '.join(f'{r / 1000:g}' for r in rates)} kHz), fundamental {f_ref} Hz: "
              f"worst {worst_c:.4f} cent (≤ {CENTS_LIMIT:g} + step sensitivity {max(step_c, default=0.0):.3f} "
              f"= {limit_c:.3f}), {worst_db:.4f} dB (≤ {LEVEL_DB_LIMIT:g})")  # fmt: skip
    scope = (f"{note}; output high-pass off (its transient biases the fit); window {t_a * 1e3:.1f}–{t_b * 1e3:.1f} ms "
             f"({cycles} periods of {f_low:.1f} Hz)")  # fmt: skip
    return tally.result("sample-rates", figure, scope)
