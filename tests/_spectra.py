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
