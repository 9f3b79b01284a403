"""Kernels of the spatial discretisation shared by every scheme (docs/theory.md §3).

Discrete strain of an element from its two node configurations, its stress and the
elastic node forces. Array-only numba code; the time schemes and the linearised model
both call these, so they see one and the same discrete beam.
"""
from __future__ import annotations

import numpy as np

from .._numba import helper, kernel
from .lie import cayinv_s, cross_s, dcayinvT_pair_s, dexpinvT_pair_s, logrel_s, qconjmul_s, qrot_s, qrotT_s

FREE, CLAMPED, PINNED = 0, 1, 2
# strain maps (docs/theory.md §3.2): codes ≥ MEAN read the mean chart, codes ≥ MEAN4 add
# the curvature coupling of §3.2.1 (MEAN6 also retunes it and the lumping, §3.2.2)
CAYLEY, EXP, MEAN, MEAN4, MEAN6 = 0, 1, 2, 3, 4


@helper
def add_spatial_momentum(out, w, q, r, j, m0, m1, m2, f0, f1, f2):
    """``out[1:7] += w · Ad*_{H_j⁻¹} (m, f)``: a body momentum ``(m, f)`` of node ``j``
    seen from the origin, angular ``R m + r × R f`` (N·m·s), linear ``R f`` (N·s)
    (docs/theory.md §3, the discrete momentum)."""
    a0, a1, a2 = qrot_s(q[j, 0], q[j, 1], q[j, 2], q[j, 3], m0, m1, m2)
    l0, l1, l2 = qrot_s(q[j, 0], q[j, 1], q[j, 2], q[j, 3], f0, f1, f2)
    c0, c1, c2 = cross_s(r[j, 0], r[j, 1], r[j, 2], l0, l1, l2)
    out[1] += w * (a0 + c0)
    out[2] += w * (a1 + c1)
    out[3] += w * (a2 + c2)
    out[4] += w * l0
    out[5] += w * l1
    out[6] += w * l2


@helper
def relative(q, r, j):
    """``H_j⁻¹ H_{j+1}`` of element ``j``: quaternion (``w ≥ 0``) and translation."""
    rw, rx, ry, rz = qconjmul_s(q[j, 0], q[j, 1], q[j, 2], q[j, 3], q[j + 1, 0], q[j + 1, 1], q[j + 1, 2], q[j + 1, 3])
    if rw < 0.0:
        rw, rx, ry, rz = -rw, -rx, -ry, -rz
    p0, p1, p2 = qrotT_s(
        q[j, 0], q[j, 1], q[j, 2], q[j, 3], r[j + 1, 0] - r[j, 0], r[j + 1, 1] - r[j, 1], r[j + 1, 2] - r[j, 2]
    )
    return rw, rx, ry, rz, p0, p1, p2


# ``element_strain`` and ``element_stress`` serve the cold paths only (rest strains, the
# linear model, diagnostics; the step kernels have their own sweeps): compiled functions
# of their own (``kernel``), not inlined at numba's IR level, which cost seconds of
# compile time in every kernel that calls them.
@kernel
def element_strain(q, r, j, strain_map):
    """Local coordinates ``x = h ε_j`` of element ``j``: ``τ⁻¹(H_j⁻¹ H_{j+1})`` (Cayley)
    or ``log(H_j⁻¹ H_{j+1})`` (exp), docs/theory.md §3 "Strain map"."""
    rw, rx, ry, rz, p0, p1, p2 = relative(q, r, j)
    if strain_map == EXP:
        return logrel_s(rw, rx, ry, rz, p0, p1, p2)
    if strain_map >= MEAN:  # ½(τ⁻¹ + log): cancels the pretension's O(h²)
        a = cayinv_s(rw, rx, ry, rz, p0, p1, p2)
        b = logrel_s(rw, rx, ry, rz, p0, p1, p2)
        return (0.5 * (a[0] + b[0]), 0.5 * (a[1] + b[1]), 0.5 * (a[2] + b[2]),
                0.5 * (a[3] + b[3]), 0.5 * (a[4] + b[4]), 0.5 * (a[5] + b[5]))  # fmt: skip
    return cayinv_s(rw, rx, ry, rz, p0, p1, p2)


@kernel
def compute_strains(q, r, strain_map, out):
    """Write ``h ε_j`` of every element into ``out[N, 6]``."""
    for j in range(out.shape[0]):
        x = element_strain(q, r, j, strain_map)
        for k in range(6):
            out[j, k] = x[k]


@kernel
def chart_strains(q, r, j):
    """:func:`element_strain` of element ``j`` in the Cayley and in the exp chart (the
    mean chart's two parts), from one relative transform: one compiled signature, where
    ``element_strain`` called with the constants ``CAYLEY`` and ``EXP`` compiles one per
    literal (~1 CPU s each)."""
    rw, rx, ry, rz, p0, p1, p2 = relative(q, r, j)
    return cayinv_s(rw, rx, ry, rz, p0, p1, p2), logrel_s(rw, rx, ry, rz, p0, p1, p2)


