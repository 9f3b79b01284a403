"""Numba kernel of a linear voice (docs/theory.md §10.4, docs/instrument.md): the modes
below the output's passband, each stepped exactly at the output rate, heard through
precomputed modal pickup weights, then the output high-pass. Array-only."""
from __future__ import annotations

import math

from .._numba import helper, kernel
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
        frame_out(q, v, wq, wv, hp, has_hp, hp_state, out, i)
        for k in range(M):
            qk, vk = q[k], v[k]
            q[k] = A[k, 0, 0] * qk + A[k, 0, 1] * vk
            v[k] = A[k, 1, 0] * qk + A[k, 1, 1] * vk
    return -1


@helper
def frame_out(q, v, wq, wv, hp, has_hp, hp_state, out, i):
    """``out[i, p]``: pickup ``p`` of the modal state ``q, v`` (``wq·q + wv·v``, summed
    over the modes in order), through the output biquad ``hp`` if ``has_hp``."""
    b0, b1, b2, a1, a2 = hp[0], hp[1], hp[2], hp[3], hp[4]
    for p in range(wq.shape[0]):
        y = 0.0
        for k in range(q.shape[0]):
            y += wq[p, k] * q[k] + wv[p, k] * v[k]
        if has_hp:
            u = y
            y = b0 * u + hp_state[p, 0]
            hp_state[p, 0] = b1 * u - a1 * y + hp_state[p, 1]
            hp_state[p, 1] = b2 * u - a2 * y
        out[i, p] = y


@kernel
def modal_peak_energy(qm, vm, omega, omega2, peak_shape, elastic):
    """``(a, E)``: the largest elastic modal amplitude ``√(q² + (q̇/ω)²)`` times its mode's
    largest displacement ``peak_shape`` (m), and the energy ``½ Σ (q̇² + ω² q²)`` of
    every mode (``Voice.shift_cents``, docs/theory.md §12.2)."""
    amp = 0.0
    e = 0.0
    for k in range(qm.shape[0]):
        if elastic[k]:
            x = vm[k] / omega[k]
            amp = max(amp, math.sqrt(qm[k] ** 2 + x**2) * peak_shape[k])
        e += vm[k] * vm[k] + omega2[k] * qm[k] * qm[k]
    return amp, 0.5 * e


@kernel
def stretch_shift(qm, vm, omega, g, c):
    """The largest first-order shift ratio of a held beam's modes from its whole stretch
    (Kirchhoff–Carrier): ``max_k c_k (2 S + g_k a_k²)``, ``S = Σ_j g_j a_j²``,
    ``a² = q² + (q̇/ω)²`` (``kc_voice.stretch_shift_weights``, docs/theory.md §10.6)."""
    s = 0.0
    for k in range(qm.shape[0]):
        if g[k] > 0.0:
            s += g[k] * (qm[k] ** 2 + (vm[k] / omega[k]) ** 2)
    r = 0.0
    for k in range(qm.shape[0]):
        if g[k] > 0.0:
            r = max(r, c[k] * (2.0 * s + g[k] * (qm[k] ** 2 + (vm[k] / omega[k]) ** 2)))
    return r


