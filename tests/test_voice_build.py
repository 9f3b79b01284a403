"""A voice built no more than it needs (docs/instrument.md, "Building a voice"): a velocity
class whose scheme and K another class of the note has already is served by that voice
without a synth prepared for it; ``Synth.plan`` is the run ``prepare`` makes; a voice a
pending note-on may strike is never evicted."""
from __future__ import annotations

import numpy as np

import reissner_audio as ra
from reissner_audio.engine import instrument as instrument_mod
from reissner_audio.engine import synth as synth_mod
from reissner_audio.validate.instrument import play

FS = 48_000
#: note 62 of the strip on 16 elements: K = 4 at velocity 127, 2 at 70 and at 40 (tests/test_velocity_k.py)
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
    monkeypatch.setattr(synth_mod, "plan_run", lambda *a: planned.append(a) or real(*a))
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
