"""Tests of ``"lgvi-planar-filtered"`` (docs/theory.md §15.9), the planar twin of
``"lgvi-filtered"``.

References the code does not produce: the 3D scheme it restricts (``"lgvi-filtered"``,
its own kernels), the conserved quantities (the impulse delivered, a free beam's constant
spatial momentum), the closed-form phase ``cos θ = 1 − xφ(x)/2`` of each in-plane mode of
the linear model (§5, an eigen-solve the scheme does not use).
"""
from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

import reissner_audio as ra
from reissner_audio.engine.planner import _in_plane
from reissner_audio.model.loads import LoadMap
from reissner_audio.presets.loader import list_presets
from reissner_audio.schemes.filtered import FilteredLieGroupScheme, margin_kept_c
from reissner_audio.schemes.planar import inplane_modes
from reissner_audio.schemes.planar_filtered import PlanarFilteredScheme
from reissner_audio.studies.analysis import fit_sinusoids

STEEL = ra.Material.steel()
DT = 1.0 / 48000.0


def bar(n=24, **kw) -> ra.Beam:
    return ra.Beam(0.5, ra.Section.circle(0.005), STEEL, elements=n, **kw)


def _kick(beam, amp):
    """A planar velocity: transverse (v2) near one end, a spin about z and an axial push."""
    v = np.zeros((beam.nodes, 6))
    xs = np.arange(beam.nodes) * beam.spacing_m
    v[:, 4] = amp * np.exp(-(((xs - 0.07) / 0.04) ** 2))
    v[:, 3] = 0.05 * amp * np.exp(-(((xs - 0.3) / 0.05) ** 2))
    v[:, 2] = 2.0 * amp * np.exp(-(((xs - 0.4) / 0.05) ** 2))
    return v


LOSSES = ra.Losses(t60_low_s=1.0, freq_low_hz=200.0, t60_high_s=0.1, freq_high_hz=5000.0)


@pytest.mark.parametrize("strain_map, losses, boundary, beta, floor", [
    ("cayley", LOSSES, ra.Boundary("free", "free"), 0.0793, 0.0),
    ("exp", None, ra.Boundary("clamped", "pinned"), None, 0.0),
    ("cayley", LOSSES, ra.Boundary("free", "free"), 0.0793, 2.0),
    ("exp", None, ra.Boundary("clamped", "pinned"), None, 3.0),
])  # fmt: skip
def test_a_planar_motion_steps_as_lgvi_filtered(strain_map, losses, boundary, beta, floor):
    """The filtered Lagrangian restricted to the plane is the planar one: on a planar
    motion at large amplitude (sections turned by a degree or more), with Kelvin–Voigt and
    drag losses or without, both strain maps, a moment and a force load, the shipped and
    the floored filter (``filter_floor``, docs/theory.md §15.11: the planar twin's numerator
    on the in-plane rows), the planar twin steps as the 3D ``"lgvi-filtered"`` to round-off."""
    beam = bar(16, strain_map=strain_map, boundary=boundary, losses=losses)
    lm = LoadMap.empty()
    lm.add(beam, 0.21, (0.3, 1.0, 0.0), 0, moment_nm=(0.0, 0.0, 0.004))
    sig = np.zeros((1, 600))
    ra.Strike(impulse_ns=0.3, duration_s=20 * DT).fill(0, DT, sig[0])
    runs = []
    for cls in (PlanarFilteredScheme, FilteredLieGroupScheme):
        s = cls(beam, DT, filter_beta=beta, filter_floor=floor)
        s.set_velocity(_kick(beam, 2.0))
        s.set_loads(lm)
        s.advance(600, sig)
        runs.append((s.q, s.r, s.xi))
    (qp, rp, xp), (q3, r3, x3) = runs
    assert np.abs(xp[:, [2, 4]]).max() * DT * 16 / 0.5 > 1e-3  # a large motion (not the linear regime)
    assert np.abs(qp[:, 3]).max() > 0.004  # sections turned by a degree or more (q_z = sin θ/2)
    for a, b in ((qp, q3), (rp, r3), (xp, x3)):
        assert np.abs(a - b).max() <= 1e-12 * np.abs(b).max()