@helper
def mean_pair(q, r, j, s0, s1, s2, s3, s4, s5):
    """``D(hε_j)ᵀσ`` and ``D(−hε_j)ᵀσ`` of the mean chart: the chart is linear in its
    two parts, so is its derivative (the mean of the two charts' pairs, each at its own
    coordinates)."""
    c, e = chart_strains(q, r, j)
    fc, gc = dcayinvT_pair_s(c[0], c[1], c[2], c[3], c[4], c[5], s0, s1, s2, s3, s4, s5)
    fe, ge = dexpinvT_pair_s(e[0], e[1], e[2], e[3], e[4], e[5], s0, s1, s2, s3, s4, s5)
    return half_sum(fc, fe), half_sum(gc, ge)


@helper
def half_sum(a, b):
    """``(a + b)/2`` of two 6-tuples (the mean chart's derivative, linear in its parts)."""
    return (0.5 * (a[0] + b[0]), 0.5 * (a[1] + b[1]), 0.5 * (a[2] + b[2]),
            0.5 * (a[3] + b[3]), 0.5 * (a[4] + b[4]), 0.5 * (a[5] + b[5]))  # fmt: skip


@kernel
def element_stress(q, r, strain_prev, j, Ch, Ce0, kv, strain_map):
    """``D(hε_j)ᵀσ_j`` and ``D(−hε_j)ᵀσ_j`` of element ``j`` from ``H^n`` (§3 step 1).

    ``σ = C(ε − ε0) + η C (ε^n − ε^{n−1})/Δt`` (Kelvin–Voigt, §7) with ``Ch = C/h``,
    ``Ce0 = C ε0`` and ``kv = η/Δt``; ``strain_prev[j]`` is updated to ``h ε^n``
    (when ``kv ≠ 0``). ``D`` is ``dτ⁻¹`` or ``dexp⁻¹`` to match the strain map.
    """
    x0, x1, x2, x3, x4, x5 = element_strain(q, r, j, strain_map)
    if kv != 0.0:
        k1 = 1.0 + kv
        s0 = Ch[0] * (k1 * x0 - kv * strain_prev[j, 0]) - Ce0[0]
        s1 = Ch[1] * (k1 * x1 - kv * strain_prev[j, 1]) - Ce0[1]
        s2 = Ch[2] * (k1 * x2 - kv * strain_prev[j, 2]) - Ce0[2]
        s3 = Ch[3] * (k1 * x3 - kv * strain_prev[j, 3]) - Ce0[3]
        s4 = Ch[4] * (k1 * x4 - kv * strain_prev[j, 4]) - Ce0[4]
        s5 = Ch[5] * (k1 * x5 - kv * strain_prev[j, 5]) - Ce0[5]
        strain_prev[j, 0] = x0
        strain_prev[j, 1] = x1
        strain_prev[j, 2] = x2
        strain_prev[j, 3] = x3
        strain_prev[j, 4] = x4
        strain_prev[j, 5] = x5
    else:
        s0 = Ch[0] * x0 - Ce0[0]
        s1 = Ch[1] * x1 - Ce0[1]
        s2 = Ch[2] * x2 - Ce0[2]
        s3 = Ch[3] * x3 - Ce0[3]
        s4 = Ch[4] * x4 - Ce0[4]
        s5 = Ch[5] * x5 - Ce0[5]
    # each derivative spelled once (in the compiled code too): the Cayley one at the
    # Cayley coordinates, the exponential one at the exp ones (for the mean chart, the
    # chart is linear in its two parts, so is its derivative); the unused one is cheap
    if strain_map == MEAN:
        rw, rx, ry, rz, p0, p1, p2 = relative(q, r, j)
        c = cayinv_s(rw, rx, ry, rz, p0, p1, p2)
        e = logrel_s(rw, rx, ry, rz, p0, p1, p2)
    else:
        c = e = (x0, x1, x2, x3, x4, x5)
    fc, gc = dcayinvT_pair_s(c[0], c[1], c[2], c[3], c[4], c[5], s0, s1, s2, s3, s4, s5)
    fe, ge = dexpinvT_pair_s(e[0], e[1], e[2], e[3], e[4], e[5], s0, s1, s2, s3, s4, s5)
    if strain_map == EXP:
        return fe, ge
    if strain_map == MEAN:
        return half_sum(fc, fe), half_sum(gc, ge)
    return fc, gc


