"""Numba kernels of a linear voice that carries a free beam's rigid motion
(docs/theory.md §10.5, ``engine/carried.py``). Array-only.

A *pose* is the rigid motion at a global step ``S`` of the voice's synth clock, from an
anchor array (``carried.ANCHOR``): a rotation about a fixed spatial axis through the
centre of mass and a straight translation of that centre, both slowed by the drag
(a decay ``a`` per step, ``a_before`` before the anchor step): the angular speed and
the centre's velocity are ``e^{−a k}`` times the anchor's, ``k = S − S_anchor``, and
the angle and the centre advance by their per-step velocities summed.
"""
from __future__ import annotations

import math

import numpy as np

from .._numba import helper, kernel
from ..audio._filter_kernels import biquad_inplace
from ..model.lie import cay_s, cayinv_s, qconjmul_s, qmul_s, qrot_s, qrotT_s
from ._voice_kernels import linear_voice_advance

# anchor layout: S, a_before, a_after, ω (rad/s), axis n (3), centre c (3), its
# velocity (3), rotation R at the anchor (9, row-major)
S_, A_BEFORE, A_AFTER, OMEGA, AXIS, CENTRE, VELOCITY, ROT = 0, 1, 2, 3, 4, 7, 10, 13
ANCHOR_LEN = 22


@helper
def decay_sum(k, a_before, a_after):
    """``(e^{−a k}, Σ_{j=1..k} e^{−a j})`` for ``k ≥ 0`` (decay ``a_after``), and for
    ``k < 0`` (decay ``a_before``) the factor ``e^{a |k|}`` and minus the sum back to
    the anchor, ``−Σ_{m=0..|k|−1} e^{a m}``: what a quantity advanced by its decaying
    per-step velocity has moved since the anchor, in units of the anchor's velocity."""
    if k >= 0.0:
        a = a_after
        if a == 0.0:
            return 1.0, k
        return math.exp(-a * k), math.exp(-a) * math.expm1(-a * k) / math.expm1(-a)
    a = a_before
    if a == 0.0:
        return 1.0, k
    return math.exp(-a * k), -math.expm1(-a * k) / math.expm1(a)


@helper
def pose_at(S, anchor, R):
    """Write the rotation at step ``S`` into ``R (3, 3)``; return ``(ω, cx, cy, cz, vx,
    vy, vz)``: the angular speed (rad/s, about the anchor's axis), the centre of mass
    (m) and its velocity (m/s), for a step of ``dt = 1`` unit (the caller scales the
    sums: the anchor's ω and v are per step already)."""
    e, s = decay_sum(S - anchor[S_], anchor[A_BEFORE], anchor[A_AFTER])
    th = anchor[OMEGA] * s
    n0, n1, n2 = anchor[AXIS], anchor[AXIS + 1], anchor[AXIS + 2]
    c, sn = math.cos(th), math.sin(th)
    t = 1.0 - c
    rot = ((c + t * n0 * n0, t * n0 * n1 - sn * n2, t * n0 * n2 + sn * n1),
           (t * n1 * n0 + sn * n2, c + t * n1 * n1, t * n1 * n2 - sn * n0),
           (t * n2 * n0 - sn * n1, t * n2 * n1 + sn * n0, c + t * n2 * n2))  # fmt: skip
    for i in range(3):
        for j in range(3):
            R[i, j] = rot[i][0] * anchor[ROT + j] + rot[i][1] * anchor[ROT + 3 + j] + rot[i][2] * anchor[ROT + 6 + j]
    v = anchor[VELOCITY : VELOCITY + 3]
    return (anchor[OMEGA] * e, anchor[CENTRE] + v[0] * s, anchor[CENTRE + 1] + v[1] * s,
            anchor[CENTRE + 2] + v[2] * s, v[0] * e, v[1] * e, v[2] * e)  # fmt: skip


#: Channels per pickup of a carried voice: the elastic displacement (3, rest frame, m),
#: velocity (3, m/s) and rotation (3, body frame, rad) at its point.
CHANNELS = 9


