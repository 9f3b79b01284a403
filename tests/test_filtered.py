"""Tests of the step-filtered Lie-group integrator ``"lgvi-filtered"`` (docs/theory.md §15).

References the code does not produce: the conserved quantities themselves (the impulse
delivered, the constant spatial momentum of a free beam), the linear model's stiffness
(built by finite differences of the elastic forces, model/linear.py), its modes warped
by the closed-form phase ``arccos(1 − xφ(x)/2)``, and exact Timoshenko frequencies.
"""
from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
import scipy.linalg
import scipy.sparse
import scipy.sparse.csgraph

import reference_solutions as ref
import reissner_audio as ra
from reissner_audio.engine.synth import Synth
from reissner_audio.model.loads import LoadMap
from reissner_audio.schemes.filtered import (
    FILTER_C, MAX_FILTERED_X, FilteredLieGroupScheme, _filter_stresses, filter_gain, margin_kept_c, numerical_phase,
    signed_warp, strain_jacobian,
)  # fmt: skip
from reissner_audio.schemes.lgvi import LieGroupScheme
from reissner_audio.studies.analysis import fit_sinusoids

STEEL = ra.Material.steel()
DT = 1.0 / 48000.0


def bar(n=32, **kw) -> ra.Beam:
    return ra.Beam(0.5, ra.Section.circle(0.005), STEEL, elements=n, **kw)


CURVED = ra.Beam(0.5, ra.Section.rectangle(0.012, 0.004), STEEL, elements=12,
                 boundary=ra.Boundary("clamped", "pinned"), curvature_per_m=(0.5, 1.0, -2.0))  # fmt: skip


def cents(f, f_ref):
    return 1200.0 * np.log2(np.asarray(f) / np.asarray(f_ref))


def test_registered_and_free_of_an_explicit_limit():
    assert ra.get_scheme("lgvi-filtered") is FilteredLieGroupScheme
    assert FilteredLieGroupScheme.auto_oversample == 1 and FilteredLieGroupScheme.nonlinear
    assert getattr(FilteredLieGroupScheme, "stability_limit_s") is None
    # a step 7× beyond lgvi's explicit limit is refused by lgvi, accepted here
    with pytest.raises(ra.ParameterError, match="dt_s"):
        LieGroupScheme(bar(16), DT)
    FilteredLieGroupScheme(bar(16), DT)
    assert 3.8 < MAX_FILTERED_X < 4.0  # x φ(x) stays below the leapfrog limit 4
    x = np.logspace(-3, 8, 20001)
    assert np.all(x * filter_gain(x) <= MAX_FILTERED_X * (1 + 1e-12))


def test_the_mean_charts_are_refused_and_never_planned_on_it():
    """Its force sweep has the Cayley and exp D only: a mean-chart beam is refused (it was
    once stepped as Cayley, silently), and the nonlinear default never picks it for one."""
    for chart in ("mean", "mean4"):
        with pytest.raises(ra.ParameterError, match="strain_map"):
            FilteredLieGroupScheme(bar(16, strain_map=chart), DT)
    from reissner_audio.engine.planner import nonlinear_scheme

    scene = ra.load_preset("whirling-rod", {"beam.strain_map": "mean"})
    assert nonlinear_scheme(scene)[0] != "lgvi-filtered"
    assert nonlinear_scheme(ra.load_preset("whirling-rod"))[0] == "lgvi-filtered"  # the test can fail


