"""Numba kernel of a tension-modulated (Kirchhoff–Carrier) modal voice (docs/theory.md
§10.6): the linear voice's exact per-frame transitions between two half kicks of the
stretching force ``−c ē G q``, ``ē = ½ qᵀ G q`` over the coupled modes. Array-only,
preallocated, no allocation."""
from __future__ import annotations

from .._numba import helper, kernel
from ._voice_kernels import frame_out


@helper
def _kick(q, v, idx, G, tau_c, g):
    """``v[idx] −= tau_c · ē · (G q[idx])`` with ``ē = ½ q[idx]ᵀ G q[idx]``: the exact
    flow, for ``tau_c / c`` seconds, of the stretching potential ``c ē²/2`` (it depends
    on ``q`` only). ``G (m, m)``, or ``(m, 1)`` its diagonal (a held uniform beam's
    modes: O(m)). ``g`` scratch ``(≥ len(idx),)``."""
    m = idx.shape[0]
    e = 0.0
    for a in range(m):
        if G.shape[1] == 1:
            s = G[a, 0] * q[idx[a]]
        else:
            s = 0.0
            for b in range(m):
                s += G[a, b] * q[idx[b]]
        g[a] = s
        e += q[idx[a]] * s
    f = tau_c * 0.5 * e
    for a in range(m):
        v[idx[a]] -= f * g[a]


@helper
def _split_step(q, v, A, idx, G, half_c, g):
    """One Strang step in place: half kick, the per-mode 2×2 transition ``A``, half kick."""
    _kick(q, v, idx, G, half_c, g)
    for k in range(q.shape[0]):
        qk, vk = q[k], v[k]
        q[k] = A[k, 0, 0] * qk + A[k, 0, 1] * vk
        v[k] = A[k, 1, 0] * qk + A[k, 1, 1] * vk
    _kick(q, v, idx, G, half_c, g)


@kernel
def kc_steps(q, v, A, idx, G, half_c, n, g):
    """``n`` Strang steps (half kick, ``A``, half kick) of the modal state ``q, v (M,)``
    in place, no output (a hand-off's shift in time; ``A`` and ``half_c`` of any sign)."""
    for _ in range(n):
        _split_step(q, v, A, idx, G, half_c, g)


@kernel
def kc_voice_advance(q, v, A, idx, G, half_c, wq, wv, n, out, hp, has_hp, hp_state, g):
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
    half_c : float
        ``EA L Δt_frame / 2`` (N·m·s): one half kick.
    wq, wv : (P, M); hp : (5,), has_hp : bool, hp_state : (P, 2)
        Output weights and high-pass, as the linear voice's.
    g : (≥ m,)
        Scratch.
    """
    for i in range(n):
        frame_out(q, v, wq, wv, hp, has_hp, hp_state, out, i)
        _split_step(q, v, A, idx, G, half_c, g)


@kernel
def kc_history(q, v, A1, idx, G, half_c, wq, wv, hist, hp, hp_state, g):
    """``hist[j] = wq·q + wv·v`` of the modal state stepped back ``L−2−j`` split steps
    (``A1`` one step back, ``half_c`` its negative half kick), ``j = L−2 … 0``: a
    decimator's history while the glide goes on (the linear voice's is
    ``_voice_kernels.modal_history``); ``q, v`` are not changed. ``hp``, ``hp_state``:
    unused placeholders of the pickup sum (no high-pass)."""
    a = q.copy()
    b = v.copy()
    for j in range(hist.shape[0] - 1, -1, -1):
        frame_out(a, b, wq, wv, hp, False, hp_state, hist, j)
        _split_step(a, b, A1, idx, G, half_c, g)
