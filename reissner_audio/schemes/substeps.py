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

The two schemes may be of two equal beams (``==``: one note's voices at two steps, each
built from the tuned scene, engine/restrike.py), and of two filters (another peak).
"""
from __future__ import annotations

import numpy as np

from ..errors import ParameterError
from ..model._discrete import CLAMPED, EXP, FREE, PINNED, compute_strains
from ..model.lie import dcayinvT_pair_s, dcayinvT_s, dexpinvT_pair_s
from ._lgvi_kernels import filter_stresses, offset_momentum_s, solve_node, solve_offset_node
from ._planar_kernels import W_F, W_G, WORK_ROWS, filtered_sweep_p
from .filtered import FilteredLieGroupScheme
from .planar import IN_PLANE
from .planar_filtered import PlanarFilteredScheme

#: Iterations of the hand-over's node solves (they stop at round-off, §3.6).
_N_ITER = 20


class HandOverScratch:
    """The arrays of :func:`change_step` and :func:`node_forces` on ``beam``, made once: given
    it, a hand-over allocates nothing of the beam's size (a run that switches its step
    inside ``process()``, engine/step_switching.py; a re-strike onto a finer step,
    engine/restrike.py) and computes the same bits."""

    def __init__(self, beam) -> None:
        self.beam = beam
        self.strains = np.zeros((beam.elements, 6))  # h ε at the configuration
        self.prev = np.zeros((beam.elements, 6))  # the new step's h εⁿ⁻¹
        self.work = np.zeros((18, beam.nodes))  # the banded solve's rows (node_forces)
        self.forces = np.zeros((2, beam.nodes, 6))  # the two steps' node forces
        self.ch, self.ce = tuple(beam.stiffness / beam.spacing_m), tuple(beam.stiffness * beam.stress_free_strain)
        self.chart = beam.strain_map_code
        self.J = beam.node_inertia
        self.inv_hw = 1.0 / (beam.spacing_m * beam.node_weights)
        self.end_c = beam.end_offset_m
        self.codes = beam.boundary.codes
        n = beam.nodes  # a planar hand-over's 3D layout of its state, its sweep's rows
        self.planar = (np.zeros((n, 4)), np.zeros((n, 3)), np.zeros((n, 6)), np.zeros((beam.elements, 6)), np.zeros((n, 6)))
        self.sweep = (np.zeros((WORK_ROWS, n)), np.zeros((3, beam.elements)))


def node_forces(scheme: FilteredLieGroupScheme | PlanarFilteredScheme, strain_prev: np.ndarray,
                scratch: HandOverScratch | None = None, out: np.ndarray | None = None) -> np.ndarray:  # fmt: skip
    """``(N+1, 6)``: the node forces ``D(hε_j)ᵀσ̃_j − D(−hε_{j−1})ᵀσ̃_{j−1}`` (body frame,
    the kernel's ``rhs h w``) of the scheme's filtered stresses at its configuration,
    with the Kelvin–Voigt rate from ``strain_prev`` (``h εⁿ⁻¹``, the 3D layout ``(N, 6)``)
    at its own step; of a planar scheme, in the 3D layout (zeros out of plane). Into
    ``out`` if given, with the arrays of ``scratch`` (made here if None)."""
    b = scheme.beam
    sc = HandOverScratch(b) if scratch is None else scratch
    if isinstance(scheme, PlanarFilteredScheme):
        return _planar_node_forces(scheme, strain_prev, sc, out)
    he = sc.strains
    compute_strains(scheme.q, scheme.r, sc.chart, he)
    # the step's own banded solve (its factor, the kernel the step compiled): h ε in
    # rows 0–5, h εⁿ⁻¹ in rows 12–17, σ̃ out in rows 6–11
    work = sc.work
    work[:] = 0.0
    work[:6, :-1], work[12:, :-1] = he.T, strain_prev.T
    filter_stresses(work, np.int64(0), np.int64(12), sc.ch, sc.ce, float(scheme._kv_over_dt), np.int64(6), *scheme._filter)
    filtered = work[6:12, :-1].T
    pair = dexpinvT_pair_s if sc.chart == EXP else dcayinvT_pair_s
    if out is None:
        out = np.zeros((b.nodes, 6))
    else:
        out[:] = 0.0
    for j in range(b.elements):
        f, g = pair(*he[j], *filtered[j])
        out[j] += f
        out[j + 1] -= g
    return out


def _planar_node_forces(scheme: PlanarFilteredScheme, strain_prev: np.ndarray, sc: HandOverScratch,
                        out: np.ndarray | None) -> np.ndarray:  # fmt: skip
    """:func:`node_forces` of the planar scheme: its step's sweep (strains, banded in-plane
    solve, ``D(±hε)ᵀσ̃``) on a scratch copy of the previous strains (the sweep moves them),
    in the arrays of ``sc``."""
    b = scheme.beam
    work, prev = sc.sweep
    work[:] = 0.0
    for i, k in enumerate(IN_PLANE):  # (basic indexing: a fancy index allocates)
        prev[i] = strain_prev[:, k]
    filtered_sweep_p(scheme.qp, scheme.rp, prev, work, b.elements, scheme._Ch, scheme._Ce0, float(scheme._kv_over_dt),
                     scheme._chart, *scheme._filt)  # fmt: skip
    if out is None:
        out = np.zeros((b.nodes, 6))
    else:
        out[:] = 0.0
    for i, k in enumerate(IN_PLANE):
        out[:-1, k] += work[W_F + i, : b.elements]
        out[1:, k] -= work[W_G + i, : b.elements]
    return out


def change_step(src: FilteredLieGroupScheme | PlanarFilteredScheme, dst: FilteredLieGroupScheme | PlanarFilteredScheme,
                scratch: HandOverScratch | None = None) -> None:  # fmt: skip
    """Hand the state of ``src`` (step ``Δt_a``) to ``dst`` (step ``Δt_b``, the same beam
    or an equal one, the same scheme: both 3D or both planar) by the variational step change
    of the module doc; ``src`` is left as it was. With ``scratch`` (of that beam) it
    allocates nothing of the beam's size.

    Raises ``ParameterError`` for two schemes of different beams or kinds, or a scratch of
    another beam (nothing changed)."""
    if dst.beam is not src.beam and dst.beam != src.beam:
        raise ParameterError("dst.beam", "another beam", "the beam of the scheme handing over (or one equal to it)")
    planar = isinstance(src, PlanarFilteredScheme)
    kind = PlanarFilteredScheme if planar else FilteredLieGroupScheme
    if not isinstance(src, kind):
        raise ParameterError("src", type(src).__name__, "an lgvi-filtered or lgvi-planar-filtered scheme")
    if not isinstance(dst, kind):
        raise ParameterError("dst", dst.name, f"a scheme of the kind of src ({src.name}): both lgvi-filtered or both planar")
    b = src.beam
    sc = HandOverScratch(b) if scratch is None else scratch
    if sc.beam is not b and sc.beam != b:
        raise ParameterError("scratch", "another beam's", "a HandOverScratch of the schemes' beam")
    if planar:
        _change_planar_step(src, dst, sc)
        return
    ta, tb = src.dt_s, dst.dt_s
    prev_b = _kept_rate_strains(src.q, src.r, src.strain_prev, ta, tb, sc)
    dst.q[:] = src.q
    dst.r[:] = src.r
    dst.strain_prev[:] = prev_b
    _same_time(src, dst)
    fa = node_forces(src, src.strain_prev, sc, sc.forces[0])
    fb = node_forces(dst, prev_b, sc, sc.forces[1])
    _new_velocities(src.xi, fa, fb, ta, tb, sc, dst.xi)


def _change_planar_step(src: PlanarFilteredScheme, dst: PlanarFilteredScheme, sc: HandOverScratch) -> None:
    """:func:`change_step` of the planar scheme, in the 3D layout of its state (``sc.planar``)."""
    ta, tb = src.dt_s, dst.dt_s
    q, r, xi_a, prev_a, xi_b = sc.planar  # (zeros out of plane)
    q[:, 0], q[:, 3] = src.qp
    r[:, 0], r[:, 1] = src.rp
    for i, k in enumerate(IN_PLANE):
        xi_a[:, k] = src.xip[i]
        prev_a[:, k] = src.strain_prev[i]
    prev_b = _kept_rate_strains(q, r, prev_a, ta, tb, sc)  # (dst copies it in)
    fa = node_forces(src, prev_a, sc, sc.forces[0])
    dst._set_state_arrays({"q": q, "r": r, "xi": xi_a, "strain_prev": prev_b})  # (the configuration: fb reads it)
    _same_time(src, dst)
    fb = node_forces(dst, prev_b, sc, sc.forces[1])
    _new_velocities(xi_a, fa, fb, ta, tb, sc, xi_b)
    for i, k in enumerate(IN_PLANE):
        dst.xip[i] = xi_b[:, k]


def _kept_rate_strains(q, r, prev_a, ta: float, tb: float, sc: HandOverScratch) -> np.ndarray:
    """The new step's ``h εⁿ⁻¹`` (in ``sc.prev``) keeping the Kelvin–Voigt rate
    ``(εⁿ − εⁿ⁻¹)/Δt`` across the change: ``he − (tb/ta)(he − εⁿ⁻¹)``."""
    he, prev_b = sc.strains, sc.prev
    compute_strains(q, r, sc.chart, he)
    np.subtract(he, prev_a, out=prev_b)
    prev_b *= tb / ta
    np.subtract(he, prev_b, out=prev_b)
    return prev_b


def _same_time(src, dst) -> None:
    """The new scheme at the time of the old (a switch on a frame boundary), hammers as they were."""
    dst.ham_state[:] = src.ham_state
    dst.step_count = int(round(src.step_count * src.dt_s / dst.dt_s))
    dst._failed = None


def _new_velocities(xi_a, fa, fb, ta: float, tb: float, sc: HandOverScratch, xi_out) -> None:
    """``xi_out``: each node's velocity of the new step, ``D(−Δt_b ξ')ᵀ𝕁ξ' = D(−Δt_a ξ)ᵀ𝕁ξ
    + (Δt_a F_a − Δt_b F_b)/(2 h w)`` (module doc), a clamped node at rest."""
    b = sc.beam
    J, inv_hw, end_c, codes = sc.J, sc.inv_hw, sc.end_c, sc.codes
    for j in range(b.nodes):
        code = codes[0] if j == 0 else (codes[1] if j == b.elements else FREE)
        if code == CLAMPED:  # it does not move
            xi_out[j] = 0.0
            continue
        c = end_c if j == 0 else (-end_c if j == b.elements else 0.0)
        c = c if code == FREE else 0.0
        x = xi_a[j]
        mu = offset_momentum_s(J[0], J[1], J[2], J[3], c, *x)
        p = np.array(dcayinvT_s(*(-ta * x), *mu))
        target = p + 0.5 * inv_hw[j] * (ta * fa[j] - tb * fb[j])
        # D(−Δt_b ξ')ᵀ𝕁ξ' = target: the node solve of §3.6 at the step −Δt_b
        if c != 0.0:
            xi_out[j] = solve_offset_node(*target, -tb, J[0], J[1], J[2], J[3], c, _N_ITER)
        else:
            g = target[:3] / J[:3]
            xi_out[j] = solve_node(*target, -tb, J[0], J[1], J[2], 1.0 / J[0], 1.0 / J[1], 1.0 / J[2], 1.0 / J[3],
                                   g[0], g[1], g[2], code == PINNED, _N_ITER)  # fmt: skip
