"""The variational step change of ``lgvi-planar-filtered`` (schemes/substeps.py,
docs/theory.md §15.8–15.9): its node forces against the 3D scheme's on the same state, the
hand-over against the 3D hand-over of the same state (the 3D one is tested on its own,
tests/test_filtered_substeps.py), the linear momentum against a strike's impulse (a
reference the scheme did not produce), a spinning rod's momenta, second order, and the
refusals."""
import numpy as np
import pytest

import reissner_audio as ra
from reissner_audio.errors import ParameterError
from reissner_audio.model.beam import Beam, Material, Section
from reissner_audio.schemes.filtered import FilteredLieGroupScheme
from reissner_audio.schemes.lgvi import LieGroupScheme
from reissner_audio.schemes.planar_filtered import PlanarFilteredScheme
from reissner_audio.schemes.substeps import change_step, node_forces
from _schemes import assert_momenta_kept, strike

FS = 48000.0
LOSSES = ra.Losses(t60_low_s=0.5, freq_low_hz=200.0, t60_high_s=0.05, freq_high_hz=5000.0)


def _rod(elements=16, **kw):
    return Beam(0.4, Section.rectangle(0.02, 0.004), Material.steel(), elements, **kw)


def _struck_pair(beam, k_a, k_b):
    """A planar rod struck at ``k_a`` steps per sample (then 1 ms), its 3D twin in the same
    state, and the two schemes at ``k_b`` to hand them to."""
    a = PlanarFilteredScheme(beam, 1.0 / (k_a * FS))
    impulse = strike(beam, a, int(2e-3 * k_a * FS), direction=(0.0, 1.0, 0.0))  # in the plane
    a3 = FilteredLieGroupScheme(beam, a.dt_s)
    a3.set_state(a.get_state())
    a3.ham_state[:] = a.ham_state
    return a, a3, PlanarFilteredScheme(beam, 1.0 / (k_b * FS)), FilteredLieGroupScheme(beam, 1.0 / (k_b * FS)), impulse


@pytest.mark.parametrize("strain_map", ["cayley", "exp"])
def test_the_planar_node_forces_are_the_3d_schemes_on_the_same_state(strain_map):
    beam = _rod(12, strain_map=strain_map, losses=LOSSES, curvature_per_m=(0.0, 0.0, 1.0))
    p = PlanarFilteredScheme(beam, 1.0 / (4 * FS))  # (K = 2 is refused: these losses' Jury)
    rng = np.random.default_rng(3)
    q = p.q
    q[:, 3] += 0.02 * rng.normal(size=beam.nodes)
    r = p.r
    r[:, :2] += 1e-4 * rng.normal(size=(beam.nodes, 2))
    p.set_configuration(q, r)
    s3 = FilteredLieGroupScheme(beam, p.dt_s, check_stability=False)  # (its torsion: the reference is not stepped)
    s3.set_configuration(p.q, p.r)
    assert p._kv_over_dt > 0.0
    prev = s3.strain_prev * 0.999  # a Kelvin-Voigt rate
    own_prev = p.strain_prev.copy()
    want = node_forces(s3, prev)
    got = node_forces(p, prev)
    assert np.abs(want).max() > 0
    assert np.abs(got - want).max() <= 1e-12 * np.abs(want).max(), np.abs(got - want).max() / np.abs(want).max()
    assert np.array_equal(p.strain_prev, own_prev)  # the scheme's own previous strains untouched (the sweep moves a copy)


@pytest.mark.parametrize("k_a, k_b", [(2, 4), (6, 12), (4, 3)])
def test_the_planar_hand_over_is_the_3d_one_and_keeps_the_impulse(k_a, k_b):
    beam = _rod()
    a, a3, b, b3, impulse = _struck_pair(beam, k_a, k_b)
    change_step(a, b)
    change_step(a3, b3)
    scale = np.abs(b3.xi).max()
    assert scale > 0 and np.abs(b.xi - b3.xi).max() <= 1e-12 * scale
    assert np.array_equal(b.q, b3.q) and np.array_equal(b.r, b3.r) and b.step_count == b3.step_count
    norm = np.linalg.norm(impulse)
    assert np.abs(b.diagnostics().linear_momentum - impulse).max() <= 1e-9 * norm
    b.advance(480)  # and on at the new step, back, and on
    change_step(b, a)
    a.advance(480)
    assert np.abs(a.diagnostics().linear_momentum - impulse).max() <= 1e-9 * norm


def test_a_spinning_planar_rod_keeps_its_momenta_through_changes_of_step():
    beam = _rod()
    lo, hi = PlanarFilteredScheme(beam, 1.0 / (2 * FS)), PlanarFilteredScheme(beam, 1.0 / (8 * FS))
    xi = np.zeros((beam.nodes, 6))
    xi[:, 2] = 300.0  # spin about z (rad/s) ...
    xi[:, 4] = 0.5  # ... and drift across the rod (m/s)
    assert_momenta_kept(lo, hi, xi, 300.0, least_miss=1e-7)


def test_a_planar_step_change_is_second_order():
    """A pinned–pinned strip swinging in about its first mode (the instrument's strip),
    handed from K = 2 to K = 8 after 250 frames, then 240 frames on: it is no further from
    the run at K = 8 throughout than the run at K = 2 throughout is (measured 2.9e-9 against
    4.6e-9 of a 1.3e-5 m swing). A hand-over that kept ξ (the state copied) is a
    first-order error: 2.4e-8."""
    scene = ra.load_preset("pinned-strip", {"beam.elements": 16})
    beam = scene.beam
    x = np.linspace(0.0, 1.0, beam.nodes)
    xi = np.zeros((beam.nodes, 6))
    xi[:, 4] = 0.05 * np.sin(np.pi * x)
    runs = {}
    for k in (2, 8):
        s = PlanarFilteredScheme(beam, 1.0 / (k * FS))
        s.set_velocity(xi)
        s.advance(250 * k)
        runs[k] = s
    switched = PlanarFilteredScheme(beam, 1.0 / (8 * FS))
    change_step(runs[2], switched)
    for k, s in runs.items():
        s.advance(240 * k)
    switched.advance(240 * 8)
    ref = runs[8].r[:, 1]
    own = np.abs(runs[2].r[:, 1] - ref).max()  # the K = 2 run against K = 8: the steps' own difference
    assert 0 < own < 1e-3 * np.abs(ref).max()
    assert np.abs(switched.r[:, 1] - ref).max() <= own


def test_a_change_to_a_scheme_of_another_kind_is_refused_and_changes_nothing():
    """planar to 3D, 3D to planar, filtered to unfiltered: refused before the destination is touched."""
    beam = _rod()
    p, s3 = PlanarFilteredScheme(beam, 1.0 / FS), FilteredLieGroupScheme(beam, 1.0 / (8 * FS))
    plain = LieGroupScheme(beam, 1.0 / (8 * FS))
    for src, dst in ((p, s3), (s3, PlanarFilteredScheme(beam, 1.0 / FS)), (s3, plain)):
        before = dst.get_state()
        with pytest.raises(ParameterError, match="dst"):
            change_step(src, dst)
        assert all(np.array_equal(before[k], v) for k, v in dst.get_state().items())
