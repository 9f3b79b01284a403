"""Physics of the explicit Lie-group integrator against references it did not produce:
conservation laws, closed-form static shapes, exact impulses, the linearised model."""
from __future__ import annotations

import math

import numpy as np
import pytest

import reissner_audio as ra
from reissner_audio.model import lie
from reissner_audio.studies.analysis import fit_sinusoids
from reissner_audio.schemes.lgvi import LieGroupScheme

STEEL = ra.Material.steel()


def bar(n=16, **kw) -> ra.Beam:
    return ra.Beam(0.5, ra.Section.circle(0.005), STEEL, elements=n, **kw)


def body_momenta(s: LieGroupScheme) -> np.ndarray:
    """Body momentum ``D(−Δt ξ)ᵀ 𝕁 ξ`` of every node after a step (docs/theory.md §3), with
    each node's 6×6 inertia per length (:meth:`Beam.node_mass_matrices`)."""
    b = s.beam
    J = b.node_mass_matrices() / (b.spacing_m * b.node_weights)[:, None, None]
    return np.array([lie.dcayinv_T(-s.dt_s * x, Jj @ x) for x, Jj in zip(s.xi, J)])


def large_rotation_state(beam: ra.Beam, seed: int):
    """A beam bent and twisted through tens of degrees (smooth, so no grid-scale
    waves), with random smooth velocities carrying momentum in every direction."""
    rng = np.random.default_rng(seed)
    n = beam.nodes
    s = np.linspace(0.0, 1.0, n)
    q = np.zeros((n, 4))
    r = np.zeros((n, 3))
    kappa = np.array([1.5, 2.0, -2.5]) / beam.length_m  # total turns ~ 1–1.4 rad
    q[0] = [1, 0, 0, 0]
    for j in range(n - 1):
        x = beam.spacing_m * np.array([*kappa * (1 + 0.3 * np.sin(3 * s[j])), 1.0, 0.0, 0.0])
        t = lie.cay_s(*x)
        q[j + 1] = lie.qmul_s(*q[j], *t[:4])
        r[j + 1] = r[j] + np.array(lie.qrot_s(*q[j], *t[4:]))
    c = rng.normal(size=(3, 6))
    v = c[0] + np.outer(s, c[1]) + np.outer(s**2, c[2])
    v[:, :3] *= 20.0  # rad/s
    v[:, 3:] *= 1.0  # m/s
    return q, r, v


def test_spatial_momentum_is_conserved_at_large_amplitude():
    beam = bar(16)
    s = LieGroupScheme(beam, LieGroupScheme.default_step_s(beam))
    q, r, v = large_rotation_state(beam, seed=1)
    s.set_configuration(q, r)
    s.set_velocity(v)
    d0 = s.diagnostics()
    turned = []
    for _ in range(10):
        s.advance(1000)
        d = s.diagnostics()
        for p0, p in ((d0.angular_momentum, d.angular_momentum), (d0.linear_momentum, d.linear_momentum)):
            assert np.linalg.norm(p - p0) < 1e-11 * np.linalg.norm(p0)
        turned.append(2 * np.degrees(np.arccos(np.clip(np.abs(np.sum(s.q * q, axis=1)), 0, 1))).max())
    assert max(turned) > 20.0, "the test must turn sections by tens of degrees"


@pytest.mark.parametrize("lumping", ["segment", "point"])
def test_energy_is_bounded_without_drift_over_a_million_steps(lumping):
    """At the default step (segment lumping: 7× point lumping's on this coarse bar) the
    energy oscillates, O(Δt), about a constant; at a 1.36 µs step within 2 %."""
    beam = bar(8, inertia_lumping=lumping)
    for dt, band_max in ((LieGroupScheme.default_step_s(beam), None), (1.36e-6, 0.02)):
        s = LieGroupScheme(beam, dt)
        v = np.zeros((beam.nodes, 6))
        v[:, 5] = 0.5 * np.cos(np.linspace(0, np.pi, beam.nodes))  # ~mm amplitude, nonlinear regime
        v[:, 4] = 0.3 * np.sin(np.linspace(0, np.pi, beam.nodes))
        s.set_velocity(v)
        e = []
        for _ in range(1000):
            s.advance(1000)
            e.append(s.diagnostics().energy_j)
        e = np.array(e)
        mean = e.mean()
        band = e.max() - e.min()
        if band_max is not None:
            assert band < band_max * mean  # O(Δt) oscillation of the half-step kinetic energy
        first, last = e[:100].mean(), e[-100:].mean()
        assert abs(last - first) < 0.1 * band + 1e-12 * mean  # no secular drift


