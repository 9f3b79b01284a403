"""Numba kernel of the linear modal model (docs/theory.md §5): one two-pole resonator per mode.

Array-only. Modal coordinates ``qm`` (displacement) and ``vm`` (velocity) of
mass-normalised modes advance by a per-mode 2×2 transition ``[q, v] ← A [q, v] + B p``,
where ``p`` is the modal force of the step (held over the step).
"""
from __future__ import annotations

import math

from ..audio._excitation_kernels import hammer_force
from .._numba import kernel


SMALLEST_NORMAL = 2.2250738585072014e-308  # below it a mode's state is flushed to 0


@kernel
def modal_advance(
    qm, vm, A, B, dt, n_steps, load_modal, load_chan, signals,
    step0, ham_modal, ham_rest, ham_par, ham_state,
    rec_shape, rec_rest_q, rec_rest_r, rec_out, force_buf,
):  # fmt: skip
    """Advance ``n_steps`` steps.

    Parameters
    ----------
    qm, vm : (M,)
        Modal displacement and velocity, updated in place.
    A : (M, 2, 2), B : (M, 2)
        Per-mode transition of ``[q, v]`` and response to a unit modal force.
    dt : float
        Step (s), for the hammers.
    load_modal : (m, M)
        Modal force of load entry ``i`` per unit signal.
    load_chan : (m,)
        Signal channel of each load entry.
    signals : (n_channels, ≥ n_steps)
    step0 : int
        Global index of the first step (hammer start times).
    ham_modal, ham_rest : (n_h, M), (n_h,)
        Contact position of each hammer along its direction: ``rest + ham_modal · q``;
        its felt force enters the modes as ``F ham_modal``.
    ham_par, ham_state : (n_h, 7), (n_h, 3)
        Hammer parameters and state (``_excitation_kernels``).
    rec_shape : (k, 6, M)
        Mode-shape rows of the recorded nodes.
    rec_rest_q, rec_rest_r : (k, 4), (k, 3)
        Rest configuration of the recorded nodes.
    rec_out : (≥ n_steps, k, 13)
        Receives ``r, q, ξ`` of each recorded node (first-order reconstruction
        ``H = H0 τ(δ)``: ``r = r0 + R0 δ_v``, ``q = q0 ⊗ (1, δ_ω/2)``).
    force_buf : (M,)
        Scratch.

    Returns
    -------
    (step, node) : ``(-1, -1)`` or the step where a modal state stopped being finite.
    """
    M = qm.shape[0]
    n_loads = load_chan.shape[0]
    for step in range(n_steps):
        for k in range(M):
            force_buf[k] = 0.0
        for i in range(n_loads):
            a = signals[load_chan[i], step]
            if a != 0.0:
                for k in range(M):
                    force_buf[k] += a * load_modal[i, k]
        for i in range(ham_modal.shape[0]):
            surface = ham_rest[i]
            for k in range(M):
                surface += ham_modal[i, k] * qm[k]
            f = hammer_force(ham_par, ham_state, i, step0 + step, surface, dt)
            if f != 0.0:
                for k in range(M):
                    force_buf[k] += f * ham_modal[i, k]
        total = 0.0
        for k in range(M):
            q, v, p = qm[k], vm[k], force_buf[k]
            qn = A[k, 0, 0] * q + A[k, 0, 1] * v + B[k, 0] * p
            vn = A[k, 1, 0] * q + A[k, 1, 1] * v + B[k, 1] * p
            if abs(qn) < SMALLEST_NORMAL:  # a decayed mode: no subnormal arithmetic (slow)
                qn = 0.0
            if abs(vn) < SMALLEST_NORMAL:
                vn = 0.0
            qm[k] = qn
            vm[k] = vn
            total += abs(qn) + abs(vn)
        if not (total < 1e300):
            return step, 0
        for n in range(rec_shape.shape[0]):
            d = rec_out[step, n]
            for c in range(13):
                d[c] = 0.0
            for k in range(M):
                for c in range(6):
                    d[7 + c] += rec_shape[n, c, k] * vm[k]
                    d[c] += rec_shape[n, c, k] * qm[k]  # δ in slots 0..5 for now
            w0, w1, w2, u0, u1, u2 = d[0], d[1], d[2], d[3], d[4], d[5]
            qw, qx, qy, qz = rec_rest_q[n, 0], rec_rest_q[n, 1], rec_rest_q[n, 2], rec_rest_q[n, 3]
            # r = r0 + R0 u  (R0 u = u + 2 qw (qv × u) + 2 qv × (qv × u))
            t0 = 2.0 * (qy * u2 - qz * u1)
            t1 = 2.0 * (qz * u0 - qx * u2)
            t2 = 2.0 * (qx * u1 - qy * u0)
            d[0] = rec_rest_r[n, 0] + u0 + qw * t0 + (qy * t2 - qz * t1)
            d[1] = rec_rest_r[n, 1] + u1 + qw * t1 + (qz * t0 - qx * t2)
            d[2] = rec_rest_r[n, 2] + u2 + qw * t2 + (qx * t1 - qy * t0)
            # q = q0 ⊗ (1, ω/2), normalised
            a0, a1, a2 = 0.5 * w0, 0.5 * w1, 0.5 * w2
            nw = qw - qx * a0 - qy * a1 - qz * a2
            nx = qx + qw * a0 + qy * a2 - qz * a1
            ny = qy + qw * a1 - qx * a2 + qz * a0
            nz = qz + qw * a2 + qx * a1 - qy * a0
            inv = 1.0 / math.sqrt(nw * nw + nx * nx + ny * ny + nz * nz)
            d[3] = nw * inv
            d[4] = nx * inv
            d[5] = ny * inv
            d[6] = nz * inv
    return -1, -1
