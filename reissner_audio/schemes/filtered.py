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

from .._lazy import lazy_scipy
from ..errors import ParameterError
from ..model.beam import Beam
from ..model.lie import cay_s, qmul_s, qrot_s
from ..model._discrete import compute_strains
from ..model.linear import linear_model, strain_jacobian  # noqa: F401 (re-exported: the filter's B)
from .base import register_scheme
from .._blas import single_threaded_blas
from .._memo import memoised
from .._numba import kernel
from ._filtered_kernels import BAND, LANES
from ._lgvi_kernels import filter_stresses, lgvi_filtered_advance
from .lgvi import LieGroupScheme

scipy = lazy_scipy("scipy.linalg", "scipy.sparse", "scipy.sparse.csgraph")  # imported at its first use (reissner_audio/_lazy.py)

#: ``μ`` of ``c = (1 + μ)/144``: the margin of ``max x φ(x)`` below 4 (μ = 0 reaches 4).
FILTER_MARGIN = 0.1
FILTER_C = (1.0 + FILTER_MARGIN) / 144.0


def filter_gain(x, beta=None, c=None, a=0.0):
    """``φ(x) = 1/(1 + x/12 + c x²)``, the stiffness filter of a mode with ``x = (ωΔt)²``.

    ``beta``, ``c``: other coefficients ``φ = 1/(1 + β x + c x²)`` (None: the shipped
    ``1/12`` and :data:`FILTER_C`; docs/theory.md §15.7 measures others); ``a``: the
    floored filter's numerator, ``φ = (1 + a x)/(1 + β x + c x²)`` (§15.11)."""
    x = np.asarray(x, dtype=float)
    lin = x / 12.0 if beta is None else beta * x
    gain = 1.0 / (1.0 + lin + (FILTER_C if c is None else c) * x * x)
    return gain if a == 0.0 else gain * (1.0 + a * x)


#: ``max_x x φ(x) = 1/(2√c + 1/12)`` (at ``x = 1/√c``), below the leapfrog limit 4.
MAX_FILTERED_X = 1.0 / (2.0 * math.sqrt(FILTER_C) + 1.0 / 12.0)


#: The range of ``filter_beta`` a scheme accepts (docs/theory.md §15.7's measurements).
FILTER_BETA_RANGE = (0.05, 0.2)


def margin_kept_c(beta: float, peak: float = MAX_FILTERED_X) -> float:
    """The ``c`` that keeps ``max x φ(x) = 1/(2√c + β)`` at ``peak`` (default
    :data:`MAX_FILTERED_X`) for a linear coefficient ``β``: ``c = (1/peak − β)²/4``
    (``FILTER_C`` at ``β = 1/12`` and the default peak)."""
    return (1.0 / peak - beta) ** 2 / 4.0


#: The range of ``filter_peak`` (``max_x x φ(x)``, the stiff modes' highest ``λΔt²``) a scheme accepts.
FILTER_PEAK_RANGE = (2.0, MAX_FILTERED_X)


def filter_coefficients(filter_beta, filter_peak=None) -> tuple[float | None, float | None]:
    """``(β, c)`` of a scheme's ``filter_beta`` (``c`` = :func:`margin_kept_c`; None, None:
    the shipped filter); outside :data:`FILTER_BETA_RANGE` a :class:`ParameterError`.
    ``filter_peak``: a lower ``max x φ(x) = 1/(2√c + β)`` than :data:`MAX_FILTERED_X`, in
    :data:`FILTER_PEAK_RANGE` (``c = (1/peak − β)²/4``, β None: 1/12; docs/theory.md §15.14)."""
    lo, hi = FILTER_BETA_RANGE
    if filter_beta is not None and not (isinstance(filter_beta, (int, float)) and lo <= filter_beta <= hi):
        raise ParameterError("filter_beta", filter_beta, f"a number in [{lo:g}, {hi:g}] (or None)")
    if filter_peak is not None:
        p_lo, p_hi = FILTER_PEAK_RANGE
        if isinstance(filter_peak, bool) or not (isinstance(filter_peak, (int, float)) and p_lo <= filter_peak <= p_hi):
            raise ParameterError("filter_peak", filter_peak, f"a number in [{p_lo:g}, {p_hi:.4g}] (or None)")
        beta = 1.0 / 12.0 if filter_beta is None else float(filter_beta)
        return beta, margin_kept_c(beta, float(filter_peak))
    return (None, None) if filter_beta is None else (float(filter_beta), margin_kept_c(float(filter_beta)))


