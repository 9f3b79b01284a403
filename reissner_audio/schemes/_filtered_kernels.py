"""Numba kernels of the step-filtered Lie-group integrator ``"lgvi-filtered"``
(docs/theory.md §15). Array-only.

The scheme is the explicit integrator of §3 (kernel ``_lgvi_kernels.lgvi_advance``) with
one change in steps 1–2: the element stresses ``σ`` are replaced by the filtered
stresses ``σ̃ = φ(Y) σ`` before they become node forces ``D(±hε)ᵀσ̃``, with the constant
element-space operator ``Y = Δt² (C/h) B M⁻¹ Bᵀ`` of the rest state and
``φ(y) = 1/(1 + y/12 + c y²)``. The filter is one banded SPD solve per step, factored
once (Cholesky, in the energy scaling ``σ̂ = (C/h)^{-1/2} σ`` and a bandwidth-reducing
order of the unknowns). These sweeps read and write the component-major rows of the
``lgvi`` kernel's scratch array; the row offsets are passed in.
"""
from __future__ import annotations

import numpy as np

from .._numba import helper
from ..model.lie import dcayinvT_pair_s, dexpinvT_pair_s
from ..model._discrete import EXP


@helper
def stress_sweep(work, sn, so, n_el, ch, ce, kv, ws):
    """``σ_j = C(ε_j − ε0) + η C (ε_j^n − ε_j^{n−1})/Δt`` of every element (strains
    ``h ε`` in rows ``sn …``, the previous ones in ``so …``) into rows ``ws …``; the
    arithmetic of ``_discrete.element_stress``."""
    for j in range(np.uint64(n_el)):
        x0, x1, x2 = work[sn, j], work[sn + 1, j], work[sn + 2, j]
        x3, x4, x5 = work[sn + 3, j], work[sn + 4, j], work[sn + 5, j]
        if kv != 0.0:
            k1 = 1.0 + kv
            work[ws, j] = ch[0] * (k1 * x0 - kv * work[so, j]) - ce[0]
            work[ws + 1, j] = ch[1] * (k1 * x1 - kv * work[so + 1, j]) - ce[1]
            work[ws + 2, j] = ch[2] * (k1 * x2 - kv * work[so + 2, j]) - ce[2]
            work[ws + 3, j] = ch[3] * (k1 * x3 - kv * work[so + 3, j]) - ce[3]
            work[ws + 4, j] = ch[4] * (k1 * x4 - kv * work[so + 4, j]) - ce[4]
            work[ws + 5, j] = ch[5] * (k1 * x5 - kv * work[so + 5, j]) - ce[5]
        else:
            work[ws, j] = ch[0] * x0 - ce[0]
            work[ws + 1, j] = ch[1] * x1 - ce[1]
            work[ws + 2, j] = ch[2] * x2 - ce[2]
            work[ws + 3, j] = ch[3] * x3 - ce[3]
            work[ws + 4, j] = ch[4] * x4 - ce[4]
            work[ws + 5, j] = ch[5] * x5 - ce[5]


@helper
def _substitute(f_b, f_x, nc, L, kd, forward):
    """One triangular substitution of every chain in lockstep (see :func:`filter_solve`):
    forward (``f_b = f_lb``, rows ``p = 0 … L−1``) or back (``f_b = f_ub``, rows
    ``p = L−1 … 0``, the unknowns after ``p`` at ``f_x[c, kd + p + d]``)."""
    for q in range(L):
        p = q if forward else L - 1 - q
        i = kd + p
        for c in range(nc):
            if kd == BAND:
                # the older unknowns first, in pairs; only the newest one's product and a
                # subtraction are on the loop-carried chain (the row is pre-scaled by 1/L_pp)
                if forward:
                    t = (f_b[c, p, 5] * f_x[c, i - 5] + f_b[c, p, 4] * f_x[c, i - 4]) + (
                        f_b[c, p, 3] * f_x[c, i - 3] + f_b[c, p, 2] * f_x[c, i - 2]
                    )
                    f_x[c, i] = (f_x[c, i] * f_b[c, p, 0] - t) - f_b[c, p, 1] * f_x[c, i - 1]
                else:
                    t = (f_b[c, p, 5] * f_x[c, i + 5] + f_b[c, p, 4] * f_x[c, i + 4]) + (
                        f_b[c, p, 3] * f_x[c, i + 3] + f_b[c, p, 2] * f_x[c, i + 2]
                    )
                    f_x[c, i] = (f_x[c, i] * f_b[c, p, 0] - t) - f_b[c, p, 1] * f_x[c, i + 1]
            else:
                t = 0.0
                sgn = 1 if forward else -1
                for d in range(kd, 1, -1):
                    t += f_b[c, p, d] * f_x[c, i - sgn * d]
                f_x[c, i] = (f_x[c, i] * f_b[c, p, 0] - t) - f_b[c, p, 1] * f_x[c, i - sgn]


