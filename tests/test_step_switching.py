"""A ``lgvi-filtered`` run that drops from its pilot's K to one step per sample
(``render.step_switch``, engine/step_switching.py, docs/theory.md §15.13)."""
import dataclasses
from types import SimpleNamespace

import numpy as np
import pytest

import reissner_audio as ra
from reissner_audio.engine import step_switching
from reissner_audio.engine.step_switching import WINDOW_S
from reissner_audio.engine.synth import Synth
from reissner_audio.errors import ParameterError
from test_planner_filtered import cents, exact_partials, measured, quiet

FS = 48000
#: A small-amplitude run that its pilot would keep at K = 1: at K = 2 by choice.
AT_K2 = {"render.scheme": "lgvi-filtered", "render.oversample": 2}


def run(scene, frames, block=1024, synth=None):
    """``frames`` output frames of ``scene`` in blocks of ``block``: (synth, audio)."""
    if synth is None:
        synth = Synth(scene)
        synth.prepare(max_block=block)
    out = np.zeros((frames, synth.n_channels))
    for i in range(0, frames, block):
        synth.process(min(block, frames - i), out=out[i : i + block])
    return synth, out


@pytest.fixture(scope="module")
def whirl():
    """``whirling-rod`` as shipped (step_switch on) and with it off, 0.4 s."""
    n = int(0.4 * FS)
    on = run(ra.load_preset("whirling-rod"), n)
    off = run(ra.load_preset("whirling-rod", {"render.step_switch": False}), n)
    return on, off


def test_the_whirling_rod_goes_to_one_step_per_sample_once_its_whirl_allows_it(whirl):
    """The shipped rod runs its strikes and loud whirl at the pilot's K = 2 and, once the
    clamp's bending stays below the bound for a window, one step per sample, bounded. Until
    the switch the output is the K = 2 run's bit for bit (the switching decimator's FIR path
    is the shipped one); then, until the K = 1 run reaches the output (the latency), it is
    the K = 2 run's frame-end samples, within the FIR's passband ripple (±0.025 dB) of it."""
    (on, a), (off, b) = whirl
    assert off._switch is None and on.oversample >= 2
    sw = on._switch
    assert sw.switches and sw.switches[0][1] == 1, sw.switches
    first = sw.switches[0][0]
    strikes_end = max(e.end_s for e in on.scene.excitations)
    assert first / FS >= strikes_end + WINDOW_S
    assert sw.frames_low == a.shape[0] - first  # and it stayed down
    assert np.all(np.isfinite(a))
    reach = first + sw.decimator.latency_frames
    assert np.array_equal(a[:first], b[:first])
    assert np.abs(a[first:reach] - b[first:reach]).max() < 3e-3 * np.abs(b[first:reach]).max()
    assert not np.array_equal(a[reach : reach + 48], b[reach : reach + 48])  # (the test can fail)
    assert on.latency_frames == off.latency_frames  # render trims the same lead


def test_the_switched_whirling_rod_stays_bounded_and_loses_energy_over_its_2_5_s():
    """The preset's whole render switched (most of it at one step per sample): no blow-up,
    and with the losses on and no load after the strikes the energy falls from every 0.1 s
    reading to the next (a dissipative system: the reference the scheme did not produce)."""
    synth = Synth(ra.load_preset("whirling-rod"))
    synth.prepare(max_block=1024)
    out = np.zeros((4800, synth.n_channels))
    energy = []
    for _ in range(25):
        synth.process(4800, out=out)
        energy.append(synth.diagnostics().energy_j)
    assert synth._switch.frames_low > 0.8 * 25 * 4800 and synth._switch.k == 1
    assert np.all(np.isfinite(energy)) and np.all(np.diff(energy) < 0.0), np.round(energy, 5)


def test_the_switch_makes_no_click(whirl):
    """Right after the switch reaches the output, the switched run differs from the K = 2 run
    by less than a third of the K = 2 output's own change per frame: the hand-over and the
    decimator's two paths line up (a latency off by one frame would give 1; what remains is
    the velocity pickup's half step, Δt/2, a quarter frame earlier at K = 2)."""
    (on, a), (off, b) = whirl
    reach = on._switch.switches[0][0] + on._switch.decimator.latency_frames
    win = slice(reach, reach + 48)  # 1 ms
    step = np.abs(np.diff(b[reach - 1 : reach + 48], axis=0)).max()
    assert np.abs(a[win] - b[win]).max() < step / 3.0, (np.abs(a[win] - b[win]).max(), step)


