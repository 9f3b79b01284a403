"""The filter's factor does not depend on the BLAS thread count (schemes/filtered.py).

OpenBLAS splits a Cholesky factorisation and an inverse differently with more threads
and rounds them differently by an ulp; the step of ``lgvi-filtered`` would then depend
on the cores of the machine that renders. The suite runs one BLAS thread (conftest), so
the check runs in fresh processes that ask for one and for two.
"""
from __future__ import annotations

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
