"""Numba kernels of the intrinsic (Lie-algebra) scheme, docs/theory.md §6.

Array-only. The state is one array ``Y (N+1, 12)``: row ``j`` holds the node velocity
``χ_j = (Ω, V)`` in columns 0–5 and the strain deviation ``ẽ_j = ε_j − ε_ref`` of
element ``j`` (between nodes ``j`` and ``j+1``) in columns 6–11; ``Y[N, 6:]`` is a
dummy kept at zero. Flattened, this is the node/element interleaved ordering
``χ_0, ẽ_0, χ_1, ẽ_1, …, χ_N`` that makes the linear operator block-banded.

Semi-discretisation (§6), with ``ε = ε_ref + ẽ``, ``σ = σ̄ + σ̃``, ``σ̄ = C(ε_ref − ε0)``
(the prestress of the rest state), ``χ̄_k = ½(χ_k + χ_{k+1})``:

    𝕁_j χ_j' = Σ_k ±σ_k/(h w_j) − Σ_k ad*_{ε_k} σ_k /(2 w_j) + ad*_{χ_j} 𝕁_j χ_j − α 𝕁_j χ_j + f_j
    ẽ_k'  = (χ_{k+1} − χ_k)/h + ad_{ε_k} χ̄_k

(the sums over the one or two elements at node j, ``+`` for the element on the right);
Kelvin–Voigt adds ``η C ẽ_k'`` to ``σ_k``. ``𝕁_j`` is the node's 6×6 inertia per length
(:meth:`Beam.node_mass_matrices` over ``h w_j``): ``diag(J)`` with ``J =
Beam.node_inertia``, but at a free end with ``"segment"`` lumping, whose centre of mass
sits at ``c e1`` (``c = ±Beam.end_offset_m``): ``𝕁 ξ = (J ω + ρA c e1×v, ρA (v + ω×c e1))``
(:func:`offset_momentum_k`, inverted in closed form by :func:`offset_solve_k`). A pinned
end (``v = 0``) turns about the node with ``J``; a clamped one does not move. The right-hand side splits into a linear
part (implicit), evaluated at ``Y``, and the quadratic rest (explicit), evaluated at
``Ys``; the kernel computes ``dt (Ã Y + B̃(Ys) + f0 + loads)`` in one pass.

Boundary codes: 0 free, 1 clamped (χ = 0), 2 pinned (V = 0).
"""
from __future__ import annotations

import math

from ..model._discrete import add_spatial_momentum
from ..audio._excitation_kernels import add_sparse_loads, hammer_wrench, mark_loaded_nodes
from .._numba import helper, kernel
from ..model.lie import cay_s, cross_s, qmul_s, qrot_s, qrotT_s

CLAMPED, PINNED = 1, 2


# The two products of the right-hand side are small compiled functions of their own
# (``kernel``, inlined by LLVM, not by numba's IR inliner): that keeps the compile
# time of the step kernel down at no cost in speed.
@kernel
def ad_s(a0, a1, a2, a3, a4, a5, b0, b1, b2, b3, b4, b5):
    """``ad_a b = (ω_a×ω_b, ω_a×v_b − ω_b×v_a)``."""
    return (
        a1 * b2 - a2 * b1,
        a2 * b0 - a0 * b2,
        a0 * b1 - a1 * b0,
        a1 * b5 - a2 * b4 - (b1 * a5 - b2 * a4),
        a2 * b3 - a0 * b5 - (b2 * a3 - b0 * a5),
        a0 * b4 - a1 * b3 - (b0 * a4 - b1 * a3),
    )


@kernel
def coad_k(w0, w1, w2, v0, v1, v2, m0, m1, m2, f0, f1, f2):
    """``ad*_(ω,v)(m, f) = (m×ω + f×v, f×ω)`` (as ``lie.coad_s``)."""
    return (
        m1 * w2 - m2 * w1 + f1 * v2 - f2 * v1,
        m2 * w0 - m0 * w2 + f2 * v0 - f0 * v2,
        m0 * w1 - m1 * w0 + f0 * v1 - f1 * v0,
        f1 * w2 - f2 * w1,
        f2 * w0 - f0 * w2,
        f0 * w1 - f1 * w0,
    )


@kernel
def offset_momentum_k(J0, J1, J2, J3, J4, J5, c, w0, w1, w2, v0, v1, v2):
    """``μ = 𝕁 ξ`` of a node whose centre of mass sits at ``c e1`` (``J`` about the
    node, ``J3 = J4 = J5 = ρA``): ``m = J ω + ρA c e1×v``, ``f = ρA (v + ω×c e1)``."""
    rc = J3 * c
    return J0 * w0, J1 * w1 - rc * v2, J2 * w2 + rc * v1, J3 * v0, J4 * v1 + rc * w2, J5 * v2 - rc * w1


