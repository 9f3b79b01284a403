"""Fundamental estimates shared by ``sample-rates`` and ``long-runs``: spectral guesses, an analysis rate, a damped fit."""
from __future__ import annotations

import math

import numpy as np


def _peaks_with_levels(x: np.ndarray, fs: float, fmin: float, n: int = 10) -> tuple[np.ndarray, np.ndarray]:
    from ..studies.analysis import spectral_peaks

    f = spectral_peaks(x, fs, n, fmin_hz=fmin, rel_height=1e-4)
    t = np.arange(len(x)) / fs
    xm = (x - x.mean()) * np.hanning(len(x))
    mags = np.array([abs(np.dot(xm, np.exp(-2j * np.pi * fk * t))) for fk in f])
    return f, mags


def _guesses(x: np.ndarray, fs: float, fmin: float, n: int = 5, rel_db: float = -30.0, floor_db: float = -40.0,
             near: float | None = None) -> list[float]:
    """The fundamental (lowest peak within ``rel_db`` of the strongest) first, then the
    strongest other peaks, ``n`` in all (fitted together, against leakage)."""
    f, m = _peaks_with_levels(x, fs, fmin, n=12)
    if not f.size:
        return []
    keep = m >= m.max() * 10 ** (rel_db / 20)
    f0 = float(f[keep].min())
    if near is not None:  # the same partial as in another window
        f0 = float(f[np.argmin(np.abs(f - near))])
    others = [float(fk) for fk, mk in sorted(zip(f, m), key=lambda p: -p[1])
              if abs(fk - f0) > 1e-9 and mk >= m.max() * 10 ** (floor_db / 20) and fk < 0.4 * fs]
    sep = 4.5 * fs / len(x)  # Hann sidelobes sit 2.5 and 3.5 bins off a partial
    chosen = [f0]
    for fk in others:
        if len(chosen) == n:
            break
        if all(abs(fk - c) > sep for c in chosen):
            chosen.append(fk)
    return chosen


def _analysis_rate(x: np.ndarray, fs: float, f_low: float) -> tuple[np.ndarray, float]:
    """``x`` (the whole render, one channel) resampled for fitting to ``20 f_low``
    rounded up to a multiple of 1 kHz (at least 4 kHz): partials up to ~9 f_low stay, the
    fit gets cheap. The rate depends on ``f_low`` only, not on ``fs``, so every sample
    rate is fitted on the same partials through the same filter (with a rate-dependent
    decimation, a gliding partial's fit differed by up to 10 cents between 22.05 and
    48 kHz). ``resample_poly`` is linear-phase with its delay removed, so times and
    frequencies are kept."""
    import fractions

    import scipy.signal

    target = 1000.0 * math.ceil(max(4000.0, 20.0 * f_low) / 1000.0)
    if target >= fs:
        return x, fs
    r = fractions.Fraction(int(round(target)), int(round(fs)))
    return scipy.signal.resample_poly(x, r.numerator, r.denominator), fs * r.numerator / r.denominator


def _fit_first(t: np.ndarray, x: np.ndarray, guesses: list[float]) -> tuple[float, float]:
    from ..studies.analysis import fit_sinusoids

    f, a = fit_sinusoids(t, x, guesses, damped=True)
    return float(f[0]), float(a[0])
