"""What the presets are for (issue 11, items 6 and 7): each new preset's physical fact,
and the sound-design claims (short renders, physical units)."""
from __future__ import annotations

import math

import numpy as np
from scipy.signal import find_peaks

import reissner_audio as ra
import reference_solutions as ref

FS = 48_000
SHORT = {"render.tail": "cut", "render.normalize": "none"}
LOSSLESS = {"beam.loss.t60_low_s": 100.0, "beam.loss.t60_high_s": 50.0}


def _spectrum(x: np.ndarray, pad: int = 1) -> tuple[np.ndarray, np.ndarray]:
    n = pad * len(x)
    return np.fft.rfftfreq(n, 1 / FS), np.abs(np.fft.rfft(x * np.hanning(len(x)), n))


def _level_db(fr, X, f_hz: float, half_width_hz: float = 10.0) -> float:
    w = np.abs(fr - f_hz) <= half_width_hz
    return 20 * math.log10(X[w].max() / X.max())


def test_glockenspiel_struck_off_centre_sounds_three_partials_within_40_db():
    """Free–free bar partials (exact Timoshenko, the thin e3 plane): all three below 5 kHz
    within 40 dB of the strongest at both pickups."""
    r = ra.render("glockenspiel-bar", {**SHORT, "render.duration_s": 0.3})
    a, t = 0.025 * 0.007, 0.007
    nu = 0.33
    f = ref.timoshenko_bending_frequencies("free-free", 3, 0.2, 2700.0, 69e9, 69e9 / (2 * (1 + nu)), a,
                                           0.025 * t**3 / 12, ref.cowper_shear_coefficient("rectangle", nu))
    for c in range(2):
        fr, X = _spectrum(r.audio[:, c])
        assert all(_level_db(fr, X, fk) > -40.0 for fk in f), [_level_db(fr, X, fk) for fk in f]


def test_hammered_string_has_phantom_partials_that_the_linear_string_lacks():
    """The hammered string's axial (bridge) channel: stretching makes the tension vary as
    w'², so the longitudinal motion carries the sums of the transverse partials (Conklin's
    phantoms; Bank & Sujbert 2005): a line at 2 f1 within 20 dB of the channel's peak.
    The linear model of the same mesh has none (more than 100 dB below)."""
    over = {**SHORT, "render.duration_s": 0.3, "pickup[1].direction": [1.0, 0.0, 0.0]}  # the axial part alone
    nl = ra.render("hammered-string", over).audio[:, 1]
    lin = ra.render("hammered-string", {**over, "render.model": "linear"}).audio[:, 1]
    f1 = math.sqrt(600.0 / (7850.0 * math.pi * 0.0005**2)) / (2 * 0.65)  # Mersenne, 240 Hz
    fr, X = _spectrum(nl)
    assert _level_db(fr, X, 2 * f1) > -20.0
    _, Xl = _spectrum(lin)
    assert 20 * math.log10(np.abs(Xl[np.abs(fr - 2 * f1) <= 10]).max() / X.max()) < -100.0


def test_spinning_rod_splits_its_partials_by_the_spin():
    """Struck on its surface at the middle, the free rod spins about its axis at
    Ω = r J/(ρ I_p L) (6.2 turns/s); a vibration that keeps its plane in space, heard on
    the turning section, is f1 (cos Ωt): two lines f1 ± Ω/2π, equal and symmetric about
    the exact Timoshenko f1. Measured here ±5.8 Hz (the split within 10 % of the spin:
    the plane is dragged round by about 0.4 turns/s)."""
    r = ra.render("spinning-rod", {**SHORT, **LOSSLESS, "render.duration_s": 1.0})
    rad, L, J = 0.005, 0.5, 0.03
    spin_hz = rad * J / (7850.0 * math.pi * rad**4 / 2 * L) / (2 * math.pi)
    g = 200e9 / 2.6
    f1 = ref.timoshenko_bending_frequencies("free-free", 1, L, 7850.0, 200e9, g, math.pi * rad**2, math.pi * rad**4 / 4,
                                            ref.cowper_shear_coefficient("circle", 0.3))[0]  # fmt: skip
    fr, X = _spectrum(r.audio[:, 0], pad=8)
    band = np.flatnonzero((fr > f1 - 3 * spin_hz) & (fr < f1 + 3 * spin_hz))
    pk, _ = find_peaks(X[band])
    lo, hi = sorted(band[pk[np.argsort(X[band][pk])[-2:]]])
    assert abs(0.5 * (fr[lo] + fr[hi]) - f1) < 0.5
    assert abs(0.5 * (fr[hi] - fr[lo]) - spin_hz) < 0.1 * spin_hz
    assert abs(20 * math.log10(X[lo] / X[hi])) < 3.0
