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

from .._numba import helper, kernel
from ..model.lie import dcayinvT_pair_s, dexpinvT_pair_s
from ..model._discrete import EXP


#: The bandwidth the substitutions are unrolled for: a straight beam's bending family
#: (narrower chains are padded to it).
BAND = 5

#: Row stride of the lockstep substitutions' scratch (the most lanes: half-chains). The
#: scratch is flat with this constant stride, so that LLVM can prove a row's stores do
#: not overlap the rows it reads; the loops run over the occupied lanes only (a count
#: known at run time: LLVM vectorises it, two SIMD registers an iteration, where a
#: constant 8 is unrolled before the vectoriser and stays scalar).
LANES = 16
_L = np.uint64(LANES)
_U1, _U2, _U3, _U4, _U5, _U6 = (np.uint64(k) for k in range(1, 7))


@helper
def _row(f, o, xi, x5, x4, x3, x2, x1):
    """One lane's unknown after its substitution, from its right-hand side ``xi`` and the
    five unknowns before it (in the sweep's direction; ``x1`` the newest), with the row's
    coefficients at ``f[o + d L]`` (pre-scaled by ``1/L_pp``): the four older products
    first, in pairs, so that only the newest one's product and a subtraction are on the
    loop-carried chain."""
    t = (f[o + _U5 * _L] * x5 + f[o + _U4 * _L] * x4) + (f[o + _U3 * _L] * x3 + f[o + _U2 * _L] * x2)
    return (xi * f[o] - t) - f[o + _L] * x1


