"""Signal analysis (``reissner_audio.studies.analysis``) on synthetic signals whose answers are
known in closed form: chirps, crossing and gliding partials, sinusoids of given
amplitude, mixtures of known energy, ellipses of known shape."""
from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.signal

from reissner_audio.studies.analysis import (
    backbone,
    difference_db,
    fit_sinusoids,
    instantaneous_frequency,
    orbit_ellipse,
    partial_level_db,
    spectral_peaks,
    spectrum_peaks_db,
    stft_partials,
)
from reissner_audio.errors import ParameterError

FS = 16_000.0


def tone(f_hz, t, amp=1.0, phase=0.0):
    return amp * np.sin(2 * np.pi * f_hz * t + phase)


def glide(f_of_t: np.ndarray, fs: float = FS, amp: float = 1.0) -> np.ndarray:
    """A partial whose instantaneous frequency is ``f_of_t`` (Hz) sample by sample."""
    return amp * np.sin(2 * np.pi * np.cumsum(f_of_t) / fs)


# ------------------------------------------------------------- the existing functions
def test_fit_sinusoids_and_spectral_peaks_keep_their_behaviour():
    t = np.arange(8000) / 48000.0
    x = tone(440.0, t) + 0.3 * tone(1234.5, t, phase=0.4)
    f, a = fit_sinusoids(t, x, [438.0, 1236.0])
    assert np.allclose(f, [440.0, 1234.5], atol=1e-7)
    assert np.allclose(a, [1.0, 0.3], atol=1e-7)
    peaks = spectral_peaks(x, 48000.0, 2)
    assert np.allclose(peaks, [440.0, 1234.5], atol=0.5)


# ---------------------------------------------------------- instantaneous frequency
def test_instantaneous_frequency_of_a_linear_chirp():
    """scipy's linear chirp 800 → 1200 Hz over 1 s: f(t) = 800 + 400 t exactly."""
    t = np.arange(int(FS)) / FS
    x = 0.7 * scipy.signal.chirp(t, 800.0, 1.0, 1200.0)
    tt, f, amp = instantaneous_frequency(x, FS, 1000.0, 800.0)
    assert tt[0] == pytest.approx(8.0 / 800.0, abs=1.0 / FS)  # default trim 8/bandwidth
    assert tt[-1] == pytest.approx(t[-1] - 8.0 / 800.0, abs=1.0 / FS)
    assert np.max(np.abs(f - (800.0 + 400.0 * tt))) < 1.0  # right up to the trimmed ends
    mid = (tt > 0.03) & (tt < 0.97)
    assert np.max(np.abs(f[mid] - (800.0 + 400.0 * tt[mid]))) < 0.05
    assert np.max(np.abs(amp[mid] - 0.7)) < 0.02 * 0.7  # the band's own ripple


def test_instantaneous_frequency_ignores_a_partial_outside_the_band():
    t = np.arange(int(0.5 * FS)) / FS
    x = tone(500.0, t) + tone(2000.0, t)  # as loud, two octaves up
    tt, f, amp = instantaneous_frequency(x, FS, 500.0, 300.0)
    inner = (tt > 0.05) & (tt < tt[-1] - 0.05)
    assert np.max(np.abs(f[inner] - 500.0)) < 0.01
    assert np.max(np.abs(amp[inner] - 1.0)) < 0.01


@pytest.mark.parametrize("kw", [{"f_center_hz": 100.0, "bandwidth_hz": 300.0}, {"f_center_hz": 7900.0, "bandwidth_hz": 400.0},
                                {"f_center_hz": math.nan, "bandwidth_hz": 100.0}, {"f_center_hz": 1000.0, "bandwidth_hz": -1.0}])
def test_instantaneous_frequency_refuses_a_band_outside_the_spectrum(kw):
    with pytest.raises(ParameterError):
        instantaneous_frequency(np.ones(4000), FS, **kw)


