"""The step-filtered Lie-group variational integrator (docs/theory.md §15), scheme
``"lgvi-filtered"``: the real-time 3D scheme, one step per output sample.

It is the discrete variational integrator of §3 for a *modified* discrete Lagrangian,
whose potential ``V_Δt = ½ Σ h eᵀ [φ(Y) C] e`` (``e = ε − ε0``) replaces the quadratic
``½ Σ h eᵀ C e``. ``Y = Δt² (C/h) B M⁻¹ Bᵀ`` is a constant element-space operator of the
rest state (``B`` the strain Jacobian, ``M`` the node masses) and

    φ(y) = 1 / (1 + y/12 + c y²),   c = (1 + μ)/144,  μ = 0.1.

In the step this is one change: the element stresses ``σ`` are filtered, ``σ̃ = φ(Y)σ``
(a banded SPD solve with a matrix factored once), before they become node forces
``D(hε)ᵀσ̃ − D(−hε)ᵀσ̃``. Because ``V_Δt`` depends on the strains only, it is
SE(3)-invariant and the scheme keeps everything that makes ``"lgvi"`` conservative:

* the spatial momentum is conserved exactly (discrete Noether; to the node solve's
  round-off), an impulse changes it by exactly the impulse;
* it is symplectic: the energy ``T + V_Δt`` stays in a band without drift (the physical
  energy ``T + V`` too, in a band that shrinks with Δt, as ``φ → 1``).

Linearised, it is the leapfrog recursion of the modified stiffness ``K φ(Δt² M⁻¹K)``:
mode ``ω`` (``x = (ωΔt)²``) steps with ``cos θ = 1 − x φ(x)/2``. ``x φ(x) ≤ 1/(2√c +
1/12) ≈ 3.874 < 4`` for every ``x``, so without losses the scheme is stable at any step
(the stiff axial and shear modes no longer set it), and ``θ = ωΔt (1 − (1/720 +
μ/288)(ωΔt)⁴ + …)``: a partial is flat by ``(ωΔt)⁴/576`` (0.55 cent at 5 kHz, 48 kHz),
the accuracy of the (2,2) Padé map. Caveat (as for it, §6.6): a mode far above Nyquist
(``x ≫ 1``) steps at ``θ ≈ 12/(√(1+μ) ωΔt)``, a low numerical frequency; smooth loads do
not excite it. The stiff modes are softened by ``φ ≪ 1`` but driven by unfiltered forces
(an impulsive load, the geometric coupling of a large motion): at large amplitude their
hidden strain (:meth:`FilteredLieGroupScheme.hidden_potential_ratio`) detunes or
destabilises the motion, so a ``Synth`` pilots the scene's excitations and substeps
where it must (``engine.planner.filtered_oversample``, docs/theory.md §15.5–§15.6).
"""
from __future__ import annotations

import math

import numpy as np
import scipy.linalg
import scipy.sparse
import scipy.sparse.csgraph

from ..errors import ParameterError
from ..model.beam import Beam, rest_configuration
from ..model.lie import cay_s, dcayinvT_pair_s, dexpinvT_pair_s, qmul_s, qrot_s
from ..model._discrete import EXP, compute_strains
from ..model.linear import linear_model
from .base import register_scheme
from .._numba import kernel
from ._filtered_kernels import BAND, filter_solve
from .lgvi import LieGroupScheme

#: ``μ`` of ``c = (1 + μ)/144``: the margin of ``max x φ(x)`` below 4 (μ = 0 reaches 4).
FILTER_MARGIN = 0.1
FILTER_C = (1.0 + FILTER_MARGIN) / 144.0


def filter_gain(x):
    """``φ(x) = 1/(1 + x/12 + c x²)``, the stiffness filter of a mode with ``x = (ωΔt)²``."""
    x = np.asarray(x, dtype=float)
    return 1.0 / (1.0 + x / 12.0 + FILTER_C * x * x)


