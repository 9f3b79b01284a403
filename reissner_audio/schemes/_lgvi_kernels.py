"""Numba kernels of the explicit discrete variational Lie-group integrator (DESIGN.md §3).

Array-only: no presets, files or plotting. State of node ``j``: unit quaternion
``q[j] = (w, x, y, z)`` and position ``r[j]`` (the configuration ``H_j``), and the
half-step body velocity ``xi[j] = (Ω, V)`` of the step that led to it. The kernels
write into preallocated arrays and allocate nothing.

Boundary codes: 0 free, 1 clamped, 2 pinned.
"""
from __future__ import annotations

import math

from .._numba import helper, kernel
from ..lie import cay_s, cayinv_s, cross_s, dcayinvT_s, qconjmul_s, qmul_s, qrot_s, qrotT_s

FREE, CLAMPED, PINNED = 0, 1, 2


@helper
def element_strain(q, r, j):
    """Cayley coordinates ``x = τ⁻¹(H_j⁻¹ H_{j+1}) = h ε_j`` of element ``j`` (§3)."""
    rw, rx, ry, rz = qconjmul_s(q[j, 0], q[j, 1], q[j, 2], q[j, 3], q[j + 1, 0], q[j + 1, 1], q[j + 1, 2], q[j + 1, 3])
    if rw < 0.0:
        rw, rx, ry, rz = -rw, -rx, -ry, -rz
    p0, p1, p2 = qrotT_s(
        q[j, 0], q[j, 1], q[j, 2], q[j, 3], r[j + 1, 0] - r[j, 0], r[j + 1, 1] - r[j, 1], r[j + 1, 2] - r[j, 2]
    )
    return cayinv_s(rw, rx, ry, rz, p0, p1, p2)


@kernel
def compute_strains(q, r, out):
    """Write ``h ε_j`` of every element into ``out[N, 6]``."""
    for j in range(out.shape[0]):
        x = element_strain(q, r, j)
        for k in range(6):
            out[j, k] = x[k]


@helper
def solve_node(b0, b1, b2, b3, b4, b5, dt, Jw0, Jw1, Jw2, rhoA, g0, g1, g2, pinned, n_iter):
    """Solve ``D(Δt ξ)ᵀ J ξ = b`` for ``ξ = (ω, v)`` (§3 step 4).

    The linear rows give ``g = b_f`` exactly, so ``v = (I + ½Δt ω̂)⁻¹ b_f / ρA`` for a
    given ω; the angular rows are iterated ``n_iter`` times (fixed cost) from the guess
    ``g``. A pinned node has ``v = 0`` and only the angular rows are solved.
    """
    a = 0.5 * dt
    w0, w1, w2 = g0, g1, g2
    v0 = v1 = v2 = 0.0
    u0, u1, u2 = b3 / rhoA, b4 / rhoA, b5 / rhoA
    for _ in range(n_iter):
        if not pinned:
            # (I + a ω̂)⁻¹ u = (u − a ω×u + a² ω(ω·u)) / (1 + a²|ω|²)
            c0, c1, c2 = cross_s(w0, w1, w2, u0, u1, u2)
            wu = w0 * u0 + w1 * u1 + w2 * u2
            den = 1.0 / (1.0 + a * a * (w0 * w0 + w1 * w1 + w2 * w2))
            v0 = (u0 - a * c0 + a * a * w0 * wu) * den
            v1 = (u1 - a * c1 + a * a * w1 * wu) * den
            v2 = (u2 - a * c2 + a * a * w2 * wu) * den
        m0, m1, m2 = Jw0 * w0, Jw1 * w1, Jw2 * w2
        c0, c1, c2 = cross_s(w0, w1, w2, m0, m1, m2)
        wm = a * a * (w0 * m0 + w1 * m1 + w2 * m2)
        e0 = e1 = e2 = 0.0
        if not pinned:
            e0, e1, e2 = cross_s(v0, v1, v2, b3, b4, b5)
        # residual of the angular rows: m + a ω×m + a² ω(ω·m) + a v×b_f − b_m
        w0 -= (m0 + a * c0 + wm * w0 + a * e0 - b0) / Jw0
        w1 -= (m1 + a * c1 + wm * w1 + a * e1 - b1) / Jw1
        w2 -= (m2 + a * c2 + wm * w2 + a * e2 - b2) / Jw2
    if not pinned:
        c0, c1, c2 = cross_s(w0, w1, w2, u0, u1, u2)
        wu = w0 * u0 + w1 * u1 + w2 * u2
        den = 1.0 / (1.0 + a * a * (w0 * w0 + w1 * w1 + w2 * w2))
        v0 = (u0 - a * c0 + a * a * w0 * wu) * den
        v1 = (u1 - a * c1 + a * a * w1 * wu) * den
        v2 = (u2 - a * c2 + a * a * w2 * wu) * den
    return w0, w1, w2, v0, v1, v2


