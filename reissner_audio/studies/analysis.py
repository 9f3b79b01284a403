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

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import scipy.optimize
import scipy.signal

from ..errors import ParameterError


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


# ============================================================== partial tracking and levels
# Everything below is numpy/scipy only. Frequencies are in Hz, times in s, levels in dB;
# signals are in their own (pickup) units, written "u" below (m, m/s, m/s², strain).


def _signal(name: str, x: object, min_len: int = 2) -> np.ndarray:
    """A finite 1-D float array of at least ``min_len`` samples (ParameterError)."""
    try:
        a = np.asarray(x, dtype=np.float64)
    except (TypeError, ValueError):
        raise ParameterError(name, type(x).__name__, "a 1-D array of real samples") from None
    if a.ndim != 1:
        raise ParameterError(name, f"array of shape {a.shape}", "a 1-D array (one channel)")
    if a.size < min_len:
        raise ParameterError(name, f"{a.size} samples", f"at least {min_len} samples")
    if not np.all(np.isfinite(a)):
        raise ParameterError(name, "non-finite samples", "finite samples")
    return a


def _positive(name: str, value: object, upper: float | None = None) -> float:
    ok = not isinstance(value, (bool, np.bool_)) and isinstance(value, (int, float, np.integer, np.floating))
    v = float(value) if ok else math.nan
    if not (math.isfinite(v) and v > 0 and (upper is None or v <= upper)):
        rng = "a finite number > 0" + (f" and <= {upper:g}" if upper is not None else "")
        raise ParameterError(name, value, rng)
    return v


def _interp_peak(mag_db: np.ndarray, i: int) -> tuple[float, float]:
    """Parabolic interpolation of a log-magnitude peak at bin ``i``: (bin offset, level)."""
    if not 0 < i < len(mag_db) - 1:
        return 0.0, float(mag_db[i])
    a, b, c = mag_db[i - 1], mag_db[i], mag_db[i + 1]
    den = a - 2.0 * b + c
    if not den < 0.0:
        return 0.0, float(b)
    d = 0.5 * (a - c) / den
    d = min(max(d, -0.5), 0.5)
    return float(d), float(b - 0.25 * (a - c) * d)


#: Main-lobe half-width of each analysis window, in bins of the unpadded frame.
_LOBE_BINS = {"blackmanharris": 4.0, "blackman": 3.0, "hann": 2.0, "hamming": 2.0}


def _amplitude_spectrum_db(seg: np.ndarray, window: np.ndarray, nfft: int) -> np.ndarray:
    """dB re 1 u of the amplitude of a sinusoid (``A cos`` reads ``20 log10 A`` at its peak)."""
    X = np.abs(np.fft.rfft(seg * window, nfft)) * (2.0 / np.sum(window))
    return 20.0 * np.log10(X + 1e-300)


@dataclass(frozen=True)
class PartialTracks:
    """Partials of a signal followed through time (:func:`stft_partials`).

    Attributes
    ----------
    times_s : ndarray (n_frames,)
        Centre of each analysis frame (s from the first sample).
    freqs_hz : ndarray (n_tracks, n_frames)
        Frequency of each track in each frame (Hz); NaN where the track is absent.
        Tracks are sorted by their median frequency, ascending.
    levels_db : ndarray (n_tracks, n_frames)
        Amplitude of the partial, dB re 1 unit of the signal (a sinusoid ``A cos``
        reads ``20 log10 A``); NaN where absent.
    """

    times_s: np.ndarray
    freqs_hz: np.ndarray
    levels_db: np.ndarray

    @property
    def n_tracks(self) -> int:
        return int(self.freqs_hz.shape[0])

    def median_hz(self) -> np.ndarray:
        """Median frequency of each track (Hz)."""
        return np.array([np.nanmedian(f) for f in self.freqs_hz]) if self.n_tracks else np.zeros(0)

    def coverage(self) -> np.ndarray:
        """Fraction of the frames in which each track is present (0 … 1)."""
        return np.mean(np.isfinite(self.freqs_hz), axis=1) if self.n_tracks else np.zeros(0)

    def nearest(self, f_hz: float, min_coverage: float = 0.0) -> int:
        """Index of the track whose median frequency is nearest ``f_hz`` (in cents),
        among those present in at least ``min_coverage`` of the frames; −1 if none."""
        ok = np.flatnonzero(self.coverage() >= min_coverage)
        if ok.size == 0:
            return -1
        med = self.median_hz()[ok]
        return int(ok[np.argmin(np.abs(np.log2(med / f_hz)))])


