"""Presets: the TOML schema, overrides, did-you-mean, and the shipped presets (no
rendering: every test only builds scenes)."""
from __future__ import annotations

import copy
import math
import re
import tomllib
from pathlib import Path

import numpy as np
import pytest

from reissner_audio.errors import ParameterError, PresetError, ReissnerError
from reissner_audio.audio.excitation import Force, Hammer, Pluck, Strike
from reissner_audio.presets.loader import (
    ENV_VAR,
    PresetFieldError,
    apply_overrides,
    find_preset,
    list_presets,
    load_preset,
    parse_override,
    preset_dirs,
    scene_from_dict,
)

PRESET_DIR = Path(__file__).resolve().parent.parent / "presets"
SHIPPED = ["chime-tube", "glockenspiel-bar", "hammered-string", "pinned-strip", "ruler-twang", "spinning-rod", "steel-bar",
           "steel-string", "whirling-rod"]
CLASSES = {"strike": Strike, "hammer": Hammer, "pluck": Pluck, "force": Force}

# A small valid preset (8 elements: cheap linear model) that the tests break.
BASE = {
    "schema": 1,
    "name": "test-bar",
    "description": "a small steel bar",
    "beam": {
        "length_m": 0.5,
        "elements": 8,
        "section": {"shape": "circle", "radius_m": 0.005},
        "material": {"density_kg_m3": 7850.0, "young_pa": 200e9, "poisson": 0.3},
        "loss": {"t60_low_s": 4.0, "t60_high_s": 1.0},
    },
    "boundary": {"left": "free", "right": "free"},
    "excitation": [
        {"kind": "strike", "position_m": 0.02, "direction": [0.0, 0.0, 1.0], "impulse_ns": 2e-3, "duration_s": 2e-4},
    ],
    "pickup": [
        {"position_m": 0.0, "quantity": "velocity", "direction": [0.0, 0.0, 1.0]},
        {"position_m": 0.5, "quantity": "displacement", "direction": "e2"},
    ],
    "render": {"sample_rate_hz": 48000, "duration_s": 1.0, "oversample": "auto", "normalize": "peak"},
}

BASE_TOML = """\
schema = 1
name = "test-bar"
description = "a small steel bar"

[beam]
length_m = 0.5
elements = 8

[beam.section]
shape = "circle"
radius_m = 0.005

[beam.material]
density_kg_m3 = 7850.0
young_pa = 200e9

[boundary]
left = "free"
right = "free"

[[excitation]]
kind = "strike"
position_m = 0.02
impulse_ns = 2e-3
duration_s = 2e-4

[[pickup]]
position_m = 0.0
"""


def build(overrides=None, data=None):
    return scene_from_dict(copy.deepcopy(BASE if data is None else data), overrides=overrides)


def with_(path: str, value, data=None) -> dict:
    """A copy of BASE with one dotted key set directly (not through overrides)."""
    d = copy.deepcopy(BASE if data is None else data)
    node = d
    *head, last = re.findall(r"[A-Za-z_0-9-]+|\[\d+\]", path.replace(".", " "))
    for part in head:
        node = node[int(part[1:-1])] if part.startswith("[") else node[part]
    if last.startswith("["):
        node[int(last[1:-1])] = value
    else:
        node[last] = value
    return d


def without(path: str) -> dict:
    d = copy.deepcopy(BASE)
    *head, last = path.split(".")
    node = d
    for part in head:
        m = re.fullmatch(r"(\w+)\[(\d+)\]", part)
        node = node[m.group(1)][int(m.group(2))] if m else node[part]
    del node[last]
    return d


def param_error(field: str, fn, *mentions: str) -> ParameterError:
    with pytest.raises(ReissnerError) as info:
        fn()
    err = info.value
    assert isinstance(err, ParameterError), f"{type(err).__name__}: {err}"
    assert err.field == field, f"field {err.field!r}, expected {field!r}: {err}"
    assert field in str(err) and err.allowed
    for s in mentions:
        assert s in str(err), f"{s!r} not in {str(err)!r}"
    return err


def key_error(field: str, fn, *mentions: str) -> PresetFieldError:
    with pytest.raises(ReissnerError) as info:
        fn()
    err = info.value
    assert isinstance(err, PresetFieldError), f"{type(err).__name__}: {err}"
    assert err.field == field, f"field {err.field!r}, expected {field!r}: {err}"
    assert field in str(err)
    for s in mentions:
        assert s in str(err), f"{s!r} not in {str(err)!r}"
    return err


