"""The three filter designs the audio path needs, in numpy alone: ``scipy.signal`` costs
about a second to import (half of a warm render), for a Kaiser order, one windowed-sinc
low-pass and one biquad. Each is the same sequence of operations as scipy's
(``kaiserord``, ``firwin`` with a Kaiser window, ``butter(2, ..., 'highpass')``), so the
coefficients are bit for bit scipy's (tests/test_reliability_engine.py compares them).
"""
from __future__ import annotations

import math

import numpy as np


def kaiser_beta(a: float) -> float:
    """Kaiser's β for a stop-band attenuation ``a`` (dB)."""
    if a > 50:
        return 0.1102 * (a - 8.7)
    if a > 21:
        return 0.5842 * (a - 21) ** 0.4 + 0.07886 * (a - 21)
    return 0.0


def kaiserord(ripple_db: float, width: float) -> tuple[int, float]:
    """Taps and β of a Kaiser-window FIR: attenuation ``ripple_db`` (dB), transition
    ``width`` (a fraction of the Nyquist frequency). Oppenheim & Schafer's formula."""
    a = abs(ripple_db)
    if a < 8:
        raise ValueError(f"attenuation {a:f} dB is too small for the Kaiser formula")
    beta = kaiser_beta(a)
    numtaps = (a - 7.95) / 2.285 / (np.pi * width) + 1
    return int(math.ceil(numtaps)), beta


def kaiser_lowpass(numtaps: int, cutoff_hz: float, beta: float, fs_hz: float) -> np.ndarray:
    """Windowed-sinc low-pass (Kaiser window β), unit gain at DC: ``firwin(numtaps,
    cutoff_hz, window=("kaiser", beta), fs=fs_hz)``."""
    c = cutoff_hz / float(0.5 * fs_hz)
    alpha = 0.5 * (numtaps - 1)
    m = np.arange(0, numtaps, dtype=np.float64) - alpha
    h = c * np.sinc(c * m)
    h -= 0.0 * np.sinc(0.0 * m)  # the band's left edge, 0 (scipy's operations, kept)
    n = np.arange(0, numtaps, dtype=np.float64)
    a = (numtaps - 1) / 2.0
    h *= np.i0(beta * np.sqrt(1 - ((n - a) / a) ** 2.0)) / np.i0(np.asarray(beta, dtype=np.float64))
    h /= np.sum(h * np.cos(np.pi * m * 0.0))
    return h


def _poly(zeros: np.ndarray) -> np.ndarray:
    a = np.ones((1,), dtype=zeros.dtype)
    one = np.ones_like(zeros[0])
    for zero in zeros:
        a = np.convolve(a, np.stack((one, -zero)), mode="full")
    return np.real(a).copy() if np.iscomplexobj(a) else a


def butter2_highpass(corner_hz: float, fs_hz: float) -> tuple[np.ndarray, np.ndarray]:
    """``(b, a)`` of the 2nd-order Butterworth high-pass: the analog prototype's poles
    ``−exp(±iπ/4)``, pre-warped, inverted about the cut-off, bilinear at fs = 2."""
    wn = np.asarray(corner_hz, dtype=np.float64) / (fs_hz / 2)
    wo = float(2 * 2.0 * np.tan(np.pi * wn / 2.0))
    p = -np.exp(1j * np.pi * np.arange(-1, 2, 2, dtype=np.float64) / 4)
    p_hp = wo / p
    z_hp = np.zeros(2)  # the prototype's zeros at infinity, moved to the origin
    k_hp = 1.0 * np.real(np.prod(-np.zeros(0)) / np.prod(-p))
    z_z = (4.0 + z_hp) / (4.0 - z_hp)
    p_z = (4.0 + p_hp) / (4.0 - p_hp)
    k_z = k_hp * np.real(np.prod(4.0 - z_hp) / np.prod(4.0 - p_hp))
    return np.multiply(np.atleast_1d(np.asarray(k_z, dtype=np.float64)), _poly(z_z)), _poly(p_z)


def highpass_biquad(corner_hz: float, fs_hz: float) -> np.ndarray | None:
    """Biquad ``(b0, b1, b2, a1, a2)`` (``a0 = 1``) of the output's 2nd-order Butterworth
    high-pass at ``corner_hz`` (None if 0: no high-pass)."""
    if corner_hz <= 0:
        return None
    b, a = butter2_highpass(corner_hz, fs_hz)
    return np.array([b[0], b[1], b[2], a[1], a[2]]) / a[0]
