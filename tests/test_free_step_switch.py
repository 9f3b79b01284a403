"""The step switch on a beam free at both ends: the forced-3D steel bar planned at K = 2 (its
folds, docs/theory.md §15.12) drops to one step per sample once its strikes' folds are
unheard (engine/step_switching.py, docs/theory.md §15.13, "A free beam")."""
import dataclasses
from types import SimpleNamespace

import numpy as np
import pytest

import reissner_audio as ra
from reissner_audio.engine import step_switching
from reissner_audio.engine.fold_level import FOLD_AUDIBLE_DB, predicted_folds
from reissner_audio.engine.synth import Synth
from test_planner_filtered import cents, exact_partials, measured, quiet
from test_step_switching import run

FS = 48000


def bar(elements=24, **render):
    """The shipped steel bar (``step_switch = true``) plus a strike across the first, on the
    planner's mesh for 1 cent (24 elements; ``bench_realtime.planned_forced_3d_steel_bar``)."""
    sc = ra.load_preset("steel-bar", {"beam.elements": elements})
    across = dataclasses.replace(sc.excitations[0], time_s=0.0031, position_m=0.31, direction=(0.0, 1.0, 0.0), name="across")
    return dataclasses.replace(sc, excitations=[*sc.excitations, across], render=dataclasses.replace(sc.render, **render))


def off(scene):
    return dataclasses.replace(scene, render=dataclasses.replace(scene.render, step_switch=False))


@pytest.fixture(scope="module")
def shipped():
    """0.35 s of the forced-3D bar at the preset's strikes and losses, switched and not."""
    n = int(0.35 * FS)
    return run(bar(), n), run(off(bar()), n)


def test_the_forced_3d_bar_runs_at_one_step_per_sample_after_its_strikes(shipped):
    """It plans K = 2 on lgvi-filtered, goes down after the second strike and stays down; until
    the switch its output is the K = 2 run's bit for bit."""
    (on, a), (k2, b) = shipped
    assert on.scheme_name == "lgvi-filtered" and on.oversample == 2 and k2._switch is None
    sw = on._switch
    assert [k for _, k in sw.switches] == [1]
    first = sw.switches[0][0]
    assert max(e.end_s for e in on.scene.excitations) < first / FS < 0.05
    assert sw.frames_low == a.shape[0] - first and np.all(np.isfinite(a))
    assert np.array_equal(a[:first], b[:first]) and sw.low.filter_floor == 0.0


def test_the_switch_makes_no_click_on_the_free_bar(shipped):
    """As on the clamped rod: right after the switch reaches the output the switched run differs
    from the K = 2 run by less than a third of the K = 2 output's change per frame (the rigid-body
    field removed from the pickups keeps its time through the switch: a wrong step count would
    leave a step there)."""
    (on, a), (_, b) = shipped
    reach = on._switch.switches[0][0] + on._switch.decimator.latency_frames
    step = np.abs(np.diff(b[reach - 1 : reach + 48], axis=0)).max()
    assert np.abs(a[reach : reach + 48] - b[reach : reach + 48]).max() < step / 3.0
    assert not np.array_equal(a[reach : reach + 48], b[reach : reach + 48])  # (a K = 1 run: the test can fail)


def test_the_switched_bar_folds_nothing_heard_where_one_step_per_sample_throughout_does(shipped):
    """Over 0.3 s from the switch, the spectrum at the stiff modes that one step per sample folds
    loudest (predicted, §15.12) is below the inaudibility threshold (−60 dB re the loudest peak)
    on the switched run, and more than 30 dB above that on a run at K = 1 from the start (its
    strikes stepped at K = 1: the fold the plan's K = 2 avoids)."""
    (on, a), _ = shipped
    beta1 = on._switch.low._beta
    k1 = ra.render(dataclasses.replace(bar(), render=dataclasses.replace(
        bar().render, scheme="lgvi-filtered", oversample=1, filter_beta=beta1, duration_s=0.35, tail="cut", normalize="none")))
    folds = predicted_folds(on.scene, 1, FS, beta1, window_s=0.3)
    f = folds.sounds_hz[np.argsort(folds.levels_db.max(axis=0))[-3:]]
    start = on._switch.switches[0][0]
    win = slice(start, start + int(0.3 * FS))

    def level(x):
        w = np.blackman(len(x))
        s = np.abs(np.fft.rfft(x * w))
        bins = np.round(f * len(x) / FS).astype(int)
        return 20 * np.log10(max(s[b - 3 : b + 4].max() for b in bins) / s.max())

    switched, throughout = level(a[win, 0]), level(k1.audio[win, 0])
    assert switched < FOLD_AUDIBLE_DB and throughout > switched + 30.0, (switched, throughout)


