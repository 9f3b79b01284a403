"""Nonlinear against linear: the same beam rendered by both models, by ear and by eye.

For each excitation factor ``A`` (which scales every excitation's strength: a strike's
``impulse_ns``, a hammer's ``speed_m_s``, a pluck's ``displacement_m``, a force's
``gain_n``) :func:`compare` renders

* the geometrically exact model with the preset's scheme, and
* its linearisation on the SAME discretisation, ``render.model = "linear"``,
  ``render.scheme = "modal-leapfrog"``: the modal model with the explicit scheme's own
  time map at the same oversampling K, so that at vanishing amplitude the two agree
  sample by sample and what differs is what geometry does,

both in physical units (``render.normalize = "none"``). It writes a WAV pair per
amplitude, scaled by ONE common gain (the louder of the two at −1 dBFS) so that a
difference in loudness stays audible, five figures (spectrograms, pitch glide, the
partials the linear model lacks, the backbone, energy), a JSON summary and
``index.html`` (:mod:`.listen`: each pair in audio players beside the figures and the
numbers), and returns the numbers behind the figures.

Nothing half-written: every input is checked (and every scene built) before the first
render; the files are written into a temporary sibling folder of the output, which is
renamed into place at the end (if the output folder exists already, each file is moved
into it with an atomic rename). On any failure the temporary folder is removed and the
output folder is left as it was. This module prints nothing.

Examples
--------
>>> from reissner_audio.studies.compare import strength_overrides
>>> import reissner_audio as ra
>>> strength_overrides(ra.load_preset("steel-bar"), 10.0)
{'excitation[0].impulse_ns': 0.02}
"""
from __future__ import annotations

import json
import math
import numbers
import os
import re
import shutil
import tempfile
from collections.abc import Callable, Mapping, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from . import analysis
from .listen import PAGE_NAME, compare_page
from ..audio._paths import refuse_special
from ..audio.wav_io import AudioIOError, write_wav
from ..errors import ParameterError
from ..audio.excitation import Force, Hammer, Pluck, Strike
from ..model.linear import linear_model
from ..presets.loader import load_preset
from ..engine.renderer import RenderResult, render
from ..engine.scene import Scene

__all__ = [
    "STRENGTH_KEYS", "DEFAULT_AMPLITUDES", "strength_overrides", "PairRender", "render_pair",
    "AmplitudeResult", "CompareResult", "compare", "check_amplitudes", "fundamental_of",
    "fundamental_tracks", "default_amplitudes",
]

#: The key that sets each excitation kind's strength.
STRENGTH_KEYS = {"strike": "impulse_ns", "hammer": "speed_m_s", "pluck": "displacement_m", "force": "gain_n"}

#: Excitation factors that show the effect for each shipped preset (others: 0.1 1 3).
DEFAULT_AMPLITUDES: dict[str, tuple[float, ...]] = {
    "steel-bar": (1.0, 30.0, 100.0),
    "pinned-strip": (0.01, 0.1, 1.0),
    "glockenspiel-bar": (0.1, 1.0, 3.0),
    "chime-tube": (0.1, 1.0, 3.0),
    "ruler-twang": (0.1, 1.0, 2.0),
    "steel-string": (0.1, 1.0, 3.0),
    "whirling-rod": (0.1, 0.5, 1.0),
}
FALLBACK_AMPLITUDES = (0.1, 1.0, 3.0)

LINEAR_SCHEME = "modal-leapfrog"


def default_amplitudes(name: str) -> tuple[float, ...]:
    """The excitation factors :func:`compare` uses for a preset when none are given."""
    return DEFAULT_AMPLITUDES.get(Path(str(name)).stem, FALLBACK_AMPLITUDES)


