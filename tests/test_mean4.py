"""The curvature-coupled mean charts (issue 11, item 2): ``strain_map = "mean4"``
(docs/theory.md §3.2.1), the mean chart plus ``(b/2) Σ h (κ_{k+1} − κ_k)²`` on the bending
strains with ``b = −T h²/360``, which cancels the tension term's O(h⁴) error, and
``"mean6"`` (§3.2.2, pinned–pinned), which retunes it (``b = −T h²/288 − EI/120``, a
local ``−T h²/120``, lumping ``3ρA h²/40``) to cancel the bending term's O(h⁴) as well.

References: the exact pinned pretensioned Timoshenko string (``reference_solutions``,
through tests/test_preset_tuning.py) for the pitch; the discrete Noether theorem (the
potential is a function of the body-frame strains alone) for the momentum.
"""
from __future__ import annotations

import dataclasses
import functools
import math

import numpy as np
import pytest

import reissner_audio as ra
from reissner_audio.errors import ParameterError
from reissner_audio.model.lie import cay_s, qmul_s, qrot_s
from reissner_audio.model.loads import LoadMap
from reissner_audio.presets.loader import load_preset
from reissner_audio.schemes.lgvi import LieGroupScheme
from reissner_audio.schemes.planar import PlanarLieGroupScheme
from test_preset_tuning import exact_frequencies_hz, family_frequencies_hz, played_hz

PARTIALS = 20


def _played_cents(scene) -> np.ndarray:
    """Cents of the first 20 played partials against the exact string, both planes."""
    _, dt = scene.oversampling()
    rows = []
    for fam in ("bend2", "bend3"):
        exact = exact_frequencies_hz(scene.beam, fam, PARTIALS)
        f = played_hz(family_frequencies_hz(scene.beam, fam)[:PARTIALS], scene.render.scheme_name, dt)
        rows.append(1200 * np.log2(f / exact))
    return np.array(rows)


@pytest.mark.parametrize("name", ["steel-string", "hammered-string"])
def test_the_strings_play_20_partials_within_1_cent(name):
    """At their defaults (48 elements, "mean6", the shipped oversampling K = 11) both
    strings play their first 20 partials (to 5.15 kHz) within 1 cent of the exact pinned
    pretensioned Timoshenko string (measured: worst −0.14 cent); so does "mean4" at 64
    elements (−0.28); the plain mean chart is 4.35 and 1.49 cents sharp at the 20th on
    those meshes."""
    scene = load_preset(name)
    assert scene.beam.elements <= 64 and scene.beam.strain_map == "mean6"
    assert np.abs(_played_cents(scene)).max() < 1.0
    if name == "hammered-string":
        return  # the same beam as the steel string's
    assert np.abs(_played_cents(load_preset(name, {"beam.strain_map": "mean4", "beam.elements": 64}))).max() < 1.0
    for n in (scene.beam.elements, 64):
        assert np.abs(_played_cents(load_preset(name, {"beam.strain_map": "mean", "beam.elements": n}))).max() > 1.0


def test_the_planner_now_plans_the_string_in_tune():
    """``render.model = "auto"`` on the steel string (before: no mesh up to 128 elements
    met 1 cent, +13.7 cents at 128): the plan's partials below 5 kHz are within 1 cent
    of the exact string (measured: 48 elements of "mean6", lgvi-planar at K = 11, worst
    −0.08; with "mean4" 48 at K = 10, −0.62)."""
    from reissner_audio.engine.planner import plan
    from test_preset_tuning import tuning_errors_cents

    p = plan(load_preset("steel-string", {"render.model": "auto"}))
    assert p.elements <= 64
    assert max(abs(c) for *_, c in tuning_errors_cents(p.scene)) < 1.0


@functools.lru_cache(maxsize=None)
def _string_space_cents(n: int, chart: str) -> np.ndarray:
    beam = dataclasses.replace(load_preset("steel-string").beam, elements=n, strain_map=chart)
    return 1200 * np.log2(family_frequencies_hz(beam, "bend2")[:PARTIALS] / exact_frequencies_hz(beam, "bend2", PARTIALS))


