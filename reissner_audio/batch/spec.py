"""The batch SPEC: a TOML file (``schema = 1``) that says which renders to make.

Every key, its type and default is in ``docs/batch.md``; in short::

    schema = 1
    preset = "steel-bar"                    # a preset name or a .toml path (relative to the spec)
    name = "bar_{excitation[0].position_m}"  # file-name pattern (default "{preset}_{job}")
    format = "wav"                          # "wav" | "flac"

    [set]                                   # overrides for every job, like --set
    "render.duration_s" = 0.5

    [grid]                                  # dotted key -> list of values: their Cartesian product
    "excitation[0].position_m" = [0.02, 0.1, 0.25]
    "excitation[0].impulse_ns" = [1e-3, 4e-3]

    [[job]]                                 # explicit jobs (added after the grid)
    "beam.elements" = 48

    # notes = [60, 62]; velocities = [40, 100]   # only with the Instrument

Keys of ``[set]``, ``[grid]`` and ``[[job]]`` are quoted dotted preset keys, exactly as
``--set`` takes them; an unquoted ``render.duration_s = 0.5`` (a TOML sub-table) is
flattened to the same key. Every field is checked here, before any work starts; an error
is a :class:`~reissner_audio.errors.ParameterError` naming the field in the spec, e.g.
``grid."beam.elements"[2]``. Whether the values make valid scenes is checked per job in
:mod:`.jobs` (named the same way).

Examples
--------
>>> spec = parse_spec({"schema": 1, "preset": "steel-bar", "grid": {"beam.elements": [8, 16]}})
>>> spec.grid
(('beam.elements', (8, 16)),)
"""
from __future__ import annotations

import difflib
import importlib.util
import math
import os
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

from ..errors import ParameterError, PresetError

__all__ = ["SCHEMA_VERSION", "SPEC_KEYS", "FORMATS", "MAX_JOBS", "BatchSpec", "parse_spec", "load_spec", "with_set",
           "instrument_available"]  # fmt: skip

SCHEMA_VERSION = 1
SPEC_KEYS = ("schema", "preset", "description", "name", "format", "set", "grid", "job", "notes", "velocities")
FORMATS = ("wav", "flac")
#: The most jobs one spec may expand to (bounded time and memory for every accepted spec).
MAX_JOBS = 100_000
DEFAULT_NAME = "{preset}_{job}"
INSTRUMENT_MODULE = "reissner_audio.engine.instrument"


@dataclass(frozen=True)
class BatchSpec:
    """A parsed, checked batch spec.

    Attributes
    ----------
    preset : str
        A shipped preset name, or the resolved path of a preset file.
    name : str
        File-name pattern (``{dotted.key}``, ``{job}``, ``{id}``, ``{preset}``, ``{note}``,
        ``{velocity}`` placeholders).
    format : {"wav", "flac"}
    set : tuple of (key, value)
        Overrides of every job, in spec order.
    grid : tuple of (key, tuple of values)
        The grid axes in spec order; the last axis varies fastest.
    jobs : tuple of tuples of (key, value)
        The explicit ``[[job]]`` tables.
    notes, velocities : tuple of int
        MIDI notes (0–127) and velocities (1–127) of a tuned sample library; empty
        without them (they need the Instrument).
    source : str
        The spec file, or ``"<spec>"``.
    extra_set : tuple of (key, value)
        Overrides from the command line (``--set``, :func:`with_set`), applied to every
        job last, over ``[set]`` and ``[[job]]``.
    """

    preset: str
    name: str = DEFAULT_NAME
    format: str = "wav"
    set: tuple[tuple[str, object], ...] = ()
    grid: tuple[tuple[str, tuple], ...] = ()
    jobs: tuple[tuple[tuple[str, object], ...], ...] = ()
    notes: tuple[int, ...] = ()
    velocities: tuple[int, ...] = ()
    description: str = ""
    source: str = "<spec>"
    extra_set: tuple[tuple[str, object], ...] = ()

    @property
    def n_jobs(self) -> int:
        """How many jobs the spec expands to (grid product × notes × velocities, plus [[job]])."""
        return _grid_size(self.grid, self.notes, self.velocities) + len(self.jobs)


def instrument_available() -> bool:
    """True when ``reissner_audio.engine.instrument`` can be imported (note jobs need it)."""
    try:
        return importlib.util.find_spec(INSTRUMENT_MODULE) is not None
    except (ImportError, ValueError):
        return False


def _q(key: str) -> str:
    """A dotted key as it is written in the spec: ``"beam.elements"``."""
    return '"' + key.replace("\\", "\\\\").replace('"', '\\"') + '"'


