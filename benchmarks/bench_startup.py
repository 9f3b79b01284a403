"""Start-up cost: ``import reissner_audio``, the cold first ``render steel-bar`` (a fresh,
empty ``NUMBA_CACHE_DIR``: every kernel compiled) and the warm one (the same cache),
each in a fresh subprocess, for this tree and optionally a reference tree (``--before``,
e.g. an export of the commit before a change), in one run. Also ``info`` and a Synth
prepare at ``beam.elements = 2000`` (the sparse linear model), with their peak RSS.

Python's bytecode is treated like numba's cache: each tree's subprocesses write theirs
into a fresh ``PYTHONPYCACHEPREFIX`` of the run (``PYTHONDONTWRITEBYTECODE`` is dropped),
so the cold render also compiles the package's modules from source and the warm one
reads them as an installed package does (with ``PYTHONDONTWRITEBYTECODE=1`` every
process recompiles them: 0.25 CPU s of a warm render). Each figure is wall time; the
CPU time (user + system) of the same subprocess is recorded beside it (``*_cpu_s``),
which a shared machine inflates less.

    python3 benchmarks/bench_startup.py --before /tmp/base_tree

Prints a table and writes ``benchmarks/results/startup.json``.
"""
from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
TREE = HERE.parent
IMPORT = "import time; t = time.perf_counter(); import reissner_audio; print(time.perf_counter() - t)"
BIG = ("import resource, sys, time; t = time.perf_counter(); import reissner_audio as ra; "
       "from reissner_audio.cli.main import scene_info; "
       "s = ra.load_preset('steel-bar', {'beam.elements': 2000, 'render.duration_s': 0.01}); scene_info(s); "
       "t1 = time.perf_counter() - t; sy = ra.Synth(s); sy.prepare(48000, 256, warm_3d=False); "
       "print(t1, time.perf_counter() - t, resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024)")


def run(tree: Path, args: list[str], cache: str, timeout: float = 900.0) -> tuple[float, str, float]:
    """Wall time, stdout and CPU time (user + system, s) of one subprocess in ``tree``,
    with numba's cache in ``cache`` and Python's bytecode in ``cache + "-pyc"``."""
    env = dict(os.environ, PYTHONPATH=str(tree), NUMBA_CACHE_DIR=cache, PYTHONPYCACHEPREFIX=cache + "-pyc")
    env.pop("PYTHONDONTWRITEBYTECODE", None)
    c0 = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    p = subprocess.run([sys.executable, *args], env=env, cwd=tree, capture_output=True, text=True, timeout=timeout)
    wall = time.perf_counter() - t0
    c1 = resource.getrusage(resource.RUSAGE_CHILDREN)
    if p.returncode != 0:
        raise RuntimeError(f"{args} in {tree}: exit {p.returncode}: {p.stderr[-2000:]}")
    return wall, p.stdout, (c1.ru_utime - c0.ru_utime) + (c1.ru_stime - c0.ru_stime)


def measure_all(trees: list[tuple[str, Path]], repeats: int, big: bool) -> dict:
    """Cold renders first (each tree its own fresh cache), then the warm renders and the
    imports interleaved tree by tree, ``repeats`` rounds (best of): a busy machine's
    drift hits every tree alike."""
    res = {name: {} for name, _ in trees}
    with tempfile.TemporaryDirectory(prefix="bench-startup-") as tmp:
        wav = str(Path(tmp) / "x.wav")
        render = ["-m", "reissner_audio", "render", "steel-bar", "-o", wav]
        cache = {name: str(Path(tmp) / f"numba-cache-{name}") for name, _ in trees}
        for name, tree in trees:
            wall, _, cpu = run(tree, render, cache[name])
            res[name].update(cold_render_s=wall, cold_render_cpu_s=cpu)
        for _ in range(repeats):
            for name, tree in trees:
                r = res[name]
                wall, _, cpu = run(tree, render, cache[name])
                r["warm_render_s"] = min(r.get("warm_render_s", float("inf")), wall)
                r["warm_render_cpu_s"] = min(r.get("warm_render_cpu_s", float("inf")), cpu)
                t = float(run(tree, ["-c", IMPORT], cache[name])[1])
                r["import_s"] = min(r.get("import_s", float("inf")), t)
        if big:  # this tree only (the reference's dense model needs 9 GB at N = 2000)
            name, tree = trees[-1]
            try:
                t_info, t_prep, rss = map(float, run(tree, ["-c", BIG], cache[name], timeout=300)[1].split())
                res[name].update(n2000_info_s=t_info, n2000_prepare_s=t_prep, n2000_peak_rss_mb=rss)
            except (RuntimeError, subprocess.TimeoutExpired) as exc:
                res[name]["n2000"] = f"failed: {str(exc)[:200]}"
    return res


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--before", type=Path, help="a reference source tree (measured first)")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--no-big", action="store_true", help="skip the N = 2000 figures")
    a = ap.parse_args()
    trees = ([("before", a.before)] if a.before else []) + [("after", TREE)]
    res = measure_all(trees, a.repeats, not a.no_big)
    keys = sorted({k for r in res.values() for k in r})
    print(f"{'':22s}" + "".join(f"{n:>14s}" for n in res))
    for k in keys:
        print(f"{k:22s}" + "".join(f"{res[n].get(k, float('nan')):>14.3f}" if isinstance(res[n].get(k), float)
                                   else f"{str(res[n].get(k, '-'))[:14]:>14s}" for n in res))
    if "before" in res:
        for k in ("import_s", "cold_render_s", "cold_render_cpu_s", "warm_render_s", "warm_render_cpu_s"):
            print(f"ratio before/after {k}: {res['before'][k] / res['after'][k]:.2f}")
    write_record("startup.json", res)


def write_record(name: str, res: dict) -> None:
    """``benchmarks/results/<name>``: the command, the load average and ``res``."""
    (HERE / "results").mkdir(exist_ok=True)
    record = {"command": " ".join(sys.argv), "load_average": os.getloadavg(), "results": res}
    (HERE / "results" / name).write_text(json.dumps(record, indent=2))
    print(f"load average {os.getloadavg()}; wrote benchmarks/results/{name}")


if __name__ == "__main__":
    main()
