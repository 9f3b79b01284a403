"""The intrinsic real-time scheme (docs/theory.md §6) against references it did not produce:
the exact energy identity of the semi-discretisation, exact Timoshenko and stiff-string
frequencies, the closed-form phase maps of Crank–Nicolson and the Padé steps applied
to the §3 linear model, Woinowsky-Krieger's hardening law, the loss model's decay
rates, the impulse–momentum law and the explicit Lie-group integrator."""
from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

import reference_solutions as ref
import reissner_audio as ra
from reissner_audio.studies.analysis import fit_sinusoids
from reissner_audio.model.beam import rest_configuration
from reissner_audio.model.loads import LoadMap
from reissner_audio.schemes._intrinsic_kernels import intrinsic_diagnostics
from reissner_audio.schemes.intrinsic import IntrinsicScheme, numerical_phase
from reissner_audio.schemes.lgvi import LieGroupScheme
from reissner_audio.schemes.modal import ModalScheme

@pytest.fixture(autouse=True, scope="module")
def _single_threaded_blas():
    """The frequency fits are many small least-squares solves: on a loaded 2-core
    machine OpenBLAS threads make them ~10× slower. One thread while this module runs
    (restored after; a no-op where the library is not found)."""
    import ctypes

    lib = get = put = None
    try:
        paths = sorted({ln.split()[-1] for ln in open("/proc/self/maps") if "openblas" in ln.lower() and "/" in ln})
        for path in paths:
            lib = ctypes.CDLL(path)
            for g, p in (("scipy_openblas_get_num_threads64_", "scipy_openblas_set_num_threads64_"),
                         ("openblas_get_num_threads", "openblas_set_num_threads")):  # fmt: skip
                if hasattr(lib, g) and hasattr(lib, p):
                    get, put = getattr(lib, g), getattr(lib, p)
                    break
            if put is not None:
                break
    except OSError:
        put = None
    if put is None:
        yield
        return
    before = get()
    put(1)
    try:
        yield
    finally:
        put(before)


STEEL = ra.Material.steel()
FS = 48_000.0
DT = 1.0 / FS
LOSSES = ra.Losses(t60_low_s=2.0, t60_high_s=0.5, freq_low_hz=200.0, freq_high_hz=4000.0)


def bar(n=32, **kw) -> ra.Beam:
    """The reference steel bar: 0.5 m, r = 5 mm, free–free unless told."""
    return ra.Beam(0.5, ra.Section.circle(0.005), STEEL, elements=n, **kw)


def pinned_bar(n=32, **kw) -> ra.Beam:
    return bar(n, boundary=ra.Boundary("pinned", "pinned"), **kw)


def cents(f, f_ref):
    return 1200.0 * np.log2(np.asarray(f) / np.asarray(f_ref))


def exact_free_free(n_modes: int) -> np.ndarray:
    s = ra.Section.circle(0.005)
    return ref.timoshenko_bending_frequencies(
        "free-free", n_modes, 0.5, STEEL.density_kg_m3, STEEL.young_pa, STEEL.shear_modulus_pa,
        s.area_m2, s.second_moments_m4[1], s.shear_coefficient(STEEL.poisson),
    )  # fmt: skip


def linear_bending_hz(beam: ra.Beam, n_modes: int) -> np.ndarray:
    """Bending frequencies (Hz) of the §3 linear model (both planes coincide for a
    circle: one value per pair)."""
    lm = ra.linear_model(beam)
    f = np.concatenate([lm.modes_of("bend2", tol=0.3), lm.modes_of("bend3", tol=0.3)])
    f = np.sort(f)
    keep = np.concatenate([[True], np.diff(f) > 1e-9 * f[1:]])
    return f[keep][:n_modes]


def random_state(beam: ra.Beam, amp: float, rng) -> np.ndarray:
    n = beam.nodes
    Y = np.zeros((n, 12))
    Y[:, :3] = 10 * amp * rng.normal(size=(n, 3))
    Y[:, 3:6] = amp * rng.normal(size=(n, 3))
    Y[:-1, 6:9] = amp * rng.normal(size=(n - 1, 3))
    Y[:-1, 9:] = 1e-2 * amp * rng.normal(size=(n - 1, 3))
    return Y


def ring(s: IntrinsicScheme, n_steps: int, node: int) -> np.ndarray:
    s.set_recording([node])
    rec = np.zeros((n_steps, 1, 13))
    s.advance(n_steps, rec_out=rec)
    return rec[:, 0]


# ------------------------------------------------------------------- interface
def test_registered_with_the_scheme_interface():
    assert ra.get_scheme("intrinsic") is IntrinsicScheme
    assert IntrinsicScheme.nonlinear is True and IntrinsicScheme.auto_oversample == 2  # see intrinsic.py
    assert IntrinsicScheme.default_step_s(bar(8)) == pytest.approx(DT)
    assert not hasattr(IntrinsicScheme, "stability_limit_s")  # no explicit limit
    with pytest.raises(ra.ParameterError, match="time_map"):
        IntrinsicScheme(bar(8), DT, time_map="rk4")
    with pytest.raises(ra.ParameterError, match="midpoint_iters"):
        IntrinsicScheme(bar(8), DT, midpoint_iters=-1)


# ------------------------------------------------------- semi-discretisation
ENERGY_BEAMS = {
    "free bar": bar(16),
    "curved rectangle, clamped–pinned": ra.Beam(
        0.5, ra.Section.rectangle(0.012, 0.004), STEEL, elements=16,
        boundary=ra.Boundary("clamped", "pinned"), curvature_per_m=(0.5, 1.0, -2.0),
    ),
    "pretensioned string": ra.Beam(0.65, ra.Section.circle(0.0005), STEEL, elements=16,
                                   boundary=ra.Boundary("pinned", "pinned", tension_n=600.0)),
    "lossy bar": bar(16, losses=LOSSES),
}  # fmt: skip


