"""``Synth`` with ``render.model = "auto"`` switches models over time, as an instrument's
voice does (engine/voice.py, docs/instrument.md "Synth"): nonlinear while loud, the
linear model of the same discretisation after; against the all-nonlinear render, block
partitions, state round trips, live strikes and reset."""
from __future__ import annotations

import math

import numpy as np
import pytest

import reissner_audio as ra
from _spectra import peak_hz

FS = 48_000
#: a dead bar struck hard at its centre: planned nonlinear (lgvi-planar), the hammer's
#: loud start decays fast (T60 50 / 30 ms), so the hand-off leaves a shift far below the
#: tolerance (a slowly decaying loud bar hands off with up to half the tolerance left:
#: docs/instrument.md)
LOUD_DEAD_BAR = {"render.model": "auto", "render.normalize": "none", "excitation[0].speed_m_s": 100.0,
                 "excitation[0].position_m": 0.1, "beam.loss.t60_low_s": 0.05, "beam.loss.t60_high_s": 0.03}  # fmt: skip
FRAMES = 12_000


def synth(switching=True, over=LOUD_DEAD_BAR) -> ra.Synth:
    """The auto Synth; the all-nonlinear one (``switching=False``) plans on the schemes a
    switching run can hand over too, so that both run the same discretisation (both plan
    lgvi-planar, docs/theory.md §15.12)."""
    from reissner_audio.engine.voice import LEAPFROG_SCHEMES, MODAL_SCHEMES

    s = ra.Synth(ra.load_preset("glockenspiel-bar", over), switching=switching)
    if not switching:
        s.nonlinear_defaults = LEAPFROG_SCHEMES + MODAL_SCHEMES
    s.prepare(FS, 512)
    return s


def play(s: ra.Synth, frames=FRAMES, sizes=None) -> np.ndarray:
    out = np.zeros((frames, s.n_channels))
    done = 0
    sizes = iter(sizes) if sizes is not None else None
    while done < frames:
        m = min(512 if sizes is None else next(sizes), frames - done)
        s.process(m, out=out[done : done + m])
        done += m
    return out


def _peak_hz(x, lo, hi):
    return peak_hz(x, lo, hi, FS)


@pytest.fixture(scope="module")
def renders():
    a = synth()
    # planned nonlinear: it switches (lgvi-planar since the filtered K folds no stiff mode in, docs/theory.md §15.12)
    assert a.scene.render.scheme == "lgvi-planar" and a._voice is not None
    b = synth(switching=False)
    assert b.scene.render.scheme == a.scene.render.scheme and b.oversample == a.oversample
    ya, yb = play(a), play(b)
    return a, ya, yb, b


def test_an_auto_synth_run_of_a_held_bar_falls_silent_100_dB_below_its_peak():
    """Its linear state is zeroed once its energy is 100 dB below its peak (each block then
    costs one check; docs/instrument.md, "Synth"): the all-nonlinear run rings on below."""
    over = {**LOUD_DEAD_BAR, "boundary.left": "pinned", "boundary.right": "pinned", "excitation[0].speed_m_s": 20.0}
    a, b = synth(over=over), synth(switching=False, over=over)
    ya, yb = play(a), play(b)
    v = a._voice
    assert a.model_now == "linear" and not v.qm.any() and not v.vm.any() and not v.hp_state.any()
    quiet = int(np.flatnonzero(np.abs(ya).max(axis=1) > 0)[-1]) + 1  # the first silent frame
    assert quiet < FRAMES - 2000 and np.all(ya[quiet:] == 0.0)
    peak = np.abs(yb).max()
    assert 0 < np.abs(yb[quiet:]).max() < 1e-4 * peak  # what it leaves out: below -80 dB of the output's peak
    assert np.all(play(a, 2048) == 0.0)
    a.strike(0.05, 0.02, offset_frames=100)  # struck again: it sounds
    y = play(a, 4096)
    assert np.all(y[:100] == 0.0) and np.abs(y[100:]).max() > 1e-3 * peak


