"""REFERENCE COPY (tests only) of reissner_audio/schemes/_lgvi_kernels.py before the sweep
restructuring: the fused single-pass kernel, kept verbatim (only the relative imports made
absolute, and the node solve's stopping rule updated with the kernel's in session 10) so tests/test_lgvi_kernel_equivalence.py can check the new kernel bit for bit.

Numba kernels of the explicit discrete variational Lie-group integrator (docs/theory.md §3).

Array-only: no presets, files or plotting. State of node ``j``: unit quaternion
``q[j] = (w, x, y, z)`` and position ``r[j]`` (the configuration ``H_j``), and the
half-step body velocity ``xi[j] = (Ω, V)`` of the step that led to it. The kernels
write into preallocated arrays and allocate nothing.

Boundary codes: 0 free, 1 clamped, 2 pinned.
"""
from __future__ import annotations

import math

from reissner_audio._numba import helper, kernel
from reissner_audio.model.lie import cay_s, cross_s, dcayinvT_s, qmul_s, qrot_s, qrotT_s
from reissner_audio.model._discrete import CLAMPED, FREE, PINNED, element_strain, element_stress
from reissner_audio.audio._excitation_kernels import hammer_force


@helper
def cayley_solve_s(a, w0, w1, w2, u0, u1, u2):
    """``(I + a ω̂)⁻¹ u = (u − a ω×u + a² ω(ω·u)) / (1 + a²|ω|²)``."""
    c0, c1, c2 = cross_s(w0, w1, w2, u0, u1, u2)
    wu = w0 * u0 + w1 * u1 + w2 * u2
    den = 1.0 / (1.0 + a * a * (w0 * w0 + w1 * w1 + w2 * w2))
    return (u0 - a * c0 + a * a * w0 * wu) * den, (u1 - a * c1 + a * a * w1 * wu) * den, (u2 - a * c2 + a * a * w2 * wu) * den


@helper
def solve_node(b0, b1, b2, b3, b4, b5, dt, Jw0, Jw1, Jw2, iJ0, iJ1, iJ2, irhoA, g0, g1, g2, pinned, n_iter):
    """Solve ``D(Δt ξ)ᵀ J ξ = b`` for ``ξ = (ω, v)`` (§3 step 4).

    The linear rows give ``g = b_f`` exactly, so ``v = (I + ½Δt ω̂)⁻¹ b_f / ρA`` for a
    given ω; the angular rows are iterated from the guess ``g`` until the correction
    is at round-off (|δω| ≤ 1e-16 |ω|), at most ``n_iter`` times (bounded cost; at
    audio steps 2–3 iterations suffice). A pinned node has ``v = 0`` and only the angular rows are solved.
    """
    a = 0.5 * dt
    w0, w1, w2 = g0, g1, g2
    v0 = v1 = v2 = 0.0
    u0, u1, u2 = b3 * irhoA, b4 * irhoA, b5 * irhoA
    dd_prev = 0.0
    for _ in range(n_iter):
        if not pinned:
            v0, v1, v2 = cayley_solve_s(a, w0, w1, w2, u0, u1, u2)
        m0, m1, m2 = Jw0 * w0, Jw1 * w1, Jw2 * w2
        c0, c1, c2 = cross_s(w0, w1, w2, m0, m1, m2)
        wm = a * a * (w0 * m0 + w1 * m1 + w2 * m2)
        e0 = e1 = e2 = 0.0
        if not pinned:
            e0, e1, e2 = cross_s(v0, v1, v2, b3, b4, b5)
        # residual of the angular rows: m + a ω×m + a² ω(ω·m) + a v×b_f − b_m
        d0 = (m0 + a * c0 + wm * w0 + a * e0 - b0) * iJ0
        d1 = (m1 + a * c1 + wm * w1 + a * e1 - b1) * iJ1
        d2 = (m2 + a * c2 + wm * w2 + a * e2 - b2) * iJ2
        w0 -= d0
        w1 -= d1
        w2 -= d2
        # converged to round-off, or the next correction predicted below it (session 10's
        # rule, _lgvi_solve_kernels.converged_s): stop early (cost stays bounded by n_iter)
        dd = d0 * d0 + d1 * d1 + d2 * d2
        if (dd <= 1e-30 * (w0 * w0 + w1 * w1 + w2 * w2)) | ((dd * dd <= 1e-30 * (w0 * w0 + w1 * w1 + w2 * w2) * dd_prev) & (dd <= 1e-4 * dd_prev)):
            break
        dd_prev = dd
    if not pinned:
        v0, v1, v2 = cayley_solve_s(a, w0, w1, w2, u0, u1, u2)
    return w0, w1, w2, v0, v1, v2


