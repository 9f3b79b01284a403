"""Model no more than a scene needs: pick the cheapest model that meets a pitch tolerance.

:func:`plan` estimates, from closed forms and the linearised model, three pitch errors
of a candidate (all in cents, for the partials below ``band_hz``):

* **neglected nonlinearity** — the amplitude-dependent shift of the fundamental that a
  linear model would miss: ``(3/8) ε A²`` (Duffing, first order) with the stretching
  coefficient of a beam held at both ends ``ε = EA π² / (4 L² (T + EI π²/L²))``
  (Woinowsky-Krieger 1950 for T = 0, Kirchhoff–Carrier for a string); for a
  cantilever (one end held, one free) the inextensible cantilever law
  ``ω/ω₀ = 1 + 0.0194 (a/L)²`` (a the tip amplitude; single-mode Galerkin of the
  Crespo da Silva–Glynn equations: curvature hardening less inertia softening); with
  both ends free ``(A/L)²``, an upper bound;
* **space** — the signed error of each discrete partial, by Richardson extrapolation of
  the linear models at N, 2N and 4N with the observed order (about 2.5 with segment
  lumping, 2 with point lumping): ``e_N = (f_N − f_2N) 2^p/(2^p − 1)``;
* **time** — each scheme's signed frequency warping at its step: explicit leapfrog
  ``+(ωΔt)²/24`` (sharp), (2,2) Padé ``−(ωΔt)⁴/720`` (flat), exact modal 0.

Space and time errors of a partial add with their signs (the discrete beam is flat, the
leapfrog sharp: on the steel bar at N = 32 and K = 9 they are −0.84 and +0.29 cents at
4.3 kHz, and the render measures −0.56). A plan is kept when every partial's total stays
within 80 % of the tolerance; among the meshes, schemes and oversamplings that fit, the
cheapest by an operation-count estimate is returned, with the reasons. A scene whose motion
stays in the x–z plane (a bar struck along z) is planned as the same scene turned 90°
about the beam's axis (:func:`turn_about_axis`): the planar scheme works in x–y, and
every pickup reads the same signal in the turned scene.
"""
from __future__ import annotations

import dataclasses
import functools
import math
from dataclasses import dataclass, field

import numpy as np

from .._memo import memoised
from ..errors import InstabilityError, ParameterError
from ..audio.excitation import Force, Hammer, Pluck, Strike
from ..model.linear import linear_model, model_settings
from ..model.loads import node_weights
from . import fold_level as _fold_level
from .fold_level import heard_fold_oversample
from .rigid import excitation_load_map
from .scene import Scene
from ..schemes import FILTERED_SCHEMES, PLANAR_TWINS, SCHEMES
from ..schemes import filtered as _filtered
from ..schemes.filtered import FILTER_BETA_RANGE, fold_free_oversample, signed_warp

ELEMENT_LADDER = (8, 12, 16, 24, 32, 48, 64, 96, 128)
#: ω/ω₀ − 1 per (a/L)² of a cantilever's first mode, a its tip amplitude (docs/theory.md §12.2).
CANTILEVER_HARDENING = 0.0194

#: Above this estimated nonlinear shift (cents) the partials glide audibly and the
#: small-amplitude error estimates no longer describe them (a caveat in the reasons).
GLIDE_CENTS = 100.0

#: Relative cost of one node-step (lgvi = 1, about 40 M node-steps/s on one core), from
#: benchmarks/bench_lgvi.py, bench_planar.py and bench_intrinsic.py (README "Speed");
#: lgvi-filtered: its bare step over lgvi's on the same beam, processor time, one run
#: (1.83, 1.86, 1.85 at N = 32, 48, 88; docs/performance.md §9); lgvi-planar-filtered
#: and lgvi-planar likewise, in one run (0.94, 0.81, 0.85, 0.84, 0.85 and 0.37, 0.45, 0.38,
#: 0.37, 0.37 at N = 32, 32, 48, 88, 64; the banded solve is most of the filtered step;
#: lgvi-planar was 0.5 before that run, which would rank a voice's filtered K = 8 below
#: its planar K = 15, measured 37 % slower):
#: ``PYTHONPATH=. python3 benchmarks/bench_realtime.py --schemes none --costs``.
NODE_STEP_COST = {"lgvi": 1.0, "lgvi-planar": 0.4, "intrinsic": 15.0, "modal": 0.4, "modal-leapfrog": 0.4,
                  "lgvi-filtered": 1.85, "lgvi-planar-filtered": 0.85}

def cents(ratio: float) -> float:
    return 1200.0 * math.log2(ratio)


@dataclass
class Plan:
    """The chosen model and why.

    Attributes
    ----------
    scene : Scene
        The input scene with the planned elements, scheme and oversampling.
    model, scheme : str
    elements, oversample : int
    planar : bool
    errors_cents : dict
        ``{"nonlinearity", "space", "time", "total"}`` of the chosen plan: the largest
        |error| of the partials, and of their signed sum.
    node_steps_per_s : float
        Work per second of audio (node-steps, or modes × steps).
    reasons : list of str
    filter_beta : float or None
        ``"lgvi-filtered"``'s planned filter coefficient β (docs/theory.md §15.7; also
        ``scene.render.filter_beta``), None for another scheme.
    rotation : ndarray (3, 3) or None
        Where ``scene`` is the input turned about x (a quarter turn, :func:`turn_about_axis`,
        or onto its excitations' plane, :func:`rotate_about_axis`), that turn (new
        direction = R · old): directions given later (a live strike) must be turned too.
    turned : bool
        ``rotation is not None``.
    """

    scene: Scene
    model: str
    scheme: str
    elements: int
    oversample: int
    planar: bool
    errors_cents: dict
    node_steps_per_s: float
    reasons: list[str] = field(default_factory=list)
    rotation: np.ndarray | None = None
    filter_beta: float | None = None

    @property
    def turned(self) -> bool:
        """``scene`` is the input turned about x (see ``rotation``)."""
        return self.rotation is not None


