"""16 renders one after another in one process against ``batch`` on a 2-worker LocalCluster.

The jobs: the steel bar struck at 4 positions × 4 strengths (``--duration`` s of audio
each, lgvi-planar at K = 9). Serial: a fresh Python process imports the library and
renders the 16 jobs in a loop with ``render_to_wav`` (what ``batch`` runs in each task).
Batch: :func:`reissner_audio.batch.render_batch` with ``workers=2`` (its own
LocalCluster: spec check, cluster start, tasks, shut-down). The batch files are checked
to be bit-identical to the serial ones.

Reported: the speed-up end to end (both with their imports and start-ups), over the
serial loop alone, and in steady state (the serial loop against the span of the tasks);
the cluster's start-up and each worker's time to its first task (process start, imports);
the numba cache effect: a process's first render (loading the compiled kernels from the
cache, first calls) against its later ones, in the serial process and on each worker; and
the CPU time of the renders (thread time) and the share of a core each process got, so
that a machine shared with other work (load average > cores) shows as such.

Run from the repository root:  PYTHONPATH=. python3 benchmarks/bench_batch.py [--duration 15] [--quick] [--out PATH]
``--quick`` (0.5 s renders) is a smoke test; results go to ``benchmarks/results/batch.json``.
"""
import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import soundfile as sf
from _common import RESULTS, write_result

from reissner_audio.batch import expand_jobs, parse_spec, render_batch