#: The range of ``filter_floor`` (the stiff modes' ``x φ(x)`` as ``x → ∞``) a scheme accepts.
FILTER_FLOOR_RANGE = (0.0, 3.8)


def floor_coefficients(beta: float | None, floor: float) -> tuple[float, float, float]:
    """``(a, b, c)`` of the floored filter ``φ(y) = (1 + a y)/(1 + b y + c y²)``
    (docs/theory.md §15.11): ``b − a = β`` (None: 1/12), ``a = floor · c`` so that the
    stiff modes keep ``x φ(x) → floor``, and ``c`` the least that keeps ``max x φ(x)`` at
    :data:`MAX_FILTERED_X` (the shipped margin below 4). ``floor = 0``: ``(0, β, c)`` of
    :func:`margin_kept_c`."""
    beta = 1.0 / 12.0 if beta is None else float(beta)
    if floor == 0.0:
        return 0.0, beta, margin_kept_c(beta) if beta != 1.0 / 12.0 else FILTER_C

    def peak(c):  # max of x(1 + a x)/(1 + b x + c x²): at the root of 1 + 2a x + (ab − c) x² (if c > ab)
        a = floor * c
        b = a + beta
        if c <= a * b:
            return floor  # increasing to its limit a/c
        x = (a + math.sqrt(a * a + c - a * b)) / (c - a * b)
        return x * (1.0 + a * x) / (1.0 + b * x + c * x * x)

    lo, hi = 1e-6, 1.0
    for _ in range(200):  # bisection: peak(c) decreases with c
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if peak(mid) > MAX_FILTERED_X else (lo, mid)
    c = hi
    return floor * c, floor * c + beta, c


def numerical_phase(z, beta=None, c=None) -> np.ndarray:
    """Phase per step (rad) of an undamped mode with ``ωΔt = z``: ``arccos(1 − z² φ(z²)/2)``
    (``beta``, ``c``: those of :func:`filter_gain`)."""
    z = np.asarray(z, dtype=float)
    return np.arccos(1.0 - 0.5 * z * z * filter_gain(z * z, beta, c))


def signed_warp(z, beta=None) -> np.ndarray:
    """Relative pitch error ``θ/z − 1`` of a partial at ``z = ωΔt`` (≈ ``−z⁴/576``);
    ``beta``: the filter of that ``filter_beta`` (``c`` = :func:`margin_kept_c`), ≈
    ``(1/12 − β) z²/2`` (docs/theory.md §15.7)."""
    z = np.asarray(z, dtype=float)
    c = None if beta is None else margin_kept_c(beta)
    small = -(z**4) / 576.0 + (0.0 if beta is None else (1.0 / 12.0 - beta) * z * z / 2.0)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(z > 1e-3, numerical_phase(z, beta, c) / np.where(z > 1e-3, z, 1.0) - 1.0, small)


#: The top of the audible band (Hz): no mode above the output Nyquist may sound below it
#: (or below 0.45 fs), docs/theory.md §15.12.
FOLD_FLOOR_HZ = 20000.0


def fold_floor_hz(sample_rate_hz: float) -> float:
    """The top of the band a folded mode must not sound in (Hz): ``min(FOLD_FLOOR_HZ, 0.45 fs)``."""
    return min(FOLD_FLOOR_HZ, 0.45 * float(sample_rate_hz))


