"""Numba kernel of a run that changes its step (engine/step_switching.py, docs/theory.md
§15.13). Array-only."""
from __future__ import annotations

import math

from .._numba import kernel
from ..model.lie import qconjmul_s


@kernel
def held_end_bending(rec, n_steps, col_a, col_b):
    """``max |h κ|`` over the first ``n_steps`` records ``rec`` ``(≥ n, k, 13)`` of the
    element between the recorded nodes in columns ``col_a[i]``, ``col_b[i]`` (each pair
    one element): the bending part of its Cayley strain ``2 q_vec / q_w`` of
    ``q_a⁻¹ q_b`` (quaternions in record entries 3–6)."""
    worst = 0.0
    for s in range(n_steps):
        for i in range(col_a.shape[0]):
            a, b = col_a[i], col_b[i]
            w, x, y, z = qconjmul_s(rec[s, a, 3], rec[s, a, 4], rec[s, a, 5], rec[s, a, 6],
                                    rec[s, b, 3], rec[s, b, 4], rec[s, b, 5], rec[s, b, 6])  # fmt: skip
            g = 2.0 * math.sqrt(y * y + z * z) / abs(w)
            if g > worst:
                worst = g
    return worst
