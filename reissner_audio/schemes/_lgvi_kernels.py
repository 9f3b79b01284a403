"""Numba kernels of the explicit discrete variational Lie-group integrator (docs/theory.md §3).

Array-only: no presets, files or plotting. State of node ``j``: unit quaternion
``q[j] = (w, x, y, z)`` and position ``r[j]`` (the configuration ``H_j``), and the
half-step body velocity ``xi[j] = (Ω, V)`` of the step that led to it. The kernels
write into preallocated arrays and allocate nothing.

A step of :func:`lgvi_advance` is a few sweeps over all the nodes (element stresses,
right-hand sides and ``b``, the fixed-point iterations of every node together, the
velocities and the runaway guard, the moves), each a loop of independent iterations
over component-major ("structure of arrays") scratch rows, which LLVM turns into SIMD
code: the node solve, a chain of dependent operations, no longer runs at the latency of
one node at a time. Every node sees exactly the floating-point operations of the fused
single-pass kernel this replaced, in the same order (tests/test_lgvi_kernel_equivalence.py
checks the results bit for bit against a copy of it); see :func:`lgvi_advance`.

Boundary codes: 0 free, 1 clamped, 2 pinned.
"""
from __future__ import annotations

import numpy as np

from .._numba import helper, kernel, twin
from ..model.lie import (
    cay_s, cayinv_s, dcayinvT_pair_s, dcayinvT_s, dexpinvT_pair_s, logrel_s, qconjmul_s, qmul_s, qrot_s, qrotT_s,
)  # fmt: skip
from ..model._discrete import (
    CAYLEY, CLAMPED, EXP, FREE, MEAN, MEAN4, PINNED, half_sum, add_spatial_momentum, bending_couplings, couple_row,
    element_strain, mean4_energy,
)  # fmt: skip
from ..audio._excitation_kernels import add_sparse_loads, hammer_wrench, mark_loaded_nodes
from ._filtered_kernels import filter_solve, force_sweep
from ._lgvi_solve_kernels import cayley_solve_s, converged_s, node_correction_s, offset_momentum_s, solve_node, solve_offset_node


@kernel
def offset_end(work, xo, xn, j, c, dt, inv_hw_j, J, ad, n_iter, dt2, h2):
    """Step 3 and the solve of a free end node ``j`` whose centre of mass sits at
    ``c e1`` (``"segment"`` lumping): ``b = D(−Δt ξ^{n−1})ᵀ 𝕁 ξ^{n−1} + Δt (rhs − α 𝕁
    ξ^{n−1})`` from the rhs in rows ``W_E …``, then :func:`solve_offset_node` into rows
    ``xn …``; 1 if it ran away."""
    o0, o1, o2 = work[xo, j], work[xo + 1, j], work[xo + 2, j]
    u0, u1, u2 = work[xo + 3, j], work[xo + 4, j], work[xo + 5, j]
    mu = offset_momentum_s(J[0], J[1], J[2], J[3], c, o0, o1, o2, u0, u1, u2)
    p = dcayinvT_s(-dt * o0, -dt * o1, -dt * o2, -dt * u0, -dt * u1, -dt * u2, mu[0], mu[1], mu[2], mu[3], mu[4], mu[5])
    k = dt * inv_hw_j
    b0 = p[0] + k * work[W_E, j] - ad * mu[0]
    b1 = p[1] + k * work[W_E + 1, j] - ad * mu[1]
    b2 = p[2] + k * work[W_E + 2, j] - ad * mu[2]
    b3 = p[3] + k * work[W_E + 3, j] - ad * mu[3]
    b4 = p[4] + k * work[W_E + 4, j] - ad * mu[4]
    b5 = p[5] + k * work[W_E + 5, j] - ad * mu[5]
    w0, w1, w2, v0, v1, v2 = solve_offset_node(b0, b1, b2, b3, b4, b5, dt, J[0], J[1], J[2], J[3], c, n_iter)
    work[xn, j], work[xn + 1, j], work[xn + 2, j] = w0, w1, w2
    work[xn + 3, j], work[xn + 4, j], work[xn + 5, j] = v0, v1, v2
    return 1 if runaway(dt2, h2, w0, w1, w2, v0, v1, v2) else 0


# ------------------------------------------------------------- component-major sweeps
# During a call the kernel keeps the state in rows of one scratch array ``work``
# (WORK_ROWS, N+1): row ``W_Q + k`` holds component k of every node's quaternion, and so
# on, so that the sweeps below read and write contiguous rows. The body velocities and
# the strains are double-buffered (the previous step's and this one's rows swap roles
# every step), which keeps the sweeps free of copies.
#
# Notes on what LLVM needs to vectorise a sweep (checked with its optimisation remarks):
# * the rows are addressed as ``work[row, j]``, never through row views made inside the
#   step loop: every numba array view costs an atomic reference-count update, which
#   dominated a step of a few dozen nodes;
# * it cannot tell that two rows of one array do not overlap, so it vectorises a loop
#   behind a run-time check of every pair of rows the loop writes and touches, and only
#   while there are at most ~128 such pairs (w written and r read rows need
#   w(w−1)/2 + w·r); the sweeps are cut to stay below that;
# * the index must be provably non-negative (numba wraps negative indices around); an
#   element sweep, which also reads node j + 1, therefore runs an unsigned index.

W_Q = 0  # 4 rows: quaternion (w, x, y, z)
W_R = 4  # 3 rows: position
W_X = 7  # 2 × 6 rows: body velocity (Ω, V) of the previous step and of this one
W_S = 19  # 2 × 6 rows: h ε of the previous step and of this one (element j in column j)
W_E = 31  # 6 rows: rhs of node j (times h w_j), then its b
W_RUN = 37  # 1 row: the last |δω|² (> 0) while the node's fixed point still runs, else 0
W_SIG = 38  # 6 rows: the element stresses, filtered in place ("lgvi-filtered" only)
WORK_ROWS = 44

