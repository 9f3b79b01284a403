"""One-shot rendering: a scene (or preset) to audio, and audio to a WAV file.

Examples
--------
>>> import reissner_audio as ra
>>> result = ra.render("steel-bar", {"render.duration_s": 0.05, "beam.elements": 8})
>>> result.audio.shape[1]          # one channel per pickup
2
"""
from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..audio.wav_io import WavReport, normalize, write_wav
from ..errors import ParameterError
from .scene import Scene
from .synth import Synth

BLOCK_FRAMES = 1024
DECAY_DB = 60.0  # render.tail = "decay" stops once the last DECAY_WINDOW_S are this far below the peak
DECAY_WINDOW_S = 0.02


@dataclass
class RenderResult:
    """A finished render.

    Attributes
    ----------
    audio : ndarray (n_frames, n_channels)
        Normalised audio (``normalize = "peak"``) or physical units (``"none"``).
    sample_rate_hz : float
    gain : float
        Factor applied by normalisation (1 for ``"none"``).
    peak : float
        Peak of the physical signal before normalisation (pickup units).
    oversample : int
        Simulation steps per output sample.
    dt_s : float
        Simulation step (s).
    scheme : str
    diagnostics : ndarray (n, 8) or None
        Columns ``time_s, energy_j, angular_momentum_x/y/z, linear_momentum_x/y/z``.
    wall_time_s : float
        CPU wall time of the synthesis (s).
    normalize : {"peak", "none"}
    wav : WavReport or None
        Set by :func:`render_to_wav`.
    ending : {"decayed", "faded", "cut"}
        How the render ended (``render.tail``; a ``"decay"`` render that reached
        ``max_duration_s`` before decaying is faded).
    """

    audio: np.ndarray
    sample_rate_hz: float
    gain: float
    peak: float
    oversample: int
    dt_s: float
    scheme: str
    diagnostics: np.ndarray | None = None
    wall_time_s: float = 0.0
    normalize: str = "peak"
    wav: WavReport | None = field(default=None)
    ending: str = "cut"

    @property
    def duration_s(self) -> float:
        return self.audio.shape[0] / self.sample_rate_hz

    @property
    def realtime_factor(self) -> float:
        """Seconds of audio per second of computation."""
        return self.duration_s / self.wall_time_s if self.wall_time_s > 0 else math.inf


DIAGNOSTIC_COLUMNS = (
    "time_s", "energy_j",
    "angular_momentum_x", "angular_momentum_y", "angular_momentum_z",
    "linear_momentum_x", "linear_momentum_y", "linear_momentum_z",
)  # fmt: skip


