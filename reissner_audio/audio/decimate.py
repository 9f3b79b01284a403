"""Streaming anti-alias decimation from the simulation rate ``K·fs`` to the audio rate ``fs``.

docs/theory.md §8: the simulation runs at ``K·fs``; an ultrasonic shear or axial mode must
not fold into the audible band. :class:`Decimator` low-passes with a linear-phase FIR
(Kaiser window, length from :func:`scipy.signal.kaiserord`, then checked on a dense
frequency grid) and keeps every ``K``-th sample, computing only the kept outputs.

Conventions
-----------
* The output frame ``m`` is the filter output at input frame ``m·K`` (input frames
  counted from 0 since construction or :meth:`Decimator.reset`, zero history before)::

      y[m] = Σ_j h[j] · x[m·K - j]   ==   scipy.signal.lfilter(h, 1, x, axis=0)[::K][m]

  so the first output belongs to input frame 0, and ``n`` input frames in total give
  ``ceil(n / K)`` output frames, however they are split into blocks.
* The filter delays the signal by ``(L - 1) / 2`` input frames, i.e.
  :attr:`Decimator.delay_samples_out` ``= (L - 1) / (2K)`` output frames.
* Passband ``[0, passband_hz]`` (gain within ``passband_ripple_db``), transition
  ``(passband_hz, fs/2)``, stopband ``[fs/2, K·fs/2]`` attenuated by at least
  ``stopband_attenuation_db``. Nothing at or above the output Nyquist frequency folds
  back above the attenuation floor, in particular no tone ``≥ fs - passband_hz``
  (the ones that would land in the passband).
"""
from __future__ import annotations

import functools
import math
import numbers

import numpy as np

from ._decimate_kernels import decimate_block
from ._filter_design import kaiser_lowpass, kaiserord
from .._memo import memoised
from ..errors import ParameterError

#: Default upper bound of the passband edge (Hz).
DEFAULT_MAX_PASSBAND_HZ = 20_000.0
#: Default passband edge as a fraction of the output sample rate.
DEFAULT_PASSBAND_FRACTION = 0.45


def _check_factor(factor: object) -> int:
    if isinstance(factor, bool) or not isinstance(factor, numbers.Integral) or int(factor) < 1:
        raise ParameterError("render.oversample", factor, "an integer ≥ 1")
    return int(factor)


def _positive_finite(field: str, value: object) -> float:
    try:
        v = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise ParameterError(field, value, "a finite number > 0") from None
    if not (math.isfinite(v) and v > 0.0):
        raise ParameterError(field, value, "a finite number > 0")
    return v


def default_passband_hz(sample_rate_hz: float) -> float:
    """Default passband edge ``min(0.45 · fs, 20 kHz)`` (Hz) for output rate ``fs`` (Hz)."""
    return min(DEFAULT_PASSBAND_FRACTION * float(sample_rate_hz), DEFAULT_MAX_PASSBAND_HZ)


def _frequency_response(h: np.ndarray, n_grid: int) -> tuple[np.ndarray, np.ndarray]:
    """``|H|`` on ``n_grid + 1`` points of ``[0, π]`` (rad/sample) by zero-padded FFT."""
    H = np.abs(np.fft.rfft(h, 2 * n_grid))
    w = np.linspace(0.0, math.pi, n_grid + 1)
    return w, H


def _abs_response_at(h: np.ndarray, w: float) -> float:
    n = np.arange(h.shape[0])
    return float(abs(np.sum(h * np.exp(-1j * w * n))))


def _finish_taps(h: np.ndarray) -> np.ndarray:
    """Make ``h`` exactly symmetric and its DC gain 1 to the last bit (centre tap absorbs it)."""
    h = np.asarray(h, dtype=np.float64).copy()
    L = h.shape[0]
    mid = (L - 1) // 2
    h[mid + 1:] = h[:mid][::-1]
    h[mid] = 1.0 - 2.0 * math.fsum(h[:mid])
    return h


