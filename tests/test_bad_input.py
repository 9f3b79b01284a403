"""Every bad input to the physical model raises :class:`reissner_audio.ParameterError`
naming the offending field (dotted) and, in its message, the allowed range; valid edge
cases are accepted."""
from __future__ import annotations

import math
import re

import numpy as np
import pytest

import reissner_audio as ra
from reissner_audio.model.beam import MAX_ELEMENTS
from reissner_audio.schemes.lgvi import LieGroupScheme
from reissner_audio.schemes.modal import ModalScheme

STEEL = ra.Material.steel()
CIRCLE = ra.Section.circle(0.005)
NAN, INF = float("nan"), float("inf")


def bar(**kw) -> ra.Beam:
    kw.setdefault("elements", 8)
    return ra.Beam(0.5, CIRCLE, STEEL, **kw)


def raises_field(field: str, build, *must_mention: str) -> ra.ParameterError:
    """``build()`` raises a ParameterError for ``field`` whose message contains the
    field name, a non-empty allowed range, and every string of ``must_mention``."""
    with pytest.raises(ra.ParameterError) as info:
        build()
    err = info.value
    assert isinstance(err, ValueError) and isinstance(err, ra.ReissnerError)
    assert err.field == field, f"field {err.field!r}, expected {field!r} ({err})"
    msg = str(err)
    assert field in msg
    assert err.allowed and err.allowed in msg, msg
    for s in must_mention:
        assert s in msg, f"{s!r} not in {msg!r}"
    return err


def numbers_in(msg: str) -> list[float]:
    return [float(x) for x in re.findall(r"[-+]?\d+(?:\.\d+)?(?:[eE][-+]?\d+)?", msg)]


# ------------------------------------------------------------------ positive scalars
NOT_POSITIVE = [-1.0, 0.0, 0, -1e-300, NAN, INF, -INF, "abc", "", None, True, False, 1 + 2j, [1.0]]

POSITIVE_FIELDS = {
    "beam.length_m": lambda v: ra.Beam(v, CIRCLE, STEEL),
    "beam.material.density_kg_m3": lambda v: ra.Material(v, 200e9),
    "beam.material.young_pa": lambda v: ra.Material(7850.0, v),
    "beam.material.shear_pa": lambda v: ra.Material(7850.0, 200e9, shear_pa=v),
    "beam.section.radius_m": lambda v: ra.Section.circle(v),
    "beam.section.width_m": lambda v: ra.Section.rectangle(v, 0.004),
    "beam.section.thickness_m": lambda v: ra.Section.rectangle(0.012, v),
    "beam.section.outer_radius_m": lambda v: ra.Section.tube(v, 0.001),
    "beam.loss.t60_low_s": lambda v: ra.Losses(v, 0.5),
    "beam.loss.t60_high_s": lambda v: ra.Losses(2.0, v),
    "beam.loss.freq_low_hz": lambda v: ra.Losses(2.0, 0.5, freq_low_hz=v),
    "beam.loss.freq_high_hz": lambda v: ra.Losses(2.0, 0.5, freq_high_hz=v),
}


@pytest.mark.parametrize(
    "field, value",
    # shear_pa=None is valid: it means "derive G from Poisson's ratio"
    [(f, v) for f in POSITIVE_FIELDS for v in NOT_POSITIVE if not (f == "beam.material.shear_pa" and v is None)],
    ids=lambda x: x if isinstance(x, str) and x.startswith("beam.") else repr(x),
)
def test_non_positive_or_non_numeric_scalar_is_refused(field, value):
    raises_field(field, lambda: POSITIVE_FIELDS[field](value), "positive")


#: a valid value of each field (so that only its type is wrong when given as a string)
VALID = {
    "beam.length_m": 0.5, "beam.material.density_kg_m3": 7850.0, "beam.material.young_pa": 2e11,
    "beam.material.shear_pa": 7.7e10, "beam.section.radius_m": 0.005, "beam.section.width_m": 0.01,
    "beam.section.thickness_m": 0.004, "beam.section.outer_radius_m": 0.01, "beam.loss.t60_low_s": 3.0,
    "beam.loss.t60_high_s": 0.5, "beam.loss.freq_low_hz": 100.0, "beam.loss.freq_high_hz": 8000.0,
}  # fmt: skip