#: The fixed-point sweeps over all free nodes stop once at most 1/FEW_RUNNING of them
#: still run; those are finished one by one.
FEW_RUNNING = 8


@helper
def relative_sweep(work, j):
    """``H_j⁻¹ H_{j+1}`` of element ``j`` from the rows of ``work``: quaternion (w ≥ 0)
    and translation."""
    k = j + np.uint64(1)
    qw, qx, qy, qz = work[W_Q, j], work[W_Q + 1, j], work[W_Q + 2, j], work[W_Q + 3, j]
    rw, rx, ry, rz = qconjmul_s(qw, qx, qy, qz, work[W_Q, k], work[W_Q + 1, k], work[W_Q + 2, k], work[W_Q + 3, k])
    if rw < 0.0:
        rw, rx, ry, rz = -rw, -rx, -ry, -rz
    p0, p1, p2 = qrotT_s(
        qw, qx, qy, qz, work[W_R, k] - work[W_R, j], work[W_R + 1, k] - work[W_R + 1, j], work[W_R + 2, k] - work[W_R + 2, j]
    )
    return rw, rx, ry, rz, p0, p1, p2


@helper
def strain_sweep(work, sn, n_el, strain_map):
    """``_discrete.element_strain`` of every element into rows ``sn … sn+5``."""
    for j in range(np.uint64(n_el)):
        rw, rx, ry, rz, p0, p1, p2 = relative_sweep(work, j)
        if strain_map == EXP:
            x = logrel_s(rw, rx, ry, rz, p0, p1, p2)
        elif strain_map == MEAN:  # ½(τ⁻¹ + log), docs/presets.md §7
            a = cayinv_s(rw, rx, ry, rz, p0, p1, p2)
            b = logrel_s(rw, rx, ry, rz, p0, p1, p2)
            x = (0.5 * (a[0] + b[0]), 0.5 * (a[1] + b[1]), 0.5 * (a[2] + b[2]),
                 0.5 * (a[3] + b[3]), 0.5 * (a[4] + b[4]), 0.5 * (a[5] + b[5]))  # fmt: skip
        else:
            x = cayinv_s(rw, rx, ry, rz, p0, p1, p2)
        work[sn, j] = x[0]
        work[sn + 1, j] = x[1]
        work[sn + 2, j] = x[2]
        work[sn + 3, j] = x[3]
        work[sn + 4, j] = x[4]
        work[sn + 5, j] = x[5]


@helper
def mean_pair_sweep(work, j, s0, s1, s2, s3, s4, s5):
    """``D(±hε_j)ᵀσ`` of the mean chart: the mean of the two charts' ``D`` pairs, each at
    its own coordinates (``_discrete.mean_pair``)."""
    rw, rx, ry, rz, p0, p1, p2 = relative_sweep(work, j)
    c = cayinv_s(rw, rx, ry, rz, p0, p1, p2)
    e = logrel_s(rw, rx, ry, rz, p0, p1, p2)
    fc, gc = dcayinvT_pair_s(c[0], c[1], c[2], c[3], c[4], c[5], s0, s1, s2, s3, s4, s5)
    fe, ge = dexpinvT_pair_s(e[0], e[1], e[2], e[3], e[4], e[5], s0, s1, s2, s3, s4, s5)
    return half_sum(fc, fe), half_sum(gc, ge)


@helper
def stress_sweep(work, sn, so, n_el, ch, ce, kv, ws):
    """``σ_j = C(ε_j − ε0) + η C (ε_j^n − ε_j^{n−1})/Δt`` of every element (strains
    ``h ε`` in rows ``sn …``, the previous ones in ``so …``) into rows ``ws …``; the
    arithmetic of ``_discrete.element_stress`` (the ``"mean4"`` sweep's, before its coupling)."""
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
def mean4_sweep(work, sn, so, n_el, ch, ce, kv, cpl):
    """Steps 1–2 with ``"mean4"``/``"mean6"`` (docs/theory.md §3.2.1): the mean-chart
    strains into rows ``sn …``, the stresses into ``W_SIG …``, plus the coupling
    ``c (2x_j − x_{j−1} − x_{j+1}) + l x_j`` of each bending strain (``cpl = (c₂, l₂, c₃,
    l₃)``), then the rhs into ``W_E …``."""
    strain_sweep(work, sn, n_el, MEAN)
    stress_sweep(work, sn, so, n_el, ch, ce, kv, W_SIG)
    couple_row(work[sn + 1], work[W_SIG + 1], n_el, cpl[0], cpl[1])
    couple_row(work[sn + 2], work[W_SIG + 2], n_el, cpl[2], cpl[3])
    rhs_sweep(work, sn, so, n_el, ch, ce, kv, MEAN4)


