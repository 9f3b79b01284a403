"""Numba kernel of the pickups (array-only; see ``pickup.py``).

Reads the recorded node rows ``r (3), q (4), ξ (6)`` that every scheme writes and
turns them into one output sample per pickup and step.
"""
from __future__ import annotations

import math

from .._numba import kernel
from ..model.lie import cayinv_s, qconjmul_s, qrot_s, qrotT_s

DISPLACEMENT, VELOCITY, ACCELERATION, STRAIN = 0, 1, 2, 3


@kernel
def pickup_signals(
    rec, n_steps, cols, frac, code, axis, direction, surface_m, rest, inv_h, dt, prev, out,
    linear, rest_qa, rest_qb, rest_ra, rest_rb, offset,
):  # fmt: skip
    """Write ``out[i, p]`` for steps ``i < n_steps`` and pickups ``p``.

    Parameters
    ----------
    rec : (≥ n_steps, k, 13)
        Recorded node rows.
    cols : (2, P) int
        Columns of ``rec`` holding the two nodes ``a``, ``b`` around each pickup.
    frac : (P,)
        Interpolation weight of node b.
    code : (P,) int
        Quantity (0 displacement, 1 velocity, 2 acceleration, 3 strain).
    axis : (P,) int
        Material axis 0–2, or −1 for the spatial ``direction``.
    direction : (P, 3)
    surface_m : (P,)
        Distance from the neutral axis to the surface fibre (m), for strain.
    rest : (P, 3)
        Rest position of the pickup point (m).
    inv_h, dt : float
        1/element length (1/m), step (s).
    prev : (P,)
        Velocity signal of the previous step (for acceleration), updated in place.
    out : (≥ n_steps, P)
    linear : bool or None
        Read a linearised model linearly: directions and velocities are turned by the
        *rest* rotations, and the strain is ``(δ_b − δ_a)/h`` of the rest-frame
        perturbations (straight beam), so every output is linear in the state.
        ``None``: a nonlinear model without strain pickups; numba prunes the strain and
        linear branches, so such pickups compile only the kinematic ones.
    rest_qa, rest_qb, rest_ra, rest_rb : (P, 4), (P, 4), (P, 3), (P, 3)
        Rest quaternions and positions of the two nodes of each pickup.
    offset : (P, 3)
        Body-frame offset ``(0, y, z)`` (m) of the point read (``surface_offset_m``):
        displacement ``r + R o`` (``rest`` includes the rest arm) and velocity
        ``R (V + Ω × o)``, at each node, interpolated. A linear model turns the arm by
        the recorded rotation (second order in the state).
    """
    n_p = cols.shape[1]
    for i in range(n_steps):
        for p in range(n_p):
            A = rec[i, cols[0, p]]
            B = rec[i, cols[1, p]]
            t = frac[p]
            c = code[p]
            if linear is None:
                pass
            elif c == STRAIN and linear:
                # δω = 2 vec(q0⁻¹ q)/w and δu = R0ᵀ(r − r0) at both nodes
                aw, ax, ay, az = qconjmul_s(rest_qa[p, 0], rest_qa[p, 1], rest_qa[p, 2], rest_qa[p, 3], A[3], A[4], A[5], A[6])
                bw, bx, by, bz = qconjmul_s(rest_qb[p, 0], rest_qb[p, 1], rest_qb[p, 2], rest_qb[p, 3], B[3], B[4], B[5], B[6])
                ua = qrotT_s(rest_qa[p, 0], rest_qa[p, 1], rest_qa[p, 2], rest_qa[p, 3],
                             A[0] - rest_ra[p, 0], A[1] - rest_ra[p, 1], A[2] - rest_ra[p, 2])  # fmt: skip
                ub = qrotT_s(rest_qb[p, 0], rest_qb[p, 1], rest_qb[p, 2], rest_qb[p, 3],
                             B[0] - rest_rb[p, 0], B[1] - rest_rb[p, 1], B[2] - rest_rb[p, 2])  # fmt: skip
                stretch = (ub[0] - ua[0]) * inv_h
                if axis[p] == 1:
                    out[i, p] = stretch - surface_m[p] * 2.0 * (bz / bw - az / aw) * inv_h
                else:
                    out[i, p] = stretch + surface_m[p] * 2.0 * (by / bw - ay / aw) * inv_h
                continue
            elif c == STRAIN:
                rw, rx, ry, rz = qconjmul_s(A[3], A[4], A[5], A[6], B[3], B[4], B[5], B[6])
                if rw < 0.0:
                    rw, rx, ry, rz = -rw, -rx, -ry, -rz
                d0, d1, d2 = qrotT_s(A[3], A[4], A[5], A[6], B[0] - A[0], B[1] - A[1], B[2] - A[2])
                x = cayinv_s(rw, rx, ry, rz, d0, d1, d2)
                stretch = x[3] * inv_h - 1.0
                if axis[p] == 1:
                    out[i, p] = stretch - surface_m[p] * x[2] * inv_h
                else:
                    out[i, p] = stretch + surface_m[p] * x[1] * inv_h
                continue
            # direction: spatial, or a material axis of the interpolated section
            # the rotations that turn body vectors: the current ones, or the rest ones
            if linear is not None and linear:
                qa0, qa1, qa2, qa3 = rest_qa[p, 0], rest_qa[p, 1], rest_qa[p, 2], rest_qa[p, 3]
                qb0, qb1, qb2, qb3 = rest_qb[p, 0], rest_qb[p, 1], rest_qb[p, 2], rest_qb[p, 3]
            else:
                qa0, qa1, qa2, qa3 = A[3], A[4], A[5], A[6]
                qb0, qb1, qb2, qb3 = B[3], B[4], B[5], B[6]
            if axis[p] >= 0:
                s = 1.0 if qa0 * qb0 + qa1 * qb1 + qa2 * qb2 + qa3 * qb3 >= 0.0 else -1.0
                qw = (1.0 - t) * qa0 + t * s * qb0
                qx = (1.0 - t) * qa1 + t * s * qb1
                qy = (1.0 - t) * qa2 + t * s * qb2
                qz = (1.0 - t) * qa3 + t * s * qb3
                inv = 1.0 / math.sqrt(qw * qw + qx * qx + qy * qy + qz * qz)
                e0 = 1.0 if axis[p] == 0 else 0.0
                e1 = 1.0 if axis[p] == 1 else 0.0
                e2 = 1.0 if axis[p] == 2 else 0.0
                u0, u1, u2 = qrot_s(qw * inv, qx * inv, qy * inv, qz * inv, e0, e1, e2)
            else:
                u0, u1, u2 = direction[p, 0], direction[p, 1], direction[p, 2]
            o0, o1, o2 = offset[p, 0], offset[p, 1], offset[p, 2]
            if c == DISPLACEMENT:
                ra0, ra1, ra2 = qrot_s(A[3], A[4], A[5], A[6], o0, o1, o2)
                rb0, rb1, rb2 = qrot_s(B[3], B[4], B[5], B[6], o0, o1, o2)
                x0 = (1.0 - t) * (A[0] + ra0) + t * (B[0] + rb0) - rest[p, 0]
                x1 = (1.0 - t) * (A[1] + ra1) + t * (B[1] + rb1) - rest[p, 1]
                x2 = (1.0 - t) * (A[2] + ra2) + t * (B[2] + rb2) - rest[p, 2]
                out[i, p] = x0 * u0 + x1 * u1 + x2 * u2
                continue
            # body velocity of the point: V + Ω × o
            va0, va1, va2 = qrot_s(qa0, qa1, qa2, qa3, A[10] + A[8] * o2 - A[9] * o1,
                                   A[11] + A[9] * o0 - A[7] * o2, A[12] + A[7] * o1 - A[8] * o0)
            vb0, vb1, vb2 = qrot_s(qb0, qb1, qb2, qb3, B[10] + B[8] * o2 - B[9] * o1,
                                   B[11] + B[9] * o0 - B[7] * o2, B[12] + B[7] * o1 - B[8] * o0)
            v = ((1.0 - t) * va0 + t * vb0) * u0 + ((1.0 - t) * va1 + t * vb1) * u1 + ((1.0 - t) * va2 + t * vb2) * u2
            if c == VELOCITY:
                out[i, p] = v
            else:
                out[i, p] = (v - prev[p]) / dt
            prev[p] = v


