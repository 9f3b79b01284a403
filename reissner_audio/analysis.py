"""Signal analysis for partials: peak picking and precise frequency fits (numpy/scipy).

Examples
--------
>>> import numpy as np
>>> t = np.arange(4000) / 48000.0
>>> x = np.sin(2 * np.pi * 440.0 * t)
>>> round(float(fit_sinusoids(t, x, [438.0])[0][0]), 6)
440.0
"""
from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import scipy.optimize
import scipy.signal


def _design(t: np.ndarray, f: np.ndarray, decay: np.ndarray | None) -> np.ndarray:
    cols = [np.ones_like(t), t]  # offset and drift (rigid-body motion)
    for k, fk in enumerate(f):
        env = np.exp(-decay[k] * t) if decay is not None else 1.0
        cols += [env * np.cos(2 * np.pi * fk * t), env * np.sin(2 * np.pi * fk * t)]
    return np.stack(cols, axis=1)


def fit_sinusoids(
    t_s: np.ndarray, x: np.ndarray, f_guess_hz: Sequence[float], damped: bool = False
) -> tuple[np.ndarray, np.ndarray]:
    """Least-squares frequencies of a sum of sinusoids (variable projection).

    Fits ``x(t) ≈ c0 + c1 t + Σ_k e^{−γ_k t}(a_k cos 2πf_k t + b_k sin 2πf_k t)``; the
    amplitudes are solved linearly for each trial set of frequencies (and decays).

    Parameters
    ----------
    t_s : ndarray (n,)
        Sample times (s).
    x : ndarray (n,)
        Signal.
    f_guess_hz : sequence of float
        Starting frequencies (Hz), e.g. from :func:`spectral_peaks`; each must be
        within about a spectral bin (1/duration) of the truth.
    damped : bool
        Also fit a decay rate γ_k (1/s) per partial.

    Returns
    -------
    freqs_hz : ndarray (K,)
    amplitudes : ndarray (K,)
        Initial amplitude of each partial (units of ``x``).
    """
    t = np.asarray(t_s, float) - float(t_s[0])
    x = np.asarray(x, float)
    f0 = np.asarray(f_guess_hz, float)
    K = len(f0)
    scale = np.std(x) or 1.0

    def residual(p):
        f = f0 + p[:K]
        g = p[K:] if damped else None
        A = _design(t, f, g)
        coef, *_ = np.linalg.lstsq(A, x / scale, rcond=None)
        return A @ coef - x / scale

    p0 = np.zeros(2 * K if damped else K)
    sol = scipy.optimize.least_squares(residual, p0, xtol=1e-15, ftol=1e-15, gtol=1e-15, method="lm")
    f = f0 + sol.x[:K]
    A = _design(t, f, sol.x[K:] if damped else None)
    coef, *_ = np.linalg.lstsq(A, x, rcond=None)
    amp = np.hypot(coef[2::2], coef[3::2])
    return f, amp


def spectral_peaks(x: np.ndarray, fs_hz: float, n_peaks: int, fmin_hz: float = 1.0, rel_height: float = 1e-4) -> np.ndarray:
    """Frequencies (Hz) of the ``n_peaks`` strongest spectral peaks, ascending.

    Hann-windowed, zero-padded FFT with parabolic interpolation of the log magnitude.
    """
    x = np.asarray(x, float) - np.mean(x)
    n = len(x)
    nfft = 1 << int(np.ceil(np.log2(8 * n)))
    X = np.abs(np.fft.rfft(x * np.hanning(n), nfft))
    f = np.fft.rfftfreq(nfft, 1.0 / fs_hz)
    idx, props = scipy.signal.find_peaks(X, height=X.max() * rel_height)
    idx = idx[f[idx] >= fmin_hz]
    idx = idx[np.argsort(X[idx])[::-1][:n_peaks]]
    out = []
    for i in idx:
        if 0 < i < len(X) - 1:
            a, b, c = np.log(X[i - 1 : i + 2] + 1e-300)
            d = 0.5 * (a - c) / (a - 2 * b + c)
        else:
            d = 0.0
        out.append(f[i] + d * (f[1] - f[0]))
    return np.sort(np.array(out))
