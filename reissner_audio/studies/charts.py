"""Studies of the schemes: the work–precision chart and the stability map.

:func:`work_precision` renders one scene with each scheme over a grid of meshes and
oversamplings and gives, per grid point, the CPU cost of a second of audio against two
errors: the pitch of the partials below ``band_hz`` at small amplitude (cents, against a
converged nonlinear reference), and the spectral error of a large-amplitude render (dB,
against a converged nonlinear reference at that amplitude).

:func:`stability_map` runs one scheme over a grid of steps (as ``ω_max Δt``, DESIGN.md
§3 "Stability", §8) and excitation strengths and marks each cell ``"stable"``,
``"inaccurate"`` (partials off the reference at that strength by more than a
tolerance) or ``"failed"`` (refused at the front door, blew up, or a non-finite output).
For an explicit scheme a refused step is also run with the refusal bypassed
(:func:`reissner_audio.solve` with ``check_stability=False``) to show what the refusal
protects against.

Everything is computed at run time from the model (``ω_max``, stability limits,
partials), so the studies follow any change of the discrete model. Pure computation:
no printing, no plotting, no files (see :mod:`reissner_audio.studies.plots` and the
``examples/`` scripts).

Examples
--------
>>> from reissner_audio.studies.charts import stability_map
>>> m = stability_map("pinned-strip", "lgvi", omega_dt=(1.0, 2.5), strengths=(1e-3,),
...                   overrides={"beam.elements": 4}, duration_s=0.05)  # doctest: +SKIP
>>> m.status_grid()                                                     # doctest: +SKIP
array([['stable', 'failed']], dtype='<U10')
"""
from __future__ import annotations

import math
import numbers
import os
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass

import numpy as np
import scipy.signal

from . import analysis
from .compare import strength_overrides
from ..errors import InstabilityError, ParameterError
from ..model.linear import linear_model
from ..presets.loader import load_preset
from ..engine.renderer import render
from ..engine.scene import Scene
from ..schemes import get_scheme

__all__ = [
    "CELL_STATES", "Partials", "WorkPrecisionRow", "Reference", "WorkPrecisionResult", "work_precision",
    "StabilityCell", "StabilityMap", "stability_map", "measure_partials", "match_partials", "spectral_error_db",
]

#: The marks of a stability-map cell.
CELL_STATES = ("stable", "inaccurate", "failed")

#: Most partials refined by the joint least-squares fit; more are measured by the
#: interpolated spectral peaks alone (8× zero-padded Hann, a few hundredths of a bin).
FIT_MAX_PARTIALS = 6

#: Model of each scheme name (``render.model``).
_MODEL = {"lgvi": "nonlinear", "lgvi-planar": "nonlinear", "intrinsic": "nonlinear",
          "modal": "linear", "modal-leapfrog": "linear"}  # fmt: skip


# ===================================================================== checks
def _names(field: str, value: object, allowed: Sequence[str]) -> tuple[str, ...]:
    if isinstance(value, str):
        value = (value,)
    if not isinstance(value, (Sequence, np.ndarray)) or not len(value):
        raise ParameterError(field, value, "one or more of " + ", ".join(allowed))
    for v in value:
        if v not in allowed:
            raise ParameterError(field, value, "one or more of " + ", ".join(allowed))
    return tuple(value)


def _numbers(field: str, value: object, *, integer: bool = False, lo: float = 0.0, hi: float = math.inf) -> tuple:
    """A non-empty sequence of finite numbers in ``(lo, hi]`` (integers if asked), sorted."""
    kind = "integers" if integer else "numbers"
    allowed = f"one or more distinct finite {kind} > {lo:g}" + (f" and <= {hi:g}" if math.isfinite(hi) else "")
    if isinstance(value, (str, bytes)) or not isinstance(value, (Sequence, np.ndarray)) or not len(value):
        raise ParameterError(field, value, allowed)
    out = []
    for v in value:
        ok = isinstance(v, numbers.Integral) if integer else isinstance(v, numbers.Real)
        if isinstance(v, (bool, np.bool_)) or not ok or not math.isfinite(float(v)) or not lo < float(v) <= hi:
            raise ParameterError(field, list(value), allowed)
        out.append(int(v) if integer else float(v))
    if len(set(out)) != len(out):
        raise ParameterError(field, list(value), allowed + " (a value is repeated)")
    return tuple(sorted(out))


def _positive(field: str, value: object, hi: float = math.inf) -> float:
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Real) or not math.isfinite(float(value)) \
            or not 0 < float(value) <= hi:  # fmt: skip
        raise ParameterError(field, value, "a finite number > 0" + (f" and <= {hi:g}" if math.isfinite(hi) else ""))
    return float(value)


