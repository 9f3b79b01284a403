"""The mean strain chart ½(τ⁻¹ + log) of the discrete Lagrangian (issue 11, item 2): the
pretensioned string's partials converge at fourth order instead of second, and the
elastic forces stay SE(3)-invariant (their spatial wrenches balance: the discrete
momentum map is kept). ``lgvi``, ``lgvi-planar`` and the linear/modal model step it;
``intrinsic`` refuses it (tests/test_mean4.py: the curvature-coupled "mean4")."""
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
    """Against the pinned pretensioned Timoshenko string, partial 10 (2.4 kHz): Cayley
    converges at second order (+65.9 and +16.7 cents at N = 32 and 64), the mean chart at
    fourth (+1.83 and +0.11: observed order above 3.5). The shipped strings (48 elements, "mean6")
    are checked by test_preset_tuning."""
    cay32, cay64 = _string_cents(32, "cayley")[9], _string_cents(64, "cayley")[9]
    mean32, mean64 = _string_cents(32, "mean")[9], _string_cents(64, "mean")[9]
    assert 1.8 < math.log2(cay32 / cay64) < 2.2
    assert math.log2(mean32 / mean64) > 3.5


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


def test_lgvi_with_the_mean_chart_keeps_the_spatial_momentum_at_large_amplitude():
    """The discrete Noether theorem with the mean chart: a free beam bent and twisted
    through tens of degrees keeps its spatial momentum to 1e-11 over 3000 steps."""
    from test_lgvi_physics import large_rotation_state
    from reissner_audio.schemes.lgvi import LieGroupScheme

    beam = ra.Beam(0.5, ra.Section.circle(0.005), ra.Material.steel(), elements=16, strain_map="mean")
    s = LieGroupScheme(beam, LieGroupScheme.default_step_s(beam))
    q, r, v = large_rotation_state(beam, seed=2)
    s.set_configuration(q, r)
    s.set_velocity(v)
    d0 = s.diagnostics()
    for _ in range(3):
        s.advance(1000)
        d = s.diagnostics()
        for p0, p in ((d0.angular_momentum, d.angular_momentum), (d0.linear_momentum, d.linear_momentum)):
            assert np.linalg.norm(p - p0) < 1e-11 * np.linalg.norm(p0)
    turned = 2 * np.degrees(np.arccos(np.clip(np.abs(np.sum(s.q * q, axis=1)), 0, 1))).max()
    assert turned > 10.0


@pytest.mark.parametrize("chart", ["mean", "mean4", "mean6"])
def test_the_planar_scheme_steps_the_mean_chart_as_lgvi_does_and_intrinsic_refuses_it(chart):
    """The string's pluck (planar after its turn) on lgvi-planar and on lgvi, same step:
    the same signal to round-off; the intrinsic scheme has no mean chart. Every mean
    chart ("mean4", "mean6": with the curvature coupling; "mean6" ships)."""
    over = {"beam.elements": 16, "beam.strain_map": chart, "render.duration_s": 0.01, "render.tail": "cut",
            "render.normalize": "none"}  # fmt: skip
    planar = ra.render("steel-string", over)
    full = ra.render("steel-string", {**over, "render.scheme": "lgvi", "render.oversample": planar.oversample})
    assert planar.scheme == "lgvi-planar" and load_preset("steel-string").beam.strain_map == "mean6"
    assert np.abs(planar.audio - full.audio).max() < 1e-9 * np.abs(full.audio).max()
    with pytest.raises(ParameterError) as err:
        ra.render("steel-string", {**over, "render.scheme": "intrinsic"})
    assert "strain_map" in str(err.value)
