"""Presets: scenes stored as TOML files (schema 1), with overrides and did-you-mean.

A preset is TOML data with SI units in the key names. Only the keys below are known;
anything else is an error that names the dotted key and suggests the closest known one::

    schema = 1                          # required, first
    name = "steel-bar"                  # optional (default: the file name)
    description = "one line"            # optional, shown by `reissner-audio presets`

    [beam]
    length_m = 0.5
    elements = 32
    strain_map = "cayley"               # optional: "cayley" | "exp" | "mean" | "mean4" | "mean6" (straight beams; strings)
    inertia_lumping = "segment"         # optional: "segment" | "point" (docs/theory.md §3's lumping)
    curvature_per_m = [0.0, 0.0, 0.0]   # optional: (twist, κ2, κ3)

    [beam.section]
    shape = "circle"                    # circle: radius_m | rectangle: width_m,
    radius_m = 0.005                    # thickness_m | tube: outer/inner_radius_m

    [beam.material]
    density_kg_m3 = 7850.0
    young_pa = 200e9
    poisson = 0.3                       # optional
    # shear_pa = ...                    # optional

    [beam.loss]                         # optional table
    t60_low_s = 4.0
    t60_high_s = 1.0
    freq_low_hz = 200.0                 # optional
    freq_high_hz = 4000.0               # optional

    [boundary]
    left = "free"                       # free | clamped | pinned
    right = "free"
    tension_n = 0.0                     # optional

    [[excitation]]                      # any number of them
    kind = "strike"                     # strike | hammer | pluck | force
    time_s = 0.0                        # optional
    position_m = 0.02
    direction = [0.0, 0.0, 1.0]         # optional
    surface_offset_m = [0.0, 0.005]     # optional: contact point [y, z] in the section
    impulse_ns = 2e-3                   # strike: impulse_ns, duration_s, width_m
    duration_s = 2e-4                   # hammer: mass_kg, speed_m_s, stiffness, exponent
                                        # pluck: displacement_m, duration_s
                                        # force: signal (WAV path or "input"), gain_n
    [[pickup]]                          # at least one
    position_m = 0.0
    quantity = "velocity"               # displacement | velocity | acceleration | strain
    direction = [0.0, 0.0, 1.0]         # or "e1" | "e2" | "e3"
    surface_offset_m = [0.005, 0.0]     # optional: read this surface point [y, z] (not strain)

    [render]                            # optional table
    sample_rate_hz = 48000
    duration_s = 2.0
    model = "nonlinear"                 # nonlinear | linear
    # scheme = "lgvi"                   # optional
    oversample = "auto"                 # or an integer
    normalize = "peak"                  # peak | none
    tail = "decay"                      # decay | fade | cut (how the render ends)
    max_duration_s = 8.0                # decay: the longest render (default 2 × duration_s)
    fade_s = 0.05                       # fade: length of the fade-out
    [render.scheme_options]             # optional, with a scheme: its own options
    # time_map = "pade23"               # intrinsic: pade22 | pade23 | cn
    # midpoint_iters = 2                # intrinsic: 0 … 20; lgvi, lgvi-planar: n_iter 1 … 20
    # tolerance_cents = 1.0             # optional: planner / voice hand-off pitch budget

    [instrument]                        # optional table: how notes play it (docs/instrument.md)
    a4_hz = 440.0                       # tuning of note 69
    pitch_partial = 1                   # the n-th partial the pickups hear sets the pitch
    velocity_range_db = 30.0            # velocity 1 is this far below velocity 127
    damper_t60_s = 0.15                 # extra decay after note_off (T60, s)
    steal_ramp_s = 0.005                # fade of a stolen voice (s)
    kc_shift_cents = 300.0              # a held beam's voice turns tension-modulated below this shift
    velocity_class_db = 3.0             # a filtered voice's K planned per velocity class this wide (0: at 127)
    mesh = "preset"                     # preset | planned: the mesh each note is tuned on

Errors: an unknown, misplaced or missing key raises :class:`PresetFieldError` (a
:class:`~reissner_audio.errors.PresetError`); a value of the wrong type raises
:class:`~reissner_audio.errors.ParameterError` naming the dotted field; range checks
are the dataclasses' own (they name the same dotted fields). Nothing else escapes.

Examples
--------
>>> from reissner_audio.presets.loader import load_preset, parse_override
>>> scene = load_preset("steel-bar", {"render.duration_s": 0.5})
>>> scene.render.duration_s
0.5
>>> parse_override("excitation[0].direction=[0, 1, 0]")
('excitation[0].direction', [0, 1, 0])
"""
from __future__ import annotations