#: The quarter turn about e1 taking z to y, ``(x, y, z) → (x, z, −y)`` (new = R · old).
QUARTER_TURN = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]])
AXISYMMETRIC = ("circle", "tube")


def rotate_vector(rotation: np.ndarray, d) -> tuple[float, float, float]:
    """``R d`` as a tuple of floats (−0.0 written as 0.0)."""
    return tuple(float(x) + 0.0 for x in rotation @ np.asarray(d, float))


def turn_vector(d) -> tuple[float, float, float]:
    """``R d`` for ``R`` the quarter turn :data:`QUARTER_TURN`: ``(x, y, z) → (x, z, −y)``."""
    return rotate_vector(QUARTER_TURN, d)


def turn_about_axis(scene: Scene) -> Scene:
    """The scene turned a quarter turn about the beam's axis e1, taking z to y.

    Everything turns together, so the physics, and every pickup's signal, are the same:
    spatial directions map ``(x, y, z) → (x, z, −y)``; the material frame's e2, e3
    become −e3′, e2′, so the section's principal axes swap (a rectangle's width and
    thickness), the rest curvature ``(κ1, κ2, κ3) → (κ1, κ3, −κ2)``, and a pickup on a
    material axis ``e2``/``e3`` moves to ``e3``/``e2`` (the axis −e3′ is read as e3′,
    which only a motion out of the turned plane could tell apart).
    """
    beam = scene.beam
    sec = beam.section
    if sec.shape == "rectangle":
        sec = dataclasses.replace(sec, width_m=sec.thickness_m, thickness_m=sec.width_m)
    k1, k2, k3 = beam.curvature_per_m
    beam = dataclasses.replace(beam, section=sec, curvature_per_m=(k1, k3, -k2 + 0.0))
    excitations = tuple(dataclasses.replace(e, direction=turn_vector(e.direction)) for e in scene.excitations)
    axes = {"e1": "e1", "e2": "e3", "e3": "e2"}
    pickups = tuple(
        dataclasses.replace(p, direction=axes[p.direction] if isinstance(p.direction, str) else turn_vector(p.direction))
        for p in scene.pickups
    )
    return dataclasses.replace(scene, beam=beam, excitations=excitations, pickups=pickups)


def rotate_about_axis(scene: Scene, rotation: np.ndarray) -> Scene | None:
    """The scene of a straight beam with an axisymmetric section (circle, tube) turned
    about its axis e1 by ``rotation`` (3×3, new direction = R · old): a symmetry of the
    beam, so the physics and every spatial pickup's signal are the same. None where a
    rotation is not a symmetry (another section, a rest curvature) or cannot be written
    (a pickup on the material axis e2 or e3)."""
    beam = scene.beam
    if beam.section.shape not in AXISYMMETRIC or any(beam.curvature_per_m):
        return None
    if any(isinstance(p.direction, str) and p.direction != "e1" for p in scene.pickups):
        return None

    excitations = tuple(dataclasses.replace(e, direction=rotate_vector(rotation, e.direction)) for e in scene.excitations)
    pickups = tuple(p if isinstance(p.direction, str) else dataclasses.replace(p, direction=rotate_vector(rotation, p.direction))
                    for p in scene.pickups)  # fmt: skip
    return dataclasses.replace(scene, excitations=excitations, pickups=pickups)


def excitation_plane_rotation(scene: Scene) -> np.ndarray | None:
    """The rotation about x taking the one plane through the axis that every excitation
    lies in onto x–y (its direction's (y, z) part onto +y), or None if they span no
    single plane or none leaves the axis."""
    from ..schemes.planar import PLANAR_TOL

    yz = [np.asarray(e.direction, float)[1:] for e in scene.excitations]
    yz = [v for v in yz if np.hypot(*v) > PLANAR_TOL]
    if not yz:
        return None
    c, s = yz[0] / np.hypot(*yz[0])
    if any(abs(v[0] * s - v[1] * c) > PLANAR_TOL * np.hypot(*v) for v in yz):
        return None  # not one plane
    return np.array([[1.0, 0.0, 0.0], [0.0, c, s], [0.0, -s, c]])


def planar_frame(scene: Scene, allow_turn: bool = True, pick=None) -> tuple[Scene, np.ndarray | None] | None:
    """The scene rendered by ``"lgvi-planar"`` and the rotation ``R`` (3×3, new
    direction = R · old) that took it there, or None: as it is if it moves in the x–y
    plane (R is None); else turned a quarter turn (:func:`turn_about_axis`) if it moves in
    the x–z plane; else, for an axisymmetric straight beam, turned about its axis onto
    the plane of its excitations (:func:`rotate_about_axis`).

    Only for ``render.model = "nonlinear"`` with no scheme chosen: the planar scheme is
    the explicit scheme on the plane, bit for bit in x–y, to round-off once turned (every
    pickup reads the same signal). A :class:`~reissner_audio.Synth`, and so
    :func:`~reissner_audio.render`, runs it at the 3D scheme's step until a live event
    leaves the plane. ``pick``: :func:`nonlinear_choice`'s; ``"lgvi-planar-filtered"`` is
    rendered at its K and β (docs/theory.md §15.9), else ``"lgvi-planar"``.
    """
    if scene.render.model != "nonlinear" or scene.render.scheme is not None:
        return None
    planar, rotation, _ = _in_plane(scene, allow_turn)
    if planar is None:
        return None
    render = dataclasses.replace(planar.render, scheme="lgvi-planar")
    if pick is not None and pick[0] == "lgvi-planar-filtered":
        beta = render.filter_beta if pick[2] is None else pick[2]
        render = dataclasses.replace(render, scheme=pick[0], oversample=pick[1], filter_beta=beta)
    return dataclasses.replace(planar, render=render), rotation