# ------------------------------------------------------------------- partial tracks
def test_two_crossing_partials_keep_their_identities():
    """800 → 1600 Hz and 1600 → 800 Hz over 2 s cross at 1 s: each track follows its own
    chirp on both sides of the crossing (within 0.1 Hz), instead of bouncing back."""
    t = np.arange(int(2 * FS)) / FS
    up, down = 800.0 + 400.0 * t, 1600.0 - 400.0 * t
    x = glide(up) + glide(down, amp=0.5)
    for frame_s, hop_s in ((0.1, 0.02), (0.05, 0.01)):
        tr = stft_partials(x, FS, n_partials=4, frame_s=frame_s, hop_s=hop_s)
        long = [k for k in range(tr.n_tracks) if tr.coverage()[k] > 0.5]
        assert len(long) == 2
        matched = set()
        for k in long:
            ok = np.isfinite(tr.freqs_hz[k])
            ts, fk = tr.times_s[ok], tr.freqs_hz[k][ok]
            assert ts.min() < 0.2 and ts.max() > 1.8  # through the crossing
            err_up = np.max(np.abs(fk - (800.0 + 400.0 * ts)))
            err_down = np.max(np.abs(fk - (1600.0 - 400.0 * ts)))
            assert min(err_up, err_down) < 0.1
            matched.add("up" if err_up < err_down else "down")
            level = np.nanmedian(tr.levels_db[k])
            assert level == pytest.approx(0.0 if err_up < err_down else 20 * math.log10(0.5), abs=0.5)
        assert matched == {"up", "down"}


def test_a_gliding_partial_is_one_track_next_to_a_steady_one():
    """A pitch glide f(t) = 200 + 300 e^{−t/0.3} Hz (from 500 Hz to 200 Hz) beside a
    steady 1500 Hz partial: two tracks, each within 0.3 % of its law."""
    t = np.arange(int(1.5 * FS)) / FS
    law = 200.0 + 300.0 * np.exp(-t / 0.3)
    x = glide(law) + tone(1500.0, t, 0.25)
    tr = stft_partials(x, FS, n_partials=4, frame_s=0.04, hop_s=0.005)
    assert tr.n_tracks == 2
    assert np.all(tr.coverage() > 0.99)
    g, s = tr.freqs_hz
    true = 200.0 + 300.0 * np.exp(-tr.times_s / 0.3)
    assert np.max(np.abs(g / true - 1.0)) < 3e-3
    assert np.max(np.abs(s - 1500.0)) < 0.01
    assert np.nanmedian(tr.levels_db[1]) == pytest.approx(20 * math.log10(0.25), abs=0.05)
    assert tr.nearest(1400.0) == 1 and tr.nearest(210.0) == 0


def test_stft_levels_of_known_sinusoids():
    t = np.arange(int(FS)) / FS
    x = tone(440.0, t, 1.0) + tone(1000.0, t, 0.1) + tone(3000.0, t, 0.001)
    tr = stft_partials(x, FS, n_partials=5)
    assert np.allclose(tr.median_hz(), [440.0, 1000.0, 3000.0], atol=0.01)
    assert np.allclose([np.nanmedian(lv) for lv in tr.levels_db], [0.0, -20.0, -60.0], atol=0.05)
    assert len(tr.times_s) == tr.freqs_hz.shape[1]
    quiet = stft_partials(x, FS, n_partials=5, min_level_db=-40.0)  # the −60 dB partial is dropped
    assert np.allclose(quiet.median_hz(), [440.0, 1000.0], atol=0.01)


def test_stft_partials_refuses_bad_input():
    x = np.zeros(1000)
    with pytest.raises(ParameterError):
        stft_partials(x, FS, frame_s=1.0)  # longer than the signal
    with pytest.raises(ParameterError):
        stft_partials(np.array([0.0, np.nan] * 800), FS)
    with pytest.raises(ParameterError):
        stft_partials(np.zeros((100, 2)), FS)
    with pytest.raises(ParameterError):
        stft_partials(x, FS, frame_s=0.01, n_partials=0)


# -------------------------------------------------------------------------- levels
def test_partial_level_of_known_sinusoids():
    t = np.arange(int(0.5 * FS)) / FS
    x = tone(440.0, t, 2.0) + tone(1000.0, t, 0.2) + tone(2500.0, t, 0.02)
    assert partial_level_db(x, FS, 440.0) == pytest.approx(0.0, abs=0.01)
    assert partial_level_db(x, FS, 1000.0) == pytest.approx(-20.0, abs=0.05)
    levels = partial_level_db(x, FS, [1000.0, 2500.0])
    assert levels.shape == (2,) and np.allclose(levels, [-20.0, -40.0], atol=0.05)
    # the power sum of the set: 10 log10(0.1² + 0.01²)
    assert partial_level_db(x, FS, [1000.0, 2500.0], combine="sum") == pytest.approx(10 * math.log10(0.0101), abs=0.05)
    assert partial_level_db(x, FS, 5000.0) < -100.0  # nothing there
    assert partial_level_db(np.zeros(1000), FS, 440.0) == -math.inf


def test_spectrum_peaks_finds_partials_not_side_lobes():
    t = np.arange(int(0.5 * FS)) / FS
    x = tone(440.0, t) + tone(1000.0, t, 0.001)
    f, lv = spectrum_peaks_db(x, FS, floor_db=-85.0)
    assert np.allclose(f, [440.0, 1000.0], atol=0.05)
    assert np.allclose(lv, [0.0, -60.0], atol=0.05)


