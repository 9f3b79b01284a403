"""Numba kernel of a tension-modulated (Kirchhoff–Carrier) modal voice (docs/theory.md
§10.6): the linear voice's exact per-frame transitions between two half kicks of the
stretching force ``−c ε̄(ē) ε̄'(ē) G q``, ``ē = ½ qᵀ G q`` over the coupled modes, the
geometric softening and the stretch's Kelvin–Voigt damping. Array-only, preallocated,
no allocation."""
from __future__ import annotations

import math

from .._numba import helper, kernel
from ._voice_kernels import frame_out


@helper
def _kick(q, v, idx, G, tau_c, g, geo, eta, quart, damp_first):
    """Half a split step's nonlinear part at fixed ``q``, in place: the exact flow, for
    ``tau_c / c`` seconds, of the stretching potential ``c ε̄²/2`` (``ε̄ = ē − quart·ē²``,
    ``ē = ½ q[idx]ᵀ G q[idx]``), of the geometric softening ``−c Σ geo_ab q_a² q_b²/4``
    (``geo (m, m)``, a band ``(m, 2w+1)`` with ``2w+1 < m`` whose ``geo[a, j]`` couples ``a`` and
    ``a − w + j``, or ``(1, 1)``: none) and of the stretch's
    Kelvin–Voigt force ``−c η ė g`` (``g = G q[idx]``, ``ė = gᵀ v[idx]``; exact: the
    velocity's component along ``g`` decays by ``exp(−tau_c η |g|²)``); the damping
    before the kicks when ``damp_first``, after them otherwise (so that a step is
    symmetric). ``G (m, m)``, or ``(m, 1)`` its diagonal (a held uniform beam's modes:
    O(m)). ``g`` scratch ``(≥ len(idx),)``, ``(≥ 2 len(idx),)`` with a band."""
    m = idx.shape[0]
    e = 0.0
    gg = 0.0
    for a in range(m):
        if G.shape[1] == 1:
            s = G[a, 0] * q[idx[a]]
        else:
            s = 0.0
            for b in range(m):
                s += G[a, b] * q[idx[b]]
        g[a] = s
        e += q[idx[a]] * s
        gg += s * s
    if damp_first:
        _damp(v, idx, tau_c * eta, g, gg)
    e *= 0.5
    f = tau_c * (e - quart * e * e) * (1.0 - 2.0 * quart * e)  # tau_c dε̄²/2/dē
    soft = geo.shape[0] == m
    w = geo.shape[1] // 2 if soft and geo.shape[1] < m else -1  # a band (m, 2w+1): geo[a, j] couples a - w + j
    if w >= 0:  # the squares once, after g (g holds 2m)
        for a in range(m):
            g[m + a] = q[idx[a]] * q[idx[a]]
    for a in range(m):
        h = 0.0
        if w >= 0:
            for j in range(max(0, w - a), min(2 * w + 1, m + w - a)):
                h += geo[a, j] * g[m + a - w + j]
        elif soft:
            for b in range(m):
                x = q[idx[b]]
                h += geo[a, b] * x * x
        v[idx[a]] += tau_c * h * q[idx[a]] - f * g[a]
    if not damp_first:
        _damp(v, idx, tau_c * eta, g, gg)


@helper
def _damp(v, idx, t_eta, g, gg):
    """``v[idx] −= g (gᵀv[idx]/|g|²)(1 − exp(−t_eta |g|²))``: the exact flow of ``v̇ = −c η (gᵀv) g``."""
    if t_eta == 0.0 or gg == 0.0:
        return
    m = idx.shape[0]
    s = 0.0
    for a in range(m):
        s += g[a] * v[idx[a]]
    k = -math.expm1(-t_eta * gg) * s / gg
    for a in range(m):
        v[idx[a]] -= k * g[a]


@helper
def _split_step(q, v, A, idx, G, c_first, c_last, g, geo, eta, quart):
    """One split step in place: a kick ``c_first`` (then damping), the per-mode 2×2
    transition ``A``, (damping, then) a kick ``c_last``: Strang's half kicks when they are
    equal; a leapfrog voice's are shifted by half its substep (docs/theory.md §10.6, "Time
    step"), so that its state is the full scheme's."""
    _kick(q, v, idx, G, c_first, g, geo, eta, quart, False)
    for k in range(q.shape[0]):
        qk, vk = q[k], v[k]
        q[k] = A[k, 0, 0] * qk + A[k, 0, 1] * vk
        v[k] = A[k, 1, 0] * qk + A[k, 1, 1] * vk
    _kick(q, v, idx, G, c_last, g, geo, eta, quart, True)