@kernel
def carried_output(comp, n, S0, stride, anchor, ref, ref_decay, u, axis, R0p, x, c0, code, dt, out, R):
    """Write ``n`` frames of the pickups of a beam whose elastic motion ``comp`` rides on
    the rigid motion of ``anchor``, minus the rigid field the synth removes (first order
    in the elastic state, as the nonlinear pickups read it; docs/theory.md §10.5).

    Parameters
    ----------
    comp : (≥ n, CHANNELS·P)
        Per pickup, the elastic displacement ``d``, velocity ``ḋ`` and rotation ``w`` at
        its point (strain: its strain in column 0) at frames ``i`` (steps ``S0 + i·stride``).
    anchor : (ANCHOR_LEN,)
        The rigid motion (module doc); its ω is rad per step, its velocity m per step.
    ref : (2P + 1,), ref_decay : (2,)
        The synth's removed field ``(v, d, s)`` (``RigidBodyField.subtract``) and its
        decay per step before and after step ``s``.
    u : (P, 3), axis : (P,)
        A spatial direction (``axis`` −1), or the rest material axis ``R0p e_axis``.
    R0p : (P, 3, 3)
        The rest rotation at each pickup's point.
    x : (P, 3)
        Each pickup's rest point; ``c0 (3,)`` the rest centre of mass.
    code : (P,)
        0 displacement, 1 velocity, 3 strain.
    out : (≥ n, P)
        Before the output high-pass (the caller runs it).
    R : (3, 3) scratch.
    """
    P = code.shape[0]
    s_ref = ref[2 * P]
    for i in range(n):
        S = S0 + i * stride
        w, cx, cy, cz, vx, vy, vz = pose_at(S, anchor, R)
        wx, wy, wz = w * anchor[AXIS] / dt, w * anchor[AXIS + 1] / dt, w * anchor[AXIS + 2] / dt
        bx = R[0, 0] * wx + R[1, 0] * wy + R[2, 0] * wz  # ω in the rigid frame: Rᵀ ω
        by = R[0, 1] * wx + R[1, 1] * wy + R[2, 1] * wz
        bz = R[0, 2] * wx + R[1, 2] * wy + R[2, 2] * wz
        e, s = decay_sum(S - s_ref, ref_decay[0], ref_decay[1])
        for p in range(P):
            c = CHANNELS * p
            if code[p] == 3:
                out[i, p] = comp[i, c]
                continue
            # the rest arm from the centre, turned: m = R (x − c0)
            d0, d1, d2 = x[p, 0] - c0[0], x[p, 1] - c0[1], x[p, 2] - c0[2]
            m0 = R[0, 0] * d0 + R[0, 1] * d1 + R[0, 2] * d2
            m1 = R[1, 0] * d0 + R[1, 1] * d1 + R[1, 2] * d2
            m2 = R[2, 0] * d0 + R[2, 1] * d1 + R[2, 2] * d2
            if code[p] == 1:  # the rigid velocity at the point: v_c + ω × m
                r0 = vx / dt + wy * m2 - wz * m1
                r1 = vy / dt + wz * m0 - wx * m2
                r2 = vz / dt + wx * m1 - wy * m0
            else:  # its rigid displacement: c + m − x
                r0, r1, r2 = cx + m0 - x[p, 0], cy + m1 - x[p, 1], cz + m2 - x[p, 2]
            # the pickup's direction in the rigid frame (g) and in space (us)
            if axis[p] >= 0:
                g0, g1, g2 = u[p, 0], u[p, 1], u[p, 2]
                us0 = R[0, 0] * g0 + R[0, 1] * g1 + R[0, 2] * g2
                us1 = R[1, 0] * g0 + R[1, 1] * g1 + R[1, 2] * g2
                us2 = R[2, 0] * g0 + R[2, 1] * g1 + R[2, 2] * g2
            else:
                us0, us1, us2 = u[p, 0], u[p, 1], u[p, 2]
                g0 = R[0, 0] * us0 + R[1, 0] * us1 + R[2, 0] * us2
                g1 = R[0, 1] * us0 + R[1, 1] * us1 + R[2, 1] * us2
                g2 = R[0, 2] * us0 + R[1, 2] * us1 + R[2, 2] * us2
            D0, D1, D2 = comp[i, c], comp[i, c + 1], comp[i, c + 2]
            y = us0 * r0 + us1 * r1 + us2 * r2
            if code[p] == 1:
                # − the removed field; g·ḋ; (g × ω_b)·d: the turn of the elastic displacement
                y += -ref[p] * e + g0 * comp[i, c + 3] + g1 * comp[i, c + 4] + g2 * comp[i, c + 5]
                y += (g1 * bz - g2 * by) * D0 + (g2 * bx - g0 * bz) * D1 + (g0 * by - g1 * bx) * D2
            else:
                y += -ref[P + p] - ref[p] * dt * s + g0 * D0 + g1 * D1 + g2 * D2
            if axis[p] >= 0:
                # a material axis turns with the section: w · (e_k × R0pᵀ Rᵀ r)
                t0 = R[0, 0] * r0 + R[1, 0] * r1 + R[2, 0] * r2
                t1 = R[0, 1] * r0 + R[1, 1] * r1 + R[2, 1] * r2
                t2 = R[0, 2] * r0 + R[1, 2] * r1 + R[2, 2] * r2
                k = axis[p]
                l0 = R0p[p, 0, 0] * t0 + R0p[p, 1, 0] * t1 + R0p[p, 2, 0] * t2
                l1 = R0p[p, 0, 1] * t0 + R0p[p, 1, 1] * t1 + R0p[p, 2, 1] * t2
                l2 = R0p[p, 0, 2] * t0 + R0p[p, 1, 2] * t1 + R0p[p, 2, 2] * t2
                if k == 0:  # e_k × l
                    h0, h1, h2 = 0.0, -l2, l1
                elif k == 1:
                    h0, h1, h2 = l2, 0.0, -l0
                else:
                    h0, h1, h2 = -l1, l0, 0.0
                y += h0 * comp[i, c + 6] + h1 * comp[i, c + 7] + h2 * comp[i, c + 8]
            out[i, p] = y