@pytest.mark.parametrize("field", POSITIVE_FIELDS)
def test_valid_values_are_accepted(field):
    POSITIVE_FIELDS[field](VALID[field])


@pytest.mark.parametrize("field", POSITIVE_FIELDS)
def test_numeric_string_is_refused(field):
    raises_field(field, lambda: POSITIVE_FIELDS[field](str(VALID[field])))


# ----------------------------------------------------------------------------- tube
@pytest.mark.parametrize("inner", [-1e-3, -1e-300, NAN, INF, "abc", True], ids=repr)
def test_tube_inner_radius_negative_or_non_numeric(inner):
    raises_field("beam.section.inner_radius_m", lambda: ra.Section.tube(0.01, inner), ">= 0")


@pytest.mark.parametrize("inner", [0.01, 0.010000001, 0.02])
def test_tube_inner_radius_at_or_above_outer(inner):
    err = raises_field("beam.section.inner_radius_m", lambda: ra.Section.tube(0.01, inner), "outer_radius_m")
    assert 0.01 in numbers_in(err.allowed)  # names the bound it must stay below


def test_tube_with_zero_inner_radius_is_a_solid_circle():
    t = ra.Section.tube(0.005, 0.0)
    c = ra.Section.circle(0.005)
    assert t.area_m2 == pytest.approx(math.pi * 0.005**2, rel=1e-15)
    assert t.second_moments_m4 == pytest.approx(c.second_moments_m4, rel=1e-15)
    assert t.shear_coefficient(0.3) == pytest.approx(c.shear_coefficient(0.3), rel=1e-15)


def test_unknown_section_shape():
    raises_field("beam.section.shape", lambda: ra.Section("hexagon", radius_m=0.01), "circle", "rectangle", "tube")


# -------------------------------------------------------------------------- Poisson
@pytest.mark.parametrize("nu", [-1.0, 0.5, 0.7, -3.0, NAN, INF, "0.3", True], ids=repr)
def test_poisson_ratio_outside_open_interval(nu):
    err = raises_field("beam.material.poisson", lambda: ra.Material(7850.0, 200e9, nu))
    assert {-1.0, 0.5} <= set(numbers_in(err.allowed)), err.allowed


def test_poisson_defaults_to_0_3_or_follows_the_shear_modulus():
    assert ra.Material(7850.0, 200e9).poisson == 0.3
    assert ra.Material(7850.0, 200e9, shear_pa=80e9).poisson == pytest.approx(0.25, rel=1e-14)
    # both given and inconsistent, or a shear modulus implying an impossible ν
    raises_field("beam.material.shear_pa", lambda: ra.Material(7850.0, 200e9, 0.3, shear_pa=50e9), "poisson")
    raises_field("beam.material.shear_pa", lambda: ra.Material(7850.0, 200e9, shear_pa=50e9), "(-1, 0.5)")


@pytest.mark.parametrize("nu", [0.49, -0.99, 0.0, 0.499999])
def test_poisson_ratio_edge_cases_are_accepted(nu):
    m = ra.Material(7850.0, 200e9, nu)
    assert m.poisson == nu
    assert m.shear_modulus_pa == pytest.approx(200e9 / (2 * (1 + nu)), rel=1e-15)
    ra.Beam(0.5, CIRCLE, m, elements=4)  # and a beam can be built from it


# ------------------------------------------------------------------------- boundary
@pytest.mark.parametrize("side", ["left", "right"])
@pytest.mark.parametrize("kind", ["hinged", "Free", "", None, 1])
def test_unknown_boundary_kind(side, kind):
    kw = {"left": "free", "right": "free", side: kind}
    raises_field(f"boundary.{side}", lambda: ra.Boundary(**kw), "free", "clamped", "pinned")


@pytest.mark.parametrize("ends", [("pinned", "free"), ("free", "clamped"), ("free", "free")])
def test_pretension_with_a_free_end(ends):
    raises_field("boundary.tension_n", lambda: ra.Boundary(*ends, tension_n=10.0), "both ends")