@kernel
def kc_steps(q, v, A, idx, G, c_first, c_last, n, g, geo, eta, quart):
    """``n`` split steps (kick ``c_first``, ``A``, kick ``c_last``) of the modal state
    ``q, v (M,)`` in place, no output (a hand-off's shift in time; ``A`` and the kicks of
    any sign)."""
    for _ in range(n):
        _split_step(q, v, A, idx, G, c_first, c_last, g, geo, eta, quart)


@kernel
def kc_voice_advance(q, v, A, idx, G, c_first, c_last, wq, wv, n, out, hp, has_hp, hp_state, g, geo, eta, quart):
    """Write ``n`` output frames of a tension-modulated voice into ``out[:n]``.

    Parameters
    ----------
    q, v : (M,)
        Modal state at the time of the next frame (as ``linear_voice_advance``), in place.
    A : (M, 2, 2)
        The linear voice's one-frame transition of each mode.
    idx : (m,) int, G : (m, m) or (m, 1)
        The coupled modes and their stretching matrix (mean axial strain ``½ qᵀ G q``),
        or its diagonal.
    c_first, c_last : float
        The kicks before and after ``A`` (N·m·s): ``EA L (τ ± s)/2``, ``τ`` the frame,
        ``s`` a leapfrog voice's substep (0 for an exact transition).
    wq, wv : (P, M); hp : (5,), has_hp : bool, hp_state : (P, 2)
        Output weights and high-pass, as the linear voice's.
    g : (≥ m,), (≥ 2m,) with a band
        Scratch.
    geo : (m, m), a band (m, 2w+1) or (1, 1), eta : float, quart : float
        The geometric softening of the coupled modes (``_kick``, over ``c``), the
        Kelvin–Voigt time (s) of the stretch, and the fourth-order mean strain
        ``ε̄ = ē − quart·ē²`` (docs/theory.md §10.6).
    """
    for i in range(n):
        frame_out(q, v, wq, wv, hp, has_hp, hp_state, out, i)
        _split_step(q, v, A, idx, G, c_first, c_last, g, geo, eta, quart)


@kernel
def kc_history(q, v, A1, idx, G, c_first, c_last, wq, wv, hist, hp, hp_state, g, geo, eta, quart, a, b):
    """``hist[j] = wq·q + wv·v`` of the modal state stepped back ``L−2−j`` split steps
    (``A1`` one step back, ``c_first, c_last`` its kicks), ``j = L−2 … 0``: a
    decimator's history while the glide goes on (the linear voice's is
    ``_voice_kernels.modal_history``); ``q, v`` are not changed, ``a, b`` (M,) the
    scratch it steps. ``hp``, ``hp_state``: unused placeholders of the pickup sum (no
    high-pass)."""
    for k in range(q.shape[0]):
        a[k] = q[k]
        b[k] = v[k]
    for j in range(hist.shape[0] - 1, -1, -1):
        frame_out(a, b, wq, wv, hp, False, hp_state, hist, j)
        _split_step(a, b, A1, idx, G, c_first, c_last, g, geo, eta, quart)


@kernel
def physical_chart(q, r, xi, r0, R0, delta, ddelta):
    """The KC chart's translation rows in place (docs/theory.md §10.6): ``delta[:, 3:] =
    R0ᵀ(r − r0)``, ``ddelta[:, 3:] = R0ᵀ R(q) V`` with ``V = xi[:, 3:]``, ``R(q)`` the
    rotation of the unit quaternion ``q = (w, x, y, z)``; no allocation."""
    for j in range(q.shape[0]):
        w, x, y, z = q[j, 0], q[j, 1], q[j, 2], q[j, 3]
        v0, v1, v2 = xi[j, 3], xi[j, 4], xi[j, 5]
        s0 = (1 - 2 * (y * y + z * z)) * v0 + 2 * (x * y - w * z) * v1 + 2 * (x * z + w * y) * v2
        s1 = 2 * (x * y + w * z) * v0 + (1 - 2 * (x * x + z * z)) * v1 + 2 * (y * z - w * x) * v2
        s2 = 2 * (x * z - w * y) * v0 + 2 * (y * z + w * x) * v1 + (1 - 2 * (x * x + y * y)) * v2
        d0, d1, d2 = r[j, 0] - r0[j, 0], r[j, 1] - r0[j, 1], r[j, 2] - r0[j, 2]
        for a in range(3):
            delta[j, 3 + a] = R0[j, 0, a] * d0 + R0[j, 1, a] * d1 + R0[j, 2, a] * d2
            ddelta[j, 3 + a] = R0[j, 0, a] * s0 + R0[j, 1, a] * s1 + R0[j, 2, a] * s2