def check_amplitudes(amplitudes: object) -> tuple[float, ...]:
    """Excitation factors, sorted: at least one, each finite and > 0, all distinct.

    Raises
    ------
    ParameterError
        Field ``"--amplitudes"``.
    """
    allowed = "one or more distinct finite numbers > 0 (factors on the preset's excitation strength)"
    if isinstance(amplitudes, (str, bytes)) or not isinstance(amplitudes, (Sequence, np.ndarray)):
        raise ParameterError("--amplitudes", amplitudes, allowed)
    vals = list(amplitudes)
    if not vals:
        raise ParameterError("--amplitudes", vals, allowed)
    out = []
    for v in vals:
        if isinstance(v, (bool, np.bool_)) or not isinstance(v, numbers.Real) or not math.isfinite(float(v)) or not float(v) > 0:
            raise ParameterError("--amplitudes", vals, allowed)
        out.append(float(v))
    if len(set(out)) != len(out):
        raise ParameterError("--amplitudes", vals, allowed + "; a factor is repeated")
    return tuple(sorted(out))


def strength_overrides(scene: Scene, amplitude: float) -> dict[str, float]:
    """Overrides ``excitation[i].<strength key>`` that scale every excitation of
    ``scene`` by ``amplitude`` (dimensionless)."""
    out = {}
    for i, e in enumerate(scene.excitations):
        if isinstance(e, Strike):
            key, base = "impulse_ns", e.impulse_ns
        elif isinstance(e, Hammer):
            key, base = "speed_m_s", e.speed_m_s
        elif isinstance(e, Pluck):
            key, base = "displacement_m", e.displacement_m
        elif isinstance(e, Force):
            key, base = "gain_n", e.gain_n
        else:  # pragma: no cover - a new kind must say what its strength is
            raise ParameterError(f"excitation[{i}].kind", e.kind, "one of " + ", ".join(STRENGTH_KEYS))
        out[f"excitation[{i}].{key}"] = float(base) * float(amplitude)
    return out


def _scenes(preset, overrides: Mapping, amplitude: float, duration_s: float | None) -> tuple[Scene, Scene, dict, dict]:
    """The nonlinear and linear scenes at one amplitude and their overrides."""
    base = load_preset(preset, dict(overrides))
    common = dict(overrides)
    common.update(strength_overrides(base, amplitude))
    common["render.normalize"] = "none"
    common["render.tail"] = "cut"  # the two renders have one length
    if duration_s is not None:
        common["render.duration_s"] = duration_s
    nl_over = dict(common)
    if base.render.model != "nonlinear":  # a linear preset: compare its nonlinear self
        nl_over["render.model"] = "nonlinear"
        nl_over["render.scheme"] = "lgvi"
        nl_over["render.scheme_options"] = {}  # options belong to the scheme replaced
    nl = load_preset(preset, nl_over)
    k = nl.oversampling()[0]
    lin_over = dict(common)
    lin_over.update({"render.model": "linear", "render.scheme": LINEAR_SCHEME, "render.oversample": k,
                     "render.scheme_options": {}})  # the nonlinear scheme's options are not the linear one's
    lin = load_preset(preset, lin_over)
    return nl, lin, nl_over, lin_over


@dataclass
class PairRender:
    """Both models at one excitation factor (physical units).

    Attributes
    ----------
    amplitude : float
        The excitation factor A.
    nonlinear, linear : RenderResult
        The renders (``normalize = "none"``), with diagnostics if asked for.
    scene_nonlinear, scene_linear : Scene
    """

    amplitude: float
    nonlinear: RenderResult
    linear: RenderResult
    scene_nonlinear: Scene
    scene_linear: Scene