@kernel
def hop_mismatch(q, v, prev, A, w, peak):
    """Did the linear model, stepped over the last hop from its start ``prev (2, M)`` (``A (M, 2,
    2)``: the hop's transitions), land on the state ``q, v (M,)`` so closely that the output
    difference its misses add up to, ``b = Σ g acc |Δz|``, is at most ``peak[1]`` times the
    output's peak ``peak[0]`` (updated with ``a = Σ g |z|``)? ``|z| = √(q² + (v·inv_w)²)``;
    ``w (3, M)``: ``g, inv_w, acc`` — each mode's largest pickup weight (0: not counted, a rigid
    mode), ``1/ω``, and the hops its misses add up over. ``prev`` ← ``(q, v)`` (few arguments:
    a call from Python allocates per argument; docs/instrument.md, "the linear prediction")."""
    b = 0.0
    a = 0.0
    for k in range(q.shape[0]):
        g, inv_w, acc = w[0, k], w[1, k], w[2, k]
        if g != 0.0:
            dq = q[k] - (A[k, 0, 0] * prev[0, k] + A[k, 0, 1] * prev[1, k])
            dv = (v[k] - (A[k, 1, 0] * prev[0, k] + A[k, 1, 1] * prev[1, k])) * inv_w
            b += g * acc * math.sqrt(dq * dq + dv * dv)
            x = v[k] * inv_w
            a += g * math.sqrt(q[k] * q[k] + x * x)
        prev[0, k] = q[k]
        prev[1, k] = v[k]
    peak[0] = max(peak[0], a)
    return b <= peak[1] * peak[0]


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
def cay_compose_rows(q0, r0, R0, delta, planar, q_out, r_out):
    """``H_j = H0_j τ(δ_j)`` of every node into ``q_out (n, 4)``, ``r_out (n, 3)``: the
    NumPy rows of ``carried.compose`` (``cay_rows``, ``qmul``, the ``einsum`` of ``R0``),
    their operations in NumPy's order, so bit for bit; ``planar``: as the voice makes a
    planar state exactly planar (rotations about z, renormalised; z = 0)."""
    for j in range(delta.shape[0]):
        w0, w1, w2, v0, v1, v2 = delta[j, 0], delta[j, 1], delta[j, 2], delta[j, 3], delta[j, 4], delta[j, 5]
        s = 1.0 / math.sqrt(1.0 + 0.25 * ((w0 * w0 + w1 * w1) + w2 * w2))  # (np.sum of 3: left to right)
        c = s * s
        wv = (w0 * v0 + w1 * v1) + w2 * v2
        t0 = c * ((v0 + 0.5 * (w1 * v2 - w2 * v1)) + 0.25 * w0 * wv)
        t1 = c * ((v1 + 0.5 * (w2 * v0 - w0 * v2)) + 0.25 * w1 * wv)
        t2 = c * ((v2 + 0.5 * (w0 * v1 - w1 * v0)) + 0.25 * w2 * wv)
        b1, b2, b3 = 0.5 * w0 * s, 0.5 * w1 * s, 0.5 * w2 * s
        aw, a1, a2, a3 = q0[j, 0], q0[j, 1], q0[j, 2], q0[j, 3]
        q_out[j, 0] = aw * s - ((a1 * b1 + a2 * b2) + a3 * b3)
        q_out[j, 1] = (aw * b1 + s * a1) + (a2 * b3 - a3 * b2)
        q_out[j, 2] = (aw * b2 + s * a2) + (a3 * b1 - a1 * b3)
        q_out[j, 3] = (aw * b3 + s * a3) + (a1 * b2 - a2 * b1)
        for a in range(3):  # (NumPy's einsum of 3 terms adds the first and the last first)
            r_out[j, a] = r0[j, a] + ((R0[j, a, 0] * t0 + R0[j, a, 2] * t2) + R0[j, a, 1] * t1)
        if planar:
            _in_plane(q_out, r_out, j)


@helper
def _in_plane(q, r, j):
    """Row ``j`` made exactly planar as the voice makes it (``Voice._configuration``):
    ``q[j, 1:3] = 0``, ``q[j] /= np.linalg.norm(q[j])`` (its sum of four squares, two
    of them 0, is NumPy's bits), ``r[j, 2] = 0``."""
    q[j, 1] = q[j, 2] = 0.0
    norm = math.sqrt(q[j, 0] * q[j, 0] + q[j, 3] * q[j, 3])
    for k in range(4):
        q[j, k] = q[j, k] / norm
    r[j, 2] = 0.0


@kernel
def in_plane_rows(q, r):
    """Every row of ``q (n, 4)``, ``r (n, 3)`` made exactly planar (:func:`_in_plane`), in place."""
    for j in range(q.shape[0]):
        _in_plane(q, r, j)


