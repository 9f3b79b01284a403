"""Numba kernels of the planar (SE(2)) Lie-group variational integrator.

The 3D kernels of ``_lgvi_kernels`` restricted to motion in the x–y plane: the material
axis ``e3`` stays along the spatial ``z``, so a node is ``H = (R_z(θ), (x, y, 0))`` and
every twist and wrench has three live components,

* twist  ``ξ = (0, 0, ω, v1, v2, 0)``  → ``(ω, v1, v2)``,
* wrench ``μ = (0, 0, m3, f1, f2, 0)`` → ``(m, f1, f2)``.

A rotation is kept as its half-angle quaternion ``(w, z) = (cos θ/2, sin θ/2)`` (the 3D
quaternion is ``(w, 0, 0, z)``), which needs no trigonometry in the step.

Every helper below is the matching 3D helper of :mod:`reissner_audio.model.lie` with the
out-of-plane components set to zero and the vanishing products dropped, *keeping the
order of the surviving floating-point operations*. In IEEE arithmetic a product with
an exact zero is ±0 and adding ±0 to a number leaves it unchanged, so on planar
arguments each helper returns bit for bit what the 3D one returns (the tests check it).
The planar scheme therefore reproduces the 3D ``"lgvi"`` scheme on planar motion to
the last bit, with a third of the arithmetic.

Surviving terms (from ``lie.dcayinvT_s``, ``ω = (0,0,ω)``, ``v = (v1,v2,0)``,
``μ = (0,0,m,f1,f2,0)``):

* ``ω × m = 0`` and ``ω (ω·m) = (0, 0, ω² m)``;
* ``g = f + ½ ω × f = (f1 − ½ ω f2, f2 + ½ ω f1, 0)``;
* ``v × g = (0, 0, v1 g2 − v2 g1)``;

so ``D(x)ᵀ μ = (m + ¼ ω² m + ½ (v1 g2 − v2 g1), g1, g2)``. The Cayley map is the rotation
``tan(φ/2) = ω/2`` and the translation ``4/(4+ω²) (v + ½ ω e3 × v)`` (the ``¼ ω(ω·v)``
term vanishes); the exponential map's ``log``/``dexp⁻¹`` reduce the same way.

The step kernel :func:`planar_advance` applies these, node by node, in the same order
as the 3D kernel, but organises a step as sweeps over all nodes (element stresses,
right-hand sides, the fixed-point iterations of every node together, the moves) in
component-major arrays, so that each sweep is a loop of independent iterations that
LLVM vectorises; see its docstring.

Array-only: no presets, files or plotting. The kernels write into preallocated arrays
and allocate nothing. Boundary codes: 0 free, 1 clamped, 2 pinned.
"""
from __future__ import annotations

import math

import numpy as np

from .._numba import helper, kernel
from ..model._discrete import CAYLEY, CLAMPED, EXP, FREE, MEAN, MEAN4, PINNED, couple_row, coupling_energy_row, curvature_coupling
from ..audio._excitation_kernels import H_OFF_Y, hammer_force
from ._filtered_kernels import filter_solve
from ._lgvi_solve_kernels import converged_s
from ..model.lie import _BERNOULLI_OVER_FACTORIAL, qrot_s

# ------------------------------------------------------------- planar SE(2) algebra


@helper
def qmul_p(aw, az, bw, bz):
    """``a ⊗ b`` of two rotations about e3, as ``(w, z)`` (``lie.qmul_s``)."""
    return aw * bw - az * bz, aw * bz + az * bw


@helper
def qrot_p(qw, qz, v0, v1):
    """``R(q) v`` of an in-plane vector (``lie.qrot_s``)."""
    t0 = -(qz * v1) * 2.0
    t1 = (qz * v0) * 2.0
    return v0 + qw * t0 - qz * t1, v1 + qw * t1 + qz * t0


@helper
def qrotT_p(qw, qz, v0, v1):
    """``R(q)ᵀ v`` of an in-plane vector (``lie.qrotT_s``)."""
    return qrot_p(qw, -qz, v0, v1)


@helper
def cay_p(w, v0, v1):
    """Cayley map of the planar twist ``(ω, v1, v2)``: quaternion ``(w, z)`` and
    translation (``lie.cay_s``)."""
    ww = w * w
    s = 1.0 / math.sqrt(1.0 + 0.25 * ww)
    c = s * s  # = 4/(4+ω²)
    x0 = -(w * v1)
    x1 = w * v0
    return s, 0.5 * w * s, c * (v0 + 0.5 * x0), c * (v1 + 0.5 * x1)


@helper
def cayinv_p(qw, qz, p0, p1):
    """Inverse Cayley map of ``(R(q), p)``: ``ω = 2 q_z/q_w``, ``v = p − ½ ω e3×p``
    (``lie.cayinv_s``)."""
    inv = 2.0 / qw
    w = qz * inv
    c0 = -(w * p1)
    c1 = w * p0
    return w, p0 - 0.5 * c0, p1 - 0.5 * c1