def test_the_mean_chart_cannot_tune_an_unstressed_straight_beam():
    """Why the mean charts are not worth a filtered sweep on the bars (docs/theory.md §15.7):
    at the straight rest strain, a pure translation (ad² = 0), every chart's D is
    I − ½ad, and with no prestress the Hessian at rest is Bᵀ(C/h)B alone — the
    Cayley, exp and mean charts have one linear model, free–free and clamped–free. A
    pretension multiplies the charts' different second derivatives: there they differ."""
    for boundary in (ra.Boundary("free", "free"), ra.Boundary("clamped", "free")):
        K = {c: ra.linear_model(bar(16, strain_map=c, boundary=boundary)).stiffness_matrix for c in ("cayley", "exp", "mean")}
        scale = np.abs(K["cayley"]).max()
        assert np.abs(K["mean"] - K["cayley"]).max() < 1e-13 * scale
        assert np.abs(K["exp"] - K["cayley"]).max() < 1e-13 * scale
    tensioned = ra.Boundary("pinned", "pinned", tension_n=2000.0)
    K = {c: ra.linear_model(bar(16, strain_map=c, boundary=tensioned)).stiffness_matrix for c in ("cayley", "mean")}
    assert np.abs(K["mean"] - K["cayley"]).max() > 1e-9 * np.abs(K["cayley"]).max()


@pytest.mark.parametrize("beam", [bar(12), CURVED], ids=["straight", "curved"])
def test_strain_jacobian_gives_the_linear_model_stiffness(beam):
    """Bᵀ (C/h) B is the §5 stiffness (finite differences of the elastic forces): the
    filter is built from the very operators that turn stress into force."""
    lm = ra.linear_model(beam)
    B = strain_jacobian(beam)[:, lm.free_dofs]
    ch = np.tile(beam.stiffness / beam.spacing_m, beam.elements)
    K = B.T @ (ch[:, None] * B)
    K_lin = lm.stiffness_matrix[np.ix_(lm.free_dofs, lm.free_dofs)]
    if beam.curvature_per_m is None or not np.any(beam.curvature_per_m):
        assert np.abs(K - K_lin).max() < 1e-8 * np.abs(K_lin).max()
    else:  # a curved rest shape adds the (zero-stress) geometric term only at second order
        assert np.abs(K - K_lin).max() < 1e-6 * np.abs(K_lin).max()


@pytest.mark.parametrize("beam, beta", [(bar(12), None), (CURVED, None), (bar(12), 0.118)], ids=["straight", "curved", "beta"])
def test_filter_kernel_is_phi_of_Y(beam, beta):
    """The kernel's chained banded solve equals φ(Y)σ with Y = Δt²(C/h) B M⁻¹ Bᵀ formed
    densely from the linear model's mass matrix, to round-off (``filter_beta``: φ =
    1/(1 + βy + cy²), c of the kept margin)."""
    s = FilteredLieGroupScheme(beam, DT, filter_beta=beta)
    lm = ra.linear_model(beam)
    B = strain_jacobian(beam)[:, lm.free_dofs]
    ch = np.tile(beam.stiffness / beam.spacing_m, beam.elements)
    M = lm.mass_matrix[np.ix_(lm.free_dofs, lm.free_dofs)]
    Y = DT * DT * ch[:, None] * (B @ np.linalg.solve(M, B.T))
    lin, c = (1 / 12, 1.1 / 144) if beta is None else (beta, (1 / MAX_FILTERED_X - beta) ** 2 / 4)
    sigma = np.random.default_rng(3).normal(size=(beam.elements, 6)) * beam.stiffness * 1e-4
    want = np.linalg.solve(np.eye(len(ch)) + lin * Y + c * Y @ Y, sigma.ravel())
    work = np.zeros((12, beam.nodes))
    work[:6, :-1] = sigma.T  # unit stiffness, no ε0: the "strains" in rows 0–5 are the stresses
    _filter_stresses(work, np.ones(6), np.zeros(6), *s._filter)
    got = work[6:, :-1].T.ravel()
    assert np.abs(got - want).max() < 1e-12 * np.abs(want).max()


def _banded_reference(A, s, sigma):
    """``S A⁻¹ S⁻¹ σ`` by a plain scipy banded Cholesky solve of each connected component
    of ``A`` in reverse Cuthill–McKee order (as the kernel was first written)."""
    n_comp, labels = scipy.sparse.csgraph.connected_components(scipy.sparse.csr_matrix(A != 0), directed=False)
    b = sigma / s
    x = np.zeros_like(b)
    for c in range(n_comp):
        idx = np.flatnonzero(labels == c)
        perm = idx[scipy.sparse.csgraph.reverse_cuthill_mckee(scipy.sparse.csr_matrix(A[np.ix_(idx, idx)]), True)]
        Ap = A[np.ix_(perm, perm)]
        i, j = np.nonzero(Ap)
        kd = max(int(np.abs(i - j).max()), 1)
        ab = np.zeros((kd + 1, len(perm)))
        for d in range(kd + 1):
            ab[d, : len(perm) - d] = np.diagonal(Ap, -d)
        x[perm] = scipy.linalg.solveh_banded(ab, b[perm], lower=True)
    return s * x