#: ``max_x x φ(x) = 1/(2√c + 1/12)`` (at ``x = 1/√c``), below the leapfrog limit 4.
MAX_FILTERED_X = 1.0 / (2.0 * math.sqrt(FILTER_C) + 1.0 / 12.0)


def numerical_phase(z) -> np.ndarray:
    """Phase per step (rad) of an undamped mode with ``ωΔt = z``: ``arccos(1 − z² φ(z²)/2)``."""
    z = np.asarray(z, dtype=float)
    return np.arccos(1.0 - 0.5 * z * z * filter_gain(z * z))


def signed_warp(z) -> np.ndarray:
    """Relative pitch error ``θ/z − 1`` of a partial at ``z = ωΔt`` (≈ ``−z⁴/576``)."""
    z = np.asarray(z, dtype=float)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(z > 1e-3, numerical_phase(z) / np.where(z > 1e-3, z, 1.0) - 1.0, -(z**4) / 576.0)


def strain_jacobian(beam: Beam) -> np.ndarray:
    """``B = ∂(hε)/∂δ`` at rest, ``(6N, 6(N+1))``: element ``k`` reads ``−D(hε_k)`` of node
    ``k`` and ``D(−hε_k)`` of node ``k+1`` (the transposes of the operators that turn its
    stress into node forces, ``_discrete.element_stress``), so ``Bᵀσ`` is the kernel's
    force exactly."""
    q, r = rest_configuration(beam)
    x = np.zeros((beam.elements, 6))
    compute_strains(q, r, beam.strain_map_code, x)
    pair = dexpinvT_pair_s if beam.strain_map_code == EXP else dcayinvT_pair_s
    B = np.zeros((6 * beam.elements, 6 * beam.nodes))
    eye = np.eye(6)
    for k in range(beam.elements):
        DpT = np.zeros((6, 6))
        DmT = np.zeros((6, 6))
        for i in range(6):
            f, g = pair(*x[k], *eye[i])
            DpT[:, i], DmT[:, i] = f, g
        B[6 * k : 6 * k + 6, 6 * k : 6 * k + 6] = -DpT.T
        B[6 * k : 6 * k + 6, 6 * k + 6 : 6 * k + 12] = DmT.T
    return B


def filter_operator(beam: Beam, dt_s: float) -> tuple[np.ndarray, np.ndarray]:
    """``(A, s)``: the SPD matrix ``A = I + Ŷ/12 + c Ŷ²`` of the filter in the energy
    scaling (``Ŷ = Δt² S B M⁻¹ Bᵀ S``, ``S = (C/h)^{1/2}`` per element) and the scale
    ``s`` (``σ̃ = S A⁻¹ S⁻¹ σ``), over the 6N element stresses (element-major)."""
    B = strain_jacobian(beam)
    free = linear_model(beam).free_dofs
    n = beam.nodes
    M = np.zeros((6 * n, 6 * n))
    for j, Mj in enumerate(beam.node_mass_matrices()):
        M[6 * j : 6 * j + 6, 6 * j : 6 * j + 6] = Mj
    Bf = B[:, free]
    W = Bf @ np.linalg.solve(M[np.ix_(free, free)], Bf.T)
    s = np.tile(np.sqrt(beam.stiffness / beam.spacing_m), beam.elements)
    Yh = dt_s * dt_s * (s[:, None] * W * s[None, :])
    Yh = 0.5 * (Yh + Yh.T)
    A = np.eye(len(s)) + Yh / 12.0 + FILTER_C * (Yh @ Yh)
    A[np.abs(A) < 1e-14 * np.abs(A).max()] = 0.0
    return 0.5 * (A + A.T), s