@helper
def dcayinvT_p(w, v0, v1, m, f0, f1):
    """``D(x)ᵀ μ`` for a planar twist ``x = (ω, v)`` and wrench ``μ = (m, f)``
    (``lie.dcayinvT_s``): ``(m + ¼ω²m + ½(v × g)·e3, g)``, ``g = f + ½ ω e3×f``."""
    a0 = -(w * f1)
    a1 = w * f0
    g0 = f0 + 0.5 * a0
    g1 = f1 + 0.5 * a1
    wm = 0.25 * (w * m)
    c2 = v0 * g1 - v1 * g0
    return m + wm * w + 0.5 * c2, g0, g1


@helper
def dcayinvT_pair_p(w, v0, v1, m, f0, f1):
    """``D(x)ᵀ μ`` and ``D(−x)ᵀ μ`` together (``lie.dcayinvT_pair_s``)."""
    a0 = -(w * f1)
    a1 = w * f0
    c2 = v0 * f1 - v1 * f0
    d2 = v0 * a1 - v1 * a0
    wm = 0.25 * (w * m)
    e2 = m + wm * w + 0.25 * d2
    o2 = 0.5 * c2
    h0, h1 = 0.5 * a0, 0.5 * a1
    return (e2 + o2, f0 + h0, f1 + h1), (e2 - o2, f0 - h0, f1 - h1)


@helper
def coad_p(w, v0, v1, m, f0, f1):
    """``ad*_(ω,v)(m, f)`` on se(2)* (``lie.coad_s``): ``((f × v)·e3, f × ω e3)``."""
    return f0 * v1 - f1 * v0, f1 * w, -(f0 * w)


@helper
def dexpinvT_pair_p(w, v0, v1, m, f0, f1):
    """``(dexp⁻¹_{±x})ᵀ μ`` by the Bernoulli series (``lie.dexpinvT_pair_s``)."""
    a0, a1, a2 = coad_p(w, v0, v1, m, f0, f1)
    h0, h1, h2 = 0.5 * a0, 0.5 * a1, 0.5 * a2
    s0, s1, s2 = m, f0, f1
    for c in _BERNOULLI_OVER_FACTORIAL:
        a0, a1, a2 = coad_p(w, v0, v1, a0, a1, a2)
        s0 += c * a0
        s1 += c * a1
        s2 += c * a2
        a0, a1, a2 = coad_p(w, v0, v1, a0, a1, a2)
    return (s0 - h0, s1 - h1, s2 - h2), (s0 + h0, s1 + h1, s2 + h2)


@helper
def logrel_p(qw, qz, p0, p1):
    """Group logarithm of ``(R(q), p)``, ``q_w ≥ 0`` (``lie.logrel_s``)."""
    s = math.sqrt(qz * qz)
    if s < 1e-4:
        k = 2.0 / qw * (1.0 - s * s / (3.0 * qw * qw))
    else:
        k = 2.0 * math.atan2(s, qw) / s
    w = k * qz
    t2 = w * w
    if t2 < 1e-4:
        d = 1.0 / 12.0 + t2 / 720.0 + t2 * t2 / 30240.0
    else:
        half = 0.5 * math.sqrt(t2)
        d = (1.0 - half * math.cos(half) / math.sin(half)) / t2
    c0 = -(w * p1)
    c1 = w * p0
    e0 = -(w * c1)
    e1 = w * c0
    return w, p0 - 0.5 * c0 + d * e0, p1 - 0.5 * c1 + d * e1


@helper
def cayley_solve_p(a, w, u0, u1):
    """``(I + a ω̂)⁻¹ u`` for ``ω = ω e3`` and in-plane ``u`` (``_lgvi_kernels.cayley_solve_s``)."""
    c0 = -(w * u1)
    c1 = w * u0
    den = 1.0 / (1.0 + a * a * (w * w))
    return (u0 - a * c0) * den, (u1 - a * c1) * den


@helper
def solve_correction_p(a, w, u0, u1, b2, b3, b4, Jw2, iJ2):
    """One fixed-point correction ``δω`` of the node solve (``_lgvi_kernels.solve_node``):
    ``v = (I + ½Δt ω̂)⁻¹ b_f/ρA``, then the angular residual
    ``(m + a² ω(ω·m) + a v×b_f − b_m)/J``, ``m = J ω``, ``a = ½Δt``. A pinned node
    passes ``u = b_f = 0`` (so ``v = 0``)."""
    v0, v1 = cayley_solve_p(a, w, u0, u1)
    e2 = v0 * b4 - v1 * b3
    m2 = Jw2 * w
    wm = a * a * (w * m2)
    return (m2 + wm * w + a * e2 - b2) * iJ2


@helper
def solve_node_p(b2, b3, b4, dt, Jw2, iJ2, irhoA, pinned, n_iter):
    """Solve ``D(Δt ξ)ᵀ J ξ = b`` for the planar ``ξ = (ω, v1, v2)`` (``_lgvi_kernels.solve_node``
    with the first guess ``ω = b_m/J``): the same fixed point and stopping rule, the same
    operations. The kernel runs this sweep-wise over all nodes at once."""
    a = 0.5 * dt
    w = b2 * iJ2
    u0, u1 = b3 * irhoA, b4 * irhoA
    if pinned:
        u0 = u1 = b3 = b4 = 0.0
    dd_prev = 0.0
    for _ in range(n_iter):
        d = solve_correction_p(a, w, u0, u1, b2, b3, b4, Jw2, iJ2)
        w -= d
        if converged_s(d * d, w * w, dd_prev):
            break
        dd_prev = d * d
    v0, v1 = cayley_solve_p(a, w, u0, u1)
    return w, v0, v1


