"""The planner and the nonlinear default run ``"lgvi-filtered"`` (docs/theory.md §12.7,
§15.6) where it is the cheapest scheme within the tolerance, and its renders meet that
tolerance against references the code did not produce: exact Timoshenko partials
(Timoshenko 1921, clamped–free and free–free) and the blow-up of the unsubstepped step.
"""
from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

import reference_solutions as ref
import reissner_audio as ra
from reissner_audio.engine.planner import filtered_oversample, nonlinear_choice, nonlinear_scheme, plan
from reissner_audio.engine.rigid import excitation_load_map
from reissner_audio.schemes.filtered import FilteredLieGroupScheme
from reissner_audio.studies.analysis import fit_sinusoids


def cents(f, f_ref):
    return 1200.0 * np.log2(np.asarray(f) / np.asarray(f_ref))


def exact_partials(beam, bc, band_hz=10_000.0):
    m, s = beam.material, beam.section
    f = np.asarray(ref.timoshenko_bending_frequencies(
        bc, 12, beam.length_m, m.density_kg_m3, m.young_pa, m.shear_modulus_pa, s.area_m2, s.second_moments_m4[1],
        s.shear_coefficient(m.poisson)))  # fmt: skip
    return f[f < band_hz]


def quiet(scene, factor=1e-3):
    """The scene at ``factor`` × its strikes, lossless, unfiltered: its small-amplitude partials."""
    ex = [dataclasses.replace(e, impulse_ns=e.impulse_ns * factor) for e in scene.excitations]
    render = dataclasses.replace(scene.render, highpass_hz=0.0, normalize="none", tail="cut")
    return dataclasses.replace(scene, beam=dataclasses.replace(scene.beam, losses=None), excitations=ex, render=render)


def forced_3d_steel_bar(**render):
    """The shipped steel bar plus a strike across the first (along y, 3.1 ms later)."""
    sc = ra.load_preset("steel-bar")
    across = dataclasses.replace(sc.excitations[0], time_s=0.0031, position_m=0.31, direction=(0.0, 1.0, 0.0), name="across")
    return dataclasses.replace(sc, excitations=[*sc.excitations, across], render=dataclasses.replace(sc.render, **render))


def measured(res, scene, exact, band_hz, channel=0):
    """Frequencies (Hz) of the partials ``exact`` below ``band_hz``, fitted together with
    the ones up to 2 × band (undamped, lossless) from 5 ms after the last excitation ends."""
    t = np.arange(res.audio.shape[0]) / res.sample_rate_hz
    after = t > max(e.end_s for e in scene.excitations) + 5e-3
    f, _ = fit_sinusoids(t[after], res.audio[after, channel], exact)
    return f[exact < band_hz]


def test_whirling_rod_runs_on_lgvi_filtered_within_a_cent_of_timoshenko():
    """The whirling rod ships with render.model = "nonlinear" and no scheme: it renders on
    lgvi-filtered (lgvi needs K = 30 at N = 88), and at small amplitude its partials
    below 5 kHz are within the 1-cent tolerance of exact clamped–free Timoshenko."""
    scene = quiet(ra.load_preset("whirling-rod", {"render.duration_s": 0.25}))
    assert nonlinear_scheme(scene)[0] == "lgvi-filtered"
    res = ra.render(scene)
    assert res.scheme == "lgvi-filtered"
    exact = exact_partials(scene.beam, "clamped-free")
    f = measured(res, scene, exact, 5000.0)
    assert len(f) >= 6
    err = cents(f, exact[: len(f)])
    assert np.abs(err).max() < scene.render.tolerance_cents, np.round(err, 2)


def test_the_forced_3d_steel_bar_is_planned_on_lgvi_filtered_within_a_cent():
    """The steel bar struck twice across cannot stay in a plane; planned for 1 cent below
    5 kHz with a nonlinear scheme it runs on lgvi-filtered at two steps per sample (one
    would fold its stiff modes into the audible band, docs/theory.md §15.12) with
    a sharper filter (β < 1/12, docs/theory.md §15.7) that offsets a mesh no finer than
    the shipped one (N ≤ 32), and the render's partials meet the tolerance against exact
    free–free Timoshenko, where that mesh with the shipped filter (β = 1/12) does not."""
    scene = quiet(forced_3d_steel_bar(duration_s=0.12), 1.0)
    p = plan(scene, tolerance_cents=1.0, allow_linear=False, max_elements=48)
    assert p.scheme == "lgvi-filtered" and not p.planar and p.elements <= 32, (p.scheme, p.elements)
    assert p.oversample == 2 and 0.05 <= p.filter_beta < 1 / 12 and p.scene.render.filter_beta == p.filter_beta
    exact = exact_partials(scene.beam, "free-free")
    res = ra.render(p.scene)
    assert res.scheme == "lgvi-filtered"
    f = measured(res, scene, exact, 5000.0, channel=1)
    assert len(f) == 7
    err = cents(f, exact[:7])
    assert np.abs(err).max() < 1.0, np.round(err, 2)
    shipped = ra.render(dataclasses.replace(p.scene, render=dataclasses.replace(p.scene.render, filter_beta="auto")))
    assert np.abs(cents(measured(shipped, scene, exact, 5000.0, channel=1), exact[:7])).max() > 1.0


