"""Numba kernels of the load signals (array-only; see ``excitation.py``).

Every kernel writes, for global steps ``step0 + i``, the force of the cell
``[t_i, t_i + Δt)`` with ``t_i = (step0 + i) Δt``: the exact cell average of the
analytic profile, so the impulse delivered does not depend on the step or on how a
render is cut into blocks.
"""
from __future__ import annotations

import math

from .._numba import helper, kernel
from ..model.lie import cross_s, qrot_s


@kernel
def one_minus_cosine_cells(t0, duration, amplitude, wavenumber, step0, dt, out):
    """Cell averages of ``A (1 − cos k(t − t0))`` on ``[t0, t0 + T)``, 0 elsewhere (N).

    Antiderivative ``A (t − sin(k(t − t0))/k)``. A strike is ``A = I/T, k = 2π/T``
    (a raised-cosine pulse, ``Σ F_i Δt = I`` exactly); a pluck's pull is
    ``A = F/2, k = π/T`` (a half-cosine ramp to F, released to 0 at ``t0 + T``).
    """
    t_end = t0 + duration
    for i in range(out.shape[0]):
        a = (step0 + i) * dt
        b = a + dt
        if b <= t0 or a >= t_end:
            out[i] = 0.0
            continue
        a = (t0 if t0 > a else a) - t0  # max(a, t0) and min(b, t_end), as numba's select them,
        b = (t_end if t_end < b else b) - t0  # without compiling its max/min overloads
        out[i] = amplitude * ((b - a) - (math.sin(wavenumber * b) - math.sin(wavenumber * a)) / wavenumber) / dt


@kernel
def force_cells(samples, rate_hz, t0, step0, dt, out):
    """A sampled force signal starting at ``t0``, linearly interpolated at each cell's
    midpoint (N); zero before ``t0`` and after the last sample."""
    n = samples.shape[0]
    for i in range(out.shape[0]):
        u = ((step0 + i + 0.5) * dt - t0) * rate_hz
        if u < 0.0 or u > n - 1:
            out[i] = 0.0
            continue
        k = int(u)
        if k >= n - 1:
            out[i] = samples[n - 1]
            continue
        f = u - k
        out[i] = (1.0 - f) * samples[k] + f * samples[k + 1]


# hammer parameters and state columns (see Hammer in excitation.py)
H_MASS, H_STIFF, H_EXP, H_START, H_SPEED = 0, 1, 2, 3, 4
H_OFF_Y, H_OFF_Z = 5, 6  # contact offset [y, z] (m) in the section plane, material frame
H_POS, H_VEL, H_PHASE = 0, 1, 2  # phase: 0 waiting, 1 in flight/contact, 2 gone


@helper
def hammer_force(par, state, h, global_step, surface_m, dt):
    """Felt force (N, along the hammer's direction) of hammer ``h`` in this step, and
    the hammer's own symplectic-Euler update (``v −= Δt F/m``, ``y += Δt v``).

    ``surface_m`` is the beam's contact point along the direction (m). The hammer
    appears touching the beam at its start step with its speed, and is gone once
    the felt is released (``y ≤ surface``) while it moves back.
    """
    if state[h, H_PHASE] == 0.0:
        if global_step < par[h, H_START]:
            return 0.0
        state[h, H_PHASE] = 1.0
        state[h, H_POS] = surface_m
        state[h, H_VEL] = par[h, H_SPEED]
    elif state[h, H_PHASE] == 2.0:
        return 0.0
    compression = state[h, H_POS] - surface_m
    force = 0.0
    if compression > 0.0:
        force = par[h, H_STIFF] * compression ** par[h, H_EXP]
    elif state[h, H_VEL] <= 0.0:
        state[h, H_PHASE] = 2.0
        return 0.0
    state[h, H_VEL] -= dt * force / par[h, H_MASS]
    state[h, H_POS] += dt * state[h, H_VEL]
    return force