def test_an_acceleration_pickup_has_no_outlier_at_the_switch():
    """An acceleration pickup differences the half-step velocities, which sit half a step
    after each step: across the switch the last one is moved to the new step's half step, so
    the first K = 1 frame differs from the K = 2 run no more than the frames after it do (the
    two runs drift apart by their tuning: measured 1.2× the largest of the next millisecond's
    differences, the one next to it; unaligned 2.3×)."""
    over = {"pickup[0].quantity": "acceleration", "render.duration_s": 0.35}
    n = int(0.32 * FS)
    on, a = run(ra.load_preset("whirling-rod", over), n)
    _, b = run(ra.load_preset("whirling-rod", {**over, "render.step_switch": False}), n)
    reach = on._switch.switches[0][0] + on._switch.decimator.latency_frames
    d = np.abs(a[reach : reach + 48, 0] - b[reach : reach + 48, 0])
    assert d[0] < 1.5 * d[1:].max(), (d[0], d[1:].max())


def test_the_energy_is_continuous_across_the_switch():
    """The hand-over keeps the energy: its jump at the switch is within the band the K = 1
    run's own energy swings in over the next millisecond (§15.3's band)."""
    scene = ra.load_preset("whirling-rod")
    synth, _ = run(scene, int(0.25 * FS))
    sw = synth._switch
    for _ in range(400):  # (bounded: the switch comes at 0.3 s)
        if sw.switches:
            break
        synth.process(256)
    assert sw.switches
    # the switch came at the last piece's start: step back onto the K = 2 state there
    frame = sw.switches[0][0]
    synth2, _ = run(scene, frame)
    e_before = synth2.diagnostics().energy_j
    sw2 = synth2._switch
    sw2._switch(1)
    e_after = synth2.diagnostics().energy_j
    band = []
    for _ in range(48):
        synth2.process(1)
        band.append(synth2.diagnostics().energy_j)
    swing = max(band) - min(band)
    assert abs(e_after - e_before) <= swing, (e_before, e_after, swing)


def test_a_live_strike_takes_a_switched_run_back_to_its_k():
    """At one step per sample a live strike hands the run back to the pilot's K at once
    (its load steps there), the run stays bounded, and once the strike has ended and the
    bound holds for a window again it goes back down."""
    synth, _ = run(ra.load_preset("whirling-rod"), int(0.35 * FS))
    assert synth._switch.k == 1
    synth.strike(position_m=0.4, impulse_ns=0.01, direction=(0.0, 1.0, 0.0))
    assert synth._switch.k == 2 and synth._scheme is synth._switch.high
    _, out = run(None, int(0.02 * FS), synth=synth)
    assert np.all(np.isfinite(out)) and synth._switch.k == 2
    _, out = run(None, int(0.12 * FS), synth=synth)
    assert np.all(np.isfinite(out)) and [k for _, k in synth._switch.switches] == [1, 2, 1]


def test_a_switched_run_does_not_depend_on_the_block_partition_and_restores_its_state():
    """Small amplitude at K = 2 (the bound allows K = 1 once the strikes and a window are over),
    an acceleration pickup: blocks of 64 and of 1000 frames give the same output bit for bit;
    a snapshot taken at one step per sample leaves the run there (it goes on as a run never
    snapshotted, bit for bit) and restores at that step, bit for bit, through a live strike
    at once, whose step up aligns the acceleration pickup by the last sample read (the
    snapshot's: the restored run has read none)."""
    scene = quiet(ra.load_preset("whirling-rod", {"render.duration_s": 0.15, "pickup[0].quantity": "acceleration", **AT_K2}))
    n = int(0.12 * FS)
    s1, a = run(scene, n, block=64)
    s2, b = run(scene, n, block=1000)
    assert s1._switch.switches[0][1] == 1 and np.array_equal(a, b)
    assert s1._switch.k == 1
    state = s1.get_state()
    assert s1._switch.k == 1 and s1._scheme is s1._switch.low
    s3 = Synth(scene)
    s3.prepare(max_block=1000)
    s3.set_state(state)
    assert s3._switch.k == 1 and s3._scheme is s3._switch.low
    outs = []
    for s in (s1, s2, s3):  # (s2: no snapshot taken) a strike at once: the first piece steps at K
        s.strike(position_m=0.4, impulse_ns=1e-7, direction=(0.0, 1.0, 0.0))
        assert s._switch.k == 2
        outs.append(run(None, 2000, synth=s)[1])
    assert np.array_equal(outs[0], outs[1]) and np.array_equal(outs[0], outs[2])


def test_partials_at_one_step_per_sample_after_the_switch_are_within_a_cent():
    """The rod at small amplitude at K = 2 handed to K = 1 (the floored filter, β = 1/12 as
    the K = 2 run's) sounds its bending partials below 5 kHz within the 1-cent tolerance of exact
    clamped–free Timoshenko, measured on the K = 1 part of the output only."""
    scene = quiet(ra.load_preset("whirling-rod", {"render.duration_s": 0.2, **AT_K2}))
    synth, out = run(scene, int(0.2 * FS))
    first = synth._switch.switches[0][0] + synth._switch.decimator.latency_frames
    assert synth._switch.switches[0][1] == 1 and first / FS < 0.1  # (0.1 s of K = 1 to measure)
    exact = exact_partials(scene.beam, "clamped-free")
    k1_part = SimpleNamespace(audio=out[first:], sample_rate_hz=FS)  # (what measured() reads)
    f = measured(k1_part, scene, exact, 5000.0)
    assert len(f) >= 6
    err = cents(f, exact[: len(f)])
    assert np.abs(err).max() < scene.render.tolerance_cents, np.round(err, 2)