def test_render_filter_beta_is_checked_and_reaches_the_scheme():
    """``render.filter_beta``: "auto" (the shipped 1/12 outside the planner) or a number
    in [0.05, 0.2], refused otherwise naming the field; a number reaches the
    lgvi-filtered scheme a Synth runs."""
    for bad in (0.3, 0.01, "sharp", True):
        with pytest.raises(ra.ParameterError, match="render.filter_beta"):
            ra.load_preset("steel-bar", {"render.filter_beta": bad})
    over = {"render.scheme": "lgvi-filtered", "render.oversample": 1, "beam.elements": 8}
    for value, beta in (("auto", None), (0.0753, 0.0753)):
        synth = ra.Synth(ra.load_preset("steel-bar", {**over, "render.filter_beta": value}))
        synth.prepare(48000, 64)
        assert synth._scheme._beta == beta


def test_the_nonlinear_default_puts_a_planar_bar_on_the_planar_filtered_scheme():
    """The shipped steel bar moves in a plane: lgvi-planar-filtered at two steps per sample
    (one folds its stiff modes into the audible band, §15.12) with β planned on its mesh (docs/theory.md §15.9: 0.054 cent at worst against
    lgvi-planar's 0.54 at K = 9, which it ran before); the same mesh forced into 3D takes
    lgvi-filtered with a sharper filter."""
    assert ra.render("steel-bar", {"render.duration_s": 0.01}).scheme == "lgvi-planar-filtered"
    name, k, beta = nonlinear_choice(ra.load_preset("steel-bar"))
    assert name == "lgvi-planar-filtered" and k == 2 and 0.05 <= beta < 1 / 12, (name, k, beta)
    name, k, beta = nonlinear_choice(forced_3d_steel_bar())
    assert name == "lgvi-filtered" and k == 2 and 0.05 <= beta < 1 / 12, (name, k, beta)


def test_the_nonlinear_default_of_the_forced_3d_bar_is_in_tune_on_its_own_mesh():
    """``render.model = "nonlinear"`` with no scheme on the forced-3D bar's own 32 elements:
    lgvi-filtered at one step per sample with the β planned on that mesh, its partials
    below 5 kHz within 1 cent of exact free–free Timoshenko (the shipped 1/12: 1.15 cents
    flat there, docs/theory.md §15.7)."""
    scene = quiet(forced_3d_steel_bar(duration_s=0.12), 1.0)
    assert scene.render.model == "nonlinear" and scene.render.scheme is None and scene.beam.elements == 32
    res = ra.render(scene)
    assert res.scheme == "lgvi-filtered"
    exact = exact_partials(scene.beam, "free-free")
    f = measured(res, scene, exact, 5000.0, channel=1)
    assert len(f) == 7
    err = cents(f, exact[:7])
    assert np.abs(err).max() < 1.0, np.round(err, 2)


def _direct(scene, oversample, duration_s):
    """``scene``'s excitations on the scheme itself at ``oversample`` (no substeps)."""
    dt = 1.0 / (oversample * scene.render.sample_rate_hz)
    s = FilteredLieGroupScheme(scene.beam, dt)
    s.set_loads(excitation_load_map(scene.beam, scene.loads))
    n = int(round(duration_s / dt))
    sig = np.zeros((len(scene.loads), n))
    for i, e in enumerate(scene.loads):
        e.fill(0, dt, sig[i])
    s.advance(n, sig)
    return s


def test_the_pilot_substeps_where_one_step_blows_up():
    """The whirling rod as shipped blows up at one step per sample within 5 ms
    (InstabilityError, no NaN): the pilot of its strikes asks for more steps, at which
    it stays finite; its quiet twin needs none."""
    scene = ra.load_preset("whirling-rod")
    with pytest.raises(ra.InstabilityError):
        _direct(scene, 1, 0.005)
    k = filtered_oversample(scene, 1)
    assert k >= 2
    s = _direct(scene, k, 0.03)
    assert np.all(np.isfinite(s.xi)) and s.hidden_potential_ratio() < 2.0
    assert filtered_oversample(quiet(scene), 1) == 1