#: The bandwidth the substitutions are unrolled for: a straight beam's bending family
#: (narrower chains are padded to it).
BAND = 5


@helper
def filter_solve(work, ws, f_row, f_col, f_sc, f_lb, f_x):
    """``σ ← φ(Y) σ`` in rows ``ws …``, a banded SPD solve with the factor of
    ``filtered.factor_filter``.

    The unknowns form independent chains (the connected components of the filter
    matrix: a straight beam's torsion, axial and two bending families), each in a
    bandwidth-reducing order and padded to one length ``L``; they are solved in
    lockstep, so that the substitutions of different chains overlap. Chain ``c``,
    position ``p`` is the stress component ``f_row[c, p]`` of element ``f_col[c, p]``
    (``f_row < 0``: padding), scaled by ``f_sc[c, p, 0]`` on the way in and
    ``f_sc[c, p, 1]`` on the way out (the energy scaling). ``f_lb[0, c, p, d] =
    L[p, p − d]/L[p, p]`` and ``f_lb[1, c, p, d] = L[p + d, p]/L[p, p]`` of the chain's
    Cholesky factor (``d ≥ 1``, zero beyond the chain), ``f_lb[:, c, p, 0] = 1/L[p, p]``. ``f_x (n_chains,
    L + 2 kd)`` is scratch: the chain lives at ``kd …``, with ``kd`` zeros either side so
    that no index is tested. No allocation.
    """
    nc = f_row.shape[0]
    L = f_row.shape[1]
    kd = f_lb.shape[3] - 1
    for c in range(nc):
        for p in range(L):
            k = f_row[c, p]
            f_x[c, kd + p] = work[ws + k, f_col[c, p]] * f_sc[c, p, 0] if k >= 0 else 0.0
    _substitute(f_lb[0], f_x, nc, L, kd, True)
    _substitute(f_lb[1], f_x, nc, L, kd, False)
    for c in range(nc):
        for p in range(L):
            k = f_row[c, p]
            if k >= 0:
                work[ws + k, f_col[c, p]] = f_x[c, kd + p] * f_sc[c, p, 1]


@helper
def force_sweep(work, sn, n_el, strain_map, ws, we):
    """The rhs ``D(hε_j)ᵀσ̃_j − D(−hε_{j−1})ᵀσ̃_{j−1}`` of every node into rows ``we …``
    from the strains (rows ``sn …``) and the filtered stresses (rows ``ws …``), the
    ``D(−hε)ᵀσ̃`` of the element before carried in registers (as ``rhs_sweep``)."""
    g0 = g1 = g2 = g3 = g4 = g5 = 0.0
    for j in range(np.uint64(n_el)):
        x0, x1, x2 = work[sn, j], work[sn + 1, j], work[sn + 2, j]
        x3, x4, x5 = work[sn + 3, j], work[sn + 4, j], work[sn + 5, j]
        s0, s1, s2 = work[ws, j], work[ws + 1, j], work[ws + 2, j]
        s3, s4, s5 = work[ws + 3, j], work[ws + 4, j], work[ws + 5, j]
        if strain_map == EXP:
            f, g = dexpinvT_pair_s(x0, x1, x2, x3, x4, x5, s0, s1, s2, s3, s4, s5)
        else:
            f, g = dcayinvT_pair_s(x0, x1, x2, x3, x4, x5, s0, s1, s2, s3, s4, s5)
        work[we, j] = f[0] - g0
        work[we + 1, j] = f[1] - g1
        work[we + 2, j] = f[2] - g2
        work[we + 3, j] = f[3] - g3
        work[we + 4, j] = f[4] - g4
        work[we + 5, j] = f[5] - g5
        g0, g1, g2, g3, g4, g5 = g
    work[we, n_el] = 0.0 - g0
    work[we + 1, n_el] = 0.0 - g1
    work[we + 2, n_el] = 0.0 - g2
    work[we + 3, n_el] = 0.0 - g3
    work[we + 4, n_el] = 0.0 - g4
    work[we + 5, n_el] = 0.0 - g5