@pytest.mark.parametrize("beam", [bar(48), bar(24), bar(2), bar(5, boundary=ra.Boundary("pinned", "free")), CURVED,
                                  ra.Beam(0.4, ra.Section.circle(0.003), STEEL, elements=88, boundary=ra.Boundary("clamped", "free"))],
                         ids=["free-48", "free-24", "free-2", "pinned-5", "curved", "clamped-88"])  # fmt: skip
def test_filter_kernel_matches_a_plain_banded_solve(beam):
    """The lockstep kernel (halves, separators, lanes) is the linear map of a plain banded
    Cholesky solve of the same filter matrix, to round-off, on every stress component;
    twice in a row, after a solve that met a NaN (no state is left behind in its scratch)."""
    s = FilteredLieGroupScheme(beam, DT)
    rng = np.random.default_rng(7)
    one, zero = np.ones(6), np.zeros(6)  # unit stiffness, no ε0: rows 0–5 are the stresses
    work = np.zeros((12, beam.nodes))
    work[0, 0] = np.nan
    _filter_stresses(work, one, zero, *s._filter)
    for _ in range(2):
        sigma = rng.normal(size=(beam.elements, 6)) * beam.stiffness * 1e-4
        want = _banded_reference(s._A, s._s, sigma.ravel()).reshape(beam.elements, 6)
        work = rng.normal(size=(12, beam.nodes))  # junk in the unused column and the output rows
        work[:6, :-1] = sigma.T
        _filter_stresses(work, one, zero, *s._filter)
        got = work[6:, :-1].T
        assert np.all(np.abs(got - want) <= 1e-12 * np.abs(want).max(axis=0)), np.abs(got - want).max(axis=0) / np.abs(want).max(axis=0)


def _kicked(beam, amp=1e-4):
    v = np.zeros((beam.nodes, 6))
    xs = np.arange(beam.nodes) * beam.spacing_m
    v[:, 4] = amp * np.exp(-(((xs - 0.03) / 0.03) ** 2))  # smooth kick near one end
    return v


def ringing_partials(n_el, filter_beta=None):
    """``(f, f_lin, pred, exact)`` (Hz) of the seven bending partials below 5 kHz of the
    free steel bar kicked at small amplitude, one step per sample at 48 kHz: as the
    scheme rings them (ten fitted over 0.1 s, so that none leaks into the seven), the §5
    modes, the modes at the filter's phase ``arccos(1 − xφ(x)/2)/Δt``, exact Timoshenko."""
    s_ = ra.Section.circle(0.005)
    exact = np.asarray(ref.timoshenko_bending_frequencies(
        "free-free", 10, 0.5, STEEL.density_kg_m3, STEEL.young_pa, STEEL.shear_modulus_pa,
        s_.area_m2, s_.second_moments_m4[1], s_.shear_coefficient(STEEL.poisson),
    ))  # fmt: skip
    assert exact[6] < 5000 < exact[7]
    beam = bar(n_el)
    lm = ra.linear_model(beam)
    assert lm.omega_max * DT > 5  # far beyond the explicit limit 2
    fa = lm.frequencies_hz
    f_lin = np.array([fa[np.argmin(np.abs(fa - e))] for e in exact])
    s = FilteredLieGroupScheme(beam, DT, filter_beta=filter_beta)
    s.set_velocity(_kicked(beam))
    s.set_recording([0])
    n = 4800
    rec = np.zeros((n, 1, 13))
    s.advance(n, rec_out=rec)
    t = np.arange(1, n + 1) * DT
    c = None if filter_beta is None else margin_kept_c(filter_beta)
    pred = numerical_phase(2 * math.pi * f_lin * DT, filter_beta, c) / (2 * math.pi * DT)
    f, _ = fit_sinusoids(t, rec[:, 0, 11], pred)
    return f[:7], f_lin[:7], pred[:7], exact[:7]