def stft_partials(
    x: np.ndarray,
    fs: float,
    n_partials: int = 10,
    frame_s: float = 0.05,
    hop_s: float = 0.01,
    fmin_hz: float = 20.0,
    max_jump_cents: float = 50.0,
    *,
    fmax_hz: float | None = None,
    min_level_db: float = -80.0,
    max_gap_frames: int = 3,
    min_frames: int = 3,
    window: str = "blackmanharris",
) -> PartialTracks:
    """Partial tracks of a signal: short-time spectral peaks linked frame to frame.

    Each frame (a Blackman–Harris window by default, whose side lobes lie below −92 dB
    and so are never taken for partials; zero-padded 4×) yields its ``n_partials``
    strongest spectral peaks, their frequency and level refined by parabolic interpolation of the
    log magnitude. Peaks are linked into tracks greedily, established tracks first and
    nearest first: a track
    continues with the peak nearest (in cents) to its predicted frequency (the linear
    trend of its last four points carried forward), if within ``max_jump_cents``.
    Where two tracks' predictions come closer than twice the window's resolution (a
    crossing: the peaks merge or pull towards each other) both are left absent and
    carried on their trends until they separate, rather than swapping identities; a
    track may otherwise skip up to ``max_gap_frames`` frames.

    Parameters
    ----------
    x : ndarray (n,)
        Signal (any unit u).
    fs : float
        Sample rate (Hz).
    n_partials : int
        Peaks kept per frame (the strongest).
    frame_s, hop_s : float
        Frame length and hop (s). Two partials closer than about ``4 / frame_s`` Hz
        (the Blackman–Harris main-lobe half-width; ``2 / frame_s`` for Hann) merge.
    fmin_hz : float
        Peaks below this frequency (Hz) are ignored.
    max_jump_cents : float
        Largest distance (cents) between a track's prediction and its next peak.
    fmax_hz : float, optional
        Peaks above this frequency (Hz) are ignored; default ``fs/2``.
    min_level_db : float
        Peaks more than this many dB below the strongest peak of the whole analysis
        are ignored (dB, ≤ 0).
    max_gap_frames : int
        Frames a track may be absent and still continue.
    min_frames : int
        Shorter tracks are dropped.
    window : {"blackmanharris", "blackman", "hann", "hamming"}
        Analysis window (side lobes −92, −58, −31, −43 dB): ``min_level_db`` should
        stay above the side-lobe level.

    Returns
    -------
    PartialTracks
        ``times_s`` (s), ``freqs_hz`` (Hz) and ``levels_db`` (dB re 1 u), NaN where a
        track is absent.

    Examples
    --------
    >>> import numpy as np
    >>> fs = 8000.0
    >>> t = np.arange(8000) / fs
    >>> tr = stft_partials(np.sin(2 * np.pi * 440 * t) + 0.1 * np.sin(2 * np.pi * 1000 * t), fs)
    >>> np.round(tr.median_hz(), 1).tolist()
    [440.0, 1000.0]
    """
    fs = _positive("fs", fs)
    x = _signal("x", x)
    if isinstance(n_partials, bool) or not isinstance(n_partials, (int, np.integer)) or n_partials < 1:
        raise ParameterError("n_partials", n_partials, "an integer >= 1")
    n = int(round(_positive("frame_s", frame_s) * fs))
    hop = int(round(_positive("hop_s", hop_s) * fs))
    if n < 8 or hop < 1:
        raise ParameterError("frame_s", frame_s, f"a frame of at least 8 samples and a hop of at least one ({8 / fs:g} s)")
    if n > x.size:
        raise ParameterError("frame_s", frame_s, f"at most the signal's length, {x.size / fs:g} s")
    fmin = float(fmin_hz)
    fmax = 0.5 * fs if fmax_hz is None else _positive("fmax_hz", fmax_hz)
    tol = _positive("max_jump_cents", max_jump_cents)
    if not (math.isfinite(min_level_db) and min_level_db <= 0):
        raise ParameterError("min_level_db", min_level_db, "a level <= 0 dB")
    max_gap = int(max_gap_frames)
    if window not in _LOBE_BINS:
        raise ParameterError("window", window, "one of " + ", ".join(map(repr, _LOBE_BINS)))
    lobe_s = _LOBE_BINS[window] / (n / fs)  # main-lobe half-width × frame length (Hz·s)
    nfft = 1 << int(np.ceil(np.log2(4 * n)))
    win = scipy.signal.get_window(window, n)
    df = fs / nfft
    starts = np.arange(0, x.size - n + 1, hop)
    times = (starts + 0.5 * n) / fs
    n_frames = len(starts)

    # 1. peaks per frame
    frame_peaks: list[list[tuple[float, float]]] = []
    for s0 in starts:
        mag = _amplitude_spectrum_db(x[s0 : s0 + n], win, nfft)
        idx, _ = scipy.signal.find_peaks(mag)
        f_idx = idx * df
        idx = idx[(f_idx >= fmin) & (f_idx <= fmax)]
        idx = idx[np.argsort(mag[idx])[::-1][:n_partials]]
        peaks = []
        for i in idx:
            d, level = _interp_peak(mag, int(i))
            peaks.append(((i + d) * df, level))
        frame_peaks.append(peaks)
    top = max((lv for pk in frame_peaks for _, lv in pk), default=-math.inf)
    frame_peaks = [[(f, lv) for f, lv in pk if lv >= top + min_level_db and f > 0] for pk in frame_peaks]

    # 2. link: each track is a list of (frame, cents, level)
    n_established = max(4, int(math.ceil(n / hop)))
    max_hold = 10 * n_established
    tracks: list[list[tuple[int, float, float]]] = []
    alive: list[int] = []  # last frame a track was seen, or held by a crossing
    held: list[int] = []  # frames it has been held for since it was last seen
    open_tracks: list[int] = []
    for j, peaks in enumerate(frame_peaks):
        open_tracks = [k for k in open_tracks if j - alive[k] <= max_gap + 1]
        cents = [1200.0 * math.log2(f) for f, _ in peaks]
        trends = {k: _predict(tracks[k], j) for k in open_tracks}
        pred = {k: v[0] for k, v in trends.items()}
        pairs = []
        for k in open_tracks:
            for p, c in enumerate(cents):
                dist = abs(c - pred[k])
                if dist <= tol:  # established tracks choose first, then nearest first
                    pairs.append((len(tracks[k]) < n_established, dist, k, p))
        pairs.sort()
        pairs = [(dist, k, p) for _, dist, k, p in pairs]
        # two tracks predicted closer than twice the resolution: a crossing. Their peaks
        # there are merged or pulled towards each other, so neither takes one; both are
        # held and carried on their trends until they are resolved again.
        # Only established tracks (a trend over at least a frame's length, four points
        # or more) that converge or diverge take part (they sweep through each other's
        # resolution within a few frames); the stray peaks two merging partials throw up,
        # or a duplicate running alongside a track, neither hold a track nor are held.
        blocked: set[int] = set()
        trend = [k for k in open_tracks if len(tracks[k]) >= n_established and held[k] <= max_hold]
        for a in trend:
            for b in trend:
                if a < b:
                    res = _resolution_cents(pred[a], pred[b], lobe_s)
                    crossing = abs(trends[a][1] - trends[b][1]) * 4 * n_established > res
                    if crossing and abs(pred[a] - pred[b]) < 2.0 * res:
                        blocked.update((a, b))
        used_t: set[int] = set()
        used_p: set[int] = set()
        for dist, k, p in pairs:
            if k in used_t or p in used_p or k in blocked:
                continue
            tracks[k].append((j, cents[p], peaks[p][1]))
            alive[k] = j
            held[k] = 0
            used_t.add(k)
            used_p.add(p)
        for k in blocked:  # held through the crossing; the shared peaks start no track
            alive[k] = j
            held[k] += 1
            used_p.update(p for _, kk, p in pairs if kk == k)
        for p in range(len(peaks)):
            if p not in used_p:
                tracks.append([(j, cents[p], peaks[p][1])])
                alive.append(j)
                held.append(0)
                open_tracks.append(len(tracks) - 1)

    tracks = [t for t in tracks if len(t) >= max(int(min_frames), 1)]
    F = np.full((len(tracks), n_frames), np.nan)
    L = np.full((len(tracks), n_frames), np.nan)
    for k, t in enumerate(tracks):
        for j, c, lv in t:
            F[k, j] = 2.0 ** (c / 1200.0)
            L[k, j] = lv
    if len(tracks):
        order = np.argsort([np.nanmedian(row) for row in F])
        F, L = F[order], L[order]
    return PartialTracks(times_s=times, freqs_hz=F, levels_db=L)


