"""The mean strain chart ½(τ⁻¹ + log) of the discrete Lagrangian (issue 11, item 2): the
pretensioned string's partials converge at fourth order instead of second, and the
elastic forces stay SE(3)-invariant (their spatial wrenches balance: the discrete
momentum map is kept). The time schemes do not step it yet (they refuse it)."""
from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

import reissner_audio as ra
from reissner_audio.errors import ParameterError
from reissner_audio.model._discrete import MEAN, element_forces
from reissner_audio.model.beam import rest_configuration
from reissner_audio.model.lie import cay_s, qmul_s, qrot_s, quat_to_matrix
from reissner_audio.presets.loader import load_preset
from test_preset_tuning import exact_frequencies_hz, family_frequencies_hz


def _string_cents(n: int, chart: str) -> np.ndarray:
    beam = dataclasses.replace(load_preset("steel-string").beam, elements=n, strain_map=chart)
    exact = exact_frequencies_hz(beam, "bend2", 20)
    return 1200 * np.log2(family_frequencies_hz(beam, "bend2")[:20] / exact)


def test_mean_chart_tunes_the_string_at_fourth_order():
    """Against the pinned pretensioned Timoshenko string: Cayley converges at second
    order (partial 10: +29.5 cents at N = 48), the mean chart at fourth (observed order
    >= 3.5 from 48 to 96 elements) and is within 1 cent to the 20th partial at N = 72."""
    cay48, cay96 = _string_cents(48, "cayley")[9], _string_cents(96, "cayley")[9]
    mean48, mean96 = _string_cents(48, "mean")[9], _string_cents(96, "mean")[9]
    assert 1.8 < math.log2(cay48 / cay96) < 2.2
    assert math.log2(mean48 / mean96) > 3.5
    assert np.abs(_string_cents(72, "mean")).max() < 1.0


def test_mean_chart_forces_balance_in_space():
    """A free beam in a random large configuration: the elastic node forces, seen in
    space (Ad*_{H_j⁻¹}), sum to zero wrench — the potential is left-invariant."""
    beam = ra.Beam(0.5, ra.Section.circle(0.005), ra.Material.steel(), elements=8, strain_map="mean")
    q0, r0 = rest_configuration(beam)
    rng = np.random.default_rng(3)
    q, r = q0.copy(), r0.copy()
    for j in range(beam.nodes):
        t = cay_s(*rng.normal(0, 0.3, 3), *rng.normal(0, 0.01, 3))
        q[j] = qmul_s(*q0[j], *t[:4])
        r[j] = r0[j] + np.array(qrot_s(*q0[j], *t[4:]))
    h = beam.spacing_m
    hw = h * beam.node_weights
    out = np.empty((beam.nodes, 6))
    element_forces(q, r, h, 1.0 / hw, beam.stiffness, beam.stress_free_strain, MEAN, out)
    f = out * hw[:, None]
    total = np.zeros(6)
    for j in range(beam.nodes):
        R = quat_to_matrix(q[j])
        total[:3] += R @ f[j, :3] + np.cross(r[j], R @ f[j, 3:])
        total[3:] += R @ f[j, 3:]
    scale = np.abs(f).max() * beam.length_m
    assert np.abs(total).max() < 1e-9 * scale


def test_nonlinear_schemes_refuse_the_mean_chart_and_the_modal_one_plays_it():
    beam = ra.Beam(0.5, ra.Section.circle(0.005), ra.Material.steel(), elements=8, strain_map="mean")
    scene = ra.Scene(beam, [ra.Strike(position_m=0.1)], [ra.Pickup(0.0)], ra.RenderSettings(duration_s=0.01, tail="cut"))
    with pytest.raises(ParameterError) as err:
        ra.Synth(scene).prepare(48_000, 64)
    assert "strain_map" in str(err.value)
    linear = dataclasses.replace(scene, render=ra.RenderSettings(duration_s=0.01, model="linear", tail="cut"))
    assert np.all(np.isfinite(ra.render(linear).audio))