@kernel
def offset_end_p(xw, xv0, xv1, E2, E3, E4, j, c, dt, inv_hw_j, Jw2, rhoA, ad, n_iter, W, V0, V1, RUN):
    """A free end node with its centre of mass at ``c e1`` (``_lgvi_kernels.offset_end``
    and ``solve_offset_node`` on SE(2), the same operations): ``b`` with
    ``μ = (J ω + ρA c v2, ρA v1, ρA (v2 + c ω))``, then the fixed point over
    ``J_c = J − ρA c²``, into ``W[j], V0[j], V1[j]`` (``RUN[j] = 0``). Not inlined: it
    runs for two nodes a step, and inlined it kept LLVM from vectorising the sweeps."""
    o2, u0, u1 = xw[j], xv0[j], xv1[j]
    rc = rhoA * c
    m2 = Jw2 * o2 + rc * u1
    f0 = rhoA * u0
    f1 = rhoA * u1 + rc * o2
    p2, p3, p4 = dcayinvT_p(-dt * o2, -dt * u0, -dt * u1, m2, f0, f1)
    k = dt * inv_hw_j
    b2 = p2 + k * E2[j] - ad * m2
    b3 = p3 + k * E3[j] - ad * f0
    b4 = p4 + k * E4[j] - ad * f1
    a = 0.5 * dt
    irhoA = 1.0 / rhoA
    Jc2 = Jw2 - rc * c
    iJc2 = 1.0 / Jc2
    w = (b2 - c * b4) * iJc2
    dd_prev = 0.0
    for _ in range(n_iter):
        q0, q1 = cayley_solve_p(a, w, b3, b4)
        v0, v1 = q0 * irhoA, q1 * irhoA - c * w
        m2 = Jc2 * w + c * q1
        wm = a * a * (w * m2)
        e2 = v0 * b4 - v1 * b3
        d = (m2 + wm * w + a * e2 - b2) * iJc2
        w -= d
        if converged_s(d * d, w * w, dd_prev):
            break
        dd_prev = d * d
    q0, q1 = cayley_solve_p(a, w, b3, b4)
    W[j] = w
    V0[j] = q0 * irhoA
    V1[j] = q1 * irhoA - c * w
    RUN[j] = 0.0


# ------------------------------------------------------------- spatial discretisation
# Node arrays are component-major ("structure of arrays"): q[0] = w, q[1] = z, r[0] = x,
# r[1] = y, xi[0] = ω, xi[1] = v1, xi[2] = v2, each of length N+1, so that the sweeps
# below over the nodes compile to SIMD loops.


@helper
def relative_p(q, r, j):
    """``H_j⁻¹ H_{j+1}`` of element ``j``: rotation ``(w, z)`` with ``w ≥ 0``, translation."""
    rw, rz = qmul_p(q[0, j], -q[1, j], q[0, j + 1], q[1, j + 1])
    if rw < 0.0:
        rw, rz = -rw, -rz
    p0, p1 = qrotT_p(q[0, j], q[1, j], r[0, j + 1] - r[0, j], r[1, j + 1] - r[1, j])
    return rw, rz, p0, p1


@helper
def element_strain_p(q, r, j, strain_map):
    """``h ε_j = h (κ3, Γ1, Γ2)`` of element ``j`` (``_discrete.element_strain``)."""
    rw, rz, p0, p1 = relative_p(q, r, j)
    if strain_map == EXP:
        return logrel_p(rw, rz, p0, p1)
    if strain_map >= MEAN:  # ½(τ⁻¹ + log), docs/presets.md §7
        a = cayinv_p(rw, rz, p0, p1)
        b = logrel_p(rw, rz, p0, p1)
        return 0.5 * (a[0] + b[0]), 0.5 * (a[1] + b[1]), 0.5 * (a[2] + b[2])
    return cayinv_p(rw, rz, p0, p1)


@kernel
def element_strain_cold_p(q, r, j, strain_map):
    """:func:`element_strain_p` compiled once, as a function of its own, for the cold
    path below (diagnostics), instead of inlined into it."""
    return element_strain_p(q, r, j, strain_map)


@helper
def mean_pair_p(q, r, j, s0, s1, s2):
    """``D(±hε_j)ᵀσ`` of the mean chart (``_discrete.mean_pair`` on SE(2))."""
    c = element_strain_p(q, r, j, CAYLEY)
    e = element_strain_p(q, r, j, EXP)
    fc, gc = dcayinvT_pair_p(c[0], c[1], c[2], s0, s1, s2)
    fe, ge = dexpinvT_pair_p(e[0], e[1], e[2], s0, s1, s2)
    return ((0.5 * (fc[0] + fe[0]), 0.5 * (fc[1] + fe[1]), 0.5 * (fc[2] + fe[2])),
            (0.5 * (gc[0] + ge[0]), 0.5 * (gc[1] + ge[1]), 0.5 * (gc[2] + ge[2])))  # fmt: skip


