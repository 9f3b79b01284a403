"""K per velocity: a voice on a step-filtered scheme takes the step its note-on's velocity
class needs (the amplitude pilot, docs/theory.md §15.6), and a louder re-strike hands the
note to a voice of a finer step (docs/instrument.md, "K per velocity")."""
from __future__ import annotations

import numpy as np

import reissner_audio as ra
from _spectra import glide_difference_cents, partial_errors_cents
from reissner_audio.engine.tuning import InstrumentSettings
from reissner_audio.errors import ParameterError
from reissner_audio.validate.instrument import play

FS = 48_000
#: the pinned strip on 16 elements with fast losses: note 62 gets K = 3 at velocity 127 and 2 at 70 and 40
#: (the pilot's K = 1 at 40 is floored at 2: a softer class keeps the decimator)
STRIP = {"beam.elements": 16, "beam.loss.t60_low_s": 0.4, "beam.loss.t60_high_s": 0.3}
NOTE = 62
AT_127 = {"instrument.velocity_class_db": 0.0}  # every note's K planned at velocity 127


def _strip(over=None, **kw):
    inst = ra.Instrument.from_preset("pinned-strip", {**STRIP, **(over or {})}, threads=1, **kw)
    inst.prepare(FS, 256)
    return inst


def test_velocity_classes_follow_the_velocity_curve():
    s = InstrumentSettings(velocity_range_db=30.0, velocity_class_db=3.0)
    assert s.velocity_class(127) == 0 and s.class_gain(0) == 1.0
    for v in (1, 40, 70, 100, 126):
        j = s.velocity_class(v)  # the class's loudest strength is at least the velocity's, within one class
        assert s.class_gain(j + 1) < s.velocity_gain(v) <= s.class_gain(j) * (1 + 1e-12), v
    assert InstrumentSettings(velocity_class_db=0.0).velocity_class(1) == 0
    for bad in ({"velocity_class_db": -1.0}, {"velocity_class_db": 61.0}, {"mesh": "fine"}):
        try:
            InstrumentSettings(**bad)
        except ParameterError as e:
            assert "instrument." + next(iter(bad)) in str(e)
        else:
            raise AssertionError(bad)


def test_a_quiet_note_runs_a_smaller_step_and_both_stay_within_the_tolerance_of_the_all_nonlinear_reference():
    """Velocity 70 (0.34 of 127's impulse) runs K = 2, velocity 127 K = 3. At 127 the voice has the
    K planned without classes; at 70 it stays finite and within
    ``render.tolerance_cents`` of the same note kept nonlinear at velocity 127's K (no classes,
    no hand-off): every partial below 5 kHz of the whole render, and the fundamental's glide
    window by window."""
    inst = _strip(voices=2)
    assert inst.voice(NOTE, 70).K < inst.voice(NOTE, 127).K == _strip(AT_127).voice(NOTE, 70).K
    a_inst = _strip(voices=2)
    a = play(a_inst, FS * 2 // 5, [(0, "note_on", (NOTE, 70))], 256)
    b = play(_strip(AT_127, voices=2, switching=False), FS * 2 // 5, [(0, "note_on", (NOTE, 70))], 256)
    assert a_inst.voice(NOTE).K == inst.voice(NOTE, 70).K
    assert np.isfinite(a).all() and np.abs(a).max() > 0
    tol = a_inst.scene.render.tolerance_cents
    errors = partial_errors_cents(a[:, 0], b[:, 0], FS)
    assert errors and max(abs(e) for e in errors) < tol, errors
    f0 = a_inst.tuned(NOTE).target_hz
    assert glide_difference_cents(a[:, 0], b[:, 0], FS, 0.99 * f0, 3.0 * f0) < tol


def test_a_re_strike_louder_than_its_class_goes_to_a_finer_step_and_the_ringing_voice_rings_on():
    """``common_latency=False``: struck at 40 (K = 2), re-struck at 127 while it rings: a voice at 127's K (3) takes the
    strike from rest and the ringing voice goes on, so the note is exactly the quiet strike
    alone plus a fresh strike at 127 (their linear superposition: no click, no energy lost;
    the two motions do not couple)."""
    at = 2560  # on the hop grid (128 frames): the new voice checks on the frames a fresh one would
    inst = _strip(voices=2, common_latency=False)  # (by default the ringing voice is handed over: test_restrike.py)
    y = play(inst, at + 4800, [(0, "note_on", (NOTE, 40)), (at, "note_on", (NOTE, 127))], 256)
    quiet, loud = inst.voice(NOTE, 40), inst.voice(NOTE, 127)
    assert quiet.K < loud.K and inst.voice(NOTE) is loud and quiet.sounding and loud.sounding
    assert np.isfinite(y).all()
    old = play(_strip(voices=2, common_latency=False), at + 4800, [(0, "note_on", (NOTE, 40))], 256)
    new = play(_strip(voices=2, common_latency=False), 4800, [(0, "note_on", (NOTE, 127))], 256)
    assert np.array_equal(y[:at], old[:at]) and np.array_equal(y[at:], new + old[at:])
    # a softer re-strike stays on the ringing voice (its step is finer than it needs)
    inst = _strip(voices=2)
    play(inst, at + 256, [(0, "note_on", (NOTE, 127)), (at, "note_on", (NOTE, 40))], 256)
    assert inst.voice(NOTE) is inst.voice(NOTE, 127) and not inst.voice(NOTE, 40).sounding
    # the note's release damps both
    inst = _strip(voices=2, common_latency=False)
    play(inst, at + 512, [(0, "note_on", (NOTE, 40)), (at, "note_on", (NOTE, 127)), (at + 256, "note_off", (NOTE,))], 256)
    both = (inst.voice(NOTE, 40), inst.voice(NOTE, 127))
    assert both[0] is not both[1] and all(v.sounding and v.released for v in both)


def test_velocity_classes_keep_the_output_the_same_whatever_the_blocks_and_threads():
    ev = [(0, "note_on", (NOTE, 40)), (700, "note_on", (NOTE + 2, 100)), (1900, "note_on", (NOTE, 127)),
          (2600, "note_off", (NOTE + 2,))]  # fmt: skip
    ref = play(_strip(voices=4), 4096, ev, 256)
    for threads, block in ((1, 97), (2, 256)):
        inst = ra.Instrument.from_preset("pinned-strip", STRIP, voices=4, threads=threads)
        inst.prepare(FS, 256)
        assert np.array_equal(play(inst, 4096, ev, block), ref), (threads, block)
