"""The stability map of a scheme.

:func:`stability_map` runs one scheme over a grid of steps (as ``ω_max Δt``,
docs/theory.md §3) and excitation strengths and marks each cell ``"stable"``,
``"inaccurate"`` (partials off the reference at that strength by more than a
tolerance) or ``"failed"`` (refused at the front door, blew up, or a non-finite output).
For an explicit scheme a refused step is also run with the refusal bypassed
(:func:`reissner_audio.solve` with ``check_stability=False``) to show what the refusal
protects against.

Everything is computed at run time from the model (``ω_max``, stability limits,
partials). Pure computation: no printing, no plotting, no files (see
:mod:`reissner_audio.studies.plots` and ``examples/stability_map.py``).

Examples
--------
>>> from reissner_audio.studies.stability import stability_map
>>> m = stability_map("pinned-strip", "lgvi", omega_dt=(1.0, 2.5), strengths=(1e-3,),
...                   overrides={"beam.elements": 4}, duration_s=0.05)  # doctest: +SKIP
>>> m.status_grid()                                                     # doctest: +SKIP
array([['stable', 'failed']], dtype='<U10')
"""
from __future__ import annotations

import math
import os
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass

import numpy as np

from ._study import _MODEL, _channel_and_count, _jsonable, _names, _numbers, _omega_max, _positive, _preset, _render, _scene_overrides
from .compare import strength_overrides
from .partials import match_partials, measure_partials
from ..errors import InstabilityError, ParameterError
from ..presets.loader import load_preset
from ..schemes import get_scheme

__all__ = ["CELL_STATES", "StabilityCell", "StabilityMap", "stability_map"]

#: The marks of a stability-map cell.
CELL_STATES = ("stable", "inaccurate", "failed")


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
        Why it failed ("refused: …", "unstable: …", "non-finite output"), or
        ``"substepped: …"`` where the scheme took a shorter step than the cell's for the
        excitation's amplitude (``"lgvi-filtered"``, docs/theory.md §15.6), else "".
    dt_s, sample_rate_hz : float
        The step the scheme ran (s) and the render's sample rate (Hz), ``Δt = 1/(K fs)``.
    oversample : int
        The K the scheme ran (the cell's, or more where it substepped).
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
    _channel_and_count(channel, n_partials)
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
                sig, fs_x, _, k_run, dt_run = _render(preset, over, channel)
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
                if k_run != k:  # the scheme substepped for the amplitude (lgvi-filtered, §15.6)
                    msg, dt, k = f"substepped: K = {k_run} for the amplitude (asked {k})", dt_run, k_run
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