@pytest.mark.parametrize("n, boundary", [(16, ra.Boundary("free", "free")), (40, ra.Boundary("pinned", "clamped"))])
def test_the_in_plane_filter_is_the_in_plane_block_of_phi_of_y(n, boundary):
    """One solve with the in-plane factor (the 3D scheme's ``filter_solve``, through its
    compiled wrapper: strains in rows 0–2, stresses out in rows 6–8) against a dense solve
    of the in-plane block of the 3D filter, ``σ̃ = S A⁻¹ S⁻¹ σ``, to 1e-13 with junk in the
    scratch; and that block decouples (the 3D filter couples no in-plane stress with an
    out-of-plane one about a planar rest shape)."""
    import scipy.linalg

    from reissner_audio.schemes.filtered import _filter_stresses
    from reissner_audio.schemes.planar_filtered import inplane_filter

    beam = bar(n, boundary=boundary)
    A, s6, _, _ = inplane_filter(beam, DT, 0.08, margin_kept_c(0.08))
    inside = (6 * np.arange(n)[:, None] + [2, 3, 4]).ravel()
    assert np.abs(A[np.ix_(np.setdiff1d(np.arange(len(s6)), inside), inside)]).max() == 0.0
    a_in, s_in = A[np.ix_(inside, inside)], s6[inside]  # the in-plane block cut here, not by inplane_filter
    s = PlanarFilteredScheme(beam, DT, filter_beta=0.08)
    rng = np.random.default_rng(5)
    ch, ce = beam.stiffness[[2, 3, 4]] / beam.spacing_m, np.zeros(3)
    for _ in range(2):
        work = rng.normal(size=(12, beam.nodes))  # strains in rows 0–2, junk elsewhere
        s._filt[4][:] = np.nan
        _filter_stresses(work, ch, ce, *s._filt)
        sigma = (ch[:, None] * work[:3, :n]).T.ravel()
        want = (s_in * scipy.linalg.solve(a_in, sigma / s_in, assume_a="pos")).reshape(n, 3).T
        got = work[6:9, :n]
        assert np.abs(got - want).max() <= 1e-13 * np.abs(want).max()


@pytest.mark.parametrize("strain_map, boundary, kappa3", [
    ("cayley", ra.Boundary("free", "free"), 0.0),
    ("exp", ra.Boundary("pinned", "clamped"), 1.5),
])  # fmt: skip
def test_the_hidden_potential_ratio_is_the_dense_one(strain_map, boundary, kappa3):
    """The pilot's ``V/V_Δt`` (banded, the in-plane factor) against a dense solve over
    all 6N stresses with the 3D filter operator (``σ̃ = S A⁻¹ S⁻¹ σ``), to 1e-12, on a
    large planar motion (strains in the stiff modes: the ratio well above 1), straight or
    curved about e3 (a stress-free curvature, so ``C ε0`` enters)."""
    import scipy.linalg

    from reissner_audio.model._rows import element_strains
    from reissner_audio.schemes.filtered import filter_operator

    beam = bar(20, strain_map=strain_map, boundary=boundary, curvature_per_m=(0.0, 0.0, kappa3), losses=None)
    s = PlanarFilteredScheme(beam, DT)
    s.set_velocity(_kick(beam, 20.0))
    s.advance(3)
    A, sc = filter_operator(beam, DT)
    e = element_strains(s.q, s.r, beam.strain_map_code) / beam.spacing_m - beam.stress_free_strain
    sigma = (beam.stiffness * e).ravel()
    v_filtered = e.ravel() @ (sc * scipy.linalg.solve(A, sigma / sc, assume_a="pos"))
    want = (e.ravel() @ sigma) / v_filtered
    got = s.hidden_potential_ratio()
    assert want > 1.01, want
    assert abs(got / want - 1.0) < 1e-12, (got, want)


