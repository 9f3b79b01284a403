"""How renders end (render.tail) and how free beams start (no rigid-body bump): issue 11, item 5."""
from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.signal

import reissner_audio as ra
from reissner_audio.engine import rigid
from reissner_audio.errors import ParameterError
from reissner_audio.presets.loader import load_preset

FS = 48_000
# a quickly decaying steel bar (T60 0.3 s / 0.1 s), 0.2 s asked for
QUICK = {"render.duration_s": 0.2, "beam.elements": 12, "beam.loss.t60_low_s": 0.3, "beam.loss.t60_high_s": 0.1}


def _db(x: np.ndarray, ref: float) -> float:
    return 20 * math.log10(max(float(np.max(np.abs(x))), 1e-300) / ref)


def test_decay_renders_on_until_the_last_20_ms_are_60_db_down():
    r = ra.render("steel-bar", QUICK)  # the default tail
    assert r.ending == "decayed"
    assert 0.2 < r.duration_s < 0.4  # past duration_s, before the cap of twice it
    assert _db(r.audio[-int(0.02 * FS) :], np.abs(r.audio).max()) <= -60.0


def test_decay_capped_by_max_duration_fades_and_fade_and_cut_keep_the_length():
    slow = {**QUICK, "beam.loss.t60_low_s": 4.0, "beam.loss.t60_high_s": 1.0, "render.normalize": "none"}
    cut = ra.render("steel-bar", {**slow, "render.tail": "cut"})
    fade = ra.render("steel-bar", {**slow, "render.tail": "fade", "render.fade_s": 0.05})
    capped = ra.render("steel-bar", {**slow, "render.max_duration_s": 0.25})
    n = int(0.2 * FS)
    assert cut.audio.shape[0] == fade.audio.shape[0] == n and capped.audio.shape[0] == int(0.25 * FS)
    assert (cut.ending, fade.ending, capped.ending) == ("cut", "faded", "faded")
    np.testing.assert_array_equal(fade.audio[: n - int(0.05 * FS)], cut.audio[: n - int(0.05 * FS)])
    assert np.all(fade.audio[-1] == 0.0) and np.all(capped.audio[-1] == 0.0)
    assert _db(cut.audio[-int(0.02 * FS) :], np.abs(cut.audio).max()) > -40  # a cut ends ringing
    np.testing.assert_array_equal(capped.audio[:n - 1], cut.audio[:n - 1])  # the same render, longer


@pytest.mark.parametrize("key, value", [("render.tail", "ring"), ("render.max_duration_s", 0.1),
                                        ("render.max_duration_s", 601.0), ("render.fade_s", -1.0),
                                        ("render.fade_s", 11.0)])
def test_tail_keys_are_validated(key, value):
    with pytest.raises(ParameterError) as err:
        load_preset("steel-bar", {"render.duration_s": 0.2, key: value})
    assert key in str(err.value)


def _low_band_energy(audio: np.ndarray) -> float:
    """Energy below 40 Hz in the first 0.1 s (4th-order Butterworth low-pass)."""
    sos = scipy.signal.butter(4, 40.0, "lowpass", fs=FS, output="sos")
    return float(np.sum(scipy.signal.sosfilt(sos, audio[: int(0.1 * FS)], axis=0) ** 2))


def test_no_rigid_body_bump_at_the_start_of_a_free_free_render(monkeypatch):
    """chime-tube: the hammer sets the tube moving as a whole; with the rigid-body field
    taken out of the pickups the first 0.1 s below 40 Hz is >= X dB weaker than without.

    X from physics: the field is taken in the rest geometry, so it is wrong only by the
    tube's rigid turn θ(t): the rotational part turns with the section axis it is read
    on, the translational part is read as V cos θ, an error V θ²/2. The hammer's impulse
    is at most 2 m v (an elastic bounce), so the tube turns at most
    Ω = 6 J/(M L) (an impulse J at the end of a free rod): θ(0.1 s) <= 0.65 rad, an
    error of at most θ²/2 = 0.21 of the rigid signal, i.e. X = 13 dB.
    """
    over = {"render.duration_s": 0.1, "render.tail": "cut", "render.normalize": "none"}
    scene = load_preset("chime-tube", over)
    (hammer,) = scene.hammers
    b = scene.beam
    omega_max = 6 * 2 * hammer.mass_kg * hammer.speed_m_s / (b.mass_kg * b.length_m)
    theta = omega_max * 0.1
    x_db = -20 * math.log10(theta**2 / 2)
    assert x_db > 13.0
    now = _low_band_energy(ra.render(scene).audio)
    monkeypatch.setattr(rigid.RigidBodyField, "applies", staticmethod(lambda scene: False))
    before = _low_band_energy(ra.render(scene).audio)  # today's pickups: the rigid motion in them
    assert 10 * math.log10(before / now) >= x_db
