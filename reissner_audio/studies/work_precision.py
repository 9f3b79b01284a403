"""The work–precision study of the schemes.

:func:`work_precision` renders one scene with each scheme over a grid of meshes and
oversamplings and gives, per grid point, the CPU cost of a second of audio against two
errors: the pitch of the partials below ``band_hz`` at small amplitude (cents, against a
converged nonlinear reference), and the spectral error of a large-amplitude render (dB,
against a converged nonlinear reference at that amplitude).

Everything is computed at run time from the model, so the study follows any change of
the discrete model. Pure computation: no printing, no plotting, no files (see
:mod:`reissner_audio.studies.plots` and ``examples/work_precision.py``).
"""
from __future__ import annotations

import dataclasses
import math
import numbers
import os
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass

import numpy as np

from ._study import _MODEL, _channel_and_count, _auto_k, _jsonable, _names, _numbers, _omega_max, _positive, _preset, _render, _scene_overrides
from .partials import Partials, match_partials, measure_partials, spectral_error_db
from ..errors import InstabilityError, ParameterError
from ..presets.loader import load_preset
from ..engine.renderer import render

__all__ = ["Partials", "WorkPrecisionRow", "Reference", "WorkPrecisionResult", "work_precision",
           "measure_partials", "match_partials", "spectral_error_db"]  # fmt: skip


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
    momentum_error, energy_drift : float
        Conservation of the large-amplitude render with the losses off, after the
        excitations (:func:`conservation_errors`): the largest change of the spatial
        momentum over the momentum (NaN where a held end takes momentum), and the
        relative change of the mean energy from the first to the last fifth.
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
    momentum_error: float = math.nan
    energy_drift: float = math.nan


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
    _channel_and_count(channel, n_partials)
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
                cons = conservation_errors(preset, _scene_overrides(preset, overrides, s, n, k, large, duration))
                rows.append(WorkPrecisionRow(**cons, **dict(
                    scheme=s, elements=n, oversample_factor=f, oversample=k, dt_s=dt, omega_max_dt=omega_max * dt,
                    cpu_s_per_audio_s=min(cpu, cpu_l), max_cents=float(np.max(np.abs(err))),
                    rms_cents=float(np.sqrt(np.mean(err**2))), spectral_error_db=spectral_error_db(xl, xl_ref, fs_x, band),
                )))  # fmt: skip
    return WorkPrecisionResult(
        scene=str(preset), band_hz=band, duration_s=duration, sample_rate_hz=fs, small_amplitude=small,
        large_amplitude=large, channel=int(channel), reference=reference_info, rows=tuple(rows),
    )  # fmt: skip


def conservation_errors(preset, over: Mapping) -> dict:
    """``{"momentum_error", "energy_drift"}`` of one render with its losses off (energy
    and momenta every 5 ms, after the last excitation ends): ``max |μ − μ₀| / |μ₀|`` of
    the spatial momentum μ = (L, P) (NaN where a held end takes momentum) and
    ``(Ē_last fifth − Ē_first fifth) / Ē``. NaN both where the render fails."""
    scene = load_preset(preset, over)
    scene = dataclasses.replace(scene, beam=dataclasses.replace(scene.beam, losses=None))
    try:
        d = render(scene, diagnostics_every_s=0.005).diagnostics
    except InstabilityError:
        return {"momentum_error": math.nan, "energy_drift": math.nan}
    end = max((e.end_s for e in scene.excitations), default=0.0)
    d = d[d[:, 0] > end + 0.002]
    if len(d) < 5 or not np.isfinite(end):
        return {"momentum_error": math.nan, "energy_drift": math.nan}
    E, mu = d[:, 1], d[:, 2:8]
    n5 = len(E) // 5
    drift = float((E[-n5:].mean() - E[:n5].mean()) / E.mean()) if E.mean() > 0 else math.nan
    free = not np.any(scene.beam.boundary.codes)
    size = float(np.linalg.norm(mu[0]))
    mom = float(np.abs(mu - mu[0]).max() / size) if free and size > 0 else math.nan
    return {"momentum_error": mom, "energy_drift": drift}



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