import copy
import numbers
import os
import tomllib
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any, Callable

from ..model.beam import BOUNDARY_CODES, INERTIA_LUMPINGS, MAX_ELEMENTS, STRAIN_MAPS, Beam, Boundary, Losses, Material, Section
from ..errors import ParameterError, PresetError, ReissnerError
from ..audio.excitation import KINDS
from ..audio.pickup import QUANTITIES, Pickup
from ..engine.scene import MODELS, TAILS, RenderSettings, Scene
from ..engine.tuning import InstrumentSettings
from ..schemes import SCHEMES
from ._fields import PresetFieldError, _dotted, _hint, _unknown
from .overrides import MAX_NESTING, _check_nesting, _plain, _split_key, _toml, parse_override  # noqa: F401 (re-exported)

SCHEMA_VERSION = 1
ENV_VAR = "REISSNER_AUDIO_PRESETS"
"""Environment variable: extra preset folders (``os.pathsep``-separated), searched after
the shipped ones."""

__all__ = [
    "SCHEMA_VERSION", "ENV_VAR", "PresetFieldError", "load_preset", "scene_from_dict",
    "apply_overrides", "parse_override", "list_presets", "preset_dirs", "find_preset", "load_instrument",
]


# ------------------------------------------------------------------------ the schema

TOP_KEYS = ("schema", "name", "description", "beam", "boundary", "excitation", "pickup", "render", "instrument")
INSTRUMENT_KEYS = ("a4_hz", "pitch_partial", "velocity_range_db", "damper_t60_s", "steal_ramp_s", "kc_shift_cents",
                   "velocity_class_db", "mesh")  # fmt: skip
BEAM_KEYS = ("length_m", "elements", "strain_map", "inertia_lumping", "curvature_per_m", "section", "material", "loss")
SHAPE_KEYS: dict[str, tuple[str, ...]] = {
    "circle": ("radius_m",),
    "rectangle": ("width_m", "thickness_m"),
    "tube": ("outer_radius_m", "inner_radius_m"),
}
MATERIAL_KEYS = ("density_kg_m3", "young_pa", "poisson", "shear_pa")
LOSS_KEYS = ("t60_low_s", "t60_high_s", "freq_low_hz", "freq_high_hz")
BOUNDARY_KEYS = ("left", "right", "tension_n")
EXCITATION_KEYS = ("kind", "time_s", "position_m", "direction", "surface_offset_m")
KIND_KEYS: dict[str, tuple[str, ...]] = {
    "strike": ("impulse_ns", "duration_s", "width_m"),
    "hammer": ("mass_kg", "speed_m_s", "stiffness", "exponent"),
    "pluck": ("displacement_m", "duration_s"),
    "force": ("signal", "gain_n"),
}
PICKUP_KEYS = ("position_m", "quantity", "direction", "surface_offset_m")
RENDER_KEYS = ("sample_rate_hz", "duration_s", "model", "scheme", "oversample", "normalize", "highpass_hz", "scheme_options",
               "tail", "max_duration_s", "fade_s", "tolerance_cents", "filter_beta", "step_switch")
#: Every registered scheme's scene options (the static tree; each scheme checks its own).
SCHEME_OPTION_KEYS = tuple(sorted({k for cls in SCHEMES.values() for k in cls.scene_options}))

assert set(KIND_KEYS) == set(KINDS), "presets.KIND_KEYS is out of step with excitation.KINDS"


def _union(*groups: Iterable[str]) -> tuple[str, ...]:
    out: list[str] = []
    for g in groups:
        out.extend(k for k in g if k not in out)
    return tuple(out)


def _leaves(keys: Iterable[str]) -> dict[str, None]:
    return {k: None for k in keys}