def _what(value: object) -> str:
    names = {bool: "a boolean", str: "a string", int: "an integer", float: "a float", dict: "a table", list: "an array"}
    return names.get(type(value), f"a {type(value).__name__}")


def _hint(word: str, choices) -> str:
    close = difflib.get_close_matches(word, list(choices), n=1)
    return f" (did you mean {close[0]!r}?)" if close else f" (keys: {', '.join(choices)})"


def _check_key(field: str, key: str) -> None:
    from ..presets.loader import _split_key  # the same key syntax as --set

    try:
        _split_key(key)
    except ParameterError:
        raise ParameterError(field, key, "a dotted preset key such as render.duration_s or excitation[0].impulse_ns") from None


def _flatten(where: str, table: Mapping, prefix: str = "") -> list[tuple[str, object]]:
    """Dotted keys of a ``[set]``-like table: quoted keys as they are, sub-tables of bare keys flattened."""
    out: list[tuple[str, object]] = []
    for key, value in table.items():
        full = f"{prefix}.{key}" if prefix else key
        if isinstance(value, dict) and "." not in key and "[" not in key:
            if not value:
                raise ParameterError(f"{where}.{_q(full)}", value, "a value, or a table of dotted keys (not empty)")
            out.extend(_flatten(where, value, full))
            continue
        _check_key(f"{where}.{_q(full)}", full)
        out.append((full, value))
    return out


def _check_value(field: str, value: object) -> None:
    """A TOML value (what --set accepts): no NaN or infinity anywhere in it, no date."""
    if not isinstance(value, (bool, int, float, str, list, dict)):
        raise ParameterError(field, value, "a number, string, boolean, array or table (a TOML value)")
    if isinstance(value, float) and not math.isfinite(value):
        raise ParameterError(field, value, "a finite number")
    if isinstance(value, list):
        for i, v in enumerate(value):
            _check_value(f"{field}[{i}]", v)
    if isinstance(value, dict):
        for k, v in value.items():
            _check_value(f"{field}.{k}", v)


def _table(data: Mapping, key: str) -> dict:
    value = data.get(key, {})
    if not isinstance(value, dict):
        raise ParameterError(key, value, f"a table [{key}] of dotted preset keys, not {_what(value)}")
    return value


def _midi(field: str, value: object, low: int, what: str) -> tuple[int, ...]:
    if not isinstance(value, list) or not value:
        raise ParameterError(field, value, f"a non-empty array of {what}")
    for i, v in enumerate(value):
        if isinstance(v, bool) or not isinstance(v, int) or not low <= v <= 127:
            raise ParameterError(f"{field}[{i}]", v, f"an integer from {low} to 127 ({what})")
    if len(set(value)) != len(value):
        raise ParameterError(field, value, f"{what} without repeats")
    return tuple(value)


def _grid_size(grid, notes, velocities) -> int:
    if not grid and not notes:
        return 0
    n = math.prod(len(values) for _, values in grid)
    return n * len(notes) * len(velocities) if notes else n


def _resolve_preset(value: object, base_dir: Path | None) -> str:
    from ..presets.loader import find_preset

    if not isinstance(value, str) or not value.strip():
        raise ParameterError("preset", value, "a preset name (see 'reissner-audio presets') or a path to a .toml file")
    text = value.strip()
    candidate = Path(text).expanduser()
    if base_dir is not None and not candidate.is_absolute() and (base_dir / candidate).is_file():
        text = str(base_dir / candidate)  # a path in the spec is relative to the spec
    try:
        path = find_preset(text)
    except PresetError as exc:
        raise ParameterError("preset", value, f"a preset name or an existing .toml file ({exc})") from None
    return text if path.stem == text else str(path.resolve())


