"""Scalar node solves of the explicit Lie-group integrator (docs/theory.md §3 step 4):
``D(Δt ξ)ᵀ 𝕁 ξ = b`` of one node, inlined helpers of ``_lgvi_kernels`` (and of
``substeps``). Array-free: scalars in, scalars out.
"""
from __future__ import annotations

from .._numba import helper
from ..model.lie import cross_s


@helper
def converged_s(dd, ww, dd_prev):
    """The node solve's stopping rule (docs/theory.md §3.6): the correction ``δω`` just
    applied, ``dd = |δω|²``, is at round-off (``|δω| ≤ 10⁻¹⁵|ω|``, ``ww = |ω|²``), or the
    next one, predicted from the linear rate ``|δω|/|δω_prev|`` (``dd_prev``: 0 at the first
    iteration), would be: ``|δω|²/|δω_prev| ≤ 10⁻¹⁵|ω|`` — trusted only at a rate ``≤ 10⁻²``
    (``|δω| ≤ 10⁻²|δω_prev|``, audio steps: about 10⁻³), not where the iteration is slow and its
    ratio may dip (a large step at large amplitude). ``|``, ``&`` not ``or``, ``and``: no branch.
    The planar kernels (``_planar_kernels``) share it: their solve is this one's, operation for operation."""
    return (dd <= 1e-30 * ww) | ((dd * dd <= 1e-30 * ww * dd_prev) & (dd <= 1e-4 * dd_prev))


@helper
def cayley_solve_s(a, w0, w1, w2, u0, u1, u2):
    """``(I + a ω̂)⁻¹ u = (u − a ω×u + a² ω(ω·u)) / (1 + a²|ω|²)``."""
    c0, c1, c2 = cross_s(w0, w1, w2, u0, u1, u2)
    wu = w0 * u0 + w1 * u1 + w2 * u2
    den = 1.0 / (1.0 + a * a * (w0 * w0 + w1 * w1 + w2 * w2))
    return (u0 - a * c0 + a * a * w0 * wu) * den, (u1 - a * c1 + a * a * w1 * wu) * den, (u2 - a * c2 + a * a * w2 * wu) * den


@helper
def node_correction_s(a, w0, w1, w2, v0, v1, v2, b0, b1, b2, b3, b4, b5, Jw0, Jw1, Jw2, iJ0, iJ1, iJ2, pinned):
    """One fixed-point correction ``δω`` of the node solve (:func:`solve_node`) at the
    iterate ``ω`` with ``v = (I + a ω̂)⁻¹ b_f/ρA``, ``a = ½Δt``: the residual of the
    angular rows ``m + a ω×m + a² ω(ω·m) + a v×b_f − b_m`` over ``J``, ``m = J ω``
    (a pinned node has ``v = 0`` and drops the ``v×b_f`` term)."""
    m0, m1, m2 = Jw0 * w0, Jw1 * w1, Jw2 * w2
    c0, c1, c2 = cross_s(w0, w1, w2, m0, m1, m2)
    wm = a * a * (w0 * m0 + w1 * m1 + w2 * m2)
    e0 = e1 = e2 = 0.0
    if not pinned:
        e0, e1, e2 = cross_s(v0, v1, v2, b3, b4, b5)
    d0 = (m0 + a * c0 + wm * w0 + a * e0 - b0) * iJ0
    d1 = (m1 + a * c1 + wm * w1 + a * e1 - b1) * iJ1
    d2 = (m2 + a * c2 + wm * w2 + a * e2 - b2) * iJ2
    return d0, d1, d2


