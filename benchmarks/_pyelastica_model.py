"""Set-up shared by ``bench_pyelastica.py`` and its test: the reference bar in both codes.

Both codes simulate the lossless free–free bar of the ``steel-bar`` preset, started by
the same transverse (y) velocity field at the nodes, and both are listened to at the
same place (the y displacement of the end node at s = 0). The first bending partials
are measured from that history by one estimator (:func:`measure_partials`) and compared
with exact Timoshenko frequencies computed with each code's own shear coefficient.

Everything here reads the bar from the loaded scene; nothing about either code's
accuracy is hard-coded. ``elastica`` is imported lazily, so the module imports without it.
"""
from __future__ import annotations

import dataclasses
import math
import sys
import time
from pathlib import Path

import numpy as np

import reissner_audio as ra
from reissner_audio.studies.analysis import fit_sinusoids, spectral_peaks

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
from reference_solutions import timoshenko_bending_frequencies  # noqa: E402

#: Peak of the initial transverse velocity (m/s): displacements of a few µm, linear regime.
V_PEAK_M_S = 0.01
#: Width (m) of the Gaussian velocity profile centred on the end s = 0.
V_WIDTH_M = 0.04
#: Rate (Hz) at which both codes' end displacement is sampled for the analysis.
RECORD_RATE_HZ = 12_000.0


# ------------------------------------------------------------------------ the bar


def reference_scene(overrides=None):
    """The ``steel-bar`` scene, lossless, excited and listened to along y (in plane).

    The y direction keeps the motion in the x–y plane, so that the planner may pick
    the planar scheme; a circular section makes y and z equivalent.
    """
    base = {"excitation[0].direction": [0.0, 1.0, 0.0],
            "pickup[0].direction": [0.0, 1.0, 0.0], "pickup[1].direction": [0.0, 1.0, 0.0]}
    scene = ra.load_preset("steel-bar", {**base, **(overrides or {})})
    return dataclasses.replace(scene, beam=dataclasses.replace(scene.beam, losses=None))


def bar_numbers(beam):
    """Length, radius, density, E, G, A, I of a circular ``beam`` (SI units), as a dict."""
    m, s = beam.material, beam.section
    if s.shape != "circle":
        raise ValueError("the PyElastica comparison needs a circular section")
    i2, i3 = s.second_moments_m4
    return {"length_m": beam.length_m, "radius_m": s.radius_m, "density": m.density_kg_m3,
            "young": m.young_pa, "shear_modulus": m.shear_modulus_pa, "poisson": float(m.poisson),
            "area": s.area_m2, "inertia": i3}


def exact_partials_hz(beam, shear_coeff, n=4):
    """Exact free–free Timoshenko bending frequencies (Hz) of ``beam`` with shear
    coefficient ``shear_coeff`` (independent reference in ``tests/``)."""
    b = bar_numbers(beam)
    return np.asarray(timoshenko_bending_frequencies(
        "free-free", n, b["length_m"], b["density"], b["young"], b["shear_modulus"],
        b["area"], b["inertia"], shear_coeff))  # fmt: skip


def initial_velocity_y(s_m, length_m):
    """Transverse velocity (m/s) at nodes ``s_m``: a Gaussian at the end s = 0, less
    the rigid translation and rotation it would carry (lumped masses, half at the ends),
    so that the bar rings about a fixed line."""
    s = np.asarray(s_m, float)
    v = V_PEAK_M_S * np.exp(-((s / V_WIDTH_M) ** 2))
    w = np.ones_like(s)
    w[0] = w[-1] = 0.5
    basis = np.stack([np.ones_like(s), s - 0.5 * length_m], axis=1)
    coef = np.linalg.solve(basis.T @ (w[:, None] * basis), basis.T @ (w * v))
    return v - basis @ coef


# -------------------------------------------------------------------- the estimator