@kernel
def offset_solve_k(J0, J1, J2, J3, J4, J5, c, m0, m1, m2, f0, f1, f2):
    """``ξ = 𝕁⁻¹ μ`` for :func:`offset_momentum_k`: ``J_c ω = m − c e1×f`` with ``J_c = J −
    ρA c²`` on the bending axes (the inertia about the centre of mass), then ``v =
    f/ρA − ω×c e1``."""
    rc = J3 * c
    w0 = m0 / J0
    w1 = (m1 + c * f2) / (J1 - rc * c)
    w2 = (m2 - c * f1) / (J2 - rc * c)
    return w0, w1, w2, f0 / J3, f1 / J4 - c * w2, f2 / J5 + c * w1


@kernel
def _rhs(Y, Ys, out, dt, h, iw, J, end_c, C, er, sb, drag, eta, bc_l, bc_r, f0, has_f0, nonlinear,
         node_force, node_loaded, has_loads, q):  # fmt: skip
    """``out = dt (Ã Y + B̃(Ys) + f0 + loads)`` (see module docstring), held rows zero.

    ``iw = 1/w_j``; ``J`` the diagonal node inertia (``Beam.node_inertia``), ``end_c``
    the centre-of-mass offset of node 0 along e1 (node N: ``−end_c``; used at free ends
    only, 0 for point lumping); ``er`` reference strain, ``sb`` rest stress σ̄; ``nonlinear`` False
    drops B̃ (then ``Ys`` is not read). Loads: ``node_force[j]`` spatial wrench (moment,
    force) of the loaded nodes, turned to the material frame with ``q[j]``.
    """
    n_el = Y.shape[0] - 1
    ih = 1.0 / h
    er0, er1, er2, er3, er4, er5 = er[0], er[1], er[2], er[3], er[4], er[5]
    sb0, sb1, sb2, sb3, sb4, sb5 = sb[0], sb[1], sb[2], sb[3], sb[4], sb[5]
    C0, C1, C2, C3, C4, C5 = C[0], C[1], C[2], C[3], C[4], C[5]
    for k in range(6):
        out[0, k] = 0.0
        out[n_el, 6 + k] = 0.0
    for k in range(n_el):
        a0, a1, a2, a3, a4, a5 = Y[k, 0], Y[k, 1], Y[k, 2], Y[k, 3], Y[k, 4], Y[k, 5]
        b0, b1, b2, b3, b4, b5 = Y[k + 1, 0], Y[k + 1, 1], Y[k + 1, 2], Y[k + 1, 3], Y[k + 1, 4], Y[k + 1, 5]
        e0, e1, e2, e3, e4, e5 = Y[k, 6], Y[k, 7], Y[k, 8], Y[k, 9], Y[k, 10], Y[k, 11]
        # linear strain rate (χ_{k+1} − χ_k)/h + ad_{ε_ref} χ̄
        t0, t1, t2, t3, t4, t5 = ad_s(er0, er1, er2, er3, er4, er5, 0.5 * (a0 + b0), 0.5 * (a1 + b1),
                                      0.5 * (a2 + b2), 0.5 * (a3 + b3), 0.5 * (a4 + b4), 0.5 * (a5 + b5))  # fmt: skip
        d0 = (b0 - a0) * ih + t0
        d1 = (b1 - a1) * ih + t1
        d2 = (b2 - a2) * ih + t2
        d3 = (b3 - a3) * ih + t3
        d4 = (b4 - a4) * ih + t4
        d5 = (b5 - a5) * ih + t5
        # linear stress C(ẽ + η ė_lin) and the prestress term ad*_ẽ σ̄
        S0 = C0 * (e0 + eta * d0)
        S1 = C1 * (e1 + eta * d1)
        S2 = C2 * (e2 + eta * d2)
        S3 = C3 * (e3 + eta * d3)
        S4 = C4 * (e4 + eta * d4)
        S5 = C5 * (e5 + eta * d5)
        p0, p1, p2, p3, p4, p5 = coad_k(e0, e1, e2, e3, e4, e5, sb0, sb1, sb2, sb3, sb4, sb5)
        if nonlinear:
            a0, a1, a2, a3, a4, a5 = Ys[k, 0], Ys[k, 1], Ys[k, 2], Ys[k, 3], Ys[k, 4], Ys[k, 5]
            b0, b1, b2, b3, b4, b5 = Ys[k + 1, 0], Ys[k + 1, 1], Ys[k + 1, 2], Ys[k + 1, 3], Ys[k + 1, 4], Ys[k + 1, 5]
            e0, e1, e2, e3, e4, e5 = Ys[k, 6], Ys[k, 7], Ys[k, 8], Ys[k, 9], Ys[k, 10], Ys[k, 11]
            c0, c1, c2 = 0.5 * (a0 + b0), 0.5 * (a1 + b1), 0.5 * (a2 + b2)
            c3, c4, c5 = 0.5 * (a3 + b3), 0.5 * (a4 + b4), 0.5 * (a5 + b5)
            # nonlinear strain rate −ad_χ̄ ẽ = ad_ẽ χ̄
            n0, n1, n2, n3, n4, n5 = ad_s(e0, e1, e2, e3, e4, e5, c0, c1, c2, c3, c4, c5)
            # stress of Ys: σ̃s = C(ẽs + η ės)
            if eta != 0.0:
                t0, t1, t2, t3, t4, t5 = ad_s(er0, er1, er2, er3, er4, er5, c0, c1, c2, c3, c4, c5)
                u0 = C0 * (e0 + eta * ((b0 - a0) * ih + t0 + n0))
                u1 = C1 * (e1 + eta * ((b1 - a1) * ih + t1 + n1))
                u2 = C2 * (e2 + eta * ((b2 - a2) * ih + t2 + n2))
                u3 = C3 * (e3 + eta * ((b3 - a3) * ih + t3 + n3))
                u4 = C4 * (e4 + eta * ((b4 - a4) * ih + t4 + n4))
                u5 = C5 * (e5 + eta * ((b5 - a5) * ih + t5 + n5))
                # the rate's nonlinear part enters the stress difference too
                S0 += eta * C0 * n0
                S1 += eta * C1 * n1
                S2 += eta * C2 * n2
                S3 += eta * C3 * n3
                S4 += eta * C4 * n4
                S5 += eta * C5 * n5
            else:
                u0, u1, u2, u3, u4, u5 = C0 * e0, C1 * e1, C2 * e2, C3 * e3, C4 * e4, C5 * e5
            g0, g1, g2, g3, g4, g5 = coad_k(e0, e1, e2, e3, e4, e5, u0, u1, u2, u3, u4, u5)
            p0 += g0
            p1 += g1
            p2 += g2
            p3 += g3
            p4 += g4
            p5 += g5
            out[k, 6] = dt * (d0 + n0)
            out[k, 7] = dt * (d1 + n1)
            out[k, 8] = dt * (d2 + n2)
            out[k, 9] = dt * (d3 + n3)
            out[k, 10] = dt * (d4 + n4)
            out[k, 11] = dt * (d5 + n5)
        else:
            out[k, 6] = dt * d0
            out[k, 7] = dt * d1
            out[k, 8] = dt * d2
            out[k, 9] = dt * d3
            out[k, 10] = dt * d4
            out[k, 11] = dt * d5
        q0, q1, q2, q3, q4, q5 = coad_k(er0, er1, er2, er3, er4, er5, S0, S1, S2, S3, S4, S5)
        # Q = ad*_ε σ (all but the constant ad*_{ε_ref} σ̄, which is in f0)
        p0 = 0.5 * (p0 + q0)
        p1 = 0.5 * (p1 + q1)
        p2 = 0.5 * (p2 + q2)
        p3 = 0.5 * (p3 + q3)
        p4 = 0.5 * (p4 + q4)
        p5 = 0.5 * (p5 + q5)
        S0 *= ih
        S1 *= ih
        S2 *= ih
        S3 *= ih
        S4 *= ih
        S5 *= ih
        wa, wb = iw[k], iw[k + 1]
        out[k, 0] += (S0 - p0) * wa
        out[k, 1] += (S1 - p1) * wa
        out[k, 2] += (S2 - p2) * wa
        out[k, 3] += (S3 - p3) * wa
        out[k, 4] += (S4 - p4) * wa
        out[k, 5] += (S5 - p5) * wa
        out[k + 1, 0] = -(S0 + p0) * wb
        out[k + 1, 1] = -(S1 + p1) * wb
        out[k + 1, 2] = -(S2 + p2) * wb
        out[k + 1, 3] = -(S3 + p3) * wb
        out[k + 1, 4] = -(S4 + p4) * wb
        out[k + 1, 5] = -(S5 + p5) * wb
    iJ0, iJ1, iJ2, iJ3, iJ4, iJ5 = 1.0 / J[0], 1.0 / J[1], 1.0 / J[2], 1.0 / J[3], 1.0 / J[4], 1.0 / J[5]
    # a free end with an offset centre of mass has the coupled 𝕁 (pinned: v = 0, J about the pin)
    c_l = end_c if bc_l == 0 else 0.0
    c_r = -end_c if bc_r == 0 else 0.0
    for j in range(n_el + 1):
        cj = c_l if j == 0 else (c_r if j == n_el else 0.0)
        x0, x1, x2, x3, x4, x5 = Y[j, 0], Y[j, 1], Y[j, 2], Y[j, 3], Y[j, 4], Y[j, 5]
        if cj != 0.0:
            u0, u1, u2, u3, u4, u5 = offset_momentum_k(J[0], J[1], J[2], J[3], J[4], J[5], cj, x0, x1, x2, x3, x4, x5)
            m0 = out[j, 0] - drag * u0
            m1 = out[j, 1] - drag * u1
            m2 = out[j, 2] - drag * u2
            m3 = out[j, 3] - drag * u3
            m4 = out[j, 4] - drag * u4
            m5 = out[j, 5] - drag * u5
        else:
            m0 = out[j, 0] - drag * J[0] * x0
            m1 = out[j, 1] - drag * J[1] * x1
            m2 = out[j, 2] - drag * J[2] * x2
            m3 = out[j, 3] - drag * J[3] * x3
            m4 = out[j, 4] - drag * J[4] * x4
            m5 = out[j, 5] - drag * J[5] * x5
        if nonlinear:
            x0, x1, x2, x3, x4, x5 = Ys[j, 0], Ys[j, 1], Ys[j, 2], Ys[j, 3], Ys[j, 4], Ys[j, 5]
            if cj != 0.0:
                u0, u1, u2, u3, u4, u5 = offset_momentum_k(J[0], J[1], J[2], J[3], J[4], J[5], cj,
                                                           x0, x1, x2, x3, x4, x5)  # fmt: skip
            else:
                u0, u1, u2, u3, u4, u5 = J[0] * x0, J[1] * x1, J[2] * x2, J[3] * x3, J[4] * x4, J[5] * x5
            g0, g1, g2, g3, g4, g5 = coad_k(x0, x1, x2, x3, x4, x5, u0, u1, u2, u3, u4, u5)
            m0 += g0
            m1 += g1
            m2 += g2
            m3 += g3
            m4 += g4
            m5 += g5
        if has_loads and node_loaded[j]:
            cl = 1.0 / h * iw[j]
            l0, l1, l2 = qrotT_s(q[j, 0], q[j, 1], q[j, 2], q[j, 3], node_force[j, 0], node_force[j, 1], node_force[j, 2])
            l3, l4, l5 = qrotT_s(q[j, 0], q[j, 1], q[j, 2], q[j, 3], node_force[j, 3], node_force[j, 4], node_force[j, 5])
            m0 += cl * l0
            m1 += cl * l1
            m2 += cl * l2
            m3 += cl * l3
            m4 += cl * l4
            m5 += cl * l5
        if cj != 0.0:
            m0, m1, m2, m3, m4, m5 = offset_solve_k(J[0], J[1], J[2], J[3], J[4], J[5], cj, m0, m1, m2, m3, m4, m5)
        else:
            m0 *= iJ0
            m1 *= iJ1
            m2 *= iJ2
            m3 *= iJ3
            m4 *= iJ4
            m5 *= iJ5
        if has_f0:
            m0 += f0[j, 0]
            m1 += f0[j, 1]
            m2 += f0[j, 2]
            m3 += f0[j, 3]
            m4 += f0[j, 4]
            m5 += f0[j, 5]
        out[j, 0] = dt * m0
        out[j, 1] = dt * m1
        out[j, 2] = dt * m2
        out[j, 3] = dt * m3
        out[j, 4] = dt * m4
        out[j, 5] = dt * m5
    _zero_held(out, bc_l, bc_r)


