"""The step of a step-filtered run: the amplitude pilot's K (docs/theory.md §15.6), and fewer
substeps with a lower filter peak where the stretch of a held beam is what refused them
(§15.14).

A pinned strip struck hard stretches: the tension it sets up adds geometric stiffness to its
stiffest (grid-scale) modes, which the filter does not see (it filters the rest stiffness,
§15.5), and lifts them past the leapfrog's limit ``λΔt² < 4`` above the shipped filter's
``max x φ(x) = 3.874``: the pilot blows up. A filter whose peak is lower
(:data:`LOWER_PEAK`, ``filter_peak`` of the filtered schemes: a larger ``c``, the same ``β``)
leaves that room and costs nothing per step; below 5 kHz it moves a partial by ``c (ωΔt)⁴``
terms only. :func:`piloted_step` tries it where the shipped ladder refused a K: the lower
peak's own ladder up to the shipped K, each K kept only when its pilot keeps it, no mode
above Nyquist folds below the audible top at that peak (the fold-free criterion) and the
peak moves no linear partial below :data:`PEAK_BAND_HZ` by more than :data:`PEAK_WARP_SHARE` of
the tolerance.
"""
from __future__ import annotations

import math

import numpy as np

from .._memo import memoised
from ..model.linear import linear_model
from ..schemes import PLANAR_TWINS
from ..schemes.filtered import filter_coefficients, fold_free_oversample, numerical_phase
from .planner import _band_partials, _pilot_key, _pilot_keeps, _pilot_ladder, excitation_rotation_rad, filtered_oversample
from .scene import Scene

#: The lower peak ``max x φ(x)`` tried (the shipped 3.874 leaves 0.126 under 4; measured on
#: the strip's loudest notes: 3.5 keeps half the K, 3.0 and below refuse K = 4 again, §15.14).
LOWER_PEAK = 3.5
#: The band (Hz) and the share of ``render.tolerance_cents`` by which the lower peak may move
#: a linear partial against the shipped plan's step.
PEAK_BAND_HZ, PEAK_WARP_SHARE = 5000.0, 0.1


def piloted_step(scene: Scene, oversample: int, sample_rate_hz: float, filter_beta, scheme: str,
                 fold_free: bool = False, lower_from: int = 0) -> tuple[int, dict]:
    """``(K, options)``: the pilot's K of :func:`~.planner.filtered_oversample` and ``{}``, or,
    with ``lower_from ≥ 1`` and a smaller K kept at :data:`LOWER_PEAK` by that peak's ladder
    from ``lower_from`` (:func:`lower_peak_oversample`; ``oversample`` may be a K the planner's
    pilot chose already), that K and ``{"filter_peak": LOWER_PEAK}`` (the scheme's options)."""
    k = filtered_oversample(scene, oversample, sample_rate_hz, filter_beta, scheme, fold_free=fold_free)
    if lower_from < 1 or k <= lower_from:
        return k, {}
    low = lower_peak_oversample(scene, int(lower_from), k, sample_rate_hz, filter_beta, scheme)
    return (low, {"filter_peak": LOWER_PEAK}) if low else (k, {})  # (0, or a K below the shipped one)


def _peak_key(scene, oversample, k_shipped, sample_rate_hz, filter_beta, scheme):
    return (_pilot_key(scene, oversample, sample_rate_hz, filter_beta, scheme, True), k_shipped,
            LOWER_PEAK, PEAK_BAND_HZ, PEAK_WARP_SHARE, scene.render.tolerance_cents)  # fmt: skip


@memoised("lower-peak-oversample", key=_peak_key)  # pilots at note-on: once per process and scene
def lower_peak_oversample(scene: Scene, oversample: int, k_shipped: int, sample_rate_hz: float, filter_beta,
                          scheme: str) -> int:
    """The K of the pilot's ladder (:func:`~.planner._pilot_ladder`, from ``oversample``, below
    ``k_shipped``) at the filter peak :data:`LOWER_PEAK`, or 0 if none below ``k_shipped`` is
    kept. A K is kept when it is fold-free at that peak (no mode above Nyquist sounds below
    the audible top, ``fold_free_oversample``, whatever the shipped plan's fold rule), the lower
    peak moves none of its linear partials below :data:`PEAK_BAND_HZ` by more than ``PEAK_WARP_SHARE · tolerance``
    (against the shipped peak at that K: the step's own warp is the planner's, smaller at a larger K
    than at the K it planned) and its pilot keeps it (docs/theory.md §15.6, §15.14)."""
    fs, beam = float(sample_rate_hz), scene.beam
    planar = scheme in PLANAR_TWINS
    k_most = int(k_shipped)
    w_max = linear_model(beam).omega_max_of((2, 3, 4) if planar else None)
    start = max(int(oversample), fold_free_oversample(w_max, fs, filter_beta, k_max=k_most, filter_peak=LOWER_PEAK))
    if start >= k_most:
        return 0
    w = 2.0 * math.pi * _band_partials(beam, PEAK_BAND_HZ, planar)
    budget = PEAK_WARP_SHARE * scene.render.tolerance_cents
    theta = excitation_rotation_rad(scene)

    def keeps(k: int) -> bool:  # (the ladder asks each K once)
        if k >= k_most:
            return False
        moved = _warp_cents(w, k, fs, filter_beta, LOWER_PEAK) - _warp_cents(w, k, fs, filter_beta, None)
        if w.size and np.max(np.abs(moved)) > budget:
            return False
        return _pilot_keeps(scene, k, fs, filter_beta, scheme, theta, peak=LOWER_PEAK)

    k = _pilot_ladder(keeps, start, k_most)
    return k if k < k_most else 0  # (below k_most the ladder returns only a K it kept)


def _warp_cents(w_rad_s: np.ndarray, k: int, fs: float, filter_beta, peak) -> np.ndarray:
    """The filtered leapfrog's pitch error (cents) of undamped modes ``w`` at ``k`` steps a sample."""
    beta, c = filter_coefficients(filter_beta, peak)
    z = w_rad_s / (k * fs)
    return 1200.0 * np.log2(numerical_phase(z, beta, c) / z)
