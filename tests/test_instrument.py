"""The Instrument: tuning, the nonlinear → linear hand-off, block/thread invariance,
stealing, damper, sustain, bad input (docs/instrument.md, docs/theory.md §10)."""
from __future__ import annotations

import math

import numpy as np
import pytest

import reissner_audio as ra
from _spectra import assert_inaudible, peak_hz
from reissner_audio.engine import voice as voice_mod
from reissner_audio.engine.tuning import heard_partials, note_hz, pitch_partial_hz
from reissner_audio.model.linear import linear_model
from reissner_audio.validate.instrument import play

FS = 48_000
SMALL = {"beam.elements": 8}
#: struck at the centre: the free bar flies without turning (the preset's off-centre strike sets it spinning: the
#: linear voice then carries the rigid motion, docs/theory.md §10.5)
CENTRE = {"excitation[0].position_m": 0.1}


def _instrument(overrides=None, **kw):
    inst = ra.Instrument.from_preset("glockenspiel-bar", {**SMALL, **(overrides or {})}, **kw)
    inst.prepare(FS, 256)
    return inst


def _play(inst, frames, events=(), block=256):
    """Render ``frames`` with events ``(frame, method, args)`` placed sample-accurately."""
    return play(inst, frames, events, block)


def _peak_hz(x, lo, hi):
    return peak_hz(x, lo, hi, FS)


def cents(a, b):
    return 1200 * math.log2(a / b)


def test_every_note_of_a_range_is_tuned_within_a_tenth_of_a_cent():
    inst = _instrument()
    for note in range(76, 101, 3):
        tuned = inst.tuned(note)
        f = pitch_partial_hz(tuned.scene)  # the tuned scene's own linear model
        target = 440.0 * 2 ** ((note - 69) / 12)
        assert abs(cents(f, target)) < 0.1, note
    assert abs(cents(note_hz(69, 442.0), 442.0)) < 1e-12