@pytest.mark.parametrize("name", ENERGY_BEAMS)
def test_semi_discrete_energy_identity_holds_exactly_at_any_amplitude(name):
    """dE/dt = yᵀ G f(y) of the §6 right-hand side is 0 to round-off for random states
    of any size (the linear part is skew, the quadratic part neutral, held ends do no
    work); with losses it is exactly −α Σ h w χᵀ𝕁χ − η Σ h ėᵀCė. G has the end nodes'
    rotation–translation coupling of the default "segment" lumping."""
    beam = ENERGY_BEAMS[name]
    s = IntrinsicScheme(beam, DT)
    Gm = s.energy_matrix()
    G = lambda y: (Gm @ y.ravel()).reshape(y.shape)
    e_rest = beam.reference_strain - beam.stress_free_strain
    alpha, eta = beam.loss_coefficients
    rng = np.random.default_rng(1)
    for amp in (1e-3, 1.0, 30.0):
        Y = random_state(beam, amp, rng)
        s.set_velocity(Y[:, :6])
        Y[:, :6] = s.Y[:, :6]  # held components zeroed
        f = s.rhs(Y)
        y = Y.copy()
        y[:-1, 6:] += e_rest  # the energy is in e = ε − ε0 (prestress included)
        terms = y * G(f)
        chi = Y.copy()
        chi[:, 6:] = 0.0
        rate = f.copy()
        rate[:, :6] = 0.0
        expected = -alpha * np.sum(chi * G(chi)) - eta * np.sum(rate * G(rate))
        assert abs(terms.sum() - expected) < 1e-12 * np.abs(terms).sum(), amp
        if alpha == 0 and eta == 0:
            assert abs(terms.sum()) < 1e-12 * np.abs(terms).sum()
        else:
            assert expected < 0.0  # it does dissipate


def test_linear_part_is_skew_and_has_the_modes_of_the_section_3_model():
    """Without prestress GÃ is antisymmetric (so every diagonal Padé map conserves the
    energy exactly; G with the end nodes' coupled 6×6 inertia of "segment" lumping) and
    the spectrum of Ã is the §3 linear model's (with the same block mass matrix),
    computed by other code from the discrete action's second variation, to 1e-8."""
    beam = bar(16)
    s = IntrinsicScheme(beam, DT)
    A = s.linear_operator().toarray()
    free = s.free_dofs
    G = s.energy_matrix()[free][:, free].toarray()
    assert np.abs(G - np.diag(np.diagonal(G))).max() > 0  # the ends' coupling is there
    GA = G @ A
    assert np.abs(GA + GA.T).max() < 1e-13 * np.abs(GA).max()
    lam = np.linalg.eigvals(A)
    w_ref = ra.linear_model(beam).angular_frequencies
    assert np.abs(lam.real).max() < 1e-9 * w_ref.max()
    w = np.sort(np.abs(lam.imag))
    assert np.all(w[:6] < 1e-6 * w_ref.max())  # the six rigid-body velocity modes (no positions in y)
    assert np.all(w_ref[:6] < 1e-6 * w_ref.max()) and w_ref[6] > 1.0
    assert np.abs(w[6::2] / w_ref[6:] - 1).max() < 1e-8  # ±iω pairs


