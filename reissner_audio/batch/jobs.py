"""A spec's jobs: one deterministic, ordered list, each with a stable id and a safe file name.

Order: the ``[grid]`` product first (spec order of the axes, the last varying fastest;
then ``notes`` and ``velocities``, velocity fastest), then the ``[[job]]`` tables in
order. A job's overrides are ``[set]`` merged with its grid point or its ``[[job]]``
table (a job table's key wins over ``[set]``), applied in sorted key order, so a table
key (``beam.section``) comes before its leaves (``beam.section.radius_m``).

A job's id is a hash of what it renders — the preset file's bytes, the kind, the
overrides, the note and velocity, the format — so it does not change when the spec is
reordered or extended, and a changed preset file gives new ids (and new renders on
resume).

Examples
--------
>>> from reissner_audio.batch.spec import parse_spec
>>> spec = parse_spec({"schema": 1, "preset": "steel-bar", "name": "e{beam.elements}",
...                    "set": {"render.duration_s": 0.05}, "grid": {"beam.elements": [6, 8]}})
>>> [j.output for j in expand_jobs(spec)]
['e6.wav', 'e8.wav']
"""
from __future__ import annotations

import hashlib
import itertools
import json
import re
from dataclasses import dataclass
from pathlib import Path

from ..errors import ParameterError, PresetError, ReissnerError
from .spec import BatchSpec, _q

__all__ = ["Job", "expand_jobs", "safe_name", "MAX_NAME_CHARS"]

MAX_NAME_CHARS = 120
_PLACEHOLDER = re.compile(r"\{([^{}]*)\}")
_UNSAFE = re.compile(r"[^A-Za-z0-9._+=-]+")
_RESERVED = {"CON", "PRN", "AUX", "NUL", *(f"COM{i}" for i in range(1, 10)), *(f"LPT{i}" for i in range(1, 10))}


@dataclass(frozen=True)
class Job:
    """One render of a batch.

    Attributes
    ----------
    index : int
        Position in the spec's job order.
    id : str
        Stable id (16 hex digits), a hash of what the job renders.
    kind : {"render", "note"}
        ``"render"``: the preset with overrides, as ``reissner-audio render``;
        ``"note"``: one note of the Instrument (``note``, ``velocity``).
    overrides : tuple of (key, value)
        Dotted preset keys, in the order they are applied.
    sources : tuple of (key, str)
        Where each key came from in the spec: ``set."k"``, ``grid."k"[i]``, ``job[j]."k"``.
    output : str
        File name inside the output folder.
    """

    index: int
    id: str
    kind: str
    overrides: tuple[tuple[str, object], ...]
    sources: tuple[tuple[str, str], ...]
    output: str
    note: int | None = None
    velocity: int | None = None

    def overrides_dict(self) -> dict:
        return dict(self.overrides)

    def task(self, preset: str, out_dir: Path, fmt: str) -> dict:
        """What travels to a worker: small, picklable, everything the render needs."""
        return {"job": self.id, "kind": self.kind, "preset": preset, "overrides": list(self.overrides),
                "output": str(out_dir / self.output), "format": fmt, "note": self.note, "velocity": self.velocity}  # fmt: skip


def _text(value: object) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return repr(value)
    if isinstance(value, list):
        return "-".join(_text(v) for v in value)
    if isinstance(value, dict):
        return "-".join(f"{k}={_text(v)}" for k, v in value.items())
    return str(value)


def safe_name(text: str, fallback: str) -> str:
    """A file stem made of ``A-Z a-z 0-9 . _ + = -`` only, not hidden, not a device name, at
    most :data:`MAX_NAME_CHARS` characters; ``fallback`` when nothing is left."""
    s = _UNSAFE.sub("_", text).lstrip("._-").rstrip(".")[:MAX_NAME_CHARS].rstrip(".")
    if not s:
        return fallback
    return f"_{s}" if s.split(".")[0].upper() in _RESERVED else s