def render_pair(
    preset: str | os.PathLike,
    amplitude: float,
    overrides: Mapping | None = None,
    *,
    duration_s: float | None = None,
    diagnostics_every_s: float | None = None,
    progress: Callable[[int, int], None] | None = None,
) -> PairRender:
    """Render the nonlinear model and its linearisation (same beam, same K) at one
    excitation factor.

    Parameters
    ----------
    preset : str or path
        Preset name or TOML file.
    amplitude : float
        Factor on every excitation's strength (> 0).
    overrides : dict, optional
        Dotted keys as for ``--set``, applied first.
    duration_s : float, optional
        Render length (s); default the preset's.
    diagnostics_every_s : float, optional
        Record energy and momenta this often (s).
    progress : callable (frames_done, frames_total), optional
        Over both renders.
    """
    (amp,) = check_amplitudes([amplitude])
    nl, lin, _, _ = _scenes(preset, overrides or {}, amp, duration_s)
    return _render_scenes(amp, nl, lin, diagnostics_every_s, progress, 0, 2)


def _render_scenes(amp, nl, lin, every, progress, index, n_renders) -> PairRender:
    results = []
    for j, scene in enumerate((nl, lin)):
        cb = None
        if progress is not None:
            n_out = int(round(scene.render.duration_s * scene.render.sample_rate_hz))
            k = index + j

            def cb(done, total, k=k, n_out=n_out):
                progress(k * n_out + int(done / max(total, 1) * n_out), n_renders * n_out)

        results.append(render(scene, progress=cb, diagnostics_every_s=every))
    return PairRender(amp, results[0], results[1], nl, lin)


def fundamental_of(scene: Scene, x_linear: np.ndarray, fs: float, audible_db: float = -40.0) -> float:
    """The lowest partial (Hz) of the linear model that a linear render sounds: the
    lowest elastic frequency of :func:`~reissner_audio.linear_model` whose level in
    ``x_linear`` is within ``audible_db`` of the strongest peak."""
    f = linear_model(scene.beam).modes(2 * math.pi * 0.45 * fs)[0] / (2 * math.pi)
    hp = scene.render.highpass_hz
    cand = np.sort(f[(f > max(1.0, 2.0 * hp)) & (f < 0.45 * fs)])
    if cand.size == 0:
        raise ParameterError("beam", scene.beam.elements, "a beam with a partial in the audio band")
    lv = analysis.partial_level_db(x_linear, fs, cand, fmin_hz=0.5 * cand[0])
    audible = cand[lv >= audible_db]
    return float(audible[0] if audible.size else cand[0])


@dataclass
class AmplitudeResult:
    """The numbers of one excitation factor.

    Attributes
    ----------
    amplitude : float
        Excitation factor A (× the preset's strength).
    wav_nonlinear, wav_linear : Path
        The WAV pair (one common gain).
    gain : float
        That gain (WAV full scale per pickup unit).
    peak_nonlinear, peak_linear : float
        Peaks of the physical signals (pickup unit).
    f_linear_hz, f_nonlinear_hz : float
        Early frequency of the fundamental (first ``n_periods`` periods), each model (Hz).
    shift_cents : float
        ``1200 log2(f_nonlinear / f_linear)``.
    mode_amplitude_nonlinear, mode_amplitude_linear : float
        Amplitude of the fundamental over those periods (pickup unit).
    glide_start_cents, glide_end_cents : float
        The nonlinear fundamental's partial track at its first and last frame, in cents
        from the linear model's track (the median of the same analysis of the linear
        render).
    difference_db : float
        ``10 log10(Σ(nl − lin)² / Σ lin²)`` over every channel (dB).
    extra_level_db : float
        Power sum of the nonlinear render's partials that the linear render lacks (dB re
        its strongest peak; −inf if none above the floor).
    extra_partials_hz, extra_partials_db : list of float
        Those partials (Hz) and their levels (dB re the strongest peak).
    energy_final_nonlinear_j, energy_final_linear_j : float
        Energy of the beam at the end of the render (J).
    wall_time_nonlinear_s, wall_time_linear_s : float
        Compute time of each render (s).
    """

    amplitude: float
    wav_nonlinear: Path
    wav_linear: Path
    gain: float
    peak_nonlinear: float
    peak_linear: float
    f_linear_hz: float
    f_nonlinear_hz: float
    shift_cents: float
    mode_amplitude_nonlinear: float
    mode_amplitude_linear: float
    glide_start_cents: float
    glide_end_cents: float
    difference_db: float
    extra_level_db: float
    extra_partials_hz: list = field(default_factory=list)
    extra_partials_db: list = field(default_factory=list)
    energy_final_nonlinear_j: float = math.nan
    energy_final_linear_j: float = math.nan
    wall_time_nonlinear_s: float = 0.0
    wall_time_linear_s: float = 0.0