@kernel
def subtract_rigid(pk, n_steps, step0, ref, code, decay, dt):
    """Remove a free beam's rigid-body field from per-step pickup signals, in place
    (``engine/rigid.py``; no allocation).

    ``ref = (v (P), d (P), s)``: the field ``v`` (m/s) refreshed after global step
    ``s − 1`` and the displacement ``d`` (m) removed up to it. The record of global step
    ``s + k`` is after that step: velocity pickups (code 1) lose ``v e^{−a (k+1)}``,
    displacement pickups (code 0) ``d + v Δt Σ_{i≤k} e^{−a (i+1)}`` (``a = decay``: the
    drag α Δt per step).
    """
    n_p = code.shape[0]
    s_ref = ref[2 * n_p]
    for i in range(n_steps):
        k = float(step0 + i) - s_ref
        e = math.exp(-decay * (k + 1.0))  # the record is after the step: one more decay
        if decay == 0.0:
            ramp = k + 1.0
        else:
            ramp = math.exp(-decay) * (-math.expm1(-decay * (k + 1.0)) / -math.expm1(-decay))
        for p in range(n_p):
            if code[p] == VELOCITY:
                pk[i, p] -= e * ref[p]
            elif code[p] == DISPLACEMENT:
                pk[i, p] -= ref[n_p + p] + dt * ramp * ref[p]
