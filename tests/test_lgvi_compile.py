"""The 3D step kernel compiles only what a scene runs (docs/performance.md §7, session 7):
``lgvi_advance`` prunes, on None arguments, the filter of ``"lgvi-filtered"`` for an
``"lgvi"`` scene and the other strain charts' sweep for a Cayley one. Checked in a fresh
process with an empty numba cache (a cache load would skip the callees' compilation, so
it would prove nothing), through the kernels that are compiled functions of their own."""
from __future__ import annotations

import os
import subprocess
import sys
import tempfile
from pathlib import Path

import reissner_audio as ra

TREE = str(Path(ra.__file__).parents[1])

CHILD = """
import numpy as np
from reissner_audio.model.beam import Beam, Section, Material
from reissner_audio.schemes.lgvi import LieGroupScheme
from reissner_audio.schemes import _lgvi_kernels as k
s = LieGroupScheme(Beam(0.5, Section.circle(0.005), Material.steel(), 4), 1e-6)
v = np.zeros((5, 6)); v[1, 4] = 0.1; v[2, 5] = 0.05
s.set_velocity(v)
s.advance(3)
print({n: len(getattr(k, n).signatures) for n in ("lgvi_advance", "filter_stresses", "element_sweep_other")})
"""


def test_an_lgvi_cayley_step_compiles_neither_the_filter_nor_the_other_charts():
    with tempfile.TemporaryDirectory(prefix="numba-cache-") as cache:
        out = subprocess.run([sys.executable, "-c", CHILD], capture_output=True, text=True, timeout=600,
                             env={**os.environ, "PYTHONPATH": TREE, "NUMBA_CACHE_DIR": cache})  # fmt: skip
    assert out.returncode == 0, out.stderr[-3000:]
    counts = eval(out.stdout.strip().splitlines()[-1])  # a dict literal printed by the child
    assert counts == {"lgvi_advance": 1, "filter_stresses": 0, "element_sweep_other": 0}, counts
