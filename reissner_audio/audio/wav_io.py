"""Audio normalisation and safe WAV input/output.

The renderer produces audio in *physical units* (e.g. pickup velocity); this module
turns such an array into a WAV file without ever losing information silently:

* non-finite samples are refused before any file is opened;
* fixed-point subtypes (``PCM_*`` and the other integer codecs) clip samples beyond
  full scale to ±1 *explicitly* (never integer wrap-around) and report how many were
  clipped, with a :class:`ClippingWarning`;
* floating-point subtypes (``FLOAT``, ``DOUBLE``) keep every value; a value that does
  not fit in float32 is refused for ``FLOAT`` instead of being turned into ``inf``;
* the container follows the name: ``.wav``, ``.flac`` (PCM_24 unless told), ``.ogg``
  (Vorbis); any other ending is refused;
* the file is written atomically (:mod:`._paths`): a private temporary made by
  :func:`tempfile.mkstemp` in the target directory is written, fsynced and then moved
  onto the target with :func:`os.replace`, which must be a new name or a regular file
  (never a device, folder or FIFO).  On any failure (including ``KeyboardInterrupt``)
  the temporary file is removed and an existing target is left untouched.

Every error is a :class:`~reissner_audio.errors.ReissnerError`.
"""
from __future__ import annotations

import math
import os
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

import numpy as np
import soundfile as sf

from ..errors import ParameterError, ReissnerError
from ._paths import atomic_write, audio_format, check_output_path

__all__ = [
    "AudioIOError",
    "ClippingWarning",
    "NormalizedAudio",
    "WavReport",
    "FLOAT_SUBTYPES",
    "normalize",
    "write_wav",
    "read_wav",
]

#: Subtypes that store floating-point values (nothing is clipped).
FLOAT_SUBTYPES = frozenset({"FLOAT", "DOUBLE"})

#: libsndfile's channel limit (SF_MAX_CHANNELS).
MAX_CHANNELS = 1024

#: Largest sample rate a WAV header can carry (unsigned 32 bit, kept signed-safe).
MAX_SAMPLE_RATE_HZ = 2**31 - 1

_FLOAT32_MAX = float(np.finfo(np.float32).max)

#: The subtype of a FLAC or Ogg file when none is given (WAV: see :func:`write_wav`).
_CONTAINER_SUBTYPE = {"FLAC": "PCM_24", "OGG": "VORBIS"}


class AudioIOError(ReissnerError, OSError):
    """Reading or writing an audio file failed (I/O or codec error)."""


class ClippingWarning(UserWarning):
    """Samples beyond full scale were clipped to ±1 while writing a fixed-point file."""


# --------------------------------------------------------------------------- checks
def _as_audio(audio: object, *, field: str = "audio") -> np.ndarray:
    """Return *audio* as a float64 array of shape ``(n, ch)`` (1-D means mono).

    Refuses wrong dtypes, wrong ``ndim``, zero or too many channels and non-finite
    samples.  The returned array may share memory with the input; callers copy.
    """
    try:
        arr = np.asarray(audio)
    except Exception as exc:  # ragged lists and the like
        raise ParameterError(field, type(audio).__name__,
                             f"an array of real samples ({exc})") from None
    if arr.dtype.kind not in "biuf" or arr.dtype.kind == "b":
        raise ParameterError(field, f"array of dtype {arr.dtype}",
                             "an array of real (integer or floating) samples")
    if arr.ndim == 1:
        arr = arr[:, np.newaxis]
    elif arr.ndim != 2:
        raise ParameterError(field, f"array of shape {arr.shape}",
                             "1-D (mono) or 2-D with shape (frames, channels)")
    channels = arr.shape[1]
    if channels == 0:
        raise ParameterError(field, f"array of shape {arr.shape}",
                             "at least one channel (shape (frames, channels), channels >= 1)")
    if channels > MAX_CHANNELS:
        raise ParameterError(
            field, f"array of shape {arr.shape}",
            f"at most {MAX_CHANNELS} channels; the layout is (frames, channels) - "
            f"did you pass (channels, frames)? Transpose it")
    arr = arr.astype(np.float64, copy=False)
    _check_finite(arr, field=field)
    return arr


