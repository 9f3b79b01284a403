"""A change of the step of ``"lgvi-filtered"`` or ``"lgvi-planar-filtered"`` that is itself
variational (docs/theory.md §15.8).

The Lagrangian of a step of length ``Δt`` is ``L_d = Δt [T(ξ) − ½ V_Δt(Hⁿ) − ½ V_Δt(Hⁿ⁺¹)]``
(the filtered potential of §15.1 at that step). Stationarity at the node ``Hⁿ`` between
a step ``Δt_a`` and a step ``Δt_b`` gives the discrete Euler–Poincaré equation with the
two discrete Legendre transforms equal (§3.5):

    D(Δt_b ξⁿ)ᵀ𝕁ξⁿ = D(−Δt_a ξⁿ⁻¹)ᵀ𝕁ξⁿ⁻¹ + (Δt_a F_a + Δt_b F_b)/(2 h w),

``F`` the node forces of each step's filtered stresses at ``Hⁿ``. For ``Δt_a = Δt_b`` it is
the step of §3.6. :func:`change_step` hands the state over: it finds the velocity ``ξ'``
of the new step with ``D(−Δt_b ξ')ᵀ𝕁ξ' = D(−Δt_a ξ)ᵀ𝕁ξ + (Δt_a F_a − Δt_b F_b)/(2 h w)``,
so that the new scheme's own next step (which adds ``Δt_b F_b/(h w)``) is the step above.
Every term is SE(3)-equivariant and the forces internal (they telescope for any
per-element stress, §15.3), so the spatial momentum is unchanged by the hand-over
(the new scheme's diagnostics read the same momentum to round-off). The Kelvin–Voigt
rate is kept (the previous strain moved so that ``(εⁿ − εⁿ⁻¹)/Δt`` is the same); the
loads must be off at the switch (the schedule puts it where none acts).

The planar scheme (docs/theory.md §15.9) is the 3D one restricted to the plane: the same
hand-over in the 3D layout of its state (zeros out of plane, which every term keeps), its
forces from its own in-plane sweep (``_planar_kernels.filtered_sweep_p``).
"""
from __future__ import annotations

import numpy as np

from ..errors import ParameterError
from ..model._discrete import CLAMPED, EXP, FREE, PINNED, compute_strains
from ..model.lie import dcayinvT_pair_s, dcayinvT_s, dexpinvT_pair_s
from ._lgvi_kernels import filter_stresses, offset_momentum_s, solve_node, solve_offset_node
from ._planar_kernels import W_F, W_G, filtered_sweep_p
from .filtered import FilteredLieGroupScheme
from .planar import IN_PLANE
from .planar_filtered import PlanarFilteredScheme

#: Iterations of the hand-over's node solves (they stop at round-off, §3.6).
_N_ITER = 20


def node_forces(scheme: FilteredLieGroupScheme, strain_prev: np.ndarray) -> np.ndarray:
    """``(N+1, 6)``: the node forces ``D(hε_j)ᵀσ̃_j − D(−hε_{j−1})ᵀσ̃_{j−1}`` (body frame,
    the kernel's ``rhs h w``) of the scheme's filtered stresses at its configuration,
    with the Kelvin–Voigt rate from ``strain_prev`` (``h εⁿ⁻¹``, the 3D layout ``(N, 6)``)
    at its own step; of a planar scheme, in the 3D layout (zeros out of plane)."""
    if isinstance(scheme, PlanarFilteredScheme):
        return _planar_node_forces(scheme, strain_prev)
    b = scheme.beam
    he = np.zeros((b.elements, 6))
    compute_strains(scheme.q, scheme.r, b.strain_map_code, he)
    # the step's own banded solve (its factor, the kernel the step compiled): h ε in
    # rows 0–5, h εⁿ⁻¹ in rows 12–17, σ̃ out in rows 6–11
    work = np.zeros((18, b.nodes))
    work[:6, :-1], work[12:, :-1] = he.T, strain_prev.T
    ch, ce = tuple(b.stiffness / b.spacing_m), tuple(b.stiffness * b.stress_free_strain)
    filter_stresses(work, np.int64(0), np.int64(12), ch, ce, float(scheme._kv_over_dt), np.int64(6), *scheme._filter)
    filtered = work[6:12, :-1].T
    pair = dexpinvT_pair_s if b.strain_map_code == EXP else dcayinvT_pair_s
    out = np.zeros((b.nodes, 6))
    for j in range(b.elements):
        f, g = pair(*he[j], *filtered[j])
        out[j] += f
        out[j + 1] -= g
    return out