def _string_cents(n: int, chart: str, partial: int) -> float:
    return float(_string_space_cents(n, chart)[partial - 1])


def test_mean4_removes_the_tension_terms_fourth_order_error_and_mean6_the_bendings():
    """Space error alone (linear model, no time step) of the steel string's partials 5 and
    10 at N = 32, 48, 64: the mean chart converges at fourth order (its tension term's
    (κh)⁴; measured orders 4.0–4.5) and "mean4" cancels that term: its error is below a
    quarter of the mean chart's at every N (measured ratios 0.06–0.21). What remains
    (bending and shear terms, and the O((κh)²(κr)²) terms of the Timoshenko section that
    every mesh has) falls at order 2.3–2.9 here (partial 10: −0.147, −0.047, −0.023 cent);
    "mean6" also cancels the bending term's (κh)⁴, and is below "mean4" at partials 10
    and 20 on every mesh (partial 20: −3.80, −0.41, −0.25 against −9.76, −1.21, −0.45)."""
    ns = (32, 48, 64)
    for partial in (5, 10):
        mean = [_string_cents(n, "mean", partial) for n in ns]
        mean4 = [_string_cents(n, "mean4", partial) for n in ns]
        for a, b, na, nb in zip(mean, mean[1:], ns, ns[1:]):
            assert 3.5 < math.log(a / b) / math.log(nb / na) < 4.7
        for m, m4 in zip(mean, mean4):
            assert abs(m4) < 0.25 * abs(m)
        assert math.log(mean4[0] / mean4[-1]) / math.log(ns[-1] / ns[0]) > 2.3
    for partial in (10, 20):
        for n in ns:
            assert abs(_string_cents(n, "mean6", partial)) < abs(_string_cents(n, "mean4", partial))


def test_mean6_cancels_the_pinned_beams_bending_error():
    """Without pretension only the bending part of "mean6" acts (the coupling −EI/120 and
    the lumping 3/40): the pinned strip's worst partial below 5 kHz, both planes, against
    the exact pinned–pinned Timoshenko beam, is less than half the plain scheme's at 24
    and 32 elements (measured −1.12 and −0.34 against −3.29 and −0.99 cents)."""
    for n in (24, 32):
        worst = {}
        for chart in ("cayley", "mean6"):
            beam = dataclasses.replace(load_preset("pinned-strip").beam, elements=n, strain_map=chart)
            e = []
            for fam in ("bend2", "bend3"):
                exact = exact_frequencies_hz(beam, fam, 40)
                exact = exact[exact < 5000.0]
                e += list(1200 * np.log2(family_frequencies_hz(beam, fam)[: len(exact)] / exact))
            worst[chart] = np.abs(e).max()
        assert worst["mean6"] < 0.5 * worst["cayley"]


class _PrestrainedBeam(ra.Beam):
    """A free beam whose stress-free length is 0.2 % short: the axial force at the rest
    length makes the "mean4" coupling act (the kernels read its T = C₃(1 − ε0₃)), which a
    free beam otherwise never has; the potential is still a function of the strains."""

    @property
    def stress_free_strain(self) -> np.ndarray:
        e0 = super().stress_free_strain
        e0[3] -= 2e-3
        return e0


class _PrestrainedMean6(_PrestrainedBeam):
    """The same free beam stepped with the "mean6" potential and lumping (which a beam
    refuses unless pinned–pinned: its free ends would be second order; Noether does not
    care): the kernels get the code, the masses the 3/40 lumping."""

    @property
    def strain_map_code(self) -> int:
        return 4

    @property
    def node_inertia(self) -> np.ndarray:
        j = self.inertia.copy()
        j[1:3] += j[3] * self.spacing_m**2 * 0.075
        return j


