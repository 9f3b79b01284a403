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

from ..audio._paths import atomic_write, audio_format, check_output_path
from ..audio.wav_io import WavReport, normalize, wav_bytes, write_wav
from ..errors import ParameterError
from .scene import Scene
from .step_switching import steps_taken
from .synth import Synth

BLOCK_FRAMES = 1024
#: Longest audio a :meth:`RenderResult._repr_html_` player embeds (s): 60 s of stereo is ~15 MB.
HTML_MAX_S = 60.0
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
        Simulation steps per output sample (a run on ``render.step_switch``: its planned K,
        the steps it took in :attr:`steps_per_sample`).
    dt_s : float
        Simulation step (s) at ``oversample``.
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
    step_changes : tuple of (float, int)
        A run that changed its step (``render.step_switch``, docs/theory.md §15.13): ``(time_s,
        k)`` of each change (simulated time; the latest 64 kept), ``n_step_changes`` of them
        in all; empty for a run at one K.
    steps_per_sample : float
        Simulation steps taken per output sample, on average (``oversample`` at one K).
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
    step_changes: tuple = ()
    n_step_changes: int = 0
    steps_per_sample: float = 0.0

    def steps_taken(self) -> str | None:
        """A run that changed its step: ``"K 2→1 at 0.299 s, 1.1 steps/sample"`` (the first
        three of the changes kept, the mean steps per output sample); None for a run at one K."""
        if not self.n_step_changes:
            return None
        parts = [f"{self.oversample if k == 1 else 1}→{k} at {t:.3g} s" for t, k in self.step_changes[:3]]
        more = f" (+{self.n_step_changes - len(parts)} more)" if self.n_step_changes > len(parts) else ""
        return f"K {', '.join(parts)}{more}, {self.steps_per_sample:.3g} steps/sample"

    def step_text(self, k_prefix: str = "", k_suffix: str = "") -> str:
        """``"{k_prefix}2{k_suffix} (10.4 us)"``, or for a run that changed its step
        ``"K 2→1 at 0.299 s, 1.1 steps/sample (10.4 us at K = 2)"`` (:meth:`steps_taken`)."""
        taken = self.steps_taken()
        us = f"{self.dt_s * 1e6:.3g} us"
        return f"{k_prefix}{self.oversample}{k_suffix} ({us})" if taken is None else f"{taken} ({us} at K = {self.oversample})"

    @property
    def duration_s(self) -> float:
        return self.audio.shape[0] / self.sample_rate_hz

    @property
    def realtime_factor(self) -> float:
        """Seconds of audio per second of computation."""
        return self.duration_s / self.wall_time_s if self.wall_time_s > 0 else math.inf

    def summary(self) -> str:
        """One line: scheme, length, channels, rate, step, speed, peak and gain."""
        gain = f", gain {self.gain:.4g}" if self.normalize == "peak" else ", physical units"
        return (f"{self.scheme}: {self.duration_s:.4g} s, {self.audio.shape[1]} ch at {self.sample_rate_hz:g} Hz, "
                f"{self.step_text('K = ')}, {self.realtime_factor:.2f}x real time; "
                f"peak {self.peak:.4g}{gain}")  # fmt: skip

    def _repr_html_(self) -> str:
        """An inline audio player (a 16-bit WAV data URI) and :meth:`summary`, for Jupyter
        (no IPython import). The first :data:`HTML_MAX_S` seconds are embedded; audio in
        physical units is scaled to full scale for listening."""
        import base64
        import html

        frames = min(self.audio.shape[0], int(HTML_MAX_S * self.sample_rate_hz))
        x = self.audio[:frames]
        note = ""
        if self.normalize != "peak":
            peak = float(np.max(np.abs(x))) if x.size else 0.0
            x = x / peak * 10 ** (-1 / 20) if peak > 0 else x
            note = " (scaled to -1 dBFS for listening)"
        if frames < self.audio.shape[0]:
            note += f" (the first {HTML_MAX_S:g} s)"
        data = base64.b64encode(wav_bytes(x, int(round(self.sample_rate_hz)))).decode("ascii")
        return (f'<div><audio controls src="data:audio/wav;base64,{data}"></audio>'
                f"<br><code>{html.escape(self.summary() + note)}</code></div>")  # fmt: skip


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
    synth.prepare(fs, BLOCK_FRAMES, warm_3d=False)  # every excitation known: no live event leaves the plane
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
    changes, n_changes, steps = steps_taken(synth, done)  # (render.step_switch: the steps it took)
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
        step_changes=changes,
        n_step_changes=n_changes,
        steps_per_sample=steps,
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
    """:func:`render`, then write the sound file (atomically) and optionally a diagnostics CSV.

    Every output path is checked before the render (:func:`check_outputs`): nothing is
    written if a path is refused or the render fails; the CSV is written atomically too.
    The container follows the name (``.wav``, ``.flac``, ``.ogg``).
    """
    scene, preset_path = _scene_and_source(preset, overrides)
    path, diag = check_outputs(scene, path, diagnostics_path, preset_path)
    result = render(
        scene, progress=progress,
        diagnostics_every_s=diagnostics_every_s if diag is not None else None,
    )  # fmt: skip
    subtype = None
    if result.normalize == "none" and audio_format(path) == "WAV":  # physical units stay float
        peak = float(np.max(np.abs(result.audio))) if result.audio.size else 0.0
        f32 = np.finfo(np.float32)
        subtype = "FLOAT" if peak == 0.0 or f32.tiny <= peak <= f32.max else "DOUBLE"  # write the peak we report
    result.wav = write_wav(path, result.audio, int(round(result.sample_rate_hz)), subtype)
    if diag is not None:
        write_csv(diag, DIAGNOSTIC_COLUMNS, result.diagnostics)
    return result


def _scene_and_source(preset: str | Path | Scene, overrides: dict | None) -> tuple[Scene, Path | None]:
    if isinstance(preset, Scene):
        if overrides:
            raise ParameterError("overrides", overrides, "None for a Scene (overrides apply to presets)")
        return preset, None
    from ..presets.loader import find_preset, load_preset

    source = find_preset(preset)
    return load_preset(source, overrides), source


def check_outputs(scene: Scene, path: str | Path, diagnostics_path: str | Path | None = None,
                  preset_path: str | Path | None = None) -> tuple[Path, Path | None]:  # fmt: skip
    """Check a render's output paths before any work (:func:`~reissner_audio.audio._paths.check_output_path`):
    the sound file (``output``: ``.wav``, ``.flac`` or ``.ogg``) and the CSV
    (``diagnostics``) are each a new name or a regular file in a writable folder, not
    the same file, and neither the preset file nor a force's signal file.

    Returns the two paths (``~`` expanded)."""
    inputs = [preset_path, *(e.signal for e in scene.excitations if isinstance(getattr(e, "signal", None), (str, Path)) and e.signal != "input")]
    out = check_output_path(path, "output", inputs=inputs)
    audio_format(out)
    diag = None
    if diagnostics_path is not None:
        diag = check_output_path(diagnostics_path, "diagnostics", inputs=inputs, others=[("output", out)])
    return out, diag


def write_csv(path: Path, columns: tuple[str, ...], data: np.ndarray) -> None:
    """Write a CSV atomically (a private temporary beside it, then a rename)."""

    def write(tmp: Path) -> None:
        with open(tmp, "w", encoding="utf-8") as f:
            f.write(",".join(columns) + "\n")
            np.savetxt(f, data, delimiter=",", fmt="%.17g")

    atomic_write(check_output_path(path, "diagnostics"), write, suffix=".csv.part", field="diagnostics")
