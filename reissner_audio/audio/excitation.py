"""Excitations in physical units: strike, hammer, pluck, force (docs/theory.md §8).

Each excitation is a small validated dataclass. Strike, pluck and force are load
*signals*: they fill, for any range of global step indices, the force (N) that the
scheme applies along ``direction`` — as exact cell averages of an analytic profile, so
the impulse delivered is exact and the same at every sample rate and block size. The
hammer is a mass on a Hertzian felt coupled to the beam inside the step loop.

Field names match the preset keys of ``[[excitation]]``.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import ClassVar

import numpy as np

from ._excitation_kernels import force_cells, one_minus_cosine_cells
from ..errors import ParameterError


def _finite(name: str, value, lo: float | None = None, lo_open: bool = False, hi: float | None = None) -> float:
    ok = not isinstance(value, bool) and isinstance(value, (int, float, np.floating, np.integer))
    x = float(value) if ok else float("nan")
    if ok and math.isfinite(x) and (lo is None or (x > lo if lo_open else x >= lo)) and (hi is None or x <= hi):
        return x
    rng = []
    if lo is not None:
        rng.append(f"{'>' if lo_open else '>='} {lo:g}")
    if hi is not None:
        rng.append(f"<= {hi:g}")
    raise ParameterError(name, value, "a finite number" + (" " + " and ".join(rng) if rng else ""))


#: Smallest strike impulse (N·s), pluck displacement (m) and hammer speed (m/s) accepted.
#: A weaker excitation starts the state so close to float64's subnormal range (< 2.2e-308)
#: that the render slows down tens of times and a FLOAT file cannot hold the signal
#: (docs/hostile-inputs.md); a linear scene scales with the strength anyway.
MIN_STRENGTH = 1e-100


def _strength(name: str, value, hi: float | None = None) -> float:
    x = _finite(name, value, 0.0, lo_open=True, hi=hi)
    if x < MIN_STRENGTH:
        raise ParameterError(name, value, f"at least {MIN_STRENGTH:g} (weaker drives the state into subnormal numbers)")
    return x


def surface_offset(name: str, value) -> tuple[float, float]:
    """A contact point ``[y, z]`` (m) in the section plane, material frame (ParameterError
    naming ``name``)."""
    try:
        o = np.asarray(value, dtype=np.float64).reshape(-1)
    except (TypeError, ValueError):
        o = np.zeros(0)
    if o.shape != (2,) or not np.all(np.isfinite(o)) or np.any(np.abs(o) > 1.0):
        raise ParameterError(name, value, "[y, z]: 2 finite numbers (m) in the section plane, material frame")
    return float(o[0]), float(o[1])


def unit_direction(name: str, value) -> np.ndarray:
    """A nonzero spatial 3-vector, normalised (ParameterError naming ``name``)."""
    try:
        d = np.asarray(value, dtype=np.float64).reshape(-1)
    except (TypeError, ValueError):
        d = np.zeros(0)
    if d.shape != (3,) or not np.all(np.isfinite(d)) or not np.linalg.norm(d) > 0:
        raise ParameterError(name, value, "a nonzero vector of 3 finite numbers [x, y, z]")
    return d / np.linalg.norm(d)


@dataclass(frozen=True)
class Excitation:
    """Common fields: start time (s), position along the beam (m), spatial direction, and
    the contact point ``surface_offset_m = [y, z]`` (m) in the section plane (material
    frame, default the centreline): off the axis the force also applies the moment
    ``r × F`` (with ``r`` turned by the section's rest rotation; docs/presets.md)."""

    time_s: float = 0.0
    position_m: float = 0.0
    direction: tuple[float, float, float] = (0.0, 0.0, 1.0)
    width_m: float = 0.0
    name: str = "excitation"
    surface_offset_m: tuple[float, float] = (0.0, 0.0)

    kind: ClassVar[str] = ""

    def __post_init__(self) -> None:
        p = self.name + "."
        object.__setattr__(self, "time_s", _finite(p + "time_s", self.time_s, 0.0))
        object.__setattr__(self, "position_m", _finite(p + "position_m", self.position_m, 0.0))
        object.__setattr__(self, "width_m", _finite(p + "width_m", self.width_m, 0.0))
        object.__setattr__(self, "direction", tuple(unit_direction(p + "direction", self.direction)))
        object.__setattr__(self, "surface_offset_m", surface_offset(p + "surface_offset_m", self.surface_offset_m))

    @property
    def end_s(self) -> float:
        """Time after which the excitation applies no load (s); inf if unbounded."""
        return self.time_s

    def fill(self, step0: int, dt_s: float, out: np.ndarray) -> None:
        """Write the force (N) of steps ``step0 …`` into ``out`` (no allocation)."""
        out[:] = 0.0


@dataclass(frozen=True)
class Strike(Excitation):
    """A raised-cosine force pulse of total impulse ``impulse_ns`` (N·s).

    Parameters
    ----------
    impulse_ns : float
        Impulse (N·s), at least :data:`MIN_STRENGTH` (1e-100).
    duration_s : float
        Pulse length (s), > 0; shorter is brighter (contact of a hard mallet ~0.2 ms).
    width_m : float
        0: point load between the two nearest nodes; else a Hann window of this full
        width (m).
    """

    impulse_ns: float = 1e-3
    duration_s: float = 5e-4
    kind: ClassVar[str] = "strike"

    def __post_init__(self) -> None:
        super().__post_init__()
        p = self.name + "."
        object.__setattr__(self, "impulse_ns", _strength(p + "impulse_ns", self.impulse_ns))
        object.__setattr__(self, "duration_s", _finite(p + "duration_s", self.duration_s, 0.0, lo_open=True, hi=10.0))

    @property
    def end_s(self) -> float:
        return self.time_s + self.duration_s

    def fill(self, step0: int, dt_s: float, out: np.ndarray) -> None:
        T = self.duration_s
        one_minus_cosine_cells(self.time_s, T, self.impulse_ns / T, 2 * math.pi / T, step0, dt_s, out)


@dataclass(frozen=True)
class Pluck(Excitation):
    """Pull the beam at a point by the static force that displaces the linearised beam
    by ``displacement_m`` there, over ``duration_s`` (half-cosine ramp), then let go.

    The beam must be held (a clamped or pinned end). The force amplitude is set by the
    scene from the beam's static compliance; the release is at ``time_s + duration_s``.
    """

    displacement_m: float = 1e-3
    duration_s: float = 0.01
    force_n: float = 0.0  # filled in by the scene from the beam's compliance
    kind: ClassVar[str] = "pluck"

    def __post_init__(self) -> None:
        super().__post_init__()
        p = self.name + "."
        object.__setattr__(self, "displacement_m", _strength(p + "displacement_m", self.displacement_m))
        object.__setattr__(self, "duration_s", _finite(p + "duration_s", self.duration_s, 0.0, lo_open=True, hi=10.0))

    @property
    def end_s(self) -> float:
        return self.time_s + self.duration_s

    def fill(self, step0: int, dt_s: float, out: np.ndarray) -> None:
        T = self.duration_s
        one_minus_cosine_cells(self.time_s, T, 0.5 * self.force_n, math.pi / T, step0, dt_s, out)


#: Most frames of a force signal WAV that are read (2 GB of float64 would be 2**28).
MAX_SIGNAL_FRAMES = 1 << 25


def _read_first_channel(sf, path: Path, read_s: float | None, field_name: str) -> tuple[np.ndarray, float]:
    """The first channel of a sound file, up to ``read_s`` seconds, decoded in blocks."""
    with sf.SoundFile(str(path)) as f:
        rate = float(f.samplerate)
        n = f.frames if read_s is None else min(f.frames, math.ceil(read_s * rate) + 2)
        if n > MAX_SIGNAL_FRAMES:
            raise ParameterError(field_name, f"{n} frames", f"a signal of at most {MAX_SIGNAL_FRAMES} frames "
                                 f"({MAX_SIGNAL_FRAMES / rate:.0f} s at {rate:g} Hz) to read")  # fmt: skip
        x = np.empty(n)
        done = 0
        for block in f.blocks(blocksize=1 << 16, dtype="float64", always_2d=True, frames=n):
            x[done : done + len(block)] = block[:, 0]
            done += len(block)
    return x[:done], rate


@dataclass(frozen=True)
class Force(Excitation):
    """An arbitrary force signal at a point: the beam as a resonator driven by a sound.

    Parameters
    ----------
    signal : ndarray or str
        Samples (N after ``gain_n``), or the path of a WAV file (mono, or the first
        channel), or ``"input"`` for the live ``force`` argument of ``Synth.process``.
    signal_rate_hz : float
        Sample rate of an array signal (Hz); a WAV file brings its own.
    gain_n : float
        Newtons per unit sample (a WAV's full scale is 1).
    read_s : float, optional
        Read only this much of a WAV signal (s, from its start; a preset passes its
        ``render.duration_s``): the file is decoded block by block, its first channel
        only, so memory follows what the render needs. At most
        :data:`MAX_SIGNAL_FRAMES` frames are read.
    """

    signal: object = None
    signal_rate_hz: float = 48_000.0
    gain_n: float = 1.0
    read_s: float | None = None
    samples: np.ndarray = field(default=None, repr=False, compare=False)  # resolved signal
    kind: ClassVar[str] = "force"

    def __post_init__(self) -> None:
        super().__post_init__()
        p = self.name + "."
        object.__setattr__(self, "gain_n", _finite(p + "gain_n", self.gain_n))
        if isinstance(self.signal, str) and self.signal == "input":
            object.__setattr__(self, "samples", np.zeros(0))
            return
        if isinstance(self.signal, (str, Path)):
            import soundfile as sf

            path = Path(self.signal)
            if not path.is_file():
                raise ParameterError(p + "signal", str(self.signal), "an existing WAV file, an array, or 'input'")
            read_s = None if self.read_s is None else _finite(p + "read_s", self.read_s, 0.0)
            try:
                x, rate_hz = _read_first_channel(sf, path, read_s, p + "signal")
            except ParameterError:
                raise
            except Exception as exc:  # soundfile raises its own error types
                raise ParameterError(p + "signal", str(self.signal), f"a readable sound file ({exc})") from None
        else:
            try:
                x = np.asarray(self.signal, dtype=np.float64).reshape(-1)
            except (TypeError, ValueError):
                raise ParameterError(p + "signal", type(self.signal).__name__, "an array of numbers, a WAV path or 'input'") from None
            rate_hz = _finite(p + "signal_rate_hz", self.signal_rate_hz, 0.0, lo_open=True)
        if x.size == 0 or not np.all(np.isfinite(x)):
            raise ParameterError(p + "signal", f"<{x.size} samples>", "a non-empty signal of finite samples")
        object.__setattr__(self, "signal_rate_hz", rate_hz)
        object.__setattr__(self, "samples", np.ascontiguousarray(x * self.gain_n))

    @property
    def live(self) -> bool:
        """True for ``signal = "input"``: samples come from ``Synth.process(force=...)``."""
        return isinstance(self.signal, str) and self.signal == "input"

    @property
    def end_s(self) -> float:
        if self.live:
            return math.inf
        return self.time_s + self.samples.size / self.signal_rate_hz

    def fill(self, step0: int, dt_s: float, out: np.ndarray) -> None:
        if self.live:
            out[:] = 0.0  # the synth writes live input itself
            return
        force_cells(self.samples, self.signal_rate_hz, self.time_s, step0, dt_s, out)


@dataclass(frozen=True)
class Hammer(Excitation):
    """A mass thrown at the beam through a Hertzian felt, ``F = k [δ]₊^p``.

    Parameters
    ----------
    mass_kg : float
        Hammer mass (kg), > 0.
    speed_m_s : float
        Speed at contact (m/s), from :data:`MIN_STRENGTH` (1e-100) to 1000, along ``direction``.
    stiffness : float
        Felt stiffness k (N/m^p), > 0.
    exponent : float
        Felt exponent p in [1, 5] (1.5 is Hertz for a sphere; piano felts 2–3.5).

    The hammer touches the beam at ``time_s`` and leaves by itself when the felt
    decompresses and it moves away. Off the axis (``surface_offset_m``) it meets the
    surface point ``x + R r`` (``R`` the section's rotation now, interpolated between the
    two nearest nodes): the felt is compressed at that point along ``direction`` and
    the force there also applies the moment ``(R r) × F``.
    """

    mass_kg: float = 0.01
    speed_m_s: float = 1.0
    stiffness: float = 1e8
    exponent: float = 1.5
    kind: ClassVar[str] = "hammer"

    def __post_init__(self) -> None:
        super().__post_init__()
        p = self.name + "."
        object.__setattr__(self, "mass_kg", _finite(p + "mass_kg", self.mass_kg, 0.0, lo_open=True))
        object.__setattr__(self, "speed_m_s", _strength(p + "speed_m_s", self.speed_m_s, hi=1000.0))
        object.__setattr__(self, "stiffness", _finite(p + "stiffness", self.stiffness, 0.0, lo_open=True))
        object.__setattr__(self, "exponent", _finite(p + "exponent", self.exponent, 1.0, hi=5.0))

    @property
    def end_s(self) -> float:
        return math.inf  # leaves by itself; the kernel knows when

    def contact_time_estimate_s(self, beam_stiffness_n_m: float = 0.0) -> float:
        """Hertzian contact time against a rigid wall (s) (Hunt & Crossley / Johnson):
        ``t_c ≈ 3.2 (m/k)^(1/(p+1)) v^((1−p)/(1+p))`` for p = 1.5; a rough estimate."""
        p = self.exponent
        return 3.2 * (self.mass_kg / self.stiffness) ** (1 / (p + 1)) * self.speed_m_s ** ((1 - p) / (1 + p))


KINDS: dict[str, type[Excitation]] = {c.kind: c for c in (Strike, Hammer, Pluck, Force)}