def test_momentum_is_the_impulse_and_the_angular_momentum_constant():
    """Free bar, lossless, one step per sample: a strike with a moment about z delivers
    its impulse (x, y) exactly and the angular momentum about z stays constant once the
    load is over, to 1e-9 of the impulse, through a motion that turns the sections."""
    beam = bar(24, losses=None)
    s = PlanarFilteredScheme(beam, DT, filter_beta=0.08)
    lm = LoadMap.empty()
    d = np.array([0.6, 0.8, 0.0])
    lm.add(beam, 0.13, tuple(d), 0, moment_nm=(0.0, 0.0, 0.01))
    s.set_loads(lm)
    imp, n_load = 0.2, 20
    sig = np.zeros((1, n_load))
    ra.Strike(impulse_ns=imp, duration_s=n_load * DT).fill(0, DT, sig[0])
    s.advance(n_load, sig)
    d0 = s.diagnostics()
    assert np.abs(d0.linear_momentum - imp * d).max() < 1e-9 * imp
    for _ in range(10):
        s.advance(480)
        di = s.diagnostics()
        assert np.abs(di.linear_momentum - imp * d).max() < 1e-9 * imp
        assert abs(di.angular_momentum[2] - d0.angular_momentum[2]) < 1e-9 * imp * beam.length_m
        assert np.abs(di.angular_momentum[:2]).max() == 0.0 and di.linear_momentum[2] == 0.0
    assert np.abs(s.xi[:, 2]).max() * DT > 1e-4  # it moved (rad per step)


def test_filtered_energy_stays_in_a_band_without_drift():
    """Lossless free bar at large amplitude, 1 s at one step per sample: the energy of the
    modified Lagrangian ``T + V_Δt`` (:meth:`filtered_energy`) stays in a narrow band and
    its mean does not drift (a symplectic integrator's bounded error)."""
    beam = bar(24, losses=None)
    s = PlanarFilteredScheme(beam, DT)
    s.set_velocity(_kick(beam, 1.0))
    e = []
    for _ in range(60):
        s.advance(800)
        e.append(s.filtered_energy())
    e = np.array(e)
    third = len(e) // 3
    assert np.ptp(e) < 2e-3 * e.mean(), np.ptp(e) / e.mean()
    assert abs(e[-third:].mean() - e[:third].mean()) < 0.2 * np.ptp(e) + 1e-12 * e.mean()


def _filtered_phase(z: float, beta: float) -> float:
    """The phase per step (rad) of a mode at ``ωΔt = z`` from the closed form of
    docs/theory.md §15.4/§15.7, written out here (not the package's φ): ``cos θ = 1 −
    xφ(x)/2``, ``x = z²``, ``φ = 1/(1 + βx + cx²)``, with ``c`` the one that keeps the
    stability margin ``max xφ = 1/(2√c + β)`` at the shipped filter's ``1/(2√c₀ + 1/12)``,
    ``c₀ = (1 + μ)/144``, ``μ = 0.1``: ``c = (2√c₀ + 1/12 − β)²/4``."""
    c0 = 1.1 / 144.0
    c = (2.0 * math.sqrt(c0) + 1.0 / 12.0 - beta) ** 2 / 4.0
    x = z * z
    return math.acos(1.0 - 0.5 * x / (1.0 + beta * x + c * x * x))