@helper
def element_stress_p(q, r, strain_prev, j, Ch, Ce0, kv, strain_map):
    """``D(hε_j)ᵀσ_j`` and ``D(−hε_j)ᵀσ_j`` of element ``j`` (``_discrete.element_stress``)
    with the in-plane stiffness ``Ch = (E I3, E A, k G A)/h``, ``Ce0 = (C ε0)`` of those
    entries, Kelvin–Voigt ``kv = η/Δt`` (``strain_prev[:, j]`` updated when ``kv ≠ 0``)."""
    x0, x1, x2 = element_strain_p(q, r, j, strain_map)
    if kv != 0.0:
        k1 = 1.0 + kv
        s0 = Ch[0] * (k1 * x0 - kv * strain_prev[0, j]) - Ce0[0]
        s1 = Ch[1] * (k1 * x1 - kv * strain_prev[1, j]) - Ce0[1]
        s2 = Ch[2] * (k1 * x2 - kv * strain_prev[2, j]) - Ce0[2]
        strain_prev[0, j] = x0
        strain_prev[1, j] = x1
        strain_prev[2, j] = x2
    else:
        s0 = Ch[0] * x0 - Ce0[0]
        s1 = Ch[1] * x1 - Ce0[1]
        s2 = Ch[2] * x2 - Ce0[2]
    if strain_map == EXP:
        return dexpinvT_pair_p(x0, x1, x2, s0, s1, s2)
    if strain_map == MEAN:
        return mean_pair_p(q, r, j, s0, s1, s2)
    return dcayinvT_pair_p(x0, x1, x2, s0, s1, s2)


@helper
def store_pair(work, j, fg):
    f, g = fg
    work[W_F, j] = f[0]
    work[W_F + 1, j] = f[1]
    work[W_F + 2, j] = f[2]
    work[W_G, j] = g[0]
    work[W_G + 1, j] = g[1]
    work[W_G + 2, j] = g[2]


@helper
def mean4_sweep_p(q, r, strain_prev, work, n_el, Ch, Ce0, kv, cpl):  # cpl = (c₃, l₃)
    """§3 step 1 with ``"mean4"`` (docs/theory.md §3.2.1): the mean-chart strains into
    rows ``W_S …``, the stresses into ``W_T …`` plus the curvature coupling, then the
    ``D`` pairs into ``W_F``/``W_G`` (``_lgvi_kernels.mean4_sweep`` on SE(2))."""
    k1 = 1.0 + kv
    for j in range(n_el):
        x = element_strain_p(q, r, j, MEAN)
        for k in range(3):
            work[W_S + k, j] = x[k]
            work[W_T + k, j] = Ch[k] * (k1 * x[k] - kv * strain_prev[k, j]) - Ce0[k] if kv != 0.0 else Ch[k] * x[k] - Ce0[k]
    if kv != 0.0:
        for k in range(3):
            for j in range(n_el):
                strain_prev[k, j] = work[W_S + k, j]
    couple_row(work[W_S], work[W_T], n_el, cpl[0], cpl[1])
    for j in range(n_el):
        store_pair(work, j, mean_pair_p(q, r, j, work[W_T, j], work[W_T + 1, j], work[W_T + 2, j]))


@kernel
def element_sweep_other(q, r, strain_prev, work, n_el, Ch, Ce0, kv, strain_map, h):
    """:func:`cayley_sweep` for every other strain map (exp, mean, ``"mean4"``/``"mean6"``):
    a compiled function of its own that :func:`planar_advance` calls once a step (these
    loops do not vectorise) and compiles only for a scene that uses one of these charts,
    not inlined at numba's (costly) IR level."""
    if strain_map >= MEAN4:
        # the "mean4" coupling from the pretension T = EA − EA ε0 of the axial entries
        mean4_sweep_p(q, r, strain_prev, work, n_el, Ch, Ce0, kv, curvature_coupling(strain_map, Ch[1] * h - Ce0[1], h, Ch[0]))
        return
    for j in range(n_el):
        store_pair(work, j, element_stress_p(q, r, strain_prev, j, Ch, Ce0, kv, strain_map))