SERIAL = """
import json, sys, time
t0 = time.perf_counter()
from reissner_audio.engine.renderer import render_to_wav
import_s = time.perf_counter() - t0
jobs, out = json.loads(sys.argv[1]), sys.argv[2]
secs, cpu, t1 = [], [], time.perf_counter()
for name, overrides in jobs:
    t, c = time.perf_counter(), time.thread_time()
    render_to_wav("steel-bar", f"{out}/{name}", [tuple(kv) for kv in overrides])
    secs.append(time.perf_counter() - t)
    cpu.append(time.thread_time() - c)
print(json.dumps({"import_s": import_s, "loop_s": time.perf_counter() - t1, "render_s": secs, "cpu_s": cpu}))
"""


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--duration", type=float, default=15.0, help="audio seconds per render")
    p.add_argument("--workers", type=int, default=2)
    p.add_argument("--quick", action="store_true", help="0.5 s renders: a smoke test")
    p.add_argument("--out", default=str(RESULTS / "batch.json"))
    args = p.parse_args(argv)
    duration = 0.5 if args.quick else args.duration
    spec = parse_spec({"schema": 1, "preset": "steel-bar", "name": "bar_{excitation[0].position_m}_{excitation[0].impulse_ns}",
                       "set": {"render.duration_s": duration},
                       "grid": {"excitation[0].position_m": [0.02, 0.07, 0.13, 0.25],
                                "excitation[0].impulse_ns": [1e-3, 2e-3, 4e-3, 8e-3]}})  # fmt: skip
    jobs = expand_jobs(spec)
    tmp = Path(tempfile.mkdtemp(prefix="bench-batch-"))
    (tmp / "serial").mkdir()
    load = [os.getloadavg()]

    t0 = time.perf_counter()
    done = subprocess.run([sys.executable, "-c", SERIAL, json.dumps([[j.output, j.overrides] for j in jobs]), str(tmp / "serial")],
                          check=True, capture_output=True, text=True, env={**os.environ, "PYTHONPATH": os.getcwd()})  # fmt: skip
    serial_process_s = time.perf_counter() - t0
    serial = json.loads(done.stdout.strip().splitlines()[-1])
    load.append(os.getloadavg())

    t_call = time.time()
    report = render_batch(spec, tmp / "batch", workers=args.workers, progress=False)
    load.append(os.getloadavg())
    assert report.exit_code == 0 and report.rendered == len(jobs), report.failed
    identical = all(np.array_equal(sf.read(tmp / "serial" / j.output)[0], sf.read(tmp / "batch" / j.output)[0]) for j in jobs)

    res = report.results
    span = max(r["finished"] for r in res) - min(r["started"] for r in res)
    workers = {}
    for pid in sorted({r["worker"] for r in res}):
        mine = sorted((r for r in res if r["worker"] == pid), key=lambda r: r["started"])
        later = [r["seconds"] for r in mine[1:]]
        workers[str(pid)] = {
            "tasks": len(mine), "cpu_share": sum(r["cpu_s"] for r in mine) / sum(r["seconds"] for r in mine), "module_loaded_after_s": mine[0]["loaded"] - t_call,
            "first_task_started_after_s": mine[0]["started"] - t_call, "first_task_s": mine[0]["seconds"],
            "later_task_median_s": statistics.median(later) if later else None,
            "first_task_cpu_s": mine[0]["cpu_s"],
            "later_task_cpu_median_s": statistics.median(r["cpu_s"] for r in mine[1:]) if later else None,
        }  # fmt: skip
    s_later = statistics.median(serial["render_s"][1:])
    result = {
        "jobs": len(jobs), "duration_s": duration, "workers": report.workers, "identical": identical,
        "serial": {"process_s": serial_process_s, "import_s": serial["import_s"], "loop_s": serial["loop_s"],
                   "first_render_s": serial["render_s"][0], "later_render_median_s": s_later,
                   "cpu_s": sum(serial["cpu_s"]), "cpu_share": sum(serial["cpu_s"]) / sum(serial["render_s"]),
                   "first_render_cpu_s": serial["cpu_s"][0], "later_render_cpu_median_s": statistics.median(serial["cpu_s"][1:])},
        "batch": {"wall_s": report.wall_s, "cluster_startup_s": report.startup_s, "task_span_s": span,
                  "task_seconds_sum": sum(r["seconds"] for r in res), "task_cpu_s": sum(r["cpu_s"] for r in res),
                  "workers": workers},
        "speedup_end_to_end": serial_process_s / (serial["import_s"] + report.wall_s),
        "speedup_over_loop": serial["loop_s"] / report.wall_s,
        "speedup_steady": serial["loop_s"] / span,
        "load_average": load,
    }  # fmt: skip
    b = result["batch"]
    print(f"{len(jobs)} renders of {duration:g} s (steel-bar, lgvi-planar), batch files bit-identical to serial: {identical}")
    print(f"serial, one process: {serial_process_s:.1f} s (import {serial['import_s']:.1f} s, loop {serial['loop_s']:.1f} s; "
          f"first render {serial['render_s'][0]:.2f} s ({serial['cpu_s'][0]:.2f} s CPU), later median {s_later:.2f} s "
          f"({result['serial']['later_render_cpu_median_s']:.2f} s CPU); CPU {result['serial']['cpu_s']:.1f} s, "
          f"{100 * result['serial']['cpu_share']:.0f} % of a core)")  # fmt: skip
    print(f"batch on {report.workers} workers: {report.wall_s:.1f} s (cluster start {report.startup_s:.1f} s, tasks span {span:.1f} s, "
          f"task time {b['task_seconds_sum']:.1f} s, CPU {b['task_cpu_s']:.1f} s)")  # fmt: skip
    for pid, w in workers.items():
        later = "-" if w["later_task_median_s"] is None else f"{w['later_task_median_s']:.2f} s ({w['later_task_cpu_median_s']:.2f} s CPU)"
        print(f"  worker {pid}: {w['tasks']} tasks; first task {w['first_task_started_after_s']:.1f} s after the call "
              f"(library imported at {w['module_loaded_after_s']:.1f} s), took {w['first_task_s']:.2f} s ({w['first_task_cpu_s']:.2f} s CPU), later median {later}; "
              f"{100 * w['cpu_share']:.0f} % of a core")  # fmt: skip
    print(f"speed-up: end to end {result['speedup_end_to_end']:.2f}x, over the serial loop {result['speedup_over_loop']:.2f}x, "
          f"steady state {result['speedup_steady']:.2f}x (goal >= 1.8x); load average {load}")  # fmt: skip
    write_result(result, args.out, "bench_batch.py", argv)


if __name__ == "__main__":
    main()