def _resolution_cents(c_a: float, c_b: float, lobe_s: float) -> float:
    """The window's main-lobe half-width (cents) between two frequencies given in cents."""
    f_mid = 2.0 ** (0.25 * (c_a + c_b) / 600.0)
    return 1200.0 * math.log2(1.0 + lobe_s / f_mid)


def _predict(track: list[tuple[int, float, float]], j: int, n_fit: int = 4) -> tuple[float, float]:
    """A track's frequency (cents) at frame ``j`` and its slope (cents per frame): the
    linear trend of its last points."""
    pts = track[-n_fit:]
    if len(pts) < 2:
        return pts[-1][1], 0.0
    fr = np.array([p[0] for p in pts], float)
    c = np.array([p[1] for p in pts])
    slope, icpt = np.polyfit(fr, c, 1)
    return float(icpt + slope * j), float(slope)


def instantaneous_frequency(
    x: np.ndarray,
    fs: float,
    f_center_hz: float,
    bandwidth_hz: float,
    *,
    order: int = 4,
    trim_s: float | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Instantaneous frequency and amplitude of one partial: band-pass, analytic signal.

    The signal is band-passed without phase shift (a Butterworth band-pass of the given
    ``order`` run forwards and backwards, :func:`scipy.signal.sosfiltfilt`), tapered to
    zero over ``trim_s`` at each end (raised-cosine ramps: a truncated partial's analytic
    signal is otherwise wrong by about ``0.04 Hz·s / t`` at a time t from an end), made
    analytic (:func:`scipy.signal.hilbert`), and its unwrapped phase differentiated
    (central differences). The tapered ends, where the filter's start-up and the
    Hilbert transform's edge effects live, are then trimmed off.

    Parameters
    ----------
    x : ndarray (n,)
        Signal (any unit u).
    fs : float
        Sample rate (Hz).
    f_center_hz : float
        Centre of the pass band (Hz).
    bandwidth_hz : float
        Width of the pass band (Hz): ``f_center ± bandwidth/2``, which must lie inside
        ``(0, fs/2)``. It must contain the partial's whole excursion and no other
        partial.
    order : int
        Butterworth order of the band-pass (each of the two passes).
    trim_s : float, optional
        Tapered and removed at each end (s); default ``8 / bandwidth_hz`` (errors of a
        few hundredths of a hertz from about twice that on).

    Returns
    -------
    t_s : ndarray (m,)
        Sample times (s from the first sample), after trimming.
    f_inst_hz : ndarray (m,)
        Instantaneous frequency (Hz).
    amplitude : ndarray (m,)
        Envelope (u): the modulus of the analytic signal.
    """
    fs = _positive("fs", fs)
    x = _signal("x", x, min_len=16)
    fc = _positive("f_center_hz", f_center_hz)
    bw = _positive("bandwidth_hz", bandwidth_hz)
    lo, hi = fc - 0.5 * bw, fc + 0.5 * bw
    if not (lo > 0 and hi < 0.5 * fs):
        raise ParameterError("bandwidth_hz", bandwidth_hz, f"a band f_center ± bandwidth/2 inside (0, {0.5 * fs:g}) Hz")
    trim = 8.0 / bw if trim_s is None else float(trim_s)
    if not (math.isfinite(trim) and trim >= 0):
        raise ParameterError("trim_s", trim_s, "a time >= 0 (s)")
    m = int(round(trim * fs))
    if 2 * m >= x.size - 2:
        raise ParameterError("trim_s", trim, f"less than half the signal's length ({0.5 * x.size / fs:g} s); a wider band trims less")
    sos = scipy.signal.butter(int(order), [lo, hi], btype="bandpass", fs=fs, output="sos")
    y = scipy.signal.sosfiltfilt(sos, x)
    if m > 0:
        ramp = 0.5 - 0.5 * np.cos(np.pi * np.arange(m) / m)
        y[:m] *= ramp
        y[-m:] *= ramp[::-1]
    z = scipy.signal.hilbert(y)
    phase = np.unwrap(np.angle(z))
    f = np.gradient(phase) * fs / (2.0 * np.pi)
    t = np.arange(x.size) / fs
    sl = slice(m, x.size - m)
    return t[sl], f[sl], np.abs(z)[sl]


def _spectrum_db(x: np.ndarray, fs: float, window: str = "blackmanharris", pad: int = 4) -> tuple[np.ndarray, np.ndarray, float]:
    """Amplitude spectrum (dB re 1 u), its frequencies (Hz) and the main-lobe half-width
    of the window (Hz)."""
    n = x.size
    nfft = 1 << int(np.ceil(np.log2(pad * n)))
    w = scipy.signal.get_window(window, n)
    mag = _amplitude_spectrum_db(x - np.mean(x), w, nfft)
    return np.fft.rfftfreq(nfft, 1.0 / fs), mag, _LOBE_BINS[window] * fs / n


def spectrum_peaks_db(
    x: np.ndarray, fs: float, *, fmin_hz: float = 1.0, fmax_hz: float | None = None, floor_db: float = -100.0
) -> tuple[np.ndarray, np.ndarray]:
    """All spectral peaks of a whole signal with their levels, relative to the strongest.

    Blackman–Harris window (side lobes below −92 dB, so they are not taken for
    partials), zero-padded 4×, parabolic interpolation of the log magnitude.

    Parameters
    ----------
    x : ndarray (n,)
        Signal (any unit).
    fs : float
        Sample rate (Hz).
    fmin_hz, fmax_hz : float
        Frequency range searched (Hz); ``fmax_hz`` defaults to ``fs/2``.
    floor_db : float
        Peaks weaker than this relative to the strongest are dropped (dB, < 0).

    Returns
    -------
    freqs_hz : ndarray (m,)
        Ascending (Hz).
    levels_db : ndarray (m,)
        dB relative to the strongest peak in the range (that one reads 0 dB).
    """
    fs = _positive("fs", fs)
    x = _signal("x", x, min_len=8)
    f, mag, _ = _spectrum_db(x, fs)
    fmax = 0.5 * fs if fmax_hz is None else float(fmax_hz)
    band = (f >= fmin_hz) & (f <= fmax)
    if not band.any():
        raise ParameterError("fmin_hz", fmin_hz, f"a range [fmin_hz, fmax_hz] inside [0, {0.5 * fs:g}] Hz")
    idx, _ = scipy.signal.find_peaks(mag)
    idx = idx[band[idx]]
    if idx.size == 0:
        return np.zeros(0), np.zeros(0)
    df = f[1] - f[0]
    fr, lv = [], []
    for i in idx:
        d, level = _interp_peak(mag, int(i))
        fr.append((i + d) * df)
        lv.append(level)
    fr, lv = np.array(fr), np.array(lv)
    lv -= lv.max()
    keep = lv >= floor_db
    return fr[keep], lv[keep]


def partial_level_db(
    x: np.ndarray,
    fs: float,
    f_hz: float | Sequence[float],
    *,
    tol_hz: float | None = None,
    fmin_hz: float = 1.0,
    combine: str = "each",
) -> float | np.ndarray:
    """Level of a partial, or of a set of frequencies, relative to the strongest peak.

    The level at a frequency is the highest point of the signal's amplitude spectrum
    (Blackman–Harris window, zero-padded 4×) within ``± tol_hz`` of it; the reference
    is the highest point at or above ``fmin_hz``. A sinusoid of amplitude ``a`` next to
    one of amplitude ``b > a`` reads ``20 log10(a/b)``.

    Parameters
    ----------
    x : ndarray (n,)
        Signal (any unit).
    fs : float
        Sample rate (Hz).
    f_hz : float or sequence of float
        The partial(s) (Hz).
    tol_hz : float, optional
        Search half-width around each frequency (Hz); default the window's main-lobe
        half-width, ``4 fs / n``.
    fmin_hz : float
        Lowest frequency considered for the reference peak (Hz): set it above any
        rigid-body drift.
    combine : {"each", "sum"}
        ``"each"``: one level per frequency; ``"sum"``: the power sum of the set, one
        number (``10 log10 Σ (a_k/b)²``).

    Returns
    -------
    float or ndarray
        dB relative to the strongest peak (0 dB is the strongest; −inf for silence).
        A float for a scalar ``f_hz`` or ``combine="sum"``.
    """
    fs = _positive("fs", fs)
    x = _signal("x", x, min_len=8)
    if combine not in ("each", "sum"):
        raise ParameterError("combine", combine, "'each' or 'sum'")
    scalar = np.ndim(f_hz) == 0
    fq = np.atleast_1d(np.asarray(f_hz, dtype=np.float64))
    if not np.all(np.isfinite(fq)) or np.any(fq < 0) or np.any(fq > 0.5 * fs):
        raise ParameterError("f_hz", f_hz, f"frequencies in [0, {0.5 * fs:g}] Hz")
    f, mag, lobe = _spectrum_db(x, fs)
    tol = lobe if tol_hz is None else _positive("tol_hz", tol_hz)
    ref_band = f >= fmin_hz
    ref = mag[ref_band].max() if ref_band.any() else mag.max()
    if ref <= -290.0:  # silence
        out = np.full(fq.shape, -np.inf)
    else:
        out = np.array([mag[(f >= fk - tol) & (f <= fk + tol)].max(initial=-600.0) for fk in fq]) - ref
        out = np.where(out < -290.0, -np.inf, out)
    if combine == "sum":
        with np.errstate(divide="ignore"):
            return float(10.0 * np.log10(np.sum(10.0 ** (out / 10.0))))
    return float(out[0]) if scalar else out


def difference_db(a: np.ndarray, b: np.ndarray) -> float:
    """Energy of the difference ``a − b`` relative to that of ``b`` (dB).

    ``10 log10(Σ (a − b)² / Σ b²)``: −inf when identical, 0 dB when the difference is as
    large as ``b`` itself, −20 dB for a 10 % error in amplitude.

    Parameters
    ----------
    a, b : ndarray
        Same shape, finite (any unit, the same for both); ``b`` not all zero.

    Returns
    -------
    float
        dB.

    Examples
    --------
    >>> import numpy as np
    >>> b = np.sin(np.linspace(0, 20, 1000))
    >>> round(difference_db(1.1 * b, b), 6)
    -20.0
    """
    a = np.asarray(a, dtype=np.float64)
    b = np.asarray(b, dtype=np.float64)
    if a.shape != b.shape:
        raise ParameterError("a", f"array of shape {a.shape}", f"the shape of b, {b.shape}")
    if not (np.all(np.isfinite(a)) and np.all(np.isfinite(b))):
        raise ParameterError("a", "non-finite samples", "finite samples in a and b")
    eb = float(np.sum(b * b))
    if not eb > 0:
        raise ParameterError("b", "all zeros", "a reference with some energy")
    ed = float(np.sum((a - b) ** 2))
    return -math.inf if ed == 0 else 10.0 * math.log10(ed / eb)


def backbone(
    amplitudes: Sequence[float],
    signals: Sequence[np.ndarray],
    fs: float,
    f_guess_hz: float | Sequence[float],
    *,
    n_periods: float = 10.0,
    t_start_s: float = 0.0,
    search_cents: float = 700.0,
    n_iter: int = 3,
) -> tuple[np.ndarray, np.ndarray]:
    """The frequency of one mode against its amplitude (a backbone curve).

    For each render, a window of ``n_periods`` periods of the mode itself, from
    ``t_start_s``, is analysed (its length is set from the guess, then from the
    estimate, ``n_iter`` times): the strongest spectral peak within ``± search_cents``
    of the guess (Hann window, zero-padded 16×, parabolic interpolation of the log
    magnitude) gives the mode's early frequency and its amplitude (the mean amplitude
    of the sinusoid over the window).

    Parameters
    ----------
    amplitudes : sequence of float
        Excitation strength of each render (any positive unit; only the order matters).
    signals : sequence of ndarray (n,)
        One signal per render (unit u), all at ``fs``.
    fs : float
        Sample rate (Hz).
    f_guess_hz : float or sequence of float
        A float: the mode's frequency at vanishing amplitude (Hz), e.g. the linear
        model's; the renders are then taken in order of increasing excitation and each
        search is centred on the previous render's result, so that a mode whose pitch
        moves with amplitude is followed. A sequence: one guess per render (Hz), e.g.
        the start of its partial track (:func:`stft_partials`).
    n_periods : float
        Window length in periods of the mode.
    t_start_s : float
        Start of the window (s): after the excitation has let go.
    search_cents : float
        Search half-width around the guess (cents).
    n_iter : int
        Refinements of the window length (≥ 1).

    Returns
    -------
    freqs_hz : ndarray (n_renders,)
        Early frequency of the mode in each render (Hz), in the order given; NaN if no
        peak was found.
    mode_amplitudes : ndarray (n_renders,)
        Its amplitude over the window (u), in the order given.

    Examples
    --------
    >>> import numpy as np
    >>> fs = 8000.0
    >>> t = np.arange(8000) / fs
    >>> sig = [a * np.sin(2 * np.pi * (100 + 10 * a) * t) for a in (0.1, 1.0, 2.0)]
    >>> f, amp = backbone([0.1, 1.0, 2.0], sig, fs, 100.0)
    >>> np.round(f, 2).tolist(), np.round(amp, 3).tolist()
    ([101.0, 110.0, 120.0], [0.1, 1.0, 2.0])
    """
    fs = _positive("fs", fs)
    amps = np.asarray(amplitudes, dtype=np.float64).reshape(-1)
    if len(signals) != amps.size or amps.size == 0:
        raise ParameterError("signals", f"{len(signals)} signals", f"one per amplitude ({amps.size}), at least one")
    if not np.all(np.isfinite(amps)) or np.any(amps <= 0):
        raise ParameterError("amplitudes", amplitudes, "finite values > 0")
    if np.ndim(f_guess_hz) == 0:
        guesses = None
        g0 = _positive("f_guess_hz", f_guess_hz, 0.5 * fs)
    else:
        guesses = [_positive(f"f_guess_hz[{k}]", g, 0.5 * fs) for k, g in enumerate(np.asarray(f_guess_hz, float).reshape(-1))]
        if len(guesses) != amps.size:
            raise ParameterError("f_guess_hz", f"{len(guesses)} guesses", f"a frequency, or one per render ({amps.size})")
    periods = _positive("n_periods", n_periods)
    if not (isinstance(t_start_s, (int, float, np.floating)) and math.isfinite(t_start_s) and t_start_s >= 0):
        raise ParameterError("t_start_s", t_start_s, "a time >= 0 (s)")
    i0 = int(round(float(t_start_s) * fs))
    span = 2.0 ** (_positive("search_cents", search_cents) / 1200.0)
    freqs = np.full(amps.size, np.nan)
    mode_amp = np.full(amps.size, np.nan)
    prev = None if guesses is not None else g0
    for k in np.argsort(amps, kind="stable"):
        x = _signal(f"signals[{k}]", signals[k])
        guess = guesses[k] if guesses is not None else prev
        est = guess
        found = None
        for _ in range(max(int(n_iter), 1)):
            seg = x[i0 : i0 + int(round(periods / est * fs))]
            if seg.size < 16:
                raise ParameterError(f"signals[{k}]", f"{x.size} samples", f"at least t_start_s + {periods:g} periods ({i0 / fs + periods / est:g} s)")
            seg = seg - np.mean(seg)
            nfft = 1 << int(np.ceil(np.log2(16 * seg.size)))
            mag = _amplitude_spectrum_db(seg, scipy.signal.get_window("hann", seg.size), nfft)
            df = fs / nfft
            band = np.arange(max(int(guess / span / df), 1), min(int(guess * span / df) + 2, mag.size - 1))
            if band.size == 0:
                break
            i = int(band[np.argmax(mag[band])])
            d, level = _interp_peak(mag, i)
            new = (i + d) * df
            found = (new, 10.0 ** (level / 20.0))
            if abs(new - est) <= 1e-9 * est:
                break
            est = new
        if found is not None:
            freqs[k], mode_amp[k] = found
            if guesses is None:
                prev = found[0]
    return freqs, mode_amp


def orbit_ellipse(
    y: np.ndarray, z: np.ndarray, fs: float, period_s: float, *, hop_periods: float = 1.0
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The ellipse a planar orbit traces, period by period: orientation, shape, size.

    Over each window of one period, the covariance of ``(y, z)`` gives the principal
    axes of the orbit (for ``y = a cos ωt``, ``z = b sin ωt`` they are a and b).

    Parameters
    ----------
    y, z : ndarray (n,)
        The two coordinates (any unit u, the same for both).
    fs : float
        Sample rate (Hz).
    period_s : float
        Length of a window (s): one period of the orbit.
    hop_periods : float
        Step between windows, in periods.

    Returns
    -------
    t_s : ndarray (m,)
        Window centres (s).
    angle_deg : ndarray (m,)
        Direction of the major axis from the y axis, in [0, 180) degrees.
    axis_ratio : ndarray (m,)
        Minor over major axis (0 a line, 1 a circle).
    major : ndarray (m,)
        Semi-major axis (u): √2 × the r.m.s. along it.
    """
    fs = _positive("fs", fs)
    y = _signal("y", y)
    z = _signal("z", z)
    if y.size != z.size:
        raise ParameterError("z", f"{z.size} samples", f"as many as y ({y.size})")
    n = int(round(_positive("period_s", period_s) * fs))
    hop = max(1, int(round(_positive("hop_periods", hop_periods) * n)))
    if n < 4 or n > y.size:
        raise ParameterError("period_s", period_s, f"a window of 4 samples to the whole signal ({y.size / fs:g} s)")
    ts, ang, ratio, major = [], [], [], []
    for i in range(0, y.size - n + 1, hop):
        seg = np.stack([y[i : i + n], z[i : i + n]])
        w, v = np.linalg.eigh(np.cov(seg, bias=True))
        ts.append((i + 0.5 * n) / fs)
        ang.append(math.degrees(math.atan2(v[1, 1], v[0, 1])) % 180.0)
        ratio.append(math.sqrt(max(w[0], 0.0) / w[1]) if w[1] > 0 else math.nan)
        major.append(math.sqrt(2.0 * max(w[1], 0.0)))
    return np.array(ts), np.array(ang), np.array(ratio), np.array(major)
