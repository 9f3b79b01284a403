"""A pytest plugin that logs every numba compilation of a test run: the dispatcher, its
signature, its self and inclusive CPU seconds and the test that triggered it.

Run the suite (or a slice) with an empty cache and this plugin loaded:

    rm -rf /tmp/cc && NUMBA_CACHE_DIR=/tmp/cc PYTHONPATH=$PWD:$PWD/benchmarks \\
        python3 -m pytest -q -p suite_compile_log tests/test_planar.py

It writes ``benchmarks/results/suite_compile_log.json`` (``SUITE_COMPILE_LOG`` names
another file) and prints the twenty costliest dispatchers and every dispatcher
compiled for more than one signature. Each pytest-xdist worker writes its own file
(``<name>.<worker>.json``). Opt-in only: the shipped conftest loads no listener.
"""
from __future__ import annotations

import collections
import json
import os
import time
from pathlib import Path

from compile_times import CompileTimes
from numba.core import event

HERE = Path(__file__).resolve().parent


class _Log(CompileTimes):
    """:class:`compile_times.CompileTimes`' timing, each compilation kept with its test."""

    def __init__(self) -> None:
        super().__init__()
        self.rows: list[dict] = []
        self.test = "<collection>"

    def record(self, name: str, signature: str, self_cpu_s: float, incl_cpu_s: float) -> None:
        self.rows.append({
            "dispatcher": name, "signature": signature, "self_cpu_s": self_cpu_s, "incl_cpu_s": incl_cpu_s,
            "nested": bool(self.stack), "test": self.test,
        })  # fmt: skip


_LOG = _Log()


def pytest_configure(config) -> None:
    event.register("numba:compile", _LOG)
    _LOG.cpu0 = time.process_time()
    _LOG.wall0 = time.perf_counter()


def pytest_runtest_setup(item) -> None:
    _LOG.test = item.nodeid


def pytest_unconfigure(config) -> None:
    rows = _LOG.rows
    per = collections.defaultdict(lambda: [0.0, set()])
    for r in rows:
        per[r["dispatcher"]][0] += r["self_cpu_s"]
        per[r["dispatcher"]][1].add(r["signature"])
    total = sum(r["self_cpu_s"] for r in rows)
    cpu = time.process_time() - _LOG.cpu0
    worker = os.environ.get("PYTEST_XDIST_WORKER")
    default = HERE / "results" / "suite_compile_log.json"
    out = Path(os.environ.get("SUITE_COMPILE_LOG", default))
    if worker:
        out = out.with_suffix(f".{worker}.json")
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps({
        "load_average": os.getloadavg(), "cpu_s": cpu, "wall_s": time.perf_counter() - _LOG.wall0,
        "compile_cpu_s": total, "compilations": rows,
    }, indent=1))  # fmt: skip
    lines = [f"numba compile: {total:.1f} CPU s of {cpu:.1f} CPU s, {len(rows)} compilations -> {out}"]
    for name, (s, sigs) in sorted(per.items(), key=lambda kv: -kv[1][0])[:20]:
        lines.append(f"{s:7.2f} {len(sigs):3d}  {name}")
    lines += [f"  {len(sigs)} signatures: {name}" for name, (s, sigs) in per.items() if len(sigs) > 1]
    print("\n" + "\n".join(lines))
