"""Numba kernel of the pickups (array-only; see ``pickup.py``).

Reads the recorded node rows ``r (3), q (4), ξ (6)`` that every scheme writes and
turns them into one output sample per pickup and step.
"""
from __future__ import annotations

import math

from ._numba import kernel
from .lie import cayinv_s, qconjmul_s, qrot_s, qrotT_s

DISPLACEMENT, VELOCITY, ACCELERATION, STRAIN = 0, 1, 2, 3


@kernel
def pickup_signals(rec, n_steps, col_a, col_b, frac, code, axis, direction, surface_m, rest, inv_h, dt, prev, out):
    """Write ``out[i, p]`` for steps ``i < n_steps`` and pickups ``p``.

    Parameters
    ----------
    rec : (≥ n_steps, k, 13)
        Recorded node rows.
    col_a, col_b : (P,) int
        Columns of ``rec`` holding the two nodes around each pickup.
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
    """
    n_p = col_a.shape[0]
    for i in range(n_steps):
        for p in range(n_p):
            A = rec[i, col_a[p]]
            B = rec[i, col_b[p]]
            t = frac[p]
            c = code[p]
            if c == STRAIN:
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
            if axis[p] >= 0:
                s = 1.0 if A[3] * B[3] + A[4] * B[4] + A[5] * B[5] + A[6] * B[6] >= 0.0 else -1.0
                qw = (1.0 - t) * A[3] + t * s * B[3]
                qx = (1.0 - t) * A[4] + t * s * B[4]
                qy = (1.0 - t) * A[5] + t * s * B[5]
                qz = (1.0 - t) * A[6] + t * s * B[6]
                inv = 1.0 / math.sqrt(qw * qw + qx * qx + qy * qy + qz * qz)
                e0 = 1.0 if axis[p] == 0 else 0.0
                e1 = 1.0 if axis[p] == 1 else 0.0
                e2 = 1.0 if axis[p] == 2 else 0.0
                u0, u1, u2 = qrot_s(qw * inv, qx * inv, qy * inv, qz * inv, e0, e1, e2)
            else:
                u0, u1, u2 = direction[p, 0], direction[p, 1], direction[p, 2]
            if c == DISPLACEMENT:
                x0 = (1.0 - t) * A[0] + t * B[0] - rest[p, 0]
                x1 = (1.0 - t) * A[1] + t * B[1] - rest[p, 1]
                x2 = (1.0 - t) * A[2] + t * B[2] - rest[p, 2]
                out[i, p] = x0 * u0 + x1 * u1 + x2 * u2
                continue
            va0, va1, va2 = qrot_s(A[3], A[4], A[5], A[6], A[10], A[11], A[12])
            vb0, vb1, vb2 = qrot_s(B[3], B[4], B[5], B[6], B[10], B[11], B[12])
            v = ((1.0 - t) * va0 + t * vb0) * u0 + ((1.0 - t) * va1 + t * vb1) * u1 + ((1.0 - t) * va2 + t * vb2) * u2
            if c == VELOCITY:
                out[i, p] = v
            else:
                out[i, p] = (v - prev[p]) / dt
            prev[p] = v