def _check_finite(arr: np.ndarray, *, field: str = "audio") -> None:
    bad = ~np.isfinite(arr)
    if bad.any():
        count = int(bad.sum())
        frame, channel = (int(i) for i in np.argwhere(bad)[0])
        first = arr[frame, channel]
        raise ParameterError(
            field, f"array of shape {arr.shape} with {count} non-finite sample"
                   f"{'s' if count != 1 else ''}",
            f"finite everywhere; the first non-finite sample is {first!r} at frame "
            f"{frame}, channel {channel} ({count} of {arr.size} samples are NaN or Inf)")


def _peak(arr: np.ndarray) -> float:
    return float(np.max(np.abs(arr))) if arr.size else 0.0


def _dbfs(peak: float) -> float:
    return 20.0 * math.log10(peak) if peak > 0.0 else -math.inf


def _check_sample_rate(sample_rate_hz: object) -> int:
    field = "render.sample_rate_hz"
    if isinstance(sample_rate_hz, (bool, np.bool_)) or not isinstance(
            sample_rate_hz, (int, np.integer)):
        raise ParameterError(field, sample_rate_hz, "a positive integer (Hz)")
    rate = int(sample_rate_hz)
    if not 0 < rate <= MAX_SAMPLE_RATE_HZ:
        raise ParameterError(field, sample_rate_hz,
                             f"a positive integer (Hz), at most {MAX_SAMPLE_RATE_HZ}")
    return rate


def _wav_subtypes() -> list[str]:
    return sorted(sf.available_subtypes("WAV"))


def _check_subtype(subtype: object) -> str:
    allowed = _wav_subtypes()
    if isinstance(subtype, str) and subtype.upper() in allowed:
        name = subtype.upper()
        if sf.check_format("WAV", name):
            return name
    raise ParameterError("subtype", subtype,
                         "None (automatic) or one of the WAV subtypes soundfile can "
                         "write: " + ", ".join(allowed))


# ------------------------------------------------------------------------ normalize
@dataclass(frozen=True)
class NormalizedAudio:
    """Result of :func:`normalize`.

    Attributes
    ----------
    audio : ndarray
        Scaled copy of the input (float64, same shape as the input).
    gain : float
        Linear factor that was applied (``audio = gain * input``).
    peak : float
        Peak absolute value of the *input*, in its physical units.
    peak_dbfs : float
        Peak of the *output* in dBFS (``-inf`` for silence).
    silent : bool
        True when the input is all zeros (then ``gain`` is 1).
    """

    audio: np.ndarray
    gain: float
    peak: float
    peak_dbfs: float
    silent: bool = False


def normalize(audio: np.ndarray, mode: Literal["peak", "none"] = "peak",
              headroom_db: float = 1.0) -> NormalizedAudio:
    """Scale *audio* for writing.

    Parameters
    ----------
    audio : ndarray, shape (n, ch) or (n,)
        Samples in physical units; must be finite.
    mode : {"peak", "none"}
        ``"peak"`` scales so that the output peak is ``-headroom_db`` dBFS;
        ``"none"`` returns an unscaled copy.
    headroom_db : float
        Distance of the output peak below full scale, in dB (finite, >= 0).
        Only used by ``"peak"``.
    """
    if mode not in ("peak", "none"):
        raise ParameterError("mode", mode, 'one of "peak", "none"')
    if (isinstance(headroom_db, (bool, np.bool_))
            or not isinstance(headroom_db, (int, float, np.integer, np.floating))
            or not math.isfinite(float(headroom_db)) or float(headroom_db) < 0):
        raise ParameterError("headroom_db", headroom_db, "a finite number >= 0 (dB)")
    headroom = float(headroom_db)

    arr = np.asarray(audio)
    checked = _as_audio(arr)               # validates; shape (n, ch)
    out_shape = arr.shape
    peak = _peak(checked)
    silent = peak == 0.0
    if mode == "peak" and not silent:
        gain = 10.0 ** (-headroom / 20.0) / peak
    else:
        gain = 1.0
    out = (checked * gain) if gain != 1.0 else checked.copy()
    out = out.reshape(out_shape)
    if not np.all(np.isfinite(out)):  # a tiny non-zero peak times a huge gain
        raise ParameterError("audio", f"peak {peak!r}",
                             "a peak large enough to be scaled without overflow")
    return NormalizedAudio(audio=out, gain=float(gain), peak=peak,
                           peak_dbfs=_dbfs(_peak(out)), silent=silent)