@helper
def rhs_sweep(work, sn, so, n_el, ch, ce, kv, strain_map):
    """``_discrete.element_stress`` of every element from its strain (rows ``sn …``;
    the previous strain in rows ``so …`` for Kelvin–Voigt; ``MEAN4``: the stresses of
    rows ``W_SIG …``), and the rhs
    ``D(hε_j)ᵀσ_j − D(−hε_{j−1})ᵀσ_{j−1}`` of every node into rows ``W_E …``: the
    ``D(−hε)ᵀσ`` of the element before is carried in registers, as in the fused pass (a
    first-order recurrence, which LLVM vectorises)."""
    g0 = g1 = g2 = g3 = g4 = g5 = 0.0
    for j in range(np.uint64(n_el)):
        x0, x1, x2 = work[sn, j], work[sn + 1, j], work[sn + 2, j]
        x3, x4, x5 = work[sn + 3, j], work[sn + 4, j], work[sn + 5, j]
        if strain_map == MEAN4:  # the coupled stresses, from mean4_sweep (also "mean6")
            s0, s1, s2 = work[W_SIG, j], work[W_SIG + 1, j], work[W_SIG + 2, j]
            s3, s4, s5 = work[W_SIG + 3, j], work[W_SIG + 4, j], work[W_SIG + 5, j]
        elif kv != 0.0:
            k1 = 1.0 + kv
            s0 = ch[0] * (k1 * x0 - kv * work[so, j]) - ce[0]
            s1 = ch[1] * (k1 * x1 - kv * work[so + 1, j]) - ce[1]
            s2 = ch[2] * (k1 * x2 - kv * work[so + 2, j]) - ce[2]
            s3 = ch[3] * (k1 * x3 - kv * work[so + 3, j]) - ce[3]
            s4 = ch[4] * (k1 * x4 - kv * work[so + 4, j]) - ce[4]
            s5 = ch[5] * (k1 * x5 - kv * work[so + 5, j]) - ce[5]
        else:
            s0 = ch[0] * x0 - ce[0]
            s1 = ch[1] * x1 - ce[1]
            s2 = ch[2] * x2 - ce[2]
            s3 = ch[3] * x3 - ce[3]
            s4 = ch[4] * x4 - ce[4]
            s5 = ch[5] * x5 - ce[5]
        if strain_map == EXP:
            f, g = dexpinvT_pair_s(x0, x1, x2, x3, x4, x5, s0, s1, s2, s3, s4, s5)
        elif strain_map == MEAN or strain_map == MEAN4:
            f, g = mean_pair_sweep(work, j, s0, s1, s2, s3, s4, s5)
        else:
            f, g = dcayinvT_pair_s(x0, x1, x2, x3, x4, x5, s0, s1, s2, s3, s4, s5)
        work[W_E, j] = f[0] - g0
        work[W_E + 1, j] = f[1] - g1
        work[W_E + 2, j] = f[2] - g2
        work[W_E + 3, j] = f[3] - g3
        work[W_E + 4, j] = f[4] - g4
        work[W_E + 5, j] = f[5] - g5
        g0, g1, g2, g3, g4, g5 = g
    work[W_E, n_el] = 0.0 - g0
    work[W_E + 1, n_el] = 0.0 - g1
    work[W_E + 2, n_el] = 0.0 - g2
    work[W_E + 3, n_el] = 0.0 - g3
    work[W_E + 4, n_el] = 0.0 - g4
    work[W_E + 5, n_el] = 0.0 - g5


@kernel
def element_sweep_other(work, sn, so, n_el, ch, ce, kv, strain_map, cpl):
    """§3 steps 1–2 of ``"lgvi"`` for every chart but Cayley (exp, mean, ``"mean4"``/``"mean6"``):
    the strains into rows ``sn …``, then stresses and rhs into ``W_E …``. One pair of
    loops per strain map, so its branches fold away and the loops vectorise (all but the
    exponential map's logarithm, which calls libm). A compiled function of its own, which
    :func:`lgvi_advance` calls once a step and compiles only for a scene on one of these
    charts (the Cayley sweep is inlined there)."""
    if strain_map == EXP:
        strain_sweep(work, sn, n_el, EXP)
        rhs_sweep(work, sn, so, n_el, ch, ce, kv, EXP)
    elif strain_map == MEAN:
        strain_sweep(work, sn, n_el, MEAN)
        rhs_sweep(work, sn, so, n_el, ch, ce, kv, MEAN)
    else:  # MEAN4, MEAN6
        mean4_sweep(work, sn, so, n_el, ch, ce, kv, cpl)


@helper
def filtered_sweep(work, sn, so, n_el, ch, ce, kv, strain_map, f_run, f_rows, f_lb, f_sep, f_x):
    """Steps 1–2 of ``"lgvi-filtered"`` (docs/theory.md §15) on the chart ``strain_map``
    (``CAYLEY`` or ``EXP``, a constant at the call): the strains into rows ``sn …``, their
    filtered stresses ``φ(Y)σ`` into ``W_SIG …`` (:func:`filter_stresses`), then the rhs
    from the filtered stresses into ``W_E …``."""
    strain_sweep(work, sn, n_el, strain_map)
    filter_stresses(work, sn, so, ch, ce, kv, np.int64(W_SIG), f_run, f_rows, f_lb, f_sep, f_x)
    force_sweep(work, sn, n_el, strain_map, W_SIG, W_E)


@kernel
def filter_stresses(work, sn, so, ch, ce, kv, ws, f_run, f_rows, f_lb, f_sep, f_x):
    """``_filtered_kernels.filter_solve`` as a compiled function of its own (rows ``sn``,
    ``so``, ``ws``: int64; ``ch``, ``ce``: 6-tuples): :func:`filtered_sweep` and
    ``filtered._filter_stresses`` (the planner's pilot) share one compilation of it (without
    FMA contraction: the planar twin's solve is the same arithmetic; contracting it measured
    nothing, docs/performance.md §9, session 11). With
    the floored filter's numerator (docs/theory.md §15.11) when ``f_lb`` carries it (its header
    ``[entries, elements, components]``): numba keys this module's cache on this file, not on
    ``_filtered_kernels.py``, so a change of the solve must touch this file too."""
    filter_solve(work, sn, so, ch, ce, kv, ws, f_run, f_rows, f_lb, f_sep, f_x)