@helper
def _zero_held(out, bc_l, bc_r):
    """Zero the held velocity rows: all six at a clamped end, the linear three pinned."""
    n = out.shape[0] - 1
    for node, bc in ((0, bc_l), (n, bc_r)):
        if bc == CLAMPED:
            for k in range(6):
                out[node, k] = 0.0
        elif bc == PINNED:
            for k in range(3, 6):
                out[node, k] = 0.0


#: ``out = dt (Ã Y + B̃(Ys) + f0 + loads)`` for set-up code and tests.
intrinsic_rhs = _rhs


@helper
def _solve_one(x, s, n, kl, kd, ke, piv, c_idx, c_sc, lut, dinv, ipiv, w):
    """One banded block of ``_band_solve``."""
    for i in range(n):
        w[i] = x[c_idx[s + i]] * c_sc[s + i]
    # forward: L (with the row interchanges of dgbtrf if the block is pivoted)
    if piv:
        for j in range(n - 1):
            p = ipiv[s + j]
            bj = w[p]
            w[p] = w[j]
            w[j] = bj
            for i in range(1, min(kl, n - 1 - j) + 1):
                w[j + i] -= lut[s + j, kd + i] * bj
    else:
        for j in range(n - 1):
            bj = w[j]
            for i in range(1, min(kl, n - 1 - j) + 1):
                w[j + i] -= lut[s + j, kd + i] * bj
    # back: U x = b
    for j in range(n - 1, -1, -1):
        bj = w[j] * dinv[s + j]
        w[j] = bj
        for i in range(max(0, j - ke), j):
            w[i] -= lut[s + j, kd + i - j] * bj
    for i in range(n):
        x[c_idx[s + i]] = w[i] / c_sc[s + i]