@helper
def cayley_sweep(q, r, strain_prev, work, n_el, Ch, Ce0, kv):
    """§3 step 1 for every element with the Cayley chart, into ``work[W_F:W_F+3]`` and
    ``work[W_G:W_G+3]``: :func:`element_stress_p` with ``strain_map = CAYLEY`` spelled
    out (the same operations), one loop per Kelvin–Voigt case so the loops vectorise."""
    if kv != 0.0:
        # three short sweeps (each vectorises; fused, the Kelvin–Voigt sweep did not):
        # the strains into rows W_S…, the stresses, then the strain history
        for j in range(n_el):
            rw, rz, p0, p1 = relative_p(q, r, j)
            x0, x1, x2 = cayinv_p(rw, rz, p0, p1)
            work[W_S, j] = x0
            work[W_S + 1, j] = x1
            work[W_S + 2, j] = x2
        k1 = 1.0 + kv
        for j in range(n_el):
            x0, x1, x2 = work[W_S, j], work[W_S + 1, j], work[W_S + 2, j]
            s0 = Ch[0] * (k1 * x0 - kv * strain_prev[0, j]) - Ce0[0]
            s1 = Ch[1] * (k1 * x1 - kv * strain_prev[1, j]) - Ce0[1]
            s2 = Ch[2] * (k1 * x2 - kv * strain_prev[2, j]) - Ce0[2]
            store_pair(work, j, dcayinvT_pair_p(x0, x1, x2, s0, s1, s2))
        for k in range(3):
            for j in range(n_el):
                strain_prev[k, j] = work[W_S + k, j]
    else:
        for j in range(n_el):
            rw, rz, p0, p1 = relative_p(q, r, j)
            x0, x1, x2 = cayinv_p(rw, rz, p0, p1)
            store_pair(work, j, dcayinvT_pair_p(x0, x1, x2, Ch[0] * x0 - Ce0[0], Ch[1] * x1 - Ce0[1], Ch[2] * x2 - Ce0[2]))


# rows of the work array (each of length N+1)
W_F, W_G, W_E, W_B, W_U, W_W, W_RUN, W_V, W_S, W_T, W_P = 0, 3, 6, 9, 12, 14, 15, 16, 18, 21, 24
WORK_ROWS = 27


@kernel
def filtered_sweep_p(q, r, strain_prev, work, n_el, Ch, Ce0, kv, strain_map, f_run, f_rows, f_lb, f_sep, f_x):
    """§3 step 1 of ``"lgvi-planar-filtered"`` (docs/theory.md §15.9): the strains ``hε``
    into rows ``W_S …`` (``strain_map`` None: Cayley, else the exponential map), their
    filtered stresses ``φ(Y)σ`` into ``W_T …`` (``_filtered_kernels.filter_solve`` with
    the in-plane factor ``f_run … f_x``; the previous strains of the Kelvin–Voigt rate in
    rows ``W_P …``; the floored filter's numerator on the in-plane rows when ``f_lb`` carries it,
    docs/theory.md §15.11), then ``D(±hε)ᵀσ̃`` into ``W_F``/``W_G``. Compiled only for a filtered
    scene (numba keys this cache on this file: a change of ``filter_solve`` or of its ``_numerator`` must touch it too)."""
    for j in range(n_el):
        rw, rz, p0, p1 = relative_p(q, r, j)
        if strain_map is None:
            x0, x1, x2 = cayinv_p(rw, rz, p0, p1)
        else:
            x0, x1, x2 = logrel_p(rw, rz, p0, p1)
        work[W_S, j] = x0
        work[W_S + 1, j] = x1
        work[W_S + 2, j] = x2
    if kv != 0.0:
        for k in range(3):
            for j in range(n_el):
                work[W_P + k, j] = strain_prev[k, j]
                strain_prev[k, j] = work[W_S + k, j]
    filter_solve(work, W_S, W_P, Ch, Ce0, kv, W_T, f_run, f_rows, f_lb, f_sep, f_x)
    for j in range(n_el):
        x0, x1, x2 = work[W_S, j], work[W_S + 1, j], work[W_S + 2, j]
        s0, s1, s2 = work[W_T, j], work[W_T + 1, j], work[W_T + 2, j]
        if strain_map is None:
            store_pair(work, j, dcayinvT_pair_p(x0, x1, x2, s0, s1, s2))
        else:
            store_pair(work, j, dexpinvT_pair_p(x0, x1, x2, s0, s1, s2))


# ------------------------------------------------------------------------ the step


