"""The 3D ``"lgvi-filtered"`` step with FMA contraction (``_numba.CONTRACT``, docs/theory.md §15.3):
only that scheme's step fuses multiply-adds, and it is the uncontracted step to round-off.

References the code does not produce: the same source compiled without contraction
(``_lgvi_kernels.lgvi_advance``, the kernel ``"lgvi"`` and the planar twin's arithmetic run) and
the impulse a strike delivers (the spatial momentum it must equal, discrete Noether).
"""
from __future__ import annotations

import llvmlite.binding
import numpy as np

import reissner_audio as ra
from reissner_audio.model.loads import LoadMap
from reissner_audio.schemes import _lgvi_kernels as lk
from reissner_audio.schemes.filtered import FilteredLieGroupScheme

from _schemes import uncontracted_filtered

DT = 1.0 / 48000.0
#: numba compiles for the host CPU: without FMA, contraction fuses nothing.
HOST_FMA = "fma" in llvmlite.binding.get_host_cpu_features().flatten()
_Uncontracted = uncontracted_filtered()


def test_only_the_filtered_step_contracts_and_nothing_but_contraction():
    assert lk.lgvi_filtered_advance.targetoptions["fastmath"] == {"contract"}
    assert FilteredLieGroupScheme._step_kernel is lk.lgvi_filtered_advance
    for shared in (lk.lgvi_advance, lk.filter_stresses, lk.finish_one_by_one):  # lgvi's, the pilot's, lgvi's node finish
        assert not shared.targetoptions["fastmath"]


def test_the_contracted_step_is_the_uncontracted_one_to_round_off_and_keeps_the_impulse():
    """A free bar struck off-axis twice across (it twists and leaves every plane), 400 steps,
    the floored filter: the contracted step differs from the uncontracted one (it does contract)
    by round-off only, and both keep the spatial momentum at the impulse to 1e-12."""
    beam = ra.Beam(0.5, ra.Section.circle(0.005), ra.Material.steel(), elements=24)
    lm = LoadMap.empty()
    lm.add(beam, 0.31, (0.0, 0.6, 0.8), 0, moment_nm=(0.002, 0.0, 0.0))
    lm.add(beam, 0.12, (0.0, 0.8, -0.6), 1)
    sig = np.zeros((2, 400))
    ra.Strike(impulse_ns=0.05, duration_s=20 * DT).fill(0, DT, sig[0])
    ra.Strike(impulse_ns=0.03, duration_s=20 * DT).fill(30, DT, sig[1])
    impulse = DT * (sig[0].sum() * np.array([0.0, 0.6, 0.8]) + sig[1].sum() * np.array([0.0, 0.8, -0.6]))
    runs = []
    for cls in (FilteredLieGroupScheme, _Uncontracted):
        s = cls(beam, DT, filter_floor=2.0)
        s.set_loads(lm)
        s.advance(400, sig)
        p = s.diagnostics().linear_momentum
        assert np.abs(p - impulse).max() <= 1e-12 * np.linalg.norm(impulse), (cls.__name__, p, impulse)
        runs.append(np.concatenate([s.q.ravel(), s.r.ravel(), s.xi.ravel() * DT]))
    diff = np.abs(runs[0] - runs[1]).max()
    assert (0.0 < diff or not HOST_FMA) and diff <= 1e-12 * np.abs(runs[1]).max(), diff  # (no FMA: the same bits)