@helper
def _solve_two(x, s1, s2, n, kl, kd, ke, piv, c_idx, c_sc, lut, dinv, ipiv, w1, w2):
    """Two banded blocks of the same shape in lockstep (twice the independent work per
    step of the serial substitution chains: about 1.5× faster than one after the other)."""
    for i in range(n):
        w1[i] = x[c_idx[s1 + i]] * c_sc[s1 + i]
        w2[i] = x[c_idx[s2 + i]] * c_sc[s2 + i]
    if piv:
        for j in range(n - 1):
            p = ipiv[s1 + j]
            b1 = w1[p]
            w1[p] = w1[j]
            w1[j] = b1
            p = ipiv[s2 + j]
            b2 = w2[p]
            w2[p] = w2[j]
            w2[j] = b2
            for i in range(1, min(kl, n - 1 - j) + 1):
                w1[j + i] -= lut[s1 + j, kd + i] * b1
                w2[j + i] -= lut[s2 + j, kd + i] * b2
    else:
        for j in range(n - 1):
            b1 = w1[j]
            b2 = w2[j]
            for i in range(1, min(kl, n - 1 - j) + 1):
                w1[j + i] -= lut[s1 + j, kd + i] * b1
                w2[j + i] -= lut[s2 + j, kd + i] * b2
    for j in range(n - 1, -1, -1):
        b1 = w1[j] * dinv[s1 + j]
        w1[j] = b1
        b2 = w2[j] * dinv[s2 + j]
        w2[j] = b2
        for i in range(max(0, j - ke), j):
            w1[i] -= lut[s1 + j, kd + i - j] * b1
            w2[i] -= lut[s2 + j, kd + i - j] * b2
    for i in range(n):
        x[c_idx[s1 + i]] = w1[i] / c_sc[s1 + i]
        x[c_idx[s2 + i]] = w2[i] / c_sc[s2 + i]


