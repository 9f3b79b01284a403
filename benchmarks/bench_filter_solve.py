"""Time of the ``lgvi-filtered`` stress filter alone (``_filtered_kernels.filter_solve``:
gather, substitutions, separators, scatter; docs/theory.md §15.2), this tree against the
package of git revision ``REV``, in one run: each tree in its own subprocess, the two
alternately ``--rounds`` times (the machine is shared: compare within a round), each
figure the best of many short compiled loops on the same stresses.

Beams: the steel bar at N = 24 and 48 (the preset's section) and ``whirling-rod``'s
(N = 88). Also the solve's occupied lanes and positions (``lanes``, ``positions``).

Run from the repository root:
    PYTHONPATH=. python3 benchmarks/bench_filter_solve.py --compare REV [--rounds 3] [--out PATH]
"""
import os

os.environ["NUMBA_NUM_THREADS"] = "1"  # before numba is imported (via reissner_audio)

import argparse
import dataclasses
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from _common import RESULTS, write_result

DT = 1.0 / 48000.0


def beams() -> dict:
    import reissner_audio as ra

    bar = ra.load_preset("steel-bar").beam
    return {"steel-bar-24": dataclasses.replace(bar, elements=24), "steel-bar-48": dataclasses.replace(bar, elements=48),
            "whirling-rod": ra.load_preset("whirling-rod").beam}  # fmt: skip


def solve_times() -> dict:
    """µs of one ``filter_solve`` per beam (this process's package), best of 100 runs of 200."""
    import numba
    import numpy as np

    from reissner_audio.schemes import _filtered_kernels as fk
    from reissner_audio.schemes.filtered import FilteredLieGroupScheme

    @numba.njit
    def loop(work, ch, ce, f_run, f_rows, f_lb, f_sep, f_x, reps):
        for _ in range(reps):
            fk.filter_solve(work, 0, 0, ch, ce, 0.0, 6, f_run, f_rows, f_lb, f_sep, f_x)

    out = {}
    for name, beam in beams().items():
        s = FilteredLieGroupScheme(beam, DT)
        work = np.zeros((12, beam.nodes))
        work[:6, :-1] = np.random.default_rng(1).normal(size=(6, beam.elements)) * 1e-4
        ch, ce = beam.stiffness / beam.spacing_m, np.zeros(6)
        loop(work, ch, ce, *s._filter, 1)
        best = float("inf")
        for _ in range(100):
            t0 = time.perf_counter()
            loop(work, ch, ce, *s._filter, 200)
            best = min(best, (time.perf_counter() - t0) / 200)
        f_sep, f_rows = s._filter[3], s._filter[1]
        out[name] = {"us": best * 1e6, "lanes": int(f_sep.shape[3]), "positions": 2 * len(f_rows)}
    return out


def times_at(tree: str) -> dict:
    """:func:`solve_times` with the package of ``tree`` (a subprocess of this script)."""
    here = Path(__file__).resolve().parent
    env = {**os.environ, "PYTHONPATH": f"{tree}{os.pathsep}{here}"}
    out = subprocess.run([sys.executable, __file__, "--solve-only"], env=env, cwd=tree, capture_output=True, text=True, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--compare", metavar="REV", help="also time the solve at this git revision")
    ap.add_argument("--rounds", type=int, default=3, help="alternate rounds of the two trees (default 3)")
    ap.add_argument("--solve-only", action="store_true", help=argparse.SUPPRESS)
    ap.add_argument("--out", default=str(RESULTS / "filter_solve.json"))
    args = ap.parse_args(argv)
    if args.solve_only:
        print(json.dumps(solve_times()))
        return
    from bench_realtime import export_revision

    here = str(Path(__file__).resolve().parent.parent)
    rounds = []
    with tempfile.TemporaryDirectory() as tmp:
        before = export_revision(args.compare, tmp) if args.compare else None
        for r in range(args.rounds):
            row = {"before": times_at(before)} if before else {}
            row["after"] = times_at(here)
            rounds.append(row)
            for name, t in row["after"].items():
                was = f"{row['before'][name]['us']:.3f} µs -> " if before else ""
                print(f"round {r} {name:13s} filter_solve {was}{t['us']:.3f} µs ({t['lanes']} lanes, {t['positions']} positions)", flush=True)
    write_result({"compare": args.compare, "rounds": rounds}, args.out, "bench_filter_solve.py", argv)


if __name__ == "__main__":
    main()