# The static shape of a preset, for walking override keys: a dict is a table, a list
# of one dict an array of tables, None a value. Section and excitation tables list the
# union of their variants' keys; the variant-specific check happens on validation.
_TREE: dict[str, Any] = {
    "schema": None, "name": None, "description": None,
    "beam": {
        **_leaves(("length_m", "elements", "strain_map", "inertia_lumping", "curvature_per_m")),
        "section": _leaves(_union(("shape",), *SHAPE_KEYS.values())),
        "material": _leaves(MATERIAL_KEYS),
        "loss": _leaves(LOSS_KEYS),
    },
    "boundary": _leaves(BOUNDARY_KEYS),
    "excitation": [_leaves(_union(EXCITATION_KEYS, *KIND_KEYS.values()))],
    "pickup": [_leaves(PICKUP_KEYS)],
    "render": {**_leaves(RENDER_KEYS), "scheme_options": _leaves(SCHEME_OPTION_KEYS)},  # a table, not a leaf
    "instrument": _leaves(INSTRUMENT_KEYS),
}  # fmt: skip

_UNITS = (  # longest suffix first
    ("_kg_m3", "kg/m³"), ("_per_m", "1/m"), ("_m_s", "m/s"), ("_ns", "N·s"), ("_kg", "kg"),
    ("_hz", "Hz"), ("_pa", "Pa"), ("_m", "m"), ("_s", "s"), ("_n", "N"),
)  # fmt: skip


def _unit(field: str) -> str:
    key = field.rsplit(".", 1)[-1]
    for suffix, unit in _UNITS:
        if key.endswith(suffix):
            return f" ({unit})"
    return ""


def _what(value: object) -> str:
    """'a string', 'a boolean' ... for type messages."""
    if isinstance(value, bool):
        return "a boolean"
    if isinstance(value, str):
        return "a string"
    if isinstance(value, numbers.Integral):
        return "an integer"
    if isinstance(value, numbers.Real):
        return "a float"
    if isinstance(value, Mapping):
        return "a table"
    if isinstance(value, (list, tuple)):
        return "an array"
    return f"a {type(value).__name__}"


# ------------------------------------------------------------------------- value types
Validator = Callable[[str, object], object]


def _number(field: str, value: object) -> float:
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise ParameterError(field, value, f"a number{_unit(field)}, not {_what(value)}")
    try:
        return float(value)
    except (OverflowError, ValueError):
        raise ParameterError(field, value, f"a number{_unit(field)} in the floating-point range") from None


def _integer(field: str, value: object) -> int:
    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        raise ParameterError(field, value, f"an integer (written without a decimal point), not {_what(value)}")
    return int(value)


def _string(field: str, value: object) -> str:
    if not isinstance(value, str):
        raise ParameterError(field, value, f"a string, not {_what(value)}")
    return value


def _line(field: str, value: object) -> str:
    s = _string(field, value)
    if "\n" in s or "\r" in s:
        raise ParameterError(field, value, "one line of text")
    return s


def _vector3(field: str, value: object) -> tuple[float, float, float]:
    if not isinstance(value, (list, tuple)) or len(value) != 3:
        raise ParameterError(field, value, f"an array of 3 numbers [x, y, z]{_unit(field)}, not {_what(value)}")
    for c in value:
        if isinstance(c, bool) or not isinstance(c, numbers.Real):
            raise ParameterError(field, value, f"an array of 3 numbers [x, y, z]{_unit(field)}")
    try:
        return tuple(float(c) for c in value)  # type: ignore[return-value]
    except (OverflowError, ValueError):
        raise ParameterError(field, value, "an array of 3 numbers in the floating-point range") from None


def _vector2(field: str, value: object) -> tuple[float, float]:
    if not isinstance(value, (list, tuple)) or len(value) != 2 or any(isinstance(c, bool) or not isinstance(c, numbers.Real) for c in value):
        raise ParameterError(field, value, f"an array of 2 numbers [y, z]{_unit(field)}, not {_what(value)}")
    return float(value[0]), float(value[1])


def _direction(field: str, value: object) -> object:
    if isinstance(value, str):
        return value  # a material axis, checked by Pickup
    if not isinstance(value, (list, tuple)) or len(value) != 3:
        raise ParameterError(field, value, f"an array of 3 numbers [x, y, z] or 'e1', 'e2', 'e3', not {_what(value)}")
    return _vector3(field, value)


def _auto_or_int(field: str, value: object) -> object:
    if isinstance(value, str) and value == "auto":
        return value
    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        raise ParameterError(field, value, f"'auto' or an integer, not {_what(value)}")
    return int(value)


def _boolean(field: str, value: object) -> bool:
    if not isinstance(value, bool):
        raise ParameterError(field, _what(value), "true or false")
    return value