def test_base_builds():
    scene = build()
    assert scene.name == "test-bar" and scene.beam.elements == 8
    assert scene.pickups[1].direction == "e2"


# ------------------------------------------------------------------ shipped presets


def test_shipped_presets_are_listed_sorted_with_descriptions():
    listed = list_presets()
    names = [n for n, _ in listed]
    assert names == sorted(names)
    assert set(SHIPPED) <= set(names)
    for name, desc in listed:
        if name in SHIPPED:
            text = tomllib.loads((PRESET_DIR / f"{name}.toml").read_text())
            assert desc == text["description"] and desc and "\n" not in desc


def _close(a, b):
    return math.isclose(float(a), float(b), rel_tol=1e-12, abs_tol=0.0)


@pytest.mark.parametrize("name", SHIPPED)
def test_shipped_preset_values_reach_the_dataclasses(name):
    raw = tomllib.loads((PRESET_DIR / f"{name}.toml").read_text(encoding="utf-8"))
    scene = load_preset(name)
    assert raw["schema"] == 1
    assert scene.name == raw["name"] == name
    assert scene.description == raw["description"]
    b, rb = scene.beam, raw["beam"]
    assert _close(b.length_m, rb["length_m"]) and b.elements == rb["elements"]
    assert 16 <= b.elements <= 128  # the clamped presets need 88 and more to be in tune (test_preset_tuning)
    sec = rb["section"]
    assert b.section.shape == sec["shape"]
    for k, v in sec.items():
        if k != "shape":
            assert _close(getattr(b.section, k), v), k
    for k, v in rb["material"].items():
        assert _close(getattr(b.material, k), v), k
    assert b.losses is not None
    for k, v in rb["loss"].items():
        assert _close(getattr(b.losses, k), v), k
    for k, v in raw["boundary"].items():
        assert getattr(b.boundary, k) == v or _close(getattr(b.boundary, k), v), k
    assert len(scene.excitations) == len(raw["excitation"]) >= 1
    for i, (e, re_) in enumerate(zip(scene.excitations, raw["excitation"])):
        assert isinstance(e, CLASSES[re_["kind"]]) and e.name == f"excitation[{i}]"
        for k, v in re_.items():
            if k == "kind":
                continue
            if k == "direction":
                d = np.asarray(v, float)
                np.testing.assert_allclose(e.direction, d / np.linalg.norm(d), rtol=1e-12)
            elif k == "surface_offset_m":
                assert e.surface_offset_m == tuple(v)
            else:
                assert _close(getattr(e, k), v), f"excitation[{i}].{k}"
        if isinstance(e, Pluck):
            assert e.force_n > 0  # filled in from the beam's compliance
    assert len(scene.pickups) == len(raw["pickup"]) >= 1
    for i, (p, rp) in enumerate(zip(scene.pickups, raw["pickup"])):
        assert p.name == f"pickup[{i}]" and _close(p.position_m, rp["position_m"])
        assert p.quantity == rp["quantity"] and p.quantity in ("velocity", "displacement")
        if isinstance(rp["direction"], str):
            assert p.direction == rp["direction"]
        else:
            np.testing.assert_allclose(p.direction, rp["direction"])
    r, rr = scene.render, raw["render"]
    assert r.oversample == rr["oversample"] == "auto"
    assert r.normalize == "peak" and r.sample_rate_hz == 48000.0 and r.model in ("nonlinear", "linear")
    assert r.tail == "decay"  # no shipped preset ends in a cut
    assert _close(r.duration_s, rr["duration_s"]) and 1.5 <= r.duration_s <= 3.0
    k, dt = scene.oversampling()
    assert k >= 1 and _close(dt, 1.0 / (k * 48000.0))


def test_steel_bar_is_the_reference_scene():
    s = load_preset("steel-bar")
    b = s.beam
    assert (b.length_m, b.section.radius_m, b.elements) == (0.5, 0.005, 32)
    assert (b.boundary.left, b.boundary.right) == ("free", "free")
    (e,) = s.excitations
    assert isinstance(e, Strike) and e.position_m == 0.02 and e.impulse_ns == 2e-3 and e.duration_s == 2e-4
    assert [p.position_m for p in s.pickups] == [0.0, 0.5]


def test_held_presets_hold_the_pluck():
    for name in ("ruler-twang", "steel-string"):
        s = load_preset(name)
        assert any(isinstance(e, Pluck) for e in s.excitations)
        assert "clamped" in (s.beam.boundary.left, s.beam.boundary.right) or s.beam.boundary.left == s.beam.boundary.right == "pinned"
    assert load_preset("steel-string").beam.boundary.tension_n == 600.0


