"""A louder re-strike hands the ringing voice to the finer step's voice, which is struck
(engine/restrike.py, docs/instrument.md "K per velocity"; issue 15, item 3): against the
note struck twice on the finer step all along (all nonlinear, no hand-over), the momentum
of the handed-over state, no click, blocks and threads, no allocation."""
from __future__ import annotations

import dataclasses
import tracemalloc

import numpy as np
import pytest

import reissner_audio as ra
from _spectra import partial_errors_cents
from _traced import traced_peak
from reissner_audio.engine.restrike import STENCIL, HandOver, history_weights
from reissner_audio.schemes.filtered import FilteredLieGroupScheme
from reissner_audio.schemes.planar_filtered import PlanarFilteredScheme
from reissner_audio.schemes.substeps import HandOverScratch, change_step
from reissner_audio.validate.instrument import play
from _schemes import strike
from test_planar_substeps import _rod

FS = 48_000
#: note 62 of the strip on 16 elements: K = 2 at velocity 1 (the floor), 3 at 127 (tests/test_velocity_k.py)
STRIP = {"beam.elements": 16, "beam.loss.t60_low_s": 0.4, "beam.loss.t60_high_s": 0.3}
NOTE = 62
OTHER = 69  # a second note (its own voice)
AT_127 = {"instrument.velocity_class_db": 0.0}  # every note's K planned at velocity 127: one voice


def _strip(over=None, **kw):
    inst = ra.Instrument.from_preset("pinned-strip", {**STRIP, **(over or {})}, threads=kw.pop("threads", 1),
                                     common_latency=True, **kw)  # fmt: skip
    inst.prepare(FS, 256)
    return inst


def _db(x, peak) -> float:
    return 20 * np.log10(np.abs(x).max() / peak)


@pytest.mark.parametrize("switching, at, source", [(False, 4864, "nonlinear"), (True, 4864, "kc"), (True, 6400, "linear")])
def test_a_louder_re_strike_is_the_note_struck_twice_on_the_finer_step(switching, at, source):
    """Struck at velocity 1 (K = 2), re-struck at 127 (K = 3) while it rings — nonlinear, gliding
    on its KC model, or linear: the ringing voice is handed over and freed, one voice sounds,
    and the note is the one struck twice on K = 3 throughout, all nonlinear (no hand-over):
    −60 dB of the peak after the strike at most, every partial below 5 kHz within the tolerance
    (of a KC source).
    The ring alone is −44 dB of that peak; summing it with a fresh strike instead (the voices
    uncoupled, as before) is −12 dB off: the strip's glide couples the two motions."""
    n = at + 4800
    inst = _strip(voices=2, switching=switching)
    y = play(inst, at, [(0, "note_on", (NOTE, 1))], 256)
    ringing, finer = inst.voice(NOTE, 1), inst.voice(NOTE, 127)
    assert ringing.K == 2 and finer.K == 3 and ringing.mode == source
    y = np.vstack([y, play(inst, n - at, [(0, "note_on", (NOTE, 127))], 256)])
    assert not ringing.sounding and finer.sounding and inst.voice(NOTE) is finer
    ref_inst = _strip(AT_127, voices=2, switching=False)
    ref = play(ref_inst, n, [(0, "note_on", (NOTE, 1)), (at, "note_on", (NOTE, 127))], 256)
    assert ref_inst.voice(NOTE).K == 3 and not ref_inst._hand_overs  # (one voice: no hand-over)
    peak = np.abs(ref[at:]).max()
    assert _db(y[at:] - ref[at:], peak) <= -60.0, _db(y[at:] - ref[at:], peak)
    if source == "kc":  # (the partials' refinement costs 16 s a render: once; the difference bounds them all)
        tol = inst.scene.render.tolerance_cents
        errors = partial_errors_cents(y[at:, 0], ref[at:, 0], FS)
        assert errors and max(abs(e) for e in errors) < tol, errors