# ----------------------------------------------------- a step's spatial node wrenches
# Shared by the 3D schemes' step loops (lgvi, intrinsic): the caller computes each
# hammer's contact coordinate from its own state layout.


@helper
def mark_loaded_nodes(node_loaded, load_node, ham_node):
    """``node_loaded[j] = True`` for every node a sparse load or a hammer reaches;
    returns whether there is any."""
    for i in range(load_node.shape[0]):
        node_loaded[load_node[i]] = True
    for i in range(ham_node.shape[0]):
        node_loaded[ham_node[i, 0]] = True
        node_loaded[ham_node[i, 1]] = True
    return load_node.shape[0] > 0 or ham_node.shape[0] > 0


@helper
def add_sparse_loads(node_force, step, signals, load_node, load_vec, load_chan):
    """``node_force[load_node[i]] += signals[load_chan[i], step] · load_vec[i]`` (N·m, N)."""
    for i in range(load_node.shape[0]):
        s = signals[load_chan[i], step]
        nd = load_node[i]
        for k in range(6):
            node_force[nd, k] += s * load_vec[i, k]


@helper
def spread_hammer_force(node_force, i, f, ham_node, ham_w, ham_dir):
    """Hammer ``i``'s contact force ``f`` (N, along its direction) onto its two nodes."""
    if f != 0.0:
        ia, ib = ham_node[i, 0], ham_node[i, 1]
        for k in range(3):
            node_force[ia, 3 + k] += f * ham_w[i, 0] * ham_dir[i, k]
            node_force[ib, 3 + k] += f * ham_w[i, 1] * ham_dir[i, k]


@helper
def hammer_wrench(
    node_force, i, global_step, dt, ham_node, ham_w, ham_dir, ham_par, ham_state,
    qa0, qa1, qa2, qa3, ra0, ra1, ra2, qb0, qb1, qb2, qb3, rb0, rb1, rb2,
):  # fmt: skip
    """Hammer ``i``'s step on its two nodes ``a, b`` (rotations ``q``, positions ``r``
    now): the contact point ``Σ w (r + R r_off)`` read along the hammer's direction, its
    felt force F onto the nodes and, off the axis, each node's share ``w (R r_off) × F``
    of the moment (spatial; the arm interpolated as ``engine.rigid.rest_arm`` does)."""
    wa, wb = ham_w[i, 0], ham_w[i, 1]
    dx, dy, dz = ham_dir[i, 0], ham_dir[i, 1], ham_dir[i, 2]
    surface = wa * (ra0 * dx + ra1 * dy + ra2 * dz) + wb * (rb0 * dx + rb1 * dy + rb2 * dz)
    oy, oz = ham_par[i, H_OFF_Y], ham_par[i, H_OFF_Z]
    eccentric = oy != 0.0 or oz != 0.0
    c0, c1, c2 = 0.0, 0.0, 0.0
    if eccentric:
        a0, a1, a2 = qrot_s(qa0, qa1, qa2, qa3, 0.0, oy, oz)
        b0, b1, b2 = qrot_s(qb0, qb1, qb2, qb3, 0.0, oy, oz)
        c0, c1, c2 = wa * a0 + wb * b0, wa * a1 + wb * b1, wa * a2 + wb * b2
        surface += c0 * dx + c1 * dy + c2 * dz
    f = hammer_force(ham_par, ham_state, i, global_step, surface, dt)
    spread_hammer_force(node_force, i, f, ham_node, ham_w, ham_dir)
    if eccentric and f != 0.0:
        m0, m1, m2 = cross_s(c0, c1, c2, f * dx, f * dy, f * dz)
        ia, ib = ham_node[i, 0], ham_node[i, 1]
        node_force[ia, 0] += wa * m0
        node_force[ia, 1] += wa * m1
        node_force[ia, 2] += wa * m2
        node_force[ib, 0] += wb * m0
        node_force[ib, 1] += wb * m1
        node_force[ib, 2] += wb * m2
    return f
