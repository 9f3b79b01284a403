"""Spectral peak measurement shared by the voice tests (test_instrument, test_synth_auto)."""
from __future__ import annotations

import numpy as np


def peak_hz(x: np.ndarray, lo: float, hi: float, fs: float) -> float:
    """Frequency (Hz) of the largest spectral peak in [lo, hi]: Hann window, zero-padded
    FFT, parabolic interpolation of the log magnitude."""
    n = 1 << 21
    X = np.log(np.abs(np.fft.rfft(x * np.hanning(len(x)), n)) + 1e-300)
    f = np.fft.rfftfreq(n, 1 / fs)
    band = np.flatnonzero((f > lo) & (f < hi))
    i = band[np.argmax(X[band])]
    d = 0.5 * (X[i - 1] - X[i + 1]) / (X[i - 1] - 2 * X[i] + X[i + 1])
    return f[i] + d * (f[1] - f[0])


def partial_errors_cents(a: np.ndarray, b: np.ndarray, fs: float, f_max: float = 5000.0) -> list[float]:
    """Signed error (cents) of each partial of ``a`` below ``f_max`` against the
    reference ``b`` (1-D): the peaks of ``b``'s Hann spectrum within 60 dB of its
    largest, each refined by :func:`peak_hz` in both within ±20 Hz."""
    X = np.abs(np.fft.rfft(b * np.hanning(len(b))))
    f = np.fft.rfftfreq(len(b), 1 / fs)
    peaks = [i for i in range(2, len(f) - 1) if f[i] < f_max and X[i] > X[i - 1] and X[i] >= X[i + 1] and X[i] > 1e-3 * X.max()]
    return [1200 * np.log2(peak_hz(a, f[i] - 20, f[i] + 20, fs) / peak_hz(b, f[i] - 20, f[i] + 20, fs)) for i in peaks]