def test_momentum_through_the_switch_is_the_impulse():
    """No drag (Kelvin–Voigt losses only, T60 ∝ 1/f², so α = 0; lossless, the stiff modes would ring
    and fold for ever and the run rightly stays at K = 2; with these losses the plan is K = 1, so
    K = 2 is asked): the linear momentum equals the two strikes' impulse to 1e-9 of it at every
    reading after them, through the switch (the hand-over is variational and the forces internal)."""
    scene = bar(duration_s=0.1, scheme="lgvi-filtered", oversample=2)
    kv_only = dataclasses.replace(scene.beam.losses, t60_low_s=400.0, freq_low_hz=200.0, t60_high_s=1.0, freq_high_hz=4000.0)
    scene = dataclasses.replace(scene, beam=dataclasses.replace(scene.beam, losses=kv_only))
    assert scene.beam.loss_coefficients[0] == 0.0
    impulse = sum(e.impulse_ns * np.asarray(e.direction) for e in scene.excitations)
    synth = Synth(scene)
    synth.prepare(max_block=256)
    errors = []
    for _ in range(30):
        synth.process(256)
        errors.append(np.abs(synth.diagnostics().linear_momentum - impulse).max() / np.linalg.norm(impulse))
    assert synth._switch.switches and synth._switch.k == 1
    assert max(errors[2:]) < 1e-9, max(errors)


def test_the_switched_bar_does_not_depend_on_the_block_partition_and_restores_its_state():
    """A third strike at 30 ms (after the run went down): blocks of 64 and of 1000 frames give the
    same output bit for bit through the switches down, up for the strike (at the start of the
    1024-frame cell it is due in) and down again; a snapshot at one step per sample restores
    there (the rigid field's reference in its step count) and goes on as the run never
    snapshotted, bit for bit."""
    scene = bar(duration_s=0.1)
    third = dataclasses.replace(scene.excitations[0], time_s=0.03, position_m=0.4, name="third")
    scene = dataclasses.replace(scene, excitations=[*scene.excitations, third])
    n = int(0.07 * FS)
    s1, a = run(scene, n, block=64)
    s2, b = run(scene, n, block=1000)
    assert [k for _, k in s1._switch.switches] == [1, 2, 1] and s1._switch.switches[1][0] % 1024 == 0
    assert s1._switch.switches == s2._switch.switches and np.array_equal(a, b)
    s3 = Synth(scene)
    s3.prepare(max_block=1000)
    s3.set_state(s1.get_state())
    assert s3._switch.k == 1
    outs = [run(None, 1500, synth=s)[1] for s in (s1, s2, s3)]
    assert np.array_equal(outs[0], outs[1]) and np.array_equal(outs[0], outs[2])


def test_partials_after_the_switch_are_within_a_cent_of_free_free_timoshenko(monkeypatch):
    """At small amplitude (lossless, unfiltered) the K = 1 part of the switched forced-3D bar —
    the plain filter with the K = 1 plan's β — sounds its seven bending partials below 5 kHz
    within the 1-cent tolerance of exact free–free Timoshenko. (Lossless, its stiff modes never
    stop ringing and the fold rule keeps it at K = 2: the wait is set to none here, this test is
    the pitch of the K = 1 step.)"""
    monkeypatch.setattr(step_switching, "_fold_wait_s", lambda synth, beta: 0.0)
    scene = quiet(bar(duration_s=0.25), 1.0)
    synth, out = run(scene, int(0.25 * FS))
    first = synth._switch.switches[0][0] + synth._switch.decimator.latency_frames
    assert synth.oversample == 2 and synth._switch.k == 1 and first / FS < 0.05
    exact = exact_partials(scene.beam, "free-free")
    k1_part = SimpleNamespace(audio=out[first:], sample_rate_hz=FS)
    f = measured(k1_part, scene, exact, 5000.0, channel=1)
    assert len(f) == 7
    err = cents(f, exact[:7])
    assert np.abs(err).max() < scene.render.tolerance_cents, np.round(err, 2)


def test_a_lossless_free_bar_stays_at_its_k():
    """Lossless, the stiff modes the strikes ring never decay: one step per sample would fold a
    33.7 kHz mode to 18 kHz at −40 dB (predicted), so the fold rule never lets the run down."""
    scene = bar(duration_s=0.05)
    synth = Synth(dataclasses.replace(scene, beam=dataclasses.replace(scene.beam, losses=None)))
    synth.prepare(max_block=256)
    assert synth.oversample == 2 and synth._switch is None
    lossy = Synth(scene)
    lossy.prepare(max_block=256)
    assert lossy._switch is not None  # (the same scene with its losses: the test can fail)
