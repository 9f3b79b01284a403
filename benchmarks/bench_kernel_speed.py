"""Step speed of every scheme's kernel and of a whole planar render, for this tree and a
reference tree (``--before``), interleaved in one run: the check that a compile-time
change (decorators, signatures, inlining) costs no run time.

Cases (single thread, compile untimed, best of ``--repeats`` rounds, each round a fresh
subprocess per tree so both trees see the machine alike):

* ``render steel-bar``: ``Synth.process`` over the shipped 2 s steel bar (lgvi-planar
  at its K, pickups, decimator, high-pass): audio seconds per wall second;
* ``lgvi-planar``, ``lgvi``, ``intrinsic``, ``lgvi-filtered``, ``modal``: ``advance`` of
  the docs/theory.md §4 reference bar (N = 32) after a kick (in-plane for the planar
  scheme), in node-steps per second, at each scheme's default step.

    PYTHONPATH=. python3 benchmarks/bench_kernel_speed.py --before /tmp/base_tree

Prints a table with the after/before ratios and writes ``benchmarks/results/kernel_speed.json``.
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

from _common import calibrate, time_calls, write_result

HERE = Path(__file__).resolve().parent
TREE = HERE.parent
SCHEMES = ("lgvi-planar", "lgvi", "intrinsic", "lgvi-filtered", "modal")
TARGET_S = 0.25  # one timed advance


def worker(repeats: int) -> dict:
    """Best-of timings in this process (the tree on sys.path)."""
    import numpy as np

    import reissner_audio as ra

    out = {}
    synth = ra.Synth.from_preset("steel-bar")
    synth.prepare(None, 256, warm_3d=False)
    frames = int(synth.scene.render.duration_s * synth.sample_rate_hz)
    best = float("inf")
    for _ in range(repeats):
        synth.reset()
        t0 = time.perf_counter()
        for _ in range(frames // 256):
            synth.process(256)
        best = min(best, time.perf_counter() - t0)
    out["render steel-bar (x real time)"] = (frames // 256) * 256 / synth.sample_rate_hz / best
    beam = ra.Beam(length_m=0.5, section=ra.Section.circle(radius_m=0.005), material=ra.Material.steel(), elements=32)
    for name in SCHEMES:
        cls = ra.get_scheme(name)
        s = cls(beam, cls.default_step_s(beam))
        v = np.zeros((beam.nodes, 6))
        v[1, 4] = 0.1  # in-plane (along e2)
        if name != "lgvi-planar":
            v[2, 3] = 0.05  # and out of the plane (along e1 is axial; e3 transverse below)
            v[3, 5] = 0.07
        s.set_velocity(v)
        s.advance(10)  # compile
        k = calibrate(s.advance, TARGET_S, k=10)
        best = time_calls(s.advance, k, repeats)[1]
        out[f"{name} (M node-steps/s)"] = k * beam.nodes / best / 1e6
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--before", type=Path, help="a reference source tree")
    ap.add_argument("--repeats", type=int, default=3, help="rounds (each a fresh subprocess per tree)")
    ap.add_argument("--cache-dir", type=Path, help="keep the numba caches here (default: a temporary folder)")
    ap.add_argument("--worker", action="store_true", help=argparse.SUPPRESS)
    a = ap.parse_args()
    if a.worker:
        print(json.dumps(worker(3)))
        return
    trees = ([("before", a.before)] if a.before else []) + [("after", TREE)]
    res = {name: {} for name, _ in trees}
    with tempfile.TemporaryDirectory(prefix="bench-kspeed-") as tmp:
        tmp = a.cache_dir or tmp
        for _ in range(a.repeats):
            for name, tree in trees:
                env = dict(os.environ, PYTHONPATH=str(tree), NUMBA_CACHE_DIR=str(Path(tmp) / name),
                           NUMBA_NUM_THREADS="1", OMP_NUM_THREADS="1")  # fmt: skip
                p = subprocess.run([sys.executable, __file__, "--worker"], env=env, cwd=tree,
                                   capture_output=True, text=True, check=True)  # fmt: skip
                for k, v in json.loads(p.stdout.splitlines()[-1]).items():
                    res[name][k] = max(res[name].get(k, 0.0), v)
    keys = list(res["after"])
    print(f"{'best of ' + str(a.repeats):34s}" + "".join(f"{n:>10s}" for n in res) + ("     after/before" if a.before else ""))
    for k in keys:
        row = "".join(f"{res[n][k]:>10.3f}" for n in res)
        ratio = f"{res['after'][k] / res['before'][k]:>14.3f}" if a.before else ""
        print(f"{k:34s}{row}{ratio}")
    write_result({"load_average": os.getloadavg(), "results": res}, HERE / "results" / "kernel_speed.json",
                 "bench_kernel_speed.py", None)
    print(f"load average {os.getloadavg()}")


if __name__ == "__main__":
    main()