def _planar_node_forces(scheme: PlanarFilteredScheme, strain_prev: np.ndarray) -> np.ndarray:
    """:func:`node_forces` of the planar scheme: its step's sweep (strains, banded in-plane
    solve, ``D(±hε)ᵀσ̃``) on a scratch copy of the previous strains (the sweep moves them)."""
    b = scheme.beam
    work = np.zeros_like(scheme._work)
    prev = np.ascontiguousarray(strain_prev[:, IN_PLANE].T)
    filtered_sweep_p(scheme.qp, scheme.rp, prev, work, b.elements, scheme._Ch, scheme._Ce0, float(scheme._kv_over_dt),
                     scheme._chart, *scheme._filt)  # fmt: skip
    out = np.zeros((b.nodes, 6))
    out[:-1, IN_PLANE] += work[W_F : W_F + 3, : b.elements].T
    out[1:, IN_PLANE] -= work[W_G : W_G + 3, : b.elements].T
    return out


def change_step(src: FilteredLieGroupScheme | PlanarFilteredScheme, dst: FilteredLieGroupScheme | PlanarFilteredScheme) -> None:
    """Hand the state of ``src`` (step ``Δt_a``) to ``dst`` (step ``Δt_b``, the same beam,
    the same scheme: both 3D or both planar) by the variational step change of the module
    doc; ``src`` is left as it was.

    Raises ``ParameterError`` for two schemes of different beams or kinds (nothing changed)."""
    if dst.beam is not src.beam:
        raise ParameterError("dst.beam", "another beam", "the beam of the scheme handing over (the same object)")
    planar = isinstance(src, PlanarFilteredScheme)
    if planar != isinstance(dst, PlanarFilteredScheme) or not isinstance(src, (FilteredLieGroupScheme, PlanarFilteredScheme)):
        raise ParameterError("dst", dst.name, f"a scheme of the kind of src ({src.name}): both lgvi-filtered or both planar")
    b = src.beam
    ta, tb = src.dt_s, dst.dt_s
    state = src.get_state()  # (the 3D layout: zeros out of plane for a planar one)
    q, r, xi_a, prev_a = state["q"], state["r"], state["xi"], state["strain_prev"]
    he = np.zeros((b.elements, 6))
    compute_strains(q, r, b.strain_map_code, he)
    # the Kelvin–Voigt rate (εⁿ − εⁿ⁻¹)/Δt kept across the change
    prev_b = he - (tb / ta) * (he - prev_a)
    fa = node_forces(src, prev_a)
    dst._set_state_arrays({"q": q, "r": r, "xi": xi_a, "strain_prev": prev_b})  # (the configuration: fb reads it)
    dst.ham_state[:] = src.ham_state
    dst.step_count = int(round(src.step_count * ta / tb))  # the same time (a switch on a frame boundary)
    dst._failed = None
    fb = node_forces(dst, prev_b)
    J = b.node_inertia
    inv_hw = 1.0 / (b.spacing_m * b.node_weights)
    end_c = b.end_offset_m
    codes = b.boundary.codes
    xi_b = np.zeros_like(xi_a)
    for j in range(b.nodes):
        code = codes[0] if j == 0 else (codes[1] if j == b.elements else FREE)
        if code == CLAMPED:  # it does not move
            continue
        c = end_c if j == 0 else (-end_c if j == b.elements else 0.0)
        c = c if code == FREE else 0.0
        x = xi_a[j]
        mu = offset_momentum_s(J[0], J[1], J[2], J[3], c, *x)
        p = np.array(dcayinvT_s(*(-ta * x), *mu))
        target = p + 0.5 * inv_hw[j] * (ta * fa[j] - tb * fb[j])
        # D(−Δt_b ξ')ᵀ𝕁ξ' = target: the node solve of §3.6 at the step −Δt_b
        if c != 0.0:
            xi_b[j] = solve_offset_node(*target, -tb, J[0], J[1], J[2], J[3], c, _N_ITER)
        else:
            g = target[:3] / J[:3]
            xi_b[j] = solve_node(*target, -tb, J[0], J[1], J[2], 1.0 / J[0], 1.0 / J[1], 1.0 / J[2], 1.0 / J[3],
                                 g[0], g[1], g[2], code == PINNED, _N_ITER)  # fmt: skip
    if planar:
        dst.xip[:] = xi_b[:, IN_PLANE].T
    else:
        dst.xi[:] = xi_b