def fold_free_oversample(omega_max_rad_s: float, sample_rate_hz: float, filter_beta=None, k_max: int = 64,
                         filter_peak=None) -> int:
    """Smallest K (≤ ``k_max``) at which no mode above the output Nyquist sounds below
    ``min(FOLD_FLOOR_HZ, 0.45 fs)`` (docs/theory.md §15.12). Such a mode steps at
    ``θ(ωΔt)``, ``cos θ = 1 − xφ(x)/2``, unimodal in ``ω`` (``xφ(x)`` peaks at ``x = 1/√c``):
    its lowest sound is at an end of ``[π fs, ω_max]``, the highest mode folding lowest,
    ``θ ≈ 1/(√c ω_max Δt)``, i.e. ``f ≈ K² fs² / (2π √c ω_max)``. ``filter_peak``: that of
    :func:`filter_coefficients`."""
    fs = float(sample_rate_hz)
    floor_hz = fold_floor_hz(fs)
    beta, c = filter_coefficients(filter_beta, filter_peak)
    for k in range(1, k_max + 1):
        dt = 1.0 / (k * fs)
        z = np.array([math.pi / k, max(omega_max_rad_s * dt, math.pi / k)])
        if numerical_phase(z, beta, c).min() / (2 * math.pi * dt) >= floor_hz:
            return k
    return k_max


# (one BLAS thread: OpenBLAS's pool made these products and the mass solve 10-15x slower on a
# loaded 2-core machine, 0.1-0.3 s of a warm render; the same results, every preset, checked)
@single_threaded_blas()
def filter_operator(beam: Beam, dt_s: float, beta=None, c=None, scaled=None) -> tuple[np.ndarray, np.ndarray]:
    """``(A, s)``: the SPD matrix ``A = I + Ŷ/12 + c Ŷ²`` of the filter in the energy
    scaling (``Ŷ = Δt² S B M⁻¹ Bᵀ S``, ``S = (C/h)^{1/2}`` per element) and the scale
    ``s`` (``σ̃ = S A⁻¹ S⁻¹ σ``), over the 6N element stresses (element-major).
    ``beta``, ``c``: ``A = I + β Ŷ + c Ŷ²`` instead (:func:`filter_gain`; the scheme
    builds the shipped one). ``scaled``: :func:`scaled_operator` of the beam and step, if made."""
    Yh, s = scaled_operator(beam, dt_s) if scaled is None else scaled
    lin = Yh / 12.0 if beta is None else beta * Yh
    A = np.eye(len(s)) + lin + (FILTER_C if c is None else c) * (Yh @ Yh)
    A[np.abs(A) < 1e-14 * np.abs(A).max()] = 0.0
    return 0.5 * (A + A.T), s


@single_threaded_blas()
def scaled_operator(beam: Beam, dt_s: float) -> tuple[np.ndarray, np.ndarray]:
    """``(Ŷ, s)``: ``Ŷ = Δt² S B M⁻¹ Bᵀ S`` (symmetric, element-major) and the scale ``s``
    (the diagonal of ``S = (C/h)^{1/2}``) of :func:`filter_operator`; ``Y = S Ŷ S⁻¹``."""
    W = linear_model(beam).strain_mass_gram  # (kept per beam: the step only scales it)
    s = np.tile(np.sqrt(beam.stiffness / beam.spacing_m), beam.elements)
    Yh = dt_s * dt_s * (s[:, None] * W * s[None, :])
    return 0.5 * (Yh + Yh.T), s


#: The nonzero ``(r, t)`` blocks of a straight beam's ``Y`` in the order
#: ``_filtered_kernels._numerator_families`` reads them (each at ``d`` = 0, 1, 2), by layout code:
#: 1 in 3D (torsion, axial, the two bending families), 2 on the plane (axial, the bending family:
#: the 3D rows 3 and 2, 4, so that the planar twin adds in the 3D scheme's order).
STRAIGHT_BLOCKS = {1: ((0, 0), (3, 3), (1, 1), (1, 5), (5, 1), (5, 5), (2, 2), (2, 4), (4, 2), (4, 4)),
                   2: ((1, 1), (0, 0), (0, 2), (2, 0), (2, 2))}  # fmt: skip


