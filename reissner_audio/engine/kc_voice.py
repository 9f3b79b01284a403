"""The tension-modulated (Kirchhoff–Carrier) modal voice of a held beam
(docs/theory.md §10.6, docs/instrument.md): the linear voice's modes, transitions and
pickup weights plus the stretching tension of the discrete model.

The mean axial strain of the discrete beam to second order in the modal state is
``ē = ½ qᵀ G q`` (its first-order part vanishes when both ends are held); with the axial
inertia neglected the axial force is uniform, ``EA ē``, the potential ``EA L ē²/2`` and
the extra modal force ``−EA L ē G q``. ``G`` is the Hessian, along the mode shapes, of
the discrete strains' mean axial component (``model._discrete.element_strain``, the
chart the schemes use), built per element by central differences.

Beyond Kirchhoff–Carrier, for the sine modes of a pinned beam (docs/theory.md §10.6,
measured first): the rotation–curvature terms of the exact strains and the kinetic
energy of the slaved axial motion, a softening ``−¼ Σ Q_ab q_a² q_b²``
(:func:`geometric_softening`), the exact stretch's mean strain ``ε̄ = ē − ē²/4``, the
stretch's Kelvin–Voigt damping, and a state in the rest frame's displacements
(:func:`to_physical`), where the pickups are linear.

A voice steps it at the output rate by Strang splitting: half kick, the linear voice's
exact (or the leapfrog's own) one-frame transition, half kick (``_kc_kernels``).
"""
from __future__ import annotations

import functools
import math

import numpy as np

from ..errors import ParameterError
from ..model._discrete import compute_strains
from ..model.beam import rest_configuration
from ..model.lie import quat_to_matrix
from ._kc_kernels import kc_history, kc_steps, kc_voice_advance, physical_chart
from .carried import compose, quat_matrices
from .tuning import KC_SHIFT_CENTS, MAX_KC_SHIFT_CENTS  # noqa: F401 (defined there: a preset reads them)
#: A mode is coupled when its own stretching ``G_kk`` exceeds this share of the largest.
G_FLOOR = 1e-9
#: ``G`` is taken as diagonal when no off-diagonal entry exceeds this share of its largest.
DIAGONAL_REL = 1e-8
#: The splitting must stay stable up to this multiple of the entry shift (below).
STABILITY_MARGIN = 4.0
#: The terms beyond Kirchhoff–Carrier (docs/theory.md §10.6), on by default; off
#: only to measure what each buys (``benchmarks/kc_accuracy.py --without``).
GEOMETRIC_SOFTENING = True
STRETCH_DAMPING = True
EXACT_STRETCH = True
#: A tensioned beam's pair beats: ``|1 − r²|`` at least this (:func:`axial_inertia_softening`; a factor ≤ 20).
AXIAL_RESONANCE_FLOOR = 0.05
#: ... and only the pairs ``|n_a − n_b| ≤`` this (a band of the kick's matrix: O(modes), :func:`pair_band`).
AXIAL_PAIR_BAND = 3


def held(scene) -> bool:
    """Both ends pinned or clamped: the beam stretches as it bends."""
    b = scene.beam.boundary
    return b.left in ("pinned", "clamped") and b.right in ("pinned", "clamped")


@functools.lru_cache(maxsize=32)
def element_axial_hessians(beam, step: float = 1e-4) -> np.ndarray:
    """``(N, 12, 12)``: the Hessian of each element's axial strain coordinate
    ``(hε_j)₃`` (m) in the perturbations ``(δ_j, δ_{j+1})`` of its two nodes about the
    rest shape (angular rad, linear m), by central differences (step ``step`` rad,
    ``step·h`` m); every element at once. Kept per beam (read-only): every velocity class
    of a note builds its KC voice on the same beam."""
    q0, r0 = rest_configuration(beam)
    R0 = np.array([quat_to_matrix(x) for x in q0])
    n_el, h = beam.elements, beam.spacing_m
    # each element on a pair of its own: nodes 2j (its left), 2j+1 (its right)
    pair = np.repeat(np.arange(n_el), 2) + np.tile([0, 1], n_el)
    qd, rd, Rd = q0[pair], r0[pair], R0[pair]
    s = step * np.array([1.0, 1.0, 1.0, h, h, h] * 2)
    strains = np.empty((2 * n_el - 1, 6))

    def axial(d12):
        delta = np.tile(d12.reshape(2, 6), (n_el, 1))
        q, r, _ = compose(qd, rd, Rd, delta, np.zeros_like(delta))
        compute_strains(q, r, beam.strain_map_code, strains)
        return strains[::2, 3].copy()

    H = np.empty((n_el, 12, 12))
    f0 = axial(np.zeros(12))
    for a in range(12):
        ea = np.zeros(12)
        ea[a] = s[a]
        H[:, a, a] = (axial(ea) - 2 * f0 + axial(-ea)) / s[a] ** 2
        for b in range(a):
            eb = np.zeros(12)
            eb[b] = s[b]
            H[:, a, b] = H[:, b, a] = (axial(ea + eb) - axial(ea - eb) - axial(eb - ea) + axial(-ea - eb)) / (4 * s[a] * s[b])
    H.flags.writeable = False
    return H


