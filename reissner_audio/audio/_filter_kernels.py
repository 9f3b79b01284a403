"""Numba kernel of a streaming biquad (array-only): the output high-pass."""
from __future__ import annotations

from .._numba import kernel


@kernel
def biquad_inplace(x, n, coef, state):
    """Filter ``x[:n, c]`` in place with the biquad ``coef = (b0, b1, b2, a1, a2)``
    (transposed direct form II); ``state[c] = (z1, z2)`` carries across calls."""
    b0, b1, b2, a1, a2 = coef[0], coef[1], coef[2], coef[3], coef[4]
    for c in range(x.shape[1]):
        z1, z2 = state[c, 0], state[c, 1]
        for i in range(n):
            u = x[i, c]
            y = b0 * u + z1
            z1 = b1 * u - a1 * y + z2
            z2 = b2 * u - a2 * y
            x[i, c] = y
        state[c, 0], state[c, 1] = z1, z2