def numerator_blocks(Yh: np.ndarray, s: np.ndarray, a: float, n_comp: int = 6) -> np.ndarray:
    """The floored filter's numerator ``σ̃ ← σ̃ + a Y σ̃`` (``Y = S Ŷ S⁻¹``, block-tridiagonal
    over the elements) as the kernel reads it after ``f_lb``'s scales
    (``_filtered_kernels.filter_solve``): ``[m, N, n_comp, layout]``, then per nonzero block entry
    ``(r, t, d)`` (component ``r`` of element ``j`` from component ``t`` of element
    ``j + d − 1``) the three codes and the ``N`` coefficients ``a Y[j r, (j+d−1) t]``.
    ``layout`` 1 (2): exactly the entries of a straight 3D (planar) beam, in the order of
    :data:`STRAIGHT_BLOCKS` (the kernel's family loops); 0: any other pattern (one loop an entry)."""
    n_el = len(s) // n_comp
    Y = a * (s[:, None] * Yh / s[None, :])
    Y[np.abs(Yh) < 1e-14 * np.abs(Yh).max()] = 0.0
    entries = {}
    for d in range(3):
        for r in range(n_comp):
            for t in range(n_comp):
                coef = np.zeros(n_el)
                for j in range(n_el):
                    k = j + d - 1
                    if 0 <= k < n_el:
                        coef[j] = Y[n_comp * j + r, n_comp * k + t]
                if np.any(coef != 0.0):
                    entries[r, t, d] = coef
    layout = {6: 1, 3: 2}.get(n_comp, 0)
    straight = [(r, t, d) for r, t in STRAIGHT_BLOCKS.get(layout, ()) for d in range(3)]
    if n_el < 2 or set(entries) != set(straight):
        layout = 0
    keys = straight if layout else list(entries)
    out = [np.array([len(keys), n_el, n_comp, layout], float)]
    out += [np.concatenate([key, entries[key]]) for key in keys]
    return np.concatenate(out)


def checked_floor(filter_floor, filter_peak=None) -> float:
    """``filter_floor`` as a float, or :class:`ParameterError` outside :data:`FILTER_FLOOR_RANGE`
    (and unless 0 with a ``filter_peak``: the floored filter keeps the shipped peak)."""
    lo, hi = FILTER_FLOOR_RANGE
    if not (isinstance(filter_floor, (int, float)) and lo <= filter_floor <= hi):
        raise ParameterError("filter_floor", filter_floor, f"a number in [{lo:g}, {hi:g}]")
    if filter_floor and filter_peak is not None:
        raise ParameterError("filter_floor", filter_floor, "0 with a filter_peak (the floored filter keeps the shipped peak)")
    return float(filter_floor)


def with_numerator(filt: tuple, Yh: np.ndarray, s: np.ndarray, a: float, idx=None) -> tuple[tuple, np.ndarray]:
    """``(filt, aY)``: the factored filter ``filt`` (:func:`factor_filter`'s) with the floored
    filter's numerator ``σ̃ ← σ̃ + a Y σ̃`` (§15.11) appended, over the stresses ``idx`` of
    ``Ŷ`` (3 per element: the planar twin's in-plane rows) or all 6; and the full
    ``a Y = a S Ŷ S⁻¹`` (:meth:`FilteredLieGroupScheme.filtered_energy`'s)."""
    aY = a * (s[:, None] * Yh / s[None, :])
    blocks = numerator_blocks(Yh, s, a) if idx is None else numerator_blocks(Yh[np.ix_(idx, idx)], np.ascontiguousarray(s[idx]), a, n_comp=3)
    run, rows, lb, sep, x = filt
    return (run, rows, np.concatenate([lb, blocks]), sep, np.zeros(max(len(x), len(s)))), aY