def _auto_or_number(field: str, value: object) -> object:
    return value if isinstance(value, str) and value == "auto" else _number(field, value)


def _scheme_options(field: str, value: object) -> dict:
    t = _table(field, value)
    for k, v in t.items():  # names and ranges: RenderSettings, against the scheme
        if isinstance(v, bool) or not isinstance(v, (str, int)):
            raise ParameterError(_dotted(field, k), v, f"a string or an integer, not {_what(v)}")
    return t


_EXCITATION_TYPES: dict[str, Validator] = {
    "time_s": _number, "position_m": _number, "direction": _vector3, "surface_offset_m": _vector2,
    "impulse_ns": _number, "duration_s": _number, "width_m": _number,
    "mass_kg": _number, "speed_m_s": _number, "stiffness": _number, "exponent": _number,
    "displacement_m": _number, "signal": _string, "gain_n": _number,
}  # fmt: skip
_RENDER_TYPES: dict[str, Validator] = {
    "sample_rate_hz": _number, "duration_s": _number,
    "model": lambda f, v: _choice(f, v, (*MODELS, "auto")), "scheme": _string,
    "oversample": _auto_or_int, "normalize": lambda f, v: _choice(f, v, ("peak", "none")),
    "highpass_hz": _number,
    "scheme_options": _scheme_options,
    "tail": lambda f, v: _choice(f, v, TAILS), "max_duration_s": _number, "fade_s": _number,
    "tolerance_cents": _number, "filter_beta": _auto_or_number, "step_switch": _boolean,
}  # fmt: skip
_INSTRUMENT_TYPES: dict[str, Validator] = {
    "a4_hz": _number, "pitch_partial": _integer, "velocity_range_db": _number,
    "damper_t60_s": _number, "steal_ramp_s": _number, "kc_shift_cents": _number,
    "velocity_class_db": _number, "mesh": lambda f, v: _choice(f, v, ("preset", "planned")),
}  # fmt: skip


# ------------------------------------------------------------------ table plumbing


def _table(field: str, value: object, required: bool = True) -> dict | None:
    if value is None and not required:
        return None
    if value is None:
        raise PresetFieldError(field, f"[{field}] is missing: the preset needs a [{field}] table")
    if not isinstance(value, Mapping):
        raise ParameterError(field, value, f"a table [{field}], not {_what(value)}")
    return dict(value)


def _array(field: str, value: object) -> list[dict]:
    if value is None:
        return []
    if not isinstance(value, (list, tuple)) or not all(isinstance(t, Mapping) for t in value):
        raise ParameterError(field, value, f"an array of tables [[{field}]], not {_what(value)}")
    return [dict(t) for t in value]


def _check_keys(table: Mapping, where: str, allowed: Iterable[str], misplaced: Callable[[str], str | None] | None = None) -> None:
    allowed = tuple(allowed)
    for key in table:
        if key in allowed:
            continue
        note = misplaced(key) if misplaced is not None and isinstance(key, str) else None
        if note:
            raise PresetFieldError(_dotted(where, key), note)
        raise _unknown(where, key, allowed)


def _require(table: Mapping, where: str, key: str, what: str) -> object:
    if key not in table:
        field = _dotted(where, key)
        raise PresetFieldError(field, f"{field} is missing: it must be {what}")
    return table[key]


def _get(table: Mapping, where: str, key: str, check: Validator, default: object = None) -> object:
    return check(_dotted(where, key), table[key]) if key in table else default


def _choice(field: str, value: object, choices: Iterable[str]) -> str:
    choices = list(choices)
    s = _string(field, value)
    if s not in choices:
        raise ParameterError(field, value, "one of " + ", ".join(repr(c) for c in choices) + _hint(s, choices))
    return s


# ------------------------------------------------------------------------ building


def _check_schema(data: Mapping, source: str) -> None:
    if "schema" not in data:
        raise PresetFieldError(
            "schema", f"{source}: schema is missing: a preset starts with schema = {SCHEMA_VERSION} "
            f"(the supported schema version)",
        )  # fmt: skip
    v = data["schema"]
    if isinstance(v, bool) or not isinstance(v, int) or v != SCHEMA_VERSION:
        raise PresetFieldError(
            "schema", f"{source}: schema = {v!r} is not supported: this version of reissner_audio "
            f"reads schema = {SCHEMA_VERSION}",
        )  # fmt: skip