# ------------------------------------------------------------------------ write_wav
@dataclass(frozen=True)
class WavReport:
    """What :func:`write_wav` wrote.

    Attributes
    ----------
    path : Path
        The target file.
    frames, channels : int
        Shape of the written audio.
    subtype : str
        The libsndfile subtype used (e.g. ``"PCM_24"``).
    clipped_samples : int
        Number of samples beyond ±1 that were clipped to full scale (always 0 for
        ``FLOAT``/``DOUBLE``).
    peak : float
        Peak absolute value of the audio given (before any clipping).
    sample_rate_hz : int
        Sample rate written to the header.
    """

    path: Path
    frames: int
    channels: int
    subtype: str
    clipped_samples: int
    peak: float
    sample_rate_hz: int = 0

    @property
    def clipped(self) -> bool:
        return self.clipped_samples > 0

    @property
    def summary(self) -> str:
        text = (f"wrote {self.path} ({self.frames} frames x {self.channels} channel"
                f"{'s' if self.channels != 1 else ''}, {self.subtype}"
                f"{f', {self.sample_rate_hz} Hz' if self.sample_rate_hz else ''}, "
                f"peak {self.peak:.6g} = {_dbfs(self.peak):.2f} dBFS)")
        if self.clipped_samples:
            text += (f"; CLIPPED {self.clipped_samples} sample"
                     f"{'s' if self.clipped_samples != 1 else ''} beyond full scale "
                     f"to +/-1 (normalise first or use subtype FLOAT)")
        return text

    def __str__(self) -> str:
        return self.summary


