"""Numba kernel of a linear voice (docs/theory.md §10.4, docs/instrument.md): the modes
below the output's passband, each stepped exactly at the output rate, heard through
precomputed modal pickup weights, then the output high-pass. Array-only."""
from __future__ import annotations

from .._numba import kernel
from ..model.lie import dcayinvT_s


@kernel
def linear_voice_advance(q, v, A, wq, wv, n, out, hp, has_hp, hp_state, omega2, level, frame0, check_every):
    """Write ``n`` output frames of a free linear voice into ``out[:n]``; return the
    frame where it fell below its free level (its remaining output is 0), or ``-1``.

    Parameters
    ----------
    q, v : (M,)
        Modal displacement and velocity at the time of the next frame, updated in place.
    A : (M, 2, 2)
        Exact one-frame transition of each mode (impulse invariant).
    wq, wv : (P, M)
        Output of each pickup per unit ``q`` and ``v``.
    out : (≥ n, P)
    hp : (5,), has_hp : bool, hp_state : (P, 2)
        The output biquad (``_filter_kernels.biquad_inplace`` form) and its state.
    omega2 : (M,)
        ω² of each mode (energy ``½(v² + ω² q²)``).
    level : (4,)
        ``[flush energy, free energy, energy at the last check (out), spare]`` (J per
        mass-normalised unit): at every frame ``frame0 + i`` that is a multiple of
        ``check_every`` a mode below the flush energy is set to exactly 0 (no state
        ever decays into subnormal numbers, nor does the high-pass state) and a voice
        below the free energy, or with every mode zeroed, stops.
    """
    M = q.shape[0]
    P = wq.shape[0]
    b0, b1, b2, a1, a2 = hp[0], hp[1], hp[2], hp[3], hp[4]
    for i in range(n):
        if (frame0 + i) % check_every == 0:
            total = 0.0
            for k in range(M):
                e = 0.5 * (v[k] * v[k] + omega2[k] * q[k] * q[k])
                if e < level[0]:
                    q[k] = 0.0
                    v[k] = 0.0
                total += e
            level[2] = total
            for p in range(P):  # the high-pass's own tail: never subnormal either
                for c in range(2):
                    if abs(hp_state[p, c]) < 1e-200:
                        hp_state[p, c] = 0.0
            if total < level[1] or total == 0.0:
                for j in range(i, n):
                    for p in range(P):
                        out[j, p] = 0.0
                for p in range(P):
                    hp_state[p, 0] = 0.0
                    hp_state[p, 1] = 0.0
                for k in range(M):
                    q[k] = 0.0
                    v[k] = 0.0
                return i
        for p in range(P):
            y = 0.0
            for k in range(M):
                y += wq[p, k] * q[k] + wv[p, k] * v[k]
            if has_hp:
                u = y
                y = b0 * u + hp_state[p, 0]
                hp_state[p, 0] = b1 * u - a1 * y + hp_state[p, 1]
                hp_state[p, 1] = b2 * u - a2 * y
            out[i, p] = y
        for k in range(M):
            qk, vk = q[k], v[k]
            q[k] = A[k, 0, 0] * qk + A[k, 0, 1] * vk
            v[k] = A[k, 1, 0] * qk + A[k, 1, 1] * vk
    return -1


@kernel
def dcayinv_rows(delta, D):
    """``D[j] = dτ⁻¹_{δ_j}`` (6×6, right-trivialised, ``model.lie.dcayinv_matrix``) of
    every node's perturbation ``delta (n, 6)``."""
    for j in range(delta.shape[0]):
        x = delta[j]
        for i in range(6):
            e = [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
            e[i] = 1.0
            row = dcayinvT_s(x[0], x[1], x[2], x[3], x[4], x[5], e[0], e[1], e[2], e[3], e[4], e[5])
            for k in range(6):
                D[j, i, k] = row[k]


@kernel
def modal_history(q, v, A1, wq, wv, hist):
    """``hist[j] = wq·q + wv·v`` of the modal state stepped back ``L−2−j`` steps by the
    one-step inverse ``A1 (M, 2, 2)``, for ``j = L−2 … 0`` (a decimator's history, oldest
    first); ``q, v`` are not changed."""
    M, P = q.shape[0], wq.shape[0]
    a = q.copy()
    b = v.copy()
    for j in range(hist.shape[0] - 1, -1, -1):
        for p in range(P):
            y = 0.0
            for k in range(M):
                y += wq[p, k] * a[k] + wv[p, k] * b[k]
            hist[j, p] = y
        for k in range(M):
            ak, bk = a[k], b[k]
            a[k] = A1[k, 0, 0] * ak + A1[k, 0, 1] * bk
            b[k] = A1[k, 1, 0] * ak + A1[k, 1, 1] * bk