def test_load_by_path_and_pathlike():
    p = PRESET_DIR / "steel-bar.toml"
    assert load_preset(str(p)).beam.length_m == 0.5
    assert load_preset(p).name == "steel-bar"
    assert find_preset("steel-bar") == find_preset("steel-bar.toml")


def test_default_name_is_the_file_stem(tmp_path):
    p = tmp_path / "my-bar.toml"
    p.write_text(BASE_TOML.replace('name = "test-bar"\n', ""))
    s = load_preset(p)
    assert s.name == "my-bar"
    assert s.beam.losses is None and s.render.duration_s == 2.0  # optional tables


def test_env_var_adds_a_preset_folder(tmp_path, monkeypatch):
    (tmp_path / "extra-bar.toml").write_text(BASE_TOML.replace('description = "a small steel bar"', 'description = "extra"'))
    monkeypatch.setenv(ENV_VAR, str(tmp_path))
    assert tmp_path in preset_dirs()
    assert ("extra-bar", "extra") in list_presets()
    assert load_preset("extra-bar").beam.elements == 8


def test_list_presets_survives_a_broken_file(tmp_path, monkeypatch):
    (tmp_path / "broken.toml").write_text("schema = 1\nname = \n")
    monkeypatch.setenv(ENV_VAR, str(tmp_path))
    desc = dict(list_presets())["broken"]
    assert "unreadable" in desc and "line 2" in desc


# ---------------------------------------------------------------- finding, parsing


def test_missing_preset_lists_the_available_ones():
    with pytest.raises(PresetError) as info:
        load_preset("steel-bars")
    msg = str(info.value)
    assert "did you mean 'steel-bar'?" in msg
    for name in SHIPPED:
        assert name in msg


def test_missing_preset_file():
    with pytest.raises(PresetError, match="not found"):
        load_preset("/nonexistent/folder/thing.toml")


@pytest.mark.parametrize("bad", ["", "   ", None, 3, ["steel-bar"]])
def test_bad_preset_argument(bad):
    with pytest.raises(PresetError):
        load_preset(bad)


def test_malformed_toml_names_file_and_line(tmp_path):
    p = tmp_path / "bad.toml"
    p.write_text('schema = 1\nname = "x"\n\n[beam]\nlength_m = = 0.5\n')
    with pytest.raises(PresetError) as info:
        load_preset(p)
    msg = str(info.value)
    assert str(p) in msg and "line 5" in msg and "column" in msg


def test_not_utf8(tmp_path):
    p = tmp_path / "latin.toml"
    p.write_bytes(b'schema = 1\nname = "caf\xe9"\n')
    with pytest.raises(PresetError, match=re.escape(str(p))):
        load_preset(p)


@pytest.mark.parametrize(
    "text, what",
    [
        ("", "missing"),
        ('# a comment\n', "missing"),
        ("schema = 2\n", "2"),
        ('schema = "1"\n', "'1'"),
        ("schema = 1.0\n", "1.0"),
        ("schema = true\n", "True"),
    ],
)
def test_schema_check(tmp_path, text, what):
    p = tmp_path / "s.toml"
    p.write_text(text + BASE_TOML.replace("schema = 1\n", ""))
    err = key_error("schema", lambda: load_preset(p), what, "schema = 1")
    assert str(p) in str(err)


def test_schema_check_on_dicts():
    key_error("schema", lambda: build(data=without("schema")), "schema = 1")
    key_error("schema", lambda: build({"schema": 3}), "schema = 1")


# -------------------------------------------------------------------- unknown keys

UNKNOWN = [
    ("nmae", "name"),
    ("beam.lenght_m", "length_m"),
    ("beam.elemnts", "elements"),
    ("beam.sectoin", "section"),
    ("beam.section.radius", "radius_m"),
    ("beam.material.densty_kg_m3", "density_kg_m3"),
    ("beam.material.young", "young_pa"),
    ("beam.loss.t60_low", "t60_low_s"),
    ("boundary.lefft", "left"),
    ("boundary.tension", "tension_n"),
    ("excitation[0].positon_m", "position_m"),
    ("excitation[0].impulse", "impulse_ns"),
    ("pickup[1].quantiti", "quantity"),
    ("render.duraton_s", "duration_s"),
    ("render.oversampling", "oversample"),
    ("rendr", "render"),
]