@dataclass
class CompareResult:
    """What :func:`compare` wrote and measured.

    Attributes
    ----------
    preset : str
        The scene's name.
    out_dir : Path
    amplitudes : tuple of float
        Ascending.
    rows : list of AmplitudeResult
        One per amplitude, ascending.
    figures : dict of str → Path
        ``"spectrograms"``, ``"glide"``, ``"extra_partials"``, ``"backbone"``,
        ``"energy"``.
    summary : Path
        The JSON file with these numbers.
    page : Path
        ``index.html``: the WAV pairs in audio players beside the figures and numbers.
    fundamental_model_hz : float
        The linear model's frequency of the partial followed (Hz).
    oversample : int
        K of both renders; ``dt_s`` their step (s).
    scheme_nonlinear, scheme_linear : str
    sample_rate_hz, duration_s : float
    channel : int
        The pickup analysed (the WAVs have every pickup).
    unit : str
        That pickup's unit.
    """

    preset: str
    out_dir: Path
    amplitudes: tuple
    rows: list
    figures: dict
    summary: Path
    fundamental_model_hz: float
    oversample: int
    dt_s: float
    scheme_nonlinear: str
    scheme_linear: str
    sample_rate_hz: float
    duration_s: float
    channel: int
    unit: str

    @property
    def page(self) -> Path:
        return self.out_dir / PAGE_NAME

    @property
    def wav_paths(self) -> list[tuple[Path, Path]]:
        """(nonlinear, linear) per amplitude."""
        return [(r.wav_nonlinear, r.wav_linear) for r in self.rows]

    @property
    def shift_cents(self) -> dict[float, float]:
        return {r.amplitude: r.shift_cents for r in self.rows}

    @property
    def difference_db(self) -> dict[float, float]:
        return {r.amplitude: r.difference_db for r in self.rows}

    def to_dict(self) -> dict:
        """Plain data (paths as strings, −inf as None) for JSON."""

        def plain(v):
            if isinstance(v, Path):
                return str(v)
            if isinstance(v, float) and not math.isfinite(v):
                return None
            if isinstance(v, dict):
                return {str(k): plain(x) for k, x in v.items()}
            if isinstance(v, (list, tuple)):
                return [plain(x) for x in v]
            return v

        d = {k: getattr(self, k) for k in self.__dataclass_fields__ if k != "rows"}
        d["rows"] = [asdict(r) for r in self.rows]
        return plain(d)


def _safe_name(name: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.-]+", "_", name).strip("._") or "scene"


def _check_output(out_dir: object) -> Path:
    """The output folder: an existing writable folder, or a new one in an existing
    writable folder."""
    try:
        p = Path(os.fspath(out_dir)).expanduser()
    except TypeError:
        raise ParameterError("output", out_dir, "a folder path") from None
    p = p.absolute()
    if p.exists() and not p.is_dir():
        raise ParameterError("output", str(p), "a folder (it is an existing file)")
    parent = p.parent
    if not parent.is_dir():
        raise ParameterError("output", str(p), f"a folder in an existing folder ({parent} is not one)")
    for d in ([p] if p.exists() else []) + [parent]:
        if not os.access(d, os.W_OK | os.X_OK):
            raise ParameterError("output", str(p), f"a writable folder ({d} is not writable)")
    return p


