"""The variational step change of ``lgvi-filtered`` (schemes/substeps.py, docs/theory.md §15.8):
the spatial momentum through a change of step, against the impulse the strike gave
(a reference the scheme did not produce) and against a spinning rod's own momentum, where
a hand-over that kept the velocity instead of the discrete Legendre transform is off by
``¼ (Δt_b² − Δt_a²)|ω|²`` of it."""
import numpy as np
import pytest

import reissner_audio as ra
from reissner_audio.engine.rigid import excitation_load_map
from reissner_audio.errors import ParameterError
from reissner_audio.model.beam import Beam, Material, Section
from reissner_audio.schemes.filtered import FilteredLieGroupScheme
from reissner_audio.schemes.substeps import HandOverScratch, change_step

from _schemes import assert_momenta_kept, strike

FS = 48000.0


def _rod(elements=16, boundary=None):
    beam = Beam(0.4, Section.circle(0.003), Material.steel(), elements)
    return beam if boundary is None else Beam(0.4, Section.circle(0.003), Material.steel(), elements, boundary=boundary)


def _pair(beam, k_high=2, k_low=1):
    return FilteredLieGroupScheme(beam, 1.0 / (k_high * FS)), FilteredLieGroupScheme(beam, 1.0 / (k_low * FS))


def test_the_linear_momentum_is_the_impulse_through_changes_of_step():
    beam = _rod()
    hi, lo = _pair(beam)
    impulse = strike(beam, hi, int(2e-3 * 2 * FS))  # the strike, then 1 ms at K = 2
    scale = np.linalg.norm(impulse)
    change_step(hi, lo)
    assert np.abs(lo.diagnostics().linear_momentum - impulse).max() <= 1e-9 * scale
    lo.advance(480)
    change_step(lo, hi)
    hi.advance(960)
    change_step(hi, lo)
    lo.advance(480)
    assert np.abs(lo.diagnostics().linear_momentum - impulse).max() <= 1e-9 * scale


def test_a_spinning_rod_keeps_its_momentum_through_changes_of_step():
    beam = _rod()
    hi, lo = _pair(beam)
    xi = np.zeros((beam.nodes, 6))
    xi[:, 0] = 300.0  # spin about the axis (rad/s) ...
    xi[:, 4] = 0.5  # ... and drift across it (m/s)
    assert_momenta_kept(hi, lo, xi, 300.0, least_miss=1e-6)


@pytest.mark.parametrize("strain_map", ["cayley", "exp"])
def test_the_hand_overs_node_forces_are_those_of_a_dense_filter_solve(strain_map):
    """``node_forces`` (the step's banded factor) against a dense solve over all 6N
    stresses, ``σ̃ = S A⁻¹ S⁻¹ σ`` with the Kelvin–Voigt rate, summed into node forces
    here, on a lossy rod with a stress-free curvature, bent and twisted at random (set,
    not stepped: no step kernel compiled for the exp chart), to 1e-12."""
    import scipy.linalg

    from reissner_audio.model._rows import element_strains
    from reissner_audio.model.lie import dcayinvT_pair_s, dexpinvT_pair_s
    from reissner_audio.schemes.filtered import filter_operator
    from reissner_audio.schemes.substeps import node_forces

    losses = ra.Losses(t60_low_s=0.5, freq_low_hz=200.0, t60_high_s=0.05, freq_high_hz=5000.0)
    beam = Beam(0.4, Section.circle(0.003), Material.steel(), 12, strain_map=strain_map, losses=losses,
                curvature_per_m=(0.3, 0.0, 1.0))  # fmt: skip
    s = FilteredLieGroupScheme(beam, 1.0 / FS)
    rng = np.random.default_rng(11)
    s.set_configuration(s.q + 0.02 * rng.normal(size=s.q.shape), s.r + 1e-4 * rng.normal(size=s.r.shape))
    assert s._kv_over_dt > 0.0
    prev = s.strain_prev * 0.999  # a Kelvin-Voigt rate
    he = element_strains(s.q, s.r, beam.strain_map_code)
    kv = s._kv_over_dt
    sigma = (beam.stiffness / beam.spacing_m) * ((1.0 + kv) * he - kv * prev) - beam.stiffness * beam.stress_free_strain
    A, sc = filter_operator(beam, 1.0 / FS)
    filtered = (sc * scipy.linalg.solve(A, sigma.ravel() / sc, assume_a="pos")).reshape(-1, 6)
    pair = dexpinvT_pair_s if strain_map == "exp" else dcayinvT_pair_s
    want = np.zeros((beam.nodes, 6))
    for j in range(beam.elements):
        f, g = pair(*he[j], *filtered[j])
        want[j] += f
        want[j + 1] -= g
    got = node_forces(s, prev)
    assert np.abs(got - want).max() <= 1e-12 * np.abs(want).max(), np.abs(got - want).max() / np.abs(want).max()


def test_a_change_to_the_same_step_is_the_step_itself():
    """Δt_a = Δt_b: the Legendre transforms agree, the hand-over changes nothing, and the
    run goes on as if it had not been handed over (a clamped–free rod, with losses)."""
    beam = ra.load_preset("whirling-rod", {"beam.elements": 16}).beam
    a, b = _pair(beam, 2, 2)
    ref = FilteredLieGroupScheme(beam, a.dt_s)
    xi = np.zeros((beam.nodes, 6))
    xi[1:, 4] = np.linspace(0.0, 0.3, beam.nodes - 1)
    for s in (a, ref):
        s.set_velocity(xi)
        s.advance(200)
    change_step(a, b)
    assert np.abs(b.xi - a.xi).max() <= 1e-12 * np.abs(a.xi).max()
    b.advance(300)
    ref.advance(300)
    assert np.abs(b.r - ref.r).max() <= 1e-12 * beam.length_m