@pytest.mark.parametrize("field, suggestion", UNKNOWN)
def test_unknown_key_in_the_data_gets_a_did_you_mean(field, suggestion):
    where, _, key = field.rpartition(".")
    d = copy.deepcopy(BASE)
    node = d
    for part in where.split(".") if where else []:
        m = re.fullmatch(r"(\w+)\[(\d+)\]", part)
        node = node[m.group(1)][int(m.group(2))] if m else node[part]
    node[key] = 1.0
    key_error(field, lambda: build(data=d), f"{field} is not a known key (did you mean {suggestion!r}?)")


@pytest.mark.parametrize("field, suggestion", UNKNOWN)
def test_unknown_override_key_gets_a_did_you_mean(field, suggestion):
    key_error(field, lambda: build({field: 1.0}), f"{field} is not a known key (did you mean {suggestion!r}?)")


def test_unknown_key_in_a_file(tmp_path):
    p = tmp_path / "t.toml"
    p.write_text(BASE_TOML.replace("length_m = 0.5", "lenght_m = 0.5"))
    key_error("beam.lenght_m", lambda: load_preset(p), "beam.lenght_m is not a known key (did you mean 'length_m'?)")


def test_unknown_key_without_a_close_match_lists_the_keys():
    err = key_error("beam.zzz", lambda: build(data=with_("beam.zzz", 1)))
    assert "length_m" in str(err) and "elements" in str(err)


def test_a_table_key_that_is_not_a_table():
    param_error("beam.loss", lambda: build({"beam.loss": 3}), "a table")
    param_error("render", lambda: build(data=with_("render", "fast")), "a table")
    param_error("excitation", lambda: build(data=with_("excitation", {"kind": "strike"})), "array of tables")


@pytest.mark.parametrize("table", ["beam", "beam.section", "beam.material", "boundary"])
def test_missing_required_table(table):
    key_error(table, lambda: build(data=without(table)), "missing")


@pytest.mark.parametrize(
    "field",
    [
        "beam.length_m", "beam.elements", "beam.section.shape", "beam.section.radius_m",
        "beam.material.density_kg_m3", "beam.material.young_pa", "beam.loss.t60_low_s",
        "beam.loss.t60_high_s", "boundary.left", "boundary.right", "excitation[0].kind",
        "excitation[0].position_m", "pickup[0].position_m",
    ],
)  # fmt: skip
def test_missing_required_key(field):
    key_error(field, lambda: build(data=without(field)), "missing")


# ---------------------------------------------------------------------- wrong types

WRONG_TYPES = [
    ("beam.length_m", "0.5", "number"),
    ("beam.length_m", True, "number"),
    ("beam.elements", 32.0, "integer"),
    ("beam.elements", True, "integer"),
    ("beam.elements", "32", "integer"),
    ("beam.strain_map", 1, "string"),
    ("beam.curvature_per_m", "abc", "3 numbers"),
    ("beam.curvature_per_m", [1.0, 2.0], "3 numbers"),
    ("beam.curvature_per_m", [0.0, True, 0.0], "3 numbers"),
    ("beam.section.shape", 1, "string"),
    ("beam.section.radius_m", False, "number"),
    ("beam.section.radius_m", [0.005], "number"),
    ("beam.material.young_pa", "200e9", "number"),
    ("beam.material.poisson", "0.3", "number"),
    ("beam.loss.t60_low_s", {"x": 1}, "number"),
    ("boundary.left", 1, "string"),
    ("boundary.tension_n", False, "number"),
    ("excitation[0].kind", 3, "string"),
    ("excitation[0].time_s", "0", "number"),
    ("excitation[0].direction", "z", "3 numbers"),
    ("excitation[0].direction", [0, 0, "1"], "3 numbers"),
    ("excitation[0].impulse_ns", [1.0], "number"),
    ("pickup[0].position_m", "0", "number"),
    ("pickup[0].quantity", ["velocity"], "string"),
    ("pickup[0].direction", 3, "3 numbers"),
    ("pickup[0].direction", [1, 0], "3 numbers"),
    ("render.sample_rate_hz", True, "number"),
    ("render.duration_s", "1", "number"),
    ("render.oversample", 2.0, "'auto' or an integer"),
    ("render.oversample", "fast", "'auto' or an integer"),
    ("render.oversample", True, "'auto' or an integer"),
    ("render.model", ["linear"], "string"),
    ("render.scheme", 1, "string"),
    ("render.normalize", None, "string"),
    ("name", 3, "string"),
    ("description", ["x"], "string"),
    ("description", "two\nlines", "one line"),
]