def test_without_the_hand_over_the_two_motions_are_not_the_note():
    """What the test above rules out: the ringing voice left to ring on while a voice at rest
    takes the strike (the behaviour with ``common_latency=False``) is −12 dB off the note."""
    at, n = 4864, 9664
    ring = play(_strip(AT_127, voices=2, switching=False), n, [(0, "note_on", (NOTE, 1))], 256)
    fresh = play(_strip(AT_127, voices=2, switching=False), n - at, [(0, "note_on", (NOTE, 127))], 256)
    ref = play(_strip(AT_127, voices=2, switching=False), n, [(0, "note_on", (NOTE, 1)), (at, "note_on", (NOTE, 127))], 256)
    peak = np.abs(ref[at:]).max()
    assert _db(ring[at:], peak) < -40.0 and _db(ring[at:] + fresh - ref[at:], peak) > -20.0
    old = ra.Instrument.from_preset("pinned-strip", STRIP, voices=2, threads=1, common_latency=False)  # each K its own latency
    old.prepare(FS, 256)
    y = play(old, n, [(0, "note_on", (NOTE, 1)), (at, "note_on", (NOTE, 127))], 256)
    assert old.voice(NOTE, 1).sounding and old.voice(NOTE, 127).sounding and np.isfinite(y).all()


def test_the_hand_over_makes_no_click():
    """The ringing voice (K = 2) handed to K = 3 with no strike: its output goes on within
    −50 dB of the K = 2 voice's own (the steps differ by the leapfrogs' dispersion), and the
    step the hand-over makes in it is far below the signal's own sample-to-sample change."""
    at, n = 2560, 2560 + 2048
    inst = _strip(voices=2, switching=False)
    inst.preload([NOTE], [1, 127])
    y = play(inst, at, [(0, "note_on", (NOTE, 1))], 256)
    src, dst = inst.voice(NOTE, 1), inst.voice(NOTE, 127)
    h = HandOver(src, dst)
    h.apply()
    inst._current[NOTE] = (NOTE, 0)
    inst._members()
    y = np.vstack([y, play(inst, n - at, [], 256)])
    own = play(_strip(voices=2, switching=False), n, [(0, "note_on", (NOTE, 1))], 256)
    assert not src.sounding and dst.mode == "nonlinear"
    peak = np.abs(own).max()
    assert _db(y - own, peak) < -50.0, _db(y - own, peak)
    jump = np.abs(np.diff(y[at - 8 : at + 100, 0] - own[at - 8 : at + 100, 0])).max()
    change = np.abs(np.diff(own[at - 400 : at, 0])).max()
    assert jump < 0.01 * change, (jump, change)


def test_the_history_weights_interpolate_exactly_to_their_degree():
    """The decimator's history at K_b from K_a's: a polynomial of degree < STENCIL is
    reproduced to round-off, and a frame at a time the source holds is copied."""
    for ka, kb in ((2, 3), (2, 16), (4, 3)):
        na, nb = 2 * ka * 42 + 2, 2 * kb * 42 + 2
        starts, w = history_weights(ka, na, kb, nb)
        ta = -(na - 1 - np.arange(na)) / ka  # frames before the switch
        tb = -(nb - 1 - np.arange(nb)) / kb
        x = 1e-3 * ta**3 - 0.1 * ta**2 + ta + 2.0
        got = np.array([w[k] @ x[starts[k] : starts[k] + STENCIL] for k in range(nb)])
        want = 1e-3 * tb**3 - 0.1 * tb**2 + tb + 2.0
        inside = tb >= ta[0]
        assert np.abs(got - want)[inside].max() < 1e-9 * np.abs(want).max()
        assert got[-1] == x[-1]


