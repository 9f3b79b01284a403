"""Numba kernel of a re-strike handed to a finer step (engine/restrike.py). Array-only."""
from __future__ import annotations

from .._numba import kernel


@kernel
def resample_history(ring, head, starts, weights, out):
    """``out (n_b, P)``: the history of a decimator at another rate, each row ``k`` the
    Lagrange interpolation ``Σ_i weights[k, i] · x[starts[k] + i]`` of the source
    decimator's last ``L − 1`` input frames ``x[j] = ring[:, head + 1 + j]`` (oldest first;
    ``ring``, ``head``: :class:`~reissner_audio.audio.decimate.Decimator`'s ring and write
    position)."""
    n_b, p = out.shape[0], weights.shape[1]
    for k in range(n_b):
        s = head + 1 + starts[k]
        for c in range(out.shape[1]):
            acc = 0.0
            for i in range(p):
                acc += weights[k, i] * ring[c, s + i]
            out[k, c] = acc