def _section(t: dict) -> Section:
    w = "beam.section"
    shape = _choice(w + ".shape", _require(t, w, "shape", "one of 'circle', 'rectangle', 'tube'"), SHAPE_KEYS)
    own = SHAPE_KEYS[shape]

    def misplaced(key: str) -> str | None:
        owners = [s for s, ks in SHAPE_KEYS.items() if key in ks]
        if not owners:
            return None
        return (f"{w}.{key} is not a key of a {shape!r} section (it belongs to {' or '.join(map(repr, owners))}); "
                f"a {shape} takes {', '.join(own)}")  # fmt: skip

    _check_keys(t, w, ("shape", *own), misplaced)
    dims = {k: _number(_dotted(w, k), _require(t, w, k, f"a number{_unit(k)} for a {shape}")) for k in own}
    return Section(shape, **dims)


def _material(t: dict) -> Material:
    w = "beam.material"
    _check_keys(t, w, MATERIAL_KEYS)
    return Material(
        _number(w + ".density_kg_m3", _require(t, w, "density_kg_m3", "a number (kg/m³)")),
        _number(w + ".young_pa", _require(t, w, "young_pa", "a number (Pa)")),
        _get(t, w, "poisson", _number),
        _get(t, w, "shear_pa", _number),
    )


def _losses(t: dict) -> Losses:
    w = "beam.loss"
    _check_keys(t, w, LOSS_KEYS)
    kw = {k: _number(_dotted(w, k), t[k]) for k in ("freq_low_hz", "freq_high_hz") if k in t}
    return Losses(
        _number(w + ".t60_low_s", _require(t, w, "t60_low_s", "a number (s)")),
        _number(w + ".t60_high_s", _require(t, w, "t60_high_s", "a number (s)")),
        **kw,
    )


def _boundary(t: dict) -> Boundary:
    w = "boundary"
    _check_keys(t, w, BOUNDARY_KEYS)
    sides = "one of " + ", ".join(map(repr, BOUNDARY_CODES))
    return Boundary(
        _choice(w + ".left", _require(t, w, "left", sides), BOUNDARY_CODES),
        _choice(w + ".right", _require(t, w, "right", sides), BOUNDARY_CODES),
        _get(t, w, "tension_n", _number, 0.0),
    )


def _beam(data: dict) -> Beam:
    w = "beam"
    t = _table(w, data.get(w))
    _check_keys(t, w, BEAM_KEYS)
    length = _number("beam.length_m", _require(t, w, "length_m", "a number (m)"))
    elements = _integer("beam.elements", _require(t, w, "elements", f"an integer from 2 to {MAX_ELEMENTS}"))
    strain_map = _get(t, w, "strain_map", lambda f, v: _choice(f, v, STRAIN_MAPS), "cayley")
    lumping = _get(t, w, "inertia_lumping", lambda f, v: _choice(f, v, INERTIA_LUMPINGS), "segment")
    curvature = _get(t, w, "curvature_per_m", _vector3, (0.0, 0.0, 0.0))
    section = _section(_table("beam.section", t.get("section")))
    material = _material(_table("beam.material", t.get("material")))
    loss_t = _table("beam.loss", t.get("loss"), required=False)
    losses = None if loss_t is None else _losses(loss_t)
    boundary = _boundary(_table("boundary", data.get("boundary")))
    return Beam(length, section, material, elements, boundary, losses, curvature, strain_map, lumping)


def _excitation(t: dict, i: int, base_dir: Path | None, read_s: float | None = None) -> object:
    w = f"excitation[{i}]"
    kind = _choice(w + ".kind", _require(t, w, "kind", "one of " + ", ".join(map(repr, KIND_KEYS))), KIND_KEYS)
    own = KIND_KEYS[kind]

    def misplaced(key: str) -> str | None:
        owners = [k for k, ks in KIND_KEYS.items() if key in ks]
        if not owners:
            return None
        return (f"{w}.{key} is not a key of a {kind!r} excitation (it belongs to {' or '.join(map(repr, owners))}); "
                f"a {kind} takes {', '.join(own)}")  # fmt: skip

    _check_keys(t, w, (*EXCITATION_KEYS, *own), misplaced)
    _require(t, w, "position_m", "a number (m) on the beam")
    if kind == "force":
        _require(t, w, "signal", "a WAV path (relative to the preset's folder) or 'input'")
    kw = {k: _EXCITATION_TYPES[k](_dotted(w, k), v) for k, v in t.items() if k != "kind"}
    sig = kw.get("signal")
    if isinstance(sig, str) and sig != "input":
        p = Path(sig).expanduser()
        if not p.is_absolute() and base_dir is not None:
            p = base_dir / p
        kw["signal"] = str(p)
        kw["read_s"] = read_s  # only what the render plays
    return KINDS[kind](name=w, **kw)