def test_step_switch_must_be_a_boolean():
    with pytest.raises(ParameterError, match="render.step_switch"):
        ra.load_preset("whirling-rod", {"render.step_switch": "yes"})
    with pytest.raises(ParameterError, match="render.step_switch"):
        ra.RenderSettings(step_switch=1)


def test_a_step_up_inside_a_piece_writes_every_frame(monkeypatch):
    """A run at one step per sample whose bending passes ``G_UP`` goes back to its K at
    once: the piece that read it is still decimated as K = 1 samples (every frame written,
    finite), the next at K, and the switch is recorded at that piece's end. (The step up had
    been taken before the decimator read the piece: half its frames were left unwritten; and
    it was recorded at the piece's start.)"""
    scene = ra.load_preset("whirling-rod")
    synth, _ = run(scene, int(0.25 * FS))
    sw = synth._switch
    for _ in range(400):
        if sw.k == 1:
            break
        synth.process(256)
    assert sw.k == 1
    monkeypatch.setattr(step_switching, "G_UP", -1.0)  # any bending sends it up
    out = np.full((256, synth.n_channels), np.nan)
    f0 = synth._frames
    synth.process(256, out=out)
    assert sw.k == sw.k_high and np.isfinite(out).all()
    assert sw.switches[-1] == ((f0 // 256 + 1) * 256, sw.k_high)  # recorded at the end of the piece that read it
    nxt = synth.process(256).copy()
    assert np.isfinite(nxt).all() and np.abs(nxt).max() > 0


def test_a_damper_reaches_both_steps_schemes():
    """``Synth.set_extra_drag`` at one step per sample takes the run back to K and sets the
    drag of both steps' schemes: the next switch down steps with it (α = the beam's + the extra)."""
    scene = quiet(ra.load_preset("whirling-rod", {"render.duration_s": 0.15, **AT_K2}))
    synth, _ = run(scene, int(0.12 * FS))
    sw = synth._switch
    assert sw.k == 1
    synth.set_extra_drag(3.0)
    want = scene.beam.loss_coefficients[0] + 3.0
    assert sw.k == 2 and sw.high._drag == want and sw.low._drag == want


def test_step_switching_records_the_held_end_without_extending_the_callers_nodes():
    """``StepSwitching.for_synth(synth, nodes)`` records ``nodes`` and then the clamped end's element
    (``whirling-rod``: nodes 0 and 1); the caller's list is left as it was."""
    synth = Synth(quiet(ra.load_preset("whirling-rod", AT_K2)))
    synth.prepare()
    nodes = [5, 6]
    again = step_switching.StepSwitching.for_synth(synth, nodes)
    assert nodes == [5, 6] and again.nodes == [5, 6, 0, 1]


def test_a_switched_render_reports_the_steps_it_took():
    """``RenderResult`` of a run that went down to one step per sample reports the change and
    the mean steps per output sample (between 1 and K, the frames at each step counted by
    the run itself), not the planned K alone; a run at one K reports ``K = ...`` as before."""
    scene = quiet(ra.load_preset("whirling-rod", {"render.duration_s": 0.15, "render.tail": "cut", **AT_K2}))
    r = ra.render(scene)
    assert r.oversample == 2 and r.n_step_changes == 1 and r.step_changes[0][1] == 1  # (down, and stays)
    t = r.step_changes[0][0]
    n = r.audio.shape[0]  # (the run took its latency, 39 frames, more: 0.5 % of n)
    assert abs(r.steps_per_sample - (2 * t * FS + (n - t * FS)) / n) < 0.01, (r.steps_per_sample, t)
    assert f"K 2→1 at {t:.3g} s, {r.steps_per_sample:.3g} steps/sample" in r.summary(), r.summary()
    off = ra.render(dataclasses.replace(scene, render=dataclasses.replace(scene.render, step_switch=False)))
    assert off.n_step_changes == 0 and off.steps_per_sample == 2.0 and "K = 2 (" in off.summary()


def test_the_switches_kept_are_the_latest_in_order_and_all_are_counted():
    """A long live session switches without bound: the record keeps the latest
    ``SWITCHES_KEPT`` ``(frame, k)``, oldest first, and counts every one."""
    scene = quiet(ra.load_preset("whirling-rod", {"render.duration_s": 0.15, **AT_K2}))
    synth, _ = run(scene, int(0.1 * FS))
    sw = synth._switch
    made = list(sw.switches)
    assert made and sw.k == 1
    for i in range(step_switching.SWITCHES_KEPT + 5):  # (hand-overs at one frame: each its own entry)
        k = 2 if sw.k == 1 else 1
        sw._switch(k)
        made.append((synth._frames, k))
    assert sw.n_switches == len(made)
    assert sw.switches == made[-step_switching.SWITCHES_KEPT :]