@kernel
def lgvi_advance(
    q, r, xi, strain_prev, fwd, bwd, node_force,
    n_steps, dt, h, inv_hw, J, C, eps0, kv_over_dt, drag, bc_left, bc_right, n_iter,
    load_node, load_vec, load_chan, signals,
    rec_node, rec_out,
):  # fmt: skip
    """Advance the beam ``n_steps`` steps of size ``dt`` (DESIGN.md §3, "One step").

    Parameters
    ----------
    q, r, xi : (N+1, 4), (N+1, 3), (N+1, 6) float64, updated in place
        Quaternions, positions (m) and half-step body velocities (rad/s, m/s).
    strain_prev : (N, 6)
        ``h ε`` of the previous step (for the Kelvin–Voigt rate), updated in place.
    fwd, bwd : (N, 6)
        Scratch: ``D(hε_j)ᵀσ_j`` and ``D(−hε_j)ᵀσ_j``.
    node_force : (N+1, 3)
        Scratch: spatial force (N) on each node in this step.
    dt, h : float
        Time step (s) and element length (m).
    inv_hw : (N+1,)
        ``1/(h w_j)`` (1/m).
    J, C, eps0 : (6,)
        Inertia per length, stiffness, stress-free strain.
    kv_over_dt : float
        Kelvin–Voigt time η divided by ``dt``; the damping stress is
        ``η C (ε^n − ε^{n−1})/Δt`` (§7).
    drag : float
        Air-drag rate α (1/s): the load ``−α J ξ^{n−1}``.
    bc_left, bc_right : int
        Boundary codes of node 0 and node N.
    n_iter : int
        Fixed-point iterations of the node solve.
    load_node, load_vec, load_chan : (m,), (m, 3), (m,)
        Sparse loads: node ``load_node[i]`` receives the spatial force
        ``load_vec[i] * signals[load_chan[i], step]`` (N).
    signals : (n_channels, n_steps)
        Load signals for these steps.
    rec_node : (k,)
        Nodes whose state is recorded after every step.
    rec_out : (n_steps, k, 13)
        Receives ``r (3), q (4), xi (6)`` of each recorded node.

    Returns
    -------
    (step, node) : (int, int)
        ``(-1, -1)`` on success; else the step within this call and the node where the
        state left its finite range (nothing after that step is written).
    """
    n_el = fwd.shape[0]
    n_nodes = n_el + 1
    Jw0, Jw1, Jw2, rhoA = J[0], J[1], J[2], J[3]
    for step in range(n_steps):
        # 1. strains and stresses of all elements from H^n (σ = C(ε − ε0) + η C ε̇)
        for j in range(n_el):
            x = element_strain(q, r, j)
            s0 = C[0] * (x[0] / h - eps0[0] + kv_over_dt * (x[0] - strain_prev[j, 0]) / h)
            s1 = C[1] * (x[1] / h - eps0[1] + kv_over_dt * (x[1] - strain_prev[j, 1]) / h)
            s2 = C[2] * (x[2] / h - eps0[2] + kv_over_dt * (x[2] - strain_prev[j, 2]) / h)
            s3 = C[3] * (x[3] / h - eps0[3] + kv_over_dt * (x[3] - strain_prev[j, 3]) / h)
            s4 = C[4] * (x[4] / h - eps0[4] + kv_over_dt * (x[4] - strain_prev[j, 4]) / h)
            s5 = C[5] * (x[5] / h - eps0[5] + kv_over_dt * (x[5] - strain_prev[j, 5]) / h)
            for k in range(6):
                strain_prev[j, k] = x[k]
            f = dcayinvT_s(x[0], x[1], x[2], x[3], x[4], x[5], s0, s1, s2, s3, s4, s5)
            g = dcayinvT_s(-x[0], -x[1], -x[2], -x[3], -x[4], -x[5], s0, s1, s2, s3, s4, s5)
            for k in range(6):
                fwd[j, k] = f[k]
                bwd[j, k] = g[k]
        # loads of this step, spatial frame (N)
        for i in range(load_node.shape[0]):
            a = signals[load_chan[i], step]
            nd = load_node[i]
            node_force[nd, 0] += a * load_vec[i, 0]
            node_force[nd, 1] += a * load_vec[i, 1]
            node_force[nd, 2] += a * load_vec[i, 2]
        # 2.–5. every node: right-hand side, momentum balance, local solve, update
        for j in range(n_nodes):
            bc = FREE
            if j == 0:
                bc = bc_left
            elif j == n_el:
                bc = bc_right
            if bc == CLAMPED:
                continue
            c = inv_hw[j]
            e0 = e1 = e2 = e3 = e4 = e5 = 0.0
            if j < n_el:
                e0, e1, e2, e3, e4, e5 = fwd[j, 0], fwd[j, 1], fwd[j, 2], fwd[j, 3], fwd[j, 4], fwd[j, 5]
            if j > 0:
                e0 -= bwd[j - 1, 0]
                e1 -= bwd[j - 1, 1]
                e2 -= bwd[j - 1, 2]
                e3 -= bwd[j - 1, 3]
                e4 -= bwd[j - 1, 4]
                e5 -= bwd[j - 1, 5]
            # material load (0, Rᵀ F)
            fx, fy, fz = node_force[j, 0], node_force[j, 1], node_force[j, 2]
            if fx != 0.0 or fy != 0.0 or fz != 0.0:
                l0, l1, l2 = qrotT_s(q[j, 0], q[j, 1], q[j, 2], q[j, 3], fx, fy, fz)
                e3 += l0
                e4 += l1
                e5 += l2
                node_force[j, 0] = 0.0
                node_force[j, 1] = 0.0
                node_force[j, 2] = 0.0
            o0, o1, o2, u0, u1, u2 = xi[j, 0], xi[j, 1], xi[j, 2], xi[j, 3], xi[j, 4], xi[j, 5]
            # 3. b = D(−Δt ξ^{n−1})ᵀ J ξ^{n−1} + Δt (rhs − α J ξ^{n−1})
            p = dcayinvT_s(
                -dt * o0, -dt * o1, -dt * o2, -dt * u0, -dt * u1, -dt * u2,
                Jw0 * o0, Jw1 * o1, Jw2 * o2, rhoA * u0, rhoA * u1, rhoA * u2,
            )  # fmt: skip
            ad = dt * drag
            b0 = p[0] + dt * c * e0 - ad * Jw0 * o0
            b1 = p[1] + dt * c * e1 - ad * Jw1 * o1
            b2 = p[2] + dt * c * e2 - ad * Jw2 * o2
            b3 = p[3] + dt * c * e3 - ad * rhoA * u0
            b4 = p[4] + dt * c * e4 - ad * rhoA * u1
            b5 = p[5] + dt * c * e5 - ad * rhoA * u2
            # 4. local solve, guess ω = b_m/J
            w = solve_node(
                b0, b1, b2, b3, b4, b5, dt, Jw0, Jw1, Jw2, rhoA,
                b0 / Jw0, b1 / Jw1, b2 / Jw2, bc == PINNED, n_iter,
            )  # fmt: skip
            # runaway guard: a step may not turn a section by a radian or move it by h
            rot = dt * dt * (w[0] * w[0] + w[1] * w[1] + w[2] * w[2])
            mov = dt * dt * (w[3] * w[3] + w[4] * w[4] + w[5] * w[5])
            if not (rot < 1.0 and mov < h * h):
                return step, j
            for k in range(6):
                xi[j, k] = w[k]
        # 5. H^{n+1} = H^n τ(Δt ξ^n), quaternion renormalised
        for j in range(n_nodes):
            if (j == 0 and bc_left == CLAMPED) or (j == n_el and bc_right == CLAMPED):
                continue
            t = cay_s(dt * xi[j, 0], dt * xi[j, 1], dt * xi[j, 2], dt * xi[j, 3], dt * xi[j, 4], dt * xi[j, 5])
            d0, d1, d2 = qrot_s(q[j, 0], q[j, 1], q[j, 2], q[j, 3], t[4], t[5], t[6])
            r[j, 0] += d0
            r[j, 1] += d1
            r[j, 2] += d2
            nw, nx, ny, nz = qmul_s(q[j, 0], q[j, 1], q[j, 2], q[j, 3], t[0], t[1], t[2], t[3])
            inv = 1.0 / math.sqrt(nw * nw + nx * nx + ny * ny + nz * nz)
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
                rec_out[step, k, 7 + c6] = xi[nd, c6]
    return -1, -1