@kernel
def _band_solve(x, grp, c_start, c_n, c_kl, c_kd, c_ke, c_piv, c_idx, c_sc, lut, dinv, ipiv, work):
    """Solve ``M δ = x`` in place (``x`` flat, the interleaved unknowns).

    ``M`` is a direct sum of banded blocks (the components of the linear operator's
    graph, e.g. torsion / axial / two bending planes of a straight beam), factored in
    the energy scaling ``x̂ = c_sc x`` (``c_sc = √G``: there ``Ã`` is skew and ``M``
    normal, so well conditioned). Block ``c`` has ``c_n[c]`` unknowns
    ``x[c_idx[c_start[c] + i]]`` and LU factors transposed in ``lut[c_start[c] + j, :]``:
    the multipliers of column j at ``kd+1 … kd+kl``, ``U`` above the diagonal at
    ``kd−1 … kd−ke`` (``ke ≤ kd``: the farthest superdiagonal of U that is not zero),
    the inverse pivots in ``dinv``; ``c_piv[c]`` says whether the factors carry the
    row interchanges ``ipiv`` of LAPACK's ``dgbtrf`` (``kd = kl + ku``) or are a
    verified factorisation without pivoting (``kd = ku``). ``grp (g, 2)`` lists the
    blocks solved together (``grp[g, 1] = −1``: alone); ``work (2, n_max)`` is scratch.
    Unknowns outside every block (held ones) are left as they are (zero). No allocation.
    """
    for g in range(grp.shape[0]):
        a = grp[g, 0]
        b = grp[g, 1]
        if b < 0:
            _solve_one(x, c_start[a], c_n[a], c_kl[a], c_kd[a], c_ke[a], c_piv[a] != 0, c_idx, c_sc, lut, dinv,
                       ipiv, work[0])  # fmt: skip
        else:
            _solve_two(x, c_start[a], c_start[b], c_n[a], c_kl[a], c_kd[a], max(c_ke[a], c_ke[b]),
                       c_piv[a] != 0, c_idx, c_sc, lut, dinv, ipiv, work[0], work[1])  # fmt: skip


