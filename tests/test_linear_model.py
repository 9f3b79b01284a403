"""Linear frequencies of the discrete model against exact Timoshenko / closed forms."""
from __future__ import annotations

import numpy as np
import pytest

import reference_solutions as ref
import reissner_audio as ra

STEEL = ra.Material.steel()
SECTIONS = {
    "circle": ra.Section.circle(0.005),
    "rectangle": ra.Section.rectangle(width_m=0.012, thickness_m=0.004),
}
BOUNDARIES = {
    "free-free": ra.Boundary("free", "free"),
    "clamped-free": ra.Boundary("clamped", "free"),
    "pinned-pinned": ra.Boundary("pinned", "pinned"),
}
# (family of the discrete model, index of the second moment it bends with)
PLANES = {"bend2": 0, "bend3": 1}


def beam(section: str, bc: str, n: int, length: float = 0.5, lumping: str = "segment") -> ra.Beam:
    return ra.Beam(length, SECTIONS[section], STEEL, elements=n, boundary=BOUNDARIES[bc], inertia_lumping=lumping)


def exact_bending(section: str, bc: str, plane: str, n_modes: int, length: float = 0.5) -> np.ndarray:
    s = SECTIONS[section]
    return np.asarray(
        ref.timoshenko_bending_frequencies(
            bc, n_modes, length, STEEL.density_kg_m3, STEEL.young_pa, STEEL.shear_modulus_pa,
            s.area_m2, s.second_moments_m4[PLANES[plane]], s.shear_coefficient(STEEL.poisson),
        )
    )  # fmt: skip


def model_bending(b: ra.Beam, plane: str, n_modes: int) -> np.ndarray:
    f = ra.linear_model(b).modes_of(plane)
    return f[:n_modes]


@pytest.mark.parametrize("section", SECTIONS)
@pytest.mark.parametrize("bc", BOUNDARIES)
@pytest.mark.parametrize("plane", PLANES)
def test_bending_partials_within_half_percent_at_64_elements(section, bc, plane):
    exact = exact_bending(section, bc, plane, 6)
    got = model_bending(beam(section, bc, 64), plane, 6)
    err = np.abs(got / exact - 1)
    assert err.max() < 5e-3, f"relative errors {err}"


def test_reference_bar_matches_design_figures():
    """docs/theory.md §4: free–free, N = 32, first six partials within 0.35 %."""
    got = model_bending(beam("circle", "free-free", 32), "bend3", 6)
    exact = np.array([179.5, 493.9, 965.5, 1590.0, 2364.1, 3283.6])
    assert np.abs(got / exact - 1).max() < 3.5e-3


@pytest.mark.parametrize("bc", BOUNDARIES)
def test_point_lumped_bending_error_is_second_order_in_h(bc):
    """docs/theory.md §3's lumped node inertia ``h w_j J``: O(h²)."""
    exact = exact_bending("circle", bc, "bend3", 4)
    e32 = np.abs(model_bending(beam("circle", bc, 32, lumping="point"), "bend3", 4) / exact - 1)
    e64 = np.abs(model_bending(beam("circle", bc, 64, lumping="point"), "bend3", 4) / exact - 1)
    ratio = e32 / e64
    assert np.all((ratio > 3.0) & (ratio < 5.5)), f"error ratios {ratio}"


@pytest.mark.parametrize("section", SECTIONS)
@pytest.mark.parametrize("bc", BOUNDARIES)
@pytest.mark.parametrize("plane", PLANES)
def test_segment_lumping_cancels_the_leading_bending_error(section, bc, plane):
    """Each node carrying its rigid segment's inertia (``ρA h²/12`` rotary, the end's
    centre of mass at h/4) cancels the O(h²) interior term ``+(kh)²/24`` of the
    staggered shear strain and the free end's closure error: against exact Timoshenko,
    the first seven partials are ≥ 3.5× closer at N = 32 (a clamp keeps an O(h²) term
    of its own), ≥ 4.5× closer and converging faster than second order without one."""
    exact = exact_bending(section, bc, plane, 7)
    err = {
        (lump, n): np.abs(model_bending(beam(section, bc, n, lumping=lump), plane, 7) / exact - 1).max()
        for lump in ("point", "segment") for n in (32, 64)
    }  # fmt: skip
    gain = err["point", 32] / err["segment", 32]
    assert gain > 3.5, f"errors {err}"
    if "clamped" not in bc:
        assert gain > 4.5, f"errors {err}"
        assert err["segment", 32] / err["segment", 64] > 4.5, f"errors {err}"


def test_reference_bar_within_one_cent_below_5khz_at_32_elements():
    """The steel-bar scene's seven bending partials below 5 kHz, N = 32, segment
    lumping: within 1 cent of exact Timoshenko (point lumping: 8 cents)."""
    exact = exact_bending("circle", "free-free", "bend3", 7)
    assert exact[-1] < 5000.0
    cents = 1200 * np.log2(model_bending(beam("circle", "free-free", 32), "bend3", 7) / exact)
    assert np.abs(cents).max() < 1.0, cents
    point = 1200 * np.log2(model_bending(beam("circle", "free-free", 32, lumping="point"), "bend3", 7) / exact)
    assert np.abs(point).max() > 5.0