@helper
def _substitute(f, f0, x, rows, n_pos, kd, nl, back):
    """``x ← L⁻¹ x`` of every lane in lockstep for a triangular band ``L``, forward
    (positions ascending) or back (descending), two positions a step: the ``pp``-th pair
    is the rows ``i, i + L`` (forward, ``i = (kd + 2pp) L``) or ``i, i − L`` (back, ``i =
    rows[pp]``), lane ``c`` at ``x[i + c]``; the unknowns before a position in the sweep
    are the ``kd`` rows before (after) it, finite values where they are padding (their
    coefficients are zero). The pair's coefficients: ``f[f0 + (2pp (kd+1) + d) L + c]``
    (``L[p, p∓d]/L[p, p]``, ``d ≥ 1``; ``1/L[p, p]``), then the second position's.

    The loop over the ``nl`` occupied lanes (unit stride) is what LLVM vectorises; the second position
    of a pair comes from the first in a register. The back sweep reads its rows from a
    table: LLVM's overlap checks for a loop nest whose addresses descend fail at run
    time, and it runs the scalar loop."""
    k, nl = np.uint64(kd), np.uint64(nl)
    w = (k + _U1) * _L  # coefficient stride of a position
    for pp in range(np.uint64(n_pos) // _U2):
        o = np.uint64(f0) + _U2 * pp * w
        if back:
            i = np.uint64(rows[pp])
            if kd == BAND:
                for c in range(nl):
                    y0 = _row(f, o + c, x[i + c], x[i + _U5 * _L + c], x[i + _U4 * _L + c], x[i + _U3 * _L + c],
                              x[i + _U2 * _L + c], x[i + _L + c])  # fmt: skip
                    y1 = _row(f, o + w + c, x[i - _L + c], x[i + _U4 * _L + c], x[i + _U3 * _L + c],
                              x[i + _U2 * _L + c], x[i + _L + c], y0)  # fmt: skip
                    x[i + c] = y0
                    x[i - _L + c] = y1
            else:
                _wide(f, o, x, i, kd, nl, back)
                _wide(f, o + w, x, i - _L, kd, nl, back)
        else:
            i = (k + _U2 * pp) * _L
            if kd == BAND:
                for c in range(nl):
                    y0 = _row(f, o + c, x[i + c], x[i - _U5 * _L + c], x[i - _U4 * _L + c], x[i - _U3 * _L + c],
                              x[i - _U2 * _L + c], x[i - _L + c])  # fmt: skip
                    y1 = _row(f, o + w + c, x[i + _L + c], x[i - _U4 * _L + c], x[i - _U3 * _L + c],
                              x[i - _U2 * _L + c], x[i - _L + c], y0)  # fmt: skip
                    x[i + c] = y0
                    x[i + _L + c] = y1
            else:
                _wide(f, o, x, i, kd, nl, back)
                _wide(f, o + w, x, i + _L, kd, nl, back)


# a kernel, not inlined: the rare wide band (a curved beam's chain) would otherwise be inlined
# four times into the substitutions (docs/performance.md §7)
@kernel
def _wide(f, o, x, i, kd, nl, back):
    """One position of :func:`_substitute` for a bandwidth ``kd > BAND`` (a curved beam's
    single chain): the rows ``kd … 1`` before (``back``: after) row ``i``."""
    for c in range(nl):
        t = 0.0
        for d in range(kd, 1, -1):
            e = np.uint64(d) * _L
            t += f[o + e + c] * (x[i + e + c] if back else x[i - e + c])
        x1 = x[i + _L + c] if back else x[i - _L + c]
        x[i + c] = (x[i + c] * f[o + c] - t) - f[o + _L + c] * x1


@helper
def _sep_row(f, a, s, x, r0, c):
    """``Σ_t f[a, s, t, c] x[r0 + t L + c]`` over the ``BAND`` entries ``t``, in order."""
    return (((f[a, s, 0, c] * x[r0 + c] + f[a, s, 1, c] * x[r0 + _L + c]) + f[a, s, 2, c] * x[r0 + _U2 * _L + c])
            + f[a, s, 3, c] * x[r0 + _U3 * _L + c]) + f[a, s, 4, c] * x[r0 + _U4 * _L + c]  # fmt: skip


# a kernel of its own, not inlined: compiled once for the 3D and the planar filtered sweeps
# (their cold compile 31.4 -> 21.9 CPU s for a planar bar; docs/performance.md §7)
@kernel
def _separators(f_sep, x, n_pos, kd):
    """The chains' separators (``filtered.factor_filter``), all lanes together: ``r = σ_S
    − L̃_{S,top} u_top − L̃_{S,bottom} u_bottom``, ``σ̃_S = (Û_S L̃_S)⁻¹ r``, then ``u ← u −
    Û_{half,S} σ̃_S`` on the ``kd`` positions of each half next to it. Chain ``c``'s top
    half is lane ``c``, its bottom half lane ``c + nl/2`` (``nl`` occupied lanes); both lanes carry its ``r``
    and ``σ̃_S`` (rows of ``x``: the halves' last positions at ``n_pos …``, the separator
    at ``kd + n_pos …``, the scratch ``r`` after it). A chain narrower than ``kd`` has
    zero coefficients (and a zero separator entry) beyond its own."""
    near, nl = np.uint64(n_pos) * _L, np.uint64(f_sep.shape[3])
    if kd == BAND:
        _separators_band(f_sep, x, near, nl)
        return
    k = np.uint64(kd)
    sep = near + k * _L
    r = sep + k * _L
    for c in range(nl):
        _matvec(f_sep, 0, x, near, r, c, k, False)
    _combine(x, sep, r, kd, nl)
    for c in range(nl):
        _matvec(f_sep, 2, x, r, sep, c, k, False)
        _matvec(f_sep, 1, x, sep, near, c, k, True)


@helper
def _matvec(f, a, x, src, dst, c, k, subtract):
    """Lane ``c``: ``x[dst + s L] = Σ_j f[a, s, j] x[src + j L]`` (``subtract``: ``−=``),
    ``s, j < k``."""
    for s in range(k):
        t = 0.0
        for j in range(k):
            t += f[a, s, j, c] * x[src + j * _L + c]
        if subtract:
            x[dst + s * _L + c] -= t
        else:
            x[dst + s * _L + c] = t


@helper
def _combine(x, sep, r, kd, nl):
    """``r ← σ_S − (a_top + a_bottom)`` of each chain into both of its lanes, from the
    halves' products ``a`` in rows ``r …``."""
    half = np.uint64(nl) // _U2
    for s in range(np.uint64(kd)):
        o = s * _L
        for c in range(half):
            v = x[sep + o + c] - (x[r + o + c] + x[r + o + half + c])
            x[r + o + c] = v
            x[r + o + half + c] = v


@helper
def _separators_band(f_sep, x, near, nl):
    """:func:`_separators` at ``kd = BAND``: the rows at constant offsets from ``near``
    (so that LLVM sees them apart without run-time checks), the ``BAND``-row loops of
    constant length (LLVM unrolls them; one inlined :func:`_sep_row` each, not five:
    numba types every inlined copy, docs/performance.md §7, "Session 8")."""
    sep = near + _U5 * _L
    r = near + _U5 * _U2 * _L
    for c in range(nl):  # each lane's products with its half (rows r …: apart from near …)
        for s in range(_U5):
            x[r + s * _L + c] = _sep_row(f_sep, 0, s, x, near, c)
    _combine(x, sep, r, BAND, nl)
    for c in range(nl):
        for s in range(_U5):  # (reads rows r …, writes sep …)
            x[sep + s * _L + c] = _sep_row(f_sep, 2, s, x, r, c)
        for s in range(_U5):  # (reads sep …, writes near …)
            x[near + s * _L + c] -= _sep_row(f_sep, 1, s, x, sep, c)


@helper
def filter_solve(work, sn, so, ch, ce, kv, ws, f_run, f_rows, f_lb, f_sep, f_x):
    """The filtered stresses ``σ̃ = φ(Y) σ`` of the strains ``h ε`` in rows ``sn …`` (the
    previous ones, for the Kelvin–Voigt rate, in rows ``so …``) into rows ``ws …``:
    ``σ = C(ε − ε0) + η C (εⁿ − εⁿ⁻¹)/Δt`` (the arithmetic of ``_discrete.element_stress``)
    as each stress is gathered, then the banded SPD solve ``σ̃ = S A⁻¹ S⁻¹ σ`` with the
    factor of ``filtered.factor_filter`` (docs/theory.md §15.2).

    Every chain is cut in two halves and a separator; the halves are substituted in
    lockstep (lane-major scratch: the loop over the ``f_sep.shape[3]`` occupied lanes is
    packed SIMD code, and the halves' latency chains overlap), forward, then the separators, then back in place.
    The stresses go in and out in runs ``f_run[q] = (k, j0, n, a0, da)``: component
    ``k`` of elements ``j0 … j0+n−1`` at ``f_x[a0 + da t]``, the rest of the scratch
    zeroed first. ``f_rows``: the back sweep's rows. No allocation.
    """
    kd = f_sep.shape[1]
    n_pos = 2 * f_rows.shape[0]
    nl = np.uint64(f_sep.shape[3])
    for r in range(np.uint64(f_x.shape[0]) // _L):  # the occupied lanes (no loop touches the others)
        for c in range(nl):
            f_x[r * _L + c] = 0.0  # padding and a narrow chain's extra separator entries: zero (after a NaN too)
    n_run = f_run.shape[0]
    scale = 2 * n_pos * (kd + 1) * LANES  # each run's 1/s, then its s (the energy scaling)
    k1 = 1.0 + kv
    for q in range(n_run):  # unsigned indices: no wrap-around tests
        k = f_run[q, 0]
        rn, ro, j0 = np.uint64(sn + k), np.uint64(so + k), np.uint64(f_run[q, 1])
        a0, da, g, c, e = np.uint64(f_run[q, 3]), np.uint64(f_run[q, 4]), f_lb[scale + q], ch[k], ce[k]
        if kv != 0.0:
            for t in range(np.uint64(f_run[q, 2])):
                f_x[a0 + da * t] = (c * (k1 * work[rn, j0 + t] - kv * work[ro, j0 + t]) - e) * g
        else:
            for t in range(np.uint64(f_run[q, 2])):
                f_x[a0 + da * t] = (c * work[rn, j0 + t] - e) * g
    for back in (False, True):  # one inlined substitution for both sweeps (numba types each copy)
        _substitute(f_lb, n_pos * (kd + 1) * LANES if back else 0, f_x, f_rows, n_pos, kd, nl, back)
        if not back:
            _separators(f_sep, f_x, n_pos, kd)
    for q in range(n_run):
        k, j0, a0, da = np.uint64(ws + f_run[q, 0]), np.uint64(f_run[q, 1]), np.uint64(f_run[q, 3]), np.uint64(f_run[q, 4])
        g = f_lb[scale + n_run + q]
        for t in range(np.uint64(f_run[q, 2])):
            work[k, j0 + t] = f_x[a0 + da * t] * g
    tail = scale + 2 * n_run
    if f_lb.shape[0] > tail:  # the floored filter's numerator (filtered.numerator_blocks)
        _numerator(work, ws, f_lb, tail, f_x)


# a kernel of its own: compiled once, and only the floored filter calls it
@kernel
def _numerator(work, ws, f_lb, tail, f_x):
    """``σ̃ ← σ̃ + a Y σ̃`` of the rows ``ws …`` (docs/theory.md §15.11), ``a Y`` block-tridiagonal,
    its nonzero entries from ``f_lb[tail …]`` (``filtered.numerator_blocks``: the number of entries,
    of elements and of stress components, 6 in 3D and 3 on the plane, the layout); ``f_x`` the
    scratch (≥ 6N). A straight beam's entries (layout 1 in 3D, 2 on the plane) go through
    :func:`_numerator_families`, any other pattern one loop an entry."""
    m, n_el, n_c = np.uint64(f_lb[tail]), np.uint64(f_lb[tail + 1]), np.uint64(f_lb[tail + 2])
    o = np.uint64(tail) + _U4
    w = np.uint64(ws)
    layout = f_lb[tail + 3]
    if layout != 0.0:
        _numerator_families(work, w, f_lb, o + _U3, n_el + _U3, n_el, n_c, layout == 2.0, f_x)
        return
    for i in range(n_c * n_el):
        f_x[i] = 0.0
    for _ in range(m):
        r, t, d = np.uint64(f_lb[o]), np.uint64(f_lb[o + _U1]), np.uint64(f_lb[o + _U2])
        o += _U3
        lo = _U1 if d == 0 else np.uint64(0)
        hi = n_el - _U1 if d == 2 else n_el
        dst = r * n_el
        for j in range(lo, hi):
            f_x[dst + j] += f_lb[o + j] * work[w + t, j + d - _U1]
        o += n_el
    for r in range(n_c):
        for j in range(n_el):
            work[w + r, j] += f_x[r * n_el + j]


@helper
def _pair_at(work, f_lb, o, st, ra, rb, j, jm, jp):
    """Components ``ra``, ``rb`` of ``a Y σ̃`` at element ``j`` (neighbours ``jm``, ``jp``) from the 12
    entries ``(ra, ra), (ra, rb), (rb, ra), (rb, rb)`` × ``d`` at ``f_lb[o + e st + j]``; ``ra = rb``:
    the three entries of a component alone (torsion, axial)."""
    am, a0, ap = work[ra, jm], work[ra, j], work[ra, jp]
    ya = (f_lb[o + j] * am + f_lb[o + st + j] * a0) + f_lb[o + _U2 * st + j] * ap
    if ra == rb:
        return ya, ya
    bm, b0, bp = work[rb, jm], work[rb, j], work[rb, jp]
    ya += (f_lb[o + _U3 * st + j] * bm + f_lb[o + _U4 * st + j] * b0) + f_lb[o + _U5 * st + j] * bp
    yb = (f_lb[o + _U6 * st + j] * am + f_lb[o + (_U6 + _U1) * st + j] * a0) + f_lb[o + (_U6 + _U2) * st + j] * ap
    yb += (f_lb[o + (_U6 + _U3) * st + j] * bm + f_lb[o + (_U6 + _U4) * st + j] * b0) + f_lb[o + (_U6 + _U5) * st + j] * bp
    return ya, yb


@helper
def _family(work, f_lb, o, st, w, ca, cb, n_el, f_x):
    """:func:`_pair_at` of components ``ca``, ``cb`` (rows ``w + ca``, ``w + cb``) of every element
    into ``f_x`` (component ``c`` of element ``j`` at ``c N + j``): one loop over the inner elements
    (LLVM vectorises it: one or two rows written), the two ends apart (their missing neighbour's
    coefficient is zero)."""
    ra, rb, xa, xb = w + ca, w + cb, ca * n_el, cb * n_el
    n1 = n_el - _U1
    for j in range(_U1, n1):
        ya, yb = _pair_at(work, f_lb, o, st, ra, rb, j, j - _U1, j + _U1)
        f_x[xa + j] = ya
        f_x[xb + j] = yb
    for j, jm, jp in ((np.uint64(0), np.uint64(0), _U1), (n1, n1 - _U1, n1)):
        ya, yb = _pair_at(work, f_lb, o, st, ra, rb, j, jm, jp)
        f_x[xa + j] = ya
        f_x[xb + j] = yb


#: The straight beam's families (``filtered.STRAIGHT_BLOCKS``): rows ``ca``, ``cb`` and the first
#: entry's index ``e``; 3D torsion, axial, the two bending pairs, then the plane's axial and pair.
_FAMILIES = np.array([[0, 0, 0], [3, 3, 3], [1, 5, 6], [2, 4, 18], [1, 1, 0], [0, 2, 3]], np.uint64)


@kernel
def _numerator_families(work, w, f_lb, o, st, n_el, n_c, planar, f_x):
    """:func:`_numerator` on a straight beam (``N ≥ 2``): its entries in the order of
    ``filtered.STRAIGHT_BLOCKS`` (coefficients of entry ``e`` at ``f_lb[o + e st …]``), one loop a
    family instead of one an entry — in 3D torsion, axial and the two bending pairs (rows 0, 3, 1–5,
    2–4), on the plane (``planar``) axial and the bending pair (rows 1, 0–2: the 3D rows 3, 2–4, the
    same operations) — then ``σ̃ += a Y σ̃`` on the ``n_c`` rows ``w …``. (One loop over the
    families, so :func:`_family` is compiled once, not six times: 4 s of a cold render.)"""
    first, last = (4, 6) if planar else (0, 4)
    for i in range(first, last):
        _family(work, f_lb, o + _FAMILIES[i, 2] * st, st, w, _FAMILIES[i, 0], _FAMILIES[i, 1], n_el, f_x)
    for r in range(n_c):
        for j in range(n_el):
            work[w + r, j] += f_x[r * n_el + j]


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