@helper
def runaway(dt2, h2, w0, w1, w2, v0, v1, v2):
    """The runaway guard (also catches NaN): a step turns a section by a radian or
    moves it by an element length."""
    # ``&``, not ``and``: no branch, so that the sweeps stay branch-free
    return not ((dt2 * (w0 * w0 + w1 * w1 + w2 * w2) < 1.0) & (dt2 * (v0 * v0 + v1 * v1 + v2 * v2) < h2))


# ------------------------------------------------------------------ cold paths
# Separate kernels, not inlined: numba's compile time grows faster than the size of a
# function, and these run rarely or once per call.


@kernel
def load_state(q, r, xi, strain_prev, work):
    """Copy the state into the rows of ``work`` (both ξ buffers)."""
    n_el = q.shape[0] - 1
    for j in range(n_el + 1):
        for k in range(4):
            work[W_Q + k, j] = q[j, k]
        for k in range(3):
            work[W_R + k, j] = r[j, k]
        for k in range(6):
            work[W_X + k, j] = xi[j, k]
            work[W_X + 6 + k, j] = xi[j, k]
    for j in range(n_el):
        for k in range(6):
            work[W_S + k, j] = strain_prev[j, k]


@kernel
def store_state(work, xo, so, q, r, xi, strain_prev):
    """Copy the state back from the rows of ``work`` (ξ from rows ``xo …``, h ε from ``so …``)."""
    n_el = q.shape[0] - 1
    for j in range(n_el + 1):
        for k in range(4):
            q[j, k] = work[W_Q + k, j]
        for k in range(3):
            r[j, k] = work[W_R + k, j]
        for k in range(6):
            xi[j, k] = work[xo + k, j]
    for j in range(n_el):
        for k in range(6):
            strain_prev[j, k] = work[so + k, j]


@kernel
def gather_loads(
    work, node_force, step, signals, load_node, load_vec, load_chan,
    global_step, dt, ham_node, ham_w, ham_dir, ham_par, ham_state,
):  # fmt: skip
    """Add this step's sparse loads and hammer forces to ``node_force`` (spatial)."""
    add_sparse_loads(node_force, step, signals, load_node, load_vec, load_chan)
    for i in range(ham_node.shape[0]):
        a, b = ham_node[i, 0], ham_node[i, 1]
        hammer_wrench(
            node_force, i, global_step, dt, ham_node, ham_w, ham_dir, ham_par, ham_state,
            work[W_Q, a], work[W_Q + 1, a], work[W_Q + 2, a], work[W_Q + 3, a], work[W_R, a], work[W_R + 1, a], work[W_R + 2, a],
            work[W_Q, b], work[W_Q + 1, b], work[W_Q + 2, b], work[W_Q + 3, b], work[W_R, b], work[W_R + 1, b], work[W_R + 2, b],
        )  # fmt: skip


@kernel
def apply_loads(work, node_force, loaded, n_loaded):
    """Add the material load ``(Rᵀ M, Rᵀ F)`` of the spatial moment M and force F on each
    loaded node to its rhs (rows ``W_E …``)."""
    for i in range(n_loaded):
        j = loaded[i]
        qw, qx, qy, qz = work[W_Q, j], work[W_Q + 1, j], work[W_Q + 2, j], work[W_Q + 3, j]
        l0, l1, l2 = qrotT_s(qw, qx, qy, qz, node_force[j, 0], node_force[j, 1], node_force[j, 2])
        l3, l4, l5 = qrotT_s(qw, qx, qy, qz, node_force[j, 3], node_force[j, 4], node_force[j, 5])
        work[W_E, j] += l0
        work[W_E + 1, j] += l1
        work[W_E + 2, j] += l2
        work[W_E + 3, j] += l3
        work[W_E + 4, j] += l4
        work[W_E + 5, j] += l5


@kernel
def pinned_end(work, xn, j, dt, J, n_iter, dt2, h2):
    """Solve pinned node ``j`` (b in rows ``W_E …``) into rows ``xn …``; 1 if it ran away."""
    Jw0, Jw1, Jw2, rhoA = J[0], J[1], J[2], J[3]
    iJ0, iJ1, iJ2, irhoA = 1.0 / Jw0, 1.0 / Jw1, 1.0 / Jw2, 1.0 / rhoA
    b0, b1, b2 = work[W_E, j], work[W_E + 1, j], work[W_E + 2, j]
    w0, w1, w2, v0, v1, v2 = solve_node(
        b0, b1, b2, work[W_E + 3, j], work[W_E + 4, j], work[W_E + 5, j], dt, Jw0, Jw1, Jw2,
        iJ0, iJ1, iJ2, irhoA, b0 * iJ0, b1 * iJ1, b2 * iJ2, True, n_iter,
    )  # fmt: skip
    work[xn, j], work[xn + 1, j], work[xn + 2, j] = w0, w1, w2
    work[xn + 3, j], work[xn + 4, j], work[xn + 5, j] = v0, v1, v2
    return 1 if runaway(dt2, h2, w0, w1, w2, v0, v1, v2) else 0