@helper
def curvature_coupling(strain_map, tension_n, h, ei_over_h):
    """``(c, l)`` (N·m) of one bending strain ``x = hε`` (docs/theory.md §3.2.1–2): the
    coupling ``c = b/h`` of ``(c/2) Σ (x_{k+1} − x_k)²`` and the local ``l`` of
    ``(l/2) Σ x_k²``; ``T`` the pretension ``C₃(1 − ε0₃)`` of the straight rest state,
    ``ei_over_h`` the component's ``EI/h``. ``"mean4"``: ``b = −T h²/360``, ``l = 0``;
    ``"mean6"``: ``b = −T h²/288 − EI/120``, ``l h = −T h²/120``; else 0."""
    if strain_map == MEAN4:
        return -tension_n * h / 360.0, 0.0
    if strain_map == MEAN6:
        return -tension_n * h / 288.0 - ei_over_h / 120.0, -tension_n * h / 120.0
    return 0.0, 0.0


@helper
def couple_row(x, s, n_el, c, l):
    """``s_j += c (2x_j − x_{j−1} − x_{j+1}) + l x_j``: ∂/∂x_j of
    ``(c/2) Σ (x_{k+1} − x_k)² + c (x_0² + x_{N−1}²) + (l/2) Σ x_k²``, i.e. with odd
    ghosts ``x_{−1} = −x_0``, ``x_N = −x_{N−1}`` (a pinned end's reflection,
    docs/theory.md §3.2.1)."""
    prev = -x[0]
    for j in range(n_el):
        nxt = x[j + 1] if j + 1 < n_el else -x[j]
        s[j] += c * ((x[j] - prev) + (x[j] - nxt)) + l * x[j]
        prev = x[j]


@helper
def coupling_energy_row(x, n_el, c, l):
    """The potential (J) of :func:`couple_row`."""
    e = c * (x[0] * x[0] + x[n_el - 1] * x[n_el - 1])
    for j in range(n_el - 1):
        d = x[j + 1] - x[j]
        e += 0.5 * c * d * d
    for j in range(n_el):
        e += 0.5 * l * x[j] * x[j]
    return e


@helper
def bending_couplings(strain_map, C, eps0, h):
    """``(c₂, l₂, c₃, l₃)`` of :func:`curvature_coupling` for the two bending strains."""
    t = C[3] * (1.0 - eps0[3])
    c2, l2 = curvature_coupling(strain_map, t, h, C[1] / h)
    c3, l3 = curvature_coupling(strain_map, t, h, C[2] / h)
    return c2, l2, c3, l3


@kernel
def mean4_energy(q, r, n_el, cpl, strain_map):
    """The ``"mean4"``/``"mean6"`` coupling's potential (J) of the configuration
    (docs/theory.md §3.2.1); allocates (diagnostics only). ``strain_map`` is the
    scene's code (≥ ``MEAN4``: :func:`element_strain` gives the mean chart), passed on
    rather than the constant ``MEAN``, which numba would type as a literal: a second
    compiled signature of ``element_strain`` (~1 CPU s)."""
    x = np.empty((2, n_el))
    for j in range(n_el):
        e = element_strain(q, r, j, strain_map)
        x[0, j] = e[1]
        x[1, j] = e[2]
    return coupling_energy_row(x[0], n_el, cpl[0], cpl[1]) + coupling_energy_row(x[1], n_el, cpl[2], cpl[3])


@kernel
def element_forces(q, r, h, inv_hw, C, eps0, strain_map, out):
    """Elastic right-hand side ``[D(hε_j)ᵀσ_j − D(−hε_{j−1})ᵀσ_{j−1}]/(h w_j)`` of every
    node into ``out[N+1, 6]``. Used to build the linearised stiffness (docs/theory.md §5)
    from the very same discrete forces the schemes use. ``"mean4"``/``"mean6"`` add the
    curvature coupling to ``σ`` before the ``D`` maps (two passes; allocates its scratch)."""
    n_el = q.shape[0] - 1
    Ch = C / h
    Ce0 = C * eps0
    for j in range(n_el + 1):
        for k in range(6):
            out[j, k] = 0.0
    if strain_map >= MEAN4:
        x = np.empty((6, n_el))
        s = np.empty((6, n_el))
        for j in range(n_el):
            e = element_strain(q, r, j, strain_map)
            for k in range(6):
                x[k, j] = e[k]
                s[k, j] = Ch[k] * e[k] - Ce0[k]
        cpl = bending_couplings(strain_map, C, eps0, h)
        couple_row(x[1], s[1], n_el, cpl[0], cpl[1])
        couple_row(x[2], s[2], n_el, cpl[2], cpl[3])
        for j in range(n_el):
            f, g = mean_pair(q, r, j, s[0, j], s[1, j], s[2, j], s[3, j], s[4, j], s[5, j])
            for k in range(6):
                out[j, k] += f[k] * inv_hw[j]
                out[j + 1, k] -= g[k] * inv_hw[j + 1]
        return
    for j in range(n_el):
        f, g = element_stress(q, r, out, j, Ch, Ce0, 0.0, strain_map)  # kv = 0: no rate term
        for k in range(6):
            out[j, k] += f[k] * inv_hw[j]
            out[j + 1, k] -= g[k] * inv_hw[j + 1]
