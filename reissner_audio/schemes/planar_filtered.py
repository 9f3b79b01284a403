"""The step-filtered Lie-group integrator on the plane, scheme ``"lgvi-planar-filtered"``
(docs/theory.md §15.9): ``"lgvi-filtered"`` restricted to SE(2), as ``"lgvi-planar"`` is
``"lgvi"`` restricted to it.

A planar rest shape (straight, or curved about e3) is symmetric under ``z → −z``, so the
filter's operator ``Y = Δt² (C/h) B M⁻¹ Bᵀ`` does not couple the in-plane stresses
(bending about e3, axial, shear along e2: the components 2, 3, 4) with the others.
The filtered potential ``V_Δt = ½ Σ h eᵀ [φ(Y) C] e`` restricted to the plane is
therefore the planar one of the in-plane block of ``Y``, and a planar motion steps as in
``"lgvi-filtered"`` (to round-off; the same operations in the same order where the
planar kernels keep them). The step is ``"lgvi-planar"``'s with the element stresses
filtered, ``σ̃ = φ(Y)σ``, by one banded SPD solve with the in-plane factor
(``filtered.factor_filter``: two chains, the axial and the in-plane bending family of a
straight beam). It conserves what ``"lgvi-filtered"`` conserves (momentum exactly, the
energy ``T + V_Δt`` in a band without drift) and is stable at any step without losses:
one step per output sample at the planar scheme's cost per node-step.

States, records and diagnostics are ``"lgvi-planar"``'s (the 3D layout with zeros out of
plane); its 3D twin, when a live event leaves the plane, is ``"lgvi-filtered"`` with the
same ``filter_beta``.
"""
from __future__ import annotations

import numpy as np

from .._lazy import lazy_scipy
from ..model.beam import Beam
from .base import register_scheme
from ._planar_kernels import W_S, W_T, filtered_sweep_p
from ..errors import ParameterError
from ..model.linear import linear_model
from .filtered import (
    FilteredLieGroupScheme, checked_floor, factor_filter, filter_coefficients, filter_operator, floor_coefficients,
    scaled_operator, strain_jacobian, with_numerator,
)  # fmt: skip
from .planar import IN_PLANE, PlanarLieGroupScheme

scipy = lazy_scipy("scipy.linalg")  # imported at its first use (reissner_audio/_lazy.py)


def inplane_rows(beam: Beam) -> np.ndarray:
    """The in-plane stresses' rows (components 2, 3, 4 of every element) among the 6N."""
    return (6 * np.arange(beam.elements)[:, None] + IN_PLANE[None, :]).ravel()


def inplane_filter(beam: Beam, dt_s: float, beta=None, c=None, scaled=None) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """``(A, s, A_p, s_p)``: :func:`~reissner_audio.schemes.filtered.filter_operator` of the
    beam (6 stresses per element) and its in-plane block (3 per element: components 2, 3,
    4, element-major), which is all of it that a planar motion reads (the two blocks do
    not couple about a planar rest shape). ``scaled``: as :func:`filter_operator`'s."""
    A, s = filter_operator(beam, dt_s, beta, c, scaled)
    idx = inplane_rows(beam)
    return A, s, np.ascontiguousarray(A[np.ix_(idx, idx)]), np.ascontiguousarray(s[idx])


