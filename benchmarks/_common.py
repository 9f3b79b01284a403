"""What the throughput benchmarks share: calibrating and timing ``advance``, the machine
record and the JSON file (``benchmarks/results/``, git-ignored)."""
import argparse
import datetime
import json
import os
import platform
import statistics
import sys
import time
from pathlib import Path

import numba
import numpy as np

RESULTS = Path(__file__).resolve().parent / "results"


def calibrate(advance, target_s: float, k: int = 1000, fastest_of: int = 3) -> int:
    """Steps ``k`` such that one ``advance(k)`` takes about ``target_s`` (s): grow k
    fourfold until a call takes a fifth of it, then scale by the fastest of
    ``fastest_of`` calls (a shared, noisy machine)."""
    while True:
        t0 = time.perf_counter()
        advance(k)
        t = time.perf_counter() - t0
        if t > 0.2 * target_s:
            break
        k *= 4
    for _ in range(fastest_of - 1):
        t0 = time.perf_counter()
        advance(k)
        t = min(t, time.perf_counter() - t0)
    return max(1, int(k * target_s / t))


def time_calls(advance, k: int, repeats: int) -> tuple[list[float], float, float]:
    """Wall times (s) of ``repeats`` calls ``advance(k)``, and their best and median."""
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        advance(k)
        times.append(time.perf_counter() - t0)
    return times, min(times), statistics.median(times)


def environment() -> dict:
    import reissner_audio as ra

    return {
        "python": sys.version.split()[0], "numba": numba.__version__, "numpy": np.__version__,
        "reissner_audio": getattr(ra, "__version__", None), "processor": platform.processor(),
        "machine": platform.machine(), "cpu_count": os.cpu_count(), "numba_num_threads": numba.config.NUMBA_NUM_THREADS,
        "load_average": os.getloadavg() if hasattr(os, "getloadavg") else None,
    }  # fmt: skip


def write_result(result: dict, out: str | Path, script: str, argv) -> None:
    """Add the machine, date and command to ``result`` and write it as JSON to ``out``."""
    result["env"] = environment()
    result["date"] = datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds")
    result["command"] = " ".join([f"cd <repo> && PYTHONPATH=. python3 benchmarks/{script}", *(sys.argv[1:] if argv is None else argv)])
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(result, indent=2) + "\n")
    print(f"RTF = simulated s per wall s; wrote {out}")


def timing_args(doc: str, out_name: str, argv, repeats: int = 5) -> tuple[argparse.Namespace, int, float]:
    """The throughput benchmarks' command line (``--quick``, ``--out``): ``(args, repeats,
    target_s)``, 2 repeats of 0.05 s with ``--quick``, else ``repeats`` of 0.3 s."""
    ap = argparse.ArgumentParser(description=doc.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="2 repeats, short timings (smoke test)")
    ap.add_argument("--out", default=str(RESULTS / out_name))
    args = ap.parse_args(argv)
    return (args, 2, 0.05) if args.quick else (args, repeats, 0.3)