def render(
    preset: str | Path | Scene,
    overrides: dict | None = None,
    *,
    progress: Callable[[int, int], None] | None = None,
    diagnostics_every_s: float | None = None,
) -> RenderResult:
    """Render a scene, a preset name or a preset file to audio.

    Parameters
    ----------
    preset : str, Path or Scene
        A shipped preset name (``"steel-bar"``), a TOML path, or a Scene.
    overrides : dict, optional
        Dotted keys as for ``--set`` (``{"render.duration_s": 0.5}``); presets only.
    progress : callable (frames_done, frames_total), optional
        Called after every block.
    diagnostics_every_s : float, optional
        Also record energy and momenta this often (s).

    Returns
    -------
    RenderResult

    Raises
    ------
    ParameterError, PresetError
        Bad input (the field is named).
    InstabilityError
        The scheme blew up.

    Notes
    -----
    A nonlinear scene without a chosen scheme that moves in a plane renders with
    ``"lgvi-planar"`` at the 3D scheme's step (the :class:`Synth` does it,
    :func:`~reissner_audio.engine.planner.planar_equivalent`): the same signal, 2–2.5× faster;
    ``RenderResult.scheme`` says which scheme ran.
    """
    import time

    if isinstance(preset, Scene):
        if overrides:
            raise ParameterError("overrides", overrides, "None for a Scene (overrides apply to presets)")
        scene = preset
    else:
        from ..presets.loader import load_preset

        scene = load_preset(preset, overrides)
    synth = Synth(scene)  # a planar scene runs on SE(2), the same signal (Synth docstring)
    fs = scene.render.sample_rate_hz
    synth.prepare(fs, BLOCK_FRAMES)
    settings = scene.render
    n_out = int(round(settings.duration_s * fs))
    lead = int(round(synth.latency_frames))  # the anti-alias filter's delay, removed below
    decay = settings.tail == "decay"
    total = (int(round(settings.max_duration_s * fs)) if decay else n_out) + lead
    raw = np.zeros((total, synth.n_channels))
    window = max(1, int(round(DECAY_WINDOW_S * fs)))
    floor = 10.0 ** (-DECAY_DB / 20.0)
    peak = 0.0
    ending = settings.tail
    every = None
    if diagnostics_every_s is not None:
        if not (isinstance(diagnostics_every_s, (int, float)) and math.isfinite(diagnostics_every_s) and diagnostics_every_s > 0):
            raise ParameterError("diagnostics_every_s", diagnostics_every_s, "a positive time (s)")
        every = max(1, int(round(diagnostics_every_s * fs)))
    rows = []

    def snapshot() -> None:
        d = synth.diagnostics()
        rows.append([synth.frames_done / fs, d.energy_j, *d.angular_momentum, *d.linear_momentum])

    t0 = time.perf_counter()
    if every is not None:
        snapshot()
    done = 0
    while done < total:
        m = min(BLOCK_FRAMES, total - done)
        if every is not None:
            m = min(m, every - done % every)
        synth.process(m, out=raw[done : done + m])
        peak = max(peak, float(np.max(np.abs(raw[max(done, lead) : done + m]), initial=0.0)))
        done += m
        if decay and done >= n_out + lead and np.max(np.abs(raw[done - window : done])) <= floor * peak:
            ending = "decayed"
            break
        if every is not None and done % every == 0:
            snapshot()
        if progress is not None:
            progress(done, total)
    wall = time.perf_counter() - t0
    audio = raw[lead:done]
    if ending != "cut" and ending != "decayed":  # "fade", or a decay cut short by max_duration_s
        ending = "faded"
        fade_out(audio, int(round(settings.fade_s * fs)))
    norm = normalize(audio, scene.render.normalize)
    return RenderResult(
        audio=norm.audio,
        sample_rate_hz=fs,
        gain=norm.gain,
        peak=norm.peak,
        oversample=synth.oversample,
        dt_s=synth.dt_s,
        scheme=synth.scene.render.scheme_name,  # after planning, for model = "auto"
        diagnostics=np.array(rows) if every is not None else None,
        wall_time_s=wall,
        normalize=synth.scene.render.normalize,
        ending=ending,
    )


def fade_out(audio: np.ndarray, frames: int) -> None:
    """Raised-cosine fade to zero over the last ``frames`` frames, in place."""
    frames = min(frames, audio.shape[0])
    if frames > 0:
        g = 0.5 * (1.0 + np.cos(np.pi * np.arange(1, frames + 1) / frames))
        audio[-frames:] *= g[:, None]


def render_to_wav(
    preset: str | Path | Scene,
    path: str | Path,
    overrides: dict | None = None,
    *,
    progress: Callable[[int, int], None] | None = None,
    diagnostics_path: str | Path | None = None,
    diagnostics_every_s: float = 1e-3,
) -> RenderResult:
    """:func:`render`, then write the WAV (atomically) and optionally a diagnostics CSV.

    Nothing is written if the render fails; the CSV is written atomically too.
    """
    path = Path(path)
    _check_output_dir(path, "output")
    if diagnostics_path is not None:
        _check_output_dir(Path(diagnostics_path), "diagnostics")
    result = render(
        preset, overrides, progress=progress,
        diagnostics_every_s=diagnostics_every_s if diagnostics_path is not None else None,
    )  # fmt: skip
    subtype = "FLOAT" if result.normalize == "none" else None  # physical units stay float
    result.wav = write_wav(path, result.audio, int(round(result.sample_rate_hz)), subtype)
    if diagnostics_path is not None:
        write_csv(Path(diagnostics_path), DIAGNOSTIC_COLUMNS, result.diagnostics)
    return result


def _check_output_dir(path: Path, field_name: str) -> None:
    parent = path.expanduser().resolve().parent
    if not parent.is_dir():
        raise ParameterError(field_name, str(path), f"a file in an existing folder ({parent} does not exist)")


def write_csv(path: Path, columns: tuple[str, ...], data: np.ndarray) -> None:
    """Write a CSV atomically (temporary file, then rename)."""
    import os
    import tempfile

    fd, tmp = tempfile.mkstemp(dir=str(path.expanduser().resolve().parent), suffix=".csv.part")
    try:
        with os.fdopen(fd, "w") as f:
            f.write(",".join(columns) + "\n")
            np.savetxt(f, data, delimiter=",", fmt="%.17g")
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