@register_scheme
class PlanarFilteredScheme(PlanarLieGroupScheme):
    """The step-filtered Lie-group integrator on SE(2) (docs/theory.md §15.9).

    ``"lgvi-filtered"`` on planar motion (to round-off) at ``"lgvi-planar"``'s cost per
    node-step plus one banded solve over the in-plane stresses: exact spatial momentum,
    symplectic, stable at any step without losses, partials flat by about ``(ωΔt)⁴/576``
    (β = 1/12), or tuned by ``filter_beta`` (§15.7).

    Parameters
    ----------
    beam : Beam
        Straight along x or curved about e3 only; strain map ``"cayley"`` or ``"exp"``.
    dt_s : float
        Time step (s); any step is stable without losses. With losses, a step at which
        a mode's damped recursion would grow is refused.
    n_iter : int
        Most fixed-point iterations of each node's implicit solve.
    check_stability : bool
        Refuse a step at which the damped linear recursion is unstable.
    filter_beta : float, optional
        The filter's ``β`` in :data:`~reissner_audio.schemes.filtered.FILTER_BETA_RANGE`
        (``c`` = :func:`~reissner_audio.schemes.filtered.margin_kept_c`); None: 1/12.
    filter_floor : float
        ``F`` in :data:`~reissner_audio.schemes.filtered.FILTER_FLOOR_RANGE`: the floored filter
        ``φ = (1 + a y)/(1 + b y + c y²)`` of ``"lgvi-filtered"`` (docs/theory.md §15.11), its
        numerator on the in-plane block; 0 (default): the shipped filter.
    filter_peak : float, optional
        A lower ``max x φ(x)`` (``"lgvi-filtered"``'s, docs/theory.md §15.14); None: the shipped 3.874.

    Examples
    --------
    >>> import reissner_audio as ra
    >>> beam = ra.Beam(0.5, ra.Section.circle(0.005), ra.Material.steel(), 32)
    >>> sol = ra.solve(beam, 0.01, method="lgvi-planar-filtered", dt_s=1 / 48000)  # 480 steps
    """

    name = "lgvi-planar-filtered"
    strain_maps = FilteredLieGroupScheme.strain_maps
    auto_oversample = 1
    stability_limit_s = None  # the step is free without losses
    default_step_s = FilteredLieGroupScheme.default_step_s
    _check_damped = FilteredLieGroupScheme._check_damped
    filtered_energy = FilteredLieGroupScheme.filtered_energy

    def __init__(
        self, beam: Beam, dt_s: float, n_iter: int = 8, check_stability: bool = True, filter_beta: float | None = None,
        filter_floor: float = 0.0, filter_peak: float | None = None,
    ) -> None:
        self._beta, self._c = filter_coefficients(filter_beta, filter_peak)  # (refused before any state is built)
        floor = checked_floor(filter_floor, filter_peak)
        super().__init__(beam, dt_s, n_iter, check_stability=False)
        self._a, self._aY, self.filter_floor, self.filter_peak = 0.0, None, floor, filter_peak
        if floor:  # (1 + a y)/(1 + b y + c y²), as lgvi-filtered (§15.11)
            self._a, self._beta, self._c = floor_coefficients(self._beta, self.filter_floor)
        scaled = scaled_operator(beam, self.dt_s)  # (once: the filter, its numerator and the prestress check)
        self._A, self._s, a_p, s_p = inplane_filter(beam, self.dt_s, self._beta, self._c, scaled)
        self._filt = factor_filter(a_p, s_p, n_comp=3)
        self._plain = None  # planar_advance prunes its unfiltered sweeps
        if self._a:  # the numerator on the in-plane rows; the full aY for filtered_energy
            idx = inplane_rows(beam)
            self._filt, self._aY = with_numerator(self._filt, scaled[0], self._s, self._a, idx)
        if check_stability:
            self._check_damped(beam)
            if beam.boundary.tension_n != 0.0:
                self._check_prestressed(beam, scaled[0])

    def _check_prestressed(self, beam: Beam, Yh: np.ndarray) -> None:
        """A pretensioned beam's geometric stiffness ``K_g`` is not filtered (it comes from
        the rest stress, ``φ(Y)σ₀ = σ₀``): the linearised step is the leapfrog of
        ``K_g + Bᵀ S A⁻¹ S B`` (docs/theory.md §15.9). ``K_g`` is indefinite (the
        tension's coupling of rotation and shear, which the material shear stiffness
        outweighs and the filter softens), so that sum can have a negative eigenvalue (a
        mode that grows) or one above ``4/Δt²``. Refused unless every ``p = λΔt²`` is
        ``≥ 0`` and Jury holds at the largest (dense)."""
        lm = linear_model(beam)
        free = lm.free_dofs
        B = strain_jacobian(beam)[:, free]
        K = lm.stiffness_matrix[np.ix_(free, free)]
        SB = self._s[:, None] * B  # (the filter's scaling S, inplane_filter's)
        phi_SB = scipy.linalg.solve(self._A, SB, assume_a="pos")  # φ(Ŷ) S B, Ŷ's numerator if floored
        if self._aY is not None:
            phi_SB = phi_SB + self._a * Yh @ phi_SB  # (Yh: scaled_operator's Ŷ)
        K_f = K - SB.T @ SB + SB.T @ phi_SB
        M = lm.mass_matrix[np.ix_(free, free)]
        lam = scipy.linalg.eigh(0.5 * (K_f + K_f.T), M, eigvals_only=True) * self.dt_s**2
        alpha, eta = beam.loss_coefficients
        worst = lam[-1] * (1.0 + 2.0 * eta / self.dt_s) + 2.0 * alpha * self.dt_s
        if not (worst < 4.0 and lam[0] >= -1e-9):
            raise ParameterError(
                "dt_s", self.dt_s, f"a step at which every damped mode of the pretensioned beam decays (λΔt² in "
                f"[{lam[0]:.3g}, {lam[-1]:.4g}], Jury {worst:.4g}: need ≥ 0 and < 4)",
            )  # fmt: skip

    @property
    def filter_beta(self) -> float | None:
        """The filter's ``β`` (None: the shipped 1/12)."""
        return self._beta

    @property
    def bandwidth(self) -> int:
        """Half-bandwidth of the factored in-plane filter matrix (its reordered unknowns)."""
        return int(self._filt[3].shape[1])

    def hidden_potential_ratio(self) -> float:
        """``V / V_Δt`` of the current strains (as
        :meth:`FilteredLieGroupScheme.hidden_potential_ratio`, for the pilot of
        docs/theory.md §15.6): the strains and their filtered stresses from the step's own
        sweep (``_planar_kernels.filtered_sweep_p``, its banded in-plane solve, in the
        step's signature: nothing compiled beyond the step; no Kelvin–Voigt rate)."""
        b = self.beam
        work = np.zeros_like(self._work)
        filtered_sweep_p(self.qp, self.rp, self.strain_prev, work, b.elements, self._Ch, self._Ce0, 0.0, self._chart, *self._filt)
        e = work[W_S : W_S + 3, : b.elements] / b.spacing_m - b.stress_free_strain[IN_PLANE, None]
        v_plain = float(np.sum(e * (b.stiffness[IN_PLANE, None] * e)))
        v_filtered = float(np.sum(e * work[W_T : W_T + 3, : b.elements]))
        return v_plain / v_filtered if v_filtered > 0.0 else 1.0


#: Each planar scheme's 3D twin: where a live event that leaves the plane moves its state.
PLANAR_TWINS = {"lgvi-planar": "lgvi", "lgvi-planar-filtered": "lgvi-filtered"}
#: The step-filtered schemes (``filter_beta``, the amplitude pilot of docs/theory.md §15.6).
FILTERED_SCHEMES = ("lgvi-filtered", "lgvi-planar-filtered")