def _pickup(t: dict, i: int) -> Pickup:
    w = f"pickup[{i}]"
    _check_keys(t, w, PICKUP_KEYS)
    return Pickup(
        _number(w + ".position_m", _require(t, w, "position_m", "a number (m) on the beam")),
        _get(t, w, "quantity", lambda f, v: _choice(f, v, QUANTITIES), "velocity"),
        _get(t, w, "direction", _direction, (0.0, 0.0, 1.0)),
        name=w,
        surface_offset_m=_get(t, w, "surface_offset_m", _vector2, (0.0, 0.0)),
    )


def _render(data: dict) -> RenderSettings:
    w = "render"
    t = _table(w, data.get(w), required=False) or {}
    _check_keys(t, w, RENDER_KEYS)
    return RenderSettings(**{k: _RENDER_TYPES[k](_dotted(w, k), v) for k, v in t.items()})


def _instrument(data: dict) -> InstrumentSettings:
    w = "instrument"
    t = _table(w, data.get(w), required=False) or {}
    _check_keys(t, w, INSTRUMENT_KEYS)
    return InstrumentSettings(**{k: _INSTRUMENT_TYPES[k](_dotted(w, k), v) for k, v in t.items()})


def scene_from_dict(
    data: Mapping,
    *,
    overrides: Mapping[str, object] | Iterable[tuple[str, object]] | None = None,
    base_dir: str | os.PathLike | None = None,
    source: str = "<preset>",
    default_name: str = "scene",
) -> Scene:
    """Validate parsed preset data (as from ``tomllib``) and build its :class:`Scene`.

    Parameters
    ----------
    data : mapping
        The preset's tables and keys (not modified).
    overrides : mapping or iterable of (key, value), optional
        Dotted keys and values applied before validation (see :func:`apply_overrides`).
    base_dir : path, optional
        Folder that relative ``signal`` paths of force excitations are relative to.
    source : str
        Where the data came from, for messages.
    default_name : str
        The scene's name when the data has no ``name``.

    Raises
    ------
    PresetError, ParameterError
        Both :class:`~reissner_audio.errors.ReissnerError`; nothing else.
    """
    return _scene_and_instrument(data, overrides, base_dir, source, default_name)[0]


def _scene_and_instrument(data, overrides, base_dir, source, default_name) -> tuple[Scene, InstrumentSettings]:
    """:func:`scene_from_dict` and the validated ``[instrument]`` table (defaults where absent)."""
    if not isinstance(data, Mapping):
        raise PresetError(f"{source}: a preset is a table of keys, not {_what(data)}")
    _check_nesting(data, "")
    data = copy.deepcopy(dict(data))
    _check_schema(data, source)
    if overrides:
        apply_overrides(data, overrides)
        _check_schema(data, "--set")
    _check_keys(data, "", TOP_KEYS)
    base = None if base_dir is None else Path(base_dir)
    name = _get(data, "", "name", _line, default_name)
    description = _get(data, "", "description", _line, "")
    try:
        beam = _beam(data)
        render = _render(data)
        excitations = [_excitation(t, i, base, render.duration_s)
                       for i, t in enumerate(_array("excitation", data.get("excitation")))]  # fmt: skip
        pickups = [_pickup(t, i) for i, t in enumerate(_array("pickup", data.get("pickup")))]
        instrument = _instrument(data)
        return Scene(beam, excitations, pickups, render, name, description), instrument
    except ReissnerError:
        raise
    except (ArithmeticError, TypeError, ValueError, KeyError, IndexError, AttributeError) as exc:
        # a model class let a non-library error through: keep the promise of the module
        raise PresetError(f"{source}: the scene cannot be built: {type(exc).__name__}: {exc}") from exc


# ----------------------------------------------------------------------- overrides