def measure_partials(t_s, x, reference_hz, n_fit=10):
    """Frequencies (Hz) of the partials of ``x(t)`` nearest ``reference_hz``.

    The same estimator for both codes: the ``n_fit`` strongest peaks of a Hann-windowed,
    zero-padded FFT (``spectral_peaks``) seed a least-squares fit of that many sinusoids
    plus offset and drift (``fit_sinusoids``); the fitted partial nearest each
    reference frequency is returned.
    """
    t = np.asarray(t_s, float)
    fs = 1.0 / float(np.median(np.diff(t)))
    guess = spectral_peaks(x, fs, n_fit, fmin_hz=0.3 * float(reference_hz[0]))
    f, _ = fit_sinusoids(t, x, guess)
    return np.array([f[np.argmin(np.abs(np.log(f / r)))] for r in reference_hz])


def cents(f, ref):
    """Pitch errors (cents) of ``f`` against ``ref``."""
    return 1200.0 * np.log2(np.asarray(f, float) / np.asarray(ref, float))


# ----------------------------------------------------------------- PyElastica side


def build_pyelastica(beam, n_elem):
    """A PyElastica simulator of ``beam`` (free–free, undamped) with ``n_elem`` elements.

    Returns
    -------
    sim, rod, stepper
        The finalised ``BaseSystemCollection``, its ``CosseratRod`` along x (initial
        y velocity set by :func:`initial_velocity_y`) and a ``PositionVerlet`` stepper
        with ``step(sim, t, dt) -> t`` (tested with PyElastica 1.0.0).
    """
    import elastica as ea

    mixins = tuple(getattr(ea, m) for m in ("Constraints", "Forcing", "Damping") if hasattr(ea, m))
    # free–free and lossless: no constraint, forcing or damping is added
    sim = type("_Bar", (ea.BaseSystemCollection, *mixins), {})()
    b = bar_numbers(beam)
    args = (n_elem, np.zeros(3), np.array([1.0, 0.0, 0.0]), np.array([0.0, 0.0, 1.0]),
            b["length_m"], b["radius_m"], b["density"])
    kw = {"youngs_modulus": b["young"], "shear_modulus": b["shear_modulus"]}
    try:
        rod = ea.CosseratRod.straight_rod(*args, **kw)
    except TypeError:  # PyElastica < 0.3.2 wants the (Rayleigh) damping nu positionally
        rod = ea.CosseratRod.straight_rod(*args, 0.0, **kw)
    sim.append(rod)
    sim.finalize()
    s = np.linspace(0.0, b["length_m"], n_elem + 1)
    rod.velocity_collection[1, :] = initial_velocity_y(s, b["length_m"])
    return sim, rod, _Stepper(ea, sim)


class _Stepper:
    """``PositionVerlet`` with one call, ``step(sim, t, dt) -> t``, in old and new PyElastica."""

    def __init__(self, ea, sim):
        self._pv = ea.PositionVerlet()
        if hasattr(self._pv, "step"):
            self.step = self._pv.step  # bound directly: no wrapper cost per step
        else:  # older releases: the do_step interface
            from elastica.timestepper import extend_stepper_interface

            self._do, self._stages = extend_stepper_interface(self._pv, sim)

    def step(self, sim, t, dt):
        return self._do(self._pv, self._stages, sim, t, dt)


def pyelastica_shear_coefficient(beam, n_elem=8):
    """The Timoshenko shear coefficient PyElastica applies (read from a built rod)."""
    _, rod, _ = build_pyelastica(beam, n_elem)
    b = bar_numbers(beam)
    return float(rod.shear_matrix[0, 0, 0] / (b["shear_modulus"] * b["area"]))


def pyelastica_is_stable(beam, n_elem, dt_s, n_steps=20_000):
    """Whether ``n_steps`` steps of ``dt_s`` stay bounded (velocities below 100× the
    initial peak, checked every 500 steps)."""
    sim, rod, stepper = build_pyelastica(beam, n_elem)
    limit, t = 100.0 * V_PEAK_M_S, 0.0
    for i in range(n_steps):
        t = stepper.step(sim, t, dt_s)
        if i % 500 == 499 and not np.abs(rod.velocity_collection).max() < limit:
            return False
    return bool(np.abs(rod.velocity_collection).max() < limit)