@pytest.mark.parametrize("field, value, expected", WRONG_TYPES)
def test_wrong_type_names_the_field_and_the_type(field, value, expected):
    param_error(field, lambda: build({field: value}), expected)


def test_wrong_type_in_a_file(tmp_path):
    p = tmp_path / "t.toml"
    p.write_text(BASE_TOML.replace("elements = 8", "elements = 8.0"))
    param_error("beam.elements", lambda: load_preset(p), "integer")


@pytest.mark.parametrize(
    "field, value",
    [
        ("beam.length_m", -1.0), ("beam.elements", 1), ("beam.section.radius_m", 0.0),
        ("beam.material.poisson", 0.7), ("beam.loss.t60_high_s", 10.0), ("boundary.left", "glued"),
        ("boundary.tension_n", 5.0), ("beam.strain_map", "taylor"), ("excitation[0].impulse_ns", 0.0),
        ("excitation[0].time_s", -1.0), ("excitation[0].direction", [0, 0, 0]), ("pickup[0].quantity", "pressure"),
        ("pickup[1].direction", "e4"), ("render.sample_rate_hz", 1000), ("render.duration_s", 0.0),
        ("render.model", "quantum"), ("render.scheme", "lgv"), ("render.normalize", "loud"),
        ("render.oversample", 0), ("excitation[0].kind", "strke"), ("beam.section.shape", "square"),
    ],
)  # fmt: skip
def test_out_of_range_values_name_the_field(field, value):
    param_error(field, lambda: build({field: value}))


def test_enumerations_suggest_the_closest():
    param_error("boundary.left", lambda: build({"boundary.left": "clampd"}), "did you mean 'clamped'?")
    param_error("excitation[0].kind", lambda: build({"excitation[0].kind": "strke"}), "did you mean 'strike'?")
    param_error("beam.section.shape", lambda: build({"beam.section.shape": "tub"}), "did you mean 'tube'?")
    param_error("render.scheme", lambda: build({"render.scheme": "lgv"}), "did you mean 'lgvi'?")


# ------------------------------------------------------- variant-specific keys


def test_shape_specific_keys():
    key_error(
        "beam.section.radius_m",
        lambda: build({"beam.section": {"shape": "rectangle", "width_m": 0.02, "thickness_m": 0.002, "radius_m": 0.01}}),
        "'rectangle'", "width_m", "thickness_m",
    )  # fmt: skip
    key_error("beam.section.inner_radius_m", lambda: build({"beam.section.inner_radius_m": 0.001}), "'tube'")
    key_error("beam.section.width_m", lambda: build({"beam.section.width_m": 0.01}), "'circle'")
    key_error("beam.section.thickness_m", lambda: build({"beam.section": {"shape": "rectangle", "width_m": 0.02}}), "missing")
    key_error("beam.section.inner_radius_m", lambda: build({"beam.section": {"shape": "tube", "outer_radius_m": 0.01}}), "missing")
    s = build({"beam.section": {"shape": "tube", "outer_radius_m": 0.01, "inner_radius_m": 0.009}})
    assert (s.beam.section.outer_radius_m, s.beam.section.inner_radius_m) == (0.01, 0.009)
    s = build({"beam.section": {"shape": "rectangle", "width_m": 0.02, "thickness_m": 0.002}})
    assert s.beam.section.width_m == 0.02


@pytest.mark.parametrize(
    "table, key, owner",
    [
        ({"kind": "strike", "position_m": 0.1, "mass_kg": 0.01}, "mass_kg", "'hammer'"),
        ({"kind": "hammer", "position_m": 0.1, "impulse_ns": 0.01}, "impulse_ns", "'strike'"),
        ({"kind": "hammer", "position_m": 0.1, "width_m": 0.01}, "width_m", "'strike'"),
        ({"kind": "hammer", "position_m": 0.1, "displacement_m": 0.01}, "displacement_m", "'pluck'"),
        ({"kind": "force", "position_m": 0.1, "signal": "input", "duration_s": 0.1}, "duration_s", "'strike' or 'pluck'"),
        ({"kind": "strike", "position_m": 0.1, "gain_n": 2.0}, "gain_n", "'force'"),
    ],
)
def test_keys_of_another_excitation_kind(table, key, owner):
    err = key_error(f"excitation[0].{key}", lambda: build({"excitation[0]": table}), owner)
    assert f"'{table['kind']}'" in str(err)


