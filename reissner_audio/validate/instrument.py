"""``instrument``: the preset played as an :class:`~reissner_audio.Instrument` (cost-capped
mesh, two notes near its own pitch, sample-accurate events: a strike, a second note, a
release): bit-identical output for blocks of 256, 1 and random sizes with empty blocks,
on 1 and on 2 worker threads, and after ``reset()``; and a stolen voice (one voice, a
second note, where the first is at its largest: the worst phase for a cut) fades without a
click: the step the steal adds (the one-voice render minus the two-voice render, i.e. the
stolen voice times the fade) is below ``STEAL_STEP_LIMIT`` times the stolen voice's own
largest sample-to-sample step."""
from __future__ import annotations

import math

import numpy as np

from ..engine.instrument import Instrument
from ..engine.tuning import pitch_partial_hz
from ..errors import ParameterError
from ..presets.loader import load_instrument
from ._context import CheckResult, Context, _Tally, _first_diff, _same

#: Budget (node-steps per audio second) of the instrument's scene, per strictness.
BUDGET_PER_STRICTNESS = 6e6
BLOCK = 256
#: The largest step a steal may add, in units of the stolen voice's own largest step.
STEAL_STEP_LIMIT = 1.0


def _notes(inst: Instrument) -> tuple[int, int]:
    """The note nearest the scene's own pitch partial and one a minor third away."""
    hz = pitch_partial_hz(inst.scene, inst.settings.pitch_partial)
    n0 = int(np.clip(round(69 + 12 * math.log2(hz / inst.settings.a4_hz)), 3, 124))
    for n1 in (n0 + 3, n0 - 3):
        try:
            inst.tuned(n1)
            return n0, n1
        except ParameterError:
            continue
    return n0, n0


def play(inst: Instrument, frames: int, events=(), block=BLOCK) -> np.ndarray:
    """Render ``frames`` with events ``(frame, method, args)`` placed sample-accurately,
    in blocks of ``block`` frames (an int, or an iterator of sizes, 0 allowed)."""
    out = np.zeros((frames, inst.n_channels))
    pending = sorted(events, key=lambda e: e[0])
    done = 0
    while done < frames:
        m = min(block, frames - done) if np.isscalar(block) else min(next(block), frames - done)
        while pending and pending[0][0] < done + m:
            f, name, args = pending.pop(0)
            getattr(inst, name)(*args, offset_frames=f - done)
        inst.process(m, out=out[done : done + m])
        done += m
    return out


def _play(inst: Instrument, frames: int, events, block=BLOCK) -> np.ndarray:
    inst.reset()
    return play(inst, frames, events, block)


def check_instrument(ctx: Context) -> CheckResult:
    """Blocks, threads, reset and stealing of the preset played as an instrument."""
    scene, scope = ctx.reduced(BUDGET_PER_STRICTNESS * ctx.strictness)
    tally = _Tally()
    over = {**ctx.overrides, "beam.elements": scene.beam.elements}
    base, settings = load_instrument(ctx.path, over)
    fs = base.render.sample_rate_hz
    try:
        probe = Instrument(base, settings, voices=2, threads=1)
        probe.prepare(fs, BLOCK)
        n0, n1 = _notes(probe)
        probe.preload((n0, n1))
    except ParameterError as exc:  # e.g. a scheme a voice cannot hand off: not an instrument
        tally.case(True)
        return tally.result("instrument", f"not playable as an instrument ({exc.field}): nothing to check", scope, str(exc), skipped=1)
    frames = int(round(0.05 * ctx.strictness * fs)) + 2048
    events = [(0, "note_on", (n0, 110)), (frames // 3, "note_on", (n1, 90)), (frames // 2, "note_off", (n0,))]
    ref = _play(probe, frames, events, BLOCK)
    share = probe.voice_time_s()
    tally.case(bool(np.all(np.isfinite(ref))) and np.abs(ref).max() > 0, "the reference render is silent or not finite")
    # block partitions, then reset (the same instance plays each again from reset())
    rng = ctx.rng("instrument")
    partitions = {"1": 1, "random": iter(list(rng.choice([0, 0, 1, 7, 64, 255, 256], 4 * frames)))}
    for label, sizes in partitions.items():
        y = _play(probe, frames, events, sizes)
        tally.case(_same(y, ref), f"blocks {label}: {_first_diff(y, ref)}")
    again = _play(probe, frames, events, BLOCK)
    tally.case(_same(again, ref), f"reset() then the same events: {_first_diff(again, ref)}")
    # two worker threads
    two = Instrument(base, settings, voices=2, threads=2)
    two.prepare(fs, BLOCK)
    y = _play(two, frames, events, BLOCK)
    tally.case(_same(y, ref), f"2 threads: {_first_diff(y, ref)}")
    two.close()
    # stealing: one voice, the second note steals the first
    one = Instrument(base, settings, voices=1, threads=1)
    one.prepare(fs, BLOCK)
    alone = _play(probe, frames, [(0, "note_on", (n0, 110))], BLOCK)
    # the steal where the voice is largest within a period before mid-render: the worst phase for a cut
    period = int(math.ceil(fs / probe.tuned(n0).target_hz))
    half = frames // 2
    steal = half - period + int(np.argmax(np.abs(alone[half - period : half]).max(axis=1)))
    ev = [(0, "note_on", (n0, 110)), (steal, "note_on", (n1, 110))]
    stolen = _play(one, frames, ev, BLOCK)
    both = _play(probe, frames, ev, BLOCK)
    ramp = max(1, round(settings.steal_ramp_s * fs))
    win = slice(steal - 1, min(frames, steal + ramp + 2))
    added = np.abs(np.diff(stolen - both, axis=0))[win].max()
    own = np.abs(np.diff(alone, axis=0))[steal - 4 * ramp - 1 : steal + ramp + 1].max()
    ok = added <= STEAL_STEP_LIMIT * own and not one.voice(n0).sounding
    tally.case(ok, f"steal: the fade adds a step of {added:.3g} against the voice's own {own:.3g}"
                   f"{'' if not one.voice(n0).sounding else ' (the stolen voice still sounds)'}")  # fmt: skip
    probe.close()
    figure = (f"notes {n0}, {n1} over {frames} frames: {tally.cases} comparisons (blocks 256/1/random, reset, "
              f"2 threads, a steal adding {added / own if own else math.inf:.2f}× the voice's own step): "
              f"{tally.failures} differ")  # fmt: skip
    extra = f"voice-time nonlinear {share['nonlinear']:.3f} s, linear {share['linear']:.3f} s"
    return tally.result("instrument", figure, scope, extra)
