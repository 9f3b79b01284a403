"""What a voice's hop check and hand-off take inside ``process()``: numba kernels of a free
beam's hop check (the split of its state into the rigid motion and the elastic motion it
carries, docs/theory.md §10.5, ``carried.RigidFrame.split``, and the shift a turn leaves
out of a carried voice), into preallocated arrays: the hop check allocates nothing; and
the leapfrog's transitions. Array-only.

The kernels estimate what :meth:`~reissner_audio.engine.carried.RigidFrame.split`
computes (the same formulas, summed in another order: equal to round-off); a hand-off
takes the split itself.
"""
from __future__ import annotations

import math

import numpy as np

from .._numba import helper, kernel
from ..model.lie import dcayinvT_s, qconjmul_s, qrot_s, qrotT_s
from ._carried_kernels import rigid_newton

# the ``out`` layout of split_estimate: rigid kinetic energy (J), the body angular velocity ω_b (rad/s)
EST_ENERGY, EST_OMEGA_B = 0, 1
EST_LEN = 4


@helper
def _cross(a0, a1, a2, b0, b1, b2):
    return a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0


@kernel
def split_estimate(q, r, xi, q0, r0, BJ, J, inv_locked, mid, c0, inv_inertia_c, mass, G, delta, ddelta, out):
    """``delta, ddelta (n, 6)``: the elastic motion in the frame ``G`` that moves with the
    beam (``rigid_newton``), ``ddelta = dτ⁻¹_δ (ξ − Ad_{E⁻¹} ζ)``; ``out``: the rigid
    energy and the body angular velocity ``ω_b = 𝕀_c⁻¹ Rᵀ L_c`` (docs/theory.md §10.5)."""
    n = q.shape[0]
    rigid_newton(q, r, q0, r0, BJ, inv_locked, mid, 1e-12, G, delta)
    gw, gx, gy, gz, p0, p1, p2 = G[0], G[1], G[2], G[3], G[4], G[5], G[6]
    # spatial momentum (L about the origin, P)
    L0 = L1 = L2 = P0 = P1 = P2 = 0.0
    for j in range(n):
        mu = [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
        for a in range(6):
            acc = 0.0
            for b in range(6):
                acc += J[j, a, b] * xi[j, b]
            mu[a] = acc
        qw, qx, qy, qz = q[j, 0], q[j, 1], q[j, 2], q[j, 3]
        m0, m1, m2 = qrot_s(qw, qx, qy, qz, mu[0], mu[1], mu[2])
        f0, f1, f2 = qrot_s(qw, qx, qy, qz, mu[3], mu[4], mu[5])
        c_0, c_1, c_2 = _cross(r[j, 0], r[j, 1], r[j, 2], f0, f1, f2)
        L0, L1, L2 = L0 + m0 + c_0, L1 + m1 + c_1, L2 + m2 + c_2
        P0, P1, P2 = P0 + f0, P1 + f1, P2 + f2
    # ζ = 𝕀⁻¹ (Rᵀ (L − p × P), Rᵀ P)
    c_0, c_1, c_2 = _cross(p0, p1, p2, P0, P1, P2)
    a0, a1, a2 = qrotT_s(gw, gx, gy, gz, L0 - c_0, L1 - c_1, L2 - c_2)
    b0, b1, b2 = qrotT_s(gw, gx, gy, gz, P0, P1, P2)
    mom = (a0, a1, a2, b0, b1, b2)
    z = [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
    for i in range(6):
        acc = 0.0
        for k in range(6):
            acc += inv_locked[i, k] * mom[k]
        z[i] = acc
    for j in range(n):
        ew, ex, ey, ez = qconjmul_s(gw, gx, gy, gz, q[j, 0], q[j, 1], q[j, 2], q[j, 3])
        e0, e1, e2 = qrotT_s(gw, gx, gy, gz, r[j, 0] - p0, r[j, 1] - p1, r[j, 2] - p2)
        w0, w1, w2 = qrotT_s(ew, ex, ey, ez, z[0], z[1], z[2])
        c_0, c_1, c_2 = _cross(z[0], z[1], z[2], e0, e1, e2)
        v0, v1, v2 = qrotT_s(ew, ex, ey, ez, z[3] + c_0, z[4] + c_1, z[5] + c_2)
        y = (xi[j, 0] - w0, xi[j, 1] - w1, xi[j, 2] - w2, xi[j, 3] - v0, xi[j, 4] - v1, xi[j, 5] - v2)
        x = delta[j]
        for i in range(6):
            e = [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
            e[i] = 1.0
            row = dcayinvT_s(x[0], x[1], x[2], x[3], x[4], x[5], e[0], e[1], e[2], e[3], e[4], e[5])
            acc = 0.0
            for k in range(6):
                acc += row[k] * y[k]
            ddelta[j, i] = acc
    # the rigid body about its centre: energy and body angular velocity
    s0, s1, s2 = qrot_s(gw, gx, gy, gz, c0[0], c0[1], c0[2])
    k0, k1, k2 = _cross(s0 + p0, s1 + p1, s2 + p2, P0, P1, P2)
    l0, l1, l2 = qrotT_s(gw, gx, gy, gz, L0 - k0, L1 - k1, L2 - k2)
    lb = (l0, l1, l2)
    wl = 0.0
    for i in range(3):
        acc = 0.0
        for k in range(3):
            acc += inv_inertia_c[i, k] * lb[k]
        out[EST_OMEGA_B + i] = acc
        wl += acc * lb[i]
    out[EST_ENERGY] = 0.5 * ((P0 * P0 + P1 * P1 + P2 * P2) / mass + wl)


@kernel
def spin_shift(w_b, coriolis, omega2, G):
    """The relative shift a turn at body angular velocity ``w_b`` leaves out of a carried
    voice (its NumPy reference: ``tests/reference_solutions.spin_cents``): centrifugal ``2 (|Ω|/ω_min)²`` on the lowest elastic
    mode plus the largest second-order Coriolis sum ``Σ_k G_ik² / 2|ω_i² − ω_k²|``
    (``G = Σ_a w_a coriolis[a]``, written into ``G``; ``inf``: a degenerate pair it couples).
    ``coriolis (3, E, E)`` and ``omega2 (E,)`` of the elastic modes only."""
    E = omega2.shape[0]
    w = math.sqrt(w_b[0] * w_b[0] + w_b[1] * w_b[1] + w_b[2] * w_b[2])
    if w == 0.0 or E == 0:
        return 0.0
    low = omega2[0]
    for i in range(E):
        low = min(low, omega2[i])
    centrifugal = 2.0 * (w / math.sqrt(low)) ** 2
    floor = (1e-9 * w) ** 2  # (round-off couplings: none)
    for i in range(E):
        for k in range(E):
            G[i, k] = w_b[0] * coriolis[0, i, k] + w_b[1] * coriolis[1, i, k] + w_b[2] * coriolis[2, i, k]
    top = 0.0
    for i in range(E):
        acc = 0.0
        for k in range(E):
            g2 = G[i, k] * G[i, k]
            if k != i and g2 > floor:
                acc += g2 / (2.0 * abs(omega2[i] - omega2[k]))
        top = max(top, acc)
    return centrifugal + top


def leapfrog_transitions(omega: np.ndarray, gamma: np.ndarray, dt: float, n_steps: int) -> np.ndarray:
    """``(M, 2, 2)``: ``n_steps`` (any sign) steps of the leapfrog of docs/theory.md §5.4,
    ``v⁺ = c v − Δt ω² q, q⁺ = q + Δt v⁺`` (``c = 1 − 2γΔt``), per mode (a voice's
    linearised explicit scheme)."""
    c = 1.0 - 2 * gamma * dt
    A1 = np.zeros((len(omega), 2, 2))
    A1[:, 0, 0], A1[:, 0, 1] = 1.0 - (omega * dt) ** 2, dt * c
    A1[:, 1, 0], A1[:, 1, 1] = -omega * omega * dt, c
    if n_steps < 0:
        A1, n_steps = np.linalg.inv(A1), -n_steps
    return np.linalg.matrix_power(A1, n_steps)