def test_each_kind_builds_its_class():
    held = {"boundary.left": "clamped"}
    s = build({**held, "excitation": [
        {"kind": "strike", "position_m": 0.1, "impulse_ns": 1e-3, "duration_s": 1e-4, "width_m": 0.05},
        {"kind": "hammer", "time_s": 0.1, "position_m": 0.2, "mass_kg": 0.01, "speed_m_s": 1.0, "stiffness": 1e8, "exponent": 2},
        {"kind": "pluck", "position_m": 0.5, "displacement_m": 1e-3, "duration_s": 0.01, "direction": [0, 1, 0]},
        {"kind": "force", "position_m": 0.3, "signal": "input", "gain_n": 2},
    ]})  # fmt: skip
    assert [type(e) for e in s.excitations] == [Strike, Hammer, Pluck, Force]
    assert [e.name for e in s.excitations] == [f"excitation[{i}]" for i in range(4)]
    assert s.excitations[0].width_m == 0.05 and s.excitations[1].exponent == 2.0
    assert s.excitations[2].force_n > 0 and s.excitations[3].live


def test_force_signal_is_relative_to_the_preset_folder(tmp_path, monkeypatch):
    import soundfile as sf

    folder = tmp_path / "presets"
    folder.mkdir()
    sf.write(folder / "drive.wav", 0.5 * np.ones(480), 48000)
    (folder / "driven.toml").write_text(BASE_TOML.replace(
        'kind = "strike"\nposition_m = 0.02\nimpulse_ns = 2e-3\nduration_s = 2e-4',
        'kind = "force"\nposition_m = 0.25\nsignal = "drive.wav"\ngain_n = 4.0',
    ))  # fmt: skip
    monkeypatch.chdir(tmp_path)  # not the preset's folder
    (e,) = load_preset(folder / "driven.toml").excitations
    assert isinstance(e, Force) and e.samples.size == 480
    np.testing.assert_allclose(e.samples, 2.0, atol=1e-4)
    param_error("excitation[0].signal", lambda: load_preset(folder / "driven.toml", {"excitation[0].signal": "nope.wav"}), "nope.wav")
    key_error("excitation[0].signal", lambda: build({"excitation[0]": {"kind": "force", "position_m": 0.1}}), "missing")


# ----------------------------------------------------------------- scene checks


def test_pickup_off_the_beam():
    param_error("pickup[0].position_m", lambda: build({"pickup[0].position_m": 0.7}), "[0, 0.5]")
    param_error("pickup[1].position_m", lambda: build({"pickup[1].position_m": -0.1}))


def test_excitation_off_the_beam():
    param_error("excitation[0].position_m", lambda: build({"excitation[0].position_m": 0.6}), "[0, 0.5]")


def test_pluck_on_a_free_free_beam():
    pluck = {"kind": "pluck", "position_m": 0.25, "displacement_m": 1e-3, "duration_s": 0.01}
    param_error("excitation[0].kind", lambda: build({"excitation[0]": pluck}), "pluck")
    assert build({"excitation[0]": pluck, "boundary.left": "clamped"}).excitations[0].force_n > 0


def test_oversampling_below_the_stable_limit():
    err = param_error("render.oversample", lambda: build({"render.oversample": 1}), "at least")
    k_min = int(re.search(r"at least (\d+)", str(err)).group(1))
    assert build({"render.oversample": k_min}).oversampling()[0] == k_min
    assert build().oversampling()[0] >= 1


def test_no_pickup():
    param_error("pickup", lambda: build({"pickup": []}))


# -------------------------------------------------------------------- overrides


def test_overrides_reach_the_scene():
    s = build({
        "render.duration_s": 0.5,
        "beam.section.radius_m": 0.004,
        "excitation[0].impulse_ns": 0.01,
        "pickup[1].direction": [0, 1, 0],
        "beam.loss.freq_high_hz": 5000,
        "boundary.left": "clamped",
        "render.oversample": 40,
        "description": "changed",
    })  # fmt: skip
    assert s.render.duration_s == 0.5 and s.beam.section.radius_m == 0.004
    assert s.excitations[0].impulse_ns == 0.01 and s.pickups[1].direction == (0.0, 1.0, 0.0)
    assert s.beam.losses.freq_high_hz == 5000.0 and s.beam.boundary.left == "clamped"
    assert s.render.oversample == 40 and s.description == "changed"


def test_overrides_on_a_shipped_preset_do_not_stick():
    s = load_preset("steel-bar", {"render.duration_s": 0.5, "excitation[0].impulse_ns": 0.01})
    assert s.render.duration_s == 0.5 and s.excitations[0].impulse_ns == 0.01
    s = load_preset("steel-bar")
    assert s.render.duration_s == 2.0 and s.excitations[0].impulse_ns == 2e-3