def test_a_note_sounds_its_pitch_within_a_cent_measured_from_its_spectrum():
    inst = _instrument()
    y = _play(inst, FS // 2, [(0, "note_on", (81, 1))])[:, 0]
    f = _peak_hz(y[2000:], 600, 1200)
    assert abs(cents(f, 880.0)) < 1.0


def _switch_pair(velocity):
    y = [_play(_instrument(switching=s, threads=1), FS // 2, [(0, "note_on", (81, velocity))]) for s in (True, False)]
    return y


def _hand_off_against_the_all_nonlinear_voice(over):
    inst = _instrument(over, threads=1)
    a = _play(inst, FS // 2, [(0, "note_on", (81, 127))])
    b = _play(_instrument(over, threads=1, switching=False), FS // 2, [(0, "note_on", (81, 127))])
    assert inst.voice_time_s()["linear"] > 0.9 * 0.5  # it did hand off, early
    _inaudible(a, b, inst)


def test_the_hand_off_is_inaudible_against_the_all_nonlinear_voice():
    _hand_off_against_the_all_nonlinear_voice(CENTRE)


@pytest.mark.parametrize("pickups", [{}, {"pickup[0].direction": "e3", "pickup[1].direction": "e3"}],
                         ids=["spatial", "material-axis"])
def test_a_spinning_free_bar_hands_off_inaudibly(pickups):
    # the preset's off-centre strike sets the bar turning (4.5 rad/s) and flying: the linear voice carries that motion
    inst = _instrument(pickups, threads=1)
    _play(inst, 1024, [(0, "note_on", (81, 127))])
    v = inst.voice(81)
    assert v.carried and np.linalg.norm(v.anchor[voice_mod.OMEGA]) / v.dt > 1.0  # rad/s: it does spin
    _hand_off_against_the_all_nonlinear_voice(pickups)


@pytest.mark.parametrize("threads", [1, 2, 3])  # (3: two worker threads, engine/voice_workers.py)
def test_output_is_bit_identical_whatever_the_blocks_and_threads(threads):
    ev = [(0, "note_on", (81, 90)), (37, "note_on", (84, 127)), (700, "note_off", (81,)), (1500, "note_on", (88, 60)),
          (2100, "sustain", (True,)), (2200, "note_off", (84,)), (2900, "sustain", (False,))]
    ref = _play(_instrument(threads=1), 4096, ev, block=256)
    rng = np.random.default_rng(3)
    sizes = iter(list(rng.integers(0, 300, 200)))
    got = _play(_instrument(threads=threads), 4096, ev, block=sizes)
    assert np.array_equal(ref, got)
    assert np.abs(ref).max() > 0


STRIKES = pytest.mark.parametrize("over", [CENTRE, {}], ids=["centre", "spinning"])


@STRIKES
def test_a_long_linear_decay_has_no_subnormal_state(monkeypatch, over):
    monkeypatch.setattr(voice_mod, "FREE_DB", 1e9)  # never freed: the flush alone keeps it normal
    inst = _instrument(over, threads=1)
    _play(inst, 512, [(0, "note_on", (81, 127))])
    v = inst.voice(81)
    assert v.mode == "linear" and v.carried == (over != CENTRE)  # a resting voice in the bank, a turning one carried
    out = np.zeros((FS, inst.n_channels))
    for _ in range(60):
        inst.process(FS, out=out)
    for a in (v.qm, v.vm, v.hp_state):
        tiny = a[(a != 0) & (np.abs(a) < np.finfo(float).tiny)]
        assert tiny.size == 0
    assert np.count_nonzero(v.qm) < len(v.qm)  # the flush zeroed modes


def test_a_voice_is_freed_100_dB_below_its_peak():
    inst = _instrument(threads=1)
    _play(inst, 512, [(0, "note_on", (81, 127))])
    v = inst.voice(81)
    peak = v.peak
    while v.sounding:
        inst.process(4096)
    assert v.level[2] < peak * 1e-10 * 1.001
    assert inst.frames_done < 20 * FS


def test_the_damper_decays_at_its_t60():
    t60 = 0.2
    a = _play(_instrument({"instrument.damper_t60_s": t60}), FS // 2, [(0, "note_on", (81, 100)), (4800, "note_off", (81,))])
    b = _play(_instrument({"instrument.damper_t60_s": t60}), FS // 2, [(0, "note_on", (81, 100))])
    t = 0.2  # s after the release: a extra -60 dB per T60 against b (the same partials)
    i0, i1 = 4800 + 2400, 4800 + int(t * FS) + 2400
    r = lambda y, i: np.sqrt(np.mean(y[i - 1200 : i + 1200] ** 2))
    extra_db = 20 * np.log10((r(a, i1) / r(a, i0)) / (r(b, i1) / r(b, i0)))
    assert extra_db == pytest.approx(-60 * (i1 - i0) / FS / t60, abs=1.0)


def test_sustain_holds_the_damper_until_the_pedal_is_up():
    ev = [(0, "note_on", (81, 100)), (100, "sustain", (True,)), (1000, "note_off", (81,))]
    a = _play(_instrument(), 6000, ev)
    b = _play(_instrument(), 6000, ev[:1])
    assert np.array_equal(a, b)
    c = _play(_instrument(), 6000, ev + [(3000, "sustain", (False,))])
    assert np.array_equal(c[:3000], b[:3000]) and np.abs(c[5000:]).max() < 0.5 * np.abs(b[5000:]).max()


def test_stealing_fades_the_quietest_voice_without_a_click():
    inst = _instrument({"instrument.steal_ramp_s": 0.005}, voices=1)
    y = _play(inst, 9600, [(0, "note_on", (84, 127)), (4800, "note_on", (88, 127))])
    old = inst.voice(84)
    assert not old.sounding and inst.voice(88).sounding
    ref = _play(_instrument(voices=1), 4800 + 240, [(0, "note_on", (84, 127))])[4800:]
    new = _play(_instrument(voices=1), 240, [(0, "note_on", (88, 127))])
    ramp = 1 - np.arange(1, 241) / 240
    assert np.allclose(y[4800:5040], ref * ramp[:, None] + new, atol=1e-12 * np.abs(y).max())


def test_bad_input_names_the_field_and_changes_nothing():
    inst = _instrument()
    for call, field in [
        (lambda: inst.note_on(128, 64), "note"), (lambda: inst.note_on(60, 0), "velocity"),
        (lambda: inst.note_on(60, 128), "velocity"), (lambda: inst.note_off(-1), "note"),
        (lambda: inst.note_on(60, 64, offset_frames=-1), "offset_frames"), (lambda: inst.note_on(127, 64), "note"),
        (lambda: ra.Instrument.from_preset("glockenspiel-bar", voices=0), "voices"),
        # the arguments are checked before the preset is read (a missing one would be refused otherwise)
        (lambda: ra.Instrument.from_preset("no-such-preset", voices=0), "voices"),
        (lambda: ra.Instrument.from_preset("no-such-preset", threads=0), "threads"),
        (lambda: ra.Instrument.from_preset("no-such-preset", mesh=["planned"]), "mesh"),
        (lambda: ra.Instrument.from_preset("glockenspiel-bar", {"instrument.a4_hz": 10.0}), "instrument.a4_hz"),
        (lambda: ra.Instrument.from_preset("glockenspiel-bar", {"instrument.pitch_partial": 0}), "instrument.pitch_partial"),
        (lambda: ra.Instrument.from_preset("glockenspiel-bar", {"render.tolerance_cents": 0.0}), "render.tolerance_cents"),
        (lambda: _instrument({"render.scheme": "intrinsic"}).note_on(81, 64), "render.scheme"),
    ]:
        with pytest.raises(ra.ParameterError) as e:
            call()
        assert e.value.field == field
    assert np.all(inst.process(256) == 0.0)


@pytest.mark.parametrize("scheme", ["modal", "modal-leapfrog"])
def test_a_voice_on_a_linear_scheme_hands_off_too(scheme):
    ov = {"render.model": "linear", "render.scheme": scheme}
    ev = [(0, "note_on", (81, 127)), (12000, "note_on", (81, 90))]
    inst = _instrument(ov, threads=1)
    a = _play(inst, FS // 2, ev)
    b = _play(_instrument(ov, threads=1, switching=False), FS // 2, ev)
    assert inst.voice_time_s()["linear"] > 0.4
    assert 20 * np.log10(np.abs(a - b).max() / np.abs(b).max()) < -80


@STRIKES
def test_a_re_strike_maps_a_linear_voice_back_onto_the_nonlinear_scheme(over):
    ev = [(0, "note_on", (81, 60)), (12000, "note_on", (81, 127))]
    inst = _instrument(over, threads=1)
    a = _play(inst, 12000, ev[:1])
    v = inst.voice(81)
    assert v.mode == "linear"
    a = np.vstack([a, _play(inst, 12000, [(0, "note_on", (81, 127))])])
    assert 0 < inst.voice_time_s()["nonlinear"] * FS - 512 < 12000  # it ran nonlinear again, then linear
    b = _play(_instrument(over, threads=1, switching=False), 24000, ev)
    assert 20 * np.log10(np.abs(a - b).max() / np.abs(b).max()) < -60


@STRIKES
def test_the_damper_of_a_linear_voice_starts_when_the_nonlinear_one_would(over):
    ev = [(0, "note_on", (81, 127)), (6000, "note_off", (81,))]
    a = _play(_instrument(over, threads=1), 12000, ev)
    b = _play(_instrument(over, threads=1, switching=False), 12000, ev)
    assert 20 * np.log10(np.abs(a - b).max() / np.abs(b).max()) < -60


def test_a_spinning_bar_that_a_linear_voice_cannot_carry_stays_nonlinear():
    # an acceleration pickup reads the rigid rotation's centripetal part: no exact linear voice, so no hand-off
    over = {"pickup[1].quantity": "acceleration"}
    inst = _instrument(over, threads=1)
    a = _play(inst, 2048, [(0, "note_on", (81, 127))])
    assert inst.voice_time_s()["linear"] == 0.0
    b = _play(_instrument(over, threads=1, switching=False), 2048, [(0, "note_on", (81, 127))])
    assert np.array_equal(a, b)
    # struck at the centre it does not turn: handed off as before
    inst = _instrument({**over, **CENTRE}, threads=1)
    _play(inst, 2048, [(0, "note_on", (81, 127))])
    assert inst.voice_time_s()["linear"] > 0


def test_the_bank_steps_linear_voices_bit_for_bit_as_each_voice_alone():
    """The packed kernel of every linear voice (engine/voice_bank.py) against each
    voice's own kernel (Voice.process), through a damper that starts mid-block."""
    a, b = _instrument(threads=1), _instrument(threads=1)
    for inst in (a, b):
        _play(inst, 1024, [(0, "note_on", (81, 127)), (0, "note_on", (86, 100))])
    vb = [b.voice(n) for n in (81, 86)]
    assert all(v.mode == "linear" for v in [a.voice(81), a.voice(86)] + vb)
    rng = np.random.default_rng(5)
    ya = _play(a, 6000, [(1001, "note_off", (81,))], block=iter(list(rng.integers(1, 256, 200))))
    yb = np.zeros_like(ya)
    for start in range(0, 6000, 200):  # each voice alone, summed in note order
        if start == 1000:
            yb[1000:1001] = vb[0].process(1, 1024 + 1000) + vb[1].process(1, 1024 + 1000)
            vb[0].release()
            yb[1001:1200] = vb[0].process(199, 1024 + 1001) + vb[1].process(199, 1024 + 1001)
            continue
        yb[start : start + 200] = vb[0].process(200, 1024 + start) + vb[1].process(200, 1024 + start)
    assert np.abs(ya).max() > 0 and vb[0].released
    assert np.array_equal(ya, yb)


def test_a_planned_mesh_is_coarser_for_a_high_note_within_the_tolerance():
    """mesh="planned": the high strip note takes fewer elements (and a longer step) than the
    preset's 32, its heard partials below 5 kHz within 1 cent of a 128-element mesh of the same beam."""
    import dataclasses

    inst = ra.Instrument.from_preset("pinned-strip", voices=1, threads=1, mesh="planned")
    inst.prepare(FS, 256)
    tuned = inst.tuned(64)
    beam = tuned.scene.beam
    assert beam.elements < 32
    assert abs(cents(pitch_partial_hz(tuned.scene), note_hz(64))) < 0.1

    def heard_hz(scene):  # the partials below 5 kHz its pickups hear
        f = linear_model(scene.beam).frequencies_hz[heard_partials(scene)]
        return f[f < 5000]

    coarse = heard_hz(tuned.scene)
    fine = heard_hz(dataclasses.replace(tuned.scene, beam=dataclasses.replace(beam, elements=128)))
    assert len(coarse) >= 3 and len(fine) == len(coarse)
    assert np.all(np.abs(1200 * np.log2(coarse / fine)) < 1.0)
    k_preset = ra.Instrument.from_preset("pinned-strip", voices=1, threads=1)
    k_preset.prepare(FS, 256)
    assert inst.voice(64).synth.oversample < k_preset.voice(64).synth.oversample
    with pytest.raises(ra.ParameterError) as e:
        ra.Instrument.from_preset("pinned-strip", mesh="fine")
    assert e.value.field == "mesh"


def test_the_bank_grows_while_voices_sound_without_changing_the_output():
    """Voices built while others ring in the bank (its arrays reallocated, every voice's
    views re-pointed) play the same bits as voices all built beforehand."""
    notes = (79, 81, 83, 84, 86, 88)
    ev = [(600 * i, "note_on", (n, 70 + 8 * i)) for i, n in enumerate(notes)]
    ahead = _instrument(threads=1, voices=8)
    ahead.preload(notes)
    a = _play(ahead, 6000, ev)
    late = _instrument(threads=1, voices=8)
    b = _play(late, 6000, ev)  # each voice built at its note-on
    assert late._bank.S > 4 and all(late.voice(n).mode == "linear" for n in notes[:3])
    assert np.abs(a).max() > 0 and np.array_equal(a, b)


@pytest.mark.parametrize("scheme", ["lgvi-planar-filtered", "lgvi"])  # the preset's planned scheme, and the 3D one
def test_the_hop_check_of_a_held_beam_allocates_no_array(scheme):
    """The hand-off estimate every 128 frames reads the scheme's state in place (docs/instrument.md,
    "Speed"): less memory traced than one copy of its velocities (49 nodes x 6 x 8 bytes)."""
    import tracemalloc

    over = {"beam.elements": 48, **({"render.scheme": scheme} if scheme == "lgvi" else {})}
    inst = ra.Instrument.from_preset("pinned-strip", over, voices=1, threads=1)
    inst.prepare(FS, 128)
    inst.note_on(50, 100)
    inst.process(128)
    v = inst.voice(50)
    assert v.mode == "nonlinear" and v.synth.scheme_name == scheme
    before = v.shift_cents()
    tracemalloc.start()
    for _ in range(5):
        shift = v.shift_cents()
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    assert shift == before > 0 and v.energy > 0
    assert peak < 49 * 6 * 8 // 2


def _against_the_all_nonlinear_voice(preset, over, note, velocity, frames):
    """``(switching, all-nonlinear, instrument)`` renders of one note, one thread."""
    pair = []
    for switching in (True, False):
        inst = ra.Instrument.from_preset(preset, over, voices=2, threads=1, switching=switching)
        inst.prepare(FS, 256)
        pair.append(_play(inst, frames, [(0, "note_on", (note, velocity))]))
        if switching:
            first = inst
    return pair[0], pair[1], first


def _inaudible(a, b, inst, channel=0):
    """The issue's three criteria after the hand-off (``_spectra.assert_inaudible``), at the
    frame the voice went linear."""
    sw = int(round(inst.voice_time_s()["nonlinear"] * FS))
    assert_inaudible(a, b, FS, sw, (sw,), channel)


def test_a_voice_on_the_filtered_scheme_hands_off_inaudibly():
    """The steel bar's voice (A4) runs lgvi-planar-filtered at K = 2 (docs/theory.md §15.10;
    K = 1 folds its stiff modes into the audible band louder than −60 dB, §15.12; the fold-free
    K was 3): its linear model, stepped at the filtered ω̃ = ω√φ, follows the all-nonlinear
    voice. (At K = 1 it kept modes with ωΔt up to 21, beyond the explicit leapfrog's ωΔt < 2.)"""
    a, b, inst = _against_the_all_nonlinear_voice("steel-bar", {}, 69, 127, FS // 2)
    v = inst.voice(69)
    assert v.synth.scheme_name == "lgvi-planar-filtered" and v.K == 2
    assert inst.voice_time_s()["linear"] > 0.9 * 0.5  # it did hand off, early
    _inaudible(a, b, inst)


STRIP = {"beam.elements": 12, "beam.loss.t60_low_s": 0.4, "beam.loss.t60_high_s": 0.3}


@pytest.fixture
def plans_without_the_fold_floor(monkeypatch):
    """The filtered plans of a scene whose stiff modes fold nowhere audible (docs/theory.md
    §15.12), made of the shipped ones: the fold-free K off, so the bars plan K = 1 and the
    strip at N = 12 K = 2 on ``lgvi-planar-filtered`` (the pilot's key reads the floor:
    nothing memoised under the shipped one). The voice's machinery at those K — no decimator
    at K = 1 — which a plan reaches where the mesh's highest mode is low enough to fold above
    20 kHz (below about 33 kHz at 48 kHz, K = 1)."""
    import reissner_audio.schemes.filtered as filtered

    monkeypatch.setattr(filtered, "FOLD_FLOOR_HZ", 0.0)


def test_a_voice_at_one_step_per_sample_on_the_filtered_scheme_hands_off_inaudibly(plans_without_the_fold_floor):
    """The steel bar's voice on lgvi-planar-filtered at K = 1 (docs/theory.md §15.10): its
    linear model keeps every mode (all sound below Nyquist at θ < π), modes with ωΔt up to
    21, where the explicit leapfrog at ω (stable only for ωΔt < 2) would grow; stepped at
    the filtered ω̃ = ω√φ it follows the all-nonlinear voice."""
    a, b, inst = _against_the_all_nonlinear_voice("steel-bar", {}, 69, 127, FS // 2)
    v = inst.voice(69)
    assert v.synth.scheme_name == "lgvi-planar-filtered" and v.K == 1
    assert (v.omega * v.dt).max() > 2.0  # modes the explicit leapfrog could not step
    assert inst.voice_time_s()["linear"] > 0.9 * 0.5  # it did hand off, early
    _inaudible(a, b, inst)


def test_a_held_strip_on_the_filtered_scheme_hands_off_straight_to_the_linear_model_inaudibly(plans_without_the_fold_floor):
    """pinned-strip planned on lgvi-planar-filtered (K = 2) without its KC phase
    (``[instrument] kc_shift_cents = 0``): nonlinear → linear at ½ the tolerance as
    inaudible as on the explicit scheme."""
    a, b, inst = _against_the_all_nonlinear_voice("pinned-strip", {**STRIP, "instrument.kc_shift_cents": 0.0}, 62, 70,
                                                  FS * 2 // 5)  # fmt: skip
    v = inst.voice(62)
    assert v.synth.scheme_name == "lgvi-planar-filtered" and v.kc is None
    share = inst.voice_time_s()
    assert share["kc"] == 0.0 and share["linear"] > 0.1
    _inaudible(a, b, inst)


def test_a_kc_voice_on_the_filtered_scheme_follows_the_full_scheme(plans_without_the_fold_floor):
    """The strip's voice on lgvi-planar-filtered (K = 2) glides on the KC model from 300 cents
    (docs/theory.md §10.6, §15.10): its kicks shifted by half a substep, so that its state is
    the scheme's own; with Strang's symmetric kicks at the frame its velocity was half a
    substep's tension kick off the scheme's (−54 dB after the hand-off, now −68)."""
    a, b, inst = _against_the_all_nonlinear_voice("pinned-strip", STRIP, 62, 70, FS * 2 // 5)
    assert inst.voice(62).synth.scheme_name == "lgvi-planar-filtered"
    assert inst.voice_time_s()["kc"] > 0.02
    _inaudible(a, b, inst)


def test_a_loud_spinning_bar_on_the_filtered_scheme_stays_nonlinear_until_the_linear_model_predicts_it(
        plans_without_the_fold_floor):
    """The glockenspiel at its preset mesh on lgvi-planar-filtered K = 1, struck hard off its centre (it turns):
    the mallet fills the stiff end modes (174 kHz, heard at 3.8 kHz through the filter's warp, docs/theory.md
    §15.10), whose hidden strain keeps them nonlinear where the bending shift estimate reads 0. Handed off when
    that estimate allowed it (10.7 ms), the voice was -50 dB from the all-nonlinear one; the hop check's linear
    prediction (docs/instrument.md) holds it nonlinear until the hand-off is inaudible."""
    a, b, inst = _against_the_all_nonlinear_voice("glockenspiel-bar", {}, 86, 127, FS // 4)
    v = inst.voice(86)
    assert v.synth.scheme_name == "lgvi-planar-filtered" and v.K == 1 and v.carried
    assert inst.voice_time_s()["linear"] > 0.1  # it did hand off
    _inaudible(a, b, inst)


def test_a_released_linear_voice_without_a_decimator_steps_whole_blocks(plans_without_the_fold_floor):
    """At K = 1 (no decimator) a linear voice's state is a step ahead of its output: its release redoes that
    step damped, where a damper_frames of -1 had it stepped one frame per call for the rest of its life."""
    inst = _instrument(threads=1)
    _play(inst, 1024, [(0, "note_on", (81, 127))])
    v = inst.voice(81)
    assert v.mode == "linear" and v.K == 1 and v.shift_steps < 0
    ev = [(0, "note_off", (81,))]
    _play(inst, 512, ev)
    assert v.damper_frames is None  # (its accuracy: test_the_damper_of_a_linear_voice_starts_when_the_nonlinear_one_would, K = 1)