def _chains(A: np.ndarray) -> list[np.ndarray]:
    """The unknowns of ``A`` as at most ``LANES // 2`` chains, each in reverse
    Cuthill–McKee order: its connected components (a straight beam: torsion, axial and
    the two bending families), the smallest merged (block-diagonal) if there are more."""
    flat = _chain_order(A != 0)  # [C, C lengths, the unknowns chain after chain]
    n = int(flat[0])
    return np.split(flat[1 + n :], np.cumsum(flat[1:n])) if n else []


# (on disk: SciPy's graph routines are the only SciPy a warm render of a filtered preset would
# call, and importing any of SciPy costs it 0.2-0.3 s; docs/performance.md §7, session 11)
@memoised("filter-chains")
def _chain_order(pattern: np.ndarray) -> np.ndarray:
    """:func:`_chains` of a matrix whose nonzeros are ``pattern`` (both SciPy routines read
    the graph only), flat: the number ``C`` of chains, their ``C`` lengths, their unknowns."""
    n_comp, labels = scipy.sparse.csgraph.connected_components(scipy.sparse.csr_matrix(pattern), directed=False)
    groups = sorted((np.flatnonzero(labels == c) for c in range(n_comp)), key=len)
    while len(groups) > LANES // 2:
        groups = sorted([np.concatenate(groups[:2]), *groups[2:]], key=len)
    chains = []
    for idx in groups:
        perm = scipy.sparse.csgraph.reverse_cuthill_mckee(scipy.sparse.csr_matrix(pattern[np.ix_(idx, idx)]), symmetric_mode=True)
        chains.append(idx[perm])
    return np.concatenate([[len(chains)], [len(u) for u in chains], *chains]).astype(np.int64)


def _runs(dest: np.ndarray, scale: np.ndarray) -> np.ndarray:
    """``(k, j0, n, a0, da)`` rows: stress component ``k`` of elements ``j0 … j0+n−1``
    at ``a0 + da t`` of the kernel's scratch, from the map ``dest[k, j]`` (``-1``: not
    stored), in runs of consecutive elements with one stride and one ``scale[k, j]``."""
    runs = []
    n_el = dest.shape[1]
    for k in range(dest.shape[0]):
        j = 0
        while j < n_el:
            if dest[k, j] < 0:
                j += 1
                continue
            n, da = 1, 0
            while j + n < n_el and dest[k, j + n] >= 0 and scale[k, j + n] == scale[k, j]:
                step = dest[k, j + n] - dest[k, j + n - 1]
                if n > 1 and step != da:
                    break
                da = step
                n += 1
            runs.append((k, j, n, dest[k, j], da))
            j += n
    return np.array(runs, np.int64).reshape(-1, 5)