@kernel
def band_lu_nopivot(ab, kl, ku):
    """In-place LU without pivoting of a band matrix in LAPACK storage without the
    fill rows (``A[i, j]`` at ``ab[ku + i − j, j]``): multipliers below, U above."""
    n = ab.shape[1]
    for k in range(n):
        p = ab[ku, k]
        for i in range(k + 1, min(n, k + kl + 1)):
            m = ab[ku + i - k, k] / p
            ab[ku + i - k, k] = m
            for j in range(k + 1, min(n, k + ku + 1)):
                ab[ku + i - j, j] -= m * ab[ku + k - j, j]


band_solve = _band_solve


@kernel
def intrinsic_advance(
    Y, Yp, Ys, R, Rf, R2, R2f, q, r, track,
    n_steps, dt, h, iw, J, end_c, C, er, sb, drag, eta, bc_l, bc_r, f0, has_f0,
    time_map, midpoint_iters,
    grp, c_start, c_n, c_kl, c_kd, c_ke, c_piv, c_idx, c_sc, lut, dinv, ipiv, work,
    node_force, node_loaded,
    load_node, load_vec, load_chan, signals,
    step0, ham_node, ham_w, ham_dir, ham_par, ham_state,
    rec_node, rec_out,
):  # fmt: skip
    """Advance ``n_steps`` steps of the linearly implicit scheme (docs/theory.md §6).

    One step: ``Ys = (3Y − Yp)/2``; ``R = Δt(ÃY + B̃(Ys) + f0 + loads)``; for the
    (2,3) Padé map also ``R ← R − (Δt/10)ÃR + (Δt²/60)Ã²R``; then ``M δ = R`` with the
    factored ``M`` (CN: ``I − ΔtÃ/2``; (2,2): ``I − ΔtÃ/2 + Δt²Ã²/12``; (2,3):
    ``I − 3ΔtÃ/5 + 3Δt²Ã²/20 − Δt³Ã³/60``), and ``Y ← Y + δ``. With
    ``midpoint_iters = m > 0`` the step is repeated m times with ``B̃`` at the midpoint
    ``Y + δ/2`` of the last iterate (m → ∞ with CN: the implicit midpoint rule).
    The tracked nodes then move by ``H ← H τ(Δt ½(χⁿ + χⁿ⁺¹))`` (Cayley, quaternion
    renormalised).

    Parameters
    ----------
    Y, Yp : (N+1, 12)
        State ``(χ, ẽ)`` at steps n and n−1, updated in place.
    Ys, R, R2 : (N+1, 12)
        Scratch; ``Rf``, ``R2f`` flat views of ``R``, ``R2``.
    q, r : (N+1, 4), (N+1, 3)
        Configurations, updated only at the nodes listed in ``track``.
    J, end_c : (6,), float
        Diagonal node inertia per length (``Beam.node_inertia``) and the end nodes'
        centre-of-mass offset (see ``_rhs``).
    time_map : int
        0 Crank–Nicolson, 1 (2,2) Padé, 2 (2,3) Padé (selects the ``R`` polynomial).
    grp, c_start … work
        The factored matrix (see ``_band_solve``).
    node_force, node_loaded : (N+1, 6), (N+1,) bool
        Scratch for the spatial wrench of each loaded node (left zeroed).
    load_node, load_vec, load_chan, signals, step0, ham_* :
        As in the ``lgvi`` kernel: spatial wrenches ``load_vec[i] * signals[chan, step]``
        and hammers (contact point from the tracked positions).
    rec_node, rec_out :
        Recorded nodes and their rows ``r (3), q (4), χ (6)`` after every step.

    Returns
    -------
    (step, node) : ``(-1, -1)``, or the step within this call and the node where the
    state stopped being finite or ran away (a section turning by a radian or moving by
    an element length in one step, or an element turning by a radian or stretching or
    shearing by 100 %).
    """
    n_el = Y.shape[0] - 1
    n_ham = ham_node.shape[0]
    has_loads = mark_loaded_nodes(node_loaded, load_node, ham_node)
    h2 = h * h
    # run-time flags (a literal True/False would compile _rhs once per literal)
    on = n_steps >= 0
    off = not on
    for step in range(n_steps):
        add_sparse_loads(node_force, step, signals, load_node, load_vec, load_chan)
        for i in range(n_ham):
            a, b = ham_node[i, 0], ham_node[i, 1]
            hammer_wrench(
                node_force, i, step0 + step, dt, ham_node, ham_w, ham_dir, ham_par, ham_state,
                q[a, 0], q[a, 1], q[a, 2], q[a, 3], r[a, 0], r[a, 1], r[a, 2],
                q[b, 0], q[b, 1], q[b, 2], q[b, 3], r[b, 0], r[b, 1], r[b, 2],
            )  # fmt: skip
        for j in range(n_el + 1):
            for k in range(12):
                Ys[j, k] = 1.5 * Y[j, k] - 0.5 * Yp[j, k]
        for it in range(midpoint_iters + 1):
            if it > 0:
                for j in range(n_el + 1):
                    for k in range(12):
                        Ys[j, k] = Y[j, k] + 0.5 * R[j, k]
            _rhs(Y, Ys, R, dt, h, iw, J, end_c, C, er, sb, drag, eta, bc_l, bc_r, f0, has_f0, on,
                 node_force, node_loaded, has_loads, q)  # fmt: skip
            if time_map == 2:
                # R ← (I − Z/10 + Z²/60) R, Z = ΔtÃ (two applications of the linear part)
                _rhs(R, R, R2, dt, h, iw, J, end_c, C, er, sb, drag, eta, bc_l, bc_r, f0, off, off,
                     node_force, node_loaded, off, q)  # fmt: skip
                for j in range(n_el + 1):
                    for k in range(12):
                        Ys[j, k] = R2[j, k]
                _rhs(Ys, Ys, R2, dt, h, iw, J, end_c, C, er, sb, drag, eta, bc_l, bc_r, f0, off, off,
                     node_force, node_loaded, off, q)  # fmt: skip
                for j in range(n_el + 1):
                    for k in range(12):
                        R[j, k] += R2[j, k] * (1.0 / 60.0) - Ys[j, k] * 0.1
            _band_solve(Rf, grp, c_start, c_n, c_kl, c_kd, c_ke, c_piv, c_idx, c_sc, lut, dinv, ipiv, work)
        if has_loads:
            for j in range(n_el + 1):
                if node_loaded[j]:
                    for k in range(6):
                        node_force[j, k] = 0.0
        for j in range(n_el + 1):
            for k in range(12):
                Yp[j, k] = Y[j, k]
                Y[j, k] += R[j, k]
            w0, w1, w2, v0, v1, v2 = Y[j, 0], Y[j, 1], Y[j, 2], Y[j, 3], Y[j, 4], Y[j, 5]
            ok = dt * dt * (w0 * w0 + w1 * w1 + w2 * w2) < 1.0 and dt * dt * (v0 * v0 + v1 * v1 + v2 * v2) < h2
            if j < n_el:
                for k in range(6, 9):
                    if not abs(h * Y[j, k]) < 1.0:
                        ok = False
                for k in range(9, 12):
                    if not abs(Y[j, k]) < 1.0:
                        ok = False
            if not ok:
                return step, j
        for t in range(track.shape[0]):
            j = track[t]
            hd = 0.5 * dt
            tt = cay_s(hd * (Y[j, 0] + Yp[j, 0]), hd * (Y[j, 1] + Yp[j, 1]), hd * (Y[j, 2] + Yp[j, 2]),
                       hd * (Y[j, 3] + Yp[j, 3]), hd * (Y[j, 4] + Yp[j, 4]), hd * (Y[j, 5] + Yp[j, 5]))  # fmt: skip
            d0, d1, d2 = qrot_s(q[j, 0], q[j, 1], q[j, 2], q[j, 3], tt[4], tt[5], tt[6])
            r[j, 0] += d0
            r[j, 1] += d1
            r[j, 2] += d2
            nw, nx, ny, nz = qmul_s(q[j, 0], q[j, 1], q[j, 2], q[j, 3], tt[0], tt[1], tt[2], tt[3])
            inv = 1.5 - 0.5 * (nw * nw + nx * nx + ny * ny + nz * nz)
            q[j, 0] = nw * inv
            q[j, 1] = nx * inv
            q[j, 2] = ny * inv
            q[j, 3] = nz * inv
        for k in range(rec_node.shape[0]):
            nd = rec_node[k]
            for c3 in range(3):
                rec_out[step, k, c3] = r[nd, c3]
            for c4 in range(4):
                rec_out[step, k, 3 + c4] = q[nd, c4]
            for c6 in range(6):
                rec_out[step, k, 7 + c6] = Y[nd, c6]
    return -1, -1


