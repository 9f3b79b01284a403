"""A voice built no more than it needs (docs/instrument.md, "Building a voice"): a velocity
class whose scheme and K another class of the note has already is served by that voice
without a synth prepared for it; ``Synth.plan`` is the run ``prepare`` makes; a voice a
pending note-on may strike is never evicted."""
from __future__ import annotations

import numpy as np
import pytest

import reissner_audio as ra
from reissner_audio.engine import instrument as instrument_mod
from reissner_audio.engine import synth as synth_mod
from reissner_audio.errors import ParameterError
from reissner_audio.validate.instrument import play

FS = 48_000
#: note 62 of the strip on 16 elements: K = 3 at velocity 127, 2 at 70 and at 40 (tests/test_velocity_k.py)
STRIP = {"beam.elements": 16, "beam.loss.t60_low_s": 0.4, "beam.loss.t60_high_s": 0.3}


def _count_prepares(monkeypatch) -> list:
    calls = []
    real = synth_mod.Synth.prepare

    def counted(self, *a, **kw):
        calls.append(self)
        return real(self, *a, **kw)

    monkeypatch.setattr(synth_mod.Synth, "prepare", counted)
    return calls


def test_a_class_with_the_step_of_a_built_voice_prepares_no_synth(monkeypatch):
    inst = ra.Instrument.from_preset("pinned-strip", STRIP, voices=2, threads=1)
    inst.prepare(FS, 256)
    calls = _count_prepares(monkeypatch)
    soft = inst.voice(62, 70)  # class 0 first (the floor of a softer class), then 70's
    assert len(calls) == 2 and inst.voice(62, 127).K > soft.K
    assert inst.settings.velocity_class(40) != inst.settings.velocity_class(70)
    assert inst.voice(62, 40) is soft and len(calls) == 2  # the same scheme and K: that voice, nothing prepared


def test_the_synths_plan_is_the_run_it_prepares_and_is_not_planned_again(monkeypatch):
    planned = []
    real = synth_mod.plan_run
    monkeypatch.setattr(synth_mod, "plan_run", lambda *a, **k: planned.append((a, k)) or real(*a, **k))
    for name, over in (("pinned-strip", STRIP), ("glockenspiel-bar", {"beam.elements": 8}), ("steel-string", {"beam.elements": 8})):
        synth = ra.Synth.from_preset(name, over)
        run = synth.plan(FS)
        synth.prepare(FS, 64)
        assert (synth.scheme_name, synth.oversample, synth.dt_s) == (run.scheme_name, run.oversample, run.dt_s), name
        synth.prepare(FS, 128)
        assert len(planned) == 1, name  # one plan for both prepares
        synth.plan(44_100)  # another rate: planned again
        assert len(planned) == 2, name
        planned.clear()


def test_a_voice_a_pending_note_on_strikes_is_not_evicted(monkeypatch):
    """With no spare voice kept, two note-ons queued before a block: building the second's
    voice must not evict the first's (it is struck in the block), so the first note's frames
    before the second are those of the first note alone."""
    monkeypatch.setattr(instrument_mod, "CACHE_VOICES", 0)
    over = {"beam.elements": 8}
    inst = ra.Instrument.from_preset("glockenspiel-bar", over, voices=1, threads=1)
    inst.prepare(FS, 256)
    y = play(inst, 512, [(0, "note_on", (81, 100)), (200, "note_on", (84, 100))], 512)
    alone = ra.Instrument.from_preset("glockenspiel-bar", over, voices=1, threads=1)
    alone.prepare(FS, 256)
    ref = play(alone, 512, [(0, "note_on", (81, 100))], 512)
    assert np.abs(ref[:200]).max() > 0 and np.array_equal(y[:200], ref[:200])
    assert {k[0] for k in inst._voices} == {81, 84}


def test_every_decimated_voice_of_an_instrument_sounds_one_latency():
    """``common_latency=True``: the anti-alias filter of every K zero-padded to one latency (42 frames at 48 kHz,
    above every K's own 38.5–41.1) plus one step (the record is a step after the frame's start,
    docs/theory.md §10.4): the same taps, so frame m of every K carries the beam at (m − 42)/fs
    and two velocity classes of a note (K = 3 and 2 here) sound at the same time."""
    from reissner_audio.audio.decimate import antialias_taps, common_latency_frames, design_antialias_fir

    d = common_latency_frames(FS)
    assert d == 42.0
    assert max((len(design_antialias_fir(k, FS)) - 1) / (2 * k) for k in range(2, 65)) > d - 1  # the least whole number
    for k in (2, 3, 4, 12, 16, 64):
        own = design_antialias_fir(k, FS)
        assert (len(own) - 1) / (2 * k) <= d
        padded = antialias_taps(k, FS, d)
        pad = (len(padded) - len(own)) // 2
        assert len(padded) == 2 * k * d + 1 and np.array_equal(padded[pad : pad + len(own)], own)
        assert not padded[:pad].any() and not padded[pad + len(own) :].any()
    assert np.array_equal(antialias_taps(1, FS, d), [1.0])  # K = 1: no decimator, no delay
    inst = ra.Instrument.from_preset("pinned-strip", STRIP, voices=2, threads=1, common_latency=True)
    inst.prepare(FS, 256)
    ks = {inst.voice(62, v).K for v in (127, 70)}
    assert len(ks) == 2
    for v in (127, 70):
        voice = inst.voice(62, v)
        assert abs(voice.synth.latency_frames - 1.0 / voice.K - d) < 1e-12
        assert voice.shift_steps == voice.K * d  # (the linear voice this many steps behind its output, §10.4)


def test_a_quiet_note_on_its_step_lines_up_with_the_all_nonlinear_note_on_the_loud_step():
    """Velocity 70 on its class's K = 2 against the same note kept nonlinear on velocity 127's
    K = 3, both with ``common_latency``: frame m of each the beam at (m − 42)/fs, the waveforms differ by −47.3 dB
    of the peak (the steps' own partials and the hand-off; −35.1 dB with a latency of 42 frames for both, a third
    of a frame apart, the step of K = 2 against K = 3; −29.1 dB with each K's own, 38.5 against 38.67 frames)."""
    a_inst = ra.Instrument.from_preset("pinned-strip", STRIP, voices=2, threads=1, common_latency=True)
    a_inst.prepare(FS, 256)
    a = play(a_inst, FS * 2 // 5, [(0, "note_on", (62, 70))], 256)
    b_inst = ra.Instrument.from_preset("pinned-strip", {**STRIP, "instrument.velocity_class_db": 0.0}, voices=2, threads=1,
                                       switching=False, common_latency=True)  # fmt: skip
    b_inst.prepare(FS, 256)
    b = play(b_inst, FS * 2 // 5, [(0, "note_on", (62, 70))], 256)
    assert a_inst.voice(62).K < b_inst.voice(62).K
    assert 20 * np.log10(np.abs(a - b).max() / np.abs(b).max()) < -45.0


def test_without_common_latency_each_k_keeps_its_own_and_a_bad_choice_is_refused():
    inst = ra.Instrument.from_preset("pinned-strip", STRIP, voices=2, threads=1, common_latency=False)
    inst.prepare(FS, 256)
    own = {inst.voice(62, v).synth.latency_frames for v in (127, 70)}
    assert own == {38.5, 38.0 + 2.0 / 3.0}  # K = 2 and 3: (L − 1)/2K of their own filters
    with pytest.raises(ParameterError, match="common_latency"):
        ra.Instrument.from_preset("pinned-strip", STRIP, common_latency="yes")
