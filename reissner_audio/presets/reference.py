"""The reference of every preset key, read from the loader itself so it cannot drift.

:func:`preset_keys` walks the loader's key tables (:data:`~.loader.TOP_KEYS` … and the
section-shape and excitation-kind variants) and asks the validators about each key:
its type is what the loader says when given a value of the wrong type, its allowed
range what the model's dataclasses say when given an out-of-range one, its default the
value a scene gets when the key is left out (or "required" when the loader refuses
that). ``docs/presets.md`` is this table (``python -m reissner_audio.cli.docs``).
"""
from __future__ import annotations

import copy
import warnings
from dataclasses import dataclass

from ..errors import ParameterError, PresetError
from ..schemes import SCHEMES
from . import loader

__all__ = ["BASE_PRESET", "KeyInfo", "preset_keys"]

#: The shipped preset whose data the keys are probed in (ranges that depend on other
#: keys, such as a position on the beam, are its ranges).
BASE_PRESET = "steel-bar"

#: A valid table of each variant (only to probe the variant's keys).
_SECTIONS = {
    "circle": {"shape": "circle", "radius_m": 0.005},
    "rectangle": {"shape": "rectangle", "width_m": 0.02, "thickness_m": 0.005},
    "tube": {"shape": "tube", "outer_radius_m": 0.006, "inner_radius_m": 0.005},
}  # fmt: skip
_EXCITATIONS = {
    "strike": {"kind": "strike", "position_m": 0.02, "impulse_ns": 2e-3, "duration_s": 2e-4, "width_m": 0.01},
    "hammer": {"kind": "hammer", "position_m": 0.02, "mass_kg": 0.01, "speed_m_s": 1.0, "stiffness": 1e8, "exponent": 1.5},
    "pluck": {"kind": "pluck", "position_m": 0.25, "displacement_m": 1e-3, "duration_s": 0.01},
    "force": {"kind": "force", "position_m": 0.02, "signal": "input", "gain_n": 1.0},
}  # fmt: skip
#: Where a table's values land in a :class:`~reissner_audio.Scene` (for the defaults).
_ATTRIBUTES = {"": (), "beam": ("beam",), "beam.section": ("beam", "section"), "beam.material": ("beam", "material"),
               "beam.loss": ("beam", "losses"), "boundary": ("beam", "boundary"), "excitation": ("excitations", 0),
               "pickup": ("pickups", 0), "render": ("render",)}  # fmt: skip
_WRONG_TYPE = {"wrong": "type"}  # a table, which no leaf accepts
_OUT_OF_RANGE = (-1e300, 1e300, -(10**9), 10**12, "?", [0.0, 0.0, 0.0], [1e300, 1e300, 1e300])


@dataclass(frozen=True)
class KeyInfo:
    """One preset key.

    Attributes
    ----------
    key : str
        Dotted key, ``[]`` for an array of tables (``"excitation[].impulse_ns"``).
    variant : str
        The variant that takes it (``"shape = circle"``, ``"kind = strike"``), or "".
    type : str
        The values of the right type, in the loader's words.
    unit : str
        SI unit, from the key's suffix ("" for none).
    allowed : str
        The allowed range in the validators' words ("" when every value of the type is).
    default : str
        ``"required"``, or the value when the key is left out (``repr``).
    """

    key: str
    variant: str
    type: str
    unit: str
    allowed: str
    default: str


def _refusal(data: dict, dotted: str, value: object) -> str | None:
    """The validator's ``allowed`` text for ``dotted = value``, or None if accepted."""
    try:
        with warnings.catch_warnings():  # a probe of 1e300 overflows a norm: refused all the same
            warnings.simplefilter("ignore", RuntimeWarning)
            loader.scene_from_dict(data, overrides={dotted: value})
    except ParameterError as exc:
        if exc.field == dotted:
            return exc.allowed
        return None
    except PresetError:
        return None
    return None


