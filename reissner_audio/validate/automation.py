"""``automation``: The Synth has no parameter-automation API: drive level and position are automated by live
``strike()`` events every 32 frames; losses and pickup positions by moving the state
(``get_state``/``set_state``) into a Synth prepared with the new value every 32 frames (K pinned;
the pickups move by 0.25 % of L per step). The strikes are soft (2 ms), so that the signal's own
sample-to-sample steps are small. Click criterion: per channel, ``max|y[n+1] − y[n]|`` of the
automated render ≤ ``CLICK_FACTOR`` (2) × the same figure of the un-automated reference (the same
strikes, all at the top level, the preset's losses and pickups); and its RMS level within −6 … +6 dB
of the reference (−20 … +6 dB when the drive level is automated), so that a state move that silences
a filter is caught too."""
from __future__ import annotations

import math

import numpy as np

from ..errors import ParameterError
from ..engine.synth import Synth
from ._context import CLICK_FACTOR, CheckResult, Context, PICKUP_STEP, STRIKE_S, _Tally, _frames, _strike_spec


def _triangle(k: int, levels: int, period: int) -> int:
    """Index 0 … levels−1 of a triangle sweep with the given period (segments)."""
    if levels == 1:
        return 0
    ph = (k % period) / period
    x = 2 * ph if ph < 0.5 else 2 - 2 * ph
    return int(round(x * (levels - 1)))


