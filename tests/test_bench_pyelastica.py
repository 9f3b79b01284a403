"""The set-up behind ``benchmarks/bench_pyelastica.py``: the estimator and both models.

The estimator is checked on our scheme against the eigenfrequencies of the same
discretisation (which it must recover, whatever the discretisation error); the
PyElastica model against the exact Timoshenko partials of its own shear coefficient
(skipped without PyElastica).
"""
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

import reissner_audio as ra

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
import _pyelastica_model as pm  # noqa: E402


@pytest.fixture(scope="module")
def scene():
    return pm.reference_scene()


def test_initial_velocity_carries_no_rigid_motion():
    s = np.linspace(0.0, 0.5, 17)
    v = pm.initial_velocity_y(s, 0.5)
    w = np.ones_like(s)
    w[0] = w[-1] = 0.5
    assert abs(np.sum(w * v)) < 1e-15 and abs(np.sum(w * v * (s - 0.25))) < 1e-15
    assert np.abs(v).max() > 0.5 * pm.V_PEAK_M_S


def test_estimator_recovers_the_discrete_partials(scene):
    beam = replace(scene.beam, elements=16)
    dt = ra.SCHEMES["lgvi-planar"].default_step_s(beam)
    t, y, _, _ = pm.run_ours(beam, "lgvi-planar", dt, 0.03)
    lm = ra.linear_model(beam).modes_of("bend2")[:4]
    f = pm.measure_partials(t, y, lm)
    # the explicit scheme's leapfrog warping ω → (2/Δt) asin(ωΔt/2) (0.17 cent at 1.6 kHz)
    warped = np.arcsin(np.pi * lm * dt) / (np.pi * dt)
    assert np.max(np.abs(pm.cents(f, warped))) < 0.05


def test_pyelastica_rings_at_the_timoshenko_partials(scene):
    pytest.importorskip("elastica")
    beam = scene.beam
    k = pm.pyelastica_shear_coefficient(beam)
    assert 0.8 < k <= 1.0
    ref = pm.exact_partials_hz(beam, k, 2)
    errs = []
    for n in (16, 32):
        t, y, _, _ = pm.run_pyelastica(beam, n, 1.2e-6, 0.03)
        assert np.all(np.isfinite(y)) and 1e-7 < np.abs(y).max() < 1e-4  # small: linear regime
        errs.append(np.abs(pm.cents(pm.measure_partials(t, y, ref), ref)))
    assert errs[1][0] < 17.0  # fundamental within 1 % at n_elem = 32
    ratio = errs[0] / errs[1]
    assert np.all((ratio > 2.5) & (ratio < 6.5))  # second-order convergence to the exact partials
