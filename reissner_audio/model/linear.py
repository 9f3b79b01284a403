"""The linearised model of the discrete action about the rest state (docs/theory.md §5).

The mass matrix is block diagonal, ``M = diag(h w_j 𝕁_j)`` (:meth:`Beam.node_mass_matrices`;
diagonal but for the two ends' rotation–translation coupling); the stiffness ``K`` is the Jacobian of the
*same* discrete elastic forces the Lie-group integrator uses (kernel
``element_forces``), so the modes here are the modes of the discrete model and the
nonlinear scheme must reproduce them at small amplitude. Unknowns are the
right-trivialised perturbations ``H_j → H_j τ(δ_j)``, six per node (angular first);
clamped nodes lose all six, pinned nodes their three linear ones.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property, lru_cache

import numpy as np
import scipy.linalg

from .beam import Beam, rest_configuration
from .lie import cay_s, qmul_s, qrot_s
from ._discrete import CLAMPED, PINNED, element_forces


def _perturbed(q0, r0, node, x):
    """Copy of the rest state with node ``node`` moved to ``H τ(x)``."""
    q, r = q0.copy(), r0.copy()
    t = cay_s(*x)
    q[node] = qmul_s(*q0[node], *t[:4])
    r[node] = r0[node] + np.array(qrot_s(*q0[node], *t[4:]))
    return q, r


@dataclass(frozen=True)
class LinearModel:
    """Mass, stiffness and modes of the discrete beam linearised about rest.

    Parameters
    ----------
    beam : Beam

    Examples
    --------
    >>> from reissner_audio.model.beam import Beam, Section, Material
    >>> lm = LinearModel(Beam(0.5, Section.circle(0.005), Material.steel(), elements=16))
    >>> f = lm.frequencies_hz  # ascending, rigid-body modes first (≈ 0 Hz)
    """

    beam: Beam

    @cached_property
    def free_dofs(self) -> np.ndarray:
        """Indices (into the 6(N+1) unknowns) that are not held by a boundary."""
        n = self.beam.nodes
        keep = np.ones(6 * n, dtype=bool)
        for node, code in ((0, self.beam.boundary.codes[0]), (n - 1, self.beam.boundary.codes[1])):
            if code == CLAMPED:
                keep[6 * node : 6 * node + 6] = False
            elif code == PINNED:
                keep[6 * node + 3 : 6 * node + 6] = False
        return np.flatnonzero(keep)

    @cached_property
    def mass_matrix(self) -> np.ndarray:
        """M over all 6(N+1) unknowns (kg·m², kg·m, kg), block diagonal."""
        return scipy.linalg.block_diag(*self.beam.node_mass_matrices())

    @cached_property
    def mass_diagonal(self) -> np.ndarray:
        """Diagonal of M over all 6(N+1) unknowns: ``h w_j`` × :attr:`Beam.node_inertia`."""
        return np.diagonal(self.mass_matrix).copy()

    @cached_property
    def stiffness_matrix(self) -> np.ndarray:
        """Symmetric K over all 6(N+1) unknowns (N/m, N·m/rad ...).

        Built column by column as ``−∂F/∂δ`` of the discrete forces ``F_j = h w_j rhs_j``
        by central differences with one Richardson step (error O(δ⁴), about 1e-10
        relative); the forces are local, so this costs O(N²) kernel calls on O(N) data.
        """
        b = self.beam
        q0, r0 = rest_configuration(b)
        n = b.nodes
        h = b.spacing_m
        hw = h * b.node_weights
        inv_hw = 1.0 / hw
        C, eps0 = b.stiffness, b.stress_free_strain
        out = np.empty((n, 6))
        K = np.zeros((6 * n, 6 * n))
        scale = np.array([1.0, 1.0, 1.0, h, h, h])  # angular (rad) and linear (m) steps

        def forces(node, x):
            q, r = _perturbed(q0, r0, node, x)
            element_forces(q, r, h, inv_hw, C, eps0, b.strain_map_code, out)
            return (out * hw[:, None]).ravel()

        for node in range(n):
            lo, hi = max(node - 1, 0), min(node + 1, n - 1)  # forces reach the neighbours only
            rows = slice(6 * lo, 6 * hi + 6)
            for k in range(6):
                d = np.zeros(6)
                d[k] = 1e-4 * scale[k]
                c1 = (forces(node, d) - forces(node, -d)) / (2 * d[k])
                c2 = (forces(node, d / 2) - forces(node, -d / 2)) / d[k]
                K[rows, 6 * node + k] = -((4 * c2 - c1) / 3)[rows]
        return 0.5 * (K + K.T)

    @cached_property
    def _eig(self) -> tuple[np.ndarray, np.ndarray]:
        dofs = self.free_dofs
        lam, V = generalized_modes(self.stiffness_matrix[np.ix_(dofs, dofs)], self.mass_matrix[np.ix_(dofs, dofs)])
        modes = np.zeros((6 * self.beam.nodes, len(dofs)))
        modes[dofs] = V  # mass-normalised: φᵀ M φ = I
        return np.sqrt(lam), modes

    @property
    def angular_frequencies(self) -> np.ndarray:
        """ω of every mode of the discrete model (rad/s), ascending."""
        return self._eig[0]

    @property
    def frequencies_hz(self) -> np.ndarray:
        """Mode frequencies (Hz), ascending; rigid-body modes are ≈ 0."""
        return self._eig[0] / (2 * math.pi)

    @property
    def mode_shapes(self) -> np.ndarray:
        """Mass-normalised mode shapes, ``(6(N+1), n_modes)``; held unknowns are 0."""
        return self._eig[1]

    @property
    def omega_max(self) -> float:
        """Largest angular frequency of the discrete model (rad/s): the explicit scheme
        is stable for ``ω_max Δt < 2`` (docs/theory.md §3)."""
        return float(self._eig[0][-1])

    def stable_step_s(self, margin: float = 1.6) -> float:
        """Largest step with ``ω_max Δt ≤ margin`` (s); ``margin < 2``."""
        return margin / self.omega_max

    def explicit_stability_limit_s(self, omega: float | None = None) -> float:
        """Largest stable step (s) of an explicit (leapfrog-type) scheme on this model
        with its losses (docs/theory.md §3 "Stability").

        Mode ω with explicit damping ``c = α + η ω²`` steps as
        ``z² + (ω²Δt² + cΔt − 2) z + (1 − cΔt) = 0``; both roots stay in the unit disc
        iff ``ω²Δt² + 2cΔt < 4`` (Jury), i.e. ``Δt < (√(c² + 4ω²) − c)/ω²`` at the
        highest ω (``omega``, default ``ω_max``). Without losses: ``2/ω``.
        """
        w = self.omega_max if omega is None else float(omega)
        alpha, eta = self.beam.loss_coefficients
        c = alpha + eta * w * w
        # = (√(c² + 4ω²) − c)/ω², without its cancellation when ω ≪ c (a huge, floppy beam)
        return float(4.0 / (math.sqrt(c * c + 4 * w * w) + c))

    def family_indices(self, family: str, tol: float = 0.5) -> np.ndarray:
        """Indices of the elastic modes dominated by one motion family, ascending.

        ``family`` is one of ``"torsion"``, ``"bend2"`` (rotation about e2, i.e.
        displacement along e3), ``"bend3"``, ``"axial"``; a mode belongs to the family
        whose share of its kinetic energy exceeds ``tol``. Only meaningful for a
        straight beam (material axes aligned with the spatial axes).
        """
        groups = {"torsion": [0], "bend2": [1, 5], "bend3": [2, 4], "axial": [3]}
        if family not in groups:
            raise ValueError(f"family must be one of {sorted(groups)}")
        w, V = self._eig
        m = V * (self.mass_matrix @ V)  # kinetic-energy density of each unknown
        share = m.reshape(self.beam.nodes, 6, -1).sum(axis=0)[groups[family]].sum(axis=0) / m.sum(axis=0)
        return np.flatnonzero((share > tol) & (w > 1e-6 * max(w[-1], 1.0)))

    def modes_of(self, family: str, tol: float = 0.5) -> np.ndarray:
        """Frequencies (Hz) of the modes of :meth:`family_indices`."""
        return self._eig[0][self.family_indices(family, tol)] / (2 * math.pi)


def generalized_modes(K: np.ndarray, M: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``K φ = λ M φ`` for symmetric K and the (block-)diagonal M: λ ascending (the
    rigid-body round-off, below 1e-13 λ_max, set to 0) and M-normalised φ."""
    lam, V = scipy.linalg.eigh(K, M)
    lam[lam < 1e-13 * lam.max()] = 0.0  # rigid-body modes: ~1e-16 λ_max from round-off
    return lam, V


@lru_cache(maxsize=32)
def linear_model(beam: Beam) -> LinearModel:
    """The (cached) :class:`LinearModel` of a beam."""
    return LinearModel(beam)
