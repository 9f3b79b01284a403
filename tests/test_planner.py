"""The scene planner: the model it picks meets its tolerance against references the
code did not produce (exact Timoshenko partials), and it models no more than needed."""
from __future__ import annotations

import dataclasses

import numpy as np
import pytest

import reference_solutions as ref
import reissner_audio as ra
from reissner_audio.engine.planner import nonlinear_shift_cents, plan, turn_about_axis
from reissner_audio.schemes.planar_filtered import FILTERED_SCHEMES, PLANAR_TWINS


def bar_scene(impulse_ns, boundary=("free", "free"), n=16):
    beam = ra.Beam(0.5, ra.Section.circle(0.005), ra.Material.steel(), elements=n, boundary=ra.Boundary(*boundary))
    return ra.Scene(beam, [ra.Strike(position_m=0.13, impulse_ns=impulse_ns)], [ra.Pickup(0.0 if boundary[0] == "free" else 0.2)],
                    ra.RenderSettings(duration_s=0.1))  # fmt: skip


def test_a_quiet_scene_gets_the_linear_model_and_a_loud_held_one_the_nonlinear():
    assert plan(bar_scene(1e-5), band_hz=2000).model == "linear"
    loud = plan(bar_scene(0.3, ("pinned", "pinned")), band_hz=2000)
    assert loud.model == "nonlinear" and loud.scheme in ra.SCHEMES
    assert any("nonlinear model is needed" in r for r in loud.reasons)


def test_the_plan_says_when_its_estimates_no_longer_describe_gliding_partials():
    """Above GLIDE_CENTS of estimated shift the reasons carry the caveat, below not."""
    from reissner_audio.engine.planner import GLIDE_CENTS, excitation_amplitude_m

    quiet, loud = bar_scene(0.01, ("pinned", "pinned")), bar_scene(0.3, ("pinned", "pinned"))
    shifts = [nonlinear_shift_cents(s, excitation_amplitude_m(s)) for s in (quiet, loud)]
    assert shifts[0] < GLIDE_CENTS < shifts[1], shifts
    has = [any("partials glide" in r for r in plan(s, band_hz=2000).reasons) for s in (quiet, loud)]
    assert has == [False, True]