def test_partials_ring_at_the_filtered_phase_and_within_a_cent_of_timoshenko():
    """Small amplitude, one step per sample at 48 kHz (ω_max Δt > 13): each bending
    partial rings at arccos(1 − xφ(x)/2)/Δt of the §5 mode (to 0.06 cent), ≈ −(ωΔt)⁴/576
    flat; at N = 48 the seven partials below 5 kHz are within 1 cent of exact
    Timoshenko (N = 32: the mesh's −0.84 cent at 4.3 kHz plus −0.31 from the step)."""
    assert ra.linear_model(bar(48)).omega_max * DT > 13
    f, f_lin, pred, exact = ringing_partials(48)
    assert np.abs(cents(f, pred)).max() < 0.06
    z = 2 * math.pi * f_lin * DT
    assert np.allclose(f / f_lin - 1, signed_warp(z), atol=2e-5)  # flat by ≈ (ωΔt)⁴/576
    assert np.all(cents(f, f_lin)[z**4 / 576 > 1e-4] < 0)
    assert np.abs(cents(f, exact)).max() < 1.0, np.round(cents(f, exact), 2)


def test_a_sharper_filter_offsets_the_flat_mesh_of_a_coarse_bar():
    """``filter_beta`` (docs/theory.md §15.7): φ = 1/(1 + βy + cy²) with the margin kept
    (``max xφ`` unchanged) rings each partial at its own phase arccos(1 − xφ(x)/2) (to
    0.06 cent); at β = 0.0753 the step is sharp by about the coarse mesh's flatness, and
    the seven partials of the bar at N = 24 are within 0.1 cent of exact Timoshenko
    (the mesh alone: −1.9; with the shipped β = 1/12, −2.2). Out-of-range values are refused."""
    beta = 0.0753
    assert margin_kept_c(1.0 / 12.0) == pytest.approx(FILTER_C, rel=1e-12)
    f, f_lin, pred, exact = ringing_partials(24, filter_beta=beta)
    assert np.abs(cents(f, pred)).max() < 0.06
    assert np.abs(cents(f, exact)).max() < 0.1, np.round(cents(f, exact), 3)
    assert np.abs(cents(f_lin, exact)).max() > 1.5  # the mesh alone is not (the test can fail)
    for bad in (0.01, 0.5, float("nan"), "0.08"):
        with pytest.raises(ra.ParameterError, match="filter_beta"):
            FilteredLieGroupScheme(bar(8), DT, filter_beta=bad)


def test_the_warp_of_a_filter_beta_follows_its_series():
    """With ``filter_beta`` the planner's time error (``signed_warp(z, β)``, from the exact
    phase arccos(1 − xφ(x)/2)) is the series ``(1/12 − β) z²/2`` (docs/theory.md §12.4):
    sharp below 1/12, flat above, to 1e-4 at ωΔt ≤ 0.02; ``None`` keeps −z⁴/576."""
    z = np.array([0.01, 0.02])
    for beta in (0.06, 0.0753, 0.1):
        series = (1.0 / 12.0 - beta) * z**2 / 2.0
        assert np.allclose(signed_warp(z, beta), series, rtol=1e-4)
    assert signed_warp(0.05) == pytest.approx(-(0.05**4) / 576.0, rel=1e-2)


