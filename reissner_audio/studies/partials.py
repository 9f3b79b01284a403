"""Partials of a ringing render, the one estimator of the studies: measured
(:func:`measure_partials`), matched against reference partials (:func:`match_partials`,
cents) and the spectral error against a reference render (:func:`spectral_error_db`)."""
from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import scipy.signal

from . import analysis

__all__ = ["FIT_MAX_PARTIALS", "Partials", "measure_partials", "match_partials", "spectral_error_db"]

#: Most partials refined by the joint least-squares fit; more are measured by the
#: interpolated spectral peaks alone (8× zero-padded Hann, a few hundredths of a bin).
FIT_MAX_PARTIALS = 6


@dataclass(frozen=True)
class Partials:
    """Partials measured from a render.

    Attributes
    ----------
    freqs_hz : tuple of float
        Frequencies (Hz), ascending.
    levels : tuple of float
        Initial amplitude of each (pickup units).
    """

    freqs_hz: tuple[float, ...]
    levels: tuple[float, ...]


def measure_partials(x: np.ndarray, fs_hz: float, band_hz: float, n_max: int = 16, rel_height: float = 1e-3,
                     guesses_hz: Sequence[float] | None = None) -> Partials:  # fmt: skip
    """Frequencies of the partials of a ringing signal below ``band_hz``.

    The one estimator of both studies: the strongest peaks of a Hann-windowed spectrum
    (:func:`reissner_audio.studies.analysis.spectral_peaks`, ``rel_height`` of the largest),
    refined together by a least-squares fit of damped sinusoids
    (:func:`reissner_audio.studies.analysis.fit_sinusoids`) when there are at most
    :data:`FIT_MAX_PARTIALS` of them (the peaks alone otherwise).

    Parameters
    ----------
    x : ndarray (n,)
        Signal (pickup units).
    fs_hz : float
        Its sample rate (Hz).
    band_hz : float
        Highest partial kept (Hz).
    n_max : int
        Most partials kept (the strongest).
    rel_height : float
        Weakest peak kept, relative to the strongest (amplitude ratio).
    guesses_hz : sequence of float, optional
        Start the fit here instead of at the spectral peaks.

    Returns
    -------
    Partials
    """
    x = np.asarray(x, float)
    if guesses_hz is None:
        peaks = analysis.spectral_peaks(x, fs_hz, 4 * n_max, fmin_hz=5.0, rel_height=rel_height)
        peaks = peaks[peaks < band_hz]
        if peaks.size > n_max:  # keep the strongest n_max (spectral_peaks sorts by frequency)
            spec = np.abs(np.fft.rfft(x * np.hanning(len(x))))
            level = spec[np.clip(np.round(peaks * len(x) / fs_hz).astype(int), 0, len(spec) - 1)]
            peaks = np.sort(peaks[np.argsort(level)[::-1][:n_max]])
        guesses_hz = peaks
    guesses = np.asarray(guesses_hz, float)
    if guesses.size == 0:
        return Partials((), ())
    if guesses.size > FIT_MAX_PARTIALS:  # a joint fit of many partials costs minutes: the peaks alone
        return Partials(tuple(float(v) for v in np.sort(guesses)), tuple(0.0 for _ in guesses))
    down = max(1, int(fs_hz // (2.5 * max(band_hz, float(guesses.max())))))
    if down > 1:  # the fit's cost grows with the samples: keep ~2.5 × the band (zero-phase FIR)
        x = scipy.signal.resample_poly(x, 1, down)
        fs_hz = fs_hz / down
    t = np.arange(len(x)) / fs_hz
    f, a = guesses, np.zeros(guesses.size)
    for damped in (True, False):  # a damped fit of weak partials can wander off: then undamped, then the peaks
        try:
            with np.errstate(all="ignore"):
                fd, ad = analysis.fit_sinusoids(t, x, guesses, damped=damped)
        except (np.linalg.LinAlgError, ValueError):
            continue
        if np.all(np.isfinite(fd)) and np.all(np.abs(_cents(fd, guesses)) < 600.0):
            f, a = fd, ad
            break
    order = np.argsort(f)
    return Partials(tuple(float(v) for v in f[order]), tuple(float(v) for v in a[order]))


def _cents(f: np.ndarray, ref: np.ndarray) -> np.ndarray:
    with np.errstate(divide="ignore", invalid="ignore"):
        return 1200.0 * np.log2(np.asarray(f, float) / np.asarray(ref, float))


def match_partials(reference_hz: Sequence[float], x: np.ndarray, fs_hz: float, band_hz: float) -> np.ndarray:
    """Pitch error (cents) of the render ``x`` at each reference partial.

    Each reference partial is matched to the nearest (in cents) spectral peak of ``x``;
    the matched peaks are then refined together by the same fit as
    :func:`measure_partials`. A reference partial with no peak at all gives ``inf``.

    Returns
    -------
    ndarray (len(reference_hz),)
        ``1200 log2(f / f_ref)`` (cents).
    """
    ref = np.asarray(reference_hz, float)
    x = np.asarray(x, float)
    if not np.all(np.isfinite(x)) or not np.any(x):
        return np.full(ref.shape, math.inf)
    peaks = analysis.spectral_peaks(x, fs_hz, 8 * max(len(ref), 4), fmin_hz=5.0, rel_height=1e-3)
    peaks = peaks[peaks < min(1.5 * band_hz, 0.5 * fs_hz)]
    if peaks.size == 0:
        return np.full(ref.shape, math.inf)
    idx = np.argmin(np.abs(_cents(peaks[None, :], ref[:, None])), axis=1)
    uniq = np.unique(idx)
    fitted = np.array(measure_partials(x, fs_hz, band_hz, guesses_hz=peaks[uniq]).freqs_hz)
    # the fit keeps the order of its (ascending, distinct) guesses for well-separated peaks
    lookup = dict(zip(uniq.tolist(), fitted.tolist()))
    return _cents(np.array([lookup[i] for i in idx]), ref)


def spectral_error_db(x: np.ndarray, reference: np.ndarray, fs_hz: float, band_hz: float) -> float:
    """Spectral error of ``x`` against ``reference`` below ``band_hz`` (dB).

    :func:`reissner_audio.studies.analysis.difference_db` of the Hann-windowed magnitude
    spectra: ``10 log10(Σ(|X| − |R|)² / Σ|R|²)`` over the bins below ``band_hz``;
    insensitive to phase, −20 dB for a 10 % error in level. Signals of different
    sample rates are compared on the reference's frequency grid (the same duration).
    """
    x, reference = np.asarray(x, float), np.asarray(reference, float)
    if not np.all(np.isfinite(x)):
        return math.inf
    n = min(len(x), len(reference))
    X = np.abs(np.fft.rfft(x[:n] * np.hanning(n)))
    R = np.abs(np.fft.rfft(reference[:n] * np.hanning(n)))
    keep = np.fft.rfftfreq(n, 1.0 / fs_hz) < band_hz
    return float(analysis.difference_db(X[keep], R[keep]))
