"""The CI suite's compile warm-up (``tests/_warmup.py``) from an empty numba cache, as
``tests/conftest.py`` runs it: every group in a process of its own, all at once, one
shared cache directory. Prints each group's CPU seconds (and each workload's, in order) and its
dearest compilations (self CPU s, ``compile_times.CompileTimes``), and the dispatchers that more
than one group compiled (work done twice, and a race on their cache index); writes
``benchmarks/results/warmup_times.json``.

Run from the repository root (``--tree``: the checkout whose package and
``tests/_warmup.py`` run, e.g. an export of another revision):

    PYTHONPATH=. python3 benchmarks/warmup_times.py [--tree PATH] [--top 12]
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent

#: The child: the listener of compile_times.py around one group of the tree's _warmup.py.
CHILD = """
import json, sys, time
from numba.core import event
sys.path.insert(0, {bench!r})
sys.path.insert(0, {tests!r})
from compile_times import CompileTimes
times = CompileTimes()
event.register("numba:compile", times)
import _warmup
works = {{}}
for work in _warmup.GROUPS[{group}]:  # each workload timed: _warmup.run's loop, one at a time
    name, comp0, c1 = work.__name__, sum(times.self_s.values()), time.process_time()
    _warmup.GROUPS = ((work,),)
    rc = _warmup.run(0)
    works[name] = {{"rc": rc, "cpu_s": time.process_time() - c1, "compile_cpu_s": sum(times.self_s.values()) - comp0}}
print(json.dumps({{"rc": max(w["rc"] for w in works.values()), "cpu_s": time.process_time(), "workloads": works,
                  "self_cpu_s": dict(times.self_s), "signatures": {{k: len(v) for k, v in times.sigs.items()}}}}))
"""


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--tree", default=str(HERE.parent), help="checkout to warm up (default: this one)")
    ap.add_argument("--top", type=int, default=12, help="compilations listed per group")
    args = ap.parse_args()
    tree = Path(args.tree).resolve()
    sys.path.insert(0, str(tree / "tests"))
    import _warmup  # noqa: E402  (the tree's groups)

    n_groups = len(_warmup.GROUPS)
    with tempfile.TemporaryDirectory() as cache:
        env = {**os.environ, "PYTHONPATH": str(tree), "NUMBA_CACHE_DIR": cache}
        for var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):  # as conftest.py
            env.setdefault(var, "1")
        w0 = time.perf_counter()
        procs = [
            subprocess.Popen([sys.executable, "-c", CHILD.format(bench=str(HERE), tests=str(tree / "tests"), group=g)],
                             env=env, cwd=tree, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
            for g in range(n_groups)
        ]  # fmt: skip
        outs = [p.communicate() for p in procs]
        wall = time.perf_counter() - w0
    groups = []
    for g, (out, err) in enumerate(outs):
        if procs[g].returncode != 0 or not out.strip():
            print(f"group {g} failed (exit {procs[g].returncode}):\n{err[-2000:]}")
            return 1
        groups.append(json.loads(out.strip().splitlines()[-1]))
    for g, rec in enumerate(groups):
        comp = rec["self_cpu_s"]
        print(f"group {g}: {rec['cpu_s']:.1f} CPU s (of the process), compile {sum(comp.values()):.1f} CPU s, exit {rec['rc']}")
        for name, w in rec["workloads"].items():
            print(f"  {w['cpu_s']:7.2f} CPU s, compile {w['compile_cpu_s']:6.2f}  {name}")
        for name in sorted(comp, key=lambda n: -comp[n])[: args.top]:
            print(f"  {comp[name]:7.2f}  {rec['signatures'][name]:2d} sig  {name}")
    shared = sorted(set.intersection(*(set(r["self_cpu_s"]) for r in groups)) if n_groups > 1 else set())
    shared_s = [sum(r["self_cpu_s"][n] for r in groups) for n in shared]
    print(f"compiled in more than one group: {len(shared)} dispatchers, {sum(shared_s):.1f} CPU s in all"
          + "".join(f"\n  {s:7.2f}  {n}" for s, n in sorted(zip(shared_s, shared), reverse=True)[:8]))  # fmt: skip
    print(f"warm-up: {wall:.1f} s wall, {n_groups} processes; load average {os.getloadavg()}")
    (HERE / "results").mkdir(exist_ok=True)
    record = {"tree": str(tree), "wall_s": wall, "load_average": os.getloadavg(), "groups": groups, "shared": shared}
    (HERE / "results" / "warmup_times.json").write_text(json.dumps(record, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