def test_an_auto_synth_hands_off_and_matches_the_all_nonlinear_render(renders):
    a, ya, yb, _ = renders
    share = a.voice_time_s()
    assert a.model_now == "linear" and share["linear"] > 0.5 * FRAMES / FS
    sw = int(round(share["nonlinear"] * FS))
    peak = np.abs(yb).max()
    assert 20 * np.log10(np.abs(ya - yb)[sw:].max() / peak) < -60
    # every partial from 20 Hz to 5 kHz at the same frequency within the tolerance
    X = np.abs(np.fft.rfft(yb[:, 0] * np.hanning(len(yb))))
    f = np.fft.rfftfreq(len(yb), 1 / FS)
    peaks = [i for i in range(2, len(f) - 1) if 20 < f[i] < 5000 and X[i] > X[i - 1] and X[i] >= X[i + 1] and X[i] > 1e-3 * X.max()]
    assert peaks
    for i in peaks:
        fa, fb = _peak_hz(ya[:, 0], f[i] - 20, f[i] + 20), _peak_hz(yb[:, 0], f[i] - 20, f[i] + 20)
        assert abs(1200 * math.log2(fa / fb)) < a.scene.render.tolerance_cents
    # no step at the hand-off larger than the signal's own sample-to-sample change
    step = np.abs(np.diff(ya, axis=0))
    assert step[sw - 1 : sw + 1].max() <= step[sw - 200 : sw - 1].max()


def test_an_auto_synth_is_the_same_for_any_block_partition_through_the_hand_off(renders):
    a, ya, _, _ = renders
    rng = np.random.default_rng(5)
    sizes = rng.choice([0, 0, 1, 7, 64, 127, 128, 300, 511, 512, 2000], 10_000)
    a.reset()
    assert np.array_equal(play(a, sizes=sizes), ya)


def test_a_state_snapshot_of_a_linear_run_round_trips_and_reset_replays(renders):
    s, ya, _, _ = renders
    s.reset()
    first = play(s, 6000)
    assert s.model_now == "linear"
    d = s.diagnostics()  # of the state it would map back to: changes nothing
    assert 0 < d.energy_j < np.inf and s.model_now == "linear"
    snap = s.get_state()
    rest = play(s, FRAMES - 6000)
    assert np.array_equal(np.vstack([first, rest]), ya)
    s.process(333)
    s.set_state(snap)
    assert np.array_equal(play(s, FRAMES - 6000), rest)
    s.reset()
    assert np.array_equal(play(s), ya)


def test_a_live_strike_maps_a_linear_run_back_onto_the_nonlinear_scheme(renders):
    a, ya, yb, b = renders
    handed_off_s = a.voice_time_s()["nonlinear"]
    out = []
    for s in (a, b):
        s.reset()
        y0 = play(s, 6000)
        s.strike(0.05, 0.02, offset_frames=100)  # now, and one queued beyond the block
        s.strike(0.15, 0.01, offset_frames=3000)
        out.append(np.vstack([y0, play(s, FRAMES - 6000)]))
        if s._voice is not None:
            assert s.voice_time_s()["nonlinear"] > 3000 / FS + handed_off_s  # it went back
    after = np.abs(out[1][6000:]).max()
    assert np.abs(out[1][6000:] - yb[6000:]).max() > 0.5 * after  # the strikes are what sounds
    assert 20 * np.log10(np.abs(out[0] - out[1])[6000:].max() / after) < -60


def test_a_synth_that_is_not_auto_or_plans_linear_does_not_switch():
    assert synth(over={**LOUD_DEAD_BAR, "render.model": "nonlinear"})._voice is None
    quiet = synth(over={**LOUD_DEAD_BAR, "excitation[0].speed_m_s": 1.5})  # planned linear: nothing to switch
    assert quiet._voice is None and quiet.model_now == "linear"