def _fingerprint(preset: str) -> tuple[str, dict, Path]:
    from ..presets.loader import _read, find_preset

    path = find_preset(preset)
    try:
        raw = path.read_bytes()
    except OSError as exc:
        raise ParameterError("preset", preset, f"a readable preset file ({exc})") from None
    try:
        data = _read(path)
    except PresetError as exc:
        raise ParameterError("preset", preset, f"a valid preset ({exc})") from None
    return hashlib.sha256(raw).hexdigest(), data, path


def _job_id(fingerprint: str, kind: str, overrides, note, velocity, fmt: str) -> str:
    blob = json.dumps([fingerprint, kind, overrides, note, velocity, fmt], sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(blob.encode()).hexdigest()[:16]


def _spec_field(exc: ReissnerError, sources: dict[str, str], overrides: dict) -> tuple[str, object] | None:
    """The spec field (and its value) behind an error that names a preset field."""
    field = getattr(exc, "field", None)
    if not isinstance(field, str):
        return None
    best = None
    for key in sources:
        hit = field == key or field.startswith((key + ".", key + "[")) or key.startswith((field + ".", field + "["))
        if hit and (best is None or len(key) > len(best)):
            best = key
    return None if best is None else (sources[best], overrides[best])


def _check_scene(job: Job, data: dict, path: Path, fmt: str) -> None:
    """Build the job's scene as ``render`` will; an error names the spec field behind it."""
    from ..presets.loader import scene_from_dict

    sources, overrides = dict(job.sources), job.overrides_dict()
    try:
        scene = scene_from_dict(data, overrides=job.overrides, base_dir=path.resolve().parent, source=str(path),
                        default_name=path.stem)  # fmt: skip
    except ReissnerError as exc:
        reason = exc.allowed if isinstance(exc, ParameterError) else re.sub(r"^--set [^:]*: ", "a known preset key: ", str(exc))
        hit = _spec_field(exc, sources, overrides)
        if hit is not None:
            raise ParameterError(hit[0], hit[1], f"{reason} (job {job.index}, {job.output})") from None
        # a check across fields: name what this job varies (the grid point or the [[job]] table)
        own = [k for k, src in job.sources if not src.startswith("set.")] or [k for k, _ in job.sources]
        field = ", ".join(sources[k] for k in own) or "preset"
        value = overrides[own[0]] if len(own) == 1 else tuple(overrides[k] for k in own)
        raise ParameterError(field, value, f"a value that makes a valid scene with the job's other values "
                             f"(job {job.index}, {job.output}: {exc})") from None  # fmt: skip
    if fmt == "flac" and scene.render.normalize == "none":
        raise ParameterError("format", fmt, f'"wav" for render.normalize = "none" (job {job.index}): physical units '
                             "need a float WAV, FLAC stores integers")  # fmt: skip


_MISSING = object()


def _lookup(data: dict, key: str) -> object:
    """The value at a dotted key in parsed preset data, or ``_MISSING``."""
    from ..presets.loader import _split_key

    try:
        parts = _split_key(key)
    except ParameterError:
        return _MISSING
    node: object = data
    for name, idx in parts:
        node = node.get(name, _MISSING) if isinstance(node, dict) else _MISSING
        if idx is not None:
            node = node[idx] if isinstance(node, list) and idx < len(node) else _MISSING
        if node is _MISSING:
            return _MISSING
    return node


def _names(spec: BatchSpec, jobs: list[dict], preset_stem: str, data: dict) -> list[str]:
    """The output file names of the jobs: the pattern filled in (a key a job does not
    override reads the preset's value), made safe and unique."""
    width = len(str(len(jobs) - 1))
    builtins = ("job", "id", "preset", "note", "velocity")
    out, seen = [], set()
    for j in jobs:
        values = {"job": f"{j['index']:0{width}d}", "id": j["id"], "preset": preset_stem,
                  "note": j["note"], "velocity": j["velocity"]}  # fmt: skip
        over = dict(j["overrides"])

        def fill(m: re.Match, j=j, values=values, over=over) -> str:
            key = m.group(1).strip()
            if key in builtins and values[key] is not None:
                return str(values[key])
            if key in over:
                return _text(over[key])
            if _lookup(data, key) is not _MISSING:
                return _text(_lookup(data, key))
            has = sorted(set(over) | {b for b in builtins if values[b] is not None})
            raise ParameterError("name", spec.name, f"a pattern of {{placeholders}} that every job has: job {j['index']} "
                                 f"has no {{{key}}} in its overrides or the preset (it has {', '.join('{' + h + '}' for h in has)})")  # fmt: skip

        stem = safe_name(_PLACEHOLDER.sub(fill, spec.name), f"job{values['job']}")
        if stem.lower() in seen:  # unique, also on case-insensitive file systems
            stem = f"{stem[: MAX_NAME_CHARS - 17]}_{j['id']}"
        n = 1
        while stem.lower() in seen:
            stem, n = f"{stem}_{n}", n + 1
        seen.add(stem.lower())
        out.append(f"{stem}.{spec.format}")
    return out


def expand_jobs(spec: BatchSpec, check: bool = True) -> list[Job]:
    """The spec's jobs, in order, each checked as a scene (``check=True``) before any work.

    Raises
    ------
    ParameterError
        A value that makes a bad scene, named as in the spec (``grid."beam.elements"[2]``),
        a job that repeats another, a ``name`` placeholder that a job lacks.
    """
    fingerprint, data, path = _fingerprint(spec.preset)
    base = {k: v for k, v in spec.set}
    base_src = {k: f"set.{_q(k)}" for k, _ in spec.set}
    raw: list[dict] = []

    def add(kind, over: dict, src: dict, note=None, velocity=None, where: str = "grid") -> None:
        over.update(spec.extra_set)
        src.update({k: f"--set {k}" for k, _ in spec.extra_set})
        keys = sorted(over)
        overrides = [(k, over[k]) for k in keys]
        raw.append({"index": len(raw), "kind": kind, "where": where, "overrides": overrides, "sources": [(k, src[k]) for k in keys],
                    "note": note, "velocity": velocity,
                    "id": _job_id(fingerprint, kind, overrides, note, velocity, spec.format)})  # fmt: skip

    if spec.grid or spec.notes:
        axes = [range(len(values)) for _, values in spec.grid]
        tail = [spec.notes, spec.velocities] if spec.notes else []
        for point in itertools.product(*axes, *tail):
            over, src = dict(base), dict(base_src)
            for (key, values), i in zip(spec.grid, point):
                over[key], src[key] = values[i], f"grid.{_q(key)}[{i}]"
            note, velocity = (point[len(axes)], point[len(axes) + 1]) if spec.notes else (None, None)
            add("note" if spec.notes else "render", over, src, note, velocity)
    for j, table in enumerate(spec.jobs):
        over, src = dict(base), dict(base_src)
        for key, value in table:
            over[key], src[key] = value, f"job[{j}].{_q(key)}"
        add("render", over, src, where=f"job[{j}]")

    first: dict[str, int] = {}
    for r in raw:
        if r["id"] in first:
            raise ParameterError(r["where"], dict(r["overrides"]), f"a job that differs from job {first[r['id']]} (same overrides)")
        first[r["id"]] = r["index"]
    names = _names(spec, raw, path.stem, data)
    jobs = [Job(index=r["index"], id=r["id"], kind=r["kind"], overrides=tuple(r["overrides"]), sources=tuple(r["sources"]),
                output=name, note=r["note"], velocity=r["velocity"]) for r, name in zip(raw, names)]  # fmt: skip
    if check:
        for job in jobs:
            _check_scene(job, data, path, spec.format)
    return jobs