def parse_spec(data: Mapping, source: str = "<spec>", base_dir: str | os.PathLike | None = None) -> BatchSpec:
    """Check parsed spec data and return the :class:`BatchSpec`.

    Parameters
    ----------
    data : mapping
        The parsed TOML.
    source : str
        Where it came from (for messages).
    base_dir : path, optional
        Folder that a relative ``preset`` path is looked up in first (the spec's own).

    Raises
    ------
    ParameterError
        The first bad field, named as in the spec (``grid."beam.elements"[2]``).
    """
    if not isinstance(data, Mapping):
        raise ParameterError("spec", data, "a TOML table")
    for key in data:
        if key not in SPEC_KEYS:
            raise ParameterError(str(key), data[key], "not there: unknown spec key" + _hint(str(key), SPEC_KEYS))
    if "schema" not in data:
        raise ParameterError("schema", None, f"given: schema = {SCHEMA_VERSION} (the first line of a batch spec)")
    if data["schema"] != SCHEMA_VERSION or isinstance(data["schema"], bool):
        raise ParameterError("schema", data["schema"], f"{SCHEMA_VERSION} (the only batch spec schema)")
    if "preset" not in data:
        raise ParameterError("preset", None, "given: a preset name or a path to a .toml file")
    preset = _resolve_preset(data["preset"], None if base_dir is None else Path(base_dir))
    description = data.get("description", "")
    if not isinstance(description, str):
        raise ParameterError("description", description, "a string")
    name = data.get("name", DEFAULT_NAME)
    if not isinstance(name, str) or not name.strip() or "\n" in name or "/" in name or "\\" in name:
        raise ParameterError("name", name, "a one-line file-name pattern without / or \\, e.g. \"bar_{beam.elements}\"")
    fmt = data.get("format", "wav")
    if fmt not in FORMATS:
        raise ParameterError("format", fmt, " or ".join(f'"{f}"' for f in FORMATS))

    set_items = _flatten("set", _table(data, "set"))
    for key, value in set_items:
        _check_value(f"set.{_q(key)}", value)
    set_keys = {k for k, _ in set_items}

    grid = []
    for key, values in _flatten("grid", _table(data, "grid")):
        field = f"grid.{_q(key)}"
        if not isinstance(values, list) or not values:
            raise ParameterError(field, values, "a non-empty array of values (one job per value)")
        if key in set_keys:
            raise ParameterError(field, values, "a key that is not also in [set]")
        for i, v in enumerate(values):
            _check_value(f"{field}[{i}]", v)
        if len({repr(v) for v in values}) != len(values):
            raise ParameterError(field, values, "values without repeats")
        grid.append((key, tuple(values)))

    tables = data.get("job", [])
    if not isinstance(tables, list) or not all(isinstance(t, dict) for t in tables):
        raise ParameterError("job", tables, "[[job]] tables of dotted preset keys")
    jobs = []
    for j, table in enumerate(tables):
        items = _flatten(f"job[{j}]", table)
        for key, value in items:
            _check_value(f"job[{j}].{_q(key)}", value)
        jobs.append(tuple(items))

    notes = velocities = ()
    if "notes" in data or "velocities" in data:
        field = "notes" if "notes" in data else "velocities"
        if not instrument_available():
            raise ParameterError(field, data[field], f"left out: a note library needs the Instrument ({INSTRUMENT_MODULE}), "
                                 "which this installation does not have; vary the excitation in [grid] instead")  # fmt: skip
        if "notes" not in data:
            raise ParameterError("notes", None, "given with velocities (the notes to render)")
        notes = _midi("notes", data["notes"], 0, "MIDI notes")
        velocities = _midi("velocities", data["velocities"], 1, "MIDI velocities") if "velocities" in data else (100,)

    spec = BatchSpec(preset=preset, name=name.strip(), format=fmt, set=tuple(set_items), grid=tuple(grid),
                     jobs=tuple(jobs), notes=notes, velocities=velocities, description=description,
                     source=source)  # fmt: skip
    if spec.n_jobs == 0 and not jobs:
        spec = BatchSpec(**{**spec.__dict__, "jobs": ((),)})  # no grid, no [[job]]: one job with [set]
    if spec.n_jobs > MAX_JOBS:
        raise ParameterError("grid", f"{spec.n_jobs} jobs", f"at most {MAX_JOBS} jobs in one spec")
    return spec


def with_set(spec: BatchSpec, pairs, field: str = "--set") -> BatchSpec:
    """The spec with more overrides for every job (``reissner-audio batch --set``), applied last.

    Raises
    ------
    ParameterError
        A key that is a grid axis (it would make the grid's jobs equal), or a bad key.
    """
    items = list(pairs.items()) if isinstance(pairs, Mapping) else list(pairs)
    grid = {k for k, _ in spec.grid}
    for key, value in items:
        _check_key(field, key)
        _check_value(f"{field} {key}", value)
        if key in grid:
            raise ParameterError(field, f"{key}={value!r}", f"a key that is not a [grid] axis ({_q(key)} is one)")
    merged = {**dict(spec.extra_set), **dict(items)}
    return BatchSpec(**{**spec.__dict__, "extra_set": tuple(merged.items())})


def load_spec(path: str | os.PathLike) -> BatchSpec:
    """Read and check a spec file (see :func:`parse_spec`).

    Raises
    ------
    ParameterError
        Field ``"spec"``: not found, not readable, not TOML (line and column); or the
        first bad field.
    """
    p = Path(os.fspath(path)).expanduser()
    try:
        text = p.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise ParameterError("spec", str(path), f"a readable UTF-8 TOML file ({exc.__class__.__name__}: {exc})") from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ParameterError("spec", str(path), f"valid TOML ({exc})") from None
    return parse_spec(data, source=str(p), base_dir=p.resolve().parent)
