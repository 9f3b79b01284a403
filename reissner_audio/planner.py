"""Model no more than a scene needs: pick the cheapest model that meets a pitch tolerance.

:func:`plan` estimates, from closed forms and the linearised model, three pitch errors
of a candidate (all in cents, for the partials below ``band_hz``):

* **neglected nonlinearity** — the amplitude-dependent shift of the fundamental that a
  linear model would miss: ``(3/8) ε A²`` (Duffing, first order) with the stretching
  coefficient of a beam held at both ends ``ε = EA π² / (4 L² (T + EI π²/L²))``
  (Woinowsky-Krieger 1950 for T = 0, Kirchhoff–Carrier for a string), or
  ``(A/L)²`` (curvature and inertia nonlinearity) when an end is free;
* **space** — the O(h²) error of the discrete partials, estimated by comparing the
  linear models at N and 2N (Richardson: ``(4/3)|f_N − f_2N|``);
* **time** — the scheme's frequency warping at the step: explicit leapfrog
  ``(ωΔt)²/24``, Crank–Nicolson ``(ωΔt)²/12``, (2,2) Padé ``(ωΔt)⁴/720``, exact modal 0.

Among the registered schemes it keeps those whose errors fit the tolerance and returns
the cheapest by an operation-count estimate, with the reasons. A scene whose motion
stays in the x–z plane (a bar struck along z) is planned as the same scene turned 90°
about the beam's axis (:func:`turn_about_axis`): the planar scheme works in x–y, and
every pickup reads the same signal in the turned scene.
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field

import numpy as np

from .errors import ParameterError
from .excitation import Force, Hammer, Pluck, Strike
from .linear import linear_model
from .loads import node_weights
from .scene import Scene
from .schemes import SCHEMES

ELEMENT_LADDER = (8, 12, 16, 24, 32, 48, 64, 96, 128)

#: Relative cost of one node-step (lgvi = 1, about 40 M node-steps/s on one core), from
#: benchmarks/bench_lgvi.py, bench_planar.py and bench_intrinsic.py (README "Speed").
NODE_STEP_COST = {"lgvi": 1.0, "lgvi-planar": 0.5, "intrinsic": 15.0, "modal": 0.4, "modal-leapfrog": 0.4}

#: Frequency warping of each scheme's time map: cents as a function of ωΔt.
WARP = {
    "lgvi": lambda z: 1200 * math.log2(1 + z * z / 24),
    "lgvi-planar": lambda z: 1200 * math.log2(1 + z * z / 24),
    "modal-leapfrog": lambda z: 1200 * math.log2(1 + z * z / 24),
    "intrinsic": lambda z: 1200 * abs(math.log2(1 - z**4 / 720)),
    "modal": lambda z: 0.0,
}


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
        ``{"nonlinearity": …, "space": …, "time": …}`` of the chosen plan.
    node_steps_per_s : float
        Work per second of audio (node-steps, or modes × steps).
    reasons : list of str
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


def _turn_vector(d) -> tuple[float, float, float]:
    """``R d`` for ``R`` the quarter turn about e1 taking z to y: ``(x, y, z) → (x, z, −y)``."""
    return (float(d[0]), float(d[2]), -float(d[1]) + 0.0)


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
    excitations = tuple(dataclasses.replace(e, direction=_turn_vector(e.direction)) for e in scene.excitations)
    axes = {"e1": "e1", "e2": "e3", "e3": "e2"}
    pickups = tuple(
        dataclasses.replace(p, direction=axes[p.direction] if isinstance(p.direction, str) else _turn_vector(p.direction))
        for p in scene.pickups
    )
    return dataclasses.replace(scene, beam=beam, excitations=excitations, pickups=pickups)


def excitation_amplitude_m(scene: Scene) -> float:
    """Estimated peak transverse displacement (m) of the lowest modes from the scene's
    excitations, by the linearised model (impulses into mass-normalised modes)."""
    beam = scene.beam
    lm = linear_model(beam)
    w, Phi = lm.angular_frequencies, lm.mode_shapes.reshape(beam.nodes, 6, -1)
    elastic = w > 1e-6 * w.max()
    total = 0.0
    for e in scene.excitations:
        if isinstance(e, Pluck):
            total += e.displacement_m
            continue
        if isinstance(e, Strike):
            impulse = e.impulse_ns
        elif isinstance(e, Hammer):
            impulse = 2.0 * e.mass_kg * e.speed_m_s  # an elastic bounce: the upper bound
        elif isinstance(e, Force):
            impulse = 0.0 if e.live else float(np.sum(np.abs(e.samples)) / e.signal_rate_hz)
        else:
            continue
        nodes, wts = node_weights(beam, min(e.position_m, beam.length_m))
        d = np.asarray(e.direction)
        phi_e = sum(wt * (d @ Phi[j, 3:]) for j, wt in zip(nodes, wts))  # (modes,)
        amp = np.abs(phi_e[elastic]) * impulse / w[elastic]
        peak = amp * np.abs(Phi[:, 3:, elastic]).max(axis=(0, 1))
        total += float(peak.max(initial=0.0))
    return total


def nonlinear_shift_cents(scene: Scene, amplitude_m: float) -> float:
    """First-order pitch shift (cents) of the fundamental at this amplitude (module doc)."""
    beam = scene.beam
    held = beam.boundary.left != "free" and beam.boundary.right != "free"
    if held:
        E, A = beam.material.young_pa, beam.section.area_m2
        EI = E * min(beam.section.second_moments_m4)
        L, T = beam.length_m, beam.boundary.tension_n
        eps_a2 = E * A * math.pi**2 * amplitude_m**2 / (4 * L * L * (T + EI * math.pi**2 / L**2))
        return cents(1 + 0.375 * eps_a2)
    return cents(1 + (amplitude_m / beam.length_m) ** 2)


def _band_partials(beam, band_hz: float) -> np.ndarray:
    f = linear_model(beam).frequencies_hz
    return f[(f > 1e-3) & (f < band_hz)]


def space_error_cents(beam, band_hz: float) -> float:
    """Richardson estimate of the discrete partials' error below ``band_hz`` (cents)."""
    fine = dataclasses.replace(beam, elements=2 * beam.elements)
    a, b = _band_partials(beam, band_hz), _band_partials(fine, band_hz)
    n = min(len(a), len(b))
    if n == 0:
        return 0.0
    err = np.abs(np.log2(a[:n] / b[:n])) * 1200 * 4.0 / 3.0
    return float(err.max())


