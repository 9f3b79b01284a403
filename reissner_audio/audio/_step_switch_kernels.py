"""Numba kernels of the decimator of a run whose step changes (docs/theory.md §15.8). Array-only."""
from __future__ import annotations

from .._numba import kernel


@kernel
def frame_end_delay(x, k, n_frames, line, pos, out):
    """The low path: ``out[f]`` = the frame-end sample ``x[f k + k − 1]`` of ``len(line)``
    frames earlier, through the ring ``line`` ``(D, C)`` at ``pos[0]`` (updated)."""
    d = line.shape[0]
    p = pos[0]
    for f in range(n_frames):
        i = f * k + k - 1
        for c in range(line.shape[1]):
            v = line[p, c]
            line[p, c] = x[i, c]
            out[f, c] = v
        p += 1
        if p == d:
            p = 0
    pos[0] = p


@kernel
def take_from(src, first, n_frames, out):
    """``out[f] = src[f]`` for the frames ``f ≥ first`` (the high path, once its FIR is full)."""
    for f in range(max(first, 0), n_frames):
        for c in range(out.shape[1]):
            out[f, c] = src[f, c]