def test_a_step_change_between_equal_beams_keeps_the_impulse_and_allocates_nothing():
    """Two equal beams (not one object, as two voices of one note have): the hand-over with
    its scratch is the one between schemes of one beam, bit for bit, keeps the linear momentum
    of the strike's impulse to 1e-9 (planar and 3D), and the planar one allocates nothing of
    the beam's size (4 KiB: the bound of tests/test_noalloc.py)."""
    beam = _rod()
    twin = dataclasses.replace(beam)
    assert twin is not beam and twin == beam
    a = PlanarFilteredScheme(beam, 1.0 / (2 * FS))
    impulse = strike(beam, a, int(2e-3 * 2 * FS), direction=(0.0, 1.0, 0.0))
    same, other = PlanarFilteredScheme(beam, 1.0 / (3 * FS)), PlanarFilteredScheme(twin, 1.0 / (3 * FS))
    change_step(a, same)
    sc = HandOverScratch(twin)
    change_step(a, other, sc)
    assert np.array_equal(same.xip, other.xip) and np.array_equal(same.qp, other.qp)
    assert np.array_equal(same.strain_prev, other.strain_prev)
    norm = np.linalg.norm(impulse)
    assert np.abs(other.diagnostics().linear_momentum - impulse).max() <= 1e-9 * norm
    tracemalloc.start()
    try:
        peak = traced_peak(lambda: change_step(a, other, sc))
    finally:
        tracemalloc.stop()
    assert peak < 4096, peak
    # in 3D, struck obliquely (it twists): the same, and the linear momentum kept to 1e-9
    a3 = FilteredLieGroupScheme(beam, 1.0 / (2 * FS))
    impulse = strike(beam, a3, int(2e-3 * 2 * FS))
    same, other = FilteredLieGroupScheme(beam, 1.0 / (3 * FS)), FilteredLieGroupScheme(twin, 1.0 / (3 * FS))
    change_step(a3, same)
    change_step(a3, other, HandOverScratch(twin))
    assert np.array_equal(same.xi, other.xi) and np.array_equal(same.strain_prev, other.strain_prev)
    norm = np.linalg.norm(impulse)
    assert np.abs(other.diagnostics().linear_momentum - impulse).max() <= 1e-9 * norm


def test_a_re_strike_handed_over_is_the_same_for_any_blocks_and_threads():
    """The same bits for other blocks and threads, a second note held through the re-strike
    (two nonlinear voices at once: the workers share them, counted); a voice per note, so the
    re-strike steals nothing (the ringing one is not faded out), and the release damps it."""
    ev = [(0, "note_on", (NOTE, 1)), (1850, "note_on", (OTHER, 127)), (1900, "note_on", (NOTE, 127)),
          (3000, "note_off", (NOTE,))]  # fmt: skip
    inst = _strip(voices=2)
    ref = play(inst, 4096, ev, 256)
    finer = inst.voice(NOTE, 127)
    assert not inst.voice(NOTE, 1).sounding and finer.sounding and finer.released and not inst._stolen
    assert inst.voice(OTHER).sounding and not inst.voice(OTHER).released
    for threads, block in ((1, 97), (2, 64)):
        inst = _strip(voices=2, threads=threads)
        shared = []  # the voices of each segment the workers share
        if threads > 1:
            start = inst._pool.start
            inst._pool.start = lambda voices, m, f0: (shared.append(len(voices)), start(voices, m, f0))
        assert np.array_equal(play(inst, 4096, ev, block), ref), (threads, block)
        assert (threads == 1) == (not shared) and min(shared, default=2) >= 2, shared


def test_the_history_weights_are_made_once_and_read_only():
    """Made once per pair of steps (every note-on asks): the same arrays again, read-only."""
    first = history_weights(2, 170, 3, 254)
    again = history_weights(2, 170, 3, 254)
    assert again[0] is first[0] and again[1] is first[1]
    for a in first:
        with pytest.raises(ValueError):
            a[0] = 0


def test_a_free_finer_voice_left_in_3d_by_an_earlier_life_takes_the_hand_over():
    """The finer voice free, its run left in 3D by an earlier life (an out-of-plane live strike
    moves a planar run there, ``Synth._build_loads``; a free voice keeps its synth as it is):
    it goes back to its plane at the note-on and takes the hand-over, the same bits as a voice
    that never left it."""
    ev = [(0, "note_on", (NOTE, 1)), (1900, "note_on", (NOTE, 127))]
    fresh = _strip(voices=2)
    fresh.preload([NOTE], [1, 127])
    ref = play(fresh, 3000, ev, 256)
    assert not fresh.voice(NOTE, 1).sounding  # (handed over)
    inst = _strip(voices=2)
    inst.preload([NOTE], [1, 127])
    finer = inst.voice(NOTE, 127)
    planar = finer.synth.scheme_name
    finer.synth._leave_plane()
    assert finer.synth.scheme_name != planar and not finer.sounding
    y = play(inst, 3000, ev, 256)
    assert not inst.voice(NOTE, 1).sounding and finer.synth.scheme_name == planar
    assert np.array_equal(y, ref)
