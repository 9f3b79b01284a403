"""Step speed of the 3D schemes ``lgvi`` and ``lgvi-filtered``, this tree against another
(``--before``), in processor time: a 48-element steel bar kicked out of its plane, best of
7 ``advance(20000)`` per process, in ``--rounds`` fresh processes per tree, the trees
alternated (and their order swapped every round) so both see the machine alike. The
check that a compile-time change to ``_lgvi_kernels`` (splitting, inlining, pruning)
costs no run time; CPU time is steadier than wall time on the shared machine.

    PYTHONPATH=. python3 benchmarks/bench_step_ab.py --before /tmp/base_tree [--rounds 6] [--cache-dir DIR]

(``/tmp/base_tree``: ``git archive <commit> | tar -x -C /tmp/base_tree``.) Prints every
round and the best of each tree with the after/before ratio; writes
``benchmarks/results/step_ab.json``.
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
SCHEMES = ("lgvi", "lgvi-filtered")
STEPS = 20_000


def worker() -> dict:
    import numpy as np

    import reissner_audio as ra

    beam = ra.Beam(length_m=0.5, section=ra.Section.circle(radius_m=0.005), material=ra.Material.steel(), elements=48)
    out = {}
    for name in SCHEMES:
        cls = ra.get_scheme(name)
        s = cls(beam, cls.default_step_s(beam))
        v = np.zeros((beam.nodes, 6))
        v[1, 4], v[2, 3], v[3, 5] = 0.1, 0.05, 0.07  # in and out of the plane
        s.set_velocity(v)
        s.advance(10)  # compile (or load)
        best = float("inf")
        for _ in range(7):
            t = time.process_time()
            s.advance(STEPS)
            best = min(best, time.process_time() - t)
        out[name] = STEPS * beam.nodes / best / 1e6
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--before", type=Path, help="a reference source tree (required)")
    ap.add_argument("--rounds", type=int, default=6)
    ap.add_argument("--cache-dir", type=Path, help="keep the numba caches here (default: a temporary folder)")
    ap.add_argument("--worker", action="store_true", help=argparse.SUPPRESS)
    a = ap.parse_args()
    if a.worker:
        print(json.dumps(worker()))
        return
    if a.before is None:
        ap.error("--before is required")
    trees = [("before", a.before.resolve()), ("after", HERE.parent)]
    res: dict = {name: {k: [] for k in SCHEMES} for name, _ in trees}
    with tempfile.TemporaryDirectory(prefix="bench-step-ab-") as tmp:
        cache = a.cache_dir or Path(tmp)
        for rnd in range(a.rounds):
            for name, tree in trees if rnd % 2 == 0 else trees[::-1]:
                env = dict(os.environ, PYTHONPATH=str(tree), NUMBA_CACHE_DIR=str(Path(cache) / name), NUMBA_NUM_THREADS="1")
                p = subprocess.run([sys.executable, __file__, "--worker"], env=env, cwd=tree, capture_output=True, text=True, check=True)
                row = json.loads(p.stdout.splitlines()[-1])
                print(f"round {rnd} {name:6s} " + "  ".join(f"{k} {v:.3f}" for k, v in row.items()) + " M node-steps/s CPU", flush=True)
                for k, v in row.items():
                    res[name][k].append(v)
    for k in SCHEMES:
        b, f = max(res["before"][k]), max(res["after"][k])
        print(f"{k:14s} best before {b:.3f}, after {f:.3f} M node-steps/s CPU: after/before {f / b:.3f}")
    (HERE / "results").mkdir(exist_ok=True)
    record = {"before": str(a.before), "rounds": a.rounds, "load_average": os.getloadavg(), "M_node_steps_per_cpu_s": res}
    (HERE / "results" / "step_ab.json").write_text(json.dumps(record, indent=2))
    print(f"load average {os.getloadavg()}")


if __name__ == "__main__":
    main()