@pytest.mark.parametrize("tension", [-1.0, -1e-12, NAN, INF, "abc", True], ids=repr)
def test_negative_or_non_numeric_tension(tension):
    raises_field("boundary.tension_n", lambda: ra.Boundary("pinned", "pinned", tension_n=tension), ">= 0")


def test_tension_that_would_strain_the_beam_by_half():
    ea = STEEL.young_pa * CIRCLE.area_m2
    raises_field("boundary.tension_n", lambda: bar(boundary=ra.Boundary("pinned", "pinned", tension_n=0.5 * ea)))


def test_tension_with_both_ends_held_is_accepted():
    for ends in [("pinned", "clamped"), ("clamped", "pinned"), ("pinned", "pinned"), ("clamped", "clamped")]:
        b = bar(boundary=ra.Boundary(*ends, tension_n=10.0))
        assert b.boundary.tension_n == 10.0
    ra.Boundary("free", "free", tension_n=0.0)  # no tension: any ends


# ------------------------------------------------------------------------- elements
@pytest.mark.parametrize("n", [1, 0, -4, 2.5, 2.0, True, False, "8", None, NAN, MAX_ELEMENTS + 1], ids=repr)
def test_bad_element_count(n):
    err = raises_field("beam.elements", lambda: bar(elements=n), "integer")
    assert {2.0, float(MAX_ELEMENTS)} <= set(numbers_in(err.allowed))


def test_smallest_element_count_and_numpy_integers_are_accepted():
    assert bar(elements=2).nodes == 3
    assert bar(elements=np.int64(4)).elements == 4


# --------------------------------------------------------------------------- losses
@pytest.mark.parametrize("low, high", [(4000.0, 200.0), (200.0, 200.0), (1000.0, 999.999)])
def test_losses_high_frequency_not_above_low(low, high):
    err = raises_field("beam.loss.freq_high_hz", lambda: ra.Losses(2.0, 0.5, low, high), "freq_low_hz")
    assert low in numbers_in(err.allowed)


def test_losses_high_partial_ringing_longer_than_low():
    err = raises_field("beam.loss.t60_high_s", lambda: ra.Losses(0.5, 2.0), "t60_low_s")
    assert 0.5 in numbers_in(err.allowed)


def test_losses_equal_t60_is_accepted():
    ra.Losses(1.0, 1.0)  # pure air drag: no Kelvin–Voigt term


# ---------------------------------------------------------------------- strain map
@pytest.mark.parametrize("m", ["foo", "Cayley", "", None])
def test_unknown_strain_map(m):
    raises_field("beam.strain_map", lambda: bar(strain_map=m), "cayley", "exp")


# ------------------------------------------------------------------- time schemes
@pytest.mark.parametrize("dt", [0.0, -1e-6, NAN, INF, -INF, "1e-6", None, True], ids=repr)
@pytest.mark.parametrize("scheme", [LieGroupScheme, ModalScheme])
def test_non_positive_or_non_finite_step(scheme, dt):
    raises_field("dt_s", lambda: scheme(bar(), dt), "positive")


@pytest.mark.parametrize("factor", [1.0, 1.0000001, 1.5, 100.0])
@pytest.mark.parametrize("losses", [None, ra.Losses(0.3, 0.01)], ids=["lossless", "lossy"])
def test_lgvi_step_at_or_beyond_the_stability_limit(factor, losses):
    beam = bar(losses=losses)
    limit = LieGroupScheme.stability_limit_s(beam)
    err = raises_field("dt_s", lambda: LieGroupScheme(beam, factor * limit), "stability limit")
    # the message states the limit itself (printed to 6 significant digits)
    assert any(abs(x / limit - 1) < 1e-5 for x in numbers_in(str(err)) if x > 0), str(err)


def test_lgvi_step_just_below_the_limit_is_accepted():
    beam = bar()
    LieGroupScheme(beam, 0.9999 * LieGroupScheme.stability_limit_s(beam))


def test_misspelt_scheme_name_suggests_the_right_one():
    err = raises_field("render.scheme", lambda: ra.get_scheme("lgv"), "did you mean 'lgvi'")
    assert "modal" in err.allowed  # and lists the choices