def _default(data: dict, table: str, name: str) -> str:
    trimmed = copy.deepcopy(data)
    node = trimmed
    for part in table.split(".") if table else ():
        node = node.setdefault(part, {}) if isinstance(node, dict) else node[part]
        if isinstance(node, list):
            node = node[0]
    node.pop(name, None)
    try:
        scene, instrument = loader._scene_and_instrument(trimmed, None, None, "<preset>", "<file name>")
    except loader.PresetFieldError as exc:
        if "missing" in str(exc):
            return "required"
        raise
    obj = instrument if table == "instrument" else scene
    for step in _ATTRIBUTES.get(table, ()):
        obj = obj[step] if isinstance(step, int) else getattr(obj, step)
    value = getattr(obj, name)
    if name == "scheme_options":
        return "{}"
    if value == "<file name>":
        return "the file name"
    if value is None:
        return "derived" if name in ("poisson", "shear_pa", "scheme", "pitch_partial") else "none"
    if isinstance(value, tuple):
        value = [float(v) for v in value]
    return repr(value)


def _row(data: dict, table: str, name: str, variant: str = "") -> KeyInfo:
    array = table in ("excitation", "pickup")
    dotted = f"{table}[0].{name}" if array else (f"{table}.{name}" if table else name)
    shown = f"{table}[].{name}" if array else dotted
    wrong = _refusal(data, dotted, _WRONG_TYPE) or ""
    kind = wrong.split(", not ")[0]
    said: list[str] = []
    for probe in _OUT_OF_RANGE:
        text = _refusal(data, dotted, probe)
        if text is not None and text != wrong and text.split(", not ")[0] != kind and text not in said:
            said.append(text)
    allowed = "; ".join(said)
    unit = loader._unit(dotted).strip(" ()")
    return KeyInfo(shown, variant, kind, unit, allowed, _default(data, table, name))


def _scheme_option_rows() -> list[KeyInfo]:
    rows = []
    for scheme, cls in sorted(SCHEMES.items()):
        for name, allowed in sorted(cls.scene_options.items()):
            if isinstance(allowed, range):
                text, kind = f"an integer from {allowed.start} to {allowed.stop - 1}", "an integer"
            else:
                text, kind = "one of " + ", ".join(repr(a) for a in allowed), "a string"
            rows.append(KeyInfo(f"render.scheme_options.{name}", f"scheme = {scheme}", kind, "", text, "the scheme's"))
    return rows


def preset_keys() -> list[KeyInfo]:
    """Every key a preset may have, in the order of a preset file.

    Returns
    -------
    list of KeyInfo
    """
    base = loader._read(loader.find_preset(BASE_PRESET))
    base["excitation"] = base["excitation"][:1]
    base["pickup"] = base["pickup"][:1]
    base["beam"]["elements"] = 4  # a scene checks its step against the mesh's omega_max: keep the eigenproblem small
    rows: list[KeyInfo] = []
    for name in ("schema", "name", "description"):
        if name == "schema":
            rows.append(KeyInfo("schema", "", "an integer", "", f"{loader.SCHEMA_VERSION} (this version)", "required"))
        else:
            rows.append(_row(base, "", name))
    for name in ("length_m", "elements", "strain_map", "inertia_lumping", "curvature_per_m"):
        rows.append(_row(base, "beam", name))
    for shape, keys in loader.SHAPE_KEYS.items():
        data = copy.deepcopy(base)
        data["beam"]["section"] = dict(_SECTIONS[shape])
        if shape == next(iter(loader.SHAPE_KEYS)):
            rows.append(_row(data, "beam.section", "shape"))
        rows += [_row(data, "beam.section", k, f"shape = {shape}") for k in keys]
    rows += [_row(base, "beam.material", k) for k in loader.MATERIAL_KEYS]
    rows += [_row(base, "beam.loss", k) for k in loader.LOSS_KEYS]
    rows += [_row(base, "boundary", k) for k in loader.BOUNDARY_KEYS]
    common_done = False
    for kind, keys in loader.KIND_KEYS.items():
        data = copy.deepcopy(base)
        data["excitation"] = [dict(_EXCITATIONS[kind])]
        if kind == "pluck":  # a pluck needs a held end
            data["boundary"]["left"] = "clamped"
        if not common_done:
            rows += [_row(data, "excitation", k) for k in loader.EXCITATION_KEYS]
            common_done = True
        rows += [_row(data, "excitation", k, f"kind = {kind}") for k in keys]
    rows += [_row(base, "pickup", k) for k in loader.PICKUP_KEYS]
    render = [k for k in loader.RENDER_KEYS if k != "scheme_options"]
    rows += [_row(base, "render", k) for k in render]
    rows += [_row(base, "instrument", k) for k in loader.INSTRUMENT_KEYS]
    return rows + _scheme_option_rows()