def _set_one(data: dict, key: str, value: object) -> None:
    parts = _split_key(key)
    node: dict = data
    spec: dict = _TREE
    where = ""
    for n, (name, idx) in enumerate(parts):
        last = n == len(parts) - 1
        field = _dotted(where, name)
        if name not in spec:
            err = _unknown(where, name, spec)
            raise PresetFieldError(err.field, f"--set {key}: {err}")
        sub = spec[name]
        if isinstance(sub, list):  # an array of tables
            if idx is None:
                if last:
                    node[name] = _plain(value)
                    return
                raise PresetFieldError(field, f"--set {key}: {field} is an array of tables; give an index, e.g. {field}[0].{parts[n + 1][0]}")
            arr = node.get(name)
            count = len(arr) if isinstance(arr, list) else 0
            if not 0 <= idx < count:
                have = f"{count} [[{field}]] table{'s' if count != 1 else ''}"
                span = {0: "", 1: f" (only {field}[0])"}.get(count, f" ({field}[0] … {field}[{count - 1}])")
                raise PresetFieldError(f"{field}[{idx}]", f"--set {key}: {field}[{idx}] is out of range: the preset has {have}{span}")
            if last:
                arr[idx] = _plain(value)
                return
            node = arr[idx]
            if not isinstance(node, dict):
                raise ParameterError(f"{field}[{idx}]", node, "a table")
            spec, where = sub[0], f"{field}[{idx}]"
            continue
        if idx is not None:
            raise PresetFieldError(f"{field}[{idx}]", f"--set {key}: {field} is not an array of tables, so {field}[{idx}] means nothing")
        if last:
            node[name] = _plain(value)
            return
        if sub is None:
            raise PresetFieldError(field, f"--set {key}: {field} is a value, not a table, so it has no key {parts[n + 1][0]!r}")
        child = node.get(name)
        if child is None:
            child = node[name] = {}
        if not isinstance(child, dict):
            raise ParameterError(field, child, f"a table [{field}]")
        node, spec, where = child, sub, field


def apply_overrides(data: dict, overrides: Mapping[str, object] | Iterable[tuple[str, object]]) -> dict:
    """Set dotted keys in parsed preset data, in place (and return it).

    Keys are those of the preset, dotted (``"beam.section.radius_m"``), with an index
    into an array of tables (``"excitation[0].impulse_ns"``, ``"pickup[1].direction"``).
    A key naming a table or an array replaces it whole (``"beam.section"`` with
    ``{"shape": "rectangle", ...}``). Unknown keys and out-of-range indices raise
    :class:`PresetFieldError` naming them; the values are checked when the scene is
    built.
    """
    if isinstance(overrides, Mapping):
        items = list(overrides.items())
    elif isinstance(overrides, Iterable) and not isinstance(overrides, (str, bytes)):
        items = list(overrides)
        if not all(isinstance(it, tuple) and len(it) == 2 for it in items):
            raise ParameterError("overrides", overrides, "a dict of dotted keys → values, or (key, value) pairs")
    else:
        raise ParameterError("overrides", overrides, "a dict of dotted keys → values, or (key, value) pairs")
    for key, value in items:
        _check_nesting(value, key if isinstance(key, str) else "--set")
        _set_one(data, key, value)
    return data


# ------------------------------------------------------------------ finding presets


def preset_dirs() -> list[Path]:
    """Folders searched for preset names, in order: the shipped ``presets/`` beside the
    package (repository layout), ``reissner_audio/presets_data/`` (an installed copy),
    then those of ``$REISSNER_AUDIO_PRESETS``. Only existing folders are listed."""
    package = Path(__file__).resolve().parent.parent
    dirs = [package.parent / "presets", package / "presets_data"]
    env = os.environ.get(ENV_VAR, "")
    dirs += [Path(p).expanduser() for p in env.split(os.pathsep) if p.strip()]
    out: list[Path] = []
    for d in dirs:
        try:
            if d.is_dir() and d.resolve() not in [o.resolve() for o in out]:
                out.append(d)
        except OSError:
            continue
    return out


def _available() -> dict[str, Path]:
    found: dict[str, Path] = {}
    for d in preset_dirs():
        try:
            files = sorted(d.glob("*.toml"))
        except OSError:
            continue
        for f in files:
            found.setdefault(f.stem, f)
    return found