def _in_plane(scene: Scene, allow_turn: bool = True) -> tuple[Scene | None, np.ndarray | None, str]:
    """``(the scene moved into x–y, R or None if unmoved, why)`` by the first of
    :func:`planar_frame`'s three ways that works, else ``(None, None, why not)``."""
    if "lgvi-planar" not in SCHEMES:
        return None, None, "no planar scheme"
    if any(e.surface_offset_m != (0.0, 0.0) for e in scene.excitations) or any(
        p.surface_offset_m != (0.0, 0.0) for p in scene.pickups
    ):  # fmt: skip
        return None, None, "an excitation or a pickup off the axis (surface_offset_m) twists the beam out of any plane"
    is_planar = SCHEMES["lgvi-planar"].is_planar
    ok, why = is_planar(scene)
    if ok or not allow_turn:
        return (scene if ok else None), None, why
    turned = turn_about_axis(scene)
    if is_planar(turned)[0]:
        return turned, QUARTER_TURN, "every excitation in the x–z plane: planned turned 90° about x (z → y)"
    rotation = excitation_plane_rotation(scene)
    rotated = None if rotation is None else rotate_about_axis(scene, rotation)
    if rotated is not None and is_planar(rotated)[0]:
        angle = math.degrees(math.atan2(-rotation[2, 1], rotation[1, 1]))
        return rotated, rotation, (f"an axisymmetric beam, every excitation in one plane through its axis: planned turned "
                                   f"{angle:.4g}° about x onto x–y")  # fmt: skip
    return None, None, why


def planar_equivalent(scene: Scene, allow_turn: bool = True) -> Scene | None:
    """The scene of :func:`planar_frame` (the one ``"lgvi-planar"`` renders), or None."""
    frame = planar_frame(scene, allow_turn)
    return None if frame is None else frame[0]


def excitation_amplitude_m(scene: Scene) -> float:
    """Estimated peak transverse displacement (m) of the lowest modes from the scene's
    excitations, by the linearised model (impulses into mass-normalised modes)."""
    return _excitation_peaks(scene)[0]


def excitation_rotation_rad(scene: Scene) -> float:
    """Estimated peak section rotation (rad) of the elastic modes from the scene's
    excitations, the same estimate as :func:`excitation_amplitude_m` read on the
    rotations (docs/theory.md §15.6)."""
    return _excitation_peaks(scene)[1]


def _excitation_peaks(scene: Scene) -> tuple[float, float]:
    """``(displacement m, rotation rad)``: the peaks, summed over the excitations."""
    beam = scene.beam
    lm = linear_model(beam)
    w, Phi = lm.modes(2 * math.pi * 0.5 * scene.render.sample_rate_hz)  # the audible ones
    Phi = Phi.reshape(beam.nodes, 6, -1)
    elastic = w > 1e-6 * lm.omega_max
    shape = np.abs(Phi[:, 3:, :]).max(axis=(0, 1)), np.abs(Phi[:, :3, :]).max(axis=(0, 1))
    total = np.zeros(2)
    for e in scene.excitations:
        nodes, wts = node_weights(beam, min(e.position_m, beam.length_m))
        d = np.asarray(e.direction)
        phi_e = sum(wt * (d @ Phi[j, 3:]) for j, wt in zip(nodes, wts))  # (modes,)
        if isinstance(e, Pluck):  # the ramp overshoots the static pull on the lowest mode it moves
            moved = np.flatnonzero(elastic & (np.abs(phi_e) > 1e-3 * np.abs(phi_e[elastic]).max(initial=0.0)))
            a = e.displacement_m * (pluck_overshoot(w[moved[0]] * e.duration_s) if moved.size else 1.0)
            total += (a, a * shape[1][moved[0]] / shape[0][moved[0]] if moved.size else 0.0)
            continue
        if isinstance(e, Strike):
            impulse = e.impulse_ns
        elif isinstance(e, Hammer):
            impulse = 2.0 * e.mass_kg * e.speed_m_s  # an elastic bounce: the upper bound
        elif isinstance(e, Force):
            impulse = 0.0 if e.live else float(np.sum(np.abs(e.samples)) / e.signal_rate_hz)
        else:
            continue
        amp = np.abs(phi_e[elastic]) * impulse / w[elastic]
        total += [float((amp * s[elastic]).max(initial=0.0)) for s in shape]
    return float(total[0]), float(total[1])


#: ``(V/V_Δt − 1) θ²`` after the pilot above which one ``"lgvi-filtered"`` step is too long
#: for the scene's amplitude (docs/theory.md §15.6): measured, the steel bar struck twice
#: across has 8.8e-3 at 300× (blows up at 0.77 s) and 1.0e-3 at 100× (bounded).
FILTERED_STIFF_BOUND = 2e-3
#: Most substeps :func:`filtered_oversample` adds (a factor on the given K).
FILTERED_MAX_SUBSTEPS = 16
#: The pilot runs the scene's excitations and this long after (s), at most :data:`FILTERED_PILOT_MAX_S` in all.
FILTERED_PILOT_AFTER_S = 5e-3
FILTERED_PILOT_MAX_S = 0.1
#: How many times the pilot reads ``V/V_Δt`` over those last :data:`FILTERED_PILOT_AFTER_S`.
FILTERED_PILOT_SAMPLES = 10


def _pilot_key(scene: Scene, oversample: int, sample_rate_hz: float | None = None, filter_beta: float | None = None,
               scheme: str = "lgvi-filtered", fold_free: bool = False):
    """What :func:`filtered_oversample` reads: the beam, the excitations, the rates, the
    filter, the scheme piloted, the pickups (the folds' heard level, §15.12) and the pilot's settings
    (its code is in the memo's key, ``_memo``)."""
    settings = (FILTERED_STIFF_BOUND, _filtered.FOLD_FLOOR_HZ, FILTERED_MAX_SUBSTEPS, FILTERED_PILOT_AFTER_S, FILTERED_PILOT_MAX_S,
                FILTERED_PILOT_SAMPLES, _fold_level.FOLD_AUDIBLE_DB, _fold_level.FOLD_HEARD_WINDOW_S)  # fmt: skip
    return (scene.beam, scene.excitations, scene.pickups, scene.render.sample_rate_hz, oversample, sample_rate_hz, filter_beta,
            scheme, bool(fold_free), settings, model_settings())  # fmt: skip