@kernel
def qmul_rows(a, b, out):
    """Quaternion products of rows ``a ⊗ b`` (w first; ``a`` (1, 4) or (n, 4)) into ``out``:
    ``carried.qmul``'s NumPy operations in their order, so bit for bit."""
    for j in range(b.shape[0]):
        i = 0 if a.shape[0] == 1 else j
        aw, a1, a2, a3 = a[i, 0], a[i, 1], a[i, 2], a[i, 3]
        bw, b1, b2, b3 = b[j, 0], b[j, 1], b[j, 2], b[j, 3]
        out[j, 0] = aw * bw - ((a1 * b1 + a2 * b2) + a3 * b3)
        out[j, 1] = (aw * b1 + bw * a1) + (a2 * b3 - a3 * b2)
        out[j, 2] = (aw * b2 + bw * a2) + (a3 * b1 - a1 * b3)
        out[j, 3] = (aw * b3 + bw * a3) + (a1 * b2 - a2 * b1)


@kernel
def quat_matrix_rows(q, out):
    """Rotation matrices ``(n, 3, 3)`` of unit quaternion rows into ``out``:
    ``carried.quat_matrices``'s NumPy operations, so bit for bit."""
    for j in range(q.shape[0]):
        w, x, y, z = q[j, 0], q[j, 1], q[j, 2], q[j, 3]
        out[j, 0, 0], out[j, 0, 1], out[j, 0, 2] = 1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)
        out[j, 1, 0], out[j, 1, 1], out[j, 1, 2] = 2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)
        out[j, 2, 0], out[j, 2, 1], out[j, 2, 2] = 2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)


@kernel
def cross_rows(a, b, out):
    """Row-wise ``a × b`` (``a`` (1, 3) or (n, 3), ``b`` (n, 3)) into ``out`` (``carried.cross``)."""
    for j in range(b.shape[0]):
        i = 0 if a.shape[0] == 1 else j
        a0, a1, a2 = a[i, 0], a[i, 1], a[i, 2]
        out[j, 0] = a1 * b[j, 2] - a2 * b[j, 1]
        out[j, 1] = a2 * b[j, 0] - a0 * b[j, 2]
        out[j, 2] = a0 * b[j, 1] - a1 * b[j, 0]


@kernel
def modal_history(q, v, A1, wq, wv, hist, a, b):
    """``hist[j] = wq·q + wv·v`` of the modal state stepped back ``L−2−j`` steps by the
    one-step inverse ``A1 (M, 2, 2)``, for ``j = L−2 … 0`` (a decimator's history, oldest
    first); ``q, v`` are not changed, ``a, b`` (≥ M,) are the scratch it steps (no copy
    made inside the kernel, where tracemalloc cannot see it)."""
    M, P = q.shape[0], wq.shape[0]
    for k in range(M):
        a[k] = q[k]
        b[k] = v[k]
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


@helper
def _gain_ramp(out, n, gain, step, target):
    """Multiply ``out[:n]`` frame by frame by a gain moving ``step`` per frame towards
    ``target`` (clipped there); return the gain after the last frame."""
    if gain == 1.0 and target == 1.0:
        return gain
    for i in range(n):
        if gain < target:
            gain = min(target, gain + step)
        elif gain > target:
            gain = max(target, gain - step)
        for p in range(out.shape[1]):
            out[i, p] *= gain
    return gain


@kernel
def gain_ramp(out, n, gain, step, target):
    """:func:`_gain_ramp` (a stolen voice's fade, a re-struck one's return): the gain
    after ``out[:n]``. Frame by frame, so any block partition gives the same bits."""
    return _gain_ramp(out, n, gain, step, target)


@helper
def _bank_check(s, M, q, v, omega2, level, hp_state, active, n_active):
    """The linear voice's check on the grid (as :func:`linear_voice_advance`): flush the
    modes below the flush energy, the energy into ``level[s, 2]``, the modes still
    nonzero into ``active[s, :n_active[s]]`` (ascending); True if it is free."""
    total = 0.0
    n = 0
    for k in range(M):
        e = 0.5 * (v[s, k] * v[s, k] + omega2[s, k] * q[s, k] * q[s, k])
        if e < level[s, 0]:
            q[s, k] = 0.0
            v[s, k] = 0.0
        if q[s, k] != 0.0 or v[s, k] != 0.0:
            active[s, n] = k
            n += 1
        total += e
    level[s, 2] = total
    n_active[s] = n
    for p in range(hp_state.shape[1]):
        for c in range(2):
            if abs(hp_state[s, p, c]) < 1e-200:
                hp_state[s, p, c] = 0.0
    return total < level[s, 1] or total == 0.0


