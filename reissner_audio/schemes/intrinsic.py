"""The intrinsic real-time scheme (docs/theory.md §6), scheme ``"intrinsic"``.

Unknowns are the Lie-algebra fields themselves: node velocities ``χ_j`` and element
strains ``ε_k``, stored as the deviation ``ẽ = ε − ε_ref`` from the rest strain, so that
the rest state is ``y = 0`` (an equilibrium also for a pretensioned string). The
semi-discrete right-hand side splits into

* a linear part ``Ã y``: constant, with the stiff axial, shear and bending waves, the
  prestress terms ``ad*_ẽ σ̄ + ad*_{ε_ref} σ̃`` of the linearisation about the rest
  state, the air drag and the Kelvin–Voigt damping (docs/theory.md §7);
* a quadratic part ``B̃(y)`` (``ad*_χ Jχ``, ``ad*_ẽ σ̃``, ``−ad_χ̄ ẽ`` and the
  nonlinear part of the Kelvin–Voigt rate),

stepped linearly implicitly with one constant banded matrix factorised in the
constructor:

    M(ΔtÃ) δ = c(ΔtÃ) Δt (Ã yⁿ + B̃(y*) + loads),   yⁿ⁺¹ = yⁿ + δ,   y* = (3yⁿ − yⁿ⁻¹)/2

(``M = I − Z/2 + Z²/12``, ``c = I`` for the (2,2) Padé map, the default;
``M = I − Z/2`` for Crank–Nicolson; ``M = I − 3Z/5 + 3Z²/20 − Z³/60``,
``c = I − Z/10 + Z²/60`` for the L-stable (2,3) Padé map), then (by default once) the
same solve with ``B̃`` at the midpoint ``yⁿ + δ/2`` of the last iterate. For the linear
part this is exactly ``yⁿ⁺¹ = R(ΔtÃ) yⁿ`` with ``R`` the rational approximant of
``exp`` (``c`` makes ``(R − I)/Z`` the matching approximant of ``φ₁``, so a force held
over the step is integrated to the same order).

Node inertia is the beam's (``Beam.node_inertia``; with ``"segment"`` lumping the end
nodes' coupled 6×6 ``𝕁`` of :meth:`Beam.node_mass_matrices` at free ends, in the
velocity rows, the gyroscopic and drag terms, the rest residual and the diagnostics;
it stays inside each node's 6×6 block, so the banded structure is unchanged).

Positions are not part of the state: the nodes that are recorded or loaded (and
node 0) carry ``H_j``, moved by their own velocity ``H_j ← H_j τ(Δt χ_j^{n+½})``.
"""
from __future__ import annotations

import numpy as np

from .._lazy import lazy_scipy
from ..model.beam import Beam, rest_configuration
from ..errors import ParameterError
from ..model.lie import coad
from ..model.loads import LoadMap
from ._intrinsic_kernels import (
    band_lu_nopivot,
    band_solve,
    intrinsic_advance,
    intrinsic_diagnostics,
    intrinsic_rhs,
    reconstruct_chain,
)
from ._load_kernels import tracked_union
from .base import Diagnostics, Scheme, register_scheme

scipy = lazy_scipy("scipy.linalg", "scipy.sparse", "scipy.sparse.csgraph")  # imported at its first use (reissner_audio/_lazy.py)

TIME_MAPS = {"cn": 0, "pade22": 1, "pade23": 2}
_CLAMPED, _PINNED = 1, 2