@pytest.mark.parametrize("which", ["bend", "axial", "top"])
def test_each_linear_mode_steps_at_the_filtered_phase(which):
    """Started in one in-plane mode of the discrete linear model at 0.1 µm, the scheme
    rings at ``θ/Δt`` with ``cos θ = 1 − xφ(x)/2``, ``x = (ωΔt)²`` (β = 0.08, c kept) to
    2e-6: a bending mode, the first axial mode and the highest in-plane mode (ωΔt ≈ 13.5,
    where the explicit scheme's limit is 2; it rings at a low numerical frequency)."""
    beam = bar(32)
    w, shapes = inplane_modes(beam)
    el = w > 1.0
    w, shapes = w[el], shapes[:, el]
    axial = np.abs(shapes.reshape(beam.nodes, 6, -1)[:, 3, :]).max(axis=0) > np.abs(shapes.reshape(beam.nodes, 6, -1)[:, 4, :]).max(axis=0)
    k = {"bend": 3, "axial": int(np.flatnonzero(axial)[0]), "top": len(w) - 1}[which]
    beta = 0.08
    theta = _filtered_phase(w[k] * DT, beta)
    if which == "top":
        assert w[k] * DT > 10
    phi = shapes[:, k].reshape(beam.nodes, 6)
    v = phi * (1e-7 * w[k] / np.abs(phi[:, 3:]).max())
    s = PlanarFilteredScheme(beam, DT, filter_beta=beta, check_stability=False)
    s.set_velocity(v)
    node = int(np.argmax(np.abs(phi[:, 3:]).max(axis=1)))
    axis = int(np.argmax(np.abs(phi[node, 3:])))
    s.set_recording([node])
    n = 4800
    rec = np.zeros((n, 1, 13))
    s.advance(n, rec_out=rec)
    x = rec[:, 0, axis] - rec[0, 0, axis]
    f_pred = theta / (2 * math.pi * DT)
    f_fit, _ = fit_sinusoids(np.arange(1, n + 1) * DT, x, [f_pred])
    assert abs(f_fit[0] / f_pred - 1) < 2e-6, (f_fit[0], f_pred, w[k] / (2 * math.pi))


def _planar_presets():
    """``(name, beam)`` of every planar preset (turned into x–y); a chart the scheme does
    not step (the strings' ``"mean6"``) replaced by Cayley on the same mesh."""
    out = []
    for name, _ in list_presets():
        moved = _in_plane(ra.load_preset(name))[0]
        if moved is not None:
            beam = moved.beam
            if beam.strain_map not in PlanarFilteredScheme.strain_maps:
                beam = dataclasses.replace(beam, strain_map="cayley")
            out.append((name, beam, moved.render.sample_rate_hz))
    return out


def test_stable_at_one_step_per_sample_on_every_planar_preset():
    """Every shipped planar preset without pretension, on its mesh with its losses, at one
    step per sample: the damped recursion is accepted (Jury) and a small random in-plane
    state of every node loses energy (``T + V_Δt``, it never grows) over 2400 steps. The
    strings (600 N): their unfiltered geometric stiffness makes a mode grow at one step
    per sample (it blew up in 14 steps), which the scheme refuses; at two it is stable."""
    found = _planar_presets()
    assert {"steel-bar", "pinned-strip", "steel-string", "chime-tube"} <= {n for n, _, _ in found}
    rng = np.random.default_rng(3)
    for name, beam, fs in found:
        k = 1
        if beam.boundary.tension_n != 0.0:
            with pytest.raises(ra.ParameterError, match="pretensioned"):
                PlanarFilteredScheme(beam, 1.0 / fs)
            k = 2
        s = PlanarFilteredScheme(beam, 1.0 / (k * fs))
        v = np.zeros((beam.nodes, 6))
        v[:, [2, 3, 4]] = rng.normal(size=(beam.nodes, 3)) * [1e-4 / beam.spacing_m, 1e-4, 1e-4]
        s.set_velocity(v)
        e0 = s.filtered_energy()
        e = [e0]
        for _ in range(4):
            s.advance(600)
            e.append(s.filtered_energy())
        assert np.all(np.isfinite(e)) and np.all(np.diff(e) <= 1e-9 * e0), (name, e)


def test_refusals():
    """Out-of-range ``filter_beta``, a mean chart and a rest shape out of the plane are
    refused, naming the field."""
    for bad in (0.01, 0.5, float("nan"), "0.08"):
        with pytest.raises(ra.ParameterError, match="filter_beta"):
            PlanarFilteredScheme(bar(8), DT, filter_beta=bad)
    with pytest.raises(ra.ParameterError, match="strain_map"):
        PlanarFilteredScheme(bar(8, strain_map="mean"), DT)
    with pytest.raises(ra.ParameterError, match="curvature"):
        PlanarFilteredScheme(bar(8, curvature_per_m=(0.0, 1.0, 0.0)), DT)