@kernel
def lgvi_diagnostics(q, r, xi, dt, h, hw, J, C, eps0, out):
    """Energy and spatial momentum of the state ``(H^{n+1}, ξ^n)`` (DESIGN.md §3).

    ``out[0]`` energy (J): ``Σ h w ½ ξᵀJξ + Σ h ½ (ε−ε0)ᵀC(ε−ε0)``;
    ``out[1:4]`` angular momentum about the origin (N·m·s) and ``out[4:7]`` linear
    momentum (N·s): ``Σ h w Ad*_{H^{n+1}⁻¹} D(−Δt ξ^n)ᵀ J ξ^n``, which equals the
    §3 form ``Σ h w Ad*_{H^n⁻¹} D(Δt ξ^n)ᵀ J ξ^n`` because ``H^{n+1} = H^n τ(Δt ξ^n)``.
    """
    for k in range(7):
        out[k] = 0.0
    n_el = q.shape[0] - 1
    for j in range(n_el):
        x = element_strain(q, r, j)
        for k in range(6):
            e = x[k] / h - eps0[k]
            out[0] += 0.5 * h * C[k] * e * e
    for j in range(n_el + 1):
        o0, o1, o2, u0, u1, u2 = xi[j, 0], xi[j, 1], xi[j, 2], xi[j, 3], xi[j, 4], xi[j, 5]
        m0, m1, m2 = J[0] * o0, J[1] * o1, J[2] * o2
        f0, f1, f2 = J[3] * u0, J[4] * u1, J[5] * u2
        out[0] += 0.5 * hw[j] * (m0 * o0 + m1 * o1 + m2 * o2 + f0 * u0 + f1 * u1 + f2 * u2)
        p = dcayinvT_s(-dt * o0, -dt * o1, -dt * o2, -dt * u0, -dt * u1, -dt * u2, m0, m1, m2, f0, f1, f2)
        a0, a1, a2 = qrot_s(q[j, 0], q[j, 1], q[j, 2], q[j, 3], p[0], p[1], p[2])
        l0, l1, l2 = qrot_s(q[j, 0], q[j, 1], q[j, 2], q[j, 3], p[3], p[4], p[5])
        c0, c1, c2 = cross_s(r[j, 0], r[j, 1], r[j, 2], l0, l1, l2)
        out[1] += hw[j] * (a0 + c0)
        out[2] += hw[j] * (a1 + c1)
        out[3] += hw[j] * (a2 + c2)
        out[4] += hw[j] * l0
        out[5] += hw[j] * l1
        out[6] += hw[j] * l2