def test_rigid_body_limit_keeps_kirchhoff_casimirs():
    """With no elasticity every node is a free rigid body: the Lie–Poisson Casimirs
    |f|² and m·f of its body momentum are exact invariants of the discrete flow."""
    soft = ra.Material(7850.0, 1e-30, 0.3)
    beam = ra.Beam(0.5, ra.Section.rectangle(0.03, 0.01), soft, elements=2)
    dt = 1e-4
    s = LieGroupScheme(beam, dt, n_iter=20)
    rng = np.random.default_rng(4)
    v = rng.normal(size=(3, 6))
    v[:, :3] *= 30.0  # |ω Δt| ~ 5e-3, tens of turns in 10⁴ steps
    s.set_velocity(v)
    s.advance(1)
    mu0 = body_momenta(s)
    s.advance(10_000)
    mu = body_momenta(s)
    f2_0, f2 = np.sum(mu0[:, 3:] ** 2, 1), np.sum(mu[:, 3:] ** 2, 1)
    mf_0, mf = np.sum(mu0[:, :3] * mu0[:, 3:], 1), np.sum(mu[:, :3] * mu[:, 3:], 1)
    assert np.allclose(f2, f2_0, rtol=1e-12, atol=0)
    assert np.allclose(mf, mf_0, rtol=1e-12, atol=0)
    assert not np.allclose(mu[:, :3], mu0[:, :3], rtol=1e-3), "the bodies must actually tumble"


@pytest.mark.parametrize("strain_map, tol", [("exp", 1e-12), ("cayley", None)])
def test_end_moment_rolls_a_cantilever_into_a_circle(strain_map, tol):
    """M = 2πEI/L at the tip of a cantilever: a circle of radius L/2π, the tip back at
    the clamp (pure bending, exact for any section). Exp strains: exact at any N;
    Cayley strains: O(h²)."""
    sec, L = ra.Section.circle(0.005), 0.2
    EI = STEEL.young_pa * sec.second_moments_m4[1]
    moment = 2 * math.pi * EI / L
    gaps = {}
    for n in (8, 16):
        beam = ra.Beam(L, sec, STEEL, elements=n, boundary=ra.Boundary("clamped", "free"),
                       losses=ra.Losses(0.004, 0.004), strain_map=strain_map)  # fmt: skip
        ramp = 0.02
        sol = ra.solve(
            beam, 0.05, dt_s=LieGroupScheme.default_step_s(beam, 0.75),
            loads=[ra.Load((0, 0, 0), L, moment_nm=(0, 0, moment),
                           signal=lambda t: np.where(t < ramp, 0.5 - 0.5 * np.cos(np.pi * t / ramp), 1.0))],
        )  # fmt: skip
        r = sol.scheme.r
        assert np.abs(sol.scheme.xi).max() < 1e-6, "brought to rest by the losses"
        centre = np.array([0.0, L / (2 * math.pi), 0.0])
        radius_err = np.abs(np.linalg.norm(r - centre, axis=1) / (L / (2 * math.pi)) - 1).max()
        gaps[n] = np.linalg.norm(r[-1] - r[0]) / L
        if tol is not None:
            assert gaps[n] < tol and radius_err < tol
    if tol is None:
        assert gaps[16] < 0.06
        assert 3.0 < gaps[8] / gaps[16] < 5.0  # second order in h