@helper
def solve_node(b0, b1, b2, b3, b4, b5, dt, Jw0, Jw1, Jw2, iJ0, iJ1, iJ2, irhoA, g0, g1, g2, pinned, n_iter):
    """Solve ``D(Δt ξ)ᵀ J ξ = b`` for ``ξ = (ω, v)`` (§3 step 4).

    The linear rows give ``g = b_f`` exactly, so ``v = (I + ½Δt ω̂)⁻¹ b_f / ρA`` for a
    given ω; the angular rows are iterated from the guess ``g`` until the correction
    is at round-off or the next one predicted below it (:func:`converged_s`), at most ``n_iter`` times (bounded cost; at
    audio steps 2–3 iterations suffice). A pinned node has ``v = 0`` and only the angular rows are solved.

    :func:`lgvi_advance` runs this node by node only for a pinned end; the free nodes
    go through the same operations sweep-wise, all nodes at once.
    """
    a = 0.5 * dt
    w0, w1, w2 = g0, g1, g2
    v0 = v1 = v2 = 0.0
    u0, u1, u2 = b3 * irhoA, b4 * irhoA, b5 * irhoA
    dd_prev = 0.0
    for _ in range(n_iter):
        if not pinned:
            v0, v1, v2 = cayley_solve_s(a, w0, w1, w2, u0, u1, u2)
        d0, d1, d2 = node_correction_s(a, w0, w1, w2, v0, v1, v2, b0, b1, b2, b3, b4, b5, Jw0, Jw1, Jw2, iJ0, iJ1, iJ2, pinned)
        w0 -= d0
        w1 -= d1
        w2 -= d2
        # converged to round-off: stop early (cost stays bounded by n_iter)
        dd = d0 * d0 + d1 * d1 + d2 * d2
        if converged_s(dd, w0 * w0 + w1 * w1 + w2 * w2, dd_prev):
            break
        dd_prev = dd
    if not pinned:
        v0, v1, v2 = cayley_solve_s(a, w0, w1, w2, u0, u1, u2)
    return w0, w1, w2, v0, v1, v2


@helper
def offset_momentum_s(Jw0, Jw1, Jw2, rhoA, c, w0, w1, w2, v0, v1, v2):
    """``μ = 𝕁 ξ`` of a node whose centre of mass sits at ``c e1`` (an end node with
    ``"segment"`` lumping, :meth:`Beam.node_mass_matrices`; ``J`` about the node):
    ``m = J ω + ρA c e1×v``, ``f = ρA (v + ω×c e1)``. ``c = 0``: ``(J ω, ρA v)``."""
    rc = rhoA * c
    return Jw0 * w0, Jw1 * w1 - rc * v2, Jw2 * w2 + rc * v1, rhoA * v0, rhoA * v1 + rc * w2, rhoA * v2 - rc * w1


@helper
def solve_offset_node(b0, b1, b2, b3, b4, b5, dt, Jw0, Jw1, Jw2, rhoA, c, n_iter):
    """Solve ``D(Δt ξ)ᵀ 𝕁 ξ = b`` for a free node with its centre of mass at ``c e1``.

    The linear rows still give the momentum ``f = (I + ½Δt ω̂)⁻¹ b_f`` for a given ω;
    then ``v = f/ρA − ω×c e1`` and ``m = J_c ω + c e1×f`` with ``J_c = J − ρA c²`` on
    the bending axes (the inertia about the centre of mass). The angular rows
    ``m + a ω×m + a² ω(ω·m) + a v×b_f − b_m`` are iterated over ``J_c`` from the
    linear solution ``ω = (b_m − c e1×b_f)/J_c`` (:func:`solve_node`'s stopping rule)."""
    a = 0.5 * dt
    irhoA = 1.0 / rhoA
    rc = rhoA * c
    Jc0, Jc1, Jc2 = Jw0, Jw1 - rc * c, Jw2 - rc * c
    iJc0, iJc1, iJc2 = 1.0 / Jc0, 1.0 / Jc1, 1.0 / Jc2
    w0, w1, w2 = b0 * iJc0, (b1 + c * b5) * iJc1, (b2 - c * b4) * iJc2
    dd_prev = 0.0
    for _ in range(n_iter):
        p0, p1, p2 = cayley_solve_s(a, w0, w1, w2, b3, b4, b5)
        v0, v1, v2 = p0 * irhoA, p1 * irhoA - c * w2, p2 * irhoA + c * w1
        m0, m1, m2 = Jc0 * w0, Jc1 * w1 - c * p2, Jc2 * w2 + c * p1
        c0, c1, c2 = cross_s(w0, w1, w2, m0, m1, m2)
        wm = a * a * (w0 * m0 + w1 * m1 + w2 * m2)
        e0, e1, e2 = cross_s(v0, v1, v2, b3, b4, b5)
        d0 = (m0 + a * c0 + wm * w0 + a * e0 - b0) * iJc0
        d1 = (m1 + a * c1 + wm * w1 + a * e1 - b1) * iJc1
        d2 = (m2 + a * c2 + wm * w2 + a * e2 - b2) * iJc2
        w0 -= d0
        w1 -= d1
        w2 -= d2
        dd = d0 * d0 + d1 * d1 + d2 * d2
        if converged_s(dd, w0 * w0 + w1 * w1 + w2 * w2, dd_prev):
            break
        dd_prev = dd
    p0, p1, p2 = cayley_solve_s(a, w0, w1, w2, b3, b4, b5)
    return w0, w1, w2, p0 * irhoA, p1 * irhoA - c * w2, p2 * irhoA + c * w1