@helper
def _step_record(q, v, A4, idx, na, n, Q, V):
    """``Q[a, j], V[a, j]``: mode ``idx[a]`` (``a < na``) at frame ``j < n``, then
    stepped by the rows ``A4 (4, M)``; ``q, v`` left at frame ``n``. Four modes at a
    time, frames inner (four independent recursions in flight; each mode's arithmetic
    unchanged). A mode left out is exactly 0 and stays so."""
    a00, a01, a10, a11 = A4[0], A4[1], A4[2], A4[3]
    a = 0
    while a + 4 <= na:
        k0, k1, k2, k3 = idx[a], idx[a + 1], idx[a + 2], idx[a + 3]
        q0, q1, q2, q3 = q[k0], q[k1], q[k2], q[k3]
        v0, v1, v2, v3 = v[k0], v[k1], v[k2], v[k3]
        b0, b1, b2, b3 = a00[k0], a00[k1], a00[k2], a00[k3]
        c0, c1, c2, c3 = a01[k0], a01[k1], a01[k2], a01[k3]
        d0, d1, d2, d3 = a10[k0], a10[k1], a10[k2], a10[k3]
        e0, e1, e2, e3 = a11[k0], a11[k1], a11[k2], a11[k3]
        Q0, Q1, Q2, Q3, V0, V1, V2, V3 = Q[a], Q[a + 1], Q[a + 2], Q[a + 3], V[a], V[a + 1], V[a + 2], V[a + 3]
        for j in range(n):
            Q0[j], Q1[j], Q2[j], Q3[j] = q0, q1, q2, q3
            V0[j], V1[j], V2[j], V3[j] = v0, v1, v2, v3
            q0, v0 = b0 * q0 + c0 * v0, d0 * q0 + e0 * v0
            q1, v1 = b1 * q1 + c1 * v1, d1 * q1 + e1 * v1
            q2, v2 = b2 * q2 + c2 * v2, d2 * q2 + e2 * v2
            q3, v3 = b3 * q3 + c3 * v3, d3 * q3 + e3 * v3
        q[k0], q[k1], q[k2], q[k3] = q0, q1, q2, q3
        v[k0], v[k1], v[k2], v[k3] = v0, v1, v2, v3
        a += 4
    while a < na:
        k = idx[a]
        qk, vk = q[k], v[k]
        b, c, d, e = a00[k], a01[k], a10[k], a11[k]
        Qk, Vk = Q[a], V[a]
        for j in range(n):
            Qk[j], Vk[j] = qk, vk
            qk, vk = b * qk + c * vk, d * qk + e * vk
        q[k], v[k] = qk, vk
        a += 1


@helper
def _highpass_into(Y, n, hp, has_hp, z, out, i0, p):
    """``out[i0 + j, p]`` for ``j < n``: ``Y[j]`` through the output biquad ``hp`` (state
    ``z = (z1, z2)`` carried, as ``_filter_kernels.biquad_inplace``) if ``has_hp``, else ``Y[j]``."""
    if not has_hp:
        for j in range(n):
            out[i0 + j, p] = Y[j]
        return
    b0, b1, b2, a1, a2 = hp[0], hp[1], hp[2], hp[3], hp[4]
    h0, h1 = z[0], z[1]
    for j in range(n):
        u = Y[j]
        y = b0 * u + h0
        h0 = b1 * u - a1 * y + h1
        h1 = b2 * u - a2 * y
        out[i0 + j, p] = y
    z[0], z[1] = h0, h1