@memoised("filtered-oversample", key=_pilot_key)  # a pilot run per process and call before
def filtered_oversample(scene: Scene, oversample: int, sample_rate_hz: float | None = None,
                        filter_beta: float | None = None, scheme: str = "lgvi-filtered", fold_free: bool = False) -> int:
    """The oversampling at which ``"lgvi-filtered"`` renders ``scene``: the smallest K of the
    ladder ``K · 2^j``, then halfway back to the last refused (below :data:`FILTERED_MAX_SUBSTEPS`
    × ``oversample``), whose pilot keeps the stiff modes quiet (docs/theory.md §15.6), ``K`` the larger of ``oversample`` and, if
    ``fold_free`` (a planned K), the K at which no mode above Nyquist folds into the audible
    band louder than ``FOLD_AUDIBLE_DB`` (§15.12, :func:`.fold_level.heard_fold_oversample`).

    The filter softens the stiff (axial, shear, grid-scale) modes by ``φ ≪ 1``; an
    impulsive load or the geometric coupling of a large motion puts strain into them
    that, at large amplitude, feeds back (resonantly: they alias to low frequencies)
    and detunes or destabilises the motion. The pilot runs the scene's own excitations
    (and :data:`FILTERED_PILOT_AFTER_S` after) at the step, and the step is kept when
    ``(V/V_Δt − 1) θ² ≤`` :data:`FILTERED_STIFF_BOUND`, with ``V/V_Δt`` the physical over the
    filtered elastic energy, its mean over those last milliseconds (:meth:`FilteredLieGroupScheme.hidden_potential_ratio`)
    and ``θ`` the estimated peak rotation (:func:`excitation_rotation_rad`); a pilot that blows up halves the step. Without excitations (or at ``θ = 0``) it is
    ``oversample``. ``filter_beta``: the pilot's filter (None: the shipped 1/12); ``scheme``: the pilot's.
    """
    fs = scene.render.sample_rate_hz if sample_rate_hz is None else float(sample_rate_hz)
    theta = excitation_rotation_rad(scene)
    k_most = FILTERED_MAX_SUBSTEPS * int(oversample)  # the pilot's bound: the caller's K's, whatever the folds
    starts = [int(oversample)]  # the pilots' first K (the heard folds'; the fold-free one's, §15.12)
    if fold_free:
        w_max = linear_model(scene.beam).omega_max_of((2, 3, 4) if scheme in PLANAR_TWINS else None)
        k_free = fold_free_oversample(w_max, fs, filter_beta, k_max=k_most)  # (bounded as the pilot)
        heard = heard_fold_oversample(scene, oversample, k_free, fs, filter_beta, scheme)
        starts = [heard] + ([k_free] if k_free > heard else [])
    if not scene.excitations or theta == 0.0:
        return starts[0]
    keeps = functools.cache(lambda k_try: _pilot_keeps(scene, k_try, fs, filter_beta, scheme, theta))  # a pilot per K
    k = _pilot_ladder(keeps, starts[0], k_most)
    if len(starts) > 1 and starts[1] < k < k_most:  # the fold-free K's may end lower (3, 6 against 2, 4, 8)
        k = min(k, _pilot_ladder(keeps, starts[1], k_most))
    return k


def _pilot_ladder(keeps, k: int, k_most: int) -> int:
    """From ``k``: doubled until ``keeps(k)`` (below ``k_most``), then once halfway back to the last refused K."""
    refused = k  # (none refused yet: mid is k)
    while k < k_most and not keeps(k):
        refused, k = k, 2 * k
    mid = (refused + k) // 2
    return mid if refused < mid < k and keeps(mid) else k


def _pilot_keeps(scene: Scene, k: int, fs: float, filter_beta, scheme: str, theta: float, peak=None) -> bool:
    """One pilot at ``k`` steps per sample (``peak``: the filter's, §15.14): no blow-up and ``(V/V_Δt − 1) θ² ≤ FILTERED_STIFF_BOUND``."""
    end = min(max(e.end_s for e in scene.excitations), FILTERED_PILOT_MAX_S - FILTERED_PILOT_AFTER_S)
    loads, dt = scene.loads, 1.0 / (k * fs)
    pilot = SCHEMES[scheme](scene.beam, dt, check_stability=False, filter_beta=filter_beta, filter_peak=peak)  # (checked by the caller's)
    pilot.set_loads(excitation_load_map(scene.beam, loads))
    pilot.set_hammers(scene.hammers)
    # the excitations, then FILTERED_PILOT_SAMPLES looks at the hidden strain (their mean: it swings)
    marks = np.round((end + FILTERED_PILOT_AFTER_S * np.arange(FILTERED_PILOT_SAMPLES + 1) / FILTERED_PILOT_SAMPLES) / dt)
    signals = np.zeros((max(len(loads), 1), int(marks[-1])))
    for i, e in enumerate(loads):
        e.fill(0, dt, signals[i])
    ratios = []
    try:
        done = 0
        for m in marks[1:].astype(int):
            pilot.advance(m - done, signals[:, done:m])
            done = m
            ratios.append(pilot.hidden_potential_ratio())
    except InstabilityError:
        return False
    return (float(np.mean(ratios)) - 1.0) * theta * theta <= FILTERED_STIFF_BOUND


