"""Tests of the floored filter of ``"lgvi-filtered"`` (docs/theory.md §15.11):
``φ(y) = (1 + a y)/(1 + b y + c y²)``, ``b − a = β``, ``a/c`` = the floor of ``x φ(x)``.

References the code does not produce: ``Y = Δt² (C/h) B M⁻¹ Bᵀ`` formed densely from the
linear model's mass matrix and the rational function applied by a dense solve; the
coefficients' properties read off a dense grid and a series; the closed-form phase
``arccos(1 − xφ(x)/2)`` of the §5 modes, exact Timoshenko to pick the bending ones. Its
momentum and its linearised invariant are tested in tests/test_filtered.py with the
shipped filter's.
"""
from __future__ import annotations

import math

import numpy as np
import pytest

import reference_solutions as ref
import reissner_audio as ra
from reissner_audio.schemes.filtered import (
    MAX_FILTERED_X, FilteredLieGroupScheme, _filter_stresses, floor_coefficients, strain_jacobian,
)  # fmt: skip
from reissner_audio.studies.analysis import fit_sinusoids
from _schemes import ring_bump

STEEL = ra.Material.steel()
DT = 1.0 / 48000.0


def bar(n=24, **kw) -> ra.Beam:
    return ra.Beam(0.5, ra.Section.circle(0.005), STEEL, elements=n, **kw)


ROD = ra.Beam(0.4, ra.Section.circle(0.003), STEEL, elements=40, boundary=ra.Boundary("clamped", "free"))
CURVED = ra.Beam(0.5, ra.Section.rectangle(0.012, 0.004), STEEL, elements=12,
                 boundary=ra.Boundary("clamped", "pinned"), curvature_per_m=(0.5, 1.0, -2.0))  # fmt: skip


def gain(x, a, b, c):
    return (1.0 + a * x) / (1.0 + b * x + c * x * x)


@pytest.mark.parametrize("floor, beta", [(0.5, None), (1.0, None), (2.0, None), (2.0, 0.094), (3.5, 0.07)])
def test_floor_coefficients_keep_the_margin_the_series_and_the_floor(floor, beta):
    """``max x φ(x)`` is the shipped margin 3.874 (dense grid), ``x φ(x) → floor`` for a
    stiff mode, and ``φ(y) = 1 − β y + O(y²)`` (the filter's warp of the resolved partials)."""
    a, b, c = floor_coefficients(beta, floor)
    x = np.logspace(-4, 7, 400001)
    p = x * gain(x, a, b, c)
    assert p.max() == pytest.approx(MAX_FILTERED_X, rel=1e-6) and p.max() <= MAX_FILTERED_X * (1 + 1e-9)
    assert 1e9 * gain(1e9, a, b, c) == pytest.approx(floor, rel=1e-6)
    y = 1e-6
    assert (gain(y, a, b, c) - 1.0) / y == pytest.approx(-(1 / 12 if beta is None else beta), rel=1e-4)


@pytest.mark.parametrize("beam, floor", [(bar(12), 2.0), (CURVED, 1.0), (ROD, 1.5)], ids=["straight", "curved", "clamped"])
def test_floored_kernel_is_the_rational_function_of_Y(beam, floor):
    """The kernel's solve plus its numerator sweep equals ``(I + bY + cY²)⁻¹ (I + aY) σ``
    with ``Y`` formed densely, to round-off."""
    s = FilteredLieGroupScheme(beam, DT, filter_floor=floor)
    a, b, c = floor_coefficients(None, floor)
    lm = ra.linear_model(beam)
    B = strain_jacobian(beam)[:, lm.free_dofs]
    ch = np.tile(beam.stiffness / beam.spacing_m, beam.elements)
    M = lm.mass_matrix[np.ix_(lm.free_dofs, lm.free_dofs)]
    Y = DT * DT * ch[:, None] * (B @ np.linalg.solve(M, B.T))
    sigma = np.random.default_rng(5).normal(size=(beam.elements, 6)) * beam.stiffness * 1e-4
    eye = np.eye(len(ch))
    want = np.linalg.solve(eye + b * Y + c * Y @ Y, (eye + a * Y) @ sigma.ravel())
    plain = np.linalg.solve(eye + Y / 12 + 1.1 / 144 * Y @ Y, sigma.ravel())
    work = np.zeros((12, beam.nodes))
    work[:6, :-1] = sigma.T  # unit stiffness, no ε0: the "strains" in rows 0–5 are the stresses
    _filter_stresses(work, np.ones(6), np.zeros(6), *s._filter)
    got = work[6:, :-1].T.ravel()
    assert np.abs(got - want).max() < 1e-12 * np.abs(want).max()
    assert np.abs(plain - want).max() > 1e-3 * np.abs(want).max()  # it is another filter (the test can fail)


def test_floored_partials_ring_at_their_closed_form_phase():
    """Small amplitude, a step of two samples at 48 kHz: each of the seven bending partials
    below 5 kHz of the free bar rings at ``arccos(1 − xφ(x)/2)/Δt`` of its §5 mode with the
    floored φ (to 0.06 cent); the shipped filter's phase is off by more at the top two."""
    floor = 2.0
    beam = bar(24)
    a, b, c = floor_coefficients(None, floor)
    sec = ra.Section.circle(0.005)
    exact = np.asarray(ref.timoshenko_bending_frequencies(
        "free-free", 10, 0.5, STEEL.density_kg_m3, STEEL.young_pa, STEEL.shear_modulus_pa,
        sec.area_m2, sec.second_moments_m4[1], sec.shear_coefficient(STEEL.poisson),
    ))  # fmt: skip
    fa = ra.linear_model(beam).frequencies_hz
    f_lin = np.array([fa[np.argmin(np.abs(fa - e))] for e in exact])  # the bending modes (ten fitted, seven kept)
    dt = 2 * DT  # a long step, so that the two filters' phases differ clearly
    s = FilteredLieGroupScheme(beam, dt, filter_floor=floor)
    n = 4800
    ringing = ring_bump(s, 1e-4, 0.03, 0.03, 0, n)
    z2 = (2 * math.pi * f_lin * dt) ** 2
    pred = np.arccos(1 - 0.5 * z2 * gain(z2, a, b, c)) / (2 * math.pi * dt)
    shipped = np.arccos(1 - 0.5 * z2 / (1 + z2 / 12 + 1.1 / 144 * z2 * z2)) / (2 * math.pi * dt)
    f, _ = fit_sinusoids(np.arange(1, n + 1) * dt, ringing, pred)
    assert exact[6] < 5000 < exact[7]
    assert np.abs(1200 * np.log2(f / pred))[:7].max() < 0.06
    assert np.abs(1200 * np.log2(shipped / pred))[5:7].min() > 0.5


@pytest.mark.parametrize("bad", [-0.1, 4.0, float("nan"), "1"])
def test_a_floor_out_of_range_is_refused(bad):
    with pytest.raises(ra.ParameterError, match="filter_floor"):
        FilteredLieGroupScheme(bar(8), DT, filter_floor=bad)
