"""The fixed cost of a warm process that runs any cached numba kernel: the interpreter's
start, NumPy's and numba's imports, the first cached function loaded (numba installs its
typing and lowering registries before the first load, compiled or not), a second one, and
SciPy's ``linalg`` (which numba's registries import, and the linear model when it computes).
Each figure is the best of ``--repeats`` fresh subprocesses on a warm cache (a first run
fills it). Also the first cached kernel loaded by the package's decorator
(``reissner_audio._numba.kernel``, whose load skips numba's registries: session 11),
with SciPy not imported: the floor of a warm ``render``.

    python3 benchmarks/numba_floor.py --repeats 5

Prints the figures and writes ``benchmarks/results/numba_floor.json``.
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
CHILD = '''
import time
t0 = time.perf_counter()
import numpy
t1 = time.perf_counter()
import numba
t2 = time.perf_counter()
from kernels import one, two
one(1.0)
t3 = time.perf_counter()
two(1.0)
t4 = time.perf_counter()
import scipy.linalg
t5 = time.perf_counter()
print(t1 - t0, t2 - t1, t3 - t2, t4 - t3, t5 - t4)
'''
KERNELS = '''
import numba

@numba.njit(cache=True)
def one(x):
    return x + 1.0

@numba.njit(cache=True)
def two(x):
    return x * 2.0
'''
NAMES = ("import numpy", "import numba", "first cached kernel", "second cached kernel", "import scipy.linalg")
CHILD_PKG = '''
import time
import numpy
import numba
t0 = time.perf_counter()
from pkg_kernels import one
one(1.0)
t1 = time.perf_counter()
import sys
print(t1 - t0, int("scipy.linalg" in sys.modules))
'''
PKG_KERNELS = KERNELS.replace("import numba\n", "from reissner_audio._numba import kernel\n").replace("@numba.njit(cache=True)", "@kernel")
PKG = "first cached kernel, the package's decorator"
TREE = HERE.parent


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5)
    a = ap.parse_args()
    best = {"interpreter start": float("inf"), **{n: float("inf") for n in NAMES}}
    pkg, scipy_linalg = float("inf"), None
    with tempfile.TemporaryDirectory(prefix="numba-floor-") as tmp:
        (Path(tmp) / "kernels.py").write_text(KERNELS)
        (Path(tmp) / "child.py").write_text(CHILD)
        (Path(tmp) / "pkg_kernels.py").write_text(PKG_KERNELS)
        (Path(tmp) / "child_pkg.py").write_text(CHILD_PKG)
        env_pkg = dict(os.environ, NUMBA_CACHE_DIR=str(Path(tmp) / "cache"), PYTHONPATH=f"{tmp}{os.pathsep}{TREE}")
        env = dict(os.environ, NUMBA_CACHE_DIR=str(Path(tmp) / "cache"), PYTHONPATH=tmp)
        for i in range(a.repeats + 1):  # the first run fills the cache
            w0 = time.perf_counter()
            subprocess.run([sys.executable, "-c", "pass"], env=env, check=True)
            start = time.perf_counter() - w0
            p = subprocess.run([sys.executable, str(Path(tmp) / "child.py")], env=env, capture_output=True, text=True, check=True)
            pp = subprocess.run([sys.executable, str(Path(tmp) / "child_pkg.py")], env=env_pkg, capture_output=True, text=True, check=True)
            if i:
                t, scipy_linalg = pp.stdout.split()
                pkg = min(pkg, float(t))
                best["interpreter start"] = min(best["interpreter start"], start)
                for n, v in zip(NAMES, map(float, p.stdout.split())):
                    best[n] = min(best[n], v)
    for n, v in best.items():
        print(f"{n:24s} {v:7.3f} s")
    print(f"{'sum':24s} {sum(best.values()):7.3f} s; load average {os.getloadavg()}")
    print(f"{PKG}: {pkg:.3f} s (scipy.linalg imported: {scipy_linalg == '1'})")
    (HERE / "results").mkdir(exist_ok=True)
    record = {"command": " ".join(sys.argv), "load_average": os.getloadavg(), "best_s": best,
              "package_first_load_s": pkg, "package_first_load_imports_scipy_linalg": scipy_linalg == "1"}  # fmt: skip
    (HERE / "results" / "numba_floor.json").write_text(json.dumps(record, indent=2))


if __name__ == "__main__":
    main()