@helper
def exp_s(w0, w1, w2, v0, v1, v2):
    """Group exponential of ``(ω, v)``: quaternion and translation (series near 0)."""
    t2 = w0 * w0 + w1 * w1 + w2 * w2
    th = math.sqrt(t2)
    if th < 1e-2:
        b = 0.5 - t2 / 24.0 * (1.0 - t2 / 30.0)  # (1 − cos θ)/θ²
        c = 1.0 / 6.0 - t2 / 120.0 * (1.0 - t2 / 42.0)  # (θ − sin θ)/θ³
        hs = 0.5 - t2 / 48.0 * (1.0 - t2 / 80.0)  # sin(θ/2)/θ
        qw = 1.0 - t2 / 8.0 * (1.0 - t2 / 48.0)
    else:
        s = math.sin(th)
        b = (1.0 - math.cos(th)) / t2
        c = (th - s) / (t2 * th)
        hs = math.sin(0.5 * th) / th
        qw = math.cos(0.5 * th)
    x0, x1, x2 = cross_s(w0, w1, w2, v0, v1, v2)
    y0, y1, y2 = cross_s(w0, w1, w2, x0, x1, x2)
    return qw, hs * w0, hs * w1, hs * w2, v0 + b * x0 + c * y0, v1 + b * x1 + c * y1, v2 + b * x2 + c * y2