@kernel
def element_forces(q, r, h, inv_hw, C, eps0, bc_left, bc_right, out):
    """Elastic right-hand side ``[D(hε_j)ᵀσ_j − D(−hε_{j−1})ᵀσ_{j−1}]/(h w_j)`` of every
    node into ``out[N+1, 6]`` (zero at clamped nodes). Used to build the linearised
    stiffness (DESIGN.md §5) from the very same discrete forces the scheme uses."""
    n_el = q.shape[0] - 1
    for j in range(n_el + 1):
        for k in range(6):
            out[j, k] = 0.0
    for j in range(n_el):
        x = element_strain(q, r, j)
        s0 = C[0] * (x[0] / h - eps0[0])
        s1 = C[1] * (x[1] / h - eps0[1])
        s2 = C[2] * (x[2] / h - eps0[2])
        s3 = C[3] * (x[3] / h - eps0[3])
        s4 = C[4] * (x[4] / h - eps0[4])
        s5 = C[5] * (x[5] / h - eps0[5])
        f = dcayinvT_s(x[0], x[1], x[2], x[3], x[4], x[5], s0, s1, s2, s3, s4, s5)
        g = dcayinvT_s(-x[0], -x[1], -x[2], -x[3], -x[4], -x[5], s0, s1, s2, s3, s4, s5)
        for k in range(6):
            out[j, k] += f[k] * inv_hw[j]
            out[j + 1, k] -= g[k] * inv_hw[j + 1]
    if bc_left == CLAMPED:
        for k in range(6):
            out[0, k] = 0.0
    if bc_right == CLAMPED:
        for k in range(6):
            out[n_el, k] = 0.0
