"""The predicted level of a folded stiff mode (engine/fold_level.py, docs/theory.md §15.12)
against references the module does not produce: a one-mode filtered leapfrog stepped here
(its own loop, the phase of §15.4 written out), Johnson's Hertzian contact time, the half
sine's and the raised cosine's Fourier transforms, and the measured render of a preset the
level criterion plans below the fold-free K."""
from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from scipy.integrate import trapezoid
from scipy.signal.windows import blackmanharris

import test_preset_tuning as tpt
from _spectra import unpartnered_peaks
import reissner_audio as ra
from reissner_audio.audio.excitation import Hammer, Strike
from reissner_audio.engine import fold_level as fl
from reissner_audio.engine.planner import nonlinear_choice, planar_equivalent

C = 1.1 / 144.0  # the shipped filter: φ = 1/(1 + x/12 + c x²) (§15.4)


def test_a_single_filtered_mode_kicked_by_a_strike_rings_at_the_predicted_level():
    """One mass-normalised mode of true ω = 17.5/Δt (far above Nyquist) on the filtered
    leapfrog (ω̃² = ω²φ), damped at γ, struck by a raised cosine of 0.2 ms: its half-step
    velocity's Blackman–Harris peak over 0.3 s at θ/Δt is J |P(θ/Δt)| /cos(θ/2) × the
    window's decay gain within 0.3 dB."""
    fs, J, T, gamma, window = 48000.0, 2e-3, 2e-4, 15.0, 0.3
    dt = 1.0 / fs
    x_ = (17.5) ** 2
    w2 = x_ / (1.0 + x_ / 12.0 + C * x_ * x_) / dt**2
    theta = math.acos(1.0 - 0.5 * w2 * dt * dt)
    n = int(window * fs)
    t = np.arange(n) * dt
    force = np.where(t < T, J / T * (1.0 - np.cos(2 * math.pi * t / T)), 0.0)
    q, v, vel = 0.0, 0.0, np.zeros(n)
    for i in range(n):
        v = ((1.0 - gamma * dt) * v + dt * (force[i] - w2 * q)) / (1.0 + gamma * dt)
        q += dt * v
        vel[i] = v
    win = blackmanharris(n, sym=False)
    measured = 2.0 * abs(np.sum(win * vel * np.exp(-1j * theta * np.arange(n)))) / win.sum()
    spec = fl.pulse_spectrum(Strike(impulse_ns=J, duration_s=T), np.array([theta / dt]))[0]
    y = 0.5 * theta / dt * T
    assert spec == pytest.approx(abs(math.sin(y) / (y * (1 - (y / math.pi) ** 2))), rel=1e-3)  # the first lobe: exact
    predicted = J * spec / math.cos(0.5 * theta) * fl.window_gain(np.array([gamma]), window)[0]
    assert abs(20 * math.log10(measured / predicted)) < 0.3, (measured, predicted)


def test_the_window_gain_is_the_blackman_harris_integral_of_the_decay():
    n, T = 200001, 0.7
    u = np.arange(n) / (n - 1)
    w = blackmanharris(n)
    for g in (0.0, 1.0, 30.0):
        ref = trapezoid(w * np.exp(-g * T * u), u) / trapezoid(w, u)
        assert fl.window_gain(np.array([g]), T)[0] == pytest.approx(ref, rel=1e-4)


def test_the_hertzian_pulse_is_johnsons_and_a_half_sine_at_exponent_one():
    assert fl.hertz_pulse(1.5)[0] == pytest.approx(3.218, abs=2e-3)  # Johnson, Contact Mechanics §11.4
    assert fl.hertz_pulse(1.0)[0] == pytest.approx(math.pi, rel=1e-6)
    h = Hammer(mass_kg=0.01, speed_m_s=1.0, stiffness=1e8, exponent=1.0)  # linear felt: a half sine of π√(m/k)
    tc = math.pi * math.sqrt(h.mass_kg / h.stiffness)
    w = np.array([0.3, 0.8, 1.7]) * math.pi / tc  # the first lobe (y = ωt_c/2 below π)
    y = 0.5 * w * tc
    exact = np.abs(np.cos(y) / (1 - (2 * y / math.pi) ** 2))
    np.testing.assert_allclose(fl.pulse_spectrum(h, w), exact, rtol=2e-3)
    far = fl.pulse_spectrum(h, np.linspace(3, 40, 200) * math.pi / tc)
    assert np.all(np.diff(far) <= 0) and np.all(far > 0)  # the envelope: no zero, never rising


@pytest.mark.parametrize("name", ["chime-tube"])
def test_a_preset_planned_below_the_fold_free_k_has_no_unpartnered_peak_within_60_db(name):
    """The chime tube, planned at K = 1 by the level criterion (the fold-free K is 2: 95 of
    its in-plane modes above Nyquist sound below 20 kHz at K = 1), 0.3 s of its shipped
    render: no spectral peak below 16 kHz within 60 dB of its loudest partial, at either
    pickup, that is neither an exact Timoshenko partial nor within 5 cents of a peak of the
    same scene on ``lgvi-planar`` (same mesh). The measurement, not the prediction."""
    scheme, k, _ = nonlinear_choice(ra.load_preset(name))
    assert scheme == "lgvi-planar-filtered" and k == 1
    base = {"render.duration_s": 0.3, "render.tail": "cut", "render.normalize": "none"}
    filt = ra.render(name, base)
    assert filt.oversample == 1
    moved = planar_equivalent(ra.load_preset(name, base))
    expl = ra.render(dataclasses.replace(moved, render=dataclasses.replace(moved.render, scheme="lgvi-planar")))
    exact = np.concatenate([tpt.exact_frequencies_hz(moved.beam, fam, 40) for fam in ("bend2", "bend3", "torsion")])
    for ch in range(filt.audio.shape[1]):
        extra = unpartnered_peaks(filt.audio[:, ch], expl.audio[:, ch], filt.sample_rate_hz, exact, -60.0, 5.0, 16000.0)
        assert not extra, (ch, [(round(f), round(db, 1)) for f, db in extra])


def test_without_a_predicted_level_the_plan_is_the_fold_free_k():
    """A pluck (no pulse spectrum here) and a mesh past the dense modes are not predicted:
    the planned K is the fold-free one, not a lower one."""
    pluck = ra.load_preset("ruler-twang")
    assert fl.predicted_folds(pluck, 1) is None and fl.heard_fold_oversample(pluck, 1, 3) == 3
    fine = ra.load_preset("steel-bar", {"beam.elements": 300})
    assert fl.predicted_folds(fine, 1) is None and fl.heard_fold_oversample(fine, 1, 5) == 5