@pytest.mark.parametrize("bc", ["free-free", "clamped-free"])
def test_axial_and_torsional_partials(bc):
    b = beam("circle", bc, 64)
    lm = ra.linear_model(b)
    s = SECTIONS["circle"]
    ax = ref.axial_frequencies(bc, 3, 0.5, STEEL.density_kg_m3, STEEL.young_pa)
    to = ref.torsional_frequencies(
        bc, 3, 0.5, STEEL.density_kg_m3, STEEL.shear_modulus_pa, s.polar_moment_m4, s.torsion_constant_m4
    )
    assert np.abs(lm.modes_of("axial")[:3] / ax - 1).max() < 2e-3
    assert np.abs(lm.modes_of("torsion")[:3] / to - 1).max() < 2e-3


def test_free_beam_has_six_rigid_modes_and_clamped_none():
    f_free = ra.linear_model(beam("circle", "free-free", 16)).frequencies_hz
    assert np.all(f_free[:6] < 1e-2) and f_free[6] > 100
    f_cl = ra.linear_model(beam("circle", "clamped-free", 16)).frequencies_hz
    assert f_cl[0] > 10


def test_stiffness_is_symmetric_and_mass_is_the_lumped_mass():
    lm = ra.linear_model(beam("rectangle", "free-free", 8))
    K = lm.stiffness_matrix
    assert np.abs(K - K.T).max() <= 1e-12 * np.abs(K).max()
    b = lm.beam
    m = lm.mass_diagonal.reshape(b.nodes, 6)
    assert np.isclose(m[:, 3].sum(), b.mass_kg, rtol=1e-14)


def test_pretension_gives_the_string_partials():
    """A thin steel wire under tension, pinned at both ends: Fletcher's stiff-string
    partials within 0.5 % at N = 64, converging at second order."""
    wire = ra.Section.circle(0.0005)
    T = 600.0
    mu = STEEL.density_kg_m3 * wire.area_m2
    exact = ref.string_frequencies(4, 0.65, T, mu, young=STEEL.young_pa, inertia=wire.second_moments_m4[0])
    err = {}
    for n in (32, 64):
        b = ra.Beam(0.65, wire, STEEL, elements=n, boundary=ra.Boundary("pinned", "pinned", tension_n=T))
        err[n] = np.abs(ra.linear_model(b).modes_of("bend3")[:4] / exact - 1)
    assert err[64].max() < 5e-3
    ratio = err[32] / err[64]
    assert np.all((ratio > 3.0) & (ratio < 5.5)), ratio


@pytest.mark.parametrize("length_m", [0.5, 6.3e16])
def test_explicit_limit_solves_jurys_criterion_without_cancellation(length_m):
    """The limit step Δt solves ω²Δt² + 2cΔt = 4 (c = α + ηω²) — also for a huge, floppy
    beam where ω ≪ c and the textbook root (√(c²+4ω²) − c)/ω² cancels to 0 (found by the
    validate fuzzer: a division by zero)."""
    b = ra.Beam(length_m, SECTIONS["circle"], STEEL, elements=6, losses=ra.Losses(4.0, 1.0))
    lm = ra.linear_model(b)
    dt = lm.explicit_stability_limit_s()
    w = lm.omega_max
    alpha, eta = b.loss_coefficients
    c = alpha + eta * w * w
    assert dt > 0
    assert (w * w * dt * dt + 2 * c * dt) == pytest.approx(4.0, rel=1e-12)


def test_string_decay_rates_damp_the_bending_not_the_tension():
    """Kelvin–Voigt damping acts on ``C ε̇`` (docs/theory.md §7): a string's partials decay
    at ``α/2 + (η/2) EI k⁴/μ`` (its tension's stiffness ``T k²`` is not damped), not at
    ``α/2 + ηω²/2`` — which the modal model used, 2600× too much damping on the steel
    string's fundamental (issue 15's linear tail). The modal scheme's rates against the
    closed form, each partial's η part within 1 %; no pretension: ``α/2 + ηω²/2`` exactly."""
    wire = ra.Section.circle(0.0005)
    T, L = 600.0, 0.65
    mu = STEEL.density_kg_m3 * wire.area_m2
    losses = ra.Losses(4.0, 1.0, 200.0, 4000.0)
    b = ra.Beam(L, wire, STEEL, elements=48, boundary=ra.Boundary("pinned", "pinned", tension_n=T), losses=losses)
    alpha, eta = b.loss_coefficients
    EI = STEEL.young_pa * wire.second_moments_m4[0]
    exact = ref.stiff_string_decay_rates(8, L, mu, STEEL.young_pa, wire.second_moments_m4[0], alpha, eta)
    lm = ra.linear_model(b)
    idx = lm.family_indices("bend3")[:8]
    sch = ra.get_scheme("modal-leapfrog")(b, ra.get_scheme("modal-leapfrog").default_step_s(b))
    kv = sch.decay[idx] - 0.5 * alpha
    np.testing.assert_allclose(kv, exact - 0.5 * alpha, rtol=1e-2)
    assert np.all(0.5 * eta * sch.omega[idx] ** 2 > 20 * kv)  # (the old rates: 40–2600× too much)
    free = ra.Beam(L, wire, STEEL, elements=8, losses=losses)
    w, V = ra.linear_model(free).modes()
    assert np.array_equal(ra.linear_model(free).decay_rates(w, V), 0.5 * alpha + 0.5 * eta * w * w)