def stretching_matrix(beam, phi: np.ndarray) -> np.ndarray:
    """``G (M, M)``: the mean axial strain ``ē = ½ qᵀ G q`` of the modal state ``q`` of
    the mode shapes ``phi (6(N+1), M)`` (docs/theory.md §10.6)."""
    H = element_axial_hessians(beam)
    shapes = phi.reshape(beam.nodes, 6, -1)
    pairs = np.concatenate([shapes[:-1], shapes[1:]], axis=1)  # (N, 12, M): element j's two nodes
    G = np.einsum("jam,jab,jbk->mk", pairs, H, pairs) / beam.length_m
    return 0.5 * (G + G.T)


def stretch_shift_weights(beam, G: np.ndarray, omega: np.ndarray, elastic: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(g, c)`` of a held beam's shift estimate from its whole stretch (docs/theory.md §10.6,
    "The shift estimate"): ``g`` the diagonal of ``G`` (:func:`stretching_matrix` of the
    voice's modes) on the stretching modes (0 elsewhere), ``c = EA L g / (16 ω²)``; mode ``k``
    then shifts by the ratio ``c_k (2 Σ_j g_j a_j² + g_k a_k²)`` (``a`` the modal amplitudes,
    first order)."""
    d = np.diag(G).copy()
    g = np.where(elastic & (d > G_FLOOR * d.max(initial=0.0)), d, 0.0)
    with np.errstate(divide="ignore", invalid="ignore"):
        c = np.where(g > 0, beam.stiffness[3] * beam.length_m * g / (16.0 * omega**2), 0.0)
    return np.ascontiguousarray(g), np.ascontiguousarray(c)


def _wave_numbers(beam, g_diag: np.ndarray) -> np.ndarray:
    """The sine modes' wave numbers ``n`` (``κ_a² = ρA L G_aa``, ``κ = nπ/L``)."""
    rho_a_l = beam.material.density_kg_m3 * beam.section.area_m2 * beam.length_m
    return np.rint(np.sqrt(rho_a_l * np.maximum(g_diag, 0.0)) * beam.length_m / math.pi)


def _pair_base(beam, g_diag: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(n, B)``: the sine modes' wave numbers ``n`` (:func:`_wave_numbers`) and the pair
    coefficient ``B_ab = ρA L G_aa G_bb (L/π)²/4`` (``C_ab = B_ab · lobes · (d_a·d_b)²``)."""
    rho_a_l = beam.material.density_kg_m3 * beam.section.area_m2 * beam.length_m
    return _wave_numbers(beam, g_diag), 0.25 * rho_a_l * np.outer(g_diag, g_diag) * (beam.length_m / math.pi) ** 2


def geometric_softening(beam, omega: np.ndarray, g_diag: np.ndarray, direction: np.ndarray) -> np.ndarray:
    """``Q (m, m)`` of the modal potential ``−¼ Σ Q_ab q_a² q_b²`` (s⁻² per unit
    ``q²``, ``q`` mass-normalised): an unstretched pinned beam's softening beyond the
    stretch, on its sine modes (wavenumbers ``κ_a² = ρA L G_aa``), docs/theory.md §10.6.

    ``Q_aa = (1 + 1/12) ω_a² G_aa``: the rotation–curvature terms of the exact strains
    (between two modes they cancel), and the kinetic energy of the axial motion the
    stretch slaves as the potential with its first-order frequency shift;
    ``Q_ab = 2 C_ab (ω_a² + ω_b²)`` the same for the axial motion a pair drives,
    ``C_ab = ρA L G_aa G_bb (L/π)² (1/(n_b−n_a)² + 1/(n_b+n_a)²)/4 (d_a·d_b)²`` for modes
    ``n_a ≠ n_b`` bending along the unit transverse directions ``direction (m, 2)`` (the
    pair's slopes add along ``d_a·d_b``: one plane 1, crossed planes 0)."""
    w2 = np.asarray(omega, float) ** 2
    n, base = _pair_base(beam, g_diag)
    with np.errstate(divide="ignore", invalid="ignore"):  # (n_a = n_b: masked below)
        lobes = 1.0 / (n[None, :] - n[:, None]) ** 2 + 1.0 / (n[None, :] + n[:, None]) ** 2
        C = base * lobes * (direction @ direction.T) ** 2
    Q = np.where(n[:, None] != n[None, :], 2.0 * C * (w2[:, None] + w2[None, :]), 0.0)
    Q[np.diag_indices_from(Q)] = (1.0 + 1.0 / 12.0) * w2 * g_diag
    return Q


def axial_inertia_softening(beam, omega: np.ndarray, g_diag: np.ndarray, direction: np.ndarray) -> np.ndarray:
    """``Q (m, m)`` as :func:`geometric_softening`, of a tensioned beam (a string): the axial
    modes' dynamic answer to the stretch's beats only (docs/theory.md §10.6, "A string's axial
    modes"), not the rotation–curvature terms (a bar's bending, derived without pretension).

    The beat of modes ``a, b`` (``n_a ≠ n_b``) drives the axial modes ``d = |n_a − n_b|`` and
    ``n_a + n_b`` (``Ω_d = d π √(E/ρ) / L``) at ``ω_a ± ω_b``; each component's share of
    ``Q_ab = 2 C_ab (ω_a² + ω_b²)`` is ``½ C (ω_a ± ω_b)²`` per lobe, times its resonance
    ``1/(1 − r²)``, ``r = (ω_a ± ω_b)/Ω_d``: :func:`geometric_softening`'s ``r → 0`` limit is
    its first order (a string's axial fundamental is only ~16× its transverse one, and the
    pair of partials 7–8 sums to 0.93 Ω_1). ``|1 − r²|`` is taken at least
    :data:`AXIAL_RESONANCE_FLOOR` (on a resonance the beat trades energy with the axial mode,
    which a frequency shift does not describe). ``Q_aa = (1/12) ω_a² G_aa / (1 − (ω_a/(n_a Ω_1))²)``:
    the axial mode ``2 n_a`` at ``2 ω_a``."""
    w = np.asarray(omega, float)
    n, base = _pair_base(beam, g_diag)
    omega_1 = math.pi * math.sqrt(beam.material.young_pa / beam.material.density_kg_m3) / beam.length_m
    dd = (direction @ direction.T) ** 2

    def resonance(nu: np.ndarray, d: np.ndarray) -> np.ndarray:
        one = 1.0 - (nu / np.where(d > 0, d * omega_1, np.inf)) ** 2
        return 1.0 / np.where(one >= 0, np.maximum(one, AXIAL_RESONANCE_FLOOR), np.minimum(one, -AXIAL_RESONANCE_FLOOR))

    plus, minus = w[:, None] + w[None, :], w[:, None] - w[None, :]
    Q = np.zeros((len(w), len(w)))
    for d in (np.abs(n[None, :] - n[:, None]), n[None, :] + n[:, None]):
        with np.errstate(divide="ignore"):
            lobe = np.where(d > 0, 1.0 / d**2, 0.0)
        Q += base * lobe * dd * (plus**2 * resonance(plus, d) + minus**2 * resonance(np.abs(minus), d))
    Q = np.where(n[:, None] != n[None, :], Q, 0.0)
    Q[np.diag_indices_from(Q)] = w**2 * g_diag / 12.0 * resonance(w, n)
    return Q


def pair_band(Q: np.ndarray, n: np.ndarray, max_dn: int) -> np.ndarray:
    """``Q (m, m)`` kept on the pairs ``|n_a − n_b| ≤ max_dn`` as the kick's band ``(m, 2w+1)``,
    ``B[a, j] = Q[a, a − w + j]``, ``w`` the largest ``|a − b|`` of a kept nonzero entry (modes
    ascending, two per wavenumber: ``2 max_dn + 1``); ``Q`` itself (those pairs kept, the rest
    zeroed) when the band would not be narrower (two planes of different frequencies interleave
    their wave numbers: the kept pairs spread)."""
    m = len(n)
    a, b = np.indices((m, m))
    kept = np.where(np.abs(n[:, None] - n[None, :]) <= max_dn, Q, 0.0)
    w = int(np.abs(a - b)[kept != 0.0].max(initial=0))
    if 2 * w + 1 >= m:
        return kept
    B = np.zeros((m, 2 * w + 1))
    j = b - a + w
    inside = (j >= 0) & (j <= 2 * w)
    B[a[inside], j[inside]] = kept[inside]
    return B


def to_physical(q: np.ndarray, r: np.ndarray, xi: np.ndarray, r0: np.ndarray, R0: np.ndarray, delta: np.ndarray,
                ddelta: np.ndarray) -> None:  # fmt: skip
    """The KC voice's chart (docs/theory.md §10.6), in place: the translation rows of the
    log map ``delta, ddelta (n, 6)`` replaced by each node's displacement and velocity
    in the rest frame, ``R0ᵀ(r − r0)`` and ``R0ᵀ R V`` (``V = xi[:, 3:]``): the
    coordinates the pickups read linearly and the kinetic energy is quadratic in (the
    Cayley chart's translation mixes in the rotation at second order)."""
    physical_chart(q, r, xi, r0, R0, delta, ddelta)  # compiled: a hand-off allocates nothing


def from_physical(q: np.ndarray, r: np.ndarray, xi: np.ndarray | None, r0: np.ndarray, R0: np.ndarray, rows_q: np.ndarray,
                  rows_v: np.ndarray, scratch: "KCScratch | None" = None) -> None:  # fmt: skip
    """The inverse of :func:`to_physical` on a composed state ``(q, r, xi)``, in place:
    the positions and the body velocities from the translation rows ``rows_q[:, 3:]``,
    ``rows_v[:, 3:]`` (rest frame), the rotations kept (``xi`` None: the positions only).
    ``scratch``: its buffers (a re-strike inside ``process()``; else made here)."""
    scratch = KCScratch(len(q)) if scratch is None else scratch
    R, t = quat_matrices(q, scratch.R), scratch.rows
    np.add(r0, np.einsum("jab,jb->ja", R0, rows_q[:, 3:], out=t), out=r)
    if xi is not None:
        xi[:, 3:] = np.einsum("jba,jbc,jc->ja", R, R0, rows_v[:, 3:], out=t)


class KCScratch:
    """The buffers of :func:`from_physical` and :func:`slave_axial` in place (``n`` nodes)."""

    def __init__(self, n: int) -> None:
        self.R, self.rows, self.strains = np.zeros((n, 3, 3)), np.zeros((n, 3)), np.zeros((n - 1, 6))
        self.e, self.du, self.totals = np.zeros(n - 1), np.zeros(n), (np.zeros(n), np.zeros(n))


def slave_axial(beam, q: np.ndarray, r: np.ndarray, iterations: int = 3, scratch: KCScratch | None = None,
                which: int = 0) -> np.ndarray:  # fmt: skip
    """Move the interior nodes of a configuration ``(q, r)`` along their axes so that
    every element has the same axial strain (the KC model's quasi-static axial
    displacement, docs/theory.md §10.6): ``r`` in place; returns the moves (m).
    ``scratch``: its buffers, the moves into its ``totals[which]`` (else made here)."""
    scratch = KCScratch(beam.nodes) if scratch is None else scratch
    strains, total, R = scratch.strains, scratch.totals[which], quat_matrices(q, scratch.R)
    total[:] = 0.0
    axes = R[:, :, 0]  # each node's e1, spatial
    for _ in range(iterations):
        compute_strains(q, r, beam.strain_map_code, strains)
        e, du = np.subtract(strains[:, 3], strains[:, 3].mean(), out=scratch.e), scratch.du
        du[0] = 0.0
        np.negative(np.cumsum(e, out=du[1:]), out=du[1:])
        du[-1] = 0.0  # (the held end: the mean is taken out, so round-off only)
        r += np.multiply(du[:, None], axes, out=scratch.rows)
        total += du
    return total


class KCModel:
    """The stretching term of a held beam's voice: which modes it couples, ``G`` on
    them, one frame's half kick, and steps of any length (a hand-off's shift in time).

    Parameters
    ----------
    voice : Voice
        The voice whose linear model (modes, transitions, output rate) this extends.
    shift_cents : float, optional
        Default :data:`KC_SHIFT_CENTS`. The largest estimated shift at which the voice enters it; the coupled modes
        are those whose splitting stays stable at ``STABILITY_MARGIN`` times it.
    """

    def __init__(self, voice, shift_cents: float | None = None) -> None:
        if not held(voice.scene):
            raise ParameterError("beam.boundary", "a free end", "both ends pinned or clamped (a beam that stretches)")
        shift_cents = KC_SHIFT_CENTS if shift_cents is None else shift_cents
        if not (math.isfinite(shift_cents) and shift_cents > 0):
            raise ParameterError("shift_cents", shift_cents, "a positive number of cents")
        beam = voice.scene.beam
        self.shift_cents = float(shift_cents)
        G = voice.stretching  # (stretching_matrix of its modes, built once with the voice)
        d = np.diag(G).copy()
        el = voice.elastic & (d > G_FLOOR * d.max(initial=0.0))
        tau = 1.0 / voice.fs
        w = voice.omega
        # stability (docs/theory.md §10.6): the kick's stiffness on mode k is at most
        # 3 c ē G_kk (Cauchy–Schwarz), c ē at most 8 r ω₁²/(3 G₁₁) for a fundamental
        # shifted by r; the split step is stable while it is below 2ω cot(ωτ/2)/τ
        k1 = int(np.flatnonzero(el)[0]) if el.any() else 0
        r = STABILITY_MARGIN * (2 ** (self.shift_cents / 1200) - 1)
        kappa = 8 * r * w[k1] ** 2 * d / max(d[k1], 1e-300)
        with np.errstate(divide="ignore", invalid="ignore"):
            bound = np.where(w * tau < math.pi, 2 * w / (tau * np.tan(0.5 * w * tau)), 0.0)
        self.idx = np.ascontiguousarray(np.flatnonzero(el & (kappa < bound)), dtype=np.int64)
        Gc = G[np.ix_(self.idx, self.idx)]
        dc = np.diag(Gc)
        #: diagonal to round-off (pinned ends: the sine modes' slopes are orthogonal): O(modes)
        self.diagonal = bool(np.all(np.abs(Gc - np.diag(dc)) <= DIAGONAL_REL * dc.max(initial=0.0)))
        self.G = np.ascontiguousarray(dc[:, None] if self.diagonal else Gc)
        self.ea_l = float(beam.stiffness[3] * beam.length_m)  # EA L (N·m)
        self.geo = np.zeros((1, 1))
        # (a tensioned beam: only the axial modes' answer, to every order in r: docs/theory.md §10.6,
        # "A string's axial modes"; the bar's rotation–curvature terms are derived without pretension)
        if self.diagonal and GEOMETRIC_SOFTENING and len(self.idx):
            across = voice.phi.reshape(beam.nodes, 6, -1)[:, 4:, self.idx]  # (nodes, e2 e3, m): each mode's bending
            d = across[np.argmax(np.linalg.norm(across, axis=1), axis=0), :, np.arange(len(self.idx))]
            d /= np.maximum(np.linalg.norm(d, axis=1, keepdims=True), 1e-300)
            # at the frequencies the modes step at: a filtered scheme's bending stress is φ of the
            # mode's, its tension unfiltered (docs/theory.md §15.10)
            if beam.boundary.tension_n == 0.0:
                self.geo = np.ascontiguousarray(geometric_softening(beam, voice.omega_step[self.idx], dc, d) / self.ea_l)
            else:  # the nearest pairs, as a band (the dense m² kick made the string's KC phase 7x slower)
                n = _wave_numbers(beam, dc)
                Q = axial_inertia_softening(beam, voice.omega_step[self.idx], dc, d) / self.ea_l
                self.geo = np.ascontiguousarray(pair_band(Q, n, AXIAL_PAIR_BAND))
        self.eta = float(beam.loss_coefficients[1]) if STRETCH_DAMPING else 0.0
        # the exact stretch's mean strain to fourth order, ε̄ = ē − ē²/4 over sine modes
        self.quart = 0.25 if self.diagonal and EXACT_STRETCH else 0.0
        self.K = voice.K
        # a leapfrog voice's kicks are shifted by half a substep (docs/theory.md §10.6, "Time step"):
        # its state is then the full scheme's, (q_n, v_{n-1/2}); an exact transition's are Strang's
        self.sub_s = voice.dt if voice.leapfrog else 0.0
        self.voice = voice
        self.kicks = self._kicks(self.K)
        self.g = np.zeros(max(2 * len(self.idx), 1))  # (G q, then a band's squares: _kc_kernels._kick)
        q = np.zeros(len(w))
        self._hp_unused = np.zeros((len(voice.raw_q), 2))  # (kc_history's placeholder high-pass state)
        self.scratch = KCScratch(beam.nodes)  # (a re-strike's chart and axial motion, in place)
        quat_matrices(voice.q0, self.scratch.R)  # (its kernel compiled now: no block compiles)
        kc_steps(q, q.copy(), voice.A, self.idx, self.G, *self.kicks, 1, self.g, self.geo, self.eta,
                 self.quart)  # compile now  # fmt: skip
        kc_voice_advance(q, q.copy(), voice.A, self.idx, self.G, *self.kicks, voice.wq, voice.wv, 0, voice.buf,
                         voice.hp, voice.has_hp, voice.hp_state.copy(), self.g, self.geo, self.eta, self.quart)  # fmt: skip
        self.history(q, q, voice.raw_q, voice.raw_v, np.zeros((1, len(voice.raw_q))), voice.gamma)

    def _kicks(self, n_steps: int) -> tuple[float, float]:
        """The kicks (N·m·s) before and after ``n_steps`` (any sign) simulation steps of the
        linear transition: ``EA L (nΔt ± s)/2`` on, ``s`` a leapfrog's substep. The full
        scheme kicks at the start of each of its steps: over ``n`` steps its kicks are
        ``(L K_Δt)ⁿ = K_{−Δt/2}(K_{Δt/2} L K_{Δt/2})ⁿ K_{Δt/2}``, a Strang splitting conjugated
        by half a kick, so these keep the voice's ``(q, v)`` the scheme's own (back: the
        inverse, the kicks swapped)."""
        dt = self.voice.dt
        m = abs(int(n_steps)) * dt
        half = 0.5 * self.ea_l
        if n_steps >= 0:
            return half * (m + self.sub_s), half * (m - self.sub_s)
        return -half * (m - self.sub_s), -half * (m + self.sub_s)

    def advance(self, A: np.ndarray, n: int, out: np.ndarray) -> None:
        """``n`` output frames of the voice's modal state with the transition ``A``."""
        v = self.voice
        kc_voice_advance(v.qm, v.vm, A, self.idx, self.G, *self.kicks, v.wq, v.wv, n, out, v.hp, v.has_hp,
                         v.hp_state, self.g, self.geo, self.eta, self.quart)  # fmt: skip

    def history(self, qm: np.ndarray, vm: np.ndarray, wq: np.ndarray, wv: np.ndarray, hist: np.ndarray,
                gamma: np.ndarray | None = None) -> None:  # fmt: skip
        """A decimator's history ``hist (L−1, P)`` (oldest first) of the pickups
        ``wq, wv`` read off the split dynamics stepped back one simulation step at a time
        (``gamma``: the modes' decay rates, default the voice's now)."""
        v = self.voice
        back = v._transition(v._gamma_now() if gamma is None else gamma, -1)
        kc_history(qm, vm, back, self.idx, self.G, *self._kicks(-1), wq, wv, hist, v.hp, self._hp_unused, self.g,
                   self.geo, self.eta, self.quart, *v._hist_ab)  # fmt: skip

    def shifted(self, qm: np.ndarray, vm: np.ndarray, n_steps: int, out=None) -> tuple[np.ndarray, np.ndarray]:
        """``(q, q̇)`` moved ``n_steps`` simulation steps (any sign) by the split
        dynamics: whole frames, then the remainder (the step reversible, so back is the
        inverse of on to round-off); ``out``: into its ``(q, q̇)`` buffers."""
        v = self.voice
        if out is None:
            q, p = qm.copy(), vm.copy()
        else:
            q, p = out[0], out[1]
            q[:], p[:] = qm, vm
        sign = 1 if n_steps >= 0 else -1
        frames, rest = divmod(abs(int(n_steps)), self.K)
        g = v._gamma_now()
        if frames:
            kc_steps(q, p, v._transition(g, sign * self.K), self.idx, self.G, *self._kicks(sign * self.K), frames, self.g,
                     self.geo, self.eta, self.quart)  # fmt: skip
        if rest:
            kc_steps(q, p, v._transition(g, sign * rest), self.idx, self.G, *self._kicks(sign * rest), 1, self.g,
                     self.geo, self.eta, self.quart)  # fmt: skip
        return q, p
