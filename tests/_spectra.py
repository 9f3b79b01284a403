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


def unpartnered_peaks(x: np.ndarray, ref: np.ndarray, fs: float, exact_hz: np.ndarray, floor_db: float,
                      cents: float = 5.0, f_max: float = 20000.0) -> list[tuple[float, float]]:
    """``(Hz, dB re the loudest)`` of the peaks of ``x`` below ``f_max`` within ``floor_db``
    of its loudest that have no peak of ``ref`` (searched 20 dB deeper) and no ``exact_hz``
    within ``cents`` (Blackman–Harris spectra, ``studies.analysis.spectrum_peaks_db``)."""
    from reissner_audio.studies.analysis import spectrum_peaks_db

    f, lv = spectrum_peaks_db(x, fs, fmin_hz=20.0, fmax_hz=f_max, floor_db=floor_db)
    fr, _ = spectrum_peaks_db(ref, fs, fmin_hz=20.0, fmax_hz=f_max, floor_db=floor_db - 20.0)
    partners = np.concatenate([fr, np.asarray(exact_hz, dtype=float)])

    def near(v: float) -> bool:
        return partners.size > 0 and float(np.min(np.abs(1200 * np.log2(v / partners)))) <= cents

    return [(float(v), float(l)) for v, l in zip(f, lv) if not near(v)]