@kernel
def flush_tiny(state, floor):
    """Set every entry of ``state (k, 2)`` below ``floor`` in magnitude to exactly 0 (a
    filter's tail never decays into subnormal numbers)."""
    for p in range(state.shape[0]):
        for c in range(state.shape[1]):
            if abs(state[p, c]) < floor:
                state[p, c] = 0.0


@helper
def _log_rows(q, r, q0, r0, gw, gx, gy, gz, p0, p1, p2, delta):
    """``δ_j = τ⁻¹(H0_j⁻¹ G⁻¹ H_j)`` of every node, ``G = (g, p)``, into ``delta (n, 6)``."""
    for j in range(q.shape[0]):
        ew, ex, ey, ez = qconjmul_s(gw, gx, gy, gz, q[j, 0], q[j, 1], q[j, 2], q[j, 3])
        e0, e1, e2 = qrotT_s(gw, gx, gy, gz, r[j, 0] - p0, r[j, 1] - p1, r[j, 2] - p2)
        rw, rx, ry, rz = qconjmul_s(q0[j, 0], q0[j, 1], q0[j, 2], q0[j, 3], ew, ex, ey, ez)
        if rw < 0.0:
            rw, rx, ry, rz = -rw, -rx, -ry, -rz
        d0, d1, d2 = qrotT_s(q0[j, 0], q0[j, 1], q0[j, 2], q0[j, 3], e0 - r0[j, 0], e1 - r0[j, 1], e2 - r0[j, 2])
        x = cayinv_s(rw, rx, ry, rz, d0, d1, d2)
        for k in range(6):
            delta[j, k] = x[k]


@kernel
def rest_log(q, r, q0, r0, delta):
    """``δ_j = τ⁻¹(H0_j⁻¹ H_j)`` of every node into ``delta (n, 6)`` (the log map about
    rest, docs/theory.md §10.2)."""
    _log_rows(q, r, q0, r0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, delta)


