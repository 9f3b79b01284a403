"""The batch manifest: ``DIR/manifest.csv`` and ``DIR/manifest.json``, one row per job.

Columns: ``job`` (the job id), ``overrides`` (JSON object of dotted keys), ``output`` (file
name in DIR), ``status`` (``ok`` | ``failed`` | ``pending``), ``seconds`` (render wall time
on its worker), ``peak`` (peak of the physical signal before normalisation), ``scheme``
(the scheme that ran), ``error`` (one line, for a failed job). Both files are replaced
atomically (a temporary file in DIR, then :func:`os.replace`), so a reader never sees a
half-written manifest and an interrupted batch leaves every finished row in place.
``manifest.json`` is the one that is read back on resume.
"""
from __future__ import annotations

import csv
import io
import json
from pathlib import Path

from .jobs import Job
from ..audio._paths import atomic_write

__all__ = ["COLUMNS", "CSV_NAME", "JSON_NAME", "MANIFEST_SCHEMA", "new_row", "read_manifest", "write_manifest",
           "finished"]  # fmt: skip

COLUMNS = ("job", "overrides", "output", "status", "seconds", "peak", "scheme", "error")
CSV_NAME, JSON_NAME = "manifest.csv", "manifest.json"
MANIFEST_SCHEMA = 1


def new_row(job: Job) -> dict:
    """A pending row for a job."""
    return {"job": job.id, "overrides": job.overrides_dict(), "output": job.output, "status": "pending",
            "seconds": None, "peak": None, "scheme": "", "error": ""}  # fmt: skip


def read_manifest(out_dir: Path) -> dict[str, dict]:
    """The rows of an earlier run, by job id; empty when there is none or it cannot be read
    (then every job is rendered again: the manifest only ever saves work)."""
    try:
        data = json.loads((out_dir / JSON_NAME).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return {}
    if not isinstance(data, dict) or data.get("schema") != MANIFEST_SCHEMA or not isinstance(data.get("jobs"), list):
        return {}
    return {r["job"]: r for r in data["jobs"] if isinstance(r, dict) and isinstance(r.get("job"), str)}


def finished(row: dict | None, out_dir: Path, job: Job) -> bool:
    """True when an earlier run rendered this job and its file is still there."""
    return (row is not None and row.get("status") == "ok" and row.get("output") == job.output
            and (out_dir / job.output).is_file())  # fmt: skip


def _atomic_write(path: Path, text: str) -> None:
    atomic_write(path, lambda tmp: tmp.write_text(text, encoding="utf-8", newline=""), suffix=".part", field="out_dir")


def write_manifest(out_dir: Path, rows: list[dict], meta: dict) -> None:
    """Replace both manifest files (atomically, each) with these rows."""
    _atomic_write(out_dir / JSON_NAME, json.dumps({"schema": MANIFEST_SCHEMA, **meta, "jobs": rows}, indent=1) + "\n")
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(COLUMNS)
    for r in rows:
        cells = dict(r, overrides=json.dumps(r["overrides"], sort_keys=True))
        w.writerow(["" if cells[c] is None else (repr(cells[c]) if isinstance(cells[c], float) else cells[c]) for c in COLUMNS])
    _atomic_write(out_dir / CSV_NAME, buf.getvalue())