def _free_beam(chart: str) -> ra.Beam:
    cls, chart = (_PrestrainedMean6, "mean4") if chart == "mean6" else (_PrestrainedBeam, chart)
    return cls(0.5, ra.Section.circle(0.005), ra.Material.steel(), elements=16, strain_map=chart)


def _bent_state(beam: ra.Beam, planar: bool):
    """A smooth configuration turned by tens of degrees (in the x–y plane if ``planar``)."""
    n, h = beam.nodes, beam.spacing_m
    s = np.linspace(0.0, 1.0, n)
    kappa = np.array([0.0, 0.0, 2.5]) if planar else np.array([1.5, 2.0, -2.5])
    q, r = np.zeros((n, 4)), np.zeros((n, 3))
    q[0, 0] = 1.0
    for j in range(n - 1):
        t = cay_s(*(h * kappa / beam.length_m * (1 + 0.3 * np.sin(3 * s[j]))), h, 0.0, 0.0)
        q[j + 1] = qmul_s(*q[j], *t[:4])
        r[j + 1] = r[j] + np.array(qrot_s(*q[j], *t[4:]))
    return q, r


@pytest.mark.parametrize("chart", ["mean4", "mean6"])
@pytest.mark.parametrize("cls", [LieGroupScheme, PlanarLieGroupScheme])
def test_mean4_keeps_the_spatial_momentum_and_an_impulse_adds_exactly_itself(cls, chart):
    """Lossless free beam, bent through tens of degrees and struck by a smooth pulse: the
    spatial linear momentum changes by the impulse to 1e-9 of it; the coupling does act
    (the motion differs from the plain mean chart's)."""
    planar = cls is PlanarLieGroupScheme
    force = np.array([0.4, 3.0, 0.0]) if planar else np.array([0.4, 3.0, -2.0])
    n_steps, n_on = 1500, 300
    runs = {}
    for name in (chart, "mean"):
        beam = _free_beam(name)
        dt = LieGroupScheme.default_step_s(beam)
        s = cls(beam, dt)
        s.set_configuration(*_bent_state(beam, planar))
        loads = LoadMap.empty()
        loads.add(beam, 0.2, force, 0)
        s.set_loads(loads)
        d0 = s.diagnostics()
        pulse = np.sin(np.pi * np.arange(n_steps) / n_on) ** 2 * (np.arange(n_steps) < n_on)
        s.advance(n_steps, pulse[None, :])
        d = s.diagnostics()
        runs[name] = s.r.copy()
        impulse = force * pulse.sum() * dt
        assert np.linalg.norm(d.linear_momentum - d0.linear_momentum - impulse) <= 1e-9 * np.linalg.norm(impulse)
    assert np.abs(runs[chart] - runs["mean"]).max() > 1e-9


@pytest.mark.parametrize("chart", ["mean4", "mean6"])
@pytest.mark.parametrize("cls", [LieGroupScheme, PlanarLieGroupScheme])
def test_mean4_free_motion_keeps_both_momenta_at_large_amplitude(cls, chart):
    """No load: angular and linear momentum kept to 1e-11 over 2000 steps of a beam bent
    through tens of degrees and spinning (discrete Noether with the coupled potential)."""
    planar = cls is PlanarLieGroupScheme
    beam = _free_beam(chart)
    s = cls(beam, LieGroupScheme.default_step_s(beam))
    s.set_configuration(*_bent_state(beam, planar))
    v = np.zeros((beam.nodes, 6))
    x = np.linspace(-0.5, 0.5, beam.nodes)
    v[:, 2], v[:, 3], v[:, 4] = 30.0, 0.5, 2.0 * x  # spin about z and translate
    if not planar:
        v[:, 1], v[:, 5] = 10.0 * x, 1.0
    s.set_velocity(v)
    d0 = s.diagnostics()
    s.advance(2000)
    d = s.diagnostics()
    for p0, p in ((d0.angular_momentum, d.angular_momentum), (d0.linear_momentum, d.linear_momentum)):
        assert np.linalg.norm(p - p0) < 1e-11 * np.linalg.norm(p0)