@kernel
def rigid_newton(q, r, q0, r0, BJ, inv_locked, mid, tol, G, delta):
    """The frame ``G = (quaternion, translation)`` (``G[:4]``, ``G[4:]``) with
    ``H_j = G H0_j τ(δ_j)`` and ``δ`` mass-orthogonal to the rigid modes: Newton
    ``G ← G τ(η)``, ``η = 𝕀⁻¹ Σ Bⱼᵀ𝕁ⱼ δ_j``, from the middle node's displacement, until
    ``max|η| < tol``; writes ``delta (n, 6)``; returns the iterations (docs/theory.md §10.5)."""
    n = q.shape[0]
    gw, gx, gy, gz = qmul_s(q[mid, 0], q[mid, 1], q[mid, 2], q[mid, 3], q0[mid, 0], -q0[mid, 1], -q0[mid, 2], -q0[mid, 3])
    a0, a1, a2 = qrot_s(gw, gx, gy, gz, r0[mid, 0], r0[mid, 1], r0[mid, 2])
    p0, p1, p2 = r[mid, 0] - a0, r[mid, 1] - a1, r[mid, 2] - a2
    eta = np.zeros(6)
    it = 0
    while True:
        _log_rows(q, r, q0, r0, gw, gx, gy, gz, p0, p1, p2, delta)
        for i in range(6):
            acc = 0.0
            for j in range(n):
                for k in range(6):
                    acc += BJ[j, i, k] * delta[j, k]
            eta[i] = acc
        big = 0.0
        for i in range(6):
            acc = 0.0
            for k in range(6):
                acc += inv_locked[i, k] * eta[k]
            G[i] = acc  # (scratch: η)
            big = max(big, abs(acc))
        if big < tol or it >= 50:
            break
        t = cay_s(G[0], G[1], G[2], G[3], G[4], G[5])
        u0, u1, u2 = qrot_s(gw, gx, gy, gz, t[4], t[5], t[6])
        p0, p1, p2 = p0 + u0, p1 + u1, p2 + u2
        gw, gx, gy, gz = qmul_s(gw, gx, gy, gz, t[0], t[1], t[2], t[3])
        nrm = math.sqrt(gw * gw + gx * gx + gy * gy + gz * gz)
        gw, gx, gy, gz = gw / nrm, gx / nrm, gy / nrm, gz / nrm
        it += 1
    G[0], G[1], G[2], G[3], G[4], G[5], G[6] = gw, gx, gy, gz, p0, p1, p2
    return it


@kernel
def carried_block(q, v, A, wq, wv, n, comp, out, S0, K, anchor, ref, ref_decay, u, axis, R0p, x, c0, code, dt, omega2,
                  level, rigid_energy, free_level, frees, frame0, check_every, hp, has_hp, hp_state, hp_idle, R):  # fmt: skip
    """``n`` frames of a carried linear voice into ``out[:n]`` in one call: on the grid of
    ``check_every`` frames the modes are flushed (``linear_voice_advance``) and, if
    ``frees``, the voice stops when its elastic energy and the rigid one
    (``rigid_energy`` at the anchor, decayed) are below ``free_level``; between, the
    elastic channels, the pickups on the moving frame (:func:`carried_output`) and the
    output high-pass. Returns the frame where it stopped (the rest is 0), or −1;
    ``level[3]`` is the rigid energy at the last check."""
    done = 0
    while done < n:
        f = frame0 + done
        m = min(n - done, check_every - f % check_every)
        S = S0 + done * K
        e = decay_sum(S - anchor[S_], anchor[A_BEFORE], anchor[A_AFTER])[0]
        er = rigid_energy * e * e
        level[1] = free_level - er if frees else -1.0
        k = linear_voice_advance(q, v, A, wq, wv, m, comp, hp, False, hp_idle, omega2, level, f, check_every)
        level[3] = er
        w = m
        if k >= 0:
            if frees and level[2] + er < free_level:
                w = k
            else:  # only the elastic part is gone (every mode flushed): the rigid motion sounds on
                k = -1
        y = out[done:]
        carried_output(comp, w, S, K, anchor, ref, ref_decay, u, axis, R0p, x, c0, code, dt, y, R)
        if has_hp:
            if f % check_every == 0:
                flush_tiny(hp_state, 1e-200)  # as linear_voice_advance: never subnormal
            biquad_inplace(y, w, hp, hp_state)
        if k >= 0:
            for j in range(done + w, n):
                for p in range(out.shape[1]):
                    out[j, p] = 0.0
            return done + w
        done += m
    return -1