@kernel
def planar_advance(
    q, r, xi, strain_prev, node_force, loaded, work,
    n_steps, dt, h, inv_hw, Jw2, rhoA, end_c, Ch, Ce0, kv_over_dt, drag, bc_left, bc_right, n_iter, chart, plain,
    load_node, load_vec, load_chan, signals,
    step0, ham_node, ham_w, ham_dir, ham_par, ham_state,
    rec_node, rec_out, f_run, f_rows, f_lb, f_sep, f_x,
):  # fmt: skip
    """Advance the planar beam ``n_steps`` steps (``_lgvi_kernels.lgvi_advance`` on SE(2)).

    The 3D kernel visits each node once per step and solves it as soon as its two
    elements are known; the node solve is a chain of dependent operations (a division
    and a dozen flops per iteration), so that loop runs at the latency of one node at a
    time. Here each step is a few sweeps over all nodes instead, each one a loop of
    independent iterations that the compiler turns into SIMD code: the element
    stresses; the right-hand sides and ``b``; the fixed-point iterations (all nodes
    together, each frozen once its own correction is at round-off); the velocities and
    the runaway guard; the moves. Every node still sees exactly the operations of the
    3D kernel, in the same order, so the results are bit for bit the same.

    Parameters
    ----------
    q, r, xi : (2, N+1), (2, N+1), (3, N+1) float64, updated in place
        Half-angle quaternions ``(w, z)``, positions ``(x, y)`` (m) and half-step body
        velocities ``(ω, v1, v2)`` (rad/s, m/s), component-major.
    strain_prev : (3, N)
        ``h ε`` of the previous step (Kelvin–Voigt rate), updated in place.
    node_force : (3, N+1)
        Scratch: spatial moment about z (N·m) and force x, y (N) (left zeroed).
    loaded : (m,) int64
        The distinct nodes that loads or hammers reach.
    work : (WORK_ROWS, N+1)
        Scratch.
    dt, h : float
        Time step (s), element length (m).
    inv_hw : (N+1,)
        ``1/(h w_j)``.
    Jw2, rhoA : float
        ``ρ I3`` (plus ``ρA h²/12`` for segment lumping) and ``ρ A`` per length.
    end_c : float
        Centre-of-mass offset (m) of node 0 along e1 (node N: ``−end_c``); a free end
        with ``end_c ≠ 0`` is solved by :func:`offset_end_p`.
    Ch, Ce0 : (3,)
        ``(C2, C3, C4)/h`` and ``(C ε0)`` of those entries.
    kv_over_dt, drag : float
        Kelvin–Voigt time over Δt, air-drag rate α (1/s).
    bc_left, bc_right, n_iter : int
    chart : None or int
        ``None`` for the Cayley strain map (its sweep inlined), else the strain-map code,
        swept by :func:`element_sweep_other`. numba prunes ``chart is None`` on a ``None``
        argument only: a Cayley scene never compiles the other charts, but a scene of
        another chart (an ``int``) compiles the Cayley sweep too, never run.
    plain : None or int
        ``0`` for ``"lgvi-planar"``; ``None`` for ``"lgvi-planar-filtered"``, whose scene then
        compiles neither unfiltered sweep (``f_run is not None`` is pruned only where
        ``f_run`` is ``None``: numba resolves no array argument to a constant).
    load_node, load_vec, load_chan : (m,), (m, 3), (m,)
        Sparse loads: in-plane spatial wrench ``(M_z, F_x, F_y)`` per unit signal.
    signals : (n_channels, ≥ n_steps)
    step0 : int
        Global index of the first step (hammer start times).
    ham_node, ham_w, ham_dir, ham_par, ham_state
        Hammers (directions in the plane; ``ham_dir[:, 2]`` is ignored).
    rec_node : (k,)
    rec_out : (≥ n_steps, k, 13)
        Receives the 3D layout ``r (x, y, 0), q (w, 0, 0, z), ξ (0, 0, ω, v1, v2, 0)``.
    f_run, f_rows, f_lb, f_sep, f_x : None or arrays
        ``None`` for ``"lgvi-planar"``; the in-plane stress filter of
        ``"lgvi-planar-filtered"`` (``filtered.factor_filter``, docs/theory.md §15.9),
        swept by :func:`filtered_sweep_p`. Pruned as ``chart``: neither scheme compiles
        the other's sweep (five arguments, not one tuple: a tuple's arrays are unboxed
        with a MemInfo each that the allocation check cannot tell from an allocation).

    Returns
    -------
    (step, node) : (int, int)
        ``(-1, -1)`` on success, else where the state left its finite range.
    """
    n_el = q.shape[1] - 1
    iJ2, irhoA = 1.0 / Jw2, 1.0 / rhoA
    n_loads = load_node.shape[0]
    n_ham = ham_node.shape[0]
    ad = dt * drag
    h2 = h * h
    a = 0.5 * dt
    dt2 = dt * dt
    # only the end nodes can be held: the moving nodes are lo … hi−1
    lo = 1 if bc_left == CLAMPED else 0
    hi = n_el if bc_right == CLAMPED else n_el + 1
    # ... of which the sweeps take lo_s … hi_s−1: free ends with an offset centre of
    # mass are solved on their own
    off_l = bc_left == FREE and end_c != 0.0
    off_r = bc_right == FREE and end_c != 0.0
    lo_s = 1 if bc_left == CLAMPED or off_l else 0  # (kept a literal 0/1: LLVM must see j ≥ 0)
    hi_s = n_el if bc_right == CLAMPED or off_r else n_el + 1
    qw, qz, rx, ry = q[0], q[1], r[0], r[1]
    xw, xv0, xv1 = xi[0], xi[1], xi[2]
    F2, F3, F4 = work[W_F], work[W_F + 1], work[W_F + 2]
    G2, G3, G4 = work[W_G], work[W_G + 1], work[W_G + 2]
    E2, E3, E4 = work[W_E], work[W_E + 1], work[W_E + 2]
    B2, B3, B4 = work[W_B], work[W_B + 1], work[W_B + 2]
    U0, U1 = work[W_U], work[W_U + 1]
    W, RUN = work[W_W], work[W_RUN]
    V0, V1 = work[W_V], work[W_V + 1]
    for step in range(n_steps):
        for i in range(n_loads):
            s = signals[load_chan[i], step]
            nd = load_node[i]
            for k in range(3):
                node_force[k, nd] += s * load_vec[i, k]
        for i in range(n_ham):
            ia, ib = ham_node[i, 0], ham_node[i, 1]
            dx, dy = ham_dir[i, 0], ham_dir[i, 1]
            surface = ham_w[i, 0] * (rx[ia] * dx + ry[ia] * dy) + ham_w[i, 1] * (rx[ib] * dx + ry[ib] * dy)
            # an in-plane offset r = (0, y, 0): the arm Σ w R r (as _excitation_kernels.hammer_wrench)
            oy = ham_par[i, H_OFF_Y]
            c0, c1 = 0.0, 0.0
            if oy != 0.0:
                a0, a1, _ = qrot_s(qw[ia], 0.0, 0.0, qz[ia], 0.0, oy, 0.0)
                b0, b1, _ = qrot_s(qw[ib], 0.0, 0.0, qz[ib], 0.0, oy, 0.0)
                c0, c1 = ham_w[i, 0] * a0 + ham_w[i, 1] * b0, ham_w[i, 0] * a1 + ham_w[i, 1] * b1
                surface += c0 * dx + c1 * dy
            f = hammer_force(ham_par, ham_state, i, step0 + step, surface, dt)
            if f != 0.0:
                for k in range(2):
                    node_force[1 + k, ia] += f * ham_w[i, 0] * ham_dir[i, k]
                    node_force[1 + k, ib] += f * ham_w[i, 1] * ham_dir[i, k]
                if oy != 0.0:  # the moment (R r) × F about e3
                    m = c0 * (f * dy) - c1 * (f * dx)
                    node_force[0, ia] += ham_w[i, 0] * m
                    node_force[0, ib] += ham_w[i, 1] * m
        # 1. element stresses from H^n (filtered: φ(Y)σ, docs/theory.md §15.9)
        if f_run is not None:  # pruned for "lgvi-planar" (f_run None)
            filtered_sweep_p(q, r, strain_prev, work, n_el, Ch, Ce0, kv_over_dt, chart, f_run, f_rows, f_lb, f_sep, f_x)
        if plain is not None:  # pruned for "lgvi-planar-filtered" (plain None)
            if chart is None:
                cayley_sweep(q, r, strain_prev, work, n_el, Ch, Ce0, kv_over_dt)
            else:
                element_sweep_other(q, r, strain_prev, work, n_el, Ch, Ce0, kv_over_dt, chart, h)
        # 2. rhs_j h w_j = D(hε_j)ᵀσ_j − D(−hε_{j−1})ᵀσ_{j−1} (a missing element: 0)
        E2[0] = F2[0] - 0.0
        E3[0] = F3[0] - 0.0
        E4[0] = F4[0] - 0.0
        for j in range(1, n_el):
            E2[j] = F2[j] - G2[j - 1]
            E3[j] = F3[j] - G3[j - 1]
            E4[j] = F4[j] - G4[j - 1]
        E2[n_el] = 0.0 - G2[n_el - 1]
        E3[n_el] = 0.0 - G3[n_el - 1]
        E4[n_el] = 0.0 - G4[n_el - 1]
        # ... plus the material load (Rᵀ M, Rᵀ F); a moment about e3 = z is frame-free
        for i in range(loaded.shape[0]):
            j = loaded[i]
            if lo <= j < hi:
                l3, l4 = qrotT_p(qw[j], qz[j], node_force[1, j], node_force[2, j])
                E2[j] += node_force[0, j]
                E3[j] += l3
                E4[j] += l4
            for k in range(3):
                node_force[k, j] = 0.0
        # 3. b = D(−Δt ξ^{n−1})ᵀ J ξ^{n−1} + Δt (rhs − α J ξ^{n−1}); first guess ω = b_m/J
        #    (an offset end: b with 𝕁 and its whole solve, offset_end_p)
        for j, off, c in ((0, off_l, end_c), (n_el, off_r, -end_c)):  # one call site: one signature
            if off:
                offset_end_p(xw, xv0, xv1, E2, E3, E4, j, c, dt, inv_hw[j], Jw2, rhoA, ad, n_iter, W, V0, V1, RUN)
        for j in range(lo_s, hi_s):
            o2, u0, u1 = xw[j], xv0[j], xv1[j]
            p2, p3, p4 = dcayinvT_p(-dt * o2, -dt * u0, -dt * u1, Jw2 * o2, rhoA * u0, rhoA * u1)
            c = dt * inv_hw[j]
            b2 = p2 + c * E2[j] - ad * Jw2 * o2
            b3 = p3 + c * E3[j] - ad * rhoA * u0
            b4 = p4 + c * E4[j] - ad * rhoA * u1
            B2[j] = b2
            B3[j] = b3
            B4[j] = b4
            U0[j] = b3 * irhoA
            U1[j] = b4 * irhoA
            W[j] = b2 * iJ2
            RUN[j] = -1.0  # running, no correction yet (then the last |δω|², _lgvi_solve_kernels.converged_s)
        # a pinned end solves the angular row only: v = 0
        for j, code in ((0, bc_left), (n_el, bc_right)):
            if code == PINNED:
                U0[j] = U1[j] = B3[j] = B4[j] = 0.0
        # 4. the fixed point of every node, each stopping at its own round-off
        for _ in range(n_iter):
            running = 0
            for j in range(lo_s, hi_s):
                w = W[j]
                d = solve_correction_p(a, w, U0[j], U1[j], B2[j], B3[j], B4[j], Jw2, iJ2)
                wn = w - d
                go = RUN[j] != 0.0
                W[j] = wn if go else w
                more = go and not converged_s(d * d, wn * wn, max(RUN[j], 0.0))
                RUN[j] = d * d if more else 0.0
                running += 1 if more else 0
            if running == 0:
                break
        # the velocities, and the runaway guard (also catches NaN): no step turns a
        # section by a radian or moves it by an element length
        bad = 0
        for j in range(lo_s, hi_s):
            w = W[j]
            v0, v1 = cayley_solve_p(a, w, U0[j], U1[j])
            V0[j] = v0
            V1[j] = v1
            ok = dt2 * (w * w) < 1.0 and dt2 * (v0 * v0 + v1 * v1) < h2
            bad += 0 if ok else 1
        for j, off in ((0, off_l), (n_el, off_r)):  # an offset end: V is set already
            if off and not (dt2 * (W[j] * W[j]) < 1.0 and dt2 * (V0[j] * V0[j] + V1[j] * V1[j]) < h2):
                bad += 1
        stop = hi
        if bad:
            for j in range(lo, hi):
                w, v0, v1 = W[j], V0[j], V1[j]
                if not (dt2 * (w * w) < 1.0 and dt2 * (v0 * v0 + v1 * v1) < h2):
                    stop = j
                    break
        # 5. H_j^{n+1} = H_j^n τ(Δt ξ_j^n), quaternion renormalised (one Newton step)
        for j in range(lo, stop):
            w, v0, v1 = W[j], V0[j], V1[j]
            xw[j] = w
            xv0[j] = v0
            xv1[j] = v1
            tw, tz, t4, t5 = cay_p(dt * w, dt * v0, dt * v1)
            d0, d1 = qrot_p(qw[j], qz[j], t4, t5)
            rx[j] += d0
            ry[j] += d1
            nw, nz = qmul_p(qw[j], qz[j], tw, tz)
            inv = 1.5 - 0.5 * (nw * nw + nz * nz)
            qw[j] = nw * inv
            qz[j] = nz * inv
        if bad:
            return step, stop
        for k in range(rec_node.shape[0]):
            nd = rec_node[k]
            row = rec_out[step, k]
            row[0] = rx[nd]
            row[1] = ry[nd]
            row[2] = 0.0
            row[3] = qw[nd]
            row[4] = 0.0
            row[5] = 0.0
            row[6] = qz[nd]
            row[7] = 0.0
            row[8] = 0.0
            row[9] = xw[nd]
            row[10] = xv0[nd]
            row[11] = xv1[nd]
            row[12] = 0.0
    return -1, -1