def factor_filter(A: np.ndarray, s: np.ndarray):
    """Kernel arrays ``(f_row, f_col, f_sc, f_lb, f_x)`` of ``σ ← S A⁻¹ S⁻¹ σ``
    (``_filtered_kernels.filter_solve``): the independent chains of ``A`` (its connected
    components; a straight beam: its four families), each in reverse Cuthill–McKee
    order and Cholesky-factored in band form, padded to one length and bandwidth."""
    n_comp, labels = scipy.sparse.csgraph.connected_components(scipy.sparse.csr_matrix(A != 0), directed=False)
    chains = []
    for c in range(n_comp):
        idx = np.flatnonzero(labels == c)
        Ac = A[np.ix_(idx, idx)]
        perm = scipy.sparse.csgraph.reverse_cuthill_mckee(scipy.sparse.csr_matrix(Ac), symmetric_mode=True)
        Ap = Ac[np.ix_(perm, perm)]
        i, j = np.nonzero(Ap)
        kd = max(int(np.abs(i - j).max()), 1)
        ab = np.zeros((kd + 1, len(idx)))
        for d in range(kd + 1):
            ab[d, : len(idx) - d] = np.diagonal(Ap, -d)
        chains.append((idx[perm], scipy.linalg.cholesky_banded(ab, lower=True)))
    kd = max(max(cb.shape[0] - 1 for _, cb in chains), BAND)  # padded to the unrolled band
    L = max(len(u) for u, _ in chains)
    f_row = np.full((n_comp, L), -1, np.int64)
    f_col = np.zeros((n_comp, L), np.int64)
    f_sc = np.ones((n_comp, L, 2))
    f_lb = np.zeros((2, n_comp, L, kd + 1))
    for c, (u, cb) in enumerate(chains):
        m = len(u)
        f_row[c, :m], f_col[c, :m] = u % 6, u // 6
        f_sc[c, :m, 0], f_sc[c, :m, 1] = 1.0 / s[u], s[u]
        for d in range(1, cb.shape[0]):
            f_lb[0, c, d:m, d] = cb[d, : m - d] / cb[0, d:m]  # L[p, p−d] / L[p, p]
            f_lb[1, c, : m - d, d] = cb[d, : m - d] / cb[0, : m - d]  # L[p+d, p] / L[p, p]
        f_lb[:, c, :, 0] = 1.0
        f_lb[:, c, :m, 0] = 1.0 / cb[0]
    return f_row, f_col, f_sc, f_lb, np.zeros((n_comp, L + 2 * kd))


@kernel
def _filter_stresses(work, f_row, f_col, f_sc, f_lb, f_x):
    """``σ ← φ(Y)σ`` in rows 0–5 of ``work`` (the step's own solve, :func:`filter_solve`)."""
    filter_solve(work, 0, f_row, f_col, f_sc, f_lb, f_x)


