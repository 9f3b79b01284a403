"""The linearised model of the discrete action about the rest state (docs/theory.md §5).

The mass matrix is block diagonal, ``M = diag(h w_j 𝕁_j)`` (:meth:`Beam.node_mass_matrices`;
diagonal but for the two ends' rotation–translation coupling); the stiffness ``K`` is the Jacobian of the
*same* discrete elastic forces the Lie-group integrator uses (kernel
``_discrete.element_forces``, evaluated by its NumPy twin ``_rows.element_forces``), so the modes here are the modes of the discrete model and the
nonlinear scheme must reproduce them at small amplitude. Unknowns are the
right-trivialised perturbations ``H_j → H_j τ(δ_j)``, six per node (angular first);
clamped nodes lose all six, pinned nodes their three linear ones.

Both matrices are banded (a node's forces reach its neighbours only) and are kept
sparse, so that the cost grows like N, not N² or N³:

- :attr:`LinearModel.omega_max` (the explicit step limit) beyond the dense limit is
  *certified*: bisection on σ with the banded Cholesky factorisation of ``σ M − K`` as
  the test (it exists iff no eigenvalue lies above σ), so it is never below the true
  ``ω_max`` and exceeds it by at most 1e-11 (relative, on ω²);
- :meth:`LinearModel.modes` gives the modes below a frequency (sparse shift-invert
  Lanczos, ``scipy.sparse.linalg.eigsh``), all that a band-limited caller needs;
- the full dense decomposition (:attr:`~LinearModel.frequencies_hz`,
  :attr:`~LinearModel.mode_shapes`) is kept for meshes up to
  :data:`DENSE_MAX_ELEMENTS` elements, and :meth:`~LinearModel.modes` slices it there.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, replace
from functools import cached_property, lru_cache

import numpy as np

from .._lazy import lazy_scipy
from .._blas import single_threaded_blas
from .._memo import memoised
from ..errors import ParameterError
from .beam import MAX_ELEMENTS, Beam, rest_configuration
from ._discrete import CLAMPED, EXP, PINNED, compute_strains
from ._rows import T, element_forces, element_strains

scipy = lazy_scipy("scipy.linalg", "scipy.sparse")  # imported at its first use (reissner_audio/_lazy.py)

#: Largest mesh (elements) with the full dense eigen-decomposition (6(N+1) unknowns).
DENSE_MAX_ELEMENTS = 256
#: Most modes the sparse solver computes below a frequency (:meth:`LinearModel.modes`).
MAX_SPARSE_MODES = 512


def model_settings() -> tuple:
    """The module's limits and the functions it computes a model's modes with, read now
    (a memoised result that depends on them keys on them, ``_memo``: a test that
    replaces one computes afresh)."""
    funcs = (element_forces, generalized_modes, rest_configuration)
    return DENSE_MAX_ELEMENTS, MAX_SPARSE_MODES, tuple(f"{f.__module__}.{f.__qualname__}" for f in funcs)


def _block_diagonal(blocks: np.ndarray) -> np.ndarray:
    """The dense block-diagonal matrix of ``blocks`` ``[n, b, b]`` (``scipy.linalg.block_diag``'s
    entries, without importing SciPy: a warm render needs none, reissner_audio/_lazy.py)."""
    n, b = blocks.shape[0], blocks.shape[1]
    out = np.zeros((n * b, n * b), dtype=blocks.dtype)
    for i in range(n):
        out[i * b : (i + 1) * b, i * b : (i + 1) * b] = blocks[i]
    return out


def _banded_upper(A: scipy.sparse.spmatrix) -> np.ndarray:
    """Upper band storage ``ab[u + i − j, j] = A[i, j]`` of a symmetric sparse matrix."""
    C = scipy.sparse.triu(A).tocoo()
    u = int((C.col - C.row).max(initial=0))
    ab = np.zeros((u + 1, A.shape[0]))
    ab[u + C.row - C.col, C.col] = C.data
    return ab


def _positive_definite(ab: np.ndarray) -> bool:
    try:
        scipy.linalg.cholesky_banded(ab, lower=False, check_finite=False)
    except np.linalg.LinAlgError:
        return False
    return True


def _banded_inverse(A: scipy.sparse.spmatrix):
    """``x ↦ A⁻¹ x`` for a sparse banded symmetric A: banded Cholesky if A is positive
    definite, else sparse LU."""
    import scipy.sparse.linalg

    ab = _banded_upper(A)
    try:
        c = scipy.linalg.cholesky_banded(ab, lower=False, check_finite=False)
        solve = lambda x: scipy.linalg.cho_solve_banded((c, False), x, check_finite=False)  # noqa: E731
    except np.linalg.LinAlgError:
        solve = scipy.sparse.linalg.splu(A.tocsc()).solve
    return scipy.sparse.linalg.LinearOperator(A.shape, matvec=solve, dtype=float)


def _count_below(K: scipy.sparse.spmatrix, M: scipy.sparse.spmatrix, lam: float) -> int:
    """How many eigenvalues of ``K φ = λ M φ`` lie below ``lam``: the negative pivots of
    the LDLᵀ factorisation of ``K − lam M`` (Sylvester's law of inertia; Gaussian
    elimination in the natural order, without pivoting, keeps the band)."""
    import scipy.sparse.linalg

    lu = scipy.sparse.linalg.splu((K - lam * M).tocsc(), permc_spec="NATURAL", diag_pivot_thresh=0.0,
                                  options={"SymmetricMode": True})  # fmt: skip
    return int(np.count_nonzero(lu.U.diagonal() < 0))


def certified_lambda_max(K: scipy.sparse.spmatrix, M: scipy.sparse.spmatrix, rel: float = 1e-11) -> float:
    """An upper bound of the largest ``λ`` of ``K φ = λ M φ`` (K symmetric, M positive
    definite, both sparse and banded), at most ``rel`` (relative) above it.

    Bisection on σ with the banded Cholesky factorisation of ``σ M − K`` as the test:
    it exists iff ``σ M − K`` is positive definite, i.e. every eigenvalue is below σ
    (Sylvester). It starts from a lower bound, the largest Rayleigh quotient of a unit
    vector ``K_ii / M_ii``, and the Gershgorin-type upper bound
    ``max_i Σ_j |K_ij| / min_i (M_ii − Σ_{j≠i} |M_ij|)`` (scaled by ``diag(M)^{-½}``,
    so that the test is scale free), and returns the upper end: never below λ_max.
    O(N) work per step, ~40 steps.
    """
    d = scipy.sparse.diags(1.0 / np.sqrt(M.diagonal()))
    Ks, Ms = (d @ K @ d).tocsr(), (d @ M @ d).tocsr()
    n = Ks.shape[0]
    lo = float(Ks.diagonal().max())  # Rayleigh quotient of e_i (Ms_ii = 1)
    m_low = float((2.0 - abs(Ms).sum(axis=1)).min())  # 1 − Σ_{j≠i} |Ms_ij|
    ab_K, ab_M = _banded_upper(Ks), _banded_upper(Ms)
    u = max(ab_K.shape[0], ab_M.shape[0])
    ab_K = np.vstack([np.zeros((u - ab_K.shape[0], n)), ab_K])
    ab_M = np.vstack([np.zeros((u - ab_M.shape[0], n)), ab_M])
    hi = float(abs(Ks).sum(axis=1).max()) / m_low if m_low > 0 else 2.0 * lo
    with single_threaded_blas():
        while not _positive_definite(hi * ab_M - ab_K):  # (only without the Gershgorin bound)
            lo, hi = hi, 2.0 * hi
        while lo > 0.0 and hi > lo * (1.0 + rel):
            mid = math.sqrt(lo * hi)
            if _positive_definite(mid * ab_M - ab_K):
                hi = mid
            else:
                lo = mid
    return hi


def strain_jacobian(beam: Beam) -> np.ndarray:
    """``B = ∂(hε)/∂δ`` at rest, ``(6N, 6(N+1))``: element ``k`` reads ``−D(hε_k)`` of node
    ``k`` and ``D(−hε_k)`` of node ``k+1`` (the transposes of the operators that turn its
    stress into node forces, ``_discrete.element_stress``), so ``Bᵀσ`` is the kernel's
    force exactly."""
    q, r = rest_configuration(beam)
    x = np.zeros((beam.elements, 6))
    if beam.strain_map_code == EXP:  # (the NumPy twin's atan2 may differ from libm's by an ulp)
        compute_strains(q, r, beam.strain_map_code, x)
    else:  # the kernel's strains bit for bit, without its compilation (model/_rows.py)
        x[:] = element_strains(q, r, beam.strain_map_code)
    # D(±x_k)ᵀ e_i of every element k and unit wrench e_i at once: the NumPy twins of the
    # lie helpers (branch-free: the kernels' IEEE operations, bit for bit; docs/performance.md §7)
    pair = T.dexpinvT_pair_s if beam.strain_map_code == EXP else T.dcayinvT_pair_s
    eye = np.eye(6)
    args = np.broadcast_arrays(*x.T[:, :, None], *eye.T[:, None, :])  # 12 arrays (N, 6): x_k, e_i
    f, g = (np.stack([np.broadcast_to(c, (beam.elements, 6)) for c in h]) for h in pair(*(a.copy() for a in args)))
    B = np.zeros((6 * beam.elements, 6 * beam.nodes))
    for k in range(beam.elements):  # element k's rows: −D(hε_k) of node k, D(−hε_k) of node k + 1
        B[6 * k : 6 * k + 6, 6 * k : 6 * k + 6] = -f[:, k, :].T
        B[6 * k : 6 * k + 6, 6 * k + 6 : 6 * k + 12] = g[:, k, :].T
    return B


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
    >>> w, shapes = lm.modes(2 * 3.141592653589793 * 5000.0)  # only those below 5 kHz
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

    @property
    def dense(self) -> bool:
        """Whether the full dense decomposition is available (N ≤ :data:`DENSE_MAX_ELEMENTS`)."""
        return self.beam.elements <= DENSE_MAX_ELEMENTS

    def _require_dense(self, what: str) -> None:
        if not self.dense:
            raise ParameterError(
                "beam.elements", self.beam.elements,
                f"at most {DENSE_MAX_ELEMENTS} for {what} (all 6(N+1) modes, dense); use "
                "LinearModel.modes(omega_max_rad_s) for the modes below a frequency",
            )  # fmt: skip

    @cached_property
    def mass_sparse(self) -> scipy.sparse.csr_matrix:
        """M over all 6(N+1) unknowns (kg·m², kg·m, kg), block diagonal, sparse."""
        n = self.beam.nodes
        blocks = self.beam.node_mass_matrices()
        return scipy.sparse.bsr_matrix((blocks, np.arange(n), np.arange(n + 1)), shape=(6 * n, 6 * n)).tocsr()

    @cached_property
    def mass_matrix(self) -> np.ndarray:
        """M over all 6(N+1) unknowns (kg·m², kg·m, kg), block diagonal (dense; up to
        :data:`DENSE_MAX_ELEMENTS` elements)."""
        self._require_dense("the dense mass matrix")
        return _block_diagonal(self.beam.node_mass_matrices())

    @cached_property
    def strain_mass_gram(self) -> np.ndarray:
        """``B M⁻¹ Bᵀ`` over the free dofs, ``(6N, 6N)`` (:func:`strain_jacobian`'s ``B``;
        read-only): the stiffness filter's operator before the step scales it
        (``schemes.filtered.scaled_operator``, docs/theory.md §15)."""
        free = self.free_dofs
        B = strain_jacobian(self.beam)[:, free]
        W = B @ np.linalg.solve(_block_diagonal(self.beam.node_mass_matrices())[np.ix_(free, free)], B.T)
        W.flags.writeable = False
        return W

    @cached_property
    def mass_diagonal(self) -> np.ndarray:
        """Diagonal of M over all 6(N+1) unknowns: ``h w_j`` × :attr:`Beam.node_inertia`."""
        return self.mass_sparse.diagonal().copy()

    @cached_property
    def stiffness_sparse(self) -> scipy.sparse.csr_matrix:
        """Symmetric K over all 6(N+1) unknowns (N/m, N·m/rad ...), sparse (banded):
        ``(K̃ + K̃ᵀ)/2`` of the finite-difference Jacobian K̃ (:meth:`_jacobian`)."""
        K = self._jacobian
        return (0.5 * (K + K.T)).tocsr()

    @cached_property
    def _jacobian(self) -> scipy.sparse.csr_matrix:
        """``−∂F/∂δ`` over all 6(N+1) unknowns, sparse (not yet symmetrised).

        Built column by column as ``−∂F/∂δ`` of the discrete forces ``F_j = h w_j rhs_j``
        by central differences with one Richardson step (error O(δ⁴), about 1e-10
        relative). A node's forces depend on it and its two neighbours only (two on each side
        with the ``"mean4"`` curvature coupling), so every third (fifth) node is
        perturbed at once (their rows do not overlap): 72 (120) force evaluations in
        all, O(N) work, each column the same floating-point numbers as when its node is
        perturbed alone. The 24 evaluations of a colour are one NumPy evaluation (a
        leading axis; elementwise, so each is what it would be alone).
        """
        b = self.beam
        q0, r0 = rest_configuration(b)
        n = b.nodes
        h = b.spacing_m
        hw = h * b.node_weights
        inv_hw = 1.0 / hw
        C, eps0 = b.stiffness, b.stress_free_strain
        scale = np.array([1.0, 1.0, 1.0, h, h, h])  # angular (rad) and linear (m) steps

        def forces(nodes, x):  # x (m, 6): m perturbations of the nodes, their forces (m, N+1, 6)
            q, r = np.repeat(q0[None], len(x), axis=0), np.repeat(r0[None], len(x), axis=0)
            t = [c[:, None] for c in T.cay_s(*x.T)]  # (interpreted: the same operations, no compiled code)
            q[:, nodes] = np.stack(T.qmul_s(*q0[nodes].T, *t[:4]), axis=-1)
            r[:, nodes] = r0[nodes] + np.stack(T.qrot_s(*q0[nodes].T, *t[4:]), axis=-1)
            return element_forces(q, r, h, inv_hw, C, eps0, b.strain_map_code) * hw[:, None]

        reach = 2 if b.strain_map in ("mean4", "mean6") else 1  # nodes a node's forces reach, each side
        rows, cols, vals = [], [], []
        for color in range(2 * reach + 1):
            nodes = np.arange(color, n, 2 * reach + 1)
            steps = np.diag(1e-4 * scale)
            f = forces(nodes, np.concatenate([(d, -d, d / 2, -d / 2) for d in steps]))
            for k in range(6):
                dk = steps[k, k]
                c1 = (f[4 * k] - f[4 * k + 1]) / (2 * dk)
                c2 = (f[4 * k + 2] - f[4 * k + 3]) / dk
                col = -((4 * c2 - c1) / 3)
                for shift in range(-reach, reach + 1):  # the rows the perturbed nodes reach
                    at = nodes + shift
                    ok = (at >= 0) & (at < n)
                    rr = (6 * at[ok])[:, None] + np.arange(6)[None, :]
                    rows.append(rr.ravel())
                    cols.append(np.repeat(6 * nodes[ok] + k, 6))
                    vals.append(col[at[ok]].ravel())
        K = scipy.sparse.csr_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
                                    shape=(6 * n, 6 * n))  # fmt: skip
        return K

    @cached_property
    def material_stiffness_sparse(self) -> scipy.sparse.csr_matrix:
        """K less the pretension's geometric stiffness: that of the same beam without
        tension (the same rest shape, ``rest_configuration``; ``σ = C(ε − ε0)`` with no rest
        stress), the stiffness ``C`` acts through. Kelvin–Voigt damping ``η C ε̇``
        (docs/theory.md §7) damps a mode through it alone: the held tension is not damped."""
        b = self.beam
        if b.boundary.tension_n == 0.0:
            return self.stiffness_sparse
        # (its own model, not linear_model's: the twin would take a slot of that 32-model cache)
        return LinearModel(replace(b, boundary=replace(b.boundary, tension_n=0.0))).stiffness_sparse

    def decay_rates(self, omega: np.ndarray, shapes: np.ndarray, extra_drag_per_s: float = 0.0) -> np.ndarray:
        """Amplitude decay rate (1/s) of each mode at small amplitude, ``(α + α_x)/2 + (η/2) s ω²``
        with ``s = φᵀ K_mat φ / φᵀ K φ`` the share of its stiffness that Kelvin–Voigt damping
        acts on (:attr:`material_stiffness_sparse`; docs/theory.md §7.2): 1 without
        pretension (then ``α/2 + ηω²/2`` exactly, as always), about ``EI k²/(T + EI k²)``
        for a string's transverse mode of wavenumber ``k``. ``omega`` (rad/s): the ω the
        rate scales with (a step-filtered scheme's ω̃); ``shapes (6(N+1), modes)``:
        mass-normalised; ``extra_drag_per_s``: a further drag ``α_x`` (a damper)."""
        alpha, eta = self.beam.loss_coefficients
        a, w = alpha + float(extra_drag_per_s), np.asarray(omega, float)
        if self.beam.boundary.tension_n == 0.0 or eta == 0.0:
            return 0.5 * a + 0.5 * eta * w * w
        V = np.asarray(shapes, float)
        k_all = np.einsum("ik,ik->k", V, self.stiffness_sparse @ V)
        k_mat = np.einsum("ik,ik->k", V, self.material_stiffness_sparse @ V)
        share = np.where(k_all > 0.0, k_mat / np.where(k_all > 0.0, k_all, 1.0), 1.0)  # (rigid modes: ω = 0)
        return 0.5 * a + 0.5 * eta * share * w * w

    @cached_property
    def stiffness_matrix(self) -> np.ndarray:
        """K of :attr:`stiffness_sparse` as a dense array (up to :data:`DENSE_MAX_ELEMENTS` elements)."""
        self._require_dense("the dense stiffness matrix")
        J = self._jacobian.tocoo()
        K = np.zeros(J.shape)
        K[J.row, J.col] = J.data  # assigned, not added: −0.0 kept, as LAPACK's sign choices see it
        return 0.5 * (K + K.T)

    def _dofs(self, components) -> np.ndarray:
        dofs = self.free_dofs
        return dofs if components is None else dofs[np.isin(dofs % 6, components)]

    def _restricted(self, components):
        dofs = self._dofs(components)
        K = self.stiffness_sparse[dofs][:, dofs]
        M = self.mass_sparse[dofs][:, dofs]
        return dofs, K, M

    # ------------------------------------------------------------------ modes
    def _cached(self, key, compute):
        """Per-model memo (the dataclass is frozen; ``cached_property`` uses ``__dict__`` too)."""
        memo = self.__dict__.setdefault("_memo", {})
        if key not in memo:
            memo[key] = compute()
        return memo[key]

    def _dense_modes(self, components) -> tuple[np.ndarray, np.ndarray]:
        return self._cached(("dense", components), lambda: self._dense_modes_stored(components))

    def _dense_modes_stored(self, components) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`_dense_modes_now`, through the on-disk memo (``_memo``): ω on the first
        row of one array, the shapes below it."""
        packed = _packed_dense_modes(self, components)
        omega, modes = packed[0].copy(), packed[1:]
        omega.setflags(write=False)
        modes.setflags(write=False)
        return omega, modes

    def _dense_modes_now(self, components) -> tuple[np.ndarray, np.ndarray]:
        self._require_dense("every mode")
        dofs = self._dofs(components)
        with single_threaded_blas():
            lam, V = generalized_modes(self.stiffness_matrix[np.ix_(dofs, dofs)], self.mass_matrix[np.ix_(dofs, dofs)])
        modes = np.zeros((6 * self.beam.nodes, len(dofs)))
        modes[dofs] = V  # mass-normalised: φᵀ M φ = I
        omega = np.sqrt(lam)
        omega.setflags(write=False)
        modes.setflags(write=False)
        return omega, modes

    def _sparse_modes(self, lam_limit: float, components) -> tuple[np.ndarray, np.ndarray]:
        return self._cached(("sparse", lam_limit, components), lambda: self._sparse_modes_now(lam_limit, components))

    def _sparse_modes_now(self, lam_limit: float, components) -> tuple[np.ndarray, np.ndarray]:
        """The modes with ``λ = ω² ≤ lam_limit``: their number by Sylvester's law of
        inertia (:func:`_count_below`), then shift-invert Lanczos (``eigsh``) about
        ``σ = −lam_limit/100`` (every wanted mode is among the largest of
        ``(K − σM)⁻¹M``), its solves by the banded Cholesky factor of ``K − σM``."""
        import scipy.sparse.linalg

        dofs, K, M = self._restricted(components)
        n = len(dofs)
        lam_top = self.omega_max_of(components) ** 2
        sigma = -0.01 * lam_limit
        want = _count_below(K, M, lam_limit)
        if want > MAX_SPARSE_MODES:
            raise ParameterError(
                "beam", f"{want} modes below {math.sqrt(lam_limit) / (2 * math.pi):.6g} Hz",
                f"at most {MAX_SPARSE_MODES} modes in the band (a lower band or fewer beam.elements)",
            )  # fmt: skip
        with single_threaded_blas():
            op = _banded_inverse(K - sigma * M)
            k = min(want + 4, n - 2)
            while True:
                lam, V = scipy.sparse.linalg.eigsh(K, k=k, M=M, sigma=sigma, which="LM", OPinv=op, tol=1e-13)
                order = np.argsort(lam)
                lam, V = lam[order], V[:, order]
                if lam[-1] > lam_limit or k >= n - 2:
                    break
                k = min(2 * k, n - 2)  # (the count was short: round-off at the limit)
        lam[lam < 1e-13 * lam_top] = 0.0  # rigid-body modes: round-off
        keep = lam <= lam_limit
        modes = np.zeros((6 * self.beam.nodes, int(keep.sum())))
        modes[dofs] = V[:, keep]
        omega = np.sqrt(lam[keep])
        omega.setflags(write=False)
        modes.setflags(write=False)
        return omega, modes

    def modes(self, omega_max_rad_s: float = math.inf, components=None) -> tuple[np.ndarray, np.ndarray]:
        """Angular frequencies (rad/s, ascending) and mass-normalised shapes
        ``(6(N+1), k)`` of the modes with ``ω ≤ omega_max_rad_s`` (read-only arrays).

        ``components``: restrict to those unknowns of every node (e.g. ``(2, 3, 4)``,
        the in-plane ones); default all. Up to :data:`DENSE_MAX_ELEMENTS` elements a slice
        of the full dense decomposition; beyond, the sparse shift-invert solve (at most
        :data:`MAX_SPARSE_MODES` modes, and a finite ``omega_max_rad_s``).
        """
        comps = None if components is None else tuple(int(c) for c in components)
        if not omega_max_rad_s >= 0.0:
            return np.zeros(0), np.zeros((6 * self.beam.nodes, 0))
        if self.dense:
            w, V = self._dense_modes(comps)
            m = int(np.searchsorted(w, omega_max_rad_s, side="right"))
            return (w, V) if m == len(w) else (w[:m], V[:, :m])
        if not math.isfinite(omega_max_rad_s):
            self._require_dense("every mode")
        return self._sparse_modes(float(omega_max_rad_s) ** 2, comps)

    @memoised("omega-max", key=lambda self, components=None: (
        self.beam, None if components is None else tuple(int(c) for c in components), model_settings()))
    def omega_max_of(self, components=None) -> float:
        """Largest angular frequency (rad/s) of the modes on ``components``: that of the
        dense decomposition up to :data:`DENSE_MAX_ELEMENTS` elements (bit for bit as
        before), beyond it certified (:func:`certified_lambda_max`: never below the
        true one, at most ~1e-11 above it)."""
        comps = None if components is None else tuple(int(c) for c in components)
        if self.dense:
            return float(self._dense_modes(comps)[0][-1])
        return self._cached(("omega_max", comps), lambda: math.sqrt(certified_lambda_max(*self._restricted(comps)[1:])))

    # (on disk: a held beam's preset load solves it in every process, and it is the only SciPy
    # a warm render of such a preset would call: 0.2-0.3 s of imports, docs/performance.md §7)
    @memoised("elastic-compliance", key=lambda self, load: (self.beam, np.asarray(load, float), model_settings()))
    def elastic_compliance(self, load: np.ndarray) -> float:
        """``Σ_k (φ_kᵀ f)²/ω_k²`` over the elastic modes for a load ``f`` on the 6(N+1)
        unknowns (the static work of ``f`` on the beam its supports hold).

        Sparse: ``fᵀ x`` with ``K x = f_el``, ``f_el`` the load without its rigid-body
        part (``f − MΦ₀Φ₀ᵀf``), solved with ``K + μM`` (μ a small shift) and refined
        until the shift's error is gone; ``x`` is kept M-orthogonal to the rigid modes.
        """
        import scipy.sparse.linalg

        dofs, K, M = self._restricted(None)
        top = self.omega_max
        rigid = self.modes(1e-6 * top)[1][dofs]
        f = np.asarray(load, float)[dofs]
        f = f - M @ (rigid @ (rigid.T @ f))
        w1 = self.lowest_elastic_omega()
        if not math.isfinite(w1):
            return 0.0
        mu = 1e-2 * w1 * w1
        with single_threaded_blas():
            solve = _banded_inverse(K + mu * M).matvec
            x = np.zeros_like(f)
            for _ in range(60):  # each pass removes a factor ≤ μ/(ω₁² + μ) ≈ 1/100 of the error
                dx = solve(f - K @ x)
                dx -= rigid @ (rigid.T @ (M @ dx))
                x += dx
                if np.abs(dx).max() <= 1e-15 * np.abs(x).max():
                    break
        return float(f @ x)

    def lowest_elastic_omega(self) -> float:
        """The lowest elastic angular frequency (rad/s), or nan if none."""
        limit = self.omega_max * 16e-6  # above the rigid-body threshold, 1e-6 ω_max
        while True:
            w, _ = self.modes(limit)
            el = w[w > 1e-6 * self.omega_max]
            if el.size or limit >= self.omega_max:
                return float(el[0]) if el.size else math.nan
            limit = min(16.0 * limit, self.omega_max)

    @property
    def _eig(self) -> tuple[np.ndarray, np.ndarray]:
        return self._dense_modes(None)

    @property
    def angular_frequencies(self) -> np.ndarray:
        """ω of every mode of the discrete model (rad/s), ascending (dense: up to
        :data:`DENSE_MAX_ELEMENTS` elements)."""
        return self._eig[0]

    @property
    def frequencies_hz(self) -> np.ndarray:
        """Mode frequencies (Hz), ascending; rigid-body modes are ≈ 0 (dense)."""
        return self._eig[0] / (2 * math.pi)

    @property
    def mode_shapes(self) -> np.ndarray:
        """Mass-normalised mode shapes, ``(6(N+1), n_modes)``; held unknowns are 0 (dense)."""
        return self._eig[1]

    @property
    def omega_max(self) -> float:
        """Largest angular frequency of the discrete model (rad/s) (:meth:`omega_max_of`;
        beyond the dense limit certified, never below the true one). The explicit
        scheme is stable for ``ω_max Δt < 2`` (docs/theory.md §3)."""
        return self.omega_max_of(None)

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

    def family_indices(self, family: str, tol: float = 0.5, omega_max_rad_s: float = math.inf) -> np.ndarray:
        """Indices (into :meth:`modes` below ``omega_max_rad_s``) of the elastic modes
        dominated by one motion family, ascending.

        ``family`` is one of ``"torsion"``, ``"bend2"`` (rotation about e2, i.e.
        displacement along e3), ``"bend3"``, ``"axial"``; a mode belongs to the family
        whose share of its kinetic energy exceeds ``tol``. Only meaningful for a
        straight beam (material axes aligned with the spatial axes).
        """
        groups = {"torsion": [0], "bend2": [1, 5], "bend3": [2, 4], "axial": [3]}
        if family not in groups:
            raise ValueError(f"family must be one of {sorted(groups)}")
        w, V = self.modes(omega_max_rad_s)
        m = V * (self.mass_sparse @ V)  # kinetic-energy density of each unknown
        share = m.reshape(self.beam.nodes, 6, -1).sum(axis=0)[groups[family]].sum(axis=0) / m.sum(axis=0)
        top = w[-1] if self.dense else self.omega_max
        return np.flatnonzero((share > tol) & (w > 1e-6 * max(top, 1.0)))

    def modes_of(self, family: str, tol: float = 0.5, below_hz: float = math.inf) -> np.ndarray:
        """Frequencies (Hz) of the modes of :meth:`family_indices` (below ``below_hz``)."""
        w_lim = 2 * math.pi * below_hz
        return self.modes(w_lim)[0][self.family_indices(family, tol, w_lim)] / (2 * math.pi)


def generalized_modes(K: np.ndarray, M: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``K φ = λ M φ`` for symmetric K and the (block-)diagonal M: λ ascending (the
    rigid-body round-off, below 1e-13 λ_max, set to 0) and M-normalised φ."""
    lam, V = scipy.linalg.eigh(K, M)
    lam[lam < 1e-13 * lam.max()] = 0.0  # rigid-body modes: ~1e-16 λ_max from round-off
    return lam, V


#: Largest dense decomposition stored on disk (bytes): N = 128 in 3D (4.8 MB) and below.
DENSE_MEMO_BYTES = 8 << 20


@memoised("dense-modes", key=lambda model, components: (model.beam, components, model_settings()), max_bytes=DENSE_MEMO_BYTES)
def _packed_dense_modes(model: LinearModel, components) -> np.ndarray:
    """``[ω; Φ]`` of :meth:`LinearModel._dense_modes_now` in one array (the memo keeps arrays)."""
    omega, modes = model._dense_modes_now(components)
    return np.vstack([omega[None, :], modes])


@lru_cache(maxsize=32)
def linear_model(beam: Beam) -> LinearModel:
    """The (cached) :class:`LinearModel` of a beam."""
    return LinearModel(beam)
