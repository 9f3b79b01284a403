"""The filter's factor does not depend on the BLAS thread count (schemes/filtered.py).

OpenBLAS splits a Cholesky factorisation and an inverse differently with more threads
and rounds them differently by an ulp; the step of ``lgvi-filtered`` would then depend
on the cores of the machine that renders. The suite runs one BLAS thread (conftest), so
the check runs in fresh processes that ask for one and for two.
"""
from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

SCRIPT = """
import hashlib
import numpy as np
import reissner_audio as ra
from reissner_audio.schemes.filtered import factor_filter, filter_operator
beam = ra.Beam(0.6, ra.Section.circle(0.004), ra.Material.steel(), elements=88, boundary=ra.Boundary("clamped", "free"))
h = hashlib.sha1()
for a in factor_filter(*filter_operator(beam, 1.0 / 96000.0)):
    h.update(np.ascontiguousarray(a).tobytes())
print(h.hexdigest())
"""


def _factor_hash(threads: int) -> str:
    env = dict(os.environ, OPENBLAS_NUM_THREADS=str(threads), OMP_NUM_THREADS=str(threads),
               PYTHONPATH=os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")]))  # fmt: skip
    done = subprocess.run([sys.executable, "-c", SCRIPT], env=env, capture_output=True, text=True, timeout=300)
    if done.returncode != 0:
        pytest.fail(done.stderr[-2000:])
    return done.stdout.strip()


def test_the_filters_factor_is_the_same_bits_with_one_and_two_blas_threads():
    assert _factor_hash(1) == _factor_hash(2)


COLD_MODES = """
import contextlib, ctypes, json, sys
import reissner_audio as ra
import reissner_audio.model.linear as lin


def counts():
    # every OpenBLAS mapped now: its thread count for this thread
    with open("/proc/self/maps") as f:
        paths = sorted({line.split()[-1] for line in f if "openblas" in line and line.rstrip().endswith(".so")})
    out = {}
    for path in paths:
        lib = ctypes.CDLL(path)
        for name in ("scipy_openblas_get_num_threads64_", "scipy_openblas_get_num_threads", "openblas_get_num_threads"):
            if hasattr(lib, name):
                out[path] = getattr(lib, name)()
                break
    return out


real, seen = lin.single_threaded_blas, []


@contextlib.contextmanager
def probe():
    with real():
        yield
        seen.append(counts())  # (the body done, the block not yet left)


lin.single_threaded_blas = probe
cold = "scipy.linalg" not in sys.modules
beam = ra.Beam(0.5, ra.Section.circle(0.003), ra.Material.steel(), elements=12, boundary=ra.Boundary("pinned", "pinned"))
lin.LinearModel(beam).modes()
print(json.dumps({"cold": cold, "seen": seen, "after": counts()}))
"""


def test_a_blas_loaded_inside_a_single_thread_block_runs_one_thread_there():
    """A cold process: the lazy SciPy (reissner_audio/_lazy.py) maps SciPy's own OpenBLAS only
    inside the eigen-solve's block (reissner_audio/_blas.py), which had read the libraries at its
    entry: the first solve ran on OPENBLAS_NUM_THREADS threads. Every OpenBLAS is at one thread
    inside the block, and back at two after."""
    r = _cold_counts(COLD_MODES)
    assert all(n == 1 for block in r["seen"] for n in block.values()), r
    assert r["after"] and all(n == 2 for n in r["after"].values()), r


OTHER_THREAD = COLD_MODES.split("real, seen")[0] + """
import threading
from reissner_audio import _blas
from reissner_audio._lazy import lazy_scipy

theirs = lazy_scipy("scipy.linalg")
cold = "scipy.linalg" not in sys.modules
with _blas.single_threaded_blas():
    t = threading.Thread(target=lambda: theirs.linalg)  # (another thread maps SciPy's OpenBLAS)
    t.start()
    t.join()
    theirs.linalg  # (this thread's next read of the lazy SciPy the other thread resolved: no import here)
    seen = [counts()]
print(json.dumps({"cold": cold, "seen": seen, "after": counts()}))
"""


def _cold_counts(script: str) -> dict:
    env = dict(os.environ, OPENBLAS_NUM_THREADS="2", OMP_NUM_THREADS="2", REISSNER_AUDIO_CACHE_DIR="off",
               PYTHONPATH=os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")]))  # fmt: skip
    done = subprocess.run([sys.executable, "-c", script], env=env, capture_output=True, text=True, timeout=300)
    if done.returncode != 0:
        pytest.fail(done.stderr[-2000:])
    r = json.loads(done.stdout.strip().splitlines()[-1])
    assert r["cold"] and r["seen"], r  # (scipy.linalg not imported before; a block ran)
    assert any("scipy.libs" in path for path in r["seen"][-1]), r  # (SciPy's OpenBLAS mapped inside it)
    return r


def test_a_blas_another_thread_loads_is_at_one_thread_in_this_thread_s_block():
    """SciPy's OpenBLAS mapped by another thread while this one is in a block: this thread's next
    read of a lazy SciPy sets it to one thread here (the count is per thread)."""
    r = _cold_counts(OTHER_THREAD)
    assert all(n == 1 for n in r["seen"][-1].values()), r
    assert all(n == 2 for n in r["after"].values()), r