@pytest.mark.parametrize("chart", ["mean4", "mean6"])
@pytest.mark.parametrize("cls", [LieGroupScheme, PlanarLieGroupScheme])
def test_mean4_forces_are_the_gradient_of_the_potential_the_diagnostics_report(cls, chart):
    """The scheme is variational with the coupled potential: at rest (ξ = 0) the reported
    energy is the potential, and its Hessian under the bending rotation of a node and of
    its neighbours (central differences) is the stiffness the linear model builds from the
    kernels' forces — including the coupling's entries two nodes away."""
    beam = dataclasses.replace(load_preset("steel-string").beam, elements=12, losses=None, strain_map=chart)
    from reissner_audio.model.beam import rest_configuration
    from reissner_audio.model.linear import linear_model

    K = linear_model(beam).stiffness_matrix
    q0, r0 = rest_configuration(beam)
    s = cls(beam, LieGroupScheme.default_step_s(beam))
    comp, node = (2, 5) if cls is PlanarLieGroupScheme else (1, 5)  # a bending rotation (in-plane for planar)

    def energy(*pairs):
        q, r = q0.copy(), r0.copy()
        for j, a in pairs:
            d = np.zeros(6)
            d[comp] = a
            t = cay_s(*d)
            q[j] = qmul_s(*q0[j], *t[:4])
            r[j] = r0[j] + np.array(qrot_s(*q0[j], *t[4:]))
        s.set_configuration(q, r)
        s.set_velocity(np.zeros((beam.nodes, 6)))
        return s.diagnostics().energy_j

    e = 1e-4  # rad
    for other in (node, node + 1, node + 2):  # the coupling reaches two nodes away
        if other == node:
            hess = (energy((node, e)) - 2 * energy() + energy((node, -e))) / e**2
        else:
            hess = (energy((node, e), (other, e)) - energy((node, e), (other, -e))
                    - energy((node, -e), (other, e)) + energy((node, -e), (other, -e))) / (4 * e * e)  # fmt: skip
        k = K[6 * node + comp, 6 * other + comp]
        assert abs(hess - k) < 1e-8 * abs(K[6 * node + comp, 6 * node + comp])
    # the coupling's entry two nodes away, b/h (on ψ_j ψ_{j+2}), to 1e-6 of itself
    far = K[6 * node + comp, 6 * (node + 2) + comp]
    assert far != 0.0 and abs(hess - far) < 1e-6 * abs(far)


@pytest.mark.parametrize("chart", ["mean4", "mean6"])
def test_mean4_is_refused_where_it_is_not_stepped(chart):
    """lgvi-filtered and intrinsic do not step the coupling; a curved beam has no mean
    chart; "mean6" wants both ends pinned and segment lumping."""
    over = {"beam.elements": 16, "beam.strain_map": chart, "render.duration_s": 0.01, "render.tail": "cut"}
    for scheme in ("lgvi-filtered", "intrinsic"):
        with pytest.raises(ParameterError) as err:
            ra.render("steel-string", {**over, "render.scheme": scheme})
        assert "strain_map" in str(err.value)
    rod = dict(length_m=0.5, section=ra.Section.circle(0.005), material=ra.Material.steel())
    with pytest.raises(ParameterError) as err:
        ra.Beam(**rod, curvature_per_m=(0, 0, 1.0), strain_map=chart)
    assert "strain_map" in str(err.value)
    if chart == "mean6":
        pinned = ra.Boundary("pinned", "pinned")
        for kw in ({}, {"boundary": ra.Boundary("pinned", "clamped")}, {"boundary": pinned, "inertia_lumping": "point"}):
            with pytest.raises(ParameterError) as err:
                ra.Beam(**rod, strain_map=chart, **kw)
            assert "strain_map" in str(err.value)
        ra.Beam(**rod, strain_map=chart, boundary=pinned)