def test_difference_db_of_known_mixtures():
    rng = np.random.default_rng(1)
    b = rng.standard_normal(20_000)
    c = rng.standard_normal(20_000)
    c -= (c @ b) / (b @ b) * b  # orthogonal to b
    c *= np.linalg.norm(b) / np.linalg.norm(c)  # with the energy of b
    assert difference_db(b + 0.1 * c, b) == pytest.approx(-20.0, abs=1e-9)
    assert difference_db(b + 1e-3 * c, b) == pytest.approx(-60.0, abs=1e-9)
    assert difference_db(1.1 * b, b) == pytest.approx(-20.0, abs=1e-9)
    assert difference_db(np.zeros_like(b), b) == pytest.approx(0.0, abs=1e-12)
    assert difference_db(2 * b, b) == pytest.approx(0.0, abs=1e-12)
    assert difference_db(b, b) == -math.inf
    assert difference_db(5 * (b + 0.1 * c), 5 * b) == pytest.approx(-20.0, abs=1e-9)  # scale-free
    two = np.stack([b, -b], axis=1)  # any shape
    assert difference_db(1.01 * two, two) == pytest.approx(-40.0, abs=1e-9)
    with pytest.raises(ParameterError):
        difference_db(b, np.zeros_like(b))
    with pytest.raises(ParameterError):
        difference_db(b[:-1], b)


# ------------------------------------------------------------------------- backbone
def test_backbone_of_a_hardening_oscillator():
    """Renders of a mode at f(a) = 100 (1 + 0.2 a²) Hz, decaying, with a fixed partial
    at 730 Hz beside it: the frequencies and the amplitudes come back."""
    t = np.arange(int(0.5 * FS)) / FS
    amps = [2.0, 0.01, 1.0, 0.3]  # any order
    sig = [a * np.exp(-t) * np.sin(2 * np.pi * 100 * (1 + 0.2 * a * a) * t) + 0.5 * tone(730.0, t) for a in amps]
    f, a = backbone(amps, sig, FS, 100.0, n_periods=10)
    assert np.allclose(f, [100 * (1 + 0.2 * x * x) for x in amps], rtol=1e-4)
    # mean amplitude over the window of 10 periods of e^{-t}: a (1 − e^{−T})/T on average
    T = np.array([10 / (100 * (1 + 0.2 * x * x)) for x in amps])
    assert np.allclose(a, np.array(amps) * (1 - np.exp(-T)) / T, rtol=0.03)


def test_backbone_follows_a_large_shift_by_continuation():
    """The mode climbs from 100 to 190 Hz (1100 cents): beyond one search window, but
    reached step by step from the weaker renders."""
    t = np.arange(int(0.5 * FS)) / FS
    amps = [0.1, 1.0, 2.0, 3.0]
    laws = [100 * (1 + 0.1 * a * a) for a in amps]
    sig = [a * tone(f, t) for a, f in zip(amps, laws)]
    f, _ = backbone(amps, sig, FS, 100.0)  # steps of 120 to 530 cents, each inside ± 700
    assert np.allclose(f, laws, rtol=1e-4)
    f2, _ = backbone(amps, sig, FS, [98.0, 112.0, 135.0, 185.0], search_cents=200.0)  # one guess each
    assert np.allclose(f2, laws, rtol=1e-4)


def test_backbone_refuses_bad_input():
    x = np.sin(np.arange(4000) / 10)
    with pytest.raises(ParameterError):
        backbone([1.0], [x, x], FS, 100.0)
    with pytest.raises(ParameterError):
        backbone([1.0, -1.0], [x, x], FS, 100.0)
    with pytest.raises(ParameterError):
        backbone([1.0], [x], FS, 100.0, t_start_s=-1.0)


# ------------------------------------------------------------------------ ellipses
def test_orbit_ellipse_of_a_rotated_ellipse():
    t = np.arange(int(FS)) / FS
    th = math.radians(35.0)
    a, b = 3.0, 1.2
    u, v = a * np.cos(2 * np.pi * 20 * t), b * np.sin(2 * np.pi * 20 * t)
    y, z = u * math.cos(th) - v * math.sin(th), u * math.sin(th) + v * math.cos(th)
    ts, ang, ratio, major = orbit_ellipse(y, z, FS, 1 / 20)
    assert len(ts) == 20
    assert np.allclose(ang, 35.0, atol=1e-6)
    assert np.allclose(ratio, b / a, atol=1e-6)
    assert np.allclose(major, a, atol=1e-6)
