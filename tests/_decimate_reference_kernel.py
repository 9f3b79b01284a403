"""REFERENCE COPY (tests only) of reissner_audio/audio/_decimate_kernels.py before the two-channel
tap loop: kept verbatim (relative imports made absolute) so tests/test_decimate.py can check
the kernel bit for bit. Numba kernel of the streaming decimating FIR (docs/theory.md §8).

The filter is a linear-phase FIR ``h`` of odd length ``L`` (symmetric, ``h[j] = h[L-1-j]``)
evaluated only at the kept instants ``t = m·K`` of the input clock (a decimating
direct-form FIR: the same arithmetic as the polyphase decomposition, ``L/K`` taps per
kept output and per input frame, none spent on discarded outputs)::

    y[m] = Σ_j h[j] · x[m·K - j]

Per channel, the input history lives in a *doubled ring* ``ring[c, 0:2L]``: each frame
is written at ``p`` and ``p + L``, so that the last ``L`` frames are always the
contiguous window ``ring[c, p+1 : p+L+1]`` (oldest first) and no index wraps inside the
dot product. Each output is summed in one fixed order from that window, so the result
does not depend on how the input stream is cut into blocks.
"""
from __future__ import annotations

from reissner_audio._numba import kernel


@kernel
def decimate_block(x, h, ring, istate, out):
    """Filter and decimate one block of frames, carrying the state across calls.

    Parameters
    ----------
    x : (n_in, C) float64
        Input frames at the oversampled rate.
    h : (L,) float64
        Symmetric FIR taps, ``L`` odd.
    ring : (C, 2L) float64
        Doubled ring of the last ``L`` input frames per channel, updated in place.
    istate : (3,) int64
        ``[p, phase, K]``: ring position of the next write, the input-clock phase of the
        next frame (``t mod K``; an output is produced when it is 0) and the factor.
        ``p`` and ``phase`` are updated in place.
    out : (≥ n_out, C) float64
        Receives the output frames of this call from row 0 on.

    Returns
    -------
    n_out : int
        Number of output frames written.
    """
    n_in = x.shape[0]
    n_ch = x.shape[1]
    L = h.shape[0]
    mid = (L - 1) // 2
    p = istate[0]
    phase = istate[1]
    K = istate[2]
    n_out = 0
    for i in range(n_in):
        for c in range(n_ch):
            v = x[i, c]
            ring[c, p] = v
            ring[c, p + L] = v
        if phase == 0:
            w0 = p + 1  # window ring[c, w0 : w0 + L], oldest first; newest at w0 + L - 1
            for c in range(n_ch):
                acc = h[mid] * ring[c, w0 + mid]
                for j in range(mid):
                    acc += h[j] * (ring[c, w0 + j] + ring[c, w0 + L - 1 - j])
                out[n_out, c] = acc
            n_out += 1
        phase += 1
        if phase == K:
            phase = 0
        p += 1
        if p == L:
            p = 0
    istate[0] = p
    istate[1] = phase
    return n_out