def test_overrides_do_not_touch_the_input_data():
    data = copy.deepcopy(BASE)
    scene_from_dict(data, overrides={"beam.length_m": 0.6, "beam.loss.t60_low_s": 5.0})
    assert data == BASE


def test_override_creates_an_optional_table():
    s = build(data=without("beam.loss"))
    assert s.beam.losses is None
    s = scene_from_dict(without("beam.loss"), overrides={"beam.loss.t60_low_s": 3.0, "beam.loss.t60_high_s": 1.0})
    assert s.beam.losses.t60_low_s == 3.0
    key_error("beam.loss.t60_high_s", lambda: scene_from_dict(without("beam.loss"), overrides={"beam.loss.t60_low_s": 3.0}), "missing")


def test_override_replaces_a_table_or_an_array():
    s = build({"excitation": [{"kind": "strike", "position_m": 0.1}, {"kind": "strike", "position_m": 0.2, "time_s": 0.5}]})
    assert [e.position_m for e in s.excitations] == [0.1, 0.2]
    s = build({"pickup[1]": {"position_m": 0.25, "quantity": "acceleration", "direction": "e3"}})
    assert s.pickups[1].quantity == "acceleration" and s.pickups[1].name == "pickup[1]"


def test_override_index_out_of_range():
    key_error("excitation[1]", lambda: build({"excitation[1].impulse_ns": 0.01}), "out of range", "1 [[excitation]] table", "only excitation[0]")
    key_error("pickup[5]", lambda: build({"pickup[5].direction": [0, 1, 0]}), "out of range", "2 [[pickup]] tables", "pickup[0] … pickup[1]")
    key_error("excitation[0]", lambda: build({"excitation[0].kind": "strike"}, data=without("excitation")), "0 [[excitation]] tables")


def test_override_structure_errors():
    key_error("excitation", lambda: build({"excitation.impulse_ns": 0.01}), "give an index", "excitation[0].impulse_ns")
    key_error("render[0]", lambda: build({"render[0].duration_s": 1.0}), "not an array of tables")
    key_error("render.duration_s", lambda: build({"render.duration_s.value": 1.0}), "not a table")
    key_error("beem", lambda: build({"beem.length_m": 1.0}), "did you mean 'beam'?")
    key_error("excitation[0].mass", lambda: build({"excitation[0].mass": 1.0}), "did you mean 'mass_kg'?")


@pytest.mark.parametrize("key", ["", "render..duration_s", "render.duration s", "excitation[a].x", "excitation[-1].time_s", "1render.x", 3])
def test_malformed_override_keys(key):
    param_error("--set", lambda: build({key: 1.0}))


def test_overrides_as_pairs_and_bad_overrides():
    s = build([parse_override("render.duration_s=0.25"), parse_override("pickup[0].direction=e3")])
    assert s.render.duration_s == 0.25 and s.pickups[0].direction == "e3"
    param_error("overrides", lambda: build([("render.duration_s",)]))
    param_error("overrides", lambda: build(42))


def test_apply_overrides_in_place():
    d = copy.deepcopy(BASE)
    assert apply_overrides(d, {"beam.elements": 12}) is d and d["beam"]["elements"] == 12


@pytest.mark.parametrize(
    "text, key, value",
    [
        ("render.duration_s=1", "render.duration_s", 1),
        ("render.duration_s=1.5", "render.duration_s", 1.5),
        ("render.duration_s = 2e-1", "render.duration_s", 0.2),
        ('render.model="linear"', "render.model", "linear"),
        ("render.model=linear", "render.model", "linear"),
        ("render.model='linear'", "render.model", "linear"),
        ("pickup[1].direction=[0,1,0]", "pickup[1].direction", [0, 1, 0]),
        ("pickup[1].direction=e2", "pickup[1].direction", "e2"),
        ("excitation[0].impulse_ns=0.01", "excitation[0].impulse_ns", 0.01),
        ("render.oversample=auto", "render.oversample", "auto"),
        ("render.oversample=8", "render.oversample", 8),
        ("description=a b=c", "description", "a b=c"),
        ("beam.section={shape='circle', radius_m=0.004}", "beam.section", {"shape": "circle", "radius_m": 0.004}),
        ("render.normalize=true", "render.normalize", True),
    ],
)
def test_parse_override_types(text, key, value):
    k, v = parse_override(text)
    assert k == key and v == value and type(v) is type(value)