@kernel
def finish_one_by_one(work, xn, lo_f, hi_f, n_more, dt, J):
    """The free nodes whose fixed point still runs (row ``W_RUN``), each finished on its
    own with at most ``n_more`` further iterations: the sweep's operations, node by node."""
    Jw0, Jw1, Jw2, rhoA = J[0], J[1], J[2], J[3]
    iJ0, iJ1, iJ2, irhoA = 1.0 / Jw0, 1.0 / Jw1, 1.0 / Jw2, 1.0 / rhoA
    a = 0.5 * dt
    for j in range(lo_f, hi_f):
        if work[W_RUN, j] != 0.0:
            b0, b1, b2 = work[W_E, j], work[W_E + 1, j], work[W_E + 2, j]
            b3, b4, b5 = work[W_E + 3, j], work[W_E + 4, j], work[W_E + 5, j]
            u0, u1, u2 = b3 * irhoA, b4 * irhoA, b5 * irhoA
            w0, w1, w2 = work[xn, j], work[xn + 1, j], work[xn + 2, j]
            dd_prev = work[W_RUN, j]
            for _ in range(n_more):
                v0, v1, v2 = cayley_solve_s(a, w0, w1, w2, u0, u1, u2)
                d0, d1, d2 = node_correction_s(
                    a, w0, w1, w2, v0, v1, v2, b0, b1, b2, b3, b4, b5, Jw0, Jw1, Jw2, iJ0, iJ1, iJ2, False
                )
                w0, w1, w2 = w0 - d0, w1 - d1, w2 - d2
                dd = d0 * d0 + d1 * d1 + d2 * d2
                if converged_s(dd, w0 * w0 + w1 * w1 + w2 * w2, dd_prev):
                    break
                dd_prev = dd
            work[xn, j] = w0
            work[xn + 1, j] = w1
            work[xn + 2, j] = w2


@kernel
def undo_after(work, stop, n_el, xo, xn, so, sn, kv):
    """A blow-up at node ``stop``: that node and those after it keep ξ^{n−1}, the elements
    after it their old strain."""
    for j in range(stop, n_el + 1):
        for k in range(6):
            work[xn + k, j] = work[xo + k, j]
    if kv != 0.0:
        for j in range(stop + 1, n_el):
            for k in range(6):
                work[sn + k, j] = work[so + k, j]