@memoised("antialias-fir")  # a few ms of design in every prepare
def design_antialias_fir(
    factor: int,
    sample_rate_hz: float,
    passband_hz: float | None = None,
    stopband_attenuation_db: float = 100.0,
    passband_ripple_db: float = 0.05,
) -> np.ndarray:
    """Linear-phase low-pass FIR for decimation by ``factor`` to ``sample_rate_hz``.

    Parameters
    ----------
    factor : int
        Decimation factor ``K ≥ 1``; the filter runs at ``K · sample_rate_hz``.
    sample_rate_hz : float
        Output sample rate ``fs`` (Hz).
    passband_hz : float, optional
        Passband edge (Hz), ``0 < passband_hz < fs/2``. Default ``min(0.45·fs, 20 kHz)``.
    stopband_attenuation_db : float
        Least attenuation (dB, > 0) from ``fs/2`` to ``K·fs/2``.
    passband_ripple_db : float
        Peak-to-peak passband ripple (dB, > 0): ``|20 log10 |H(f)|| ≤ ripple/2``
        on ``[0, passband_hz]``.

    Returns
    -------
    taps : ndarray (L,)
        Odd ``L``, exactly symmetric, ``math.fsum(taps) == 1`` up to one rounding.
        ``[1.0]`` for ``factor == 1`` (no rate change, nothing can alias).
    """
    K = _check_factor(factor)
    fs = _positive_finite("decimator.sample_rate_hz", sample_rate_hz)
    fp = default_passband_hz(fs) if passband_hz is None else _positive_finite("decimator.passband_hz", passband_hz)
    if not fp < 0.5 * fs:
        raise ParameterError("decimator.passband_hz", passband_hz, f"below the output Nyquist frequency {0.5 * fs:g} Hz")
    att = _positive_finite("decimator.stopband_attenuation_db", stopband_attenuation_db)
    rip = _positive_finite("decimator.passband_ripple_db", passband_ripple_db)
    if K == 1:
        return np.ones(1)

    fs_in = K * fs
    f_stop = 0.5 * fs
    delta_s = 10.0 ** (-att / 20.0)
    g = 10.0 ** (rip / 20.0)
    delta_p = (g - 1.0) / (g + 1.0)  # |H| in [1-δp, 1+δp] has peak-to-peak ripple `rip`
    delta = min(delta_s, delta_p)
    a_design = -20.0 * math.log10(delta)
    width = (f_stop - fp) / (0.5 * fs_in)  # transition width, fraction of the input Nyquist
    numtaps, beta = kaiserord(a_design, width)
    numtaps += 1 - numtaps % 2  # odd: a type-I linear-phase filter, integer delay

    w_p = 2.0 * math.pi * fp / fs_in  # rad/sample
    w_s = 2.0 * math.pi * f_stop / fs_in
    cutoff = 0.5 * (fp + f_stop)
    limit_stop = 0.98 * delta_s  # margin for sidelobe peaks between grid points
    limit_pass_db = 0.5 * rip
    max_taps = int(1.5 * numtaps) + 11
    step = 2 * max(1, numtaps // 200)  # long filters: grow by ~1 % a try, not 2 taps
    while numtaps <= max_taps:
        h = _finish_taps(kaiser_lowpass(numtaps, cutoff, beta, fs_in))
        n_grid = 1 << max(15, int(math.ceil(math.log2(16 * numtaps))))
        w, H = _frequency_response(h, n_grid)
        stop = H[w >= w_s].max(initial=0.0)
        stop = max(stop, _abs_response_at(h, w_s))
        pass_h = np.append(H[w <= w_p], _abs_response_at(h, w_p))
        pass_db = np.abs(20.0 * np.log10(pass_h)).max()
        if stop <= limit_stop and pass_db <= limit_pass_db:
            return h
        numtaps += step
    raise ParameterError(  # pragma: no cover - the Kaiser estimate is within a few taps
        "decimator.stopband_attenuation_db", stopband_attenuation_db, "a specification the Kaiser design can meet"
    )


#: The largest K whose filter's delay :func:`common_latency_frames` covers.
COMMON_LATENCY_MAX_FACTOR = 64


def antialias_taps(factor: int, sample_rate_hz: float, latency_frames: float | None = None, **design) -> np.ndarray:
    """The decimator's taps (a read-only array): :func:`design_antialias_fir`'s
    (``design``: its other arguments); with ``latency_frames = D`` and ``K ≥ 2``,
    zero-padded symmetrically to ``2·K·D + 1`` taps: the same response, a delay of exactly
    ``D`` output frames. At ``K = 1`` (no filter, no delay) ``[1.0]`` whatever ``D``.

    Raises
    ------
    ParameterError
        ``decimator.latency_frames``: ``D`` not a finite number > 0, not a whole multiple
        of ``1/K`` frames, or below the filter's own delay ``(L − 1)/(2K)``.
    """
    K = _check_factor(factor)
    field = "decimator.latency_frames"
    if latency_frames is not None:  # (before the design: a refused call costs nothing)
        D = _positive_finite(field, latency_frames)
        if K >= 2 and abs(K * D - round(K * D)) > 1e-9:  # (a whole number of input frames, to round-off)
            raise ParameterError(field, latency_frames, f"a whole multiple of 1/{K} frames (K = {K})")
    taps = design_antialias_fir(K, sample_rate_hz, **design)
    L = taps.shape[0]
    if latency_frames is not None and K >= 2:
        n = int(round(2 * K * D))  # (even: L odd, the same pad on both sides)
        if n + 1 < L:
            raise ParameterError(field, latency_frames, f"at least the filter's own delay {(L - 1) / (2 * K):g} frames (K = {K})")
        pad = (n + 1 - L) // 2
        taps = np.concatenate([np.zeros(pad), taps, np.zeros(pad)])
    taps.setflags(write=False)
    return taps


def common_latency_frames(sample_rate_hz: float) -> float:
    """The least whole number of output frames at or above the anti-alias filter's delay for
    every ``K`` from 2 to :data:`COMMON_LATENCY_MAX_FACTOR` at ``sample_rate_hz``: a latency
    that every decimated voice of an instrument can be padded to (:func:`antialias_taps`);
    42 frames at 48 kHz (the filters' own: 38.5 at K = 2 … 41.1). Kept per rate."""
    return _common_latency_frames(_positive_finite("decimator.sample_rate_hz", sample_rate_hz))


@functools.lru_cache(maxsize=8)
def _common_latency_frames(sample_rate_hz: float) -> float:
    return float(math.ceil(max((design_antialias_fir(k, sample_rate_hz).shape[0] - 1) / (2 * k)
                               for k in range(2, COMMON_LATENCY_MAX_FACTOR + 1))))  # fmt: skip


class Decimator:
    """Streaming polyphase anti-alias decimator from ``K·fs`` to ``fs``.

    Parameters
    ----------
    factor : int
        Oversampling factor ``K ≥ 1`` (the simulation rate is ``K · sample_rate_hz``).
        ``1`` passes the input through unchanged (taps ``[1.0]``).
    n_channels : int
        Number of channels (columns of every block), ``≥ 1``.
    sample_rate_hz : float
        Output (audio) sample rate ``fs`` (Hz).
    passband_hz : float, optional
        Passband edge (Hz), ``0 < passband_hz < fs/2``. Default ``min(0.45·fs, 20 kHz)``.
    stopband_attenuation_db : float
        Least attenuation (dB) of every input frequency in ``[fs/2, K·fs/2]``.
    passband_ripple_db : float
        Peak-to-peak gain ripple (dB) allowed on ``[0, passband_hz]``.
    latency_frames : float, optional
        A common latency (output frames) the filter is zero-padded to
        (:func:`antialias_taps`); None: the filter's own delay.

    Attributes
    ----------
    factor : int
    n_channels : int
    sample_rate_hz : float
        Output rate (Hz).
    input_rate_hz : float
        ``K · sample_rate_hz`` (Hz).
    passband_hz : float
        Passband edge (Hz).
    stopband_hz : float
        Stopband edge ``fs / 2`` (Hz).
    taps : ndarray (L,)
        The FIR (odd ``L``, symmetric, DC gain 1), a read-only array.
    delay_samples_out : float
        Group delay ``(L - 1) / (2K)`` in output frames: output frame ``m`` carries the
        signal of time ``m / fs - delay_samples_out / fs`` (s).

    Notes
    -----
    Output frame ``m`` is the filter output at input frame ``m·K`` counted from the
    first frame after construction or :meth:`reset`; the concatenated output does not
    depend on how the input is split into blocks (bit for bit). Each output costs
    ``(L+1)/2`` multiplications per channel (symmetric taps folded); discarded samples
    are never computed. :meth:`process` allocates nothing.
    """

    def __init__(
        self,
        factor: int,
        n_channels: int,
        sample_rate_hz: float,
        passband_hz: float | None = None,
        stopband_attenuation_db: float = 100.0,
        passband_ripple_db: float = 0.05,
        latency_frames: float | None = None,
    ) -> None:
        self.factor = _check_factor(factor)
        if isinstance(n_channels, bool) or not isinstance(n_channels, numbers.Integral) or int(n_channels) < 1:
            raise ParameterError("decimator.n_channels", n_channels, "an integer ≥ 1")
        self.n_channels = int(n_channels)
        taps = antialias_taps(  # validates the remaining parameters
            self.factor, sample_rate_hz, latency_frames, passband_hz=passband_hz,
            stopband_attenuation_db=stopband_attenuation_db, passband_ripple_db=passband_ripple_db,
        )  # fmt: skip
        self.sample_rate_hz = float(sample_rate_hz)
        self.input_rate_hz = self.factor * self.sample_rate_hz
        self.passband_hz = default_passband_hz(self.sample_rate_hz) if passband_hz is None else float(passband_hz)
        self.stopband_hz = 0.5 * self.sample_rate_hz
        self.stopband_attenuation_db = float(stopband_attenuation_db)
        self.passband_ripple_db = float(passband_ripple_db)
        self.taps = taps  # (read-only: antialias_taps')
        L = taps.shape[0]
        self.delay_samples_out = (L - 1) / (2.0 * self.factor)
        self._ring = np.zeros((self.n_channels, 2 * L))
        self._istate = np.array([0, 0, self.factor], dtype=np.int64)

    # ------------------------------------------------------------------ sizes
    @property
    def n_taps(self) -> int:
        """Filter length ``L``."""
        return int(self.taps.shape[0])

    def max_output_frames(self, n_in: int) -> int:
        """Most output frames a :meth:`process` call with ``n_in`` input frames can write: ``ceil(n_in / K)``."""
        n = int(n_in)
        return -(-n // self.factor) if n > 0 else 0

    def output_frames(self, n_in: int) -> int:
        """Exact number of output frames the next :meth:`process` call with ``n_in`` frames writes."""
        n = int(n_in)
        first = (self.factor - int(self._istate[1])) % self.factor  # index of the first kept frame
        return 0 if first >= n else (n - 1 - first) // self.factor + 1

    # ---------------------------------------------------------------- process
    def process(self, x_in: np.ndarray, out: np.ndarray) -> int:
        """Filter and decimate one block.

        Parameters
        ----------
        x_in : ndarray (n_in, n_channels) float64
            Input frames at ``K · fs``; any ``n_in ≥ 0``.
        out : ndarray (≥ n_out, n_channels) float64, writable
            Receives the output frames from row 0 on. ``max_output_frames(n_in)`` rows
            are always enough; the exact count is :meth:`output_frames`.

        Returns
        -------
        n_out : int
            Number of output frames written (``out[:n_out]``).

        Raises
        ------
        ParameterError
            ``"block"`` if ``x_in`` is not a float64 ``(n_in, n_channels)`` array,
            ``"out"`` if ``out`` has the wrong dtype, width, or too few rows.
        """
        if not isinstance(x_in, np.ndarray) or x_in.ndim != 2 or x_in.shape[1] != self.n_channels or x_in.dtype != np.float64:
            raise ParameterError(
                "block", getattr(x_in, "shape", type(x_in).__name__),
                f"a float64 array of shape (n_frames, {self.n_channels})",
            )
        if (
            not isinstance(out, np.ndarray) or out.ndim != 2 or out.shape[1] != self.n_channels
            or out.dtype != np.float64 or not out.flags.writeable
        ):
            raise ParameterError(
                "out", getattr(out, "shape", type(out).__name__),
                f"a writable float64 array of shape (≥ n_out, {self.n_channels})",
            )
        if out.shape[0] < self.output_frames(x_in.shape[0]):
            raise ParameterError(
                "out", out.shape, f"at least {self.output_frames(x_in.shape[0])} rows for this block "
                f"(max_output_frames({x_in.shape[0]}) = {self.max_output_frames(x_in.shape[0])})",
            )
        if x_in.shape[0] == 0:
            return 0
        return decimate_block(x_in, self.taps, self._ring, self._istate, out)

    # ------------------------------------------------------------------ state
    def reset(self) -> None:
        """Forget the history and the phase: the next input frame is frame 0 again."""
        self._ring[:] = 0.0
        self._istate[0] = 0
        self._istate[1] = 0

    def get_state(self) -> dict[str, np.ndarray]:
        """A copy of the streaming state.

        Returns
        -------
        dict
            ``"history"``: (L-1, n_channels) float64, the last ``L-1`` input frames,
            oldest first; ``"phase"``: 0-d int64, the input frame index modulo ``K`` of
            the next frame.
        """
        L = self.n_taps
        p = int(self._istate[0])
        # the next write goes to p (and p+L); the last L-1 frames are ring[:, p+1 : p+L]
        history = self._ring[:, p + 1 : p + L].T.copy()  # a snapshot, also for one channel
        return {"history": history, "phase": np.array(self._istate[1], dtype=np.int64)}

    def check_state(self, state, field: str = "state") -> tuple[np.ndarray, int]:
        """``(history, phase)`` of a state :meth:`set_state` can restore, else
        :class:`ParameterError` naming ``field`` (or its key); changes nothing."""
        L = self.n_taps
        try:
            history = np.asarray(state["history"], dtype=np.float64)
            raw_phase = np.asarray(state["phase"])
            if raw_phase.shape != () or raw_phase.dtype.kind not in "iu":
                raise TypeError
            phase = int(raw_phase)
        except (KeyError, TypeError, ValueError, IndexError):
            raise ParameterError(field, type(state).__name__, "a dict with 'history' (floats) and 'phase' (an integer)") from None
        if history.shape != (L - 1, self.n_channels):
            raise ParameterError(field, history.shape, f"'history' of shape {(L - 1, self.n_channels)}")
        if not np.all(np.isfinite(history)):
            raise ParameterError(field, "non-finite history", "finite values (a state from get_state)")
        if not 0 <= phase < self.factor:
            raise ParameterError(field, phase, f"'phase' in [0, {self.factor})")
        return history, phase

    def set_state(self, state: dict[str, np.ndarray]) -> None:
        """Restore a state from :meth:`get_state` (of a decimator with the same design).

        Raises
        ------
        ParameterError
            ``"state"`` if the arrays are missing or do not fit this decimator.
        """
        history, phase = self.check_state(state)
        self.set_history(history)
        self._istate[1] = phase

    def set_history(self, history: np.ndarray) -> None:
        """Replace the last ``L-1`` input frames ``(L-1, n_channels)``, oldest first, keeping
        the phase: :meth:`set_state` without its checks, allocating nothing (a voice's
        re-strike inside ``process()``)."""
        L = self.n_taps
        # lay the history out as if the last frame had been written at L-1 (next write at 0)
        self._ring[:] = 0.0
        self._ring[:, 1:L] = history.T
        self._ring[:, L + 1 : 2 * L] = history.T
        self._istate[0] = 0
