"""The 3D step kernel compiles only what a scene runs (docs/performance.md §7, session 7):
``lgvi_advance`` prunes, on None arguments, the filter of ``"lgvi-filtered"`` for an
``"lgvi"`` scene and the other strain charts' sweep for a Cayley one. Checked in a fresh
process with an empty numba cache (a cache load would skip the callees' compilation, so
it would prove nothing), through the kernels that are compiled functions of their own."""
from __future__ import annotations

import tempfile

from _child import child_literal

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
        counts = child_literal(CHILD, NUMBA_CACHE_DIR=cache)  # the dict printed by the child
    assert counts == {"lgvi_advance": 1, "filter_stresses": 0, "element_sweep_other": 0}, counts