def pluck_overshoot(omega_t: float) -> float:
    """Amplitude after release over the static pull, for an oscillator ``ω`` pulled by a
    half-cosine ramp to a static force over ``T`` and let go (``omega_t = ωT``).

    ``x'' + ω² x = ω² (1 − cos Ωt)/2``, ``Ω = π/T``, from rest: ``x = ½ − ½ c cos Ωt +
    (c − 1)/2 · cos ωt`` with ``c = ω²/(ω² − Ω²)``; after ``T`` it swings about 0 with
    amplitude ``√(x(T)² + (x'(T)/ω)²)``: 1 for a slow pull, more for one of about a
    period (the ruler's 0.05 s at 20 Hz: 1.32), towards 0 for a pull much shorter than
    a period (``ωT = π`` is a removable singularity).
    """
    wt = float(omega_t)
    if abs(wt - math.pi) < 1e-6:
        wt = math.pi + 1e-6
    c = wt * wt / (wt * wt - math.pi**2)
    x = 0.5 + 0.5 * c + 0.5 * (c - 1.0) * math.cos(wt)
    v = -0.5 * (c - 1.0) * math.sin(wt)
    return math.hypot(x, v)


def nonlinear_shift_cents(scene: Scene, amplitude_m: float) -> float:
    """First-order pitch shift (cents) of the fundamental at this amplitude (module doc)."""
    beam = scene.beam
    held = beam.boundary.left != "free" and beam.boundary.right != "free"
    if (beam.boundary.left == "free") != (beam.boundary.right == "free"):  # a cantilever
        return cents(1 + CANTILEVER_HARDENING * (amplitude_m / beam.length_m) ** 2)
    if held:
        E, A = beam.material.young_pa, beam.section.area_m2
        EI = E * min(beam.section.second_moments_m4)
        L, T = beam.length_m, beam.boundary.tension_n
        eps_a2 = E * A * math.pi**2 * amplitude_m**2 / (4 * L * L * (T + EI * math.pi**2 / L**2))
        return cents(1 + 0.375 * eps_a2)
    return cents(1 + (amplitude_m / beam.length_m) ** 2)


@memoised("band-partials", key=lambda beam, band_hz, inplane=False: (beam, band_hz, inplane, model_settings()))
def _band_partials(beam, band_hz: float, inplane: bool = False) -> np.ndarray:
    """The linear partials below ``band_hz`` (Hz); ``inplane``: only those of the x–y
    plane (:func:`~reissner_audio.schemes.planar.inplane_modes`), all that a planar
    scene excites and hears."""
    if inplane:
        from ..schemes.planar import inplane_modes

        f = inplane_modes(beam, 2 * math.pi * band_hz)[0] / (2 * math.pi)
    else:
        f = linear_model(beam).modes(2 * math.pi * band_hz)[0] / (2 * math.pi)
    return f[(f > 1e-3) & (f < band_hz)]


#: Largest mesh whose linear model the Richardson estimate builds (4N ≤ this).
RICHARDSON_MAX_ELEMENTS = 256