@helper
def node_sweeps(work, xo, xn, n_el, dt, h, inv_hw, J, end_c, drag, bc_left, bc_right, n_iter):
    """§3 steps 3–5 of one step, every node (:func:`lgvi_advance`): ``b`` from the rhs in
    rows ``W_E …``, the node solves into rows ``xn …``, the runaway guard, the moves.
    Returns ``(stop, bad)``: the nodes before ``stop`` moved; ``bad`` > 0 if a node ran
    away."""
    Jw0, Jw1, Jw2, rhoA = J[0], J[1], J[2], J[3]
    iJ0, iJ1, iJ2, irhoA = 1.0 / Jw0, 1.0 / Jw1, 1.0 / Jw2, 1.0 / rhoA
    ad = dt * drag
    ad0, ad1, ad2, ad3 = ad * Jw0, ad * Jw1, ad * Jw2, ad * rhoA
    h2 = h * h
    dt2 = dt * dt
    a = 0.5 * dt
    # the moving nodes are lo … hi−1; the free ones (the fixed-point sweep) lo_f … hi_f−1
    lo = 1 if bc_left == CLAMPED else 0
    hi = n_el if bc_right == CLAMPED else n_el + 1
    lo_f = 0 if bc_left == FREE else 1
    hi_f = n_el + 1 if bc_right == FREE else n_el
    # free ends with an offset centre of mass are solved on their own (offset_end)
    off_l = bc_left == FREE and end_c != 0.0
    off_r = bc_right == FREE and end_c != 0.0
    if off_l:
        lo_f = 1
    if off_r:
        hi_f = n_el
    # step 3's range, kept a select of literals (LLVM must see j ≥ 0 to vectorise)
    lo_b = 1 if bc_left == CLAMPED or off_l else 0
    hi_b = n_el if bc_right == CLAMPED or off_r else n_el + 1
    # 3. b = D(−Δt ξ^{n−1})ᵀ J ξ^{n−1} + Δt (rhs − α J ξ^{n−1}), into rows W_E …
    #    (an offset end: with 𝕁, in offset_end below)
    bad = 0
    for j, off, c in ((0, off_l, end_c), (n_el, off_r, -end_c)):  # one call site: one signature
        if off:
            bad += offset_end(work, xo, xn, j, c, dt, inv_hw[j], J, ad, n_iter, dt2, h2)
    for j in range(lo_b, hi_b):
        o0, o1, o2 = work[xo, j], work[xo + 1, j], work[xo + 2, j]
        u0, u1, u2 = work[xo + 3, j], work[xo + 4, j], work[xo + 5, j]
        p = dcayinvT_s(
            -dt * o0, -dt * o1, -dt * o2, -dt * u0, -dt * u1, -dt * u2,
            Jw0 * o0, Jw1 * o1, Jw2 * o2, rhoA * u0, rhoA * u1, rhoA * u2,
        )  # fmt: skip
        c = dt * inv_hw[j]
        work[W_E, j] = p[0] + c * work[W_E, j] - ad0 * o0
        work[W_E + 1, j] = p[1] + c * work[W_E + 1, j] - ad1 * o1
        work[W_E + 2, j] = p[2] + c * work[W_E + 2, j] - ad2 * o2
        work[W_E + 3, j] = p[3] + c * work[W_E + 3, j] - ad3 * u0
        work[W_E + 4, j] = p[4] + c * work[W_E + 4, j] - ad3 * u1
        work[W_E + 5, j] = p[5] + c * work[W_E + 5, j] - ad3 * u2
    # 4. the local solve into rows xn …: a pinned end on its own (angular rows
    #    only, v = 0) ...
    for j, code in ((0, bc_left), (n_el, bc_right)):
        if code == PINNED:
            bad += pinned_end(work, xn, j, dt, J, n_iter, dt2, h2)
    # ... and the free nodes all together, each stopping at its own round-off;
    # the first iteration starts from the guess ω = b_m / J
    running = 0
    for j in range(lo_f, hi_f):
        b0, b1, b2 = work[W_E, j], work[W_E + 1, j], work[W_E + 2, j]
        b3, b4, b5 = work[W_E + 3, j], work[W_E + 4, j], work[W_E + 5, j]
        w0, w1, w2 = b0 * iJ0, b1 * iJ1, b2 * iJ2
        v0, v1, v2 = cayley_solve_s(a, w0, w1, w2, b3 * irhoA, b4 * irhoA, b5 * irhoA)
        d0, d1, d2 = node_correction_s(
            a, w0, w1, w2, v0, v1, v2, b0, b1, b2, b3, b4, b5, Jw0, Jw1, Jw2, iJ0, iJ1, iJ2, False
        )
        n0, n1, n2 = w0 - d0, w1 - d1, w2 - d2
        work[xn, j] = n0
        work[xn + 1, j] = n1
        work[xn + 2, j] = n2
        dd = d0 * d0 + d1 * d1 + d2 * d2
        more = not converged_s(dd, n0 * n0 + n1 * n1 + n2 * n2, 0.0)
        work[W_RUN, j] = dd if more else 0.0  # (dd > 0 while it runs: the next test's |δω_prev|²)
        running += 1 if more else 0
    done = 1  # iterations made by every free node
    while done < n_iter and running > 0:
        if running * FEW_RUNNING <= hi_f - lo_f:
            # few nodes still run (often one that dithers at round-off until
            # n_iter): finish them one by one, no more sweeps over all nodes
            finish_one_by_one(work, xn, lo_f, hi_f, n_iter - done, dt, J)
            break
        done += 1
        running = 0
        for j in range(lo_f, hi_f):
            b0, b1, b2 = work[W_E, j], work[W_E + 1, j], work[W_E + 2, j]
            b3, b4, b5 = work[W_E + 3, j], work[W_E + 4, j], work[W_E + 5, j]
            w0, w1, w2 = work[xn, j], work[xn + 1, j], work[xn + 2, j]
            v0, v1, v2 = cayley_solve_s(a, w0, w1, w2, b3 * irhoA, b4 * irhoA, b5 * irhoA)
            d0, d1, d2 = node_correction_s(
                a, w0, w1, w2, v0, v1, v2, b0, b1, b2, b3, b4, b5, Jw0, Jw1, Jw2, iJ0, iJ1, iJ2, False
            )
            n0, n1, n2 = w0 - d0, w1 - d1, w2 - d2
            dd_prev = work[W_RUN, j]
            go = dd_prev != 0.0
            work[xn, j] = n0 if go else w0
            work[xn + 1, j] = n1 if go else w1
            work[xn + 2, j] = n2 if go else w2
            dd = d0 * d0 + d1 * d1 + d2 * d2
            more = go & (not converged_s(dd, n0 * n0 + n1 * n1 + n2 * n2, dd_prev))
            work[W_RUN, j] = dd if more else 0.0
            running += 1 if more else 0
    # the velocities from the final ω, and the runaway guard
    for j in range(lo_f, hi_f):
        w0, w1, w2 = work[xn, j], work[xn + 1, j], work[xn + 2, j]
        u0, u1, u2 = work[W_E + 3, j] * irhoA, work[W_E + 4, j] * irhoA, work[W_E + 5, j] * irhoA
        v0, v1, v2 = cayley_solve_s(a, w0, w1, w2, u0, u1, u2)
        work[xn + 3, j] = v0
        work[xn + 4, j] = v1
        work[xn + 5, j] = v2
        bad += 1 if runaway(dt2, h2, w0, w1, w2, v0, v1, v2) else 0
    stop = hi
    if bad:
        for j in range(lo, hi):
            if runaway(
                dt2, h2, work[xn, j], work[xn + 1, j], work[xn + 2, j], work[xn + 3, j], work[xn + 4, j], work[xn + 5, j]
            ):
                stop = j
                break
    # 5. H_j^{n+1} = H_j^n τ(Δt ξ_j^n), quaternion renormalised
    for j in range(lo, stop):
        w0, w1, w2 = work[xn, j], work[xn + 1, j], work[xn + 2, j]
        v0, v1, v2 = work[xn + 3, j], work[xn + 4, j], work[xn + 5, j]
        t = cay_s(dt * w0, dt * w1, dt * w2, dt * v0, dt * v1, dt * v2)
        qw, qx, qy, qz = work[W_Q, j], work[W_Q + 1, j], work[W_Q + 2, j], work[W_Q + 3, j]
        d0, d1, d2 = qrot_s(qw, qx, qy, qz, t[4], t[5], t[6])
        work[W_R, j] += d0
        work[W_R + 1, j] += d1
        work[W_R + 2, j] += d2
        nw, nx, ny, nz = qmul_s(qw, qx, qy, qz, t[0], t[1], t[2], t[3])
        # |q ⊗ t| = 1 up to round-off: one Newton step of 1/√n² keeps it there
        inv = 1.5 - 0.5 * (nw * nw + nx * nx + ny * ny + nz * nz)
        work[W_Q, j] = nw * inv
        work[W_Q + 1, j] = nx * inv
        work[W_Q + 2, j] = ny * inv
        work[W_Q + 3, j] = nz * inv
    return stop, bad