@pytest.mark.parametrize(
    "text",
    ["render.duration_s", "=1", "render.duration_s=", "render..x=1", "a b=1", "x=[0,1", 'x="open', "x={a=", "x=1\ny=2", None, 3],
)
def test_parse_override_malformed(text):
    param_error("--set", lambda: parse_override(text))


def test_parse_override_then_load():
    k, v = parse_override("render.duration_s=1")
    assert load_preset("steel-bar", {k: v}).render.duration_s == 1.0
    k, v = parse_override("beam.elements=1.5")
    param_error("beam.elements", lambda: load_preset("steel-bar", {k: v}), "integer")


# ------------------------------------------------ nothing but ReissnerError escapes

GARBAGE = [None, True, "x", "", 1 + 2j, [], [1, 2, 3, 4], {}, {"a": 1}, float("nan"), float("inf"), -1, 0, 10**400, object()]


def _leaf_keys(d, prefix=""):
    for k, v in d.items():
        key = f"{prefix}.{k}" if prefix else k
        if isinstance(v, dict):
            yield from _leaf_keys(v, key)
        elif isinstance(v, list) and v and isinstance(v[0], dict):
            for i, t in enumerate(v):
                yield from _leaf_keys(t, f"{key}[{i}]")
            yield key
        else:
            yield key


@pytest.mark.parametrize("key", sorted(set(_leaf_keys(BASE)) | {"beam", "beam.section", "render", "boundary", "excitation[0]"}))
def test_only_library_errors_escape(key):
    for value in GARBAGE:
        try:
            build({key: value})
        except ReissnerError:
            pass


# ------------------------------------------------------------------ scheme options
INTRINSIC = {"render.scheme": "intrinsic"}


def test_scheme_options_reach_the_scheme_the_synth_builds():
    from reissner_audio.engine.synth import Synth

    scene = load_preset("pinned-strip", {**INTRINSIC, "render.scheme_options.time_map": "pade23",
                                         "render.scheme_options.midpoint_iters": 2, "beam.elements": 8})
    assert scene.render.scheme_options == (("midpoint_iters", 2), ("time_map", "pade23"))
    synth = Synth(scene)
    synth.prepare(48_000.0, 64)
    assert (synth._scheme.time_map, synth._scheme.midpoint_iters) == ("pade23", 2)
    lgvi = load_preset("pinned-strip", {"render.scheme": "lgvi", "render.scheme_options.n_iter": 3, "beam.elements": 8})
    synth = Synth(lgvi)
    synth.prepare(48_000.0, 64)
    assert synth._scheme.n_iter == 3


@pytest.mark.parametrize("extra, field, mention", [
    ({"render.scheme_options.time_map": "pade99"}, "render.scheme_options.time_map", "pade23"),
    ({"render.scheme_options.midpoint_iters": 21}, "render.scheme_options.midpoint_iters", "from 0 to 20"),
    ({"render.scheme_options.midpoint_iters": True}, "render.scheme_options.midpoint_iters", "not a boolean"),
    ({"render.scheme_options.n_iter": 3}, "render.scheme_options.n_iter", "'intrinsic'"),  # an lgvi option
    ({"render.scheme_options": 3}, "render.scheme_options", "a table"),
])  # fmt: skip
def test_bad_scheme_options_name_the_option(extra, field, mention):
    with pytest.raises(ParameterError) as info:
        load_preset("pinned-strip", {**INTRINSIC, **extra})
    assert info.value.field == field and mention in str(info.value), str(info.value)


def test_scheme_options_need_the_scheme_they_belong_to():
    with pytest.raises(ParameterError) as info:
        load_preset("pinned-strip", {"render.scheme_options.n_iter": 3})
    assert info.value.field == "render.scheme_options" and "render.scheme" in str(info.value)


def test_an_unknown_scheme_option_gets_a_did_you_mean():
    with pytest.raises(PresetFieldError, match="did you mean 'time_map'"):
        load_preset("pinned-strip", {**INTRINSIC, "render.scheme_options.time_mapp": "pade23"})


def test_the_planner_keeps_options_only_for_their_own_scheme():
    from reissner_audio.engine.planner import plan

    scene = load_preset("steel-bar", {"render.scheme": "lgvi", "render.scheme_options.n_iter": 3})
    p = plan(scene, allow_linear=False)
    assert p.scheme != "lgvi" and p.scene.render.scheme_options == ()  # n_iter of lgvi, dropped
