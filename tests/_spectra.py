"""Spectral peak measurement and the hand-off criteria shared by the voice tests
(test_instrument, test_synth_auto, test_kc_voice)."""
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


def glide_difference_cents(a: np.ndarray, b: np.ndarray, fs: float, lo: float, hi: float, window: int = 2048,
                           hop: int = 512, rel_db: float = 40.0) -> float:
    """The largest difference (cents) between a gliding partial of ``a`` and of the reference
    ``b`` (1-D), window by window: ``b``'s partial is the largest peak in [lo, hi] in the
    first window, then followed within ±6 % from window to window, ``a``'s looked for within
    ±2 % of it; windows where it is more than ``rel_db`` below ``b``'s largest peak are left out."""
    n = 1 << 16

    def spectrum(x, s):
        return np.log(np.abs(np.fft.rfft(x[s : s + window] * np.hanning(window), n)) + 1e-300)

    def peak(X, f_lo, f_hi):
        df = fs / n
        i0, i1 = max(int(f_lo / df), 1), min(int(f_hi / df) + 1, len(X) - 1)
        i = i0 + int(np.argmax(X[i0:i1]))
        return (i + 0.5 * (X[i - 1] - X[i + 1]) / (X[i - 1] - 2 * X[i] + X[i + 1])) * df, X[i]

    worst, f = 0.0, None
    for s in range(0, len(b) - window, hop):
        Xb = spectrum(b, s)
        f, level = peak(Xb, lo, hi) if f is None else peak(Xb, 0.94 * f, 1.06 * f)
        if level < Xb.max() - rel_db / 20 * np.log(10):
            continue
        fb, _ = peak(Xb, 0.98 * f, 1.02 * f)
        fa, _ = peak(spectrum(a, s), 0.98 * f, 1.02 * f)
        worst, f = max(worst, abs(1200 * np.log2(fa / fb))), fb
    return worst


def assert_inaudible(a: np.ndarray, b: np.ndarray, fs: float, tail_from: int, switches, channel: int = 0) -> None:
    """Issue 15's three criteria of hand-offs: ``a`` (the switching voice, finite) against
    ``b`` (the voice kept nonlinear): their difference from frame ``tail_from`` on below
    −60 dB of ``b``'s peak; every partial below 5 kHz within 1 cent (``channel``); no step
    at a hand-off (the frames ``switches``) larger than the signal's own sample-to-sample
    change over the 200 frames before it."""
    assert np.isfinite(a).all()
    peak = np.abs(b).max()
    assert 20 * np.log10(np.abs(a - b)[tail_from:].max() / peak) < -60
    errors = partial_errors_cents(a[:, channel], b[:, channel], fs)
    assert errors and max(abs(e) for e in errors) < 1.0
    step = np.abs(np.diff(a, axis=0))
    for s in switches:
        assert step[s - 1 : s + 1].max() <= step[s - 200 : s - 1].max()
