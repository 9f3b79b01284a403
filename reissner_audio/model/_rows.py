"""The discrete beam's strains and elastic forces in NumPy, every element at once.

The cold paths that run a few dozen times per scene (the linear model's stiffness,
docs/theory.md §5, 72 force evaluations; the rest strains of a scheme) used to call the
numba kernels of ``_discrete``: compiling those costs seconds in every fresh process,
for microseconds of work. Here the *same* Python source of the scalar helpers of
:mod:`~reissner_audio.model.lie` runs in the interpreter on arrays of one entry per
element (:data:`T`, their "twins": each helper's code object bound to a namespace in
which its callees are twins too and ``math`` is NumPy's), so there is one spelling of
each formula. NumPy's elementwise ``+ − × ÷ √`` are the IEEE operations of the compiled
code (which contracts nothing: fastmath is off), so the Cayley chart's strains and
forces are bit for bit the kernels'; the exponential chart's ``atan2``, ``sin``,
``cos`` may differ from libm's by an ulp. Only the two helpers that branch on a value
(``_discrete.relative``, ``lie.logrel_s``) are spelled out with ``np.where``.
"""
from __future__ import annotations

import types

import numpy as np

from . import _discrete, lie
from ._discrete import EXP, MEAN, MEAN4


class _ElementwiseMath:
    """The ``math`` functions the helpers call, elementwise."""

    sqrt = staticmethod(np.sqrt)
    atan2 = staticmethod(np.arctan2)
    sin = staticmethod(np.sin)
    cos = staticmethod(np.cos)


def _twins(names: tuple[str, ...]) -> types.SimpleNamespace:
    ns = {**vars(lie), **vars(_discrete), "math": _ElementwiseMath}
    for name in names:
        f = ns[name].py_func
        ns[name] = types.FunctionType(f.__code__, ns, f.__name__, f.__defaults__, f.__closure__)
    return types.SimpleNamespace(**{name: ns[name] for name in names})


#: Interpreted twins of the branch-free helpers (scalars or arrays alike).
T = _twins(("cross_s", "qmul_s", "qconjmul_s", "qrot_s", "qrotT_s", "cay_s", "cayinv_s", "dcayinvT_pair_s", "coad_s",
            "dexpinvT_pair_s", "half_sum", "curvature_coupling", "bending_couplings"))  # fmt: skip


def _components(x: np.ndarray) -> np.ndarray:
    return np.moveaxis(x, -1, 0)


def relative_rows(q: np.ndarray, r: np.ndarray) -> tuple[np.ndarray, ...]:
    """``_discrete.relative`` of every element: ``H_j⁻¹ H_{j+1}`` (quaternion with
    ``w ≥ 0``, translation), 7 arrays of shape ``(…, N)`` for ``q (…, N+1, 4)``,
    ``r (…, N+1, 3)`` (leading axes: several configurations at once)."""
    a, b = _components(q[..., :-1, :]), _components(q[..., 1:, :])
    rel = T.qconjmul_s(*a, *b)
    flip = rel[0] < 0.0
    rw, rx, ry, rz = (np.where(flip, -c, c) for c in rel)
    p = T.qrotT_s(*a, *_components(r[..., 1:, :] - r[..., :-1, :]))
    return (rw, rx, ry, rz, *p)


def logrel_rows(qw, qx, qy, qz, p0, p1, p2) -> tuple[np.ndarray, ...]:
    """``lie.logrel_s`` elementwise (both sides of each branch, the one it takes kept)."""
    with np.errstate(all="ignore"):
        s = np.sqrt(qx * qx + qy * qy + qz * qz)
        k = np.where(s < 1e-4, 2.0 / qw * (1.0 - s * s / (3.0 * qw * qw)), 2.0 * np.arctan2(s, qw) / s)
        w0, w1, w2 = k * qx, k * qy, k * qz
        t2 = w0 * w0 + w1 * w1 + w2 * w2
        half = 0.5 * np.sqrt(t2)
        d = np.where(t2 < 1e-4, 1.0 / 12.0 + t2 / 720.0 + t2 * t2 / 30240.0,
                     (1.0 - half * np.cos(half) / np.sin(half)) / t2)  # fmt: skip
    c0, c1, c2 = T.cross_s(w0, w1, w2, p0, p1, p2)
    e0, e1, e2 = T.cross_s(w0, w1, w2, c0, c1, c2)
    return w0, w1, w2, p0 - 0.5 * c0 + d * e0, p1 - 0.5 * c1 + d * e1, p2 - 0.5 * c2 + d * e2


def _charts(q, r, strain_map):
    """The Cayley and exp coordinates ``(c, e)`` of every element that ``strain_map``
    reads (``None`` for one it does not)."""
    rel = relative_rows(q, r)
    c = T.cayinv_s(*rel) if strain_map != EXP else None
    e = logrel_rows(*rel) if strain_map >= EXP else None
    return c, e


def element_strains(q: np.ndarray, r: np.ndarray, strain_map: int) -> np.ndarray:
    """``h ε_j`` of every element, ``(…, N, 6)``: ``_discrete.element_strain`` (the
    chart's local coordinates of ``H_j⁻¹ H_{j+1}``, docs/theory.md §3 "Strain map")."""
    c, e = _charts(q, r, strain_map)
    x = e if c is None else c if e is None else T.half_sum(c, e)
    return np.stack(x, axis=-1)


def compute_strains(q: np.ndarray, r: np.ndarray, strain_map: int, out: np.ndarray) -> None:
    """Write ``h ε_j`` of every element into ``out[N, 6]`` (``_discrete.compute_strains``)."""
    out[:] = element_strains(q, r, strain_map)


def element_forces(q, r, h, inv_hw, C, eps0, strain_map) -> np.ndarray:
    """``_discrete.element_forces``: the elastic right-hand side
    ``[D(hε_j)ᵀσ_j − D(−hε_{j−1})ᵀσ_{j−1}]/(h w_j)`` of every node, ``(…, N+1, 6)`` for
    ``q (…, N+1, 4)``, ``r (…, N+1, 3)``, with the ``"mean4"``/``"mean6"`` curvature
    coupling added to ``σ`` before the ``D`` maps."""
    Ch, Ce0 = C / h, C * eps0
    c, e = _charts(q, r, strain_map)
    x = e if c is None else c if e is None else T.half_sum(c, e)
    s = [Ch[k] * x[k] - Ce0[k] for k in range(6)]
    if strain_map >= MEAN4:
        cpl = T.bending_couplings(strain_map, C, eps0, h)
        for k, cc, ll in ((1, cpl[0], cpl[1]), (2, cpl[2], cpl[3])):  # _discrete.couple_row, odd ghosts
            xk = x[k]
            prev = np.concatenate((-xk[..., :1], xk[..., :-1]), axis=-1)
            nxt = np.concatenate((xk[..., 1:], -xk[..., -1:]), axis=-1)
            s[k] = s[k] + (cc * ((xk - prev) + (xk - nxt)) + ll * xk)
    f = g = None
    if c is not None:
        f, g = T.dcayinvT_pair_s(*c, *s)
    if e is not None:
        fe, ge = T.dexpinvT_pair_s(*e, *s)
        f, g = (fe, ge) if c is None else (T.half_sum(f, fe), T.half_sum(g, ge))
    out = np.zeros((*q.shape[:-1], 6))
    out[..., 1:, :] -= np.stack(g, axis=-1) * inv_hw[1:, None]  # node j: (0 − g_{j−1}/hw_j) + f_j/hw_j, the kernel's order
    out[..., :-1, :] += np.stack(f, axis=-1) * inv_hw[:-1, None]
    return out