@kernel
def linear_bank_advance(slots, n_slots, n, frame0, check_every, n_modes, active, n_active, q, v, A, wq, wv, omega2,
                        hp, has_hp, hp_state, level, damper_wait, released, gain, lin_frames, freed, bufs, Q, V, Y):  # fmt: skip
    """Advance the linear voices ``slots[:n_slots]`` of a bank ``n`` output frames, each
    into ``bufs[slot, :n]``: the same arithmetic, bit for bit, as
    :func:`linear_voice_advance` per voice (then :func:`_gain_ramp`), reorganised so
    that the compiler vectorises it across modes (the step) and across frames (the
    pickups' sums, each still summed over the modes in order; four mode recursions in
    flight in the step, :func:`_step_record`). Returns how many voices
    fell free (``freed[slot] = 1``: below the free level, or faded out).

    Per slot ``s``: ``n_modes[s]`` modes, of which ``active[s, :n_active[s]]`` are not
    exactly 0 (the others are skipped: they add exactly 0; rebuilt at each check);
    ``q, v (S, Mx)``; ``A (S, 3, 4, Mx)`` the
    undamped, damped and mixed one-frame transitions (rows a00, a01, a10, a11);
    ``wq, wv (S, P, Mx)``; ``hp (S, 5)``, ``has_hp (S,)``, ``hp_state (S, P, 2)``;
    ``level (S, 4)`` as in :func:`linear_voice_advance`; ``damper_wait (S,)`` frames
    until the damper starts (−1: none pending; its first frame takes the mixed
    transition), ``released (S,)``; ``gain (S, 3)`` (gain, step, target);
    ``lin_frames (S,)`` linear frames counted. Scratch ``Q, V (Mx, ≥ n)``, ``Y (≥ n,)``.
    """
    P = wq.shape[1]
    n_freed = 0
    for a in range(n_slots):
        s = slots[a]
        M = n_modes[s]
        out = bufs[s]
        i = 0
        gone = False
        while i < n:
            f = frame0 + i
            if f % check_every == 0 and _bank_check(s, M, q, v, omega2, level, hp_state, active, n_active):
                for j in range(i, n):
                    for p in range(P):
                        out[j, p] = 0.0
                for p in range(P):
                    hp_state[s, p, 0] = 0.0
                    hp_state[s, p, 1] = 0.0
                for k in range(M):
                    q[s, k] = 0.0
                    v[s, k] = 0.0
                gone = True
                break
            c = min(n - i, check_every - f % check_every)
            w = damper_wait[s]
            if w > 0:
                c = min(c, w)
                which = 0
            elif w == 0:
                c = 1
                which = 2
            else:
                which = 1 if released[s] else 0
            idx, na = active[s], n_active[s]
            _step_record(q[s], v[s], A[s, which], idx, na, c, Q, V)
            for p in range(P):
                for j in range(c):
                    Y[j] = 0.0
                for a in range(na):  # the modes in order: the sum of linear_voice_advance (vectorised over frames)
                    k = idx[a]
                    cq, cv = wq[s, p, k], wv[s, p, k]
                    Qk, Vk = Q[a], V[a]
                    for j in range(c):
                        Y[j] += cq * Qk[j] + cv * Vk[j]
                _highpass_into(Y, c, hp[s], has_hp[s], hp_state[s, p], out, i, p)
            if w >= 0:
                damper_wait[s] = w - c if w > 0 else -1
            i += c
        lin_frames[s] += i
        if gone:
            freed[s] = 1
            n_freed += 1
            continue
        g = _gain_ramp(out, n, gain[s, 0], gain[s, 1], gain[s, 2])
        gain[s, 0] = g
        if g == 0.0 and gain[s, 2] == 0.0:
            freed[s] = 1
            n_freed += 1
    return n_freed


@kernel
def mix_in_order(bufs, order, n_order, n, out):
    """``out[:n] = Σ bufs[order[a], :n]`` summed in the order given (from 0)."""
    for i in range(n):
        for p in range(out.shape[1]):
            out[i, p] = 0.0
    for a in range(n_order):
        b = bufs[order[a]]
        for i in range(n):
            for p in range(out.shape[1]):
                out[i, p] += b[i, p]