# (one BLAS thread: the Cholesky factor and inverses in OpenBLAS depend on its thread count
# by an ulp, so the step would depend on the machine's cores; tests/test_blas_threads.py)
@single_threaded_blas()
def factor_filter(A: np.ndarray, s: np.ndarray, n_comp: int = 6):
    """Kernel arrays ``(f_in, f_out, f_lb, f_sep, f_x)`` of ``σ ← S A⁻¹ S⁻¹ σ``
    (``_filtered_kernels.filter_solve``, docs/theory.md §15.2); ``n_comp`` stress
    components per element (6; the planar twin's 3, ``planar_filtered``).

    Each chain of ``A`` (:func:`_chains`, half-bandwidth ``b``) is cut by a separator of
    ``b`` consecutive unknowns into a top and a bottom half, which no longer couple; the
    bottom half is taken in reverse order, so that both halves meet the separator at
    their ends. In that order (top, bottom, separator) the Cholesky factor ``L`` keeps
    the band in both halves, and its separator rows couple only the ``b`` unknowns of
    each half next to it. Every half is a lane; the lanes are substituted in lockstep
    at half the chain's length, then the separators are solved (dense, ``b × b``). The
    energy scaling is folded in: the forward substitution is with ``L̃ = S L S⁻¹``, the
    back one with ``Û = S Lᵀ S⁻¹``.

    Layout (``P`` positions, even; ``K ≥ BAND`` the padded bandwidth; ``2C`` occupied
    lanes for ``C`` chains, chain ``c``'s halves in lanes ``c`` and ``c + C``, the row
    stride ``LANES``: the scratch ``f_x`` flat,
    row ``r`` lane ``c`` at ``r LANES + c``): rows ``0 … K−1`` zero, position ``p`` at row
    ``K + p`` (halves end-aligned: padding first), the separator of chain ``c`` at rows
    ``K+P …`` of lane ``c``, ``K`` scratch rows, then the first ``2K + P`` rows reversed
    (the back substitution). ``f_lb[0, p, d, c] = L̃[p, p−d]/L̃[p, p]``, ``f_lb[1]`` the
    same of ``Û`` on the reversed positions, ``[:, p, 0, c] = 1/L[p, p]`` (flattened).
    ``f_sep[0, s, i, c]``: separator row ``s`` of ``L̃`` on the half's position
    ``P−K+i``; ``f_sep[1, i, s, c]``: that position's row of ``Û`` on the separator;
    ``f_sep[2, s, t, c]`` (both lanes of the chain): the separator's ``(Û_S L̃_S)⁻¹``.
    ``f_in``/``f_out`` (:func:`_runs`): where each stress goes in and comes out.
    """
    n_el = len(s) // n_comp
    chains = _chains(A)
    halves, seps = [], []
    band = BAND
    for u in chains:
        i, j = np.nonzero(A[np.ix_(u, u)])
        b = max(int(np.abs(i - j).max()), 1)
        band = max(band, b)
        if len(u) >= 3 * b:  # cut in two
            m = (len(u) - b) // 2
            halves.append((u[:m], u[m + b :][::-1]))
            seps.append(u[m : m + b])
        else:
            halves.append((u, u[:0]))
            seps.append(u[:0])
    K = band
    P = max(max(len(t), len(b)) for t, b in halves)
    P = max(P, K)
    P += P % 2  # the substitutions take two positions at a time
    half = len(chains)  # C chains: the kernel's loops run over their 2C halves only
    f_lb = np.zeros((2, P, K + 1, LANES))
    f_lb[:, :, 0, :] = 1.0
    f_sep = np.zeros((3, K, K, 2 * half))
    dest = np.full((n_comp, n_el), -1, np.int64)
    for c, ((top, bot), sep) in enumerate(zip(halves, seps)):
        order = np.concatenate([top, bot, sep])
        L = np.linalg.cholesky(A[np.ix_(order, order)])
        Lt, Uh = L, L.T
        start = 0
        ns = len(sep)
        srows = np.arange(len(top) + len(bot), len(order))
        for lane, part in ((c, top), (c + half, bot)):
            m = len(part)
            rows = np.arange(start, start + m)  # in ``order``
            pos = P - m + np.arange(m)  # end-aligned
            dest[part % n_comp, part // n_comp] = (K + pos) * LANES + lane
            f_lb[0, pos, 0, lane] = f_lb[1, P - 1 - pos, 0, lane] = 1.0 / np.diagonal(L)[rows]
            for d in range(1, K + 1):
                ok = np.arange(m) >= d
                f_lb[0, pos[ok], d, lane] = Lt[rows[ok], rows[ok] - d] / Lt[rows[ok], rows[ok]]
                ok = np.arange(m) < m - d  # the back substitution runs on the positions reversed
                f_lb[1, P - 1 - pos[ok], d, lane] = Uh[rows[ok], rows[ok] + d] / Uh[rows[ok], rows[ok]]
            if ns:  # the separator couples only the ns positions of each half next to it
                near = rows[m - ns :]
                f_sep[0, :ns, K - ns :, lane] = Lt[np.ix_(srows, near)]
                f_sep[1, K - ns :, :ns, lane] = Uh[np.ix_(near, srows)]
                f_sep[2, :ns, :ns, lane] = np.linalg.inv(Uh[np.ix_(srows, srows)]) @ np.linalg.inv(Lt[np.ix_(srows, srows)])
            start += m
        srow = K + P + np.arange(ns)
        dest[sep % n_comp, sep // n_comp] = srow * LANES + c
    runs = _runs(dest, s.reshape(n_el, n_comp).T)
    scale = s.reshape(n_el, n_comp)[runs[:, 1], runs[:, 0]]
    f_rows = (K + P - 1 - 2 * np.arange(P // 2)) * LANES  # the back sweep's rows, two positions a step
    f_lb = np.concatenate([f_lb.ravel(), 1.0 / scale, scale])
    return runs, f_rows, f_lb, f_sep, np.zeros((3 * K + P) * LANES)


@kernel
def _filter_stresses(work, ch, ce, f_run, f_rows, f_lb, f_sep, f_x):
    """``φ(Y)σ`` of the strains ``hε`` in rows 0–5 of ``work`` into rows 6–11, ``σ = (C/h)
    hε − Cε0`` (the step's own solve, ``_filtered_kernels.filter_solve``, compiled once for both:
    ``_lgvi_kernels.filter_stresses``; no Kelvin–Voigt rate)."""
    i0, i6 = np.int64(0), np.int64(6)
    cht, cet = (ch[0], ch[1], ch[2], ch[3], ch[4], ch[5]), (ce[0], ce[1], ce[2], ce[3], ce[4], ce[5])
    filter_stresses(work, i0, i0, cht, cet, 0.0, i6, f_run, f_rows, f_lb, f_sep, f_x)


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
    filter_beta : float, optional
        The filter's linear coefficient ``β`` of ``φ = 1/(1 + β y + c y²)``, in
        :data:`FILTER_BETA_RANGE`, with ``c`` = :func:`margin_kept_c` (the stability
        margin kept): below ``1/12`` the step is sharp by a ``(ωΔt)²`` term, above it
        flat (docs/theory.md §15.7). ``None`` (default): the shipped ``1/12``, ``FILTER_C``;
        the planner and the pilot know only that one.
    filter_floor : float
        ``F`` in :data:`FILTER_FLOOR_RANGE`: the floored filter ``φ = (1 + a y)/(1 + b y +
        c y²)`` (:func:`floor_coefficients`, docs/theory.md §15.11), which keeps a stiff mode
        at ``x φ(x) → F`` instead of softening it to 0; the same ``β = b − a`` and margin. 0
        (default): the shipped filter. An option for study: the planner, the pilot and the
        presets do not use it (on ``whirling-rod`` it delays the K = 1 blow-up, not prevents it).
    filter_peak : float, optional
        A lower ``max x φ(x)`` than the shipped 3.874, in :data:`FILTER_PEAK_RANGE` (a larger ``c``,
        the same ``β``; not with a floor): room under the leapfrog's 4 for the geometric stiffness a
        stretched beam adds to its stiffest modes (docs/theory.md §15.14). None: the shipped margin.

    Examples
    --------
    >>> from reissner_audio.model.beam import Beam, Section, Material
    >>> s = FilteredLieGroupScheme(Beam(0.5, Section.circle(0.005), Material.steel(), 16), 1 / 48000)
    >>> s.advance(100)
    """

    name = "lgvi-filtered"
    # its force sweep has no mean-chart D, nor the mean4/mean6 coupling: on an unstressed
    # straight beam they would tune nothing (one linear model for every chart, docs/theory.md §15.7)
    strain_maps = ("cayley", "exp")
    nonlinear = True
    auto_oversample = 1
    #: No explicit stability limit (the step is free without losses; see the constructor).
    stability_limit_s = None
    #: The step kernel compiled with FMA contraction (``_numba.CONTRACT``; docs/performance.md §9).
    _step_kernel = staticmethod(lgvi_filtered_advance)

    @classmethod
    def default_step_s(cls, beam: Beam) -> float:
        """One sample at 48 kHz (s)."""
        return 1.0 / 48000.0

    def __init__(
        self, beam: Beam, dt_s: float, n_iter: int = 8, check_stability: bool = True, filter_beta: float | None = None,
        filter_floor: float = 0.0, filter_peak: float | None = None,
    ) -> None:
        coefficients = filter_coefficients(filter_beta, filter_peak)  # (checked before any state is built)
        floor = checked_floor(filter_floor, filter_peak)
        super().__init__(beam, dt_s, n_iter, check_stability=False)
        self._beta, self._c = coefficients
        self._a = 0.0
        self.filter_floor, self.filter_peak = floor, filter_peak
        if floor:  # (1 + a y)/(1 + b y + c y²): the denominator's b = a + β in place of β
            self._a, self._beta, self._c = floor_coefficients(self._beta, self.filter_floor)
        if check_stability:
            self._check_damped(beam)
        scaled = scaled_operator(beam, self.dt_s)
        self._A, self._s = filter_operator(beam, self.dt_s, self._beta, self._c, scaled)
        self._filter = factor_filter(self._A, self._s)
        self._aY = None
        if self._a:
            self._filter, self._aY = with_numerator(self._filter, scaled[0], self._s, self._a)

    def _check_damped(self, beam: Beam) -> None:
        """Jury's criterion for the filtered, damped recursion of every mode (§15):
        ``p (1 + 2η/Δt) + 2αΔt < 4`` with ``p = x φ(x)``; first by the bound
        ``p ≤ MAX_FILTERED_X``, else mode by mode."""
        alpha, eta = beam.loss_coefficients
        dt = self.dt_s
        if MAX_FILTERED_X * (1.0 + 2.0 * eta / dt) + 2.0 * alpha * dt < 4.0:
            return
        x = (linear_model(beam).angular_frequencies * dt) ** 2
        p = x * filter_gain(x, self._beta, self._c, self._a)
        worst = float(np.max(p * (1.0 + 2.0 * eta / dt) + 2.0 * alpha * dt))
        if not worst < 4.0:
            raise ParameterError("dt_s", dt, f"a step at which every damped mode decays (Jury: {worst:.4g} ≥ 4)")

    @property
    def bandwidth(self) -> int:
        """Half-bandwidth of the factored filter matrix (in its reordered unknowns)."""
        return int(self._filter[3].shape[1])

    def hidden_potential_ratio(self) -> float:
        """``V / V_Δt`` of the current strains: the physical elastic energy ``½ Σ h e·Ce``
        over the filtered one ``½ Σ h e·φ(Y)Ce`` (docs/theory.md §15.5). Near 1 (below
        ``1 + x/12`` of the highest excited partial) while only resolved modes move; large
        where the stiff modes, which the filter softens by ``φ ≪ 1``, hold strain."""
        b = self.beam
        he = np.zeros((b.elements, 6))
        compute_strains(self.q, self.r, b.strain_map_code, he)
        e = he / b.spacing_m - b.stress_free_strain[None, :]
        sigma = b.stiffness[None, :] * e
        work = np.zeros((12, b.nodes))
        work[:6, :-1] = he.T
        _filter_stresses(work, b.stiffness / b.spacing_m, b.stiffness * b.stress_free_strain, *self._filter)
        v_plain, v_filtered = float(np.sum(e * sigma)), float(np.sum(e.T * work[6:, :-1]))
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
        if self._aY is not None:
            filtered = filtered + self._aY @ filtered
        v_mix = 0.5 * b.spacing_m * float(e[0].ravel() @ filtered)
        v_plain = 0.5 * b.spacing_m * float(np.sum(b.stiffness[None, :] * e[1] * e[1]))
        return self.diagnostics().energy_j - v_plain + v_mix