def _crossing_strikes(strength, oversample, duration_s):
    """The steel bar, lossless, struck twice across (z then y) at ``strength``× the preset."""
    sc = ra.load_preset("steel-bar")
    imp = 2e-3 * strength
    ex = [ra.Strike(time_s=0.0, position_m=0.02, direction=(0, 0, 1), impulse_ns=imp, duration_s=2e-4, name="a"),
          ra.Strike(time_s=0.0031, position_m=0.31, direction=(0, 1, 0), impulse_ns=imp, duration_s=2e-4, name="b")]
    r = dataclasses.replace(sc.render, scheme="lgvi-filtered", duration_s=duration_s, normalize="none",
                            oversample=oversample, highpass_hz=0.0)  # fmt: skip
    scene = dataclasses.replace(sc, beam=dataclasses.replace(sc.beam, losses=None), excitations=ex, render=r)
    synth = Synth(scene)
    synth.prepare(48000, 240)
    rows = []
    for _ in range(int(round(duration_s * 200))):
        synth.process(240)
        d = synth.diagnostics()
        rows.append([d.energy_j, *d.angular_momentum, *d.linear_momentum])
    return np.array(rows), imp, synth.oversample


@pytest.mark.parametrize("strength, oversample, duration_s", [(300, 2, 0.3), (300, 1, 1.2), (30, 1, 0.3)])
def test_crossing_strikes_conserve_momentum_exactly_and_energy_without_drift(strength, oversample, duration_s):
    """Free bar, lossless, two crossing strikes: the linear momentum equals the impulse
    delivered (0, I, I) and the angular momentum stays constant after the strikes, both
    to 1e-9 of the impulse (discrete Noether); the energy stays in a band (the half-step
    kinetic energy at this step) and does not drift. Asked for one step per sample at
    300× (which blows up after 0.77 s, tests/test_planner_filtered.py) the synth substeps
    (§15.6) and the issue's 1.2 s run conserves."""
    rows, imp, k = _crossing_strikes(strength, oversample, duration_s)
    assert k == oversample or (strength == 300 and k > oversample)
    after = rows[2:]  # both strikes are over by 5 ms
    P, L, E = after[:, 4:], after[:, 1:4], after[:, 0]
    assert np.abs(P - [0.0, imp, imp]).max() < 1e-9 * imp
    assert np.abs(L - L[0]).max() < 1e-9 * imp * 0.5
    third = len(E) // 3
    assert np.ptp(E) < 0.25 * E.mean()  # measured: 0.18 at K = 1, 0.03 at K = 2
    assert abs(E[-third:].mean() - E[:third].mean()) < 0.01 * E.mean()


def test_energy_band_shrinks_with_the_step():
    """The band of the energy (half-step kinetic + elastic) narrows as Δt falls: a
    variational integrator's bounded energy error, not a drift."""
    bands = []
    for k in (1, 2, 4):
        rows, _, ran = _crossing_strikes(30, k, 0.1)
        assert ran == k
        E = rows[2:, 0]
        bands.append(np.ptp(E) / E.mean())
        half = len(E) // 2  # and no drift: the two halves' means agree within a tenth of the band
        assert abs(E[half:].mean() - E[:half].mean()) < 0.1 * np.ptp(E) + 1e-12 * E.mean(), k
    assert bands[0] > 1.5 * bands[1] > 1.5 * 1.5 * bands[2], bands


@pytest.mark.parametrize("beta, floor", [(None, 0.0), (0.0753, 0.0), (None, 2.0)], ids=["shipped", "beta", "floor"])
def test_off_axis_strike_twists_and_conserves_momentum(beta, floor):
    """A strike off the axis (force along z at 5 mm along y: moment r × F about e1)
    sets the bar twisting; linear momentum ends at the impulse and angular momentum is
    constant once the load is over, to 1e-9 (with another ``filter_beta`` or the floored
    filter of §15.11 too: the filtered potential still depends on the strains only)."""
    beam = bar(24, losses=None)
    s = FilteredLieGroupScheme(beam, DT, filter_beta=beta, filter_floor=floor)
    lm = LoadMap.empty()
    radius = 0.005
    lm.add(beam, 0.13, (0.0, 0.0, 1.0), 0, moment_nm=(radius * 1.0, 0.0, 0.0))
    s.set_loads(lm)
    imp = 0.2
    n_load = 20
    sig = np.zeros((1, n_load))
    ra.Strike(impulse_ns=imp, duration_s=n_load * DT).fill(0, DT, sig[0])
    s.advance(n_load, sig)
    d0 = s.diagnostics()
    assert abs(d0.linear_momentum[2] - imp) < 1e-9 * imp and np.abs(d0.linear_momentum[:2]).max() < 1e-9 * imp
    assert np.abs(s.xi[:, 0]).max() > 1.0  # it twists (rad/s about the axis)
    for _ in range(10):
        s.advance(480)
        d = s.diagnostics()
        assert np.abs(d.linear_momentum - d0.linear_momentum).max() < 1e-9 * imp
        assert np.abs(d.angular_momentum - d0.angular_momentum).max() < 1e-9 * imp * beam.length_m