def _longer_rod():
    """A rod of the same mesh, 0.5 m long: another beam (an equal one is handed over to, engine/restrike.py)."""
    return Beam(0.5, Section.circle(0.003), Material.steel(), 16)


def test_a_step_change_between_two_beams_is_refused():
    hi = FilteredLieGroupScheme(_rod(), 1.0 / FS)
    other = FilteredLieGroupScheme(_longer_rod(), 1.0 / FS)
    before = other.xi.copy()
    with pytest.raises(ParameterError, match="dst.beam"):
        change_step(hi, other)
    assert np.array_equal(other.xi, before)


def test_a_step_change_with_another_beams_scratch_is_refused_and_changes_nothing():
    beam = _rod()
    hi, lo = _pair(beam)
    strike(beam, hi, 96)  # (moving: a hand-over would change lo)
    scratch = HandOverScratch(_longer_rod())
    before, arrays = lo.state(), [a.copy() for a in (scratch.strains, scratch.prev, scratch.work, scratch.forces)]
    with pytest.raises(ParameterError, match="scratch"):
        change_step(hi, lo, scratch)
    assert all(np.array_equal(v, before[k]) for k, v in lo.state().items())
    assert all(np.array_equal(a, b) for a, b in zip(arrays, (scratch.strains, scratch.prev, scratch.work, scratch.forces)))


def test_a_step_change_is_second_order():
    """A clamped–free rod swinging in about its first mode, handed from K = 2 to K = 1,
    stays on the K = 2 run's path to the two steps' own difference (measured 1.7e-5 of
    the swing after 5 ms); a hand-over without the two half forces of the discrete
    Legendre transforms shifts the velocity by ½(Δt_b − Δt_a) of an acceleration, a
    first-order error (measured 6.3e-4)."""
    beam = ra.load_preset("whirling-rod", {"beam.elements": 16}).beam
    hi, lo = _pair(beam)
    ref = FilteredLieGroupScheme(beam, hi.dt_s)
    xi = np.zeros((beam.nodes, 6))
    xi[:, 4] = 0.05 * np.linspace(0.0, 1.0, beam.nodes) ** 2
    for s in (hi, ref):
        s.set_velocity(xi)
        s.advance(481)
    change_step(hi, lo)
    lo.advance(240)
    ref.advance(480)
    assert np.abs(lo.r[:, 1] - ref.r[:, 1]).max() <= 1e-4 * np.abs(ref.r[:, 1]).max()


def test_whirling_rod_at_the_pilots_step_stays_bounded_and_loses_energy_over_its_2_5_s():
    """The rod as shipped at the step its pilot picks (K = 2; at K = 1 it blows up, §15.8):
    over the preset's 2.5 s, no blow-up, the hidden stiff strain stays below 1 %, and with
    the losses on and no load after the strikes the energy falls from every 0.1 s reading
    to the next (a dissipative system: the reference the scheme did not produce)."""
    from reissner_audio.engine.planner import filtered_oversample

    scene = ra.load_preset("whirling-rod")
    k = filtered_oversample(scene, 1)
    assert k == 2
    s = FilteredLieGroupScheme(scene.beam, 1.0 / (k * FS))
    s.set_loads(excitation_load_map(scene.beam, scene.loads))
    n = int(round(0.1 * k * FS))
    energy, ratio = [], []
    for c in range(25):
        sig = np.zeros((len(scene.loads), n))
        for i, e in enumerate(scene.loads):
            e.fill(c * n, s.dt_s, sig[i])
        s.advance(n, sig)
        energy.append(s.diagnostics().energy_j)
        ratio.append(s.hidden_potential_ratio())
    assert np.all(np.isfinite(s.xi))
    assert max(ratio) < 1.01, max(ratio)
    assert np.all(np.diff(energy) < 0.0), np.round(energy, 5)


def test_the_whirling_rod_handed_to_one_step_per_sample_is_in_tune():
    """At small amplitude (the preset's strikes × 1e-3, lossless) the rod struck at K = 2
    and handed to K = 1 5 ms after its strikes: its partials below 5 kHz, fitted over
    0.15 s after the switch, within the 1-cent tolerance of exact clamped–free Timoshenko
    (tests/reference_solutions.py)."""
    from reissner_audio.studies.analysis import fit_sinusoids
    from test_planner_filtered import cents, exact_partials, quiet

    scene = quiet(ra.load_preset("whirling-rod"))
    beam = scene.beam
    hi, lo = _pair(beam)
    hi.set_loads(excitation_load_map(beam, scene.loads))
    switch = max(e.end_s for e in scene.excitations) + 5e-3
    n = int(round(switch * 2 * FS))
    sig = np.zeros((len(scene.loads), n))
    for i, e in enumerate(scene.loads):
        e.fill(0, hi.dt_s, sig[i])
    hi.advance(n, sig)
    change_step(hi, lo)
    lo.set_recording([beam.elements])
    m = int(0.15 * FS)
    rec = np.zeros((m, 1, 13))
    lo.advance(m, None, rec)
    exact = exact_partials(beam, "clamped-free", 11_000.0)
    t = np.arange(m) / FS
    f, _ = fit_sinusoids(t[::2], rec[::2, 0, 1], exact)  # the tip's y displacement at 24 kHz (fewer samples to fit)
    err = cents(f[exact < 5000.0], exact[exact < 5000.0])
    assert len(err) >= 6
    assert np.abs(err).max() < 1.0, np.round(err, 2)