def space_errors_cents(beam, band_hz: float, inplane: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """Frequencies (Hz) of the discrete partials below ``band_hz`` (``inplane``: of the
    x–y plane only) and their signed errors (cents) against the converged mesh, by
    Richardson extrapolation (module doc); the order p is observed from N, 2N, 4N
    (clamped to [1.5, 6]), or taken as 2 where 4N would exceed
    :data:`RICHARDSON_MAX_ELEMENTS`."""
    n = beam.elements
    f1 = _band_partials(beam, band_hz, inplane)
    f2 = _band_partials(dataclasses.replace(beam, elements=2 * n), band_hz, inplane)
    m = min(len(f1), len(f2))
    f1, f2 = f1[:m], f2[:m]
    p = np.full(m, 2.0)
    if 4 * n <= RICHARDSON_MAX_ELEMENTS:
        f4 = _band_partials(dataclasses.replace(beam, elements=4 * n), band_hz, inplane)
        k = min(m, len(f4))
        d12, d24 = np.abs(f1[:k] - f2[:k]), np.abs(f2[:k] - f4[:k])
        with np.errstate(divide="ignore", invalid="ignore"):
            p[:k] = np.clip(np.log2(d12 / d24), 1.5, 6.0)
        p[~np.isfinite(p)] = 2.0
    g = 2.0**p
    err_hz = (f1 - f2) * g / (g - 1.0)
    return f1, 1200.0 * np.log2(f1 / (f1 - err_hz))


#: Signed frequency warping of each scheme's time map: cents as a function of ωΔt.
SIGNED_WARP = {
    "lgvi": lambda z: 1200 * np.log2(1 + z * z / 24),
    "lgvi-planar": lambda z: 1200 * np.log2(1 + z * z / 24),
    "modal-leapfrog": lambda z: 1200 * np.log2(1 + z * z / 24),
    "intrinsic": lambda z: 1200 * np.log2(1 - z**4 / 720),
    "modal": lambda z: 0.0 * z,
    "lgvi-filtered": lambda z: 1200 * np.log1p(signed_warp(z)) / math.log(2),
}
SIGNED_WARP["lgvi-planar-filtered"] = SIGNED_WARP["lgvi-filtered"]


def filtered_warp_cents(z, filter_beta: float | None = None) -> np.ndarray:
    """``"lgvi-filtered"``'s signed warping (cents) at ``z = ωΔt`` with the filter of
    ``filter_beta`` (None: the shipped 1/12, :data:`SIGNED_WARP`)."""
    return 1200 * np.log1p(signed_warp(z, filter_beta)) / math.log(2)


@memoised("best-filter-beta", as_tuple=True)  # (a warm render then imports no scipy.optimize: 0.2-0.4 s)
def best_filter_beta(z: np.ndarray, other_cents: np.ndarray) -> tuple[float, float]:
    """``(β, worst)``: the ``filter_beta`` in its range minimising the worst ``|other_cents + warp(β)|``
    over the partials at ``z = ωΔt`` (their space error and a missed shift in ``other_cents``), and that
    worst (cents; docs/theory.md §15.7). Each partial's warp falls with β, so the worst is unimodal: a
    coarse grid, then a bounded scalar search in the grid cell around its least."""
    from scipy.optimize import minimize_scalar

    def worst(beta: float) -> float:
        return float(np.abs(other_cents + filtered_warp_cents(z, beta)).max(initial=0.0))

    grid = np.linspace(*FILTER_BETA_RANGE, 31)
    values = [worst(b) for b in grid]
    i = int(np.argmin(values))
    lo, hi = grid[max(i - 1, 0)], grid[min(i + 1, len(grid) - 1)]
    res = minimize_scalar(worst, bounds=(lo, hi), method="bounded", options={"xatol": 1e-6})
    return (float(res.x), float(res.fun)) if res.fun < values[i] else (float(grid[i]), float(values[i]))


def _filtered_oversample_for(filter_beta: float | None, search: bool, fs: float, w_band: np.ndarray,
                             other_cents: np.ndarray, budget_cents: float) -> tuple[int | None, float | None]:
    """``(K, β)`` of ``"lgvi-filtered"``: the smallest K at which its partials' worst
    ``|other_cents + warp|`` is within ``budget_cents``, with the β of
    :func:`best_filter_beta` at that K if ``search``, else ``filter_beta`` (None: the
    shipped 1/12); ``(None, None)`` if no
    K up to 4096 does (:func:`_oversample_for`)."""
    k = 1
    while True:
        z = w_band / (k * fs)
        if search:
            beta, worst = best_filter_beta(z, other_cents)
        else:
            beta, worst = filter_beta, float(np.abs(other_cents + filtered_warp_cents(z, filter_beta)).max(initial=0.0))
        if worst <= budget_cents:
            return k, beta
        if k > 4096 or np.abs(filtered_warp_cents(z)).max(initial=0.0) < 1e-3 * budget_cents:
            return None, None
        k = k + 1 if k < 64 else 2 * k


def plan(
    scene: Scene, tolerance_cents: float = 1.0, band_hz: float | None = None, max_elements: int = 128,
    allow_linear: bool = True, schemes: tuple[str, ...] | None = None,
) -> Plan:  # fmt: skip
    """Cheapest model of ``scene`` whose partials below ``band_hz`` stay within
    ``tolerance_cents`` of the converged nonlinear model (module docstring).

    Parameters
    ----------
    scene : Scene
    tolerance_cents : float
        Pitch budget (cents), > 0, for each partial's space + time (+ missed
        nonlinearity) error, with a 20 % margin for the estimates.
    band_hz : float, optional
        Highest partial that matters (Hz); default ``min(5 kHz, 0.45 fs)``.
    max_elements : int
        Largest mesh considered.
    allow_linear : bool
        False: a nonlinear scheme even where the linear model would meet the tolerance.
    schemes : tuple of str, optional
        Only these schemes are candidates (default all; an instrument's voice takes
        those it can hand to its linear model).

    Returns
    -------
    Plan
    """
    if isinstance(tolerance_cents, bool) or not isinstance(tolerance_cents, (int, float)) or not tolerance_cents > 0:
        raise ParameterError("tolerance_cents", tolerance_cents, "a positive number of cents")
    fs = scene.render.sample_rate_hz
    band = scene.render.tolerance_band_hz if band_hz is None else float(band_hz)
    if not 0 < band <= 0.5 * fs:
        raise ParameterError("band_hz", band_hz, f"a frequency in (0, {0.5 * fs:g}] Hz")
    reasons = []
    amp = excitation_amplitude_m(scene)
    nl = nonlinear_shift_cents(scene, amp)
    linear_ok = nl < 0.5 * tolerance_cents
    reasons.append(
        f"estimated amplitude {amp:.3g} m: the nonlinearity shifts the fundamental by about {nl:.3g} cents "
        + ("(below half the tolerance: a linear model will do)" if linear_ok else "(the nonlinear model is needed)")
    )
    if nl > GLIDE_CENTS:
        reasons.append(
            "the partials glide at this amplitude: the space and time errors below are those of the small-amplitude "
            "partials; the mesh and step errors of the gliding response are not estimated (README, the planner)"
        )
    moved, rotation, why = _in_plane(scene)
    planar = moved is not None
    turned = moved if rotation is not None else None
    reasons.append(("planar: " if planar else "not planar: ") + why)
    candidates = ["modal"] if linear_ok and allow_linear else []
    candidates += [s for s in ("lgvi-planar", "lgvi-planar-filtered", "lgvi", "lgvi-filtered", "intrinsic")
                   if s in SCHEMES and (s not in PLANAR_TWINS or planar)]  # fmt: skip
    candidates = [s for s in candidates if schemes is None or s in schemes]
    candidates = [s for s in candidates if _steps(s, scene.beam)]  # a scheme steps its charts only
    budget = 0.8 * tolerance_cents
    # a planar scene excites and hears only the partials of its plane (x–y once turned)
    plane_beam = moved.beam if planar else None
    # β is planned on the mesh for both filtered schemes (§12.5; a planar scene: the planar one, §15.9)
    search_beta = scene.render.filter_beta == "auto"
    piloted = {}  # elements → (K for the pitch, K after the filtered schemes' pilot)
    # where the linear model will do, it is planned first: a step-filtered scheme whose β
    # offsets a coarse mesh can be cheaper on paper, but a quiet scene needs no more (§12.5)
    best = None
    for names in (["modal"], candidates) if "modal" in candidates else (candidates,):
        if best is not None:
            break
        for n in ELEMENT_LADDER:
            if n > max_elements:
                break
            beam = dataclasses.replace(scene.beam, elements=n)
            if planar:
                f_band, space = space_errors_cents(dataclasses.replace(plane_beam, elements=n), band, inplane=True)
            else:
                f_band, space = space_errors_cents(beam, band)
            w_band = 2 * math.pi * f_band
            for name in names:
                cls = SCHEMES[name]
                bias = nl if not cls.nonlinear else 0.0  # a linear model misses a hardening shift
                # the planar scheme steps the turned beam: its in-plane modes set the limit
                own = dataclasses.replace(turned.beam, elements=n) if name in PLANAR_TWINS and turned is not None else beam
                beta = None
                if name in FILTERED_SCHEMES:  # K and the filter's β together (§15.7)
                    k, beta = _filtered_oversample_for(scene.render.filter_beta_value, search_beta, fs, w_band, space + bias, budget)
                else:
                    k = _oversample_for(cls, name, own, fs, w_band, space + bias, budget)
                if k is None:
                    continue
                cost, errors = _costed(name, beam, k, fs, f_band, space, bias, beta)
                if name in FILTERED_SCHEMES and (best is None or cost < best[0]):  # the amplitude's substeps
                    k_pitch = k
                    k = filtered_oversample(dataclasses.replace(moved if name in PLANAR_TWINS else scene, beam=own), k, fs, beta, name,
                                            fold_free=True)
                    piloted[n] = (k_pitch, k)
                    if k != k_pitch and search_beta:
                        beta = best_filter_beta(w_band / (k * fs), space + bias)[0]
                    cost, errors = _costed(name, beam, k, fs, f_band, space, bias, beta)
                    if errors["total"] > budget:
                        continue
                if best is None or cost < best[0]:
                    best = (cost, name, n, k, errors, beta)
            if np.abs(space).max(initial=0.0) < 0.25 * tolerance_cents:
                break  # finer meshes only cost more
    fallback = best is None
    if fallback:  # the finest mesh allowed, its cheapest scheme at its own step
        best = _fallback(scene, candidates, beam, f_band, space, nl, fs, turned)
    cost, name, n_pick, k, errors, beta = best
    model = "nonlinear" if SCHEMES[name].nonlinear else "linear"
    reasons.append(
        f"{n_pick} elements: the {'in-plane ' if planar else ''}partials below {band:g} Hz are within "
        f"{errors['space']:.3g} cents of the converged mesh"
    )
    if fallback:
        reasons.append(
            f"no mesh up to max_elements = {max_elements} meets {tolerance_cents:g} cents: scheme {name!r} at "
            f"its own oversampling {k} leaves {errors['total']:.3g} cents at worst"
        )
    else:
        reasons.append(
            f"scheme {name!r} at oversampling {k} (time warping {errors['time']:.3g} cents; with the mesh's error, "
            f"{errors['total']:.3g} cents at worst, within 80 % of the tolerance) is the cheapest"
        )
    if name in FILTERED_SCHEMES:
        reasons.append(f"{name}'s filter β = {beta if beta is not None else 1 / 12:.4g} (docs/theory.md §15.7)")
    if name in FILTERED_SCHEMES and piloted.get(n_pick, (k, k))[0] < k:
        reasons.append(f"{name}'s pilot of the excitations asks for K = {k} (the stiff modes it softens would "
                       f"hold strain at K = {piloted[n_pick][0]}: docs/theory.md §15.6)")
    base = turned if (name in PLANAR_TWINS and turned is not None) else scene
    keep = scene.render.scheme_options if name == scene.render.scheme else ()  # options belong to one scheme
    render = dataclasses.replace(scene.render, model=model, scheme=name, oversample=k, scheme_options=keep,
                                 filter_beta=scene.render.filter_beta if beta is None else beta)
    planned = dataclasses.replace(base, beam=dataclasses.replace(base.beam, elements=n_pick), render=render)
    return Plan(
        scene=planned, model=model, scheme=name, elements=n_pick, oversample=k, planar=name in PLANAR_TWINS,
        errors_cents=errors, node_steps_per_s=cost, reasons=reasons, rotation=rotation if base is turned else None,
        filter_beta=beta,
    )  # fmt: skip


#: The schemes ``render.model = "nonlinear"`` picks from when none is given, in order of
#: preference where the costs tie (docs/theory.md §12.7).
NONLINEAR_DEFAULTS = ("lgvi-planar", "lgvi-planar-filtered", "lgvi", "lgvi-filtered")
#: Most K :func:`nonlinear_scheme` tries for ``"lgvi-filtered"``'s pitch before the pilot.
FILTERED_MAX_ACCURACY_K = 4
#: Largest mesh on which :func:`nonlinear_scheme` weighs the schemes (its filter and the
#: Richardson mesh 2N are dense); a finer one keeps ``"lgvi-planar"``/``"lgvi"``.
DEFAULT_CHOICE_MAX_ELEMENTS = 128


def nonlinear_scheme(scene: Scene, schemes: tuple[str, ...] | None = None) -> tuple[str, int]:
    """``(scheme, K)`` of :func:`nonlinear_choice` (without the filter's β)."""
    choice = nonlinear_choice(scene, schemes)
    return None if choice is None else choice[:2]


def nonlinear_choice(scene: Scene, schemes: tuple[str, ...] | None = None) -> tuple[str, int, float | None]:
    """``(scheme, K)`` that a nonlinear scene without a chosen scheme renders with: on its
    own mesh, the cheapest (:data:`NODE_STEP_COST` × nodes × K) of ``"lgvi-planar"`` and
    ``"lgvi-planar-filtered"`` (planar scenes; the first at the 3D step it may move into),
    ``"lgvi"`` and ``"lgvi-filtered"`` whose partials below ``min(5 kHz, 0.45 fs)`` stay
    within 80 % of ``render.tolerance_cents`` (mesh + time warping, as :func:`plan`); where
    none does, ``"lgvi-planar"`` or ``"lgvi"`` as before, and so with a given
    ``render.oversample`` (a K is the explicit schemes': a study that doubles it keeps its
    scheme). ``schemes``: the candidates, a subset of :data:`NONLINEAR_DEFAULTS` (default all).
    The step-filtered schemes are weighed with ``render.filter_beta``; ``"auto"``: the β of
    :func:`best_filter_beta` on this mesh (§15.7), returned third (else None), and their K
    raised by the amplitude pilot (:func:`filtered_oversample`, on the plane for the planar one)."""
    fs = scene.render.sample_rate_hz
    band = scene.render.tolerance_band_hz
    moved, rotation, _ = _in_plane(scene)
    as_lgvi = dataclasses.replace(scene, render=dataclasses.replace(scene.render, scheme="lgvi"))
    k_lgvi = as_lgvi.oversampling()[0]
    if scene.beam.elements > DEFAULT_CHOICE_MAX_ELEMENTS:
        return ("lgvi-planar" if moved is not None and (schemes is None or "lgvi-planar" in schemes) else "lgvi"), k_lgvi
    if moved is not None:
        f_band, space = space_errors_cents(moved.beam, band, inplane=True)
    else:
        f_band, space = space_errors_cents(scene.beam, band)
    budget = 0.8 * scene.render.tolerance_cents
    given = scene.render.oversample != "auto"
    if given:
        schemes = tuple(n for n in (schemes or NONLINEAR_DEFAULTS) if n not in FILTERED_SCHEMES)
    best, status_quo = None, None
    beta = scene.render.filter_beta_value  # the scene's (or its plan's) filter; "auto": 1/12
    search_beta = scene.render.filter_beta == "auto"
    for name in NONLINEAR_DEFAULTS:
        if name not in SCHEMES or (name in PLANAR_TWINS and moved is None) or (schemes is not None and name not in schemes):
            continue
        if not _steps(name, scene.beam):
            continue
        filtered = name in FILTERED_SCHEMES
        ks = range(1, FILTERED_MAX_ACCURACY_K + 1) if filtered else [k_lgvi]
        b = None
        for k in ks:
            if filtered:
                b = best_filter_beta(2 * math.pi * f_band / (k * fs), space)[0] if search_beta else beta
            cost, errors = _costed(name, scene.beam, k, fs, f_band, space, 0.0, b)
            if errors["total"] <= budget:
                break
        status_quo = status_quo or (name, k)
        if errors["total"] > budget or (best is not None and cost >= best[0]):
            continue
        if filtered:  # the pilot runs the scene as that scheme steps it (in the x–y plane: moved)
            k_pitch, k = k, filtered_oversample(moved if name in PLANAR_TWINS else scene, k, fs, b, name, fold_free=True)
            if k != k_pitch and search_beta:  # the pilot's substeps: β again at that step
                b = best_filter_beta(2 * math.pi * f_band / (k * fs), space)[0]
            cost, errors = _costed(name, scene.beam, k, fs, f_band, space, 0.0, b)
            if errors["total"] > budget or (best is not None and cost >= best[0]):
                continue
        best = (cost, name, k, b if filtered and search_beta else None)
    if best is not None:
        return best[1:]
    return None if status_quo is None else (*status_quo, None)


def _steps(name: str, beam) -> bool:
    """Whether scheme ``name`` steps ``beam``: its strain chart, and for a step-filtered
    scheme no pretension (its geometric stiffness is not filtered: the strings are
    unstable at one step per sample, docs/theory.md §15.9)."""
    return beam.strain_map in SCHEMES[name].strain_maps and not (name in FILTERED_SCHEMES and beam.boundary.tension_n != 0.0)


def _min_oversample(cls, beam, fs: float) -> int:
    """The scheme's own K: its fixed ``auto_oversample``, or the fewest substeps within
    0.8 of its stability limit."""
    k = cls.auto_oversample or 1
    limit = getattr(cls, "stability_limit_s", None)
    if limit is not None:
        k = max(k, math.ceil(1.0 / (0.8 * limit(beam) * fs) - 1e-9))
    return k


def _costed(name: str, beam, k: int, fs: float, f_band: np.ndarray, space: np.ndarray, bias: float,
            filter_beta: float | None = None) -> tuple[float, dict]:
    """Work per audio second (node-steps, or modes × steps, weighted by
    :data:`NODE_STEP_COST`) of scheme ``name`` on ``beam`` at oversampling ``k``, and its
    errors (cents): the missed nonlinearity ``bias``, the largest |space| and |time
    warping| error and the largest |sum| over the partials ``f_band`` (``filter_beta``:
    ``"lgvi-filtered"``'s filter, None the shipped one)."""
    cls = SCHEMES[name]
    z = 2 * math.pi * f_band / (k * fs)
    warp = filtered_warp_cents(z, filter_beta) if name in FILTERED_SCHEMES else SIGNED_WARP.get(name, lambda z: 0.0 * z)(z)
    units = beam.nodes if cls.nonlinear else len(_band_partials(beam, 0.45 * k * fs)) / 3.0
    cost = NODE_STEP_COST.get(name, 1.0) * units * k * fs
    return cost, {
        "nonlinearity": bias, "space": float(np.abs(space).max(initial=0.0)),
        "time": float(np.abs(warp).max(initial=0.0)), "total": float(np.abs(space + warp + bias).max(initial=0.0)),
    }  # fmt: skip


def _fallback(scene, candidates, beam, f_band, space, nl, fs, turned):
    """``(cost, scheme, elements, K, errors, None)`` of the cheapest scheme at its own default
    oversampling on ``beam`` (used when nothing meets the tolerance)."""
    out = None
    for name in candidates:
        cls = SCHEMES[name]
        own = dataclasses.replace(turned.beam, elements=beam.elements) if name in PLANAR_TWINS and turned is not None else beam
        k = _min_oversample(cls, own, fs)
        cost, errors = _costed(name, beam, k, fs, f_band, space, nl if not cls.nonlinear else 0.0)
        if out is None or cost < out[0]:
            out = (cost, name, beam.elements, k, errors, None)
    return out


def _oversample_for(cls, name: str, beam, fs: float, w_band: np.ndarray, other_cents: np.ndarray, budget_cents: float) -> int | None:
    """Smallest K meeting the scheme's stability limit with every partial's signed time
    warping plus ``other_cents`` (its space error, a linear model's missed shift) within
    ``budget_cents``; None if no K up to 4096 does."""
    k = _min_oversample(cls, beam, fs)
    warp = SIGNED_WARP.get(name, lambda z: 0.0 * z)
    while True:
        w = warp(w_band / (k * fs))
        if np.abs(other_cents + w).max(initial=0.0) <= budget_cents:
            return k
        if k > 4096 or np.abs(w).max(initial=0.0) < 1e-3 * budget_cents:
            return None  # a finer step no longer changes the total: the mesh's error is too large
        k = k + 1 if k < 64 else 2 * k