def _staging(out: Path) -> Path:
    """A temporary sibling of ``out`` (same file system, so it can be renamed into
    place), with the permissions of a new folder (0o777 less the umask)."""
    try:
        stage = Path(tempfile.mkdtemp(prefix=f".{out.name[:64]}.", suffix=".partial", dir=str(out.parent)))
    except OSError as exc:
        raise ParameterError("output", str(out), f"a writable folder ({exc.strerror or exc})") from None
    umask = os.umask(0o022)
    os.umask(umask)
    os.chmod(stage, 0o777 & ~umask)
    return stage


def _publish(stage: Path, out: Path) -> None:
    """Move the finished files into place: one rename of the folder if the output does
    not exist, else one atomic rename per file (undone on failure)."""
    if not out.exists():
        try:
            os.rename(stage, out)
            return
        except OSError:
            if not out.is_dir():
                raise
    for f in stage.iterdir():  # only new names or regular files are replaced (never a device or a folder)
        refuse_special(out / f.name, "output")
    moved = []
    try:
        for f in sorted(stage.iterdir()):
            os.replace(f, out / f.name)
            moved.append(out / f.name)
    except OSError as exc:
        for m in moved:
            try:
                m.unlink()
            except OSError:
                pass
        raise AudioIOError(f"cannot move the comparison into {out}: {exc}") from exc
    shutil.rmtree(stage, ignore_errors=True)


def fundamental_tracks(
    xs: Sequence[np.ndarray], fs: float, f0: float, frame_s: float | None = None
) -> list[tuple[np.ndarray, np.ndarray]]:
    """The fundamental's partial track in each of several renders, followed from one
    excitation strength to the next.

    In the first (weakest) render it is the track that ends nearest the linear
    fundamental ``f0``; in each stronger one, the track whose end (where it has decayed
    most) comes nearest the previous render's track. Tracks come from
    :func:`~reissner_audio.studies.analysis.stft_partials` (frames of ``frame_s``, default 8
    periods of ``f0``, hop an eighth of that).

    Parameters
    ----------
    xs : sequence of ndarray (n,)
        One pickup signal per render, in order of increasing excitation.
    fs : float
        Sample rate (Hz).
    f0 : float
        The linear fundamental (Hz).
    frame_s : float, optional
        Analysis frame (s).

    Returns
    -------
    list of (times_s, freqs_hz)
        Per render: frame times (s) and the track's frequency (Hz, NaN where absent).
    """
    if frame_s is None:
        frame_s = min(8.0 / f0, min(len(x) for x in xs) / fs / 3.0)
    out = []
    prev = None
    for x in xs:
        tr = analysis.stft_partials(x, fs, n_partials=8, frame_s=frame_s, hop_s=frame_s / 8.0, fmin_hz=0.5 * f0,
                                    max_jump_cents=150.0, min_level_db=-90.0)
        if tr.n_tracks == 0:
            out.append((tr.times_s, np.full(tr.times_s.shape, np.nan)))
            continue
        cov = tr.coverage()
        level = np.array([np.nanmedian(lv) for lv in tr.levels_db])
        ok = np.flatnonzero((cov >= 0.25) & (level >= level.max() - 50.0))
        if ok.size == 0:
            ok = np.arange(tr.n_tracks)
        last = np.array([tr.freqs_hz[k, np.flatnonzero(np.isfinite(tr.freqs_hz[k]))[-1]] for k in ok])
        c_end = 1200.0 * np.log2(last)
        if prev is None:
            dist = np.abs(c_end - 1200.0 * math.log2(f0))
        else:
            dist = np.min(np.abs(c_end[:, None] - prev[None, :]), axis=1)
        k = int(ok[np.argmin(dist)])
        f = tr.freqs_hz[k]
        prev = 1200.0 * np.log2(f[np.isfinite(f)])
        out.append((tr.times_s, f))
    return out


def _difference(nl: np.ndarray, lin: np.ndarray) -> float:
    """:func:`~reissner_audio.studies.analysis.difference_db`, NaN if the linear render is silent."""
    return analysis.difference_db(nl, lin) if np.any(lin) else math.nan