@helper
def planar_elastic_energy(q, r, h, C, eps0, strain_map, out):
    """``out[0] +=`` the elastic energy (J) of the configuration (:func:`planar_diagnostics`)."""
    n_el = q.shape[1] - 1
    for j in range(n_el):
        x = element_strain_cold_p(q, r, j, strain_map)
        for k in range(3):
            e = x[k] / h - eps0[2 + k]
            out[0] += 0.5 * h * C[2 + k] * e * e
    if strain_map >= MEAN4:
        x = np.empty(n_el)
        for j in range(n_el):
            x[j] = element_strain_cold_p(q, r, j, strain_map)[0]  # (≥ MEAN4: the mean chart)
        c, l = curvature_coupling(strain_map, C[3] * (1.0 - eps0[3]), h, C[2] / h)
        out[0] += coupling_energy_row(x, n_el, c, l)


@kernel
def planar_diagnostics(q, r, xi, dt, h, hw, J, end_c, C, eps0, strain_map, out):
    """Energy and spatial momentum (``_lgvi_kernels.lgvi_diagnostics`` on SE(2)).

    ``out`` has the 3D layout: ``out[0]`` energy (J), ``out[1:4]`` angular momentum
    ``(0, 0, L_z)``, ``out[4:7]`` linear momentum ``(p_x, p_y, 0)``. ``J, C, eps0`` are
    the full 6-vectors of the beam. ``strain_map = None``: the momenta only (``out[0]``
    then holds the kinetic energy; numba prunes the elastic part).
    """
    for k in range(7):
        out[k] = 0.0
    n_el = q.shape[1] - 1
    if strain_map is not None:
        planar_elastic_energy(q, r, h, C, eps0, strain_map, out)
    for j in range(n_el + 1):
        o2, u0, u1 = xi[0, j], xi[1, j], xi[2, j]
        c = end_c if j == 0 else (-end_c if j == n_el else 0.0)
        rc = J[3] * c
        m2 = J[2] * o2 + rc * u1
        f0, f1 = J[3] * u0, J[4] * u1 + rc * o2
        out[0] += 0.5 * hw[j] * (m2 * o2 + f0 * u0 + f1 * u1)
        p2, p3, p4 = dcayinvT_p(-dt * o2, -dt * u0, -dt * u1, m2, f0, f1)
        l0, l1 = qrot_p(q[0, j], q[1, j], p3, p4)
        c2 = r[0, j] * l1 - r[1, j] * l0
        out[3] += hw[j] * (p2 + c2)
        out[4] += hw[j] * l0
        out[5] += hw[j] * l1