def test_the_chosen_mesh_meets_the_tolerance_against_exact_timoshenko():
    """Free–free bar, partials below 3 kHz: the planned mesh's partials are within the
    tolerance of the exact Timoshenko values, and half as many elements are not."""
    tol = 2.0
    p = plan(bar_scene(1e-5), tolerance_cents=tol, band_hz=3000)
    m, s = ra.Material.steel(), ra.Section.circle(0.005)
    exact = np.asarray(ref.timoshenko_bending_frequencies(
        "free-free", 8, 0.5, m.density_kg_m3, m.young_pa, m.shear_modulus_pa, s.area_m2,
        s.second_moments_m4[1], s.shear_coefficient(m.poisson)))  # fmt: skip
    exact = exact[exact < 3000]

    def worst(n):
        f = ra.linear_model(ra.Beam(0.5, s, m, elements=n)).modes_of("bend3")[: len(exact)]
        return np.abs(1200 * np.log2(f / exact)).max()

    assert worst(p.elements) < tol
    assert worst(p.elements // 2) > 0.5 * tol  # the plan is not wastefully fine


def test_a_planar_scene_is_planned_on_its_planes_partials_only():
    """The pinned strip struck and heard along z excites only its x–z partials: the plan
    counts those (its torsion and edgewise bending need a finer mesh), and the planned
    mesh's z-bending partials below 5 kHz meet the tolerance against the closed-form
    pinned–pinned Timoshenko frequencies (Timoshenko 1921)."""
    tol = 1.0
    quiet = {"excitation[0].impulse_ns": 1e-6}
    planar = plan(ra.load_preset("pinned-strip", quiet), tolerance_cents=tol)
    struck_out = ra.load_preset("pinned-strip", {**quiet, "excitation[0].direction": [0.0, 0.1, 0.995]})
    full = plan(struck_out, tolerance_cents=tol)  # a rectangle struck a little out of its plane: 3D
    assert any("planned turned" in r for r in planar.reasons) and not full.turned
    assert planar.elements < full.elements, (planar.elements, full.elements)
    b = ra.load_preset("pinned-strip").beam
    m, sec = b.material, b.section
    exact = ref.timoshenko_pinned_pinned_closed_form(
        40, b.length_m, m.density_kg_m3, m.young_pa, m.shear_modulus_pa, sec.area_m2, sec.second_moments_m4[0],
        sec.shear_coefficient(m.poisson))  # fmt: skip
    exact = exact[exact < 5000]
    f = ra.linear_model(dataclasses.replace(b, elements=planar.elements)).modes_of("bend2")[: len(exact)]
    assert len(exact) >= 8 and np.abs(1200 * np.log2(f / exact)).max() < tol


def test_nonlinear_estimate_follows_woinowsky_krieger_to_first_order():
    scene = bar_scene(1e-3, ("pinned", "pinned"))
    rg = scene.beam.section.radius_of_gyration_m[0]
    for a in (0.1, 0.3):
        est = nonlinear_shift_cents(scene, a * rg)
        exact = 1200 * np.log2(float(ref.woinowsky_krieger_frequency_ratio(a)))
        assert est == pytest.approx(exact, rel=0.02)


def test_model_auto_renders_with_the_planned_scheme():
    scene = bar_scene(1e-5)
    auto = ra.Scene(scene.beam, scene.excitations, scene.pickups, ra.RenderSettings(duration_s=0.02, model="auto"))
    r = ra.render(auto)
    assert r.scheme == plan(scene).scheme and np.all(np.isfinite(r.audio))


def test_bad_tolerance_is_refused():
    with pytest.raises(ra.ParameterError, match="tolerance_cents"):
        plan(bar_scene(1e-5), tolerance_cents=0)


def test_a_scene_moving_in_x_z_is_planned_planar_and_renders_the_same_turned():
    """The steel bar is struck along z: turned a quarter turn about x it moves in x–y, and
    the planar scheme's render equals the 3D scheme's render of the original scene (the
    explicit schemes only: at one step per sample lgvi-filtered on a finer mesh costs about
    the same)."""
    scene = ra.load_preset("steel-bar", overrides={"render.duration_s": 0.03, "render.normalize": "none"})
    p = plan(scene, allow_linear=False, schemes=("lgvi-planar", "lgvi"))
    assert p.model == "nonlinear" and p.scheme == "lgvi-planar" and p.planar
    k = p.oversample
    a = ra.render(ra.load_preset("steel-bar", overrides={
        "render.duration_s": 0.03, "render.normalize": "none", "render.scheme": "lgvi", "render.oversample": k,
        "beam.elements": p.elements,
    })).audio  # fmt: skip
    b = ra.render(p.scene).audio
    assert np.abs(a).max() > 0
    assert np.abs(a - b).max() < 1e-9 * np.abs(a).max()


def test_turning_swaps_a_rectangles_bending_planes():
    scene = ra.load_preset("pinned-strip")
    turned = turn_about_axis(scene)
    f, g = ra.linear_model(scene.beam), ra.linear_model(turned.beam)
    assert np.allclose(f.modes_of("bend2")[:4], g.modes_of("bend3")[:4], rtol=1e-9)
    assert np.allclose(f.modes_of("bend3")[:4], g.modes_of("bend2")[:4], rtol=1e-9)
    assert all(e.direction[1] == 1.0 for e in turned.excitations)  # struck along z → along y
    assert turn_about_axis(turned).beam.section == scene.beam.section  # a half turn: the same section


def test_space_and_time_errors_add_with_their_signs_within_the_tolerance():
    """The steel bar, nonlinear: the planned mesh's discrete partials, run through the
    explicit scheme's leapfrog map at the planned step (closed form
    ``(2/Δt) asin(ωΔt/2)``), are within 1 cent of exact Timoshenko below 5 kHz — though
    the mesh alone is off by more than 80 % of it (the sharp time map offsets the flat mesh)."""
    scene = ra.load_preset("steel-bar")
    p = plan(scene, tolerance_cents=1.0, band_hz=5000, allow_linear=False, schemes=("lgvi-planar", "lgvi"))
    m, s = scene.beam.material, scene.beam.section
    exact = np.asarray(ref.timoshenko_bending_frequencies(
        "free-free", 8, 0.5, m.density_kg_m3, m.young_pa, m.shear_modulus_pa, s.area_m2,
        s.second_moments_m4[1], s.shear_coefficient(m.poisson)))  # fmt: skip
    exact = exact[exact < 5000]
    f = ra.linear_model(p.scene.beam).modes_of("bend3")[: len(exact)]
    dt = 1.0 / (p.oversample * scene.render.sample_rate_hz)
    stepped = np.arcsin(np.pi * f * dt) / (np.pi * dt)
    assert np.abs(1200 * np.log2(stepped / exact)).max() < 1.0
    assert np.abs(1200 * np.log2(f / exact)).max() > 0.8  # the mesh alone would not fit the 80 % budget
    assert p.errors_cents["total"] < 0.8


def test_render_uses_the_planar_scheme_for_a_planar_scene_with_the_same_signal():
    o = {"render.duration_s": 0.03, "render.normalize": "none", "beam.elements": 12}
    auto = ra.render("steel-bar", o)  # struck along z: turned into x–y
    pinned = ra.render("steel-bar", {**o, "render.scheme": "lgvi"})
    assert auto.scheme == "lgvi-planar" and pinned.scheme == "lgvi"
    assert np.abs(auto.audio - pinned.audio).max() < 1e-9 * np.abs(pinned.audio).max()
    # diagnostics come back in the scene's frame: momenta turned back, as the 3D run's
    with_diag = ra.render("steel-bar", o, diagnostics_every_s=0.01)
    diag_3d = ra.render("steel-bar", {**o, "render.scheme": "lgvi"}, diagnostics_every_s=0.01).diagnostics
    assert with_diag.scheme == "lgvi-planar"
    assert np.allclose(with_diag.diagnostics[:, 1], diag_3d[:, 1], rtol=1e-9)  # energy
    momenta = diag_3d[:, 2:]
    assert np.abs(momenta).max() > 0 and np.abs(with_diag.diagnostics[:, 2:] - momenta).max() < 1e-9 * np.abs(momenta).max()


def test_an_auto_synth_turns_live_strikes_with_its_planned_scene():
    """``render.model = "auto"`` may plan the scene turned about x (a loud bar struck along
    z runs on the planar scheme in x–y); a live strike along z must land as the same
    strike: the output equals the 3D scheme's on the unturned scene with that strike."""
    o = {"render.normalize": "none", "excitation[0].impulse_ns": 2.0}  # 1000×: nonlinear
    auto = ra.Synth(ra.load_preset("steel-bar", {**o, "render.model": "auto"}))
    auto.prepare(48000, 512)
    planned = auto.scene.render
    assert planned.scheme in PLANAR_TWINS and auto._rotation is not None
    twin = {"render.scheme": PLANAR_TWINS[planned.scheme], "render.oversample": auto.oversample,
            "beam.elements": auto.scene.beam.elements}  # fmt: skip
    if planned.scheme in FILTERED_SCHEMES:  # the 3D twin with the same filter (docs/theory.md §15.9)
        twin["render.filter_beta"] = planned.filter_beta_value
    ref = ra.Synth(ra.load_preset("steel-bar", {**o, **twin}))
    ref.prepare(48000, 512)
    out = []
    for synth in (auto, ref):
        synth.strike(0.3, 1e-3, (0.0, 0.0, 1.0), offset_frames=16)
        out.append(np.concatenate([synth.process(480) for _ in range(2)]))
    assert np.abs(out[1]).max() > 0
    assert np.abs(out[0] - out[1]).max() < 1e-9 * np.abs(out[1]).max()
    # a live strike out of the plane: the planned run moves into 3D and stays the 3D run
    for synth in (auto, ref):
        synth.strike(0.41, 1e-3, (0.0, 1.0, 0.0), offset_frames=8)
        out.append(np.concatenate([synth.process(480) for _ in range(2)]))
    assert auto.scheme_name == PLANAR_TWINS[planned.scheme]
    assert np.abs(out[2] - out[3]).max() < 1e-9 * np.abs(out[3]).max()