def _extra_partials(x_nl, x_lin, fs, f_model, fmin, tol_hz, floor_db) -> tuple[np.ndarray, np.ndarray, float]:
    """Peaks of the nonlinear render that are not within ``tol_hz`` of a partial the
    linear render sounds (a linear-model frequency less than 20 dB below the floor in
    ``x_lin``)."""
    f_model = f_model[(f_model >= fmin) & (f_model <= 0.5 * fs)]
    lv = analysis.partial_level_db(x_lin, fs, f_model, fmin_hz=fmin, tol_hz=tol_hz)
    sounding = f_model[lv >= floor_db - 20.0]  # generous: a partial at the floor in one render is not "extra"
    fr, lvl = analysis.spectrum_peaks_db(x_nl, fs, fmin_hz=fmin, fmax_hz=0.48 * fs, floor_db=floor_db)
    if sounding.size:
        far = np.min(np.abs(fr[:, None] - sounding[None, :]), axis=1) > tol_hz
    else:
        far = np.ones(fr.shape, bool)
    fr, lvl = fr[far], lvl[far]
    total = 10.0 * math.log10(np.sum(10.0 ** (lvl / 10.0))) if lvl.size else -math.inf
    return fr, lvl, total


def compare(
    preset: str | os.PathLike,
    amplitudes: Sequence[float] | None,
    out_dir: str | os.PathLike,
    overrides: Mapping | None = None,
    duration_s: float | None = None,
    progress: Callable[[int, int], None] | None = None,
    *,
    channel: int = 0,
    n_periods: float = 10.0,
    tol_hz: float = 5.0,
    floor_db: float = -90.0,
) -> CompareResult:
    """Render a preset with both models at several excitation strengths; write the WAV
    pairs, the figures and a JSON summary into ``out_dir``; return the numbers.

    Parameters
    ----------
    preset : str or path
        A preset name or TOML file (it must have a pickup; the scene checks).
    amplitudes : sequence of float, or None
        Excitation factors A (> 0, finite, distinct); None: :func:`default_amplitudes`.
    out_dir : path
        Output folder: an existing writable one, or a new one inside an existing one.
    overrides : dict, optional
        Dotted keys as for ``--set``, applied before the strengths are scaled.
    duration_s : float, optional
        Length of every render (s); default the preset's. The presets with large
        oversampling cost tens of seconds per second of audio.
    progress : callable (frames_done, frames_total), optional
        Called during the renders (output frames over all of them).
    channel : int
        The pickup analysed for the figures (the WAVs carry every pickup).
    n_periods : float
        How many periods of the linear fundamental "early" means (backbone).
    tol_hz : float
        A nonlinear peak within this distance (Hz) of a sounding linear partial is not
        "extra"; widened to 8/duration for short renders (twice the Blackman–Harris
        main-lobe half-width: its first side lobes, at −92 dB, are not partials).
    floor_db : float
        Peaks weaker than this, relative to the strongest, are not counted (dB).

    Returns
    -------
    CompareResult

    Raises
    ------
    ParameterError, PresetError
        Bad input, before anything is rendered or written (``"--amplitudes"``,
        ``"output"``, or the preset field).
    InstabilityError
        A render blew up; nothing is left in ``out_dir``.
    """
    # ---------------------------------------------------------------- validate all
    overrides = dict(overrides or {})
    first = load_preset(preset, overrides)  # the preset and its overrides, checked
    amps = check_amplitudes(default_amplitudes(str(preset)) if amplitudes is None else amplitudes)
    out = _check_output(out_dir)
    n_ch = len(first.pickups)
    if isinstance(channel, bool) or not isinstance(channel, numbers.Integral) or not 0 <= channel < n_ch:
        raise ParameterError("channel", channel, f"a pickup index from 0 to {n_ch - 1}")
    pairs_of_scenes = [_scenes(preset, overrides, a, duration_s)[:2] for a in amps]  # every scene valid
    nl0 = pairs_of_scenes[0][0]
    fs = float(nl0.render.sample_rate_hz)
    dur = float(nl0.render.duration_s)
    name = _safe_name(first.name)
    unit = {"displacement": "m", "velocity": "m/s", "acceleration": "m/s²", "strain": "strain"}[nl0.pickups[channel].quantity]
    from . import plots  # matplotlib only once the inputs are known to be good

    stage = _staging(out)
    try:
        every = max(dur / 200.0, 1.0 / fs)
        pairs = [
            _render_scenes(a, nl, lin, every, progress, 2 * i, 2 * len(amps))
            for i, (a, (nl, lin)) in enumerate(zip(amps, pairs_of_scenes))
        ]
        rows, partial_pts = [], []
        top = pairs[-1]
        f0 = fundamental_of(top.scene_linear, top.linear.audio[:, channel], fs)
        f_model = np.sort(linear_model(nl0.beam).modes(math.pi * fs)[0] / (2 * math.pi))  # up to Nyquist
        xs_nl = [p.nonlinear.audio[:, channel] for p in pairs]
        xs_lin = [p.linear.audio[:, channel] for p in pairs]
        ends = [e.end_s for e in nl0.excitations if math.isfinite(e.end_s)]
        t_early = min(max(ends, default=0.0), 0.5 * dur)  # after the excitation has let go
        frame_s = min(8.0 / f0, dur / 3.0)
        tracks_nl = fundamental_tracks(xs_nl, fs, f0, frame_s)
        tracks_lin = fundamental_tracks(xs_lin, fs, f0, frame_s)

        def start(track):
            f = track[1][np.isfinite(track[1])]
            return float(f[0]) if f.size else f0

        n_early = min(n_periods, 0.5 * (dur - t_early) * f0)
        f_nl, a_nl = analysis.backbone(amps, xs_nl, fs, [start(t) for t in tracks_nl], n_periods=n_early,
                                       t_start_s=t_early, search_cents=300.0)
        f_lin, a_lin = analysis.backbone(amps, xs_lin, fs, [start(t) for t in tracks_lin], n_periods=n_early,
                                         t_start_s=t_early, search_cents=300.0)
        tol = max(tol_hz, 8.0 / dur)  # beyond the window's main lobe and first side lobes
        glides, lin_glides, refs = [], [], []
        for i, p in enumerate(pairs):
            a = p.amplitude
            wav_nl = stage / f"{name}_A{a:g}_nonlinear.wav"
            wav_lin = stage / f"{name}_A{a:g}_linear.wav"
            peak = max(p.nonlinear.peak, p.linear.peak)
            gain = 10 ** (-1 / 20) / peak if peak > 0 else 1.0
            write_wav(wav_nl, p.nonlinear.audio * gain, int(round(fs)))
            write_wav(wav_lin, p.linear.audio * gain, int(round(fs)))
            t_tr, f_tr = tracks_nl[i]
            tl_tr, fl_tr = tracks_lin[i]
            # cents from the linear model's own track (the same analysis, so its bias cancels)
            ref = float(np.nanmedian(fl_tr)) if np.isfinite(fl_tr).any() else f0
            refs.append(ref)
            c_tr = 1200 * np.log2(f_tr / ref)
            glides.append((t_tr, c_tr))
            lin_glides.append((tl_tr, 1200 * np.log2(fl_tr / ref)))
            ok = np.flatnonzero(np.isfinite(c_tr))
            fr, lv, total = _extra_partials(xs_nl[i], xs_lin[i], fs, f_model, 0.5 * f0, tol, floor_db)
            partial_pts += [(a, x) for x in lv]
            dn, dl = p.nonlinear.diagnostics, p.linear.diagnostics
            rows.append(AmplitudeResult(
                amplitude=a, wav_nonlinear=out / wav_nl.name, wav_linear=out / wav_lin.name, gain=gain,
                peak_nonlinear=p.nonlinear.peak, peak_linear=p.linear.peak,
                f_linear_hz=float(f_lin[i]), f_nonlinear_hz=float(f_nl[i]),
                shift_cents=float(1200 * math.log2(f_nl[i] / f_lin[i])) if f_lin[i] > 0 and f_nl[i] > 0 else math.nan,
                mode_amplitude_nonlinear=float(a_nl[i]), mode_amplitude_linear=float(a_lin[i]),
                glide_start_cents=float(c_tr[ok[0]]) if ok.size else math.nan,
                glide_end_cents=float(c_tr[ok[-1]]) if ok.size else math.nan,
                difference_db=_difference(p.nonlinear.audio, p.linear.audio),
                extra_level_db=total, extra_partials_hz=[float(x) for x in fr], extra_partials_db=[float(x) for x in lv],
                energy_final_nonlinear_j=float(dn[-1, 1]), energy_final_linear_j=float(dl[-1, 1]),
                wall_time_nonlinear_s=p.nonlinear.wall_time_s, wall_time_linear_s=p.linear.wall_time_s,
            ))  # fmt: skip

        label = f"{first.name}: {first.pickups[channel].quantity} pickup {channel} at {first.pickups[channel].position_m:g} m"
        figs = {}
        figs["spectrograms"] = plots.spectrogram_pair(
            xs_lin[-1], xs_nl[-1], fs, stage / f"{name}_spectrograms.png", unit=unit, fmin_hz=0.5 * f0,
            title=f"{label}, A = {amps[-1]:g}: linearised | geometrically exact",
        )
        figs["glide"] = plots.pitch_glide(
            [g[0] for g in glides], [g[1] for g in glides], amps, float(np.median(refs)), stage / f"{name}_glide.png",
            linear_times_s=[g[0] for g in lin_glides], linear_cents=[g[1] for g in lin_glides],
            title=f"{label}: pitch of the fundamental (linear {np.median(refs):.2f} Hz)",
        )
        figs["extra_partials"] = plots.extra_partials(
            amps, [r.extra_level_db for r in rows], [p[0] for p in partial_pts], [p[1] for p in partial_pts],
            [r.difference_db for r in rows], stage / f"{name}_extra_partials.png", floor_db=floor_db,
            title=f"{label}: partials more than {tol:.3g} Hz from every partial of the linear render",
        )
        figs["backbone"] = plots.backbone(
            a_nl, f_nl, a_lin, f_lin, amps, stage / f"{name}_backbone.png", unit=unit,
            title=f"{label}:\nfrequency of the fundamental over its first {n_early:.3g} periods",
        )
        figs["energy"] = plots.energy(
            [p.nonlinear.diagnostics[:, 0] for p in pairs], [p.nonlinear.diagnostics[:, 1] for p in pairs],
            [p.linear.diagnostics[:, 1] for p in pairs], amps, stage / f"{name}_energy.png",
            title=f"{first.name}: energy of the beam, nonlinear (solid) and linear (dashed)",
        )
        figs = {k: out / v.name for k, v in figs.items()}
        result = CompareResult(
            preset=first.name, out_dir=out, amplitudes=amps, rows=rows, figures=figs,
            summary=out / f"{name}_summary.json", fundamental_model_hz=float(f_model[np.argmin(np.abs(f_model - f0))]),
            oversample=top.nonlinear.oversample, dt_s=top.nonlinear.dt_s, scheme_nonlinear=top.nonlinear.scheme,
            scheme_linear=top.linear.scheme, sample_rate_hz=fs, duration_s=dur, channel=channel, unit=unit,
        )  # fmt: skip
        with open(stage / result.summary.name, "w", encoding="utf-8") as fh:
            json.dump(result.to_dict(), fh, indent=2)
        (stage / PAGE_NAME).write_text(compare_page(result), encoding="utf-8")
        _publish(stage, out)
    except BaseException:
        shutil.rmtree(stage, ignore_errors=True)
        raise
    return result
