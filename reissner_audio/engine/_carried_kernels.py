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
from ..model.lie import cay_s, cayinv_s, qconjmul_s, qmul_s, qrot_s, qrotT_s
from ._voice_kernels import _highpass_into, _step_record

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
def _rot_terms(anchor):
    """``R_a``, ``[n]× R_a`` and ``n nᵀ R_a`` (row-major 9-tuples) of an anchor: the
    rotation ``Rot(n, θ) R_a = cos θ R_a + sin θ [n]× R_a + (1 − cos θ) n nᵀ R_a``."""
    n0, n1, n2 = anchor[AXIS], anchor[AXIS + 1], anchor[AXIS + 2]
    a = (anchor[ROT], anchor[ROT + 1], anchor[ROT + 2], anchor[ROT + 3], anchor[ROT + 4], anchor[ROT + 5],
         anchor[ROT + 6], anchor[ROT + 7], anchor[ROT + 8])  # fmt: skip
    na = (n0 * a[0] + n1 * a[3] + n2 * a[6], n0 * a[1] + n1 * a[4] + n2 * a[7], n0 * a[2] + n1 * a[5] + n2 * a[8])
    m1 = (n1 * a[6] - n2 * a[3], n1 * a[7] - n2 * a[4], n1 * a[8] - n2 * a[5],
          n2 * a[0] - n0 * a[6], n2 * a[1] - n0 * a[7], n2 * a[2] - n0 * a[8],
          n0 * a[3] - n1 * a[0], n0 * a[4] - n1 * a[1], n0 * a[5] - n1 * a[2])  # fmt: skip
    m2 = (n0 * na[0], n0 * na[1], n0 * na[2], n1 * na[0], n1 * na[1], n1 * na[2], n2 * na[0], n2 * na[1], n2 * na[2])
    return a, m1, m2


