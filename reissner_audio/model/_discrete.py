"""Kernels of the spatial discretisation shared by every scheme (docs/theory.md §3).

Discrete strain of an element from its two node configurations, its stress and the
elastic node forces. Array-only numba code; the time schemes and the linearised model
both call these, so they see one and the same discrete beam.
"""
from __future__ import annotations

from .._numba import helper, kernel
from .lie import cayinv_s, cross_s, dcayinvT_pair_s, dexpinvT_pair_s, logrel_s, qconjmul_s, qrot_s, qrotT_s

FREE, CLAMPED, PINNED = 0, 1, 2
CAYLEY, EXP, MEAN = 0, 1, 2  # strain maps (MEAN: the linear model only, docs/presets.md)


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
    if strain_map == MEAN:  # ½(τ⁻¹ + log): cancels the pretension's O(h²) (docs/presets.md)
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
        return ((0.5 * (fc[0] + fe[0]), 0.5 * (fc[1] + fe[1]), 0.5 * (fc[2] + fe[2]),
                 0.5 * (fc[3] + fe[3]), 0.5 * (fc[4] + fe[4]), 0.5 * (fc[5] + fe[5])),
                (0.5 * (gc[0] + ge[0]), 0.5 * (gc[1] + ge[1]), 0.5 * (gc[2] + ge[2]),
                 0.5 * (gc[3] + ge[3]), 0.5 * (gc[4] + ge[4]), 0.5 * (gc[5] + ge[5])))  # fmt: skip
    return fc, gc


@kernel
def element_forces(q, r, h, inv_hw, C, eps0, strain_map, out):
    """Elastic right-hand side ``[D(hε_j)ᵀσ_j − D(−hε_{j−1})ᵀσ_{j−1}]/(h w_j)`` of every
    node into ``out[N+1, 6]``. Used to build the linearised stiffness (docs/theory.md §5)
    from the very same discrete forces the schemes use."""
    n_el = q.shape[0] - 1
    Ch = C / h
    Ce0 = C * eps0
    for j in range(n_el + 1):
        for k in range(6):
            out[j, k] = 0.0
    for j in range(n_el):
        f, g = element_stress(q, r, out, j, Ch, Ce0, 0.0, strain_map)  # kv = 0: no rate term
        for k in range(6):
            out[j, k] += f[k] * inv_hw[j]
            out[j + 1, k] -= g[k] * inv_hw[j + 1]