def pyelastica_stable_dt(beam, n_elem, lo_s=0.1e-6, hi_s=8e-6, iters=7, n_steps=20_000):
    """Largest step (s) found stable by a geometric bisection between ``lo_s`` and
    ``hi_s`` (``iters`` halvings of the log-interval: resolution (hi/lo)^(1/2^iters))."""
    if not pyelastica_is_stable(beam, n_elem, lo_s, n_steps):
        raise RuntimeError(f"PyElastica unstable at n_elem={n_elem}, dt={lo_s} s")
    for _ in range(iters):
        mid = math.sqrt(lo_s * hi_s)
        lo_s, hi_s = (mid, hi_s) if pyelastica_is_stable(beam, n_elem, mid, n_steps) else (lo_s, mid)
    return lo_s


def run_pyelastica(beam, n_elem, dt_s, duration_s, warmup_steps=200):
    """Step PyElastica for ``duration_s``; the y displacement of node 0 is kept every
    ``round(1/(RECORD_RATE_HZ dt))`` steps.

    Returns
    -------
    t_s, y_m : ndarray
        Sample times and end displacement.
    cpu_s, wall_s : float
        CPU and wall-clock time of the stepping loop alone (set-up and a warm-up of
        ``warmup_steps`` on a separate simulator, for the JIT, excluded).
    """
    sim, _, stepper = build_pyelastica(beam, n_elem)  # warm-up: compiles the kernels
    t = 0.0
    for _ in range(warmup_steps):
        t = stepper.step(sim, t, dt_s)
    sim, rod, stepper = build_pyelastica(beam, n_elem)
    every = max(1, round(1.0 / (RECORD_RATE_HZ * dt_s)))
    n_rec = int(round(duration_s / dt_s)) // every
    y = np.empty(n_rec)
    pos = rod.position_collection
    t = np.float64(0.0)
    c0, w0 = time.process_time(), time.perf_counter()
    for k in range(n_rec):
        for _ in range(every):
            t = stepper.step(sim, t, dt_s)
        y[k] = pos[1, 0]
    cpu, wall = time.process_time() - c0, time.perf_counter() - w0
    return (np.arange(1, n_rec + 1) * every * dt_s, y, cpu, wall)


# ---------------------------------------------------------------- reissner_audio side


def run_ours(beam, method, dt_s, duration_s, repeats=1):
    """``reissner_audio.solve`` of ``beam`` with the same initial velocity, node 0 recorded.

    Returns
    -------
    t_s, y_m : ndarray
        End displacement, decimated to about ``RECORD_RATE_HZ`` by taking every k-th step.
    cpu_s, wall_s : float
        The least CPU time and wall time over ``repeats`` calls of ``solve`` (the whole
        call: scheme set-up included); a short untimed call first compiles the kernels.
    """

    def v0(s):
        v = np.zeros((len(s), 6))
        v[:, 4] = initial_velocity_y(s, beam.length_m)  # body velocity V2 = spatial y at rest
        return v

    ra.solve(beam, 50 * dt_s, method, dt_s, initial_velocity=v0, record_nodes=[0])
    cpu, wall = math.inf, math.inf
    for _ in range(repeats):
        c0, w0 = time.process_time(), time.perf_counter()
        sol = ra.solve(beam, duration_s, method, dt_s, initial_velocity=v0, record_nodes=[0])
        cpu, wall = min(cpu, time.process_time() - c0), min(wall, time.perf_counter() - w0)
    if sol.status != 0:
        raise RuntimeError(sol.message)
    every = max(1, round(1.0 / (RECORD_RATE_HZ * dt_s)))
    return sol.t_s[every - 1 :: every], sol.records[every - 1 :: every, 0, 1], cpu, wall