def write_wav(path: str | os.PathLike, audio: np.ndarray, sample_rate_hz: int,
              subtype: str | None = None) -> WavReport:
    """Write *audio* to a WAV (or FLAC, Ogg Vorbis) file atomically and report what was written.

    Parameters
    ----------
    path : str or PathLike
        Target file ending in ``.wav``, ``.flac`` or ``.ogg`` (the container); its
        directory must exist and be writable; it is new or a regular file.
    audio : ndarray, shape (n, ch) or (n,)
        Finite samples; full scale is ±1.
    sample_rate_hz : int
        Positive integer sample rate.
    subtype : str or None
        A WAV subtype of :func:`soundfile.available_subtypes` (case-insensitive).
        ``None`` picks ``"PCM_24"`` when every ``|sample| <= 1`` and ``"FLOAT"``
        otherwise (``"DOUBLE"`` if a value does not even fit in float32); for
        ``.flac`` ``"PCM_24"``, for ``.ogg`` ``"VORBIS"``.

    Fixed-point subtypes clip samples beyond ±1 to full scale (counted in
    ``clipped_samples``, with a :class:`ClippingWarning`); floating-point subtypes
    keep every value.
    """
    # 1. Validate everything before touching the file system.
    data = _as_audio(audio)
    rate = _check_sample_rate(sample_rate_hz)
    peak = _peak(data)
    if subtype is None:
        if peak > _FLOAT32_MAX:
            subtype_name = "DOUBLE"
        elif peak > 1.0:
            subtype_name = "FLOAT"
        else:
            subtype_name = "PCM_24"
    else:
        subtype_name = _check_subtype(subtype)
    if subtype_name == "FLOAT" and peak > _FLOAT32_MAX:
        raise ParameterError(
            "audio", f"peak {peak!r}",
            f"within the float32 range (|x| <= {_FLOAT32_MAX:.6g}) for subtype FLOAT; "
            "normalise first or use subtype DOUBLE")

    target = check_output_path(path, "output")
    fmt = audio_format(target)
    if fmt != "WAV" and subtype is None:
        subtype_name = _CONTAINER_SUBTYPE[fmt]
    if not sf.check_format(fmt, subtype_name):
        raise ParameterError("subtype", subtype_name, f"a subtype that {fmt} can store: " + ", ".join(sorted(sf.available_subtypes(fmt))))

    clipped = 0
    if subtype_name not in FLOAT_SUBTYPES:
        over = np.abs(data) > 1.0
        clipped = int(np.count_nonzero(over))
        if clipped:
            # Explicit clipping in float64: no value beyond full scale ever reaches
            # libsndfile's float-to-integer conversion, so nothing can wrap around.
            data = np.clip(data, -1.0, 1.0)
    data = np.ascontiguousarray(data)

    def write(tmp: Path) -> None:
        with sf.SoundFile(tmp, mode="w", samplerate=rate, channels=data.shape[1],
                          subtype=subtype_name, format=fmt) as handle:
            handle.write(data)

    # 2. Write to a private temporary next to the target, fsync, rename.
    try:
        atomic_write(target, write, suffix=f".{fmt.lower()}.part")
    except BaseException as exc:
        if isinstance(exc, ReissnerError) or not isinstance(exc, Exception):
            raise  # KeyboardInterrupt, SystemExit, ... propagate unchanged
        if isinstance(exc, OSError) and not isinstance(exc, sf.LibsndfileError):
            raise AudioIOError(f"cannot write {target}: {exc}") from exc
        raise AudioIOError(
            f"cannot write {target} as {fmt} {subtype_name}: {exc}") from exc

    report = WavReport(path=target, frames=int(data.shape[0]), channels=int(data.shape[1]),
                       subtype=subtype_name, clipped_samples=clipped, peak=peak,
                       sample_rate_hz=rate)
    if clipped:
        warnings.warn(report.summary, ClippingWarning, stacklevel=2)
    return report


# ---------------------------------------------------------------------- wav_bytes
def wav_bytes(audio: np.ndarray, sample_rate_hz: int) -> bytes:
    """A 16-bit PCM WAV file in memory (for an inline player), full scale at ±1.

    Samples beyond ±1 are clipped (the caller scales: :func:`normalize`); the input is
    checked as by :func:`write_wav` (finite, ``(frames, channels)``).

    Examples
    --------
    >>> len(wav_bytes(np.zeros(10), 48000))  # a 44-byte header and 10 two-byte frames
    64
    """
    import io

    arr = _as_audio(audio)
    rate = _check_sample_rate(sample_rate_hz)
    pcm = np.round(np.clip(arr, -1.0, 1.0) * 32767.0).astype("<i2")
    buf = io.BytesIO()
    sf.write(buf, pcm, rate, subtype="PCM_16", format="WAV")
    return buf.getvalue()


# ------------------------------------------------------------------------- read_wav
def read_wav(path: str | os.PathLike) -> tuple[np.ndarray, int]:
    """Read a WAV (or any libsndfile) file as float64 ``(frames, channels)``.

    Returns ``(audio, sample_rate_hz)``; integer formats are scaled to ±1.
    """
    try:
        name = os.fspath(path)
    except TypeError:
        raise ParameterError("path", path, "a file path (str or os.PathLike)") from None
    if not os.path.isfile(name):
        raise ParameterError("path", str(name), "an existing audio file")
    try:
        data, rate = sf.read(name, dtype="float64", always_2d=True)
    except (sf.LibsndfileError, RuntimeError, OSError) as exc:
        raise AudioIOError(f"cannot read {name}: {exc}") from exc
    return data, int(rate)