def plan(
    scene: Scene, tolerance_cents: float = 1.0, band_hz: float | None = None, max_elements: int = 128,
    allow_linear: bool = True,
) -> Plan:  # fmt: skip
    """Cheapest model of ``scene`` whose partials below ``band_hz`` stay within
    ``tolerance_cents`` of the converged nonlinear model (module docstring).

    Parameters
    ----------
    scene : Scene
    tolerance_cents : float
        Pitch budget (cents), > 0; split between space and time errors.
    band_hz : float, optional
        Highest partial that matters (Hz); default ``min(5 kHz, 0.45 fs)``.
    max_elements : int
        Largest mesh considered.
    allow_linear : bool
        False: a nonlinear scheme even where the linear model would meet the tolerance.

    Returns
    -------
    Plan
    """
    if isinstance(tolerance_cents, bool) or not isinstance(tolerance_cents, (int, float)) or not tolerance_cents > 0:
        raise ParameterError("tolerance_cents", tolerance_cents, "a positive number of cents")
    fs = scene.render.sample_rate_hz
    band = min(5000.0, 0.45 * fs) if band_hz is None else float(band_hz)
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
    # elements: the smallest mesh whose spatial error fits half the budget
    n_pick, space = None, math.inf
    for n in ELEMENT_LADDER:
        if n > max_elements:
            break
        space = space_error_cents(dataclasses.replace(scene.beam, elements=n), band)
        if space < 0.5 * tolerance_cents:
            n_pick = n
            break
    if n_pick is None:
        n_pick = min(max_elements, ELEMENT_LADDER[-1])
        reasons.append(f"{n_pick} elements (the most allowed) leave a spatial error of {space:.3g} cents below {band:g} Hz")
    else:
        reasons.append(f"{n_pick} elements keep the partials below {band:g} Hz within {space:.3g} cents of the converged mesh")
    beam = dataclasses.replace(scene.beam, elements=n_pick)
    planar = False
    if "lgvi-planar" in SCHEMES:
        is_planar = SCHEMES["lgvi-planar"].is_planar
        planar, why = is_planar(dataclasses.replace(scene, beam=beam))
        if not planar:
            turned = turn_about_axis(dataclasses.replace(scene, beam=beam))
            if is_planar(turned)[0]:
                planar, why = True, "every excitation and pickup in the x–z plane: planned turned 90° about x (z → y)"
                scene, beam = turned, turned.beam
        reasons.append(("planar: " if planar else "not planar: ") + why)
    candidates = ["modal"] if linear_ok and allow_linear else []
    candidates += [s for s in ("lgvi-planar", "lgvi", "intrinsic") if s in SCHEMES and (s != "lgvi-planar" or planar)]
    w_band = 2 * math.pi * band
    best = None
    for name in candidates:
        cls = SCHEMES[name]
        k = _oversample_for(cls, name, beam, fs, w_band, 0.5 * tolerance_cents)
        if k is None:
            continue
        dt = 1.0 / (k * fs)
        t_err = WARP.get(name, lambda z: 0.0)(w_band * dt)
        units = beam.nodes if cls.nonlinear else len(_band_partials(beam, 0.45 * k * fs)) / 3.0
        cost = NODE_STEP_COST.get(name, 1.0) * units * k * fs
        if best is None or cost < best[0]:
            best = (cost, name, k, t_err)
    if best is None:
        raise ParameterError("tolerance_cents", tolerance_cents, "a tolerance some registered scheme can meet")
    cost, name, k, t_err = best
    model = "nonlinear" if SCHEMES[name].nonlinear else "linear"
    reasons.append(f"scheme {name!r} at oversampling {k} (time warping {t_err:.3g} cents at {band:g} Hz) is the cheapest")
    render = dataclasses.replace(scene.render, model=model, scheme=name, oversample=k)
    planned = dataclasses.replace(scene, beam=beam, render=render)
    return Plan(
        scene=planned, model=model, scheme=name, elements=n_pick, oversample=k, planar=name == "lgvi-planar",
        errors_cents={"nonlinearity": 0.0 if SCHEMES[name].nonlinear else nl, "space": space, "time": t_err},
        node_steps_per_s=cost, reasons=reasons,
    )  # fmt: skip


def _oversample_for(cls, name: str, beam, fs: float, w_band: float, budget_cents: float) -> int | None:
    """Smallest K meeting the scheme's stability limit and the time-warping budget."""
    k = cls.auto_oversample or 1
    limit = getattr(cls, "stability_limit_s", None)
    if limit is not None:
        k = max(k, math.ceil(1.0 / (0.8 * limit(beam) * fs) - 1e-9))
    warp = WARP.get(name, lambda z: 0.0)
    while warp(w_band / (k * fs)) > budget_cents:
        k += 1
        if k > 4096:
            return None
    return k


def auto_scene(scene: Scene, tolerance_cents: float = 1.0) -> Scene:
    """The planned scene for ``render.model = "auto"``."""
    return plan(scene, tolerance_cents).scene