@register_scheme
class FilteredLieGroupScheme(LieGroupScheme):
    """The Lie-group variational integrator with a step-filtered potential (docs/theory.md
    §15): ``"lgvi"``'s conservation laws at one step per output sample.

    Exact spatial momentum (discrete Noether), symplectic (energy in a band, no drift),
    stable at any step without losses, partials flat by about ``(ωΔt)⁴/576``. Each step
    is an ``"lgvi"`` step plus one banded solve over the element stresses.

    Parameters
    ----------
    beam : Beam
    dt_s : float
        Time step (s); any step is stable without losses. With losses, a step at which
        a mode's damped recursion would grow is refused.
    n_iter : int
        Most fixed-point iterations of each node's implicit solve (stops at round-off).
    check_stability : bool
        Refuse a step at which the damped linear recursion is unstable.

    Examples
    --------
    >>> from reissner_audio.model.beam import Beam, Section, Material
    >>> s = FilteredLieGroupScheme(Beam(0.5, Section.circle(0.005), Material.steel(), 16), 1 / 48000)
    >>> s.advance(100)
    """

    name = "lgvi-filtered"
    strain_maps = ("cayley", "exp")  # its force sweep has no mean-chart D, nor the mean4/mean6 coupling
    nonlinear = True
    auto_oversample = 1
    #: No explicit stability limit (the step is free without losses; see the constructor).
    stability_limit_s = None

    @classmethod
    def default_step_s(cls, beam: Beam) -> float:
        """One sample at 48 kHz (s)."""
        return 1.0 / 48000.0

    def __init__(self, beam: Beam, dt_s: float, n_iter: int = 8, check_stability: bool = True) -> None:
        super().__init__(beam, dt_s, n_iter, check_stability=False)
        if check_stability:
            self._check_damped(beam)
        self._A, self._s = filter_operator(beam, self.dt_s)
        self._filter = factor_filter(self._A, self._s)

    def _check_damped(self, beam: Beam) -> None:
        """Jury's criterion for the filtered, damped recursion of every mode (§15):
        ``p (1 + 2η/Δt) + 2αΔt < 4`` with ``p = x φ(x)``; first by the bound
        ``p ≤ MAX_FILTERED_X``, else mode by mode."""
        alpha, eta = beam.loss_coefficients
        dt = self.dt_s
        if MAX_FILTERED_X * (1.0 + 2.0 * eta / dt) + 2.0 * alpha * dt < 4.0:
            return
        x = (linear_model(beam).angular_frequencies * dt) ** 2
        p = x * filter_gain(x)
        worst = float(np.max(p * (1.0 + 2.0 * eta / dt) + 2.0 * alpha * dt))
        if not worst < 4.0:
            raise ParameterError("dt_s", dt, f"a step at which every damped mode decays (Jury: {worst:.4g} ≥ 4)")

    @property
    def bandwidth(self) -> int:
        """Half-bandwidth of the factored filter matrix (in its reordered unknowns)."""
        return int(self._filter[3].shape[3] - 1)

    def hidden_potential_ratio(self) -> float:
        """``V / V_Δt`` of the current strains: the physical elastic energy ``½ Σ h e·Ce``
        over the filtered one ``½ Σ h e·φ(Y)Ce`` (docs/theory.md §15.5). Near 1 (below
        ``1 + x/12`` of the highest excited partial) while only resolved modes move; large
        where the stiff modes, which the filter softens by ``φ ≪ 1``, hold strain."""
        b = self.beam
        e = np.zeros((b.elements, 6))
        compute_strains(self.q, self.r, b.strain_map_code, e)
        e = e / b.spacing_m - b.stress_free_strain[None, :]
        sigma = b.stiffness[None, :] * e
        work = np.zeros((6, b.nodes))
        work[:, :-1] = sigma.T
        _filter_stresses(work, *self._filter)
        v_plain, v_filtered = float(np.sum(e * sigma)), float(np.sum(e.T * work[:, :-1]))
        return v_plain / v_filtered if v_filtered > 0.0 else 1.0

    def filtered_energy(self) -> float:
        """``T(ξⁿ) + ½ Σ h eⁿ·[φ(Y) C eⁿ⁺¹]`` (J): the kinetic energy of the half-step
        velocity and the filtered potential between the configurations ``Hⁿ = Hⁿ⁺¹ τ(−Δt ξⁿ)``
        and ``Hⁿ⁺¹`` — the quadratic invariant of the linearised scheme (the leapfrog
        energy ``½ vᵀMv + ½ qⁿᵀ K φ qⁿ⁺¹``), conserved exactly at small amplitude."""
        b = self.beam
        q0, r0 = np.zeros_like(self.q), np.zeros_like(self.r)
        for j in range(b.nodes):
            t = cay_s(*(-self.dt_s * self.xi[j]))
            q0[j] = qmul_s(*self.q[j], *t[:4])
            r0[j] = self.r[j] + np.array(qrot_s(*self.q[j], *t[4:]))
        e = []
        for q, r in ((q0, r0), (self.q, self.r)):
            x = np.zeros((b.elements, 6))
            compute_strains(q, r, b.strain_map_code, x)
            e.append(x / b.spacing_m - b.stress_free_strain[None, :])
        sigma = (b.stiffness[None, :] * e[1]).ravel()
        filtered = self._s * scipy.linalg.solve(self._A, sigma / self._s, assume_a="pos")
        v_mix = 0.5 * b.spacing_m * float(e[0].ravel() @ filtered)
        v_plain = 0.5 * b.spacing_m * float(np.sum(b.stiffness[None, :] * e[1] * e[1]))
        return self.diagnostics().energy_j - v_plain + v_mix