def _planar_run(scene, oversample, duration_s, beta):
    """``scene``'s strikes on lgvi-planar-filtered at ``oversample``; True if it stays finite."""
    from reissner_audio.schemes import SCHEMES

    dt = 1.0 / (oversample * scene.render.sample_rate_hz)
    s = SCHEMES["lgvi-planar-filtered"](scene.beam, dt, check_stability=False, filter_beta=beta)
    s.set_loads(excitation_load_map(scene.beam, scene.loads))
    n = int(round(duration_s / dt))
    sig = np.zeros((len(scene.loads), n))
    for i, e in enumerate(scene.loads):
        e.fill(0, dt, sig[i])
    try:
        s.advance(n, sig)
    except ra.InstabilityError:
        return False
    return bool(np.all(np.isfinite(s.xip)))


def test_the_pilot_s_steps_for_a_tuned_strip_note_are_the_fewest_its_strike_survives():
    """The pinned strip tuned to D3 on the preset's mesh (N = 32: 0.18 m, ω_max 1.7× the
    preset's) gets K = 6 from the pilot: its ladder starts at the fold-free K = 3
    (docs/theory.md §15.12) and doubles; 6 is not an over-cautious check but the fewest steps
    on it at which the preset's strike — the voice's at velocity 127 — does not blow up: at
    K/2 the scheme's own run of it raises InstabilityError within 6 ms, and at a quarter of
    the impulse K/2 stays finite (the pilot reads the amplitude, §15.6, docs/instrument.md)."""
    import reissner_audio.engine.voice as voice_mod
    from reissner_audio.engine.synth import Synth

    inst = ra.Instrument.from_preset("pinned-strip", None, voices=1, threads=1)
    inst.prepare(48_000, 256)
    syn = Synth(inst.tuned(50).scene, switching=False)
    syn.nonlinear_defaults = voice_mod.LEAPFROG_SCHEMES + voice_mod.MODAL_SCHEMES
    syn.prepare(48_000, 256)
    scene, k = syn.scene, syn.oversample
    assert syn.scheme_name == "lgvi-planar-filtered" and scene.beam.elements == 32 and k == 6
    beta = scene.render.filter_beta_value
    assert not _planar_run(scene, k // 2, 0.006, beta)
    assert _planar_run(scene, k, 0.03, beta)
    weak = dataclasses.replace(scene, excitations=tuple(dataclasses.replace(e, impulse_ns=0.25 * e.impulse_ns)
                                                        for e in scene.excitations))  # fmt: skip
    assert _planar_run(weak, k // 2, 0.03, beta)


def test_stability_map_cells_at_the_longest_step_are_within_5_cents():
    """The stability map's hardest cells (pinned strip, N = 8, ω_max Δt = 32, strengths
    0.1 and 0.3: 36 and ~800 cents off at one step) stay within 5 cents of the lgvi
    reference, the scheme substepping for the amplitude (docs/theory.md §15.6)."""
    from reissner_audio.studies.stability import stability_map

    m = stability_map("pinned-strip", "lgvi-filtered", omega_dt=(32.0,), strengths=(0.1, 0.3),
                      overrides={"beam.elements": 8}, duration_s=0.1)  # fmt: skip
    for row in m.cells:
        c = row[0]
        assert c.status == "stable" and c.error_cents < 5.0, c
        assert c.message.startswith("substepped") and c.oversample > 1


def crossing_strikes(strength):
    """The steel bar, lossless, struck twice across (z, then y 3.1 ms later) at ``strength``×
    the preset: the issue's crossing-strike test."""
    sc = ra.load_preset("steel-bar")
    imp = 2e-3 * strength
    ex = [ra.Strike(time_s=0.0, position_m=0.02, direction=(0, 0, 1), impulse_ns=imp, duration_s=2e-4, name="a"),
          ra.Strike(time_s=0.0031, position_m=0.31, direction=(0, 1, 0), impulse_ns=imp, duration_s=2e-4, name="b")]
    return dataclasses.replace(sc, beam=dataclasses.replace(sc.beam, losses=None), excitations=ex)


@pytest.mark.parametrize("strength", [300, 100])
def test_the_pilot_foresees_the_crossing_strikes_blow_up(strength):
    """At 300× the crossing strikes blow up after about 0.8 s at one step per sample
    (InstabilityError, never NaN); the pilot (their first 8 ms) asks for more steps,
    at which 1.2 s stays finite. At 100× one step stays finite and the pilot keeps it."""
    scene = crossing_strikes(strength)
    k = filtered_oversample(scene, 1)
    if strength == 300:
        with pytest.raises(ra.InstabilityError):
            _direct(scene, 1, 1.2)
        assert k >= 2
    else:
        assert k == 1
    assert np.all(np.isfinite(_direct(scene, k, 1.2).xi))