def test_impulse_changes_momentum_by_exactly_the_impulse():
    beam = bar(16)
    dt = LieGroupScheme.default_step_s(beam)
    F = np.array([0.3, -2.0, 5.0])
    n_on = 200
    pulse = lambda t: np.where(t < (n_on - 0.5) * dt, np.sin(np.pi * t / (n_on * dt)) ** 2, 0.0)
    sol = ra.solve(beam, 400 * dt, dt_s=dt, loads=[ra.Load(F, 0.123, signal=pulse)], record_nodes=[3, 4])
    impulse = F * pulse(np.arange(400) * dt).sum() * dt
    dp = sol.momentum[-1, 3:] - sol.momentum[0, 3:]
    assert np.allclose(dp, impulse, rtol=1e-12, atol=1e-15)
    # and the angular momentum by the moment of the impulse about the origin, Σ r^n × F Δt
    j, t = beam.node_index(0.123)
    assert (j, round(t, 6)) == (3, round(0.123 / beam.spacing_m - 3, 6))
    r_prev = np.vstack([[beam.spacing_m * np.array([3, 0, 0]), beam.spacing_m * np.array([4, 0, 0])]])
    r_hist = np.concatenate([r_prev[None], sol.records[:-1, :, :3]], axis=0)  # H^n of each step
    w = np.array([1 - t, t])
    sig = pulse(np.arange(400) * dt)
    dL = sum(np.cross(r_hist[:, k], F) * (w[k] * sig * dt)[:, None] for k in range(2)).sum(axis=0)
    assert np.allclose(sol.momentum[-1, :3] - sol.momentum[0, :3], dL, rtol=1e-10, atol=1e-16)


def test_step_just_below_the_limit_runs_and_just_above_is_refused():
    beam = bar(8)
    limit = LieGroupScheme.stability_limit_s(beam)
    with pytest.raises(ra.ParameterError, match="dt_s"):
        LieGroupScheme(beam, 1.01 * limit)
    s = LieGroupScheme(beam, 0.99 * limit)
    rng = np.random.default_rng(2)
    s.set_velocity(1e-3 * rng.normal(size=(beam.nodes, 6)))
    peaks = []
    for _ in range(100):
        s.advance(1000)
        peaks.append(np.abs(s.xi).max())
    assert np.all(np.isfinite(s.xi))
    assert max(peaks[-10:]) < 3 * max(peaks[:10])  # bounded: no growth over 1e5 steps


def test_blow_up_raises_instability_error_and_no_nan_leaves_the_solver():
    beam = bar(8)
    s = LieGroupScheme(beam, 1.2 * LieGroupScheme.stability_limit_s(beam), check_stability=False)
    s.set_velocity(1e-3 * np.random.default_rng(3).normal(size=(beam.nodes, 6)))
    with pytest.raises(ra.InstabilityError) as info:
        s.advance(100_000)
    err = info.value
    assert 0 < err.step < 100_000 and 0 <= err.node < beam.nodes
    assert err.time_s == pytest.approx(err.step * s.dt_s)
    assert all(np.all(np.isfinite(a)) for a in (s.q, s.r, s.xi))
    with pytest.raises(ra.InstabilityError):  # stepping again raises too
        s.advance(1)


@pytest.mark.parametrize("mode", range(6))
def test_tiny_amplitude_partials_match_the_linear_model(mode):
    """Start in one mode of the linearised discrete model at 0.1 µm: the nonlinear
    scheme rings at that mode's (leapfrog-warped) frequency to 0.01 %."""
    beam = bar(32)
    lm = ra.linear_model(beam)
    dt = 0.85e-6
    w = lm.angular_frequencies
    k = lm.family_indices("bend3")[mode]
    phi = lm.mode_shapes[:, k].reshape(beam.nodes, 6)
    v = phi * (1e-7 * w[k] / np.abs(phi[:, 3:]).max())
    periods = 3
    n_steps = int(periods * 2 * math.pi / w[k] / dt)
    node = int(np.argmax(np.abs(phi[:, 3:]).max(axis=1)))
    sol = ra.solve(beam, n_steps * dt, dt_s=dt, initial_velocity=v, record_nodes=[node])
    axis = int(np.argmax(np.abs(phi[node, 3:])))
    x = sol.records[:, 0, axis] - sol.records[0, 0, axis]
    f_fit, _ = fit_sinusoids(sol.t_s, x, [w[k] / (2 * math.pi)])
    f_leapfrog = 2 / dt * math.asin(w[k] * dt / 2) / (2 * math.pi)
    assert abs(f_fit[0] / f_leapfrog - 1) < 1e-4