@helper
def _rodrigues(c, sn, anchor, R):
    """``R = Rot(n, θ) R_anchor`` (``c, sn = cos θ, sin θ``) into ``R (3, 3)``."""
    a, m1, m2 = _rot_terms(anchor)
    t = 1.0 - c
    for r in range(9):
        R[r // 3, r % 3] = c * a[r] + sn * m1[r] + t * m2[r]


@helper
def pose_at(S, anchor, R):
    """Write the rotation at step ``S`` into ``R (3, 3)``; return ``(ω, cx, cy, cz, vx,
    vy, vz)``: the angular speed (rad/s, about the anchor's axis), the centre of mass
    (m) and its velocity (m/s), for a step of ``dt = 1`` unit (the caller scales the
    sums: the anchor's ω and v are per step already)."""
    e, s = decay_sum(S - anchor[S_], anchor[A_BEFORE], anchor[A_AFTER])
    th = anchor[OMEGA] * s
    _rodrigues(math.cos(th), math.sin(th), anchor, R)
    v = anchor[VELOCITY : VELOCITY + 3]
    return (anchor[OMEGA] * e, anchor[CENTRE] + v[0] * s, anchor[CENTRE + 1] + v[1] * s,
            anchor[CENTRE + 2] + v[2] * s, v[0] * e, v[1] * e, v[2] * e)  # fmt: skip


#: Channels per pickup of a carried voice: the elastic displacement (3, rest frame, m),
#: velocity (3, m/s) and rotation (3, body frame, rad) at its point.
CHANNELS = 9

#: Rows of a pose track ``(POSE_LEN, frames)``: the rotation (9, row-major), the angular
#: speed (rad per step), the centre (3, m), its velocity (3, m per step), the removed
#: field's decay factor and sum (``decay_sum``); then what they are made of: the turn's
#: cos θ and sin θ, the anchor's decay factor and sum.
P_ROT, P_W, P_CENTRE, P_VEL, P_EREF, P_SREF, P_COS, P_SIN, P_E, P_S = 0, 9, 10, 13, 16, 17, 18, 19, 20, 21
POSE_LEN = 22
#: Below this angle (rad) a frame's turn is rotated on by its Taylor series (to 1e-20).
SMALL_TURN = 0.05


@helper
def _put(pose, j, c, sn, e, s, er, sr):
    pose[P_COS, j], pose[P_SIN, j], pose[P_E, j], pose[P_S, j], pose[P_EREF, j], pose[P_SREF, j] = c, sn, e, s, er, sr


@helper
def _fill_pose(pose, n, anchor):
    """The rotation, speed, centre and velocity rows of ``pose[:, :n]`` from its turn and
    decay rows (as :func:`pose_at`; frame by frame independent: vectorised)."""
    a, m1, m2 = _rot_terms(anchor)
    cos, sin = pose[P_COS], pose[P_SIN]
    for r in range(9):
        row, ar, b1, b2 = pose[P_ROT + r], a[r], m1[r], m2[r]
        for i in range(n):
            row[i] = cos[i] * ar + sin[i] * b1 + (1.0 - cos[i]) * b2
    e, s = pose[P_E], pose[P_S]
    for r in range(3):
        c, v, crow, vrow = anchor[CENTRE + r], anchor[VELOCITY + r], pose[P_CENTRE + r], pose[P_VEL + r]
        for i in range(n):
            crow[i] = c + v * s[i]
            vrow[i] = v * e[i]
    om, w = anchor[OMEGA], pose[P_W]
    for i in range(n):
        w[i] = om * e[i]


@helper
def _closed(S, anchor, ref_s, ref_decay):
    """The pose's state at step ``S`` in closed form: ``(cos θ, sin θ, e, s, er, sr)``."""
    e, s = decay_sum(S - anchor[S_], anchor[A_BEFORE], anchor[A_AFTER])
    th = anchor[OMEGA] * s
    er, sr = decay_sum(S - ref_s, ref_decay[0], ref_decay[1])
    return math.cos(th), math.sin(th), e, s, er, sr


@helper
def _stride_sums(a, stride):
    """``(Σ_{j=1..stride} e^{−a j}, e^{−a·stride})``: a stride's advance of a quantity
    moved by its decaying per-step velocity, in units of the velocity at its start,
    and the velocity's decay over it."""
    if a == 0.0:
        return float(stride), 1.0
    return math.exp(-a) * math.expm1(-a * stride) / math.expm1(-a), math.exp(-a * stride)


@helper
def _advance_decay(k, stride, e, s, a_before, a_after, sums):
    """``(e, s)`` of :func:`decay_sum` moved from ``k`` to ``k + stride`` steps from its
    anchor by recurrence (``sums``: :func:`_stride_sums` before and after the anchor,
    as ``pose_track`` moves the turn), or in closed form when the stride crosses it."""
    if k >= 0.0:
        return e * sums[3], s + e * sums[2]
    if k + stride <= 0.0:
        return e * sums[1], s + e * sums[0]
    return decay_sum(k + stride, a_before, a_after)


@helper
def _turn(c, sn, d):
    """``(cos, sin)`` of ``θ + d`` from those of ``θ`` (Taylor series below
    :data:`SMALL_TURN`)."""
    if abs(d) < SMALL_TURN:
        d2 = d * d
        sd = d * (1.0 - d2 * (1.0 / 6.0) * (1.0 - d2 * (1.0 / 20.0) * (1.0 - d2 * (1.0 / 42.0) * (1.0 - d2 * (1.0 / 72.0)))))
        cd = 1.0 - d2 * 0.5 * (1.0 - d2 * (1.0 / 12.0) * (1.0 - d2 * (1.0 / 30.0) * (1.0 - d2 * (1.0 / 56.0) * (1.0 - d2 * (1.0 / 90.0)))))
    else:
        sd, cd = math.sin(d), math.cos(d)
    return c * cd - sn * sd, sn * cd + c * sd


@kernel
def pose_track(S0, stride, n, frame0, check_every, anchor, ref_s, ref_decay, pose):
    """``pose[:, :n]``: the pose (:data:`POSE_LEN` rows) at steps ``S0 + i·stride`` of
    frames ``frame0 + i``, in closed form (:func:`pose_at`) at every frame on the grid
    of ``check_every`` frames and advanced from there frame by frame (a turn by a small
    rotation, the decays by their per-frame factors; within 1e-12 of the closed form):
    frame ``f`` gets the same bits however the frames are cut into calls. The removed
    field's decays ``ref_decay`` before and after its step ``ref_s``."""
    if n == 0:
        return
    back = frame0 % check_every  # from the grid frame at or before frame0
    S = S0 - back * stride
    c, sn, e, s, er, sr = _closed(S, anchor, ref_s, ref_decay)
    om = anchor[OMEGA]
    sums_a = _stride_sums(anchor[A_BEFORE], stride) + _stride_sums(anchor[A_AFTER], stride)
    sums_r = _stride_sums(ref_decay[0], stride) + _stride_sums(ref_decay[1], stride)
    to_grid = check_every
    for i in range(-back, n):
        if i > -back:
            k = S - stride - anchor[S_]
            to_grid -= 1
            if to_grid == 0 or k < 0.0 < k + stride:  # on the grid, or the stride crosses the anchor
                to_grid = check_every if to_grid == 0 else to_grid
                c, sn, e, s, er, sr = _closed(S, anchor, ref_s, ref_decay)
            else:
                C, r = (sums_a[2], sums_a[3]) if k >= 0.0 else (sums_a[0], sums_a[1])
                ds = e * C  # (the turn by its own increment: not by the difference of the large sums)
                c, sn = _turn(c, sn, om * ds)
                e, s = e * r, s + ds
                er, sr = _advance_decay(S - stride - ref_s, stride, er, sr, ref_decay[0], ref_decay[1], sums_r)
        if i >= 0:
            _put(pose, i, c, sn, e, s, er, sr)
        S += stride
    _fill_pose(pose, n, anchor)


@kernel
def pose_exact(S0, stride, n, anchor, ref_s, ref_decay, pose):
    """``pose[:, :n]`` at steps ``S0 + i·stride``, every one in closed form (the
    reference of :func:`pose_track`)."""
    for i in range(n):
        c, sn, e, s, er, sr = _closed(S0 + i * stride, anchor, ref_s, ref_decay)
        _put(pose, i, c, sn, e, s, er, sr)
    _fill_pose(pose, n, anchor)


@helper
def _reading(comp, pose, n, p, P, anchor, ref, u, axis, R0p, x, c0, code, dt, Y):
    """``Y[:n]``: pickup ``p`` of a beam whose elastic channels ``comp (CHANNELS·P, ≥ n)``
    ride on the pose track ``pose`` (docs/theory.md §10.5; :func:`carried_output`)."""
    c = CHANNELS * p
    if code[p] == 3:
        for i in range(n):
            Y[i] = comp[c, i]
        return
    kind, k = code[p], axis[p]
    rv, rd = ref[p], ref[P + p]
    x0, x1, x2 = x[p, 0], x[p, 1], x[p, 2]
    d0, d1, d2 = x0 - c0[0], x1 - c0[1], x2 - c0[2]  # the rest arm from the centre
    inv_dt = 1.0 / dt
    n0, n1, n2 = anchor[AXIS] * inv_dt, anchor[AXIS + 1] * inv_dt, anchor[AXIS + 2] * inv_dt  # the turn's axis, per second
    u0, u1, u2 = u[p, 0], u[p, 1], u[p, 2]
    consts = (rv, rd, x0, x1, x2, d0, d1, d2, n0, n1, n2, u0, u1, u2, inv_dt, dt)
    # one loop per kind of pickup (its branches folded away: the loop vectorises)
    if kind == 1 and k < 0:
        _reading_frames(True, False, comp, pose, c, n, consts, R0p[p], k, Y)
    elif kind == 1:
        _reading_frames(True, True, comp, pose, c, n, consts, R0p[p], k, Y)
    elif k < 0:
        _reading_frames(False, False, comp, pose, c, n, consts, R0p[p], k, Y)
    else:
        _reading_frames(False, True, comp, pose, c, n, consts, R0p[p], k, Y)


@helper
def _reading_frames(velocity, material, comp, pose, c, n, consts, Q, k, Y):
    """The frames of :func:`_reading` of a velocity pickup (else displacement) along a
    material axis ``k`` (else a spatial direction); ``Q`` its rest rotation."""
    rv, rd, x0, x1, x2, d0, d1, d2, n0, n1, n2, u0, u1, u2, inv_dt, dt = consts
    Q00, Q01, Q02, Q10, Q11, Q12, Q20, Q21, Q22 = Q[0, 0], Q[0, 1], Q[0, 2], Q[1, 0], Q[1, 1], Q[1, 2], Q[2, 0], Q[2, 1], Q[2, 2]
    R00r, R01r, R02r, R10r, R11r, R12r = pose[P_ROT], pose[P_ROT + 1], pose[P_ROT + 2], pose[P_ROT + 3], pose[P_ROT + 4], pose[P_ROT + 5]
    R20r, R21r, R22r, Wr, er_row, sr_row = pose[P_ROT + 6], pose[P_ROT + 7], pose[P_ROT + 8], pose[P_W], pose[P_EREF], pose[P_SREF]
    V0r, V1r, V2r, C0r, C1r, C2r = pose[P_VEL], pose[P_VEL + 1], pose[P_VEL + 2], pose[P_CENTRE], pose[P_CENTRE + 1], pose[P_CENTRE + 2]
    D0r, D1r, D2r = comp[c], comp[c + 1], comp[c + 2]
    for i in range(n):
        R00, R01, R02, R10, R11, R12 = R00r[i], R01r[i], R02r[i], R10r[i], R11r[i], R12r[i]
        R20, R21, R22, w = R20r[i], R21r[i], R22r[i], Wr[i]
        wx, wy, wz = w * n0, w * n1, w * n2
        bx = R00 * wx + R10 * wy + R20 * wz  # ω in the rigid frame: Rᵀ ω
        by = R01 * wx + R11 * wy + R21 * wz
        bz = R02 * wx + R12 * wy + R22 * wz
        m0 = R00 * d0 + R01 * d1 + R02 * d2  # the arm, turned: m = R (x − c0)
        m1 = R10 * d0 + R11 * d1 + R12 * d2
        m2 = R20 * d0 + R21 * d1 + R22 * d2
        if velocity:  # the rigid velocity at the point: v_c + ω × m
            r0 = V0r[i] * inv_dt + wy * m2 - wz * m1
            r1 = V1r[i] * inv_dt + wz * m0 - wx * m2
            r2 = V2r[i] * inv_dt + wx * m1 - wy * m0
        else:  # its rigid displacement: c + m − x
            r0, r1, r2 = C0r[i] + m0 - x0, C1r[i] + m1 - x1, C2r[i] + m2 - x2
        # the pickup's direction in the rigid frame (g) and in space (us)
        if material:
            g0, g1, g2 = u0, u1, u2
            us0 = R00 * g0 + R01 * g1 + R02 * g2
            us1 = R10 * g0 + R11 * g1 + R12 * g2
            us2 = R20 * g0 + R21 * g1 + R22 * g2
        else:
            us0, us1, us2 = u0, u1, u2
            g0 = R00 * us0 + R10 * us1 + R20 * us2
            g1 = R01 * us0 + R11 * us1 + R21 * us2
            g2 = R02 * us0 + R12 * us1 + R22 * us2
        D0, D1, D2 = D0r[i], D1r[i], D2r[i]
        y = us0 * r0 + us1 * r1 + us2 * r2
        if velocity:
            # − the removed field; g·ḋ; (g × ω_b)·d: the turn of the elastic displacement
            y += -rv * er_row[i] + g0 * comp[c + 3, i] + g1 * comp[c + 4, i] + g2 * comp[c + 5, i]
            y += (g1 * bz - g2 * by) * D0 + (g2 * bx - g0 * bz) * D1 + (g0 * by - g1 * bx) * D2
        else:
            y += -rd - rv * dt * sr_row[i] + g0 * D0 + g1 * D1 + g2 * D2
        if material:
            # a material axis turns with the section: w · (e_k × R0pᵀ Rᵀ r)
            t0 = R00 * r0 + R10 * r1 + R20 * r2
            t1 = R01 * r0 + R11 * r1 + R21 * r2
            t2 = R02 * r0 + R12 * r1 + R22 * r2
            l0 = Q00 * t0 + Q10 * t1 + Q20 * t2
            l1 = Q01 * t0 + Q11 * t1 + Q21 * t2
            l2 = Q02 * t0 + Q12 * t1 + Q22 * t2
            if k == 0:  # e_k × l
                h0, h1, h2 = 0.0, -l2, l1
            elif k == 1:
                h0, h1, h2 = l2, 0.0, -l0
            else:
                h0, h1, h2 = -l1, l0, 0.0
            y += h0 * comp[c + 6, i] + h1 * comp[c + 7, i] + h2 * comp[c + 8, i]
        Y[i] = y


@kernel
def carried_output(comp, n, S0, stride, anchor, ref, ref_decay, u, axis, R0p, x, c0, code, dt, out, pose, Y):
    """Write ``n`` frames of the pickups of a beam whose elastic motion ``comp`` rides on
    the rigid motion of ``anchor``, minus the rigid field the synth removes (first order
    in the elastic state, as the nonlinear pickups read it; docs/theory.md §10.5), the
    pose in closed form at every frame.

    Parameters
    ----------
    comp : (CHANNELS·P, ≥ n)
        Per pickup, the elastic displacement ``d``, velocity ``ḋ`` and rotation ``w`` at
        its point (strain: its strain in row 0) at frames ``i`` (steps ``S0 + i·stride``).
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
    pose : (POSE_LEN, ≥ n), Y : (≥ n,)
        Scratch.
    """
    P = code.shape[0]
    pose_exact(S0, stride, n, anchor, ref[2 * P], ref_decay, pose)
    for p in range(P):
        _reading(comp, pose, n, p, P, anchor, ref, u, axis, R0p, x, c0, code, dt, Y)
        for i in range(n):
            out[i, p] = Y[i]


@helper
def _carried_check(q, v, omega2, level, hp_state, idx):
    """The check on the grid (as ``_voice_kernels._bank_check``): flush the modes below
    ``level[0]``, their energy into ``level[2]``, the modes still nonzero into ``idx``
    (ascending; how many returned), the high-pass state never subnormal."""
    total = 0.0
    na = 0
    for k in range(q.shape[0]):
        e = 0.5 * (v[k] * v[k] + omega2[k] * q[k] * q[k])
        if e < level[0]:
            q[k] = 0.0
            v[k] = 0.0
        if q[k] != 0.0 or v[k] != 0.0:
            idx[na] = k
            na += 1
        total += e
    level[2] = total
    for p in range(hp_state.shape[0]):
        for c in range(2):
            if abs(hp_state[p, c]) < 1e-200:
                hp_state[p, c] = 0.0
    return na


@kernel
def carried_block(q, v, A, chan, chan_w, chan_v, n, comp, out, S0, K, anchor, ref, ref_decay, u, axis, R0p, x, c0, code,
                  dt, omega2, level, rigid_energy, free_level, frees, frame0, check_every, hp, has_hp, hp_state, scratch,
                  idx, pose):  # fmt: skip
    """``n`` frames of a carried linear voice into ``out[:n]`` in one call. On the grid of
    ``check_every`` frames the modes are flushed and, if ``frees``, all zeroed once their
    energy is below ``free_level`` less the rigid one (``rigid_energy`` at the anchor,
    decayed), the voice stopped when both together are below it; between, frames inner: the modes stepped
    (``_voice_kernels._step_record``, the modes not exactly 0 only), the elastic
    channels ``chan`` summed over them (``comp[chan[a]] = Σ_k chan_w[a, k]·(q or v)_k``,
    ``v`` where ``chan_v[a]``; the other rows of ``comp`` stay 0), the pose track
    (:func:`pose_track`), the pickups on it (:func:`carried_output`'s reading) and the
    output high-pass. Returns the frame where it stopped (the rest is 0), or −1;
    ``level`` as in ``linear_voice_advance`` and ``level[3]`` the rigid energy at the last
    check. ``scratch`` ``(2M + 5, ≥ n)``: the modes' ``Q``, ``V``, the transition's rows
    and the reading; ``idx (M,)`` int."""
    M, P = q.shape[0], code.shape[0]
    Q, V, A4, Y = scratch[:M], scratch[M : 2 * M], scratch[2 * M : 2 * M + 4], scratch[2 * M + 4]
    for k in range(M):
        A4[0, k], A4[1, k], A4[2, k], A4[3, k] = A[k, 0, 0], A[k, 0, 1], A[k, 1, 0], A[k, 1, 1]
    na = 0
    for k in range(M):  # the modes not exactly 0 (any superset gives the same bits)
        if q[k] != 0.0 or v[k] != 0.0:
            idx[na] = k
            na += 1
    done = 0
    while done < n:
        f = frame0 + done
        m = min(n - done, check_every - f % check_every)
        S = S0 + done * K
        if f % check_every == 0:
            na = _carried_check(q, v, omega2, level, hp_state, idx)
            e = decay_sum(S - anchor[S_], anchor[A_BEFORE], anchor[A_AFTER])[0]
            er = rigid_energy * e * e
            level[1], level[3] = (free_level - er if frees else -1.0), er
            if frees and level[2] < free_level - er:  # the elastic part is gone: the rigid motion sounds on
                for k in range(M):
                    q[k] = 0.0
                    v[k] = 0.0
                na = 0
            if frees and level[2] + er < free_level:
                for j in range(done, n):
                    for p in range(P):
                        out[j, p] = 0.0
                for k in range(M):
                    q[k] = 0.0
                    v[k] = 0.0
                return done
        _step_record(q, v, A4, idx, na, m, Q, V)
        for a in range(chan.shape[0]):
            row, wa, X = comp[chan[a]], chan_w[a], V if chan_v[a] else Q
            for j in range(m):
                row[j] = 0.0
            for b in range(na):  # the modes in order (vectorised over frames)
                w, Xk = wa[idx[b]], X[b]
                for j in range(m):
                    row[j] += w * Xk[j]
        pose_track(S, K, m, f, check_every, anchor, ref[2 * P], ref_decay, pose)
        for p in range(P):
            _reading(comp, pose, m, p, P, anchor, ref, u, axis, R0p, x, c0, code, dt, Y)
            _highpass_into(Y, m, hp, has_hp, hp_state[p], out, done, p)
        done += m
    return -1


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