@kernel
def lgvi_advance(
    q, r, xi, strain_prev, node_force, node_loaded, work, loaded,
    n_steps, dt, h, inv_hw, J, end_c, C, eps0, kv_over_dt, drag, bc_left, bc_right, n_iter, chart, cpl,
    load_node, load_vec, load_chan, signals,
    step0, ham_node, ham_w, ham_dir, ham_par, ham_state,
    rec_node, rec_out, f_run, f_rows, f_lb, f_sep, f_x,
):  # fmt: skip
    """Advance the beam ``n_steps`` steps of size ``dt`` (docs/theory.md §3, "One step").

    The state is copied into component-major rows of ``work`` on entry and back on
    return. Each step is then a sequence of sweeps over all nodes, each a loop of
    independent iterations (SIMD code): the element strains; the stresses and the
    right-hand sides; the sparse loads; ``b``; the fixed-point iterations of all free
    nodes together, each node frozen once its own correction is at round-off (the sweep
    ends when no node runs, or after ``n_iter``); the velocities and the runaway guard;
    the moves. A pinned end is solved on its own by :func:`solve_node`. Every node sees
    exactly the operations, in the same order, of the fused single pass that preceded
    this kernel (node ``j`` solved and moved as soon as elements ``j−1`` and ``j`` were
    known), so the results are the same bit for bit, including a blow-up: the nodes
    before the failing one have moved, the elements up to it have their new strain, and
    the loads of the later nodes stay in ``node_force``.

    Compile time: numba prunes the tests ``chart is None``, ``cpl is not None`` and
    ``f_run is not None`` on a None argument before typing, so a scene compiles only its
    own sweep: the Cayley chart's inlined, the others' (:func:`element_sweep_other`) and
    the filter solve (:func:`filter_stresses`) kernels of their own, called once a step
    (docs/performance.md §7, session 7).

    Parameters
    ----------
    q, r, xi : (N+1, 4), (N+1, 3), (N+1, 6) float64, updated in place
        Quaternions, positions (m) and half-step body velocities (rad/s, m/s).
    strain_prev : (N, 6)
        ``h ε`` of the previous step (for the Kelvin–Voigt rate), updated in place.
    node_force : (N+1, 6)
        Scratch: spatial moment (N·m) and force (N) on each node (left zeroed).
    node_loaded : (N+1,) bool
        Scratch: which nodes carry a load.
    work : (WORK_ROWS, N+1) float64
        Scratch rows (see ``W_Q`` …).
    loaded : (N+1,) int64
        Scratch: the loaded nodes that move.
    dt, h : float
        Time step (s) and element length (m).
    inv_hw : (N+1,)
        ``1/(h w_j)`` (1/m).
    J : (6,)
        Diagonal inertia per length of every node about itself (``Beam.node_inertia``).
    end_c : float
        Centre-of-mass offset (m) of node 0 along e1 (node N: ``−end_c``): a free end
        with ``end_c ≠ 0`` is solved by :func:`offset_end`; 0 for point lumping.
    C, eps0 : (6,)
        Stiffness, stress-free strain.
    kv_over_dt : float
        Kelvin–Voigt time η divided by ``dt`` (§7).
    drag : float
        Air-drag rate α (1/s): the load ``−α J ξ^{n−1}``.
    bc_left, bc_right : int
        Boundary codes of node 0 and node N.
    n_iter : int
        Fixed-point iterations of the node solve (≥ 1).
    chart : None or int
        ``None`` for the Cayley strain map, else its code: 1 exponential, 2 mean, 3 mean4,
        4 mean6 (``_discrete.EXP`` …).
    cpl : (4,) tuple of float or None
        ``"lgvi"``: the ``"mean4"``/``"mean6"`` couplings ``(c₂, l₂, c₃, l₃)``
        (``_discrete.bending_couplings``; zeros for the other charts); ``None`` for
        ``"lgvi-filtered"``, which prunes the unfiltered sweep.
    load_node, load_vec, load_chan : (m,), (m, 6), (m,)
        Sparse loads: node ``load_node[i]`` receives the spatial wrench (moment N·m,
        force N) ``load_vec[i] * signals[load_chan[i], step]``.
    signals : (n_channels, ≥ n_steps)
        Load signals for these steps.
    step0 : int
        Global index of the first step of this call (hammer start times).
    ham_node, ham_w, ham_dir : (n_h, 2), (n_h, 2), (n_h, 3)
        Contact nodes, their weights and the direction of each hammer.
    ham_par, ham_state : (n_h, 7), (n_h, 3)
        Hammer parameters and state (``_excitation_kernels``), state updated in place.
    rec_node : (k,)
        Nodes whose state is recorded after every step.
    rec_out : (≥ n_steps, k, 13)
        Receives ``r (3), q (4), xi (6)`` of each recorded node.
    f_run, f_rows, f_lb, f_sep, f_x : (m, 5) int, (P/2,) int, (2 P (K+1) 16 + 2m,), (3, K, K, 2C), ((3K + P) 16,)
        The stress filter of ``"lgvi-filtered"`` (docs/theory.md §15,
        ``_filtered_kernels.filter_solve``); all ``None`` (``lgvi.NO_FILTER``) for ``"lgvi"``.

    Returns
    -------
    (step, node) : (int, int)
        ``(-1, -1)`` on success; else the step within this call and the node where the
        state left its finite range.
    """
    n_el = q.shape[0] - 1
    # C/h and C ε0 as tuples: no array is allocated inside the kernel
    ch = (C[0] / h, C[1] / h, C[2] / h, C[3] / h, C[4] / h, C[5] / h)
    ce = (C[0] * eps0[0], C[1] * eps0[1], C[2] * eps0[2], C[3] * eps0[3], C[4] * eps0[4], C[5] * eps0[5])
    has_loads = mark_loaded_nodes(node_loaded, load_node, ham_node)
    kv = kv_over_dt
    lo = 1 if bc_left == CLAMPED else 0
    hi = n_el if bc_right == CLAMPED else n_el + 1
    n_loaded = np.int64(0)
    if has_loads:
        for j in range(lo, hi):
            if node_loaded[j]:
                loaded[n_loaded] = j
                n_loaded += 1
    load_state(q, r, xi, strain_prev, work)
    # (typed int64, not literals, so the kernels they are passed to compile once)
    xo, xn = np.int64(W_X), np.int64(W_X + 6)  # rows of ξ^{n−1} and of ξ^n
    so, sn = np.int64(W_S), np.int64(W_S + 6)  # rows of h ε^{n−1} and of h ε^n
    fail_step, fail_node = -1, -1
    for step in range(n_steps):
        if has_loads:
            gather_loads(
                work, node_force, step, signals, load_node, load_vec, load_chan,
                step0 + step, dt, ham_node, ham_w, ham_dir, ham_par, ham_state,
            )  # fmt: skip
        # 1.–2. element strains and stresses from H^n, rhs_j h w_j of every node
        # (numba prunes an ``is None`` test only on a None-typed argument: each scheme
        # passes None for the other's sweep, ``cpl`` for "lgvi-filtered", ``f_run`` for "lgvi")
        if cpl is not None:  # "lgvi"
            if chart is None:  # Cayley: inlined, so that its loops vectorise with the rest
                strain_sweep(work, sn, n_el, CAYLEY)
                rhs_sweep(work, sn, so, n_el, ch, ce, kv, CAYLEY)
            else:
                element_sweep_other(work, sn, so, n_el, ch, ce, kv, chart, cpl)
        if f_run is not None:  # "lgvi-filtered": the stresses filtered first
            if chart is None:
                filtered_sweep(work, sn, so, n_el, ch, ce, kv, CAYLEY, f_run, f_rows, f_lb, f_sep, f_x)
            else:  # EXP, its only other chart
                filtered_sweep(work, sn, so, n_el, ch, ce, kv, EXP, f_run, f_rows, f_lb, f_sep, f_x)
        # ... plus the material load (Rᵀ M, Rᵀ F) of a spatial moment M and force F
        if n_loaded:
            apply_loads(work, node_force, loaded, n_loaded)
        # 3.–5. b, the node solves, the runaway guard and the moves
        stop, bad = node_sweeps(work, xo, xn, n_el, dt, h, inv_hw, J, end_c, drag, bc_left, bc_right, n_iter)
        # the loads of the nodes reached are used up
        last = stop if bad else n_el
        for i in range(n_loaded):
            j = loaded[i]
            if j <= last:
                for k in range(6):
                    node_force[j, k] = 0.0
        if bad:
            undo_after(work, stop, n_el, xo, xn, so, sn, kv)
        xo, xn = xn, xo
        if kv != 0.0:
            so, sn = sn, so
        if bad:
            fail_step, fail_node = step, stop
            break
        for k in range(rec_node.shape[0]):
            nd = rec_node[k]
            for c in range(3):
                rec_out[step, k, c] = work[W_R + c, nd]
            for c in range(4):
                rec_out[step, k, 3 + c] = work[W_Q + c, nd]
            for c in range(6):
                rec_out[step, k, 7 + c] = work[xo + c, nd]
    store_state(work, xo, so, q, r, xi, strain_prev)
    return fail_step, fail_node