def _preset(scene: object) -> str | os.PathLike:
    if isinstance(scene, Scene) or not isinstance(scene, (str, os.PathLike)):
        raise ParameterError("scene", type(scene).__name__, "a preset name or a .toml path (the study sets its keys)")
    return scene


# ===================================================================== partials
@dataclass(frozen=True)
class Partials:
    """Partials measured from a render.

    Attributes
    ----------
    freqs_hz : tuple of float
        Frequencies (Hz), ascending.
    levels : tuple of float
        Initial amplitude of each (pickup units).
    """

    freqs_hz: tuple[float, ...]
    levels: tuple[float, ...]


def measure_partials(x: np.ndarray, fs_hz: float, band_hz: float, n_max: int = 16, rel_height: float = 1e-3,
                     guesses_hz: Sequence[float] | None = None) -> Partials:  # fmt: skip
    """Frequencies of the partials of a ringing signal below ``band_hz``.

    The one estimator of both studies: the strongest peaks of a Hann-windowed spectrum
    (:func:`reissner_audio.studies.analysis.spectral_peaks`, ``rel_height`` of the largest),
    refined together by a least-squares fit of damped sinusoids
    (:func:`reissner_audio.studies.analysis.fit_sinusoids`) when there are at most
    :data:`FIT_MAX_PARTIALS` of them (the peaks alone otherwise).

    Parameters
    ----------
    x : ndarray (n,)
        Signal (pickup units).
    fs_hz : float
        Its sample rate (Hz).
    band_hz : float
        Highest partial kept (Hz).
    n_max : int
        Most partials kept (the strongest).
    rel_height : float
        Weakest peak kept, relative to the strongest (amplitude ratio).
    guesses_hz : sequence of float, optional
        Start the fit here instead of at the spectral peaks.

    Returns
    -------
    Partials
    """
    x = np.asarray(x, float)
    if guesses_hz is None:
        peaks = analysis.spectral_peaks(x, fs_hz, 4 * n_max, fmin_hz=5.0, rel_height=rel_height)
        peaks = peaks[peaks < band_hz]
        if peaks.size > n_max:  # keep the strongest n_max (spectral_peaks sorts by frequency)
            spec = np.abs(np.fft.rfft(x * np.hanning(len(x))))
            level = spec[np.clip(np.round(peaks * len(x) / fs_hz).astype(int), 0, len(spec) - 1)]
            peaks = np.sort(peaks[np.argsort(level)[::-1][:n_max]])
        guesses_hz = peaks
    guesses = np.asarray(guesses_hz, float)
    if guesses.size == 0:
        return Partials((), ())
    if guesses.size > FIT_MAX_PARTIALS:  # a joint fit of many partials costs minutes: the peaks alone
        return Partials(tuple(float(v) for v in np.sort(guesses)), tuple(0.0 for _ in guesses))
    down = max(1, int(fs_hz // (2.5 * max(band_hz, float(guesses.max())))))
    if down > 1:  # the fit's cost grows with the samples: keep ~2.5 × the band (zero-phase FIR)
        x = scipy.signal.resample_poly(x, 1, down)
        fs_hz = fs_hz / down
    t = np.arange(len(x)) / fs_hz
    f, a = guesses, np.zeros(guesses.size)
    for damped in (True, False):  # a damped fit of weak partials can wander off: then undamped, then the peaks
        try:
            with np.errstate(all="ignore"):
                fd, ad = analysis.fit_sinusoids(t, x, guesses, damped=damped)
        except (np.linalg.LinAlgError, ValueError):
            continue
        if np.all(np.isfinite(fd)) and np.all(np.abs(_cents(fd, guesses)) < 600.0):
            f, a = fd, ad
            break
    order = np.argsort(f)
    return Partials(tuple(float(v) for v in f[order]), tuple(float(v) for v in a[order]))


def _cents(f: np.ndarray, ref: np.ndarray) -> np.ndarray:
    with np.errstate(divide="ignore", invalid="ignore"):
        return 1200.0 * np.log2(np.asarray(f, float) / np.asarray(ref, float))


def match_partials(reference_hz: Sequence[float], x: np.ndarray, fs_hz: float, band_hz: float) -> np.ndarray:
    """Pitch error (cents) of the render ``x`` at each reference partial.

    Each reference partial is matched to the nearest (in cents) spectral peak of ``x``;
    the matched peaks are then refined together by the same fit as
    :func:`measure_partials`. A reference partial with no peak at all gives ``inf``.

    Returns
    -------
    ndarray (len(reference_hz),)
        ``1200 log2(f / f_ref)`` (cents).
    """
    ref = np.asarray(reference_hz, float)
    x = np.asarray(x, float)
    if not np.all(np.isfinite(x)) or not np.any(x):
        return np.full(ref.shape, math.inf)
    peaks = analysis.spectral_peaks(x, fs_hz, 8 * max(len(ref), 4), fmin_hz=5.0, rel_height=1e-3)
    peaks = peaks[peaks < min(1.5 * band_hz, 0.5 * fs_hz)]
    if peaks.size == 0:
        return np.full(ref.shape, math.inf)
    idx = np.argmin(np.abs(_cents(peaks[None, :], ref[:, None])), axis=1)
    uniq = np.unique(idx)
    fitted = np.array(measure_partials(x, fs_hz, band_hz, guesses_hz=peaks[uniq]).freqs_hz)
    # the fit keeps the order of its (ascending, distinct) guesses for well-separated peaks
    lookup = dict(zip(uniq.tolist(), fitted.tolist()))
    return _cents(np.array([lookup[i] for i in idx]), ref)


def spectral_error_db(x: np.ndarray, reference: np.ndarray, fs_hz: float, band_hz: float) -> float:
    """Spectral error of ``x`` against ``reference`` below ``band_hz`` (dB).

    :func:`reissner_audio.studies.analysis.difference_db` of the Hann-windowed magnitude
    spectra: ``10 log10(Σ(|X| − |R|)² / Σ|R|²)`` over the bins below ``band_hz``;
    insensitive to phase, −20 dB for a 10 % error in level. Signals of different
    sample rates are compared on the reference's frequency grid (the same duration).
    """
    x, reference = np.asarray(x, float), np.asarray(reference, float)
    if not np.all(np.isfinite(x)):
        return math.inf
    n = min(len(x), len(reference))
    X = np.abs(np.fft.rfft(x[:n] * np.hanning(n)))
    R = np.abs(np.fft.rfft(reference[:n] * np.hanning(n)))
    keep = np.fft.rfftfreq(n, 1.0 / fs_hz) < band_hz
    return float(analysis.difference_db(X[keep], R[keep]))


# ===================================================================== scenes
def _scene_overrides(preset, overrides: Mapping, scheme: str, elements: int | None, k: int | str | None,
                     strength: float, duration_s: float, fs_hz: float | None = None,
                     scheme_options: Mapping | None = None) -> dict:  # fmt: skip
    """Dotted keys for one render of the study (physical units, the preset's pickups)."""
    out = dict(overrides)
    out["render.scheme_options"] = {}  # the study sets the scheme: only its own options
    out.update({f"render.scheme_options.{name}": v for name, v in (scheme_options or {}).items()})
    if elements is not None:
        out["beam.elements"] = int(elements)
    out.update({"render.model": _MODEL[scheme], "render.scheme": scheme, "render.duration_s": float(duration_s), "render.tail": "cut",
                "render.normalize": "none"})  # fmt: skip
    if k is not None:
        out["render.oversample"] = k
    if fs_hz is not None:
        out["render.sample_rate_hz"] = float(fs_hz)
    base = load_preset(preset, out)
    out.update(strength_overrides(base, strength))
    return out


def _render(preset, over: dict, channel: int):
    """``(signal, fs, cpu s per audio s, K, Δt)`` of one render."""
    scene = load_preset(preset, over)
    res = render(scene)
    if channel >= res.audio.shape[1]:
        raise ParameterError("channel", channel, f"a pickup index from 0 to {res.audio.shape[1] - 1}")
    return res.audio[:, channel], res.sample_rate_hz, res.wall_time_s / res.duration_s, res.oversample, res.dt_s


def _auto_k(preset, over: Mapping, scheme: str, elements: int) -> int:
    o = dict(over)
    o.update({"beam.elements": int(elements), "render.model": _MODEL[scheme], "render.scheme": scheme,
              "render.oversample": "auto"})  # fmt: skip
    return load_preset(preset, o).oversampling()[0]


# ===================================================================== work–precision
@dataclass(frozen=True)
class WorkPrecisionRow:
    """One grid point of :func:`work_precision`.

    Attributes
    ----------
    scheme : str
    elements : int
    oversample_factor : float
        Factor on the scheme's automatic oversampling.
    oversample : int
        Steps per output sample K.
    dt_s : float
        Step (s).
    omega_max_dt : float
        ``ω_max Δt`` of the linearised model at this mesh.
    cpu_s_per_audio_s : float
        Seconds of computation per second of audio (the synthesis loop after a warm-up:
        no compilation, no set-up), the smaller of the small- and large-amplitude renders.
    max_cents, rms_cents : float
        Largest and rms pitch error of the reference partials (cents).
    spectral_error_db : float
        Spectral error of the large-amplitude render (dB, :func:`spectral_error_db`).
    status : {"ok", "failed"}
    message : str
        Why a point failed (refused or unstable), else "".
    """

    scheme: str
    elements: int
    oversample_factor: float
    oversample: int
    dt_s: float
    omega_max_dt: float
    cpu_s_per_audio_s: float
    max_cents: float
    rms_cents: float
    spectral_error_db: float
    status: str = "ok"
    message: str = ""


@dataclass(frozen=True)
class Reference:
    """The converged nonlinear reference of :func:`work_precision`.

    Attributes
    ----------
    scheme : str
    elements, oversample : int
        The reference render's mesh and K.
    check_elements, check_oversample : int
        The second, coarser reference that estimates its uncertainty.
    partials_hz : tuple of float
        The reference partials below the band at small amplitude (Hz).
    uncertainty_max_cents, uncertainty_rms_cents : float
        Largest and rms difference between the two references' partials (cents): an
        upper bound of the reference's own error for a second-order scheme.
    uncertainty_spectral_db : float
        Spectral error of the check against the reference at large amplitude (dB).
    cpu_s_per_audio_s : float
    """

    scheme: str
    elements: int
    oversample: int
    check_elements: int
    check_oversample: int
    partials_hz: tuple[float, ...]
    uncertainty_max_cents: float
    uncertainty_rms_cents: float
    uncertainty_spectral_db: float
    cpu_s_per_audio_s: float


@dataclass(frozen=True)
class WorkPrecisionResult:
    """The result of :func:`work_precision`.

    Attributes
    ----------
    scene : str
    band_hz, duration_s, sample_rate_hz : float
    small_amplitude, large_amplitude : float
        Factors on the preset's excitation strength.
    channel : int
        The pickup analysed.
    reference : Reference
    rows : tuple of WorkPrecisionRow
    """

    scene: str
    band_hz: float
    duration_s: float
    sample_rate_hz: float
    small_amplitude: float
    large_amplitude: float
    channel: int
    reference: Reference
    rows: tuple[WorkPrecisionRow, ...]

    def to_dict(self) -> dict:
        """Plain data (for JSON; ``inf`` becomes ``None``)."""
        return _jsonable(asdict(self))

    def rows_of(self, scheme: str) -> list[WorkPrecisionRow]:
        """The rows of one scheme, by elements then oversampling."""
        return sorted((r for r in self.rows if r.scheme == scheme), key=lambda r: (r.elements, r.oversample))


def _jsonable(obj):
    if isinstance(obj, dict):
        return {k: _jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_jsonable(v) for v in obj]
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    return obj


def work_precision(
    scene: str | os.PathLike,
    schemes: Sequence[str] = ("lgvi", "intrinsic", "modal"),
    elements: Sequence[int] = (8, 16, 32),
    oversample: Sequence[float] = (1, 2),
    reference: Mapping | None = None,
    band_hz: float = 10_000.0,
    large_amplitude: float = 0.1,
    *,
    small_amplitude: float = 1e-3,
    duration_s: float = 0.3,
    overrides: Mapping | None = None,
    channel: int = 0,
    n_partials: int = 16,
) -> WorkPrecisionResult:
    """CPU cost against pitch and spectral error, per scheme, mesh and oversampling.

    Parameters
    ----------
    scene : str or path
        A preset name or a TOML file; the study sets its scheme, mesh, oversampling,
        duration, strength and ``render.normalize = "none"``.
    schemes : sequence of str
        Registered schemes (the linear ones render with ``render.model = "linear"``).
    elements : sequence of int
        Meshes (number of elements N ≥ 2).
    oversample : sequence of float
        Factors on each scheme's automatic oversampling (its ``"auto"`` K: the
        explicit scheme at ``0.8 ×`` its stability limit, the intrinsic and modal
        schemes at 2); K is rounded to an integer ≥ 1.
    reference : mapping, optional
        ``{"scheme", "elements", "oversample"}`` of the converged reference (default:
        ``"lgvi"``, 4 × the finest mesh, its automatic K) and ``"check_elements"``,
        ``"check_oversample"`` of the second reference that bounds its error (default:
        2 × the finest mesh at twice the reference's K).
    band_hz : float
        Highest partial compared (Hz); below the Nyquist frequency.
    large_amplitude : float
        Factor on the preset's excitation strength of the large-amplitude renders.
    small_amplitude : float
        The same for the pitch errors (the partials of a linear-looking vibration).
    duration_s : float
        Length of every render (s).
    overrides : mapping, optional
        Dotted keys applied first (``{"render.sample_rate_hz": 48000}``).
    channel : int
        The pickup analysed.
    n_partials : int
        Most reference partials compared (the strongest below ``band_hz``).

    Returns
    -------
    WorkPrecisionResult

    Raises
    ------
    ParameterError
        A bad argument (the field is named).
    """
    preset = _preset(scene)
    schemes = _names("schemes", schemes, tuple(_MODEL))
    elements = _numbers("elements", elements, integer=True, lo=1, hi=4096)
    factors = _numbers("oversample", oversample, lo=0.0, hi=4096)
    large = _positive("large_amplitude", large_amplitude)
    small = _positive("small_amplitude", small_amplitude)
    duration = _positive("duration_s", duration_s, 600.0)
    if isinstance(channel, bool) or not isinstance(channel, numbers.Integral) or channel < 0:
        raise ParameterError("channel", channel, "a pickup index >= 0")
    if isinstance(n_partials, bool) or not isinstance(n_partials, numbers.Integral) or not 1 <= n_partials <= 64:
        raise ParameterError("n_partials", n_partials, "an integer from 1 to 64")
    overrides = dict(overrides or {})
    fs = load_preset(preset, overrides).render.sample_rate_hz
    band = _positive("band_hz", band_hz, 0.45 * fs)
    ref = _reference_spec(reference, preset, overrides, max(elements))

    # warm-up: compile (or load) every kernel before anything is timed
    for s in {*schemes, ref["scheme"]}:
        _render(preset, _scene_overrides(preset, overrides, s, min(elements), None, small, 0.01), channel)

    def pair(s, n, k):
        a = _render(preset, _scene_overrides(preset, overrides, s, n, k, small, duration), channel)
        b = _render(preset, _scene_overrides(preset, overrides, s, n, k, large, duration), channel)
        return a, b

    (x_ref, fs_ref, cpu_ref, _, _), (xl_ref, _, _, _, _) = pair(ref["scheme"], ref["elements"], ref["oversample"])
    (x_chk, _, _, _, _), (xl_chk, _, _, _, _) = pair(ref["scheme"], ref["check_elements"], ref["check_oversample"])
    parts = measure_partials(x_ref, fs_ref, band, n_max=n_partials)
    if not parts.freqs_hz:
        raise ParameterError("scene", str(preset), f"a scene whose pickup {channel} hears partials below {band:g} Hz")
    f_ref = np.array(parts.freqs_hz)
    unc = match_partials(f_ref, x_chk, fs_ref, band)
    reference_info = Reference(
        scheme=ref["scheme"], elements=ref["elements"], oversample=ref["oversample"],
        check_elements=ref["check_elements"], check_oversample=ref["check_oversample"],
        partials_hz=tuple(float(f) for f in f_ref),
        uncertainty_max_cents=float(np.max(np.abs(unc))), uncertainty_rms_cents=float(np.sqrt(np.mean(unc**2))),
        uncertainty_spectral_db=spectral_error_db(xl_chk, xl_ref, fs_ref, band), cpu_s_per_audio_s=cpu_ref,
    )  # fmt: skip

    rows = []
    for s in schemes:
        for n in elements:
            k_auto = _auto_k(preset, overrides, s, n)
            omega_max = _omega_max(s, load_preset(preset, {**overrides, "beam.elements": n}).beam)
            seen = set()
            for f in factors:
                k = max(1, int(round(f * k_auto)))
                if k in seen:  # two factors rounding to one K: keep the first
                    continue
                seen.add(k)
                dt = 1.0 / (k * fs)
                try:
                    (x, fs_x, cpu, _, dt), (xl, _, cpu_l, _, _) = pair(s, n, k)
                except (InstabilityError, ParameterError) as exc:
                    if isinstance(exc, ParameterError) and exc.field not in ("render.oversample", "dt_s"):
                        raise
                    rows.append(WorkPrecisionRow(s, n, f, k, dt, omega_max * dt, math.nan, math.inf, math.inf,
                                                 math.inf, "failed", str(exc)))  # fmt: skip
                    continue
                err = match_partials(f_ref, x, fs_x, band)
                rows.append(WorkPrecisionRow(
                    scheme=s, elements=n, oversample_factor=f, oversample=k, dt_s=dt, omega_max_dt=omega_max * dt,
                    cpu_s_per_audio_s=min(cpu, cpu_l), max_cents=float(np.max(np.abs(err))),
                    rms_cents=float(np.sqrt(np.mean(err**2))), spectral_error_db=spectral_error_db(xl, xl_ref, fs_x, band),
                ))  # fmt: skip
    return WorkPrecisionResult(
        scene=str(preset), band_hz=band, duration_s=duration, sample_rate_hz=fs, small_amplitude=small,
        large_amplitude=large, channel=int(channel), reference=reference_info, rows=tuple(rows),
    )  # fmt: skip


def _reference_spec(reference: Mapping | None, preset, overrides: Mapping, finest: int) -> dict:
    allowed = {"scheme", "elements", "oversample", "check_elements", "check_oversample"}
    spec = dict(reference or {})
    if not isinstance(reference, (Mapping, type(None))) or set(spec) - allowed:
        raise ParameterError("reference", reference, "a mapping with keys among " + ", ".join(sorted(allowed)))
    scheme = spec.get("scheme", "lgvi")
    if scheme not in _MODEL or _MODEL[scheme] != "nonlinear":
        raise ParameterError("reference.scheme", scheme, "a nonlinear scheme: " + ", ".join(s for s, m in _MODEL.items() if m == "nonlinear"))
    out = {"scheme": scheme}
    out["elements"] = spec.get("elements", 4 * finest)
    out["check_elements"] = spec.get("check_elements", max(2, out["elements"] // 2))
    for key in ("elements", "check_elements"):
        v = out[key]
        if isinstance(v, bool) or not isinstance(v, numbers.Integral) or not 2 <= v <= 4096:
            raise ParameterError("reference." + key, v, "an integer from 2 to 4096")
    k_auto = _auto_k(preset, overrides, scheme, out["elements"])
    out["oversample"] = spec.get("oversample", k_auto)
    out["check_oversample"] = spec.get("check_oversample", 2 * out["oversample"])
    for key in ("oversample", "check_oversample"):
        v = out[key]
        if isinstance(v, bool) or not isinstance(v, numbers.Integral) or not 1 <= v <= 4096:
            raise ParameterError("reference." + key, v, "an integer from 1 to 4096")
    return out


# ===================================================================== stability map
@dataclass(frozen=True)
class StabilityCell:
    """One cell of a :class:`StabilityMap`.

    Attributes
    ----------
    omega_dt : float
        ``ω_max Δt`` (ω_max of the linearised model, rad/s; Δt the step, s).
    strength : float
        Factor on the preset's excitation strength.
    status : {"stable", "inaccurate", "failed"}
    error_cents : float
        Largest pitch error of the reference partials (cents); ``inf`` when failed.
    message : str
        Why it failed ("refused: …", "unstable: …", "non-finite output"), else "".
    dt_s, sample_rate_hz : float
        The step (s) and the render's sample rate (Hz), ``Δt = 1/(K fs)``.
    oversample : int
    forced : str
        For a refused step of an explicit scheme: what the scheme does with the
        refusal bypassed (``"unstable: …"`` or ``"finite"``), else "".
    """

    omega_dt: float
    strength: float
    status: str
    error_cents: float
    message: str
    dt_s: float
    sample_rate_hz: float
    oversample: int
    forced: str = ""


@dataclass(frozen=True)
class StabilityMap:
    """The result of :func:`stability_map`.

    Attributes
    ----------
    scene, scheme : str
    omega_max : float
        Largest angular frequency of the linearised model (rad/s).
    limit_omega_dt : float or None
        The explicit scheme's stability limit as ``ω_max Δt`` (2 without losses, a
        little less with them, docs/theory.md §3); None for a scheme without a limit.
    omega_dt, strengths : tuple of float
        The grid (columns, rows).
    tolerance_cents, band_hz, duration_s : float
    reference_scheme : str
        The reference: the nonlinear model of the same mesh, converged in the step.
    reference_omega_dt : float
        Its step as ``ω_max Δt``.
    reference_partials_hz : tuple of tuple of float
        The reference partials at each strength (Hz).
    cells : tuple of tuple of StabilityCell
        ``cells[i][j]`` at ``strengths[i]``, ``omega_dt[j]``.
    scheme_options : tuple of (str, object)
        The scheme's options (``render.scheme_options``), sorted.
    """

    scene: str
    scheme: str
    elements: int
    omega_max: float
    limit_omega_dt: float | None
    omega_dt: tuple[float, ...]
    strengths: tuple[float, ...]
    tolerance_cents: float
    band_hz: float
    duration_s: float
    reference_scheme: str
    reference_omega_dt: float
    reference_partials_hz: tuple[tuple[float, ...], ...]
    cells: tuple[tuple[StabilityCell, ...], ...]
    scheme_options: tuple[tuple[str, object], ...] = ()

    @property
    def label(self) -> str:
        """The scheme and its options, e.g. ``"intrinsic (midpoint_iters=2, time_map=pade23)"``."""
        opts = ", ".join(f"{k}={v}" for k, v in self.scheme_options)
        return f"{self.scheme} ({opts})" if opts else self.scheme

    def status_grid(self) -> np.ndarray:
        """``(len(strengths), len(omega_dt))`` array of the cells' marks."""
        return np.array([[c.status for c in row] for row in self.cells])

    def cell(self, omega_dt: float, strength: float) -> StabilityCell:
        """The cell nearest to ``(omega_dt, strength)`` (in log scale)."""
        i = int(np.argmin(np.abs(np.log(np.array(self.strengths) / strength))))
        j = int(np.argmin(np.abs(np.log(np.array(self.omega_dt) / omega_dt))))
        return self.cells[i][j]

    def to_dict(self) -> dict:
        """Plain data (for JSON; ``inf`` becomes ``None``)."""
        return _jsonable(asdict(self))


def _omega_max(scheme: str, beam) -> float:
    """The ω_max that sets the scheme's step (rad/s): the in-plane one for the planar
    scheme (it moves only the in-plane modes), else the linearised model's."""
    if scheme == "lgvi-planar":
        from ..schemes.planar import inplane_omega_max

        return float(inplane_omega_max(beam))
    return linear_model(beam).omega_max


def _step_grid(omega_max: float, omega_dt: float, fs_nominal: float) -> tuple[int, float]:
    """``(K, fs)`` with ``1/(K fs) = omega_dt/ω_max`` exactly: the largest K that keeps
    fs at or above ``fs_nominal`` (K = 1 and a lower fs when the step is long)."""
    steps_per_s = omega_max / omega_dt
    k = max(1, int(math.floor(steps_per_s / fs_nominal)))
    return k, steps_per_s / k


def stability_map(
    scene: str | os.PathLike,
    scheme: str,
    omega_dt: Sequence[float] = (0.5, 1.0, 1.8, 2.2, 8.0, 64.0),
    strengths: Sequence[float] = (1e-3, 0.03, 0.3),
    tolerance_cents: float = 10.0,
    *,
    band_hz: float = 2000.0,
    duration_s: float = 0.2,
    overrides: Mapping | None = None,
    sample_rate_hz: float = 48_000.0,
    reference_omega_dt: float = 1.0,
    channel: int = 0,
    n_partials: int = 4,
    force_refused: bool = True,
    scheme_options: Mapping | None = None,
) -> StabilityMap:
    """Stable, inaccurate or failed: one scheme over steps and excitation strengths.

    Parameters
    ----------
    scene : str or path
        A preset name or a TOML file (its mesh, pickups and excitations).
    scheme : str
        A registered scheme.
    omega_dt : sequence of float
        Steps as ``ω_max Δt`` (ω_max of the linearised model of the scene's mesh:
        :attr:`reissner_audio.LinearModel.omega_max`, rad/s). The explicit schemes
        are stable below about 2 (docs/theory.md §3); the intrinsic and modal schemes at
        any step.
    strengths : sequence of float
        Factors on the preset's excitation strength (every excitation,
        :func:`reissner_audio.studies.compare.strength_overrides`).
    tolerance_cents : float
        A cell whose partials are off the reference by more than this (cents) is
        ``"inaccurate"``.
    band_hz : float
        The reference partials compared lie below this (Hz); below 0.45 × the lowest
        sample rate of the grid.
    duration_s : float
        Length of every render (s).
    overrides : mapping, optional
        Dotted keys applied first.
    sample_rate_hz : float
        Lowest sample rate of a short step (Hz): each cell renders at ``K`` and ``fs``
        with ``1/(K fs)`` exactly the step, fs from here to twice this (a step longer
        than ``1/sample_rate_hz`` renders at K = 1 and ``fs = 1/Δt``).
    reference_omega_dt : float
        Step of the reference at each strength, as ``ω_max Δt`` (below 2: every mode
        resolved). The reference is the nonlinear model of the same spatial
        discretisation converged in the step: ``"intrinsic"`` for the intrinsic
        scheme, else ``"lgvi"`` (the modal schemes are its linearisation); its step
        error at a partial ω is ``(ωΔt)²/24``, far below a cent in the audio band. The
        map measures the step and the model, not the mesh (whose error the
        work–precision chart shows).
    channel : int
        The pickup analysed.
    n_partials : int
        The strongest reference partials below ``band_hz`` compared.
    force_refused : bool
        Run a refused explicit step anyway (``check_stability=False``) and record
        what happens in :attr:`StabilityCell.forced`.
    scheme_options : mapping, optional
        Options of ``scheme`` (``render.scheme_options``), e.g. ``{"time_map":
        "pade23", "midpoint_iters": 2}`` for ``"intrinsic"``; the reference has them
        too when it is the same scheme.

    Returns
    -------
    StabilityMap

    Raises
    ------
    ParameterError
        A bad argument (the field is named).
    """
    preset = _preset(scene)
    (scheme,) = _names("scheme", scheme, tuple(_MODEL))
    grid = _numbers("omega_dt", omega_dt, lo=0.0, hi=1e6)
    amps = _numbers("strengths", strengths, lo=0.0)
    tol = _positive("tolerance_cents", tolerance_cents)
    duration = _positive("duration_s", duration_s, 600.0)
    fs_nom = _positive("sample_rate_hz", sample_rate_hz, 192_000.0)
    if fs_nom < 8000:
        raise ParameterError("sample_rate_hz", sample_rate_hz, "a sample rate from 8000 to 192000 Hz")
    ref_x = _positive("reference_omega_dt", reference_omega_dt, 1.9)
    if isinstance(channel, bool) or not isinstance(channel, numbers.Integral) or channel < 0:
        raise ParameterError("channel", channel, "a pickup index >= 0")
    if isinstance(n_partials, bool) or not isinstance(n_partials, numbers.Integral) or not 1 <= n_partials <= 64:
        raise ParameterError("n_partials", n_partials, "an integer from 1 to 64")
    overrides = dict(overrides or {})
    if scheme_options is not None and not isinstance(scheme_options, Mapping):
        raise ParameterError("scheme_options", scheme_options, "a mapping of option names to values")
    options = dict(scheme_options or {})
    base = load_preset(preset, overrides)
    beam = base.beam
    w = _omega_max(scheme, beam)
    fs_min = min(_step_grid(w, x, fs_nom)[1] for x in grid)
    if fs_min < 8000:
        x_max = w / 8000.0
        raise ParameterError("omega_dt", list(grid), f"steps with omega_max*dt <= {x_max:.4g} (a sample rate >= 8000 Hz)")
    band = _positive("band_hz", band_hz, 0.45 * fs_min)
    cls = get_scheme(scheme)
    limit = getattr(cls, "stability_limit_s", None)
    limit_x = None if limit is None else limit(beam) * w

    # the reference at each strength (docs/theory.md §3: the explicit scheme converges as Δt²)
    ref_scheme = "intrinsic" if scheme == "intrinsic" else "lgvi"
    k_ref, fs_ref = _step_grid(_omega_max(ref_scheme, beam), ref_x, fs_nom)
    refs = []
    for a in amps:
        over = _scene_overrides(preset, overrides, ref_scheme, None, k_ref, a, duration, fs_ref,
                                options if ref_scheme == scheme else None)
        x, fs_x, _, _, _ = _render(preset, over, channel)
        p = measure_partials(x, fs_x, band, n_max=n_partials)
        if not p.freqs_hz:
            raise ParameterError("strengths", a, f"strengths at which pickup {channel} hears partials below {band:g} Hz")
        refs.append(p.freqs_hz)

    cells = []
    for a, f_ref in zip(amps, refs):
        row = []
        for x in grid:
            k, fs = _step_grid(w, x, fs_nom)
            dt = 1.0 / (k * fs)
            status, err, msg, forced = "stable", math.nan, "", ""
            try:
                over = _scene_overrides(preset, overrides, scheme, None, k, a, duration, fs, options)
                sig, fs_x, _, _, _ = _render(preset, over, channel)
            except ParameterError as exc:
                if exc.field not in ("render.oversample", "dt_s"):
                    raise
                status, err, msg = "failed", math.inf, f"refused: {exc}"
                if force_refused and cls.nonlinear and limit is not None:
                    forced = _forced_run(preset, overrides, scheme, a, duration, dt)
            except InstabilityError as exc:
                status, err, msg = "failed", math.inf, f"unstable: {exc}"
            else:
                if not np.all(np.isfinite(sig)):
                    status, err, msg = "failed", math.inf, "non-finite output"
                else:
                    e = match_partials(f_ref, sig, fs_x, band)
                    err = float(np.max(np.abs(e)))
                    if not err <= tol:
                        status = "inaccurate"
            row.append(StabilityCell(x, a, status, err, msg, dt, fs, k, forced))
        cells.append(tuple(row))
    return StabilityMap(
        scene=str(preset), scheme=scheme, elements=beam.elements, omega_max=w, limit_omega_dt=limit_x,
        omega_dt=grid, strengths=amps, tolerance_cents=tol, band_hz=band, duration_s=duration,
        reference_scheme=ref_scheme, reference_omega_dt=ref_x, reference_partials_hz=tuple(refs), cells=tuple(cells),
        scheme_options=tuple(sorted(options.items())),
    )  # fmt: skip


def _forced_run(preset, overrides: Mapping, scheme: str, strength: float, duration_s: float, dt_s: float) -> str:
    """Run an explicit scheme at a step its front door refuses (``check_stability=False``)
    with the scene's excitations as loads: ``"unstable: …"`` or ``"finite"``."""
    from ..schemes import Load, solve

    over = dict(overrides)
    scene = load_preset(preset, over)
    scene = load_preset(preset, {**over, **strength_overrides(scene, strength)})
    if scene.hammers:
        return "not run (a hammer is coupled only by the synth)"
    loads = []
    for e in scene.loads:
        def signal(t, e=e):
            out = np.zeros(len(t))
            e.fill(int(round(t[0] / dt_s)), dt_s, out)
            return out

        loads.append(Load(force_n=e.direction, position_m=e.position_m, width_m=e.width_m, signal=signal))
    sol = solve(scene.beam, duration_s, scheme, dt_s, loads=loads, raise_on_instability=False, check_stability=False)
    return "finite" if sol.status == 0 else f"unstable: {sol.message}"