@register_scheme
class IntrinsicScheme(Scheme):
    """Linearly implicit scheme in the intrinsic variables ``(χ, ε)`` (docs/theory.md §6).

    No stability limit from the stiff waves: one or two steps per output sample at
    48 kHz (``auto_oversample = 2``: the robust default, see below). Pitch accuracy, not stability, sets
    the step: a partial at ``ω`` is flattened by about ``(ωΔt)²/12`` with
    Crank–Nicolson and ``(ωΔt)⁴/720`` with the (2,2) Padé map.

    Parameters
    ----------
    beam : Beam
        ``beam.strain_map`` only affects the reconstruction of the whole shape in
        :meth:`diagnostics` (the scheme itself works in the Lie algebra).
    dt_s : float
        Time step (s); any positive step is stable for the linear part.
    time_map : {"pade22", "cn", "pade23"}
        Rational approximant of ``exp(ΔtÃ)`` for the linear part. ``"pade22"``
        (default): fourth order and energy-conserving, but it maps a mode far above
        Nyquist (``ωΔt ≫ 1``) to a low numerical frequency ``≈ 12/(ωΔt²)`` (7.7 kHz
        for the Timoshenko cut-off of the 10 mm steel bar, N = 32, at 48 kHz; 3.7 kHz with
        point-lumped node inertia), where at very
        large amplitude (≈ 3 r_g, weak or no losses) the quadratic part can couple it
        resonantly to a physical mode. ``"cn"``: second order, flattens a partial by
        ``(ωΔt)²/12`` and puts such modes near Nyquist. ``"pade23"``: L-stable, the
        pitch of ``"pade22"`` in the audio band, damps such modes (|R| ≈ 3/(ωΔt) per
        step); the robust choice for strongly nonlinear lossless scenes, ~1.4× the cost.
    midpoint_iters : int
        Evaluations of the quadratic part per step after the first, which uses the
        extrapolated midpoint ``y* = (3yⁿ − yⁿ⁻¹)/2``: each repeats the solve with it
        at the midpoint ``yⁿ + δ/2`` of the last iterate. Default 1: the extrapolation
        alone (0, half the cost) is unstable without losses from about 0.5–1 r_g on (a
        pinned–pinned bar at 0.95 r_g blows up within 1.5 s), one iteration is stable.
        The quadratic part is stiff (``ad*_e σ`` carries the axial stiffness times the
        strain): where amplitude × step is large one iteration is not converged (the
        pinned strip at ω_max Δt = 16 and 0.3× its strike: 95 cents off), two are
        (1.2–3.5 cents; README "Work–precision and stability"). Scenes set it with
        ``render.scheme_options``.
        With ``"cn"`` and m → ∞ this is the implicit midpoint rule, which conserves
        the energy exactly.

    Examples
    --------
    >>> from reissner_audio.model.beam import Beam, Section, Material
    >>> s = IntrinsicScheme(Beam(0.5, Section.circle(0.005), Material.steel(), 16), 1 / 48000)
    >>> s.advance(100)
    """

    name = "intrinsic"
    nonlinear = True
    strain_maps = ("cayley", "exp")  # its strains are the state; "mean" has no closed inverse for the shape
    # two steps per output sample: at one, the (2,2) Padé map aliases the stiff modes
    # into the audio band where a very large amplitude couples them (tests/test_intrinsic.py)
    auto_oversample = 2
    scene_options = {"time_map": tuple(TIME_MAPS), "midpoint_iters": range(0, 21)}
    #: Factor without pivoting where that is verified accurate (False: always pivot).
    _try_unpivoted = True

    @classmethod
    def default_step_s(cls, beam: Beam) -> float:
        """One sample at 48 kHz (s): the scheme is stable at any step."""
        return 1.0 / 48000.0

    def __init__(self, beam: Beam, dt_s: float, time_map: str = "pade22", midpoint_iters: int = 1) -> None:
        super().__init__(beam, dt_s)
        if not isinstance(time_map, str) or time_map not in TIME_MAPS:
            raise ParameterError("time_map", time_map, f"one of {sorted(TIME_MAPS)}")
        m = midpoint_iters
        if isinstance(m, bool) or not isinstance(m, (int, np.integer)) or not 0 <= m <= 20:
            raise ParameterError("midpoint_iters", midpoint_iters, "an integer from 0 to 20")
        self.time_map = time_map
        self.midpoint_iters = int(m)
        n = beam.nodes
        self._h = beam.spacing_m
        self._iw = 1.0 / beam.node_weights
        self._hw = self._h * beam.node_weights
        self._J = beam.node_inertia
        self._end_c = beam.end_offset_m  # node 0's centre of mass at +c e1, node N's at −c e1
        self._C = beam.stiffness
        self._er = beam.reference_strain
        self._eb = self._er - beam.stress_free_strain  # rest strain e = ε_ref − ε0
        self._sb = self._C * self._eb  # rest (pre)stress σ̄
        self._drag, self._eta = beam.loss_coefficients
        self._bc = beam.boundary.codes
        self._node_J = beam.node_mass_matrices() / self._hw[:, None, None]  # 𝕁_j per length
        self._f0 = self._rest_residual()
        self._has_f0 = bool(np.any(self._f0 != 0.0))
        # state and scratch
        self.Y = np.zeros((n, 12))
        self.Yp = np.zeros((n, 12))
        self._Ys = np.zeros((n, 12))
        self._R = np.zeros((n, 12))
        self._R2 = np.zeros((n, 12))
        self.q = np.zeros((n, 4))
        self.r = np.zeros((n, 3))
        self._qd = np.zeros((n, 4))
        self._rd = np.zeros((n, 3))
        self._node_force = np.zeros((n, 6))
        self._node_loaded = np.zeros(n, dtype=np.bool_)
        self._no_q = np.zeros((n, 4))
        self._diag = np.zeros(7)
        self._track_buf, self._added = np.zeros(n, np.int64), np.zeros(n, np.int64)  # (_update_tracking's buffers)
        self._mark, self._was = np.zeros(n, np.bool_), np.zeros(n, np.bool_)
        self._track = self._track_buf[:1]  # node 0 always (anchor of diagnostics)
        tracked_union(self._track, self._track, self.ham_node, self._track, self._mark, self._was, self._track_buf,
                      self._added)  # (compiled now)  # fmt: skip
        self._factorise()
        self.reset()

    # ------------------------------------------------------------ linear algebra
    def _rest_residual(self) -> np.ndarray:
        """``f(y_rest)`` of the velocity rows (1/s · m/s ...): zero for a straight beam or
        an unstressed curved one; a curved beam under tension is not at rest."""
        n, h = self.beam.nodes, self._h
        sb, er = self._sb, self._er
        force = np.zeros((n, 6))
        q = coad(er, sb)
        for k in range(n - 1):
            force[k] += (sb / h - 0.5 * q) * self._iw[k]
            force[k + 1] += (-sb / h - 0.5 * q) * self._iw[k + 1]
        out = force / self._J  # a uniform σ̄ cancels exactly between neighbours
        for node, code in ((0, self._bc[0]), (n - 1, self._bc[1])):
            if code == _CLAMPED:
                out[node] = 0.0
            elif code == _PINNED:
                out[node, 3:] = 0.0
            elif self._end_c != 0.0:  # a free end with its centre of mass inside: 𝕁⁻¹
                out[node] = np.linalg.solve(self._node_J[node], force[node])
        return out

    def _apply(self, Y: np.ndarray, Ys: np.ndarray | None = None, dt: float = 1.0, f0: bool = False) -> np.ndarray:
        out = np.zeros_like(Y)
        nl = Ys is not None
        intrinsic_rhs(
            Y, Ys if nl else Y, out, dt, self._h, self._iw, self._J, self._end_c, self._C, self._er, self._sb,
            self._drag, self._eta, self._bc[0], self._bc[1], self._f0, f0, nl,
            self._node_force, self._node_loaded, False, self._no_q,
        )  # fmt: skip
        return out

    @property
    def free_dofs(self) -> np.ndarray:
        """Flat indices (into ``Y.ravel()``) of the unknowns not held by a boundary."""
        n = self.beam.nodes
        keep = np.ones(12 * n, dtype=bool)
        keep[12 * (n - 1) + 6 :] = False  # no element right of the last node
        for node, code in ((0, self._bc[0]), (n - 1, self._bc[1])):
            if code == _CLAMPED:
                keep[12 * node : 12 * node + 6] = False
            elif code == _PINNED:
                keep[12 * node + 3 : 12 * node + 6] = False
        return np.flatnonzero(keep)

    def linear_operator(self) -> scipy.sparse.csr_matrix:
        """``Ã`` on the free unknowns (1/s), as applied by the step kernel.

        Probed column by column from the kernel itself (Ã couples blocks at most two
        apart in the interleaved order of 6-blocks, so 5 colours × 6 components, 30
        probes, suffice)."""
        n = self.beam.nodes
        size = 12 * n
        rows, cols, vals = [], [], []
        block = np.arange(size) // 6  # interleaved blocks χ_0, e_0, χ_1, …
        for colour in range(5):
            for comp in range(6):
                Y = np.zeros(size)
                src = np.flatnonzero((block % 5 == colour) & (np.arange(size) % 6 == comp))
                Y[src] = 1.0
                out = self._apply(Y.reshape(n, 12)).ravel()
                nz = np.flatnonzero(out)
                # the source of row i is the probed column whose block is within 2
                b_src = block[src]
                k = np.searchsorted(b_src, block[nz] - 2)
                k = np.minimum(k, len(src) - 1)
                ok = np.abs(b_src[k] - block[nz]) <= 2
                assert ok.all()
                rows.append(nz)
                cols.append(src[k])
                vals.append(out[nz])
        A = scipy.sparse.csr_matrix(
            (np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))), shape=(size, size)
        )
        free = self.free_dofs
        return A[free][:, free].tocsr()

    def _factorise(self) -> None:
        """Build ``M(ΔtÃ)``, split it into its independent blocks and LU-factor each in
        the interleaved order and the energy scaling ``x̂ = √G x`` (there ``Ã`` is skew
        and ``M`` normal: condition numbers ~1e2–1e3 instead of ~1e13 in SI units).

        Each block is first factored without pivoting (U keeps the bandwidth ku, and
        the substitution has no row interchanges); the factors are kept only if the
        growth is small and a solve of random right-hand sides has a residual below
        1e-13, else the block is refactored by LAPACK ``dgbtrf`` (partial pivoting)."""
        A = self.linear_operator()
        free = self.free_dofs
        nf = len(free)
        Z = (self.dt_s * A).tocsr()
        I = scipy.sparse.identity(nf, format="csr")
        if self.time_map == "cn":
            M = I - 0.5 * Z
        elif self.time_map == "pade22":
            M = I - 0.5 * Z + (Z @ Z) / 12.0
        else:
            Z2 = Z @ Z
            M = I - 0.6 * Z + 0.15 * Z2 - (Z2 @ Z) / 60.0
        M = M.tocsr()
        M.eliminate_zeros()
        self._M = M
        sc = np.sqrt(self.energy_weights().ravel()[free])
        Ms = (scipy.sparse.diags(sc) @ M @ scipy.sparse.diags(1.0 / sc)).tocsr()
        pattern = (abs(Z) + abs(Z.T) + I).tocsr()
        n_comp, labels = scipy.sparse.csgraph.connected_components(pattern, directed=False)
        locs = [np.flatnonzero(labels == c) for c in range(n_comp)]
        blocks = [Ms[loc][:, loc].tocoo() for loc in locs]
        pivot = np.full(n_comp, not self._try_unpivoted)
        rng = np.random.default_rng(12345)
        for attempt in range(2):
            self._build_factors(blocks, pivot, [free[loc] for loc in locs], sc[np.concatenate(locs)])
            if pivot.all():
                break
            bad = []
            for c, Mc in enumerate(blocks):
                if pivot[c]:
                    continue
                s0, n_c = self._c_start[c], self._c_n[c]
                lu = self._lut[s0 : s0 + n_c]
                growth = np.abs(lu[:, : self._c_kd[c] + 1]).max() / np.abs(Mc.data).max()
                b = rng.standard_normal((2, n_c))
                x = np.zeros((2, 12 * self.beam.nodes))
                x[:, self._c_idx[s0 : s0 + n_c]] = b / self._c_sc[s0 : s0 + n_c]
                ok = bool(np.isfinite(growth) and growth < 1e4)
                for k in range(2):
                    if not ok:
                        break
                    y = self.solve(x[k])[self._c_idx[s0 : s0 + n_c]] * self._c_sc[s0 : s0 + n_c]
                    res = np.linalg.norm(Mc @ y - b[k]) / np.linalg.norm(b[k])
                    ok = bool(np.isfinite(res) and res < 1e-13)
                if not ok:
                    bad.append(c)
            if not bad:
                break
            pivot[bad] = True

    def _build_factors(self, blocks, pivot, idx, sc) -> None:
        starts, sizes, kls, kds, kes, factors = [], [], [], [], [], []
        start = 0
        for Mc, piv in zip(blocks, pivot):
            n_c = Mc.shape[0]
            d = Mc.row - Mc.col
            kl, ku = max(int(d.max()), 0), max(int(-d.min()), 0)
            if piv:
                ab = np.zeros((2 * kl + ku + 1, n_c))
                ab[kl + ku + Mc.row - Mc.col, Mc.col] = Mc.data
                lu, ipiv, info = scipy.linalg.lapack.dgbtrf(ab, kl, ku)
                if info != 0:
                    raise ParameterError("dt_s", self.dt_s, f"a step for which the {self.time_map} matrix is regular")
                kd = kl + ku
                used = np.flatnonzero((lu[:kd] != 0.0).any(axis=1))
                ke = kd - int(used.min()) if used.size else 0  # pivoting fills fewer rows
            else:
                lu = np.zeros((kl + ku + 1, n_c))
                lu[ku + Mc.row - Mc.col, Mc.col] = Mc.data
                band_lu_nopivot(lu, kl, ku)
                ipiv = np.arange(n_c)
                kd = ke = ku
            factors.append((lu, ipiv))
            starts.append(start)
            sizes.append(n_c)
            kls.append(kl)
            kds.append(kd)
            kes.append(ke)
            start += n_c
        ld = max(lu.shape[0] for lu, _ in factors)
        self._lut = np.zeros((start, ld))
        self._dinv = np.zeros(start)
        self._ipiv = np.zeros(start, np.int64)
        for (lu, ipiv), s0, kd in zip(factors, starts, kds):
            n_c = lu.shape[1]
            self._lut[s0 : s0 + n_c, : lu.shape[0]] = lu.T
            with np.errstate(divide="ignore"):
                self._dinv[s0 : s0 + n_c] = 1.0 / lu[kd]
            self._ipiv[s0 : s0 + n_c] = ipiv
        self._c_start = np.array(starts, np.int64)
        self._c_n = np.array(sizes, np.int64)
        self._c_kl = np.array(kls, np.int64)
        self._c_kd = np.array(kds, np.int64)
        self._c_ke = np.array(kes, np.int64)
        self._c_piv = np.asarray(pivot, np.int64).copy()
        self._c_idx = np.concatenate(idx).astype(np.int64)
        self._c_sc = np.asarray(sc, np.float64).copy()
        # pair blocks of one shape so that two substitutions run in lockstep
        groups, waiting = [], {}
        for c in range(len(blocks)):
            key = (sizes[c], kls[c], kds[c], bool(pivot[c]))
            if key in waiting:
                groups.append((waiting.pop(key), c))
            else:
                waiting[key] = c
        groups += [(c, -1) for c in waiting.values()]
        self._grp = np.array(groups, np.int64).reshape(-1, 2)
        self._work = np.zeros((2, max(sizes)))

    @property
    def bandwidths(self) -> list[tuple[int, int, int, bool]]:
        """``(size, kl, ku, pivoted)`` of each independent block of the factored ``M``."""
        return [
            (int(n), int(kl), int(kd - kl) if p else int(kd), bool(p))
            for n, kl, kd, p in zip(self._c_n, self._c_kl, self._c_kd, self._c_piv)
        ]

    def solve(self, x: np.ndarray) -> np.ndarray:
        """``M⁻¹ x`` with the step kernel's banded solver, for a flat ``x`` over all
        ``12(N+1)`` unknowns (held entries must be 0)."""
        x = np.array(x, dtype=np.float64).ravel()
        band_solve(x, self._grp, self._c_start, self._c_n, self._c_kl, self._c_kd, self._c_ke, self._c_piv,
                   self._c_idx, self._c_sc, self._lut, self._dinv, self._ipiv, self._work)  # fmt: skip
        return x

    def rhs(self, Y: np.ndarray) -> np.ndarray:
        """The semi-discrete right-hand side ``f(y) = Ãy + B̃(y) + f0`` (§6) at a state
        ``Y (N+1, 12)`` (χ, ẽ), without loads; held rows are zero."""
        Y = np.ascontiguousarray(Y, dtype=np.float64)
        return self._apply(Y, Y, 1.0, self._has_f0)

    def energy_weights(self) -> np.ndarray:
        """Diagonal ``G (N+1, 12)`` of the energy ``½ yᵀ G y``: ``h w_j J`` on the node
        rows (``J = Beam.node_inertia``), ``h C`` on the element rows (0 on the dummy).
        The whole ``G`` (:meth:`energy_matrix`) also has the end nodes' rotation–translation
        coupling of ``"segment"`` lumping; this diagonal scales the factored matrix."""
        n = self.beam.nodes
        G = np.zeros((n, 12))
        G[:, :6] = self._hw[:, None] * self._J[None, :]
        G[:-1, 6:] = self._h * self._C[None, :]
        return G

    def energy_matrix(self) -> scipy.sparse.csr_matrix:
        """``G`` of the energy ``½ yᵀ G y`` over all ``12(N+1)`` unknowns (flat ``Y``):
        the node blocks ``h w_j 𝕁_j`` (:meth:`Beam.node_mass_matrices`, block-diagonal in
        each node's 6 velocities), ``h C`` on the element rows. With held ends the
        held rows matter not (they are zero)."""
        n = self.beam.nodes
        blocks = []
        el = np.zeros(6)
        for j, Mj in enumerate(self.beam.node_mass_matrices()):
            blocks.append(Mj)
            blocks.append(np.diag(self._h * self._C if j < n - 1 else el))
        return scipy.sparse.block_diag(blocks, format="csr")

    # ----------------------------------------------------------------- lifecycle
    def reset(self) -> None:
        self.Y[:] = 0.0
        self.Yp[:] = 0.0
        q, r = rest_configuration(self.beam)
        self.q[:] = q
        self.r[:] = r
        self._node_force[:] = 0.0
        self.ham_state[:] = 0.0
        self.step_count = 0
        self._failed = None

    def set_velocity(self, body_velocity: np.ndarray) -> None:
        v = self._body_velocity(body_velocity)
        self.Y[:, :6] = v
        for node, code in ((0, self._bc[0]), (-1, self._bc[1])):
            if code == _CLAMPED:
                self.Y[node, :6] = 0.0
            elif code == _PINNED:
                self.Y[node, 3:6] = 0.0
        self.Yp[:] = self.Y  # restart the extrapolation

    def set_strains(self, strain: np.ndarray) -> None:
        """Set the element strains ``ε (N, 6)`` (1/m, 1) and restart the extrapolation;
        the tracked configurations follow by integration from node 0."""
        e = np.asarray(strain, dtype=np.float64)
        if e.shape != (self.beam.elements, 6):
            raise ParameterError("strain", e.shape, f"an array of shape {(self.beam.elements, 6)}")
        self.Y[:-1, 6:] = e - self._er
        self.Yp[:] = self.Y
        self._reconstruct()
        self.q[self._track] = self._qd[self._track]
        self.r[self._track] = self._rd[self._track]

    def _update_tracking(self) -> None:
        """Track node 0, the recorded nodes and the loaded ones; a node newly tracked
        starts from the configuration integrated along the beam from node 0."""
        n, n_added = tracked_union(self.record_nodes, self.loads.node, self.ham_node, self._track, self._mark, self._was,
                                   self._track_buf, self._added)  # (into buffers: set inside process(), a queued strike)  # fmt: skip
        if n_added:
            self._reconstruct()
            for j in self._added[:n_added]:
                self.q[j] = self._qd[j]
                self.r[j] = self._rd[j]
        self._track = self._track_buf[:n]
        self._node_loaded[:] = False
        self._node_force[:] = 0.0

    def set_recording(self, nodes) -> None:
        super().set_recording(nodes)
        self._update_tracking()

    def set_loads(self, loads: LoadMap) -> None:
        super().set_loads(loads)
        self._update_tracking()

    def _hammers_changed(self) -> None:
        self._update_tracking()

    @property
    def tracked_nodes(self) -> np.ndarray:
        """Nodes whose configuration ``H_j`` is integrated in time."""
        return self._track.copy()

    # ------------------------------------------------------------------ stepping
    def _advance(self, n_steps, signals, rec_out):
        return intrinsic_advance(
            self.Y, self.Yp, self._Ys, self._R, self._R.reshape(-1), self._R2, self._R2.reshape(-1),
            self.q, self.r, self._track,
            n_steps, self.dt_s, self._h, self._iw, self._J, self._end_c, self._C, self._er, self._sb,
            self._drag, self._eta, self._bc[0], self._bc[1], self._f0, self._has_f0,
            TIME_MAPS[self.time_map], self.midpoint_iters,
            self._grp, self._c_start, self._c_n, self._c_kl, self._c_kd, self._c_ke, self._c_piv, self._c_idx,
            self._c_sc, self._lut, self._dinv,
            self._ipiv,
            self._work, self._node_force, self._node_loaded,
            self.loads.node, self.loads.vec, self.loads.chan, signals,
            self.step_count, self.ham_node, self.ham_w, self.ham_dir, self.ham_par, self.ham_state,
            self.record_nodes, rec_out,
        )  # fmt: skip

    # --------------------------------------------------------------- diagnostics
    def _reconstruct(self) -> None:
        """Every node's configuration into ``_qd, _rd``: node 0's tracked ``H_0`` and
        ``H_{j+1} = H_j τ(h ε_j)`` (or exp, after ``beam.strain_map``)."""
        reconstruct_chain(
            self.Y, self._er, self._h, self.beam.strain_map_code, self.q[0], self.r[0], self._qd, self._rd
        )

    def configuration(self) -> tuple[np.ndarray, np.ndarray]:
        """Quaternions ``(N+1, 4)`` and positions ``(N+1, 3)`` of the whole beam,
        integrated along it from node 0 (copies)."""
        self._reconstruct()
        return self._qd.copy(), self._rd.copy()

    def diagnostics(self) -> Diagnostics:
        """Energy ``Σ h w ½χᵀ𝕁χ + Σ h ½ eᵀCe`` (``e = ε − ε0``, so a string's prestress
        energy is included; 𝕁 the node inertia, :meth:`energy_matrix`), and the spatial
        momentum ``Σ h w Ad*_{H_j⁻¹} 𝕁 χ_j`` with
        every ``H_j`` integrated along the beam from node 0 (:meth:`configuration`)."""
        self._reconstruct()
        intrinsic_diagnostics(
            self.Y, self._qd, self._rd, self._hw, self._h, self._J, self._end_c, self._C, self._eb, self._diag
        )
        return Diagnostics(float(self._diag[0]), self._diag[1:4].copy(), self._diag[4:7].copy())

    def get_state(self) -> dict[str, np.ndarray]:
        return {
            "Y": self.Y.copy(), "Yp": self.Yp.copy(), "q": self.q.copy(), "r": self.r.copy(),
            "step_count": np.array(self.step_count),
        }  # fmt: skip

    def _set_state_arrays(self, state):
        for key in ("Y", "Yp", "q", "r"):
            getattr(self, key)[:] = state[key]
        self._node_force[:] = 0.0


def numerical_phase(z, time_map: str = "pade22") -> np.ndarray:
    """Phase per step (rad, in (−π, π]) of an undamped mode with ``ωΔt = z`` under a
    time map: ``arg R(iz)`` with ``R`` the map's rational approximant of ``exp``
    (CN: ``2 atan(z/2)``; (2,2) Padé: ``2 atan2(z/2, 1 − z²/12)``, which wraps for
    ``z > √12`` and tends to ``−12/z``)."""
    z = np.asarray(z, dtype=float)
    if time_map == "cn":
        R = (1 + 0.5j * z) / (1 - 0.5j * z)
    elif time_map == "pade22":
        R = (1 + 0.5j * z - z * z / 12) / (1 - 0.5j * z - z * z / 12)
    elif time_map == "pade23":
        R = (1 + 0.4j * z - z * z / 20) / (1 - 0.6j * z - 0.15 * z * z + 1j * z**3 / 60)
    else:
        raise ParameterError("time_map", time_map, f"one of {sorted(TIME_MAPS)}")
    return np.angle(R)