@pytest.mark.parametrize("name", ["zzzz", None, 3])
def test_unknown_scheme_name(name):
    err = raises_field("render.scheme", lambda: ra.get_scheme(name), "lgvi", "modal")
    assert "did you mean" not in str(err)


def test_unknown_scheme_name_through_solve():
    raises_field("render.scheme", lambda: ra.solve(bar(), 1e-5, method="modl"), "did you mean 'modal'")


@pytest.mark.parametrize("time_map", ["bogus", "Exact", None])
def test_unknown_modal_time_map(time_map):
    raises_field("time_map", lambda: ModalScheme(bar(), 1e-6, time_map=time_map), "exact", "leapfrog")


@pytest.mark.parametrize("f", [-5.0, NAN, "x"], ids=repr)
def test_modal_max_freq_that_keeps_nothing(f):
    with pytest.raises(ra.ParameterError):
        ModalScheme(bar(), 1e-6, max_freq_hz=f)


# ----------------------------------------------------------------------- positions
@pytest.mark.parametrize("x", [0.7, 0.5000001, -1e-9, -0.1, NAN, INF, "abc"], ids=repr)
def test_position_off_the_beam(x):
    err = raises_field("position_m", lambda: bar().node_index(x))
    assert {0.0, 0.5} <= set(numbers_in(err.allowed)), err.allowed  # names [0, L]


def test_positions_at_the_ends_are_on_the_beam():
    b = bar()
    assert b.node_index(0.0) == (0, 0.0)
    j, t = b.node_index(0.5)
    assert (j, t) == (b.elements - 1, 1.0)


@pytest.mark.parametrize("method", ["lgvi", "modal"])
def test_load_off_the_beam_in_solve(method):
    err = raises_field(
        "loads[0].position_m", lambda: ra.solve(bar(), 1e-5, method=method, loads=[ra.Load((0, 0, 1), position_m=0.7)])
    )
    assert 0.5 in numbers_in(err.allowed)


def test_second_load_off_the_beam_is_named_by_its_index():
    loads = [ra.Load((0, 0, 1), position_m=0.2), ra.Load((0, 0, 1), position_m=-0.1)]
    raises_field("loads[1].position_m", lambda: ra.solve(bar(), 1e-5, loads=loads))


def test_negative_load_width():
    raises_field("loads[0].width_m", lambda: ra.solve(bar(), 1e-5, loads=[ra.Load((0, 0, 1), 0.2, width_m=-0.01)]))


# ------------------------------------------------------------------------ geometry
@pytest.mark.parametrize("kappa", [(0.0, 0.0, NAN), (0.0, 0.0), (0.0, 0.0, 1e6)], ids=repr)
def test_bad_rest_curvature(kappa):
    raises_field("beam.curvature_per_m", lambda: bar(curvature_per_m=kappa))


# ------------------------------------------------- gaps found in review, now guarded
def test_loss_targets_that_need_negative_air_drag_are_refused():
    # T60 ratio 1000 > (4000/200)² = 400: only a negative drag would meet both targets;
    # the package returns T60(200 Hz) = 4.0 s instead of 10 s
    with pytest.raises(ra.ParameterError):
        ra.Losses(10.0, 0.01)


@pytest.mark.parametrize(
    "build",
    [
        lambda: ra.Beam(0.5, "circle", STEEL),
        lambda: ra.Beam(0.5, CIRCLE, None),
        lambda: ra.Beam(0.5, CIRCLE, STEEL, boundary="free"),
        lambda: ra.Beam(0.5, CIRCLE, STEEL, losses=3),
        lambda: ra.Boundary(["free"], "free"),
    ],
    ids=["section-str", "material-None", "boundary-str", "losses-int", "boundary-list"],
)
def test_wrong_component_types(build):
    with pytest.raises(ra.ParameterError):
        build()


def test_a_beam_beyond_any_oversampling_is_refused_naming_the_beam():
    """Found by the validate fuzzer: E = 3.5e169 Pa overflowed ω² and the stable step
    came out 0 (a division by zero while building the scene)."""
    with pytest.raises(ra.ParameterError) as exc:
        ra.load_preset("whirling-rod", overrides={"beam.material.young_pa": 3.49e169})
    assert exc.value.field == "beam"