def check_automation(ctx: Context) -> CheckResult:
    """Drive level/position by live strikes, losses and pickups by state moves every
    32 frames; no NaN and no click above CLICK_FACTOR × the reference (cost-capped)."""
    seg = 32
    base, note = ctx.reduced(ctx.budget / 6, {"render.normalize": "none", "excitation": []})
    k_base = base.oversampling()[0]
    fs = base.render.sample_rate_hz
    n_seg = max(8, _frames(base, ctx.excerpt_s) // seg)
    L = base.beam.length_m
    rng = ctx.rng("automation")
    levels = np.exp(rng.uniform(math.log(0.2), 0.0, n_seg))
    positions = rng.uniform(0.05 * L, 0.95 * L, n_seg)
    theta = rng.uniform(0, 2 * math.pi, n_seg)
    directions = [(0.0, math.cos(a), math.sin(a)) for a in theta]
    top = _strike_spec(base)[2]
    # the variants a Synth is prepared for: losses × pickup offsets
    losses = base.beam.losses
    if losses is not None:
        loss_sets = [None, 0.6, 1.6]  # None = the preset's; else both T60 scaled
    else:
        loss_sets = [None, "add"]
    n_pos = 3 + 2 * ctx.strictness  # odd: offset 0 is in the middle
    offsets = PICKUP_STEP * L * (np.arange(n_pos) - n_pos // 2)
    mid = n_pos // 2
    pk0 = [p.position_m for p in base.pickups]
    synths: dict[tuple[int, int], Synth] = {}
    refused: list[str] = []

    def variant(li: int, pi: int) -> Synth | None:
        key = (li, pi)
        if key in synths:
            return synths[key]
        ov: dict = {"render.normalize": "none", "excitation": [], "render.oversample": k_base, "beam.elements": base.beam.elements}
        ls = loss_sets[li]
        if ls == "add":
            ov["beam.loss"] = {"t60_low_s": 4.0, "t60_high_s": 1.0}
        elif ls is not None:
            ov["beam.loss.t60_low_s"] = losses.t60_low_s * ls
            ov["beam.loss.t60_high_s"] = losses.t60_high_s * ls
        for i, x in enumerate(pk0):
            ov[f"pickup[{i}].position_m"] = float(np.clip(x + offsets[pi], 0.0, L))
        try:
            synths[key] = ctx.new_synth(ctx.derive(ov), fs, seg)
        except ParameterError as exc:
            refused.append(f"{ls}: {exc}")
            synths[key] = None
        return synths[key]

    def run(loss_auto: bool, pick_auto: bool, level_auto: bool) -> np.ndarray:
        cur = variant(0, mid)
        cur.reset()
        out = np.zeros((n_seg * seg, cur.n_channels))
        for k in range(n_seg):
            li = (k % len(loss_sets)) if loss_auto else 0
            pi = _triangle(k, n_pos, 2 * (n_pos - 1)) if pick_auto else mid
            nxt = variant(li, pi) or cur
            if nxt is not cur:
                nxt.set_state(cur.get_state())
                cur = nxt
            lv = levels[k] if level_auto else 1.0
            cur.strike(float(positions[k]), float(top * lv), directions[k], duration_s=STRIKE_S, offset_frames=0)
            cur.process(seg, out=out[k * seg : (k + 1) * seg])
        return out

    tally = _Tally()
    ref = run(False, False, False)
    step_ref = np.abs(np.diff(ref, axis=0)).max(axis=0)
    runs = {
        "drive level+position": (False, False, True),
        "losses": (True, False, False),
        "pickup positions": (False, True, False),
        "all at once": (True, True, True),
    }
    ratios, levels_db = {}, {}
    rms_ref = np.sqrt(np.mean(ref**2, axis=0))
    for label, flags in runs.items():
        try:
            y = run(*flags)
        except Exception as exc:
            tally.case(False, f"{label}: {type(exc).__name__}: {exc}")
            continue
        finite = bool(np.all(np.isfinite(y)))
        tally.case(finite, f"{label}: non-finite output")
        steps = np.abs(np.diff(y, axis=0)).max(axis=0)
        r = steps / np.where(step_ref > 0, step_ref, np.inf)
        ratios[label] = float(np.max(r))
        for c in range(y.shape[1]):
            tally.case(bool(r[c] <= CLICK_FACTOR),
                       f"{label} ch{c}: max|Δy| {steps[c]:.3g} = {r[c]:.2f} × the reference {step_ref[c]:.3g}")  # fmt: skip
        # nor may it lose the signal (a state move that drops a filter's history is
        # quiet, not loud): the level within 6 dB of the reference, or −20 dB … +6 dB
        # when the drive level itself is automated (0.2 … 1 × the reference's)
        lvl = 20 * np.log10(np.sqrt(np.mean(y**2, axis=0)) / np.where(rms_ref > 0, rms_ref, np.inf))
        lo = -20.0 if flags[2] else -6.0
        levels_db[label] = float(np.min(lvl))
        for c in range(y.shape[1]):
            tally.case(bool(lo <= lvl[c] <= 6.0), f"{label} ch{c}: level {lvl[c]:+.1f} dB of the reference (allowed {lo:g} … +6)")
    tally.case(bool(np.all(step_ref > 0)), "the reference render is silent")
    n_prep = sum(1 for s in synths.values() if s is not None)
    events = n_seg * (2 + 2 + 1)
    figure = (f"{n_seg} segments of {seg} frames, {events} automation events, {n_prep} prepared variants: worst "
              + ", ".join(f"{k} {v:.2f}×" for k, v in ratios.items()) + f" of the reference max|Δy| (≤ {CLICK_FACTOR:g}×); "
              + "levels " + ", ".join(f"{v:+.1f}" for v in levels_db.values()) + " dB")  # fmt: skip
    api = (f"no automation API: drive = live strike() of {STRIKE_S * 1e3:g} ms every 32 frames (level 0.2–1 × "
           f"{top:.3g} N·s, random position/direction); losses (T60 × {[s for s in loss_sets]}) and pickup "
           f"positions (steps of {100 * PICKUP_STEP:g} % L, {n_pos} positions) = get_state() → set_state() into a Synth prepared for the new "
           f"value, K pinned at {k_base}")  # fmt: skip
    extra = api + (f"; refused variants: {refused}" if refused else "")
    return tally.result("automation", figure, note, extra)
