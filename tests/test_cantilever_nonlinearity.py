"""The planner's cantilever nonlinearity (issue 11, item 3): the inextensible cantilever
law ω/ω₀ = 1 + 0.0194 (a/L)², with the pluck's real amplitude, against a measured
ruler render."""
from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.signal import butter, sosfiltfilt

import reissner_audio as ra
from reissner_audio.engine.planner import excitation_amplitude_m, nonlinear_shift_cents, pluck_overshoot
from reissner_audio.presets.loader import load_preset

FS = 48_000


@pytest.mark.parametrize("omega_t", [0.5, 2.0, 6.41, 20.0])
def test_pluck_overshoot_against_a_direct_integration(omega_t):
    """x'' + x = (1 − cos(π t/T))/2 from rest (ω = 1), then free: the swing after T."""
    T = omega_t
    sol = solve_ivp(lambda t, y: [y[1], 0.5 * (1 - math.cos(math.pi * t / T)) - y[0]], (0, T), [0, 0],
                    rtol=1e-11, atol=1e-13)  # fmt: skip
    x, v = sol.y[:, -1]
    assert pluck_overshoot(omega_t) == pytest.approx(math.hypot(x, v), rel=1e-7)


def _tip_frequency_hz(displacement_m: float) -> tuple[float, object]:
    """Fundamental of the ruler's tip displacement (zero crossings of the 14–28 Hz band, 0.15–0.6 s),
    nonlinear, nearly lossless, on 24 elements (the shift hardly depends on the mesh)."""
    over = {"beam.elements": 24, "render.model": "nonlinear", "render.duration_s": 0.6, "render.tail": "cut", "render.normalize": "none",
            "render.highpass_hz": 0.0, "beam.loss.t60_low_s": 100.0, "beam.loss.t60_high_s": 50.0,
            "excitation[0].displacement_m": displacement_m, "pickup[1].quantity": "displacement"}  # fmt: skip
    x = ra.render("ruler-twang", over).audio[:, 1]  # the tip
    y = sosfiltfilt(butter(4, [14, 28], "bandpass", fs=FS, output="sos"), x)  # the 20 Hz flap alone
    i0, i1 = int(0.15 * FS), int(0.6 * FS)
    z = np.flatnonzero((y[i0 : i1 - 1] < 0) & (y[i0 + 1 : i1] >= 0)) + i0
    tz = (z + -y[z] / (y[z + 1] - y[z])) / FS
    return (len(tz) - 1) / (tz[-1] - tz[0]), load_preset("ruler-twang", over)


def test_cantilever_estimate_against_a_measured_ruler_render():
    """A 4 cm pluck of the 20 cm ruler: the planner's estimate bounds the measured pitch
    rise from above (it must not let a linear model through where the shift is larger)
    and by less than 1.5× (measured 1.79 cents, estimated 2.32: the single-mode,
    first-order law and the ramp's overshoot on the first mode alone); the old (A/L)²
    was 116 cents."""
    f_small, _ = _tip_frequency_hz(0.001)
    f_big, scene = _tip_frequency_hz(0.04)
    measured = 1200 * math.log2(f_big / f_small)
    a = excitation_amplitude_m(scene)
    estimate = nonlinear_shift_cents(scene, a)
    assert measured <= estimate <= 1.5 * measured, (estimate, measured)
    assert 1200 * math.log2(1 + (a / scene.beam.length_m) ** 2) > 10 * measured


def test_the_ruler_twang_needs_no_nonlinear_model():
    """Its 1 cm pluck moves the pitch by about 0.15 cent: within half of 1 cent, so the
    linear model of the same mesh is a candidate for the plan."""
    scene = load_preset("ruler-twang")
    assert nonlinear_shift_cents(scene, excitation_amplitude_m(scene)) < 0.5