def test_pretension_gives_the_stiff_string_partials():
    """A wire under tension, pinned: with the prestress terms in the linear part the
    rest state is an equilibrium and Ã's partials are Fletcher's stiff-string values
    within 0.5 % at N = 64, converging at second order (the tolerance of the linear
    model's test); the time-domain run rings at them (Padé, 48 kHz). With prestress
    Ã is *not* G-skew (the energy has the linear term σ̄ᵀẽ about the rest state, so
    the quadratic part's linearisation is not energy-neutral there), but its spectrum
    stays imaginary, so the Padé map still neither damps nor amplifies."""
    wire, T, L = ra.Section.circle(0.0005), 600.0, 0.65
    exact = ref.string_frequencies(4, L, T, STEEL.density_kg_m3 * wire.area_m2, young=STEEL.young_pa,
                                   inertia=wire.second_moments_m4[0])  # fmt: skip
    err = {}
    for n in (32, 64):
        beam = ra.Beam(L, wire, STEEL, elements=n, boundary=ra.Boundary("pinned", "pinned", tension_n=T))
        s = IntrinsicScheme(beam, DT)
        assert np.all(s.rhs(np.zeros((beam.nodes, 12))) == 0.0)  # rest is an equilibrium
        # one bending plane: the largest independent block of Ã (straight beam)
        block = int(np.argmax(s._c_n))
        dofs = s._c_idx[s._c_start[block] : s._c_start[block] + s._c_n[block]]
        A = s.linear_operator().toarray()
        G = s.energy_weights().ravel()[s.free_dofs]
        GA = G[:, None] * A
        assert np.abs(GA + GA.T).max() > 1e-6 * np.abs(GA).max()  # not skew (the T e1×δκ force term)
        pos = np.searchsorted(s.free_dofs, dofs)
        lam = np.linalg.eigvals(A[np.ix_(pos, pos)])
        assert np.abs(lam.real).max() < 1e-9 * np.abs(lam).max()
        f = np.sort(np.abs(lam.imag))[::2] / (2 * math.pi)
        f_bend = f[f > 0.5 * exact[0]][:4]
        err[n] = np.abs(f_bend / exact - 1)
    assert err[64].max() < 5e-3
    ratio = err[32] / err[64]
    assert np.all((ratio > 3.0) & (ratio < 5.5)), ratio
    # time domain: pluck-like velocity, recorded at a quarter of the string
    v = np.zeros((beam.nodes, 6))
    x = np.arange(beam.nodes) * beam.spacing_m
    v[:, 4] = 1e-3 * np.sin(np.pi * x / L) + 5e-4 * np.sin(2 * np.pi * x / L) + 3e-4 * np.sin(3 * np.pi * x / L)
    s = IntrinsicScheme(beam, DT)
    s.set_velocity(v)
    rec = ring(s, 9600, beam.elements // 5)
    t = np.arange(1, 9601) * DT
    f_fit, _ = fit_sinusoids(t, rec[:, 1], f_bend[:3])
    assert np.abs(f_fit / exact[:3] - 1).max() < 5e-3


# ------------------------------------------------------------- linear algebra
@pytest.mark.parametrize("time_map", ["cn", "pade22", "pade23"])
@pytest.mark.parametrize("kind", ["straight free", "curved clamped–pinned"])
def test_banded_solver_and_step_map(time_map, kind):
    """The kernel's banded substitution (unpivoted where verified, else LAPACK-pivoted)
    matches a dense solve, and one step of a tiny state is the rational map R(ΔtÃ) of
    the time map (CN (1+Z/2)/(1−Z/2), the (2,2) and (2,3) Padé approximants of exp)
    built here from Ã by dense algebra."""
    beam = bar(6) if kind == "straight free" else ra.Beam(
        0.5, ra.Section.rectangle(0.012, 0.004), STEEL, elements=6,
        boundary=ra.Boundary("clamped", "pinned"), curvature_per_m=(0.5, 1.0, -2.0), losses=LOSSES,
    )  # fmt: skip
    s = IntrinsicScheme(beam, DT, time_map=time_map, midpoint_iters=0)
    free = s.free_dofs
    if kind == "straight free":
        assert len(s.bandwidths) == 4  # torsion, axial, two bending planes
    rng = np.random.default_rng(2)
    x = np.zeros(12 * beam.nodes)
    x[free] = rng.normal(size=len(free))
    # compare in the energy scaling √G (unscaled, M has a condition number ~1e13–1e15
    # from the mixed units alone; scaled it is ~1e2–1e3)
    sc = np.sqrt(s.energy_weights().ravel()[free])
    Ms = sc[:, None] * s._M.toarray() / sc[None, :]
    assert np.linalg.cond(Ms) < 1e4
    direct = np.linalg.solve(Ms, sc * x[free]) / sc
    got = s.solve(x)[free]
    assert np.linalg.norm(sc * (got - direct)) < 1e-12 * np.linalg.norm(sc * direct)
    assert np.linalg.norm(sc * (s._M @ got - x[free])) < 1e-14 * np.linalg.norm(sc * x[free])
    Z = DT * sc[:, None] * s.linear_operator().toarray() / sc[None, :]
    I = np.eye(len(free))
    P, Q = {
        "cn": (I + Z / 2, I - Z / 2),
        "pade22": (I + Z / 2 + Z @ Z / 12, I - Z / 2 + Z @ Z / 12),
        "pade23": (I + 0.4 * Z + Z @ Z / 20, I - 0.6 * Z + 0.15 * Z @ Z - Z @ Z @ Z / 60),
    }[time_map]
    R = np.linalg.solve(Q, P)
    amp = 1e-12  # the quadratic part is ~1e-12 of the linear one
    Y0 = random_state(beam, amp, rng).ravel()
    Y0[np.setdiff1d(np.arange(Y0.size), free)] = 0.0
    s.Y[:] = Y0.reshape(s.Y.shape)
    s.Yp[:] = s.Y
    s.advance(1)
    got = sc * s.Y.ravel()[free]
    want = R @ (sc * Y0[free])
    assert np.linalg.norm(got - want) < 1e-9 * np.linalg.norm(want)
    if time_map != "pade23":  # diagonal Padé maps conserve the energy of the skew part
        Gf = s.energy_matrix()[free][:, free]
        y1, y0 = got / sc, Y0[free]
        assert abs(math.sqrt((y1 @ (Gf @ y1)) / (y0 @ (Gf @ y0))) - 1) < (1e-9 if beam.losses is None else 1)

    # the LAPACK-pivoted factors (the fallback when factoring without pivoting is not
    # accurate) give the same solution
    class Pivoted(IntrinsicScheme):
        _try_unpivoted = False

    p = Pivoted(beam, DT, time_map=time_map, midpoint_iters=0)
    assert all(b[3] for b in p.bandwidths)
    got_p = p.solve(x)[free]
    assert np.linalg.norm(sc * (got_p - direct)) < 1e-12 * np.linalg.norm(sc * direct)


# ----------------------------------------------------------- linear frequencies
def test_free_bar_partials_at_one_step_per_sample():
    """Free–free, Δt = 1/48 kHz (ω_max Δt = 13.5, 6.7 times the explicit limit
    2/ω_max): with "segment" node inertia the (2,2) Padé step puts the first eight
    partials within −2.04 … 0 cents of exact Timoshenko at N = 32 (point lumping,
    docs/theory.md §6: −5.6 … +13.9). Against exact Timoshenko warped by the time map's own
    phase (the spatial error alone) they are within −1.40 … 0 cents at N = 32 and the
    ten below 8.5 kHz within −0.59 … +0.02 cents at N = 64 (point lumping: ±3.4
    unwarped), as the §3 linear model (exact in time) shows alike; unwarped at N = 64
    the Padé flattening ≈ (ωΔt)⁴/720 dominates (−3.7 cents at 8.3 kHz)."""
    for n, n_modes, lo, hi, lo_w, hi_w in ((32, 8, -2.1, 0.1, -1.45, 0.05), (64, 10, -3.8, 0.1, -0.65, 0.05)):
        beam = bar(n)
        exact = exact_free_free(n_modes)
        assert exact[-1] < 8.5e3
        assert ra.linear_model(beam).omega_max * DT > 13
        f_lin = linear_bending_hz(beam, n_modes)
        s = IntrinsicScheme(beam, DT)
        v = np.zeros((beam.nodes, 6))
        xs = np.arange(beam.nodes) * beam.spacing_m
        v[:, 4] = 1e-4 * np.exp(-(((xs - 0.03) / 0.03) ** 2))  # smooth kick near one end
        s.set_velocity(v)
        rec = ring(s, 2400, 0)
        t = np.arange(1, 2401) * DT
        f, _ = fit_sinusoids(t, rec[:, 11], numerical_phase(2 * math.pi * f_lin * DT) / (2 * math.pi * DT))
        c = cents(f, exact)
        assert c.min() > lo and c.max() < hi, np.round(c, 2)
        c = cents(f, numerical_phase(2 * math.pi * exact * DT) / (2 * math.pi * DT))
        assert c.min() > lo_w and c.max() < hi_w, np.round(c, 3)
        if n == 32:
            assert np.abs(cents(f, f_lin)).max() < 1.0  # the time map adds < 1 cent


@pytest.mark.parametrize("time_map", ["cn", "pade22", "pade23"])
def test_time_warping_is_the_closed_form_phase_map(time_map):
    """Each partial rings at arg R(iωΔt)/Δt with ω from the §3 linear model (other
    code): Crank–Nicolson at (2/Δt) atan(ωΔt/2) — flattened by ≈ (ωΔt)²/12, −58 cents
    at 5.5 kHz — and the Padé maps within a cent of ω; to 0.06 cents (fit over 0.1 s;
    the first eight of twelve fitted partials: fitting the next four too keeps their
    leakage off the weak fifth partial, whose amplitude at the pickup is 1/40 of the
    first)."""
    beam = bar(32)
    f_lin = linear_bending_hz(beam, 12)
    s = IntrinsicScheme(beam, DT, time_map=time_map)
    v = np.zeros((beam.nodes, 6))
    xs = np.arange(beam.nodes) * beam.spacing_m
    v[:, 4] = 1e-4 * np.exp(-(((xs - 0.03) / 0.03) ** 2))
    s.set_velocity(v)
    rec = ring(s, 4800, 0)
    t = np.arange(1, 4801) * DT
    z = 2 * math.pi * f_lin * DT
    pred = numerical_phase(z, time_map) / (2 * math.pi * DT)
    f, _ = fit_sinusoids(t, rec[:, 11], pred)
    f, f_lin, z, pred = f[:8], f_lin[:8], z[:8], pred[:8]
    assert np.abs(cents(f, pred)).max() < 0.06
    if time_map == "cn":
        assert np.all(cents(f, f_lin) < -0.5 * 1200 / math.log(2) * z**2 / 12)  # flattened
        assert np.abs(f / f_lin - 1 + z**2 / 12).max() < z.max() ** 4 / 40  # ≈ −(ωΔt)²/12
    else:
        assert np.abs(cents(f, f_lin)).max() < 1.0


@pytest.mark.parametrize("n", [16, 32])
def test_segment_inertia_partials_are_the_block_mass_linear_models(n):
    """Free–free bar with "segment" node inertia (the end nodes' coupled 6×6 𝕁): the
    partials ring at the §3 linear model's frequencies, computed with its block mass
    matrix, warped by the closed-form phase of the (2,2) Padé map, to 0.06 cents (as
    the time-warping test). The point-lumped model's partials are far off (> 2 cents at
    N = 16, > 0.5 at N = 32 at some partial), so this tells the two apart."""
    beam = bar(n)
    assert beam.inertia_lumping == "segment" and beam.end_offset_m > 0
    n_fit = 12 if n == 32 else 8
    f_lin = linear_bending_hz(beam, n_fit)
    f_point = linear_bending_hz(dataclasses.replace(beam, inertia_lumping="point"), n_fit)
    s = IntrinsicScheme(beam, DT)
    v = np.zeros((beam.nodes, 6))
    xs = np.arange(beam.nodes) * beam.spacing_m
    v[:, 4] = 1e-4 * np.exp(-(((xs - 0.03) / 0.03) ** 2))
    v[:, 5] = 0.7e-4 * np.exp(-(((xs - 0.41) / 0.03) ** 2))  # the other bending plane too
    s.set_velocity(v)
    rec = ring(s, 4800, 0)
    t = np.arange(1, 4801) * DT
    pred = numerical_phase(2 * math.pi * f_lin * DT) / (2 * math.pi * DT)
    for col in (11, 12):  # V_2 and V_3 of the end node (the ends' coupling at work)
        f, _ = fit_sinusoids(t, rec[:, col], pred)
        assert np.abs(cents(f[:8], pred[:8])).max() < 0.06, np.round(cents(f, pred), 3)
    assert np.abs(cents(f_point[:8], f_lin[:8])).max() > (2.0 if n == 16 else 0.5)


def test_a_mode_far_above_nyquist_rings_where_the_time_map_puts_it():
    """docs/theory.md §6 caveat, measured: the highest bending mode (the Timoshenko cut-off
    region, 91.2 kHz, ωΔt = 11.9 at 48 kHz with "segment" node inertia, which halves
    it; with point lumping it was the highest mode, ωΔt = 24.7, ringing at 3.71 kHz)
    rings at 7.67 kHz with the (2,2) Padé map (phase ≈ −12/z per step), near Nyquist
    (21.5 kHz) with CN, and is gone within a few steps with the L-stable (2,3) map
    (|R| = 0.26 per step)."""
    beam = bar(32)
    lm = ra.linear_model(beam)
    k = lm.family_indices("bend3")[-1]
    w = lm.angular_frequencies[k]
    assert w * DT > 11.9
    phi = lm.mode_shapes[:, k].reshape(beam.nodes, 6)
    node = int(np.argmax(np.abs(phi[:, :3]).max(axis=1)))
    comp = int(np.argmax(np.abs(phi[node, :3])))
    t = np.arange(1, 2401) * DT
    for time_map, f_expect in (("pade22", 7672.72), ("cn", 21462.6)):
        s = IntrinsicScheme(beam, DT, time_map=time_map)
        s.set_velocity(1e-6 * phi / np.abs(phi).max())
        x = ring(s, 2400, node)[:, 7 + comp]
        pred = abs(numerical_phase(w * DT, time_map)) / (2 * math.pi * DT)
        assert pred == pytest.approx(f_expect, rel=1e-5)
        f, _ = fit_sinusoids(t, x, [pred])
        assert f[0] == pytest.approx(pred, rel=1e-6)
        assert np.abs(x[-100:]).max() == pytest.approx(np.abs(x[:100]).max(), rel=1e-2)  # undamped
    s = IntrinsicScheme(beam, DT, time_map="pade23")
    s.set_velocity(1e-6 * phi / np.abs(phi).max())
    x = ring(s, 40, node)[:, 7 + comp]
    assert np.abs(x[-10:]).max() < 1e-8 * np.abs(x[:2]).max()


# ------------------------------------------------------------ stability, energy
def test_stable_and_energy_conserving_at_six_times_the_explicit_limit():
    """Δt = 1/48 kHz is 6.7 × the explicit limit 2/ω_max (ω_max Δt = 13.5; 12.4 × with
    point lumping, whose ω_max is twice as high): 10⁵ steps
    from random velocities. At tiny amplitude (linear regime) the energy is conserved
    to 1e-10 (the Padé map's exactness on the skew linear part, plus round-off); at a
    moderate amplitude (|V| up to 0.2 m/s, all modes excited) it stays within 1e-3
    with no trend."""
    beam = bar(32)
    assert DT / ra.linear_model(beam).explicit_stability_limit_s() > 6.7
    rng = np.random.default_rng(0)
    v = rng.normal(size=(beam.nodes, 6))
    v[:, :3] *= 20.0
    for amp, tol in ((1e-12, 1e-10), (0.1, 1e-3)):
        s = IntrinsicScheme(beam, DT)
        s.set_velocity(amp * v)
        e0 = s.diagnostics().energy_j
        drift = []
        for _ in range(10):
            s.advance(10_000)
            drift.append(s.diagnostics().energy_j / e0 - 1)
        assert np.all(np.isfinite(s.Y))
        assert np.abs(drift).max() < tol, drift
        assert np.abs(s.Y[:, 3:6]).max() < 3 * amp * np.abs(v[:, 3:]).max()


def test_extrapolated_quadratic_part_is_unstable_without_losses():
    """The spec's y* = (3y − y⁻)/2 alone (midpoint_iters = 0) is not stable at large
    amplitude without losses: a pinned–pinned bar ringing at 0.95 r_g gains several
    times its energy within 1.5 s and then blows up (rotation modes near 17 kHz grow
    parametrically). One midpoint
    iteration (the default) keeps it bounded with a small dissipative drift, and so do
    the Kelvin–Voigt losses with the extrapolation alone. Measured with point-lumped
    node inertia; with the default "segment" inertia (ω_max halved, so the stiff
    modes sit elsewhere) the same lossless run gains only 2.7e-4 of its energy within
    1.5 s — still a gain, so the default stays one midpoint iteration."""
    results = {}
    for iters, losses, lumping in ((0, None, "point"), (1, None, "point"), (0, LOSSES, "point"),
                                   (0, None, "segment"), (1, None, "segment")):  # fmt: skip
        beam = ra.Beam(0.5, ra.Section.circle(0.005), STEEL, elements=32,
                       boundary=ra.Boundary("pinned", "pinned"), losses=losses, inertia_lumping=lumping)  # fmt: skip
        s = IntrinsicScheme(beam, DT, midpoint_iters=iters)
        s.set_velocity(first_mode_velocity(beam, 1.0))
        e0 = s.diagnostics().energy_j
        try:
            s.advance(int(1.5 * FS))
            results[iters, losses is None, lumping] = s.diagnostics().energy_j / e0 - 1
        except ra.InstabilityError:
            results[iters, losses is None, lumping] = math.inf
    assert results[0, True, "point"] > 1.0  # the energy has (at least) doubled, or it blew up
    assert -1e-3 < results[1, True, "point"] < 0.0
    assert results[0, False, "point"] < 0.0
    assert 1e-4 < results[0, True, "segment"] < 1e-3, results
    assert -1e-3 < results[1, True, "segment"] < 0.0, results


def test_pade22_aliasing_makes_a_spurious_resonance_at_very_large_amplitude():
    """Measured limit of the default (2,2) Padé map (docs/theory.md §6 caveat, nonlinear form):
    it maps a stiff mode (61.3 kHz, ωΔt = 8.0) to 11.36 kHz, next to a physical mode at
    11.21 kHz; at 2.8 r_g on the lossless pinned–pinned bar the quadratic part couples
    the two and the energy jumps by tens of percent within 0.8 s, midpoint iterations
    or not. Crank–Nicolson (which puts the stiff mode near Nyquist) and the L-stable
    (2,3) map (which damps it) stay within 1 % (slow dissipative drift of the
    predictor–corrector). Measured with point-lumped node inertia: with the default
    "segment" inertia the spectrum differs (ω_max halved) and this scene does not
    resonate — all three maps stay within 1 % (0.2 % measured)."""
    beam = pinned_bar(32, inertia_lumping="point")
    worst = {}
    for lumping in ("point", "segment"):
        b = pinned_bar(32, inertia_lumping=lumping)
        v = first_mode_velocity(b, 4.0)
        for time_map in ("pade22", "pade23", "cn"):
            s = IntrinsicScheme(b, DT, time_map=time_map)
            s.set_velocity(v)
            e0 = s.diagnostics().energy_j
            err = 0.0
            for _ in range(8):
                s.advance(4800)
                err = max(err, abs(s.diagnostics().energy_j / e0 - 1))
            worst[time_map, lumping] = err
    assert worst["pade22", "point"] > 0.1, worst
    assert worst["pade23", "point"] < 0.01 and worst["cn", "point"] < 0.01, worst
    assert max(worst[m, "segment"] for m in ("pade22", "pade23", "cn")) < 0.01, worst
    lm = ra.linear_model(beam)
    f_num = np.abs(numerical_phase(lm.angular_frequencies * DT)) / (2 * math.pi * DT)
    stiff = lm.angular_frequencies * DT > 2 * math.pi * 0.5  # above Nyquist
    near = np.abs(f_num[stiff][:, None] - f_num[~stiff][None, :]).min()
    assert near < 200.0  # an aliased stiff mode lands within 200 Hz of a physical one


def test_pade22_blows_up_on_a_plucked_string_where_pade23_and_cn_do_not():
    """The same effect on a scene like the shipped "steel-string" preset (1 mm wire at
    600 N, 48 elements, plucked 3 mm at 0.12 L, T60 4 s / 1 s): with the default
    (2,2) Padé map the run blows up after ~0.19 s (also with 3 midpoint iterations;
    fine at 2 steps per sample), while (2,3) Padé and Crank–Nicolson ring on with the
    energy decaying. The (2,3) map is the robust choice at one step per sample.
    Measured with point-lumped node inertia; with the default "segment" inertia this
    scene rings with all three maps."""
    wire = ra.Section.circle(0.0005)
    beam = ra.Beam(0.65, wire, STEEL, elements=48, losses=ra.Losses(4.0, 1.0),
                   boundary=ra.Boundary("pinned", "pinned", tension_n=600.0), inertia_lumping="point")  # fmt: skip
    scene = ra.Scene(beam, [ra.Pluck(time_s=0.0, position_m=0.078, direction=(0.0, 0.8, 0.6), displacement_m=0.003,
                                     duration_s=0.005, name="excitation[0]")],
                     [ra.Pickup(0.03, "velocity", (0, 1, 0))], ra.RenderSettings(scheme="intrinsic"))  # fmt: skip
    pluck = scene.loads[0]
    assert pluck.force_n > 0
    loads = LoadMap.empty()
    loads.add(beam, pluck.position_m, np.asarray(pluck.direction), 0, pluck.width_m)
    n = int(0.25 * FS)
    sig = np.zeros((1, n))
    pluck.fill(0, DT, sig[0])
    outcome = {}
    for time_map in ("pade22", "pade23", "cn"):
        s = IntrinsicScheme(beam, DT, time_map=time_map)
        s.set_loads(loads)
        e_rest = s.diagnostics().energy_j  # the prestress energy of the held wire
        try:
            s.advance(int(0.01 * FS), sig[:, : int(0.01 * FS)])  # pulled and released
            e_release = s.diagnostics().energy_j - e_rest
            s.advance(n - int(0.01 * FS), sig[:, int(0.01 * FS) :])
            outcome[time_map] = ("rings", (s.diagnostics().energy_j - e_rest) / e_release)
        except ra.InstabilityError as err:
            outcome[time_map] = ("blew up", err.time_s)
    assert outcome["pade22"][0] == "blew up" and 0.1 < outcome["pade22"][1] < 0.25, outcome
    for time_map in ("pade23", "cn"):
        assert outcome[time_map][0] == "rings" and 0.0 < outcome[time_map][1] < 1.0, outcome
    seg = dataclasses.replace(beam, inertia_lumping="segment")
    s = IntrinsicScheme(seg, DT)  # (2,2) Padé
    s.set_loads(loads)
    e_rest = s.diagnostics().energy_j
    s.advance(int(0.01 * FS), sig[:, : int(0.01 * FS)])
    e_release = s.diagnostics().energy_j - e_rest
    s.advance(n - int(0.01 * FS), sig[:, int(0.01 * FS) :])
    assert 0.0 < (s.diagnostics().energy_j - e_rest) / e_release < 1.0


# --------------------------------------------------------------- nonlinearity
def first_mode_velocity(beam: ra.Beam, amp_rg: float) -> np.ndarray:
    """First bending mode of the linear model with midspan speed ``amp_rg r_g ω``."""
    lm = ra.linear_model(beam)
    k = lm.family_indices("bend3")[0]
    phi = lm.mode_shapes[:, k].reshape(beam.nodes, 6)
    mid = beam.elements // 2
    rg = beam.section.radius_of_gyration_m[0]
    return phi * (amp_rg * rg * lm.angular_frequencies[k] / np.linalg.norm(phi[mid, 4:6]))


def midspan_pitch(beam: ra.Beam, amp_rg: float, n_steps: int = 12_000) -> tuple[float, float]:
    """(frequency (Hz) from zero crossings, amplitude / r_g) of the midspan motion."""
    v = first_mode_velocity(beam, amp_rg)
    mid = beam.elements // 2
    s = IntrinsicScheme(beam, DT)
    s.set_velocity(v)
    rec = ring(s, n_steps, mid)
    d = v[mid, 4:6] / np.linalg.norm(v[mid, 4:6])  # the (degenerate) mode's plane
    x = rec[:, 1] * d[0] + rec[:, 2] * d[1]
    i = np.flatnonzero(np.sign(x[:-1]) != np.sign(x[1:]))
    z = i - x[i] / (x[i + 1] - x[i])
    half_period = np.polyfit(np.arange(len(z)), z, 1)[0] * DT
    return 1.0 / (2 * half_period), np.abs(x).max() / beam.section.radius_of_gyration_m[0]


def test_pinned_beam_hardens_as_woinowsky_krieger():
    """Pinned–pinned, axially held, N = 32, (2,2) Padé at 48 kHz: f(A)/f(0) against
    Woinowsky-Krieger's elliptic-integral law up to A = 1.7 r_g: within 0.05 % (DESIGN
    §6: 0.04 % at 1.66 r_g; the brief asks 1 %)."""
    beam = pinned_bar(32)
    f0, _ = midspan_pitch(beam, 0.01)
    amps = []
    for a in (0.5, 1.0, 2.0):
        f, A = midspan_pitch(beam, a)
        amps.append(A)
        law = ref.woinowsky_krieger_frequency_ratio(A)
        assert abs(f / f0 / law - 1) < 5e-4, (A, f / f0, law)
    assert max(amps) > 1.66 and ref.woinowsky_krieger_frequency_ratio(max(amps)) > 1.2


def test_agrees_with_the_explicit_lie_group_integrator_on_a_nonlinear_run():
    """A strike-like smooth kick (5 m/s peak, 3 mm ≈ 1.2 r_g at midspan) on the
    pinned–pinned bar, 50 ms: the intrinsic scheme at 48 kHz and "lgvi" at 16 × 48 kHz
    (its stable step) agree to 1.6 % (relative L2 of the transverse motion of two nodes,
    sampled at 48 kHz), while the linear modal model is 140 % off. Both schemes converge
    in time (each < 3e-3 from itself at 4–16 × smaller steps); what is left is the O(h²)
    difference of their spatial stencils in the nonlinear terms (1.35 % at N = 32,
    0.34 % at N = 64)."""
    beam = pinned_bar(32)
    xs = np.arange(beam.nodes) * beam.spacing_m
    v = np.zeros((beam.nodes, 6))
    v[:, 4] = 5.0 * np.where(np.abs(xs - 0.15) < 0.1, np.cos(np.pi * (xs - 0.15) / 0.2) ** 2, 0.0)
    nodes = [8, 16]
    n_out = int(0.05 * FS)
    out = {}
    for name, cls, k, kw in (("lgvi", LieGroupScheme, 16, {}), ("intrinsic", IntrinsicScheme, 1, {}),
                             ("modal", ModalScheme, 1, {"time_map": "exact"})):  # fmt: skip
        s = cls(beam, DT / k, **kw)
        s.set_velocity(v)
        s.set_recording(nodes)
        rec = np.zeros((n_out * k, 2, 13))
        s.advance(n_out * k, rec_out=rec)
        out[name] = rec[k - 1 :: k, :, 1]
    ref_ = out["lgvi"]
    norm = np.sqrt(np.sum(ref_**2))
    assert np.abs(ref_).max() > 1.0 * beam.section.radius_of_gyration_m[0]
    diff = np.sqrt(np.sum((out["intrinsic"] - ref_) ** 2)) / norm
    lin = np.sqrt(np.sum((out["modal"] - ref_) ** 2)) / norm
    assert diff < 0.025, diff
    assert lin > 0.5, lin


# ------------------------------------------------------------------ losses
@pytest.mark.parametrize("mode", [0, 6])
def test_a_mode_decays_at_the_loss_models_rate(mode):
    """Start in one bending mode of the lossy free bar (179 Hz and 4.36 kHz): the decay
    measured from the amplitude of the first and last five periods is
    Losses.decay_rate(f) to 1 % (drag and Kelvin–Voigt are in the implicit linear
    part; the Padé map damps them correctly)."""
    beam = bar(32, losses=LOSSES)
    lm = ra.linear_model(beam)
    k = lm.family_indices("bend3")[mode]
    phi = lm.mode_shapes[:, k].reshape(beam.nodes, 6)
    comp = 3 + int(np.argmax(np.abs(phi[0, 3:])))
    f_lin = lm.angular_frequencies[k] / (2 * math.pi)
    s = IntrinsicScheme(beam, DT)
    s.set_velocity(1e-4 * phi / np.abs(phi).max())
    T = min(0.4, 3.0 / LOSSES.decay_rate(f_lin))
    n = int(T * FS)
    x = ring(s, n, 0)[:, 7 + comp]
    t = np.arange(1, n + 1) * DT
    m = int(5 * FS / f_lin) + 1
    fa, a0 = fit_sinusoids(t[:m], x[:m], [f_lin])
    fb, a1 = fit_sinusoids(t[-m:], x[-m:], [f_lin])
    rate = math.log(a0[0] / a1[0]) / (t[-m] - t[0])
    assert rate == pytest.approx(LOSSES.decay_rate(fa[0]), rel=1e-2)
    assert fa[0] == pytest.approx(f_lin, rel=1e-3)


# ---------------------------------------------------------------- momentum
@pytest.mark.parametrize("scale, tol", [(1.0, 1e-6), (100.0, 1e-4)])
def test_impulse_changes_linear_momentum_by_the_impulse(scale, tol):
    """A 20-step force pulse on the free bar: the spatial linear momentum (from the
    configuration integrated along the beam from node 0) changes by F Σ signal Δt,
    and the angular momentum by x × impulse. Not to round-off as in "lgvi": the
    quadratic part is explicit and the loaded node's rotation enters Rᵀ F, so the
    error grows with the motion: 1.2e-7 (peak 5 N) and 1.2e-5 (500 N) relative."""
    beam = bar(16)
    F = scale * np.array([0.3, -2.0, 5.0])
    n_on, n_steps = 20, 400
    pulse = lambda t: np.where(t < (n_on - 0.5) * DT, np.sin(np.pi * t / (n_on * DT)) ** 2, 0.0)
    sol = ra.solve(beam, n_steps * DT, method="intrinsic", dt_s=DT, loads=[ra.Load(F, 0.123, signal=pulse)],
                   record_nodes=[3, 4], diagnostics_every=100)  # fmt: skip
    impulse = F * pulse(np.arange(n_steps) * DT).sum() * DT
    dp = sol.momentum[1:, 3:] - sol.momentum[0, 3:]
    assert np.abs(dp - impulse).max() < tol * np.abs(impulse).max()  # and it stays there
    dL = np.cross([0.123, 0.0, 0.0], impulse)
    assert np.abs(sol.momentum[-1, :3] - sol.momentum[0, :3] - dL).max() < 5 * tol * np.abs(dL).max()


@pytest.mark.parametrize("amp, tol", [(1e-12, 1e-11), (1e-3, 1e-5)])
def test_free_beam_with_segment_inertia_conserves_energy_and_momentum(amp, tol):
    """Free–free bar, N = 16, "segment" node inertia, no losses, random velocities of
    all modes: over 1 s (48 000 steps) the energy ½χᵀ𝕁χ + ½eᵀCe and the spatial
    momentum from 𝕁χ (about the origin, configurations integrated along the beam)
    stay within 1e-11 in the linear regime (the Padé map conserves both invariants of
    the linear part) and 1e-5 at |V| ~ 1 mm/s (the explicit quadratic part: measured
    2.5e-6 energy, 2.1e-6 momentum; with point lumping 1.2e-5 and 6e-6). The energy
    identity is that of the diagnostics' own 𝕁; momentum taken with the point
    inertia ``J`` at the ends instead drifts by > 1e-4 (in the linear regime too)."""
    beam = bar(16)
    rng = np.random.default_rng(0)
    v = rng.normal(size=(beam.nodes, 6))
    v[:, :3] *= 20.0
    s = IntrinsicScheme(beam, DT)
    s.set_velocity(amp * v)
    G = s.energy_matrix()
    d0 = s.diagnostics()
    assert d0.energy_j == pytest.approx(0.5 * s.Y.ravel() @ (G @ s.Y.ravel()), rel=1e-12)

    def point_momentum():
        out = np.zeros(7)
        s._reconstruct()
        intrinsic_diagnostics(s.Y, s._qd, s._rd, s._hw, s._h, s._J, 0.0, s._C, s._eb, out)
        return out[1:]

    p0 = point_momentum()
    worst = np.zeros(4)
    for _ in range(10):
        s.advance(4800)
        d = s.diagnostics()
        worst[0] = max(worst[0], abs(d.energy_j / d0.energy_j - 1))
        worst[1] = max(worst[1], np.abs(d.angular_momentum - d0.angular_momentum).max() / np.abs(d0.angular_momentum).max())
        worst[2] = max(worst[2], np.abs(d.linear_momentum - d0.linear_momentum).max() / np.abs(d0.linear_momentum).max())
        p = point_momentum()
        worst[3] = max(worst[3], np.abs(p[3:] - p0[3:]).max() / np.abs(p0[3:]).max())
    assert np.all(np.isfinite(s.Y))
    assert worst[:3].max() < tol, worst
    assert worst[3] > 1e-4, worst


# ---------------------------------------------------------------- contract
def loaded_scheme(beam: ra.Beam) -> IntrinsicScheme:
    s = IntrinsicScheme(beam, DT)
    lm_ = LoadMap.empty()
    lm_.add(beam, 0.123, np.array([0.0, 3.0, -1.0]), 0)
    lm_.add(beam, 0.4, np.array([1.0, 0.0, 2.0]), 1, width_m=0.1)
    s.set_loads(lm_)
    s.set_hammers([ra.Hammer(time_s=30 * DT, position_m=0.31, direction=(0, 0.6, 0.8), mass_kg=0.01,
                             speed_m_s=1.0, stiffness=1e8, exponent=2.0, name="h")])  # fmt: skip
    s.set_recording([0, 5, 9])
    return s


def signals(n):
    t = np.arange(n) * DT
    return np.vstack([np.sin(2 * math.pi * 300 * t) * (t < 0.002), np.cos(2 * math.pi * 50 * t)])


def test_block_size_invariance_state_round_trip_and_reset():
    beam = bar(12, losses=LOSSES)
    n = 1000
    sig = signals(n)
    a = loaded_scheme(beam)
    rec_a = np.zeros((n, 3, 13))
    a.advance(n, sig, rec_a)
    b = loaded_scheme(beam)
    rec_b = np.zeros((n, 3, 13))
    for i in range(10):
        b.advance(100, sig[:, 100 * i : 100 * (i + 1)], rec_b[100 * i : 100 * (i + 1)])
    assert np.array_equal(rec_a, rec_b)
    assert np.array_equal(a.Y, b.Y) and np.array_equal(a.Yp, b.Yp)
    assert a.ham_state[0, 2] != 0.0  # the hammer has struck
    # state round trip mid-run (hammer state included), bit-exact
    c = loaded_scheme(beam)
    c.advance(400, sig[:, :400], np.zeros((400, 3, 13)))
    st = c.state()
    rest = np.zeros((600, 3, 13))
    c.advance(600, sig[:, 400:], rest)
    assert np.array_equal(rest, rec_a[400:])
    c.advance(77, sig[:, :77], np.zeros((77, 3, 13)))
    c.set_state(st)
    again = np.zeros((600, 3, 13))
    c.advance(600, sig[:, 400:], again)
    assert np.array_equal(again, rec_a[400:])
    # reset: back to rest, and the same run again
    c.reset()
    q0, r0 = rest_configuration(beam)
    assert c.step_count == 0 and not c.Y.any() and np.array_equal(c.r, r0)
    assert c.diagnostics().energy_j == 0.0
    rec_c = np.zeros((n, 3, 13))
    c.set_hammers(c.hammers)
    c.advance(n, sig, rec_c)
    assert np.array_equal(rec_c, rec_a)


def test_blow_up_raises_and_leaves_finite_state():
    beam = bar(8)
    s = IntrinsicScheme(beam, DT, midpoint_iters=0)
    rng = np.random.default_rng(3)
    s.set_velocity(300.0 * rng.normal(size=(beam.nodes, 6)))  # far beyond any sense
    with pytest.raises(ra.InstabilityError) as info:
        s.advance(100_000)
    assert 0 < info.value.step < 100_000
    with pytest.raises(ra.InstabilityError):
        s.advance(1)


def test_the_synth_drives_it_block_size_invariantly():
    """Strike + hammer + three pickups through the Synth at one step per sample."""
    beam = ra.Beam(0.5, ra.Section.circle(0.005), STEEL, elements=12, losses=ra.Losses(4.0, 1.0))
    ex = [
        ra.Strike(time_s=0.0, position_m=0.02, impulse_ns=2e-3, duration_s=2e-4, name="excitation[0]"),
        ra.Hammer(time_s=0.01, position_m=0.31, direction=(0, 0.6, 0.8), mass_kg=0.01, speed_m_s=1.0,
                  stiffness=1e8, exponent=2.0, name="excitation[1]"),
    ]  # fmt: skip
    pk = [ra.Pickup(0.0, "velocity", (0, 0, 1)), ra.Pickup(0.37, "acceleration", "e2"), ra.Pickup(0.2, "strain", "e3")]
    scene = ra.Scene(beam, ex, pk, ra.RenderSettings(sample_rate_hz=FS, duration_s=0.05, scheme="intrinsic"))
    assert scene.oversampling() == (2, DT / 2)  # two steps per sample (intrinsic.py)
    synth = ra.Synth(scene)
    synth.prepare(48_000, 1000)
    whole = synth.process(2400).copy()
    synth.reset()
    parts = np.concatenate([synth.process(m).copy() for m in [1, 7, 500, 892, 1000]], axis=0)
    assert np.array_equal(parts, whole)
    assert np.all(np.isfinite(whole)) and np.abs(whole[600:]).max() > 0