@kernel
def reconstruct_chain(Y, er, h, strain_map, q0, r0, q, r):
    """Whole configuration from one node's ``H_0 = (q0, r0)`` and the strains:
    ``H_{j+1} = H_j τ(h ε_j)`` (Cayley) or ``exp(h ε_j)`` (``strain_map = 1``)."""
    n_el = Y.shape[0] - 1
    for k in range(4):
        q[0, k] = q0[k]
    for k in range(3):
        r[0, k] = r0[k]
    for j in range(n_el):
        x0 = h * (er[0] + Y[j, 6])
        x1 = h * (er[1] + Y[j, 7])
        x2 = h * (er[2] + Y[j, 8])
        x3 = h * (er[3] + Y[j, 9])
        x4 = h * (er[4] + Y[j, 10])
        x5 = h * (er[5] + Y[j, 11])
        if strain_map == 1:
            t = exp_s(x0, x1, x2, x3, x4, x5)
        else:
            t = cay_s(x0, x1, x2, x3, x4, x5)
        d0, d1, d2 = qrot_s(q[j, 0], q[j, 1], q[j, 2], q[j, 3], t[4], t[5], t[6])
        r[j + 1, 0] = r[j, 0] + d0
        r[j + 1, 1] = r[j, 1] + d1
        r[j + 1, 2] = r[j, 2] + d2
        nw, nx, ny, nz = qmul_s(q[j, 0], q[j, 1], q[j, 2], q[j, 3], t[0], t[1], t[2], t[3])
        inv = 1.0 / math.sqrt(nw * nw + nx * nx + ny * ny + nz * nz)
        q[j + 1, 0] = nw * inv
        q[j + 1, 1] = nx * inv
        q[j + 1, 2] = ny * inv
        q[j + 1, 3] = nz * inv


@kernel
def intrinsic_diagnostics(Y, q, r, hw, h, J, end_c, C, eb, out):
    """Energy ``Σ h w ½χᵀ𝕁χ + Σ h ½ eᵀCe`` (``e = ē + ẽ``, ē the rest strain less the
    stress-free one) into ``out[0]``; spatial momentum ``Σ h w Ad*_{H_j⁻¹} 𝕁 χ_j`` about
    the origin (angular ``out[1:4]``, linear ``out[4:7]``) from the configurations
    ``q, r`` of every node. ``𝕁`` of :func:`offset_momentum_k`, the end nodes' centre
    of mass at ``±end_c e1`` (at a held end ``v = 0``: the energy is that of ``J``)."""
    for k in range(7):
        out[k] = 0.0
    n_el = Y.shape[0] - 1
    for j in range(n_el):
        for k in range(6):
            e = eb[k] + Y[j, 6 + k]
            out[0] += 0.5 * h * C[k] * e * e
    for j in range(n_el + 1):
        cj = end_c if j == 0 else (-end_c if j == n_el else 0.0)
        if cj != 0.0:
            m0, m1, m2, f0, f1, f2 = offset_momentum_k(J[0], J[1], J[2], J[3], J[4], J[5], cj,
                                                       Y[j, 0], Y[j, 1], Y[j, 2], Y[j, 3], Y[j, 4], Y[j, 5])  # fmt: skip
        else:
            m0, m1, m2 = J[0] * Y[j, 0], J[1] * Y[j, 1], J[2] * Y[j, 2]
            f0, f1, f2 = J[3] * Y[j, 3], J[4] * Y[j, 4], J[5] * Y[j, 5]
        out[0] += 0.5 * hw[j] * (m0 * Y[j, 0] + m1 * Y[j, 1] + m2 * Y[j, 2] + f0 * Y[j, 3] + f1 * Y[j, 4] + f2 * Y[j, 5])
        add_spatial_momentum(out, hw[j], q, r, j, m0, m1, m2, f0, f1, f2)