def find_preset(name_or_path: str | os.PathLike) -> Path:
    """The file of a preset name (``"steel-bar"``) or a path to a ``.toml`` file."""
    if isinstance(name_or_path, os.PathLike):
        name_or_path = os.fspath(name_or_path)
    if not isinstance(name_or_path, str) or not name_or_path.strip():
        raise PresetError(f"a preset is a name or a path to a .toml file, not {name_or_path!r}")
    s = name_or_path.strip()
    looks_like_path = s.endswith(".toml") or os.sep in s or "/" in s or (os.altsep is not None and os.altsep in s)
    p = Path(s).expanduser()
    if looks_like_path:
        if p.is_file():
            return p
        shipped = _available().get(p.stem) if p.name == s and p.suffix == ".toml" else None
        if shipped is not None:
            return shipped
        raise PresetError(f"preset file not found: {s}")
    available = _available()
    if s in available:
        return available[s]
    if p.is_file():
        return p
    names = sorted(available)
    hint = _hint(s, names)
    listing = ", ".join(names) if names else f"none (no preset folder found; set ${ENV_VAR})"
    raise PresetError(f"no preset named {s!r}{hint}; available presets: {listing}")


#: Largest preset file read (bytes); a shipped preset is ~2 kB.
MAX_PRESET_BYTES = 1 << 20


def _read(path: Path) -> dict:
    try:
        size = path.stat().st_size
        if size > MAX_PRESET_BYTES:
            raise PresetError(f"{path}: the preset is {size} bytes: at most {MAX_PRESET_BYTES} bytes (1 MiB) are read")
        with open(path, "rb") as f:
            raw = f.read(MAX_PRESET_BYTES + 1)  # (it may have grown since)
        if len(raw) > MAX_PRESET_BYTES:
            raise PresetError(f"{path}: the preset is over {MAX_PRESET_BYTES} bytes: at most {MAX_PRESET_BYTES} bytes (1 MiB) are read")
        text = raw.decode("utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise PresetError(f"{path}: cannot read the preset: {exc}") from None
    try:
        data = _toml(text, str(path))
    except tomllib.TOMLDecodeError as exc:
        raise PresetError(f"{path}: invalid TOML: {exc}") from None
    _check_nesting(data, "")
    return data


def load_preset(
    name_or_path: str | os.PathLike,
    overrides: Mapping[str, object] | Iterable[tuple[str, object]] | None = None,
) -> Scene:
    """Load a preset by name (from :func:`preset_dirs`) or path, apply overrides, and
    return its validated :class:`Scene`.

    Parameters
    ----------
    name_or_path : str or path
        ``"steel-bar"``, or the path of a ``.toml`` file.
    overrides : dict, optional
        Dotted keys → values, like the CLI's ``--set`` (see :func:`apply_overrides`):
        ``{"render.duration_s": 0.5, "excitation[0].impulse_ns": 0.01}``.

    Raises
    ------
    PresetError
        Not found (with the available names), not TOML (with line and column), wrong
        schema, unknown / missing keys (:class:`PresetFieldError`).
    ParameterError
        A value of the wrong type or out of range, naming the dotted field.
    """
    path = find_preset(name_or_path)
    data = _read(path)
    return scene_from_dict(data, overrides=overrides, base_dir=path.resolve().parent, source=str(path), default_name=path.stem)


def load_instrument(
    name_or_path: str | os.PathLike,
    overrides: Mapping[str, object] | Iterable[tuple[str, object]] | None = None,
) -> tuple[Scene, InstrumentSettings]:
    """:func:`load_preset` and the preset's ``[instrument]`` table (notes, damper,
    velocity; docs/instrument.md), defaults where the preset has none."""
    path = find_preset(name_or_path)
    data = _read(path)
    return _scene_and_instrument(data, overrides, path.resolve().parent, str(path), path.stem)


def list_presets() -> list[tuple[str, str]]:
    """``(name, description)`` of every preset found, sorted by name.

    A file that cannot be read or parsed is listed with the reason as its description.
    """
    out = []
    for name, path in _available().items():
        try:
            data = _read(path)
            desc = data.get("description", "")
            desc = desc if isinstance(desc, str) else repr(desc)
        except PresetError as exc:
            desc = f"(unreadable: {str(exc).removeprefix(str(path) + ': ')})"
        out.append((name, desc.splitlines()[0] if desc else ""))
    return sorted(out)