#: :func:`lgvi_advance` of ``"lgvi-filtered"`` (``FilteredLieGroupScheme``): the same source,
#: compiled with FMA contraction (``_numba.CONTRACT``, docs/performance.md §9, session 11) —
#: its inlined sweeps (strains, forces, ``b``, the node solves, the moves) fuse multiply-adds;
#: the kernels it calls keep theirs (the filter solve, :func:`filter_stresses`, has none).
#: ``"lgvi"`` keeps :func:`lgvi_advance`, bit for bit; ``lgvi_advance`` with the filter's
#: arguments is the filtered step without contraction (the planar twin's arithmetic).
lgvi_filtered_advance = twin(lgvi_advance, "lgvi_filtered_advance")


@kernel
def lgvi_diagnostics(q, r, xi, dt, h, hw, J, end_c, C, eps0, strain_map, out):
    """Energy and spatial momentum of the state ``(H^{n+1}, ξ^n)`` (docs/theory.md §3).

    ``out[0]`` energy (J): ``Σ h w ½ ξᵀ𝕁ξ + Σ h ½ (ε−ε0)ᵀC(ε−ε0)`` (𝕁 of
    :func:`offset_momentum_s`, the end nodes' centre of mass at ``±end_c e1``);
    ``out[1:4]`` angular momentum about the origin (N·m·s) and ``out[4:7]`` linear
    momentum (N·s): ``Σ h w Ad*_{H^{n+1}⁻¹} D(−Δt ξ^n)ᵀ J ξ^n``, which equals the
    §3 form ``Σ h w Ad*_{H^n⁻¹} D(Δt ξ^n)ᵀ J ξ^n`` because ``H^{n+1} = H^n τ(Δt ξ^n)``.
    """
    for k in range(7):
        out[k] = 0.0
    n_el = q.shape[0] - 1
    for j in range(n_el):
        x = element_strain(q, r, j, strain_map)
        for k in range(6):
            e = x[k] / h - eps0[k]
            out[0] += 0.5 * h * C[k] * e * e
    if strain_map >= MEAN4:
        out[0] += mean4_energy(q, r, n_el, bending_couplings(strain_map, C, eps0, h), strain_map)
    for j in range(n_el + 1):
        o0, o1, o2, u0, u1, u2 = xi[j, 0], xi[j, 1], xi[j, 2], xi[j, 3], xi[j, 4], xi[j, 5]
        c = end_c if j == 0 else (-end_c if j == n_el else 0.0)
        m0, m1, m2, f0, f1, f2 = offset_momentum_s(J[0], J[1], J[2], J[3], c, o0, o1, o2, u0, u1, u2)
        out[0] += 0.5 * hw[j] * (m0 * o0 + m1 * o1 + m2 * o2 + f0 * u0 + f1 * u1 + f2 * u2)
        p = dcayinvT_s(-dt * o0, -dt * o1, -dt * o2, -dt * u0, -dt * u1, -dt * u2, m0, m1, m2, f0, f1, f2)
        add_spatial_momentum(out, hw[j], q, r, j, p[0], p[1], p[2], p[3], p[4], p[5])