def test_stable_at_any_step_without_losses():
    """At ω_max Δt ≈ 27 (13× the explicit limit 2), a random state of every mode: the
    invariant of the linearised scheme, ``T + ½ Σ h eⁿ·φ(Y)C eⁿ⁺¹``, keeps its value over
    4800 steps up to the nonlinearity, whose relative effect falls with the amplitude
    (x φ(x) < 4 for every mode, so no mode grows; measured 5.9e-6 at 1e-4, 6.0e-7 at
    1e-5, where round-off in the strain deviations begins)."""
    assert ra.linear_model(bar(16)).omega_max * 4 * DT > 25
    devs = [invariant_deviation(amp) for amp in (1e-4, 1e-5)]
    assert devs[0] < 1e-5 and devs[1] < 0.2 * devs[0], devs


def test_the_floored_filter_keeps_its_linearised_invariant():
    """The same with the floored filter (§15.11; ``filtered_energy()`` applies its numerator):
    measured 2.8e-5 at 1e-4 and 3.2e-6 at 1e-5 (the stiff modes, kept at x φ = 2, weigh more
    in the nonlinear error); without the numerator in ``filtered_energy`` 0.46 at 1e-5."""
    devs = [invariant_deviation(amp, filter_floor=2.0) for amp in (1e-4, 1e-5)]
    assert devs[0] < 5e-5 and devs[1] < 0.2 * devs[0], devs


def invariant_deviation(amp, filter_beta=None, filter_floor=0.0):
    """Largest relative change of ``filtered_energy()`` over 4800 steps of the lossless
    bar at N = 16, Δt = 4/48 kHz, from a random velocity of every node at ``amp``."""
    beam = bar(16, losses=None)
    s = FilteredLieGroupScheme(beam, 4 * DT, filter_beta=filter_beta, filter_floor=filter_floor)
    s.set_velocity(amp * np.random.default_rng(0).normal(size=(beam.nodes, 6)))
    e0 = s.filtered_energy()
    dev = 0.0
    for _ in range(10):
        s.advance(480)
        dev = max(dev, abs(s.filtered_energy() - e0) / e0)
    return dev


def test_losses_are_checked_by_jury():
    """With losses a step where the damped recursion of some mode grows is refused."""
    lossy = bar(8, losses=ra.Losses(t60_low_s=0.05, freq_low_hz=100.0, t60_high_s=1e-4, freq_high_hz=20000.0))
    with pytest.raises(ra.ParameterError, match="dt_s"):
        FilteredLieGroupScheme(lossy, DT)
    FilteredLieGroupScheme(lossy, DT, check_stability=False)


def test_work_precision_conservation_errors_of_a_free_bar():
    """The work–precision chart's conservation panel (studies/work_precision.py): on the free
    steel bar, losses off, the spatial momentum after the strike is constant to 1e-9 and
    the energy does not drift, for this scheme as for ``lgvi``."""
    from reissner_audio.studies.work_precision import conservation_errors

    for scheme in ("lgvi-filtered", "lgvi"):
        over = {"render.scheme": scheme, "beam.elements": 8, "render.duration_s": 0.05, "render.normalize": "none"}
        e = conservation_errors("steel-bar", over)
        assert e["momentum_error"] < 1e-9 and abs(e["energy_drift"]) < 0.01, (scheme, e)
    clamped = conservation_errors("whirling-rod", {**over, "render.scheme": "lgvi-filtered"})
    assert math.isnan(clamped["momentum_error"])  # a clamped end takes momentum