@kernel
def lgvi_advance(
    q, r, xi, strain_prev, node_force, node_loaded,
    n_steps, dt, h, inv_hw, J, C, eps0, kv_over_dt, drag, bc_left, bc_right, n_iter, strain_map,
    load_node, load_vec, load_chan, signals,
    step0, ham_node, ham_w, ham_dir, ham_par, ham_state,
    rec_node, rec_out,
):  # fmt: skip
    """Advance the beam ``n_steps`` steps of size ``dt`` (docs/theory.md §3, "One step").

    One fused pass over the nodes per step: element ``j`` only needs ``H_j`` and
    ``H_{j+1}`` at step n, so node ``j`` is solved and moved as soon as elements
    ``j−1`` and ``j`` are known (carried in registers, no scratch arrays).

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
    dt, h : float
        Time step (s) and element length (m).
    inv_hw : (N+1,)
        ``1/(h w_j)`` (1/m).
    J, C, eps0 : (6,)
        Inertia per length, stiffness, stress-free strain.
    kv_over_dt : float
        Kelvin–Voigt time η divided by ``dt`` (§7).
    drag : float
        Air-drag rate α (1/s): the load ``−α J ξ^{n−1}``.
    bc_left, bc_right : int
        Boundary codes of node 0 and node N.
    n_iter : int
        Fixed-point iterations of the node solve.
    strain_map : int
        0 Cayley, 1 exponential (``_discrete.CAYLEY``, ``EXP``).
    load_node, load_vec, load_chan : (m,), (m, 6), (m,)
        Sparse loads: node ``load_node[i]`` receives the spatial wrench (moment N·m,
        force N) ``load_vec[i] * signals[load_chan[i], step]``.
    signals : (n_channels, ≥ n_steps)
        Load signals for these steps.
    step0 : int
        Global index of the first step of this call (hammer start times).
    ham_node, ham_w, ham_dir : (n_h, 2), (n_h, 2), (n_h, 3)
        Contact nodes, their weights and the direction of each hammer.
    ham_par, ham_state : (n_h, 5), (n_h, 3)
        Hammer parameters and state (``_excitation_kernels``), state updated in place.
    rec_node : (k,)
        Nodes whose state is recorded after every step.
    rec_out : (≥ n_steps, k, 13)
        Receives ``r (3), q (4), xi (6)`` of each recorded node.

    Returns
    -------
    (step, node) : (int, int)
        ``(-1, -1)`` on success; else the step within this call and the node where the
        state left its finite range.
    """
    n_el = q.shape[0] - 1
    Jw0, Jw1, Jw2, rhoA = J[0], J[1], J[2], J[3]
    iJ0, iJ1, iJ2, irhoA = 1.0 / Jw0, 1.0 / Jw1, 1.0 / Jw2, 1.0 / rhoA
    Ch = C / h
    Ce0 = C * eps0
    n_loads = load_node.shape[0]
    n_ham = ham_node.shape[0]
    has_loads = n_loads > 0 or n_ham > 0
    for i in range(n_loads):
        node_loaded[load_node[i]] = True
    for i in range(n_ham):
        node_loaded[ham_node[i, 0]] = True
        node_loaded[ham_node[i, 1]] = True
    ad = dt * drag
    h2 = h * h
    for step in range(n_steps):
        for i in range(n_loads):
            a = signals[load_chan[i], step]
            nd = load_node[i]
            for k in range(6):
                node_force[nd, k] += a * load_vec[i, k]
        for i in range(n_ham):
            a, b = ham_node[i, 0], ham_node[i, 1]
            dx, dy, dz = ham_dir[i, 0], ham_dir[i, 1], ham_dir[i, 2]
            surface = ham_w[i, 0] * (r[a, 0] * dx + r[a, 1] * dy + r[a, 2] * dz) + ham_w[i, 1] * (
                r[b, 0] * dx + r[b, 1] * dy + r[b, 2] * dz
            )
            f = hammer_force(ham_par, ham_state, i, step0 + step, surface, dt)
            if f != 0.0:
                for k in range(3):
                    node_force[a, 3 + k] += f * ham_w[i, 0] * ham_dir[i, k]
                    node_force[b, 3 + k] += f * ham_w[i, 1] * ham_dir[i, k]
        # bwd term of element j−1, carried from the previous iteration
        g0 = g1 = g2 = g3 = g4 = g5 = 0.0
        for j in range(n_el + 1):
            e0 = e1 = e2 = e3 = e4 = e5 = 0.0
            if j < n_el:
                f, gn = element_stress(q, r, strain_prev, j, Ch, Ce0, kv_over_dt, strain_map)
                e0, e1, e2, e3, e4, e5 = f
            else:
                gn = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
            # rhs_j h w_j = D(hε_j)ᵀσ_j − D(−hε_{j−1})ᵀσ_{j−1}
            e0 -= g0
            e1 -= g1
            e2 -= g2
            e3 -= g3
            e4 -= g4
            e5 -= g5
            g0, g1, g2, g3, g4, g5 = gn
            bc = FREE
            if j == 0:
                bc = bc_left
            elif j == n_el:
                bc = bc_right
            if bc == CLAMPED:
                continue
            # material load (Rᵀ M, Rᵀ F) of a spatial moment M and force F
            if has_loads and node_loaded[j]:
                l0, l1, l2 = qrotT_s(q[j, 0], q[j, 1], q[j, 2], q[j, 3], node_force[j, 0], node_force[j, 1], node_force[j, 2])
                l3, l4, l5 = qrotT_s(q[j, 0], q[j, 1], q[j, 2], q[j, 3], node_force[j, 3], node_force[j, 4], node_force[j, 5])
                e0 += l0
                e1 += l1
                e2 += l2
                e3 += l3
                e4 += l4
                e5 += l5
                for k in range(6):
                    node_force[j, k] = 0.0
            o0, o1, o2, u0, u1, u2 = xi[j, 0], xi[j, 1], xi[j, 2], xi[j, 3], xi[j, 4], xi[j, 5]
            # 3. b = D(−Δt ξ^{n−1})ᵀ J ξ^{n−1} + Δt (rhs − α J ξ^{n−1})
            p = dcayinvT_s(
                -dt * o0, -dt * o1, -dt * o2, -dt * u0, -dt * u1, -dt * u2,
                Jw0 * o0, Jw1 * o1, Jw2 * o2, rhoA * u0, rhoA * u1, rhoA * u2,
            )  # fmt: skip
            c = dt * inv_hw[j]
            b0 = p[0] + c * e0 - ad * Jw0 * o0
            b1 = p[1] + c * e1 - ad * Jw1 * o1
            b2 = p[2] + c * e2 - ad * Jw2 * o2
            b3 = p[3] + c * e3 - ad * rhoA * u0
            b4 = p[4] + c * e4 - ad * rhoA * u1
            b5 = p[5] + c * e5 - ad * rhoA * u2
            # 4. local solve, first guess ω = b_m / J
            w0, w1, w2, v0, v1, v2 = solve_node(
                b0, b1, b2, b3, b4, b5, dt, Jw0, Jw1, Jw2, iJ0, iJ1, iJ2, irhoA,
                b0 * iJ0, b1 * iJ1, b2 * iJ2, bc == PINNED, n_iter,
            )  # fmt: skip
            # runaway guard (also catches NaN): no step turns a section by a radian or
            # moves it by an element length
            if not (dt * dt * (w0 * w0 + w1 * w1 + w2 * w2) < 1.0 and dt * dt * (v0 * v0 + v1 * v1 + v2 * v2) < h2):
                return step, j
            xi[j, 0] = w0
            xi[j, 1] = w1
            xi[j, 2] = w2
            xi[j, 3] = v0
            xi[j, 4] = v1
            xi[j, 5] = v2
            # 5. H_j^{n+1} = H_j^n τ(Δt ξ_j^n), quaternion renormalised
            t = cay_s(dt * w0, dt * w1, dt * w2, dt * v0, dt * v1, dt * v2)
            d0, d1, d2 = qrot_s(q[j, 0], q[j, 1], q[j, 2], q[j, 3], t[4], t[5], t[6])
            r[j, 0] += d0
            r[j, 1] += d1
            r[j, 2] += d2
            nw, nx, ny, nz = qmul_s(q[j, 0], q[j, 1], q[j, 2], q[j, 3], t[0], t[1], t[2], t[3])
            # |q ⊗ t| = 1 up to round-off: one Newton step of 1/√n² keeps it there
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
                rec_out[step, k, 7 + c6] = xi[nd, c6]
    return -1, -1


@kernel
def lgvi_diagnostics(q, r, xi, dt, h, hw, J, C, eps0, strain_map, out):
    """Energy and spatial momentum of the state ``(H^{n+1}, ξ^n)`` (docs/theory.md §3).

    ``out[0]`` energy (J): ``Σ h w ½ ξᵀJξ + Σ h ½ (ε−ε0)ᵀC(ε−ε0)``;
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
