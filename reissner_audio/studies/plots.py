"""Figures of the nonlinear-against-linear comparison and of the scheme studies (PNG, matplotlib's "Agg" backend).

This is the only module that imports matplotlib. Every function takes numbers
(arrays in physical units), draws one figure and writes it to ``path`` atomically (a
temporary file in the same folder, then a rename), and returns the path. Axes carry
their units, both models share one colour or level scale so that a difference in
loudness stays visible, and every figure has a title and a legend.
"""
from __future__ import annotations

import math
import os
import tempfile
from collections.abc import Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import matplotlib.ticker  # noqa: E402
import numpy as np  # noqa: E402
import scipy.signal  # noqa: E402

__all__ = [
    "UNITS", "spectrogram_pair", "pitch_glide", "extra_partials", "backbone",
    "energy", "spectrum_pair", "orbit", "plot_work_precision", "plot_stability_map",
]

#: Unit of each pickup quantity, for axis labels.
UNITS = {"displacement": "m", "velocity": "m/s", "acceleration": "m/s²", "strain": "strain"}

NONLINEAR_COLOR = "tab:red"
LINEAR_COLOR = "tab:blue"
DPI = 110


def _save(fig, path: str | os.PathLike) -> Path:
    """Write ``fig`` to ``path`` as PNG atomically and close it."""
    path = Path(path)
    fd, tmp = tempfile.mkstemp(dir=str(path.parent), prefix=f".{path.name}.", suffix=".png.part")
    os.close(fd)
    try:
        fig.savefig(tmp, format="png", dpi=DPI)
        os.chmod(tmp, 0o644)
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
    finally:
        plt.close(fig)
    return path


def _colors(n: int) -> list:
    cmap = plt.get_cmap("viridis")
    return [cmap(0.85 * i / max(n - 1, 1)) for i in range(n)]


def _amp_label(a: float) -> str:
    return f"A = {a:g}"


def spectrogram_pair(
    x_linear: np.ndarray,
    x_nonlinear: np.ndarray,
    fs: float,
    path: str | os.PathLike,
    *,
    title: str = "",
    unit: str = "m/s",
    fmin_hz: float = 20.0,
    fmax_hz: float | None = None,
    range_db: float = 100.0,
) -> Path:
    """Spectrograms of the two models side by side (linear | nonlinear), one level scale.

    Parameters
    ----------
    x_linear, x_nonlinear : ndarray (n,)
        The two renders of the same pickup (physical unit ``unit``), at ``fs`` (Hz).
    path : path
        PNG to write.
    title : str
        Figure title (the scene and the excitation strength).
    unit : str
        Unit of the samples; levels are dB re 1 of it.
    fmin_hz, fmax_hz : float
        Frequency axis (Hz, logarithmic); ``fmax_hz`` defaults to ``fs/2``.
    range_db : float
        Levels shown below the common maximum (dB).
    """
    n = min(len(x_linear), len(x_nonlinear))
    nper = int(2 ** np.clip(np.round(np.log2(n / 12)), 8, 13))
    specs = []
    for x in (x_linear, x_nonlinear):
        f, t, S = scipy.signal.spectrogram(np.asarray(x[:n], float), fs, window="hann", nperseg=nper,
                                           noverlap=3 * nper // 4, scaling="spectrum", mode="magnitude")
        specs.append(20 * np.log10(2 * S + 1e-300))  # dB re 1 unit (amplitude of a sinusoid)
    top = max(s.max() for s in specs)
    fmax = 0.5 * fs if fmax_hz is None else fmax_hz
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.6), sharey=True, constrained_layout=True)
    keep = (f >= fmin_hz) & (f <= fmax)
    im = None
    for ax, s, name in zip(axes, specs, ("linearised model", "geometrically exact (nonlinear)")):
        im = ax.pcolormesh(t, f[keep], s[keep], vmin=top - range_db, vmax=top, cmap="magma", shading="auto")
        ax.set_yscale("log")
        ax.set_ylim(max(fmin_hz, f[keep][0] if keep.any() else fmin_hz), fmax)
        ax.set_xlabel("time (s)")
        ax.set_title(name)
    axes[0].set_ylabel("frequency (Hz)")
    cb = fig.colorbar(im, ax=axes, shrink=0.95)
    cb.set_label(f"level (dB re 1 {unit})")
    fig.suptitle(title or "Spectrograms, linear | nonlinear")
    return _save(fig, path)


def pitch_glide(
    times_s: Sequence[np.ndarray],
    cents: Sequence[np.ndarray],
    amplitudes: Sequence[float],
    f_ref_hz: float,
    path: str | os.PathLike,
    *,
    linear_times_s: Sequence[np.ndarray] | None = None,
    linear_cents: Sequence[np.ndarray] | None = None,
    title: str = "",
) -> Path:
    """The fundamental's pitch against time, in cents from the linear model's, per
    excitation strength (nonlinear solid; the linear model dashed).

    Parameters
    ----------
    times_s, cents : sequences of ndarray
        One partial track per strength: frame times (s) and the deviation (cents) from
        ``f_ref_hz``; NaN where the track is absent.
    amplitudes : sequence of float
        The excitation factor of each track (legend).
    f_ref_hz : float
        The linear fundamental (Hz), 0 cents; the right axis reads Hz.
    linear_times_s, linear_cents : sequences of ndarray, optional
        The linear model's tracks, drawn dashed.
    """
    fig, ax = plt.subplots(figsize=(8, 4.6), constrained_layout=True)
    cols = _colors(len(amplitudes))
    for k, (t, c, a) in enumerate(zip(times_s, cents, amplitudes)):
        ax.plot(t, c, "-", color=cols[k], lw=2, label=f"nonlinear, {_amp_label(a)}")
    if linear_times_s is not None:
        for k, (t, c) in enumerate(zip(linear_times_s, linear_cents)):
            ax.plot(t, c, "--", color=cols[k], lw=1.2, label="linear model" if k == len(cols) - 1 else None)
    ax.axhline(0.0, color="0.5", lw=0.8)
    ax.set_xlabel("time (s)")
    ax.set_ylabel("fundamental − linear fundamental (cents)")
    sec = ax.secondary_yaxis("right", functions=(lambda c: f_ref_hz * 2.0 ** (np.asarray(c) / 1200.0),
                                                 lambda f: 1200.0 * np.log2(np.maximum(np.asarray(f), 1e-12) / f_ref_hz)))
    sec.yaxis.set_major_formatter(matplotlib.ticker.ScalarFormatter(useOffset=False))
    sec.set_ylabel("fundamental (Hz)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="best")
    ax.set_title(title or f"Pitch glide of the fundamental (linear {f_ref_hz:.2f} Hz)")
    return _save(fig, path)


def extra_partials(
    amplitudes: Sequence[float],
    total_db: Sequence[float],
    partial_amplitudes: Sequence[float],
    partial_levels_db: Sequence[float],
    difference_db: Sequence[float],
    path: str | os.PathLike,
    *,
    floor_db: float = -100.0,
    title: str = "",
) -> Path:
    """Left: the level of the partials the linear model lacks against excitation
    strength (their power sum, and each one). Right: the difference between the two
    renders, ``10 log10(Σ(nl − lin)² / Σ lin²)``, against excitation strength.

    Parameters
    ----------
    amplitudes : sequence of float
        Excitation factors A (dimensionless, the preset's strength × A).
    total_db : sequence of float
        Power sum of the extra partials per A (dB re the strongest peak); −inf if none.
    partial_amplitudes, partial_levels_db : sequences of float
        Every extra partial as (A, level dB re the strongest peak), for the scatter.
    difference_db : sequence of float
        Per A (dB).
    floor_db : float
        Where "none found" (−inf) is drawn (dB).
    """
    a = np.asarray(amplitudes, float)
    tot = np.asarray(total_db, float)
    fig, (ax, bx) = plt.subplots(1, 2, figsize=(11, 4.4), constrained_layout=True)
    if len(partial_amplitudes):
        ax.scatter(partial_amplitudes, partial_levels_db, s=14, color="0.45", alpha=0.7, label="each extra partial")
    shown = np.where(np.isfinite(tot), tot, floor_db)
    ax.plot(a, shown, "o-", color=NONLINEAR_COLOR, lw=2, label="all extra partials (power sum)")
    if np.any(~np.isfinite(tot)):
        ax.plot(a[~np.isfinite(tot)], shown[~np.isfinite(tot)], "v", color=NONLINEAR_COLOR, ms=9,
                label=f"none above {floor_db:g} dB")
    ax.set_xscale("log")
    ax.set_xlabel("excitation strength A (× the preset's)")
    ax.set_ylabel("level (dB re the strongest partial)")
    ax.set_title("Partials the linear model does not have")
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=8)
    d = np.asarray(difference_db, float)
    bx.plot(a, np.where(np.isfinite(d), d, np.nan), "s-", color="k", lw=2, label="nonlinear − linear")
    bx.set_xscale("log")
    bx.set_xlabel("excitation strength A (× the preset's)")
    bx.set_ylabel("difference energy / linear energy (dB)")
    bx.set_title("How far the two renders differ")
    bx.grid(alpha=0.3, which="both")
    bx.legend(fontsize=8)
    fig.suptitle(title or "Nonlinear against linear")
    return _save(fig, path)


def backbone(
    mode_amplitude_nonlinear: Sequence[float],
    freqs_nonlinear_hz: Sequence[float],
    mode_amplitude_linear: Sequence[float],
    freqs_linear_hz: Sequence[float],
    amplitudes: Sequence[float],
    path: str | os.PathLike,
    *,
    unit: str = "m/s",
    title: str = "",
) -> Path:
    """The backbone of the fundamental: its early frequency against its amplitude, for
    both models, each point labelled with its excitation factor and its shift (cents).

    Parameters
    ----------
    mode_amplitude_nonlinear, freqs_nonlinear_hz : sequences of float
        Per render: the mode's amplitude (``unit``) and early frequency (Hz).
    mode_amplitude_linear, freqs_linear_hz : sequences of float
        The same for the linear model.
    amplitudes : sequence of float
        The excitation factors (labels).
    """
    an, fn = np.asarray(mode_amplitude_nonlinear, float), np.asarray(freqs_nonlinear_hz, float)
    al, fl = np.asarray(mode_amplitude_linear, float), np.asarray(freqs_linear_hz, float)
    fig, ax = plt.subplots(figsize=(8, 4.6), constrained_layout=True)
    ax.plot(al, fl, "o--", color=LINEAR_COLOR, mfc="white", lw=1.5, label="linearised model")
    ax.plot(an, fn, "o-", color=NONLINEAR_COLOR, lw=2, label="geometrically exact (nonlinear)")
    for x, f, f0, a in zip(an, fn, fl, amplitudes):
        if np.isfinite(f) and np.isfinite(f0) and f0 > 0:
            ax.annotate(f"A={a:g}\n{1200 * math.log2(f / f0):+.2f} c", (x, f), textcoords="offset points",
                        xytext=(6, 6), fontsize=8)
    ax.set_xscale("log")
    ax.margins(x=0.12, y=0.15)
    ax.yaxis.set_major_formatter(matplotlib.ticker.ScalarFormatter(useOffset=False))
    ax.ticklabel_format(axis="y", style="plain", useOffset=False)
    ax.set_xlabel(f"amplitude of the mode over the first periods ({unit})")
    ax.set_ylabel("early frequency of the fundamental (Hz)")
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=9)
    ax.set_title(title or "Backbone of the fundamental")
    return _save(fig, path)


def energy(
    times_s: Sequence[np.ndarray],
    energy_nonlinear_j: Sequence[np.ndarray],
    energy_linear_j: Sequence[np.ndarray],
    amplitudes: Sequence[float],
    path: str | os.PathLike,
    *,
    title: str = "",
) -> Path:
    """Total energy of the beam against time, both models (nonlinear solid, linear
    dashed), one colour per excitation strength; below, their relative difference
    ``E_nonlinear / E_linear − 1``.

    Parameters
    ----------
    times_s : sequence of ndarray
        Times of the diagnostics (s), per strength.
    energy_nonlinear_j, energy_linear_j : sequences of ndarray
        Energy (J) of each model at those times.
    amplitudes : sequence of float
        The excitation factors (legend).
    """
    fig, (ax, bx) = plt.subplots(2, 1, figsize=(8, 6.4), sharex=True, constrained_layout=True,
                                 gridspec_kw={"height_ratios": [3, 2]})
    cols = _colors(len(amplitudes))
    lows, highs = [], []
    for k, (t, en, el, a) in enumerate(zip(times_s, energy_nonlinear_j, energy_linear_j, amplitudes)):
        en, el = np.asarray(en, float), np.asarray(el, float)
        ax.plot(t, np.where(en > 0, en, np.nan), "-", color=cols[k], lw=2, label=f"nonlinear, {_amp_label(a)}")
        ax.plot(t, np.where(el > 0, el, np.nan), "--", color="k", lw=0.9, label="linear" if k == len(cols) - 1 else None)
        loud = el > 1e-3 * np.max(el, initial=0.0)  # once the excitation has put energy in
        with np.errstate(divide="ignore", invalid="ignore"):
            rel = np.where(loud, en / el - 1.0, np.nan)
        bx.plot(t, rel, "-", color=cols[k], lw=1.5, label=_amp_label(a))
        if loud.any():
            lows.append(min(en[loud].min(), el[loud].min()))
            highs.append(max(en.max(), el.max()))
    if lows:
        ax.set_ylim(0.3 * min(lows), 3.0 * max(highs))
    ax.set_yscale("log")
    ax.set_ylabel("energy of the beam (J)")
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=8, ncol=2)
    ax.set_title(title or "Energy against time")
    bx.axhline(0.0, color="0.5", lw=0.8)
    bx.set_xlabel("time (s)")
    bx.set_ylabel("E_nonlinear / E_linear − 1")
    bx.grid(alpha=0.3)
    bx.legend(fontsize=8, ncol=len(amplitudes))
    return _save(fig, path)


def spectrum_pair(
    freqs_hz: np.ndarray,
    level_nonlinear_db: np.ndarray,
    level_linear_db: np.ndarray,
    path: str | os.PathLike,
    *,
    marks_hz: Sequence[float] = (),
    marks_label: str = "",
    unit: str = "m/s",
    fmin_hz: float | None = None,
    fmax_hz: float | None = None,
    floor_db: float | None = None,
    title: str = "",
    panels: Sequence[tuple] = (),
) -> Path:
    """Spectra of the two models overlaid, with vertical marks (e.g. closed-form
    frequencies).

    Parameters
    ----------
    freqs_hz : ndarray (m,)
        Frequencies (Hz).
    level_nonlinear_db, level_linear_db : ndarray (m,)
        Amplitude spectra (dB re 1 ``unit``).
    marks_hz : sequence of float
        Frequencies to mark (Hz), labelled ``marks_label`` in the legend.
    fmin_hz, fmax_hz : float, optional
        Frequency range (Hz).
    floor_db : float, optional
        Lowest level shown (dB re 1 ``unit``).
    panels : sequence of (name, nonlinear_db, linear_db[, unit])
        More pickups drawn below, each in its own panel (same frequencies, the unit
        ``unit`` unless given); the first panel is named by ``title``.
    """
    rows = [("", level_nonlinear_db, level_linear_db, unit), *[(*p, unit)[:4] for p in panels]]
    fig, axes = plt.subplots(len(rows), 1, figsize=(10, 3.4 * len(rows) + 0.6), sharex=True,
                             constrained_layout=True, squeeze=False)
    for ax, (name, ln, ll, u) in zip(axes[:, 0], rows):
        ax.plot(freqs_hz, ll, color=LINEAR_COLOR, lw=1.0, label="linearised model")
        ax.plot(freqs_hz, ln, color=NONLINEAR_COLOR, lw=1.0, alpha=0.85, label="geometrically exact (nonlinear)")
        for i, f in enumerate(marks_hz):
            ax.axvline(f, color="k", ls=":", lw=1.0, label=marks_label if i == 0 and marks_label else None)
        ax.set_ylabel(f"level (dB re 1 {u})")
        ax.grid(alpha=0.3)
        top = np.nanmax(np.concatenate([ln[np.isfinite(ln)], ll[np.isfinite(ll)]]))
        ax.set_ylim(floor_db if floor_db is not None and u == unit else top - 120, top + 5)
        if name:
            ax.set_title(name, fontsize=10)
        ax.legend(fontsize=8, loc="upper right")
    ax = axes[-1, 0]
    ax.set_xlabel("frequency (Hz)")
    ax.set_xlim(fmin_hz if fmin_hz is not None else freqs_hz[0], fmax_hz if fmax_hz is not None else freqs_hz[-1])
    fig.suptitle(title or "Spectra, nonlinear against linear")
    return _save(fig, path)


def orbit(
    y_nonlinear: np.ndarray,
    z_nonlinear: np.ndarray,
    y_linear: np.ndarray,
    z_linear: np.ndarray,
    path: str | os.PathLike,
    *,
    unit: str = "mm",
    scale: float = 1e3,
    title: str = "",
    time_s: np.ndarray | None = None,
    ellipse: tuple | None = None,
) -> Path:
    """The tip's trajectory in the cross-section plane (z against y), both models, and
    optionally the orientation of the orbit's ellipse against time.

    Parameters
    ----------
    y_nonlinear, z_nonlinear, y_linear, z_linear : ndarray (n,)
        Displacements (m) along y and z.
    unit, scale : str, float
        Axis unit and the factor from metres to it (default mm, 1e3).
    time_s : ndarray (n,), optional
        Times (s); the orbits are then coloured by time.
    ellipse : tuple (t_s, angle_nonlinear_deg, angle_linear_deg), optional
        The major axis' direction per period (degrees from y), drawn in a third panel
        (see :func:`reissner_audio.studies.analysis.orbit_ellipse`).
    """
    n_panels = 3 if ellipse is not None else 2
    fig, axes = plt.subplots(1, n_panels, figsize=(5.2 * n_panels + 1.0, 5.0), constrained_layout=True)
    pts = None
    lim = 1.05 * scale * max(np.max(np.abs(v)) for v in (y_nonlinear, z_nonlinear, y_linear, z_linear))
    for ax, (y, z, name, col) in zip(axes[:2], ((y_linear, z_linear, "linearised model", LINEAR_COLOR),
                                                 (y_nonlinear, z_nonlinear, "geometrically exact (nonlinear)", NONLINEAR_COLOR))):
        y, z = np.asarray(y) * scale, np.asarray(z) * scale
        if time_s is not None:
            pts = ax.scatter(y, z, c=time_s, s=0.4, cmap="viridis", rasterized=True)
        else:
            ax.plot(y, z, color=col, lw=0.6)
        ax.plot(y[:1], z[:1], "k^", ms=7, label="start")
        ax.set_xlim(-lim, lim)
        ax.set_ylim(-lim, lim)
        ax.set_aspect("equal", adjustable="box")
        ax.set_xlabel(f"tip displacement along y ({unit})")
        ax.set_ylabel(f"tip displacement along z ({unit})")
        ax.set_title(name)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8, loc="upper left")
    if time_s is not None:
        cb = fig.colorbar(pts, ax=axes[:2], shrink=0.85, location="bottom", aspect=40)
        cb.set_label("time (s)")
    if ellipse is not None:
        t, a_nl, a_lin = ellipse
        cx = axes[2]
        cx.plot(t, a_lin, "o--", color=LINEAR_COLOR, ms=3, lw=1.2, label="linearised model")
        cx.plot(t, a_nl, "o-", color=NONLINEAR_COLOR, ms=3, lw=2, label="geometrically exact")
        cx.set_xlabel("time (s)")
        cx.set_ylabel("direction of the orbit's major axis (degrees from y)")
        cx.set_title("Precession of the orbit (first mode)")
        cx.grid(alpha=0.3)
        cx.legend(fontsize=8)
    fig.suptitle(title or "Tip trajectory in the cross-section plane")
    return _save(fig, path)


# ============================================================== scheme studies
_SCHEME_MARKERS = {"lgvi": "o", "lgvi-planar": "s", "intrinsic": "^", "modal": "D", "modal-leapfrog": "v", "lgvi-filtered": "P",
                   "lgvi-planar-filtered": "X"}
_CELL_COLORS = {"stable": "#4daf4a", "inaccurate": "#ffbf00", "failed": "#e41a1c"}


#: Where a point's label may go, nearest first (points; x, y of the label's corner at the point).
_LABEL_OFFSETS = ((4, 3), (4, -3), (-4, 3), (-4, -3), (4, 12), (-4, 12), (4, -12), (-4, -12),
                  (16, 20), (-16, 20), (16, -20), (-16, -20), (28, 4), (-28, 4), (28, -4), (-28, -4),
                  (10, 32), (-10, 32), (10, -32), (-10, -32))  # fmt: skip


def place_labels(ax, points: Sequence[tuple[float, float, str]], fontsize: float = 7) -> list:
    """Label data points without two labels overlapping, nor a label covering a point.

    Each label tries the offsets of :data:`_LABEL_OFFSETS` around its point, nearest
    first, and takes the first that overlaps nothing placed so far, stays inside the
    axes and covers no point; a label set away from its point gets a leader line. Call
    it after the axes' limits, scales and the figure's legends are set.

    Returns
    -------
    list of matplotlib.transforms.Bbox
        The labels' boxes in display coordinates (pixels).
    """
    from matplotlib.transforms import Bbox

    fig = ax.figure
    fig.canvas.draw()  # the layout settles: display coordinates are final from here
    renderer = fig.canvas.get_renderer()
    px_per_pt = fig.dpi / 72.0
    frame = ax.get_window_extent(renderer)
    disp = ax.transData.transform([(x, y) for x, y, _ in points]) if points else np.zeros((0, 2))
    r = 3.5 * px_per_pt
    dots = [Bbox.from_extents(u - r, v - r, u + r, v + r) for u, v in disp]
    placed: list = []
    for (x, y, text), (u, v) in zip(points, disp):
        probe = ax.text(0, 0, text, fontsize=fontsize)
        w, h = probe.get_window_extent(renderer).size
        probe.remove()
        best, best_cost = None, math.inf
        for k, (dx, dy) in enumerate(_LABEL_OFFSETS):
            x0 = u + dx * px_per_pt - (w if dx < 0 else 0.0)
            y0 = v + dy * px_per_pt - (h if dy < 0 else 0.0)
            box = Bbox.from_bounds(x0, y0, w, h)
            cost = sum(box.overlaps(o) for o in placed) * 10 + sum(box.overlaps(o) for o in dots) * 10
            cost += 0 if frame.contains(x0, y0) and frame.contains(x0 + w, y0 + h) else 5
            if cost < best_cost:
                best, best_cost = (k, dx, dy, box), cost
            if cost == 0:
                break
        k, dx, dy, box = best
        leader = dict(arrowstyle="-", lw=0.5, color="0.35", shrinkA=0, shrinkB=2) if k >= 4 else None
        t = ax.annotate(text, (x, y), xytext=(dx, dy), textcoords="offset points", fontsize=fontsize,
                        ha="right" if dx < 0 else "left", va="top" if dy < 0 else "bottom", arrowprops=leader)  # fmt: skip
        t.set_in_layout(False)
        placed.append(box)
    return placed


def plot_work_precision(result, path: str | os.PathLike) -> Path:
    """Work–precision chart of :func:`reissner_audio.studies.work_precision.work_precision`.

    Left: CPU seconds per second of audio (log) against the largest pitch error of the
    partials below the band (cents, log), one line per scheme and oversampling factor,
    each point labelled ``N/K`` (placed so that no two labels overlap); the reference's
    own uncertainty as a dotted line. Middle: the same cost against the spectral error of
    the large-amplitude render (dB). Right: the conservation errors of the large-amplitude
    render with the losses off, the spatial momentum's (filled) and the energy drift's
    (open), per scheme. One legend below the panels.
    """
    fig, (ax1, ax2, ax3) = plt.subplots(1, 3, figsize=(17, 5.6), constrained_layout=True)
    schemes = list(dict.fromkeys(r.scheme for r in result.rows))
    colors = dict(zip(schemes, _colors(len(schemes))))
    labels1, labels2 = [], []
    for s in schemes:
        rows = [r for r in result.rows_of(s) if r.status == "ok"]
        for f in sorted({r.oversample_factor for r in rows}):
            sub = sorted((r for r in rows if r.oversample_factor == f), key=lambda r: r.elements)
            x = [r.cpu_s_per_audio_s for r in sub]
            label = f"{s} (K = {f:g} × auto)"
            ls = "-" if f == min(r.oversample_factor for r in rows) else "--"
            ax1.plot(x, [max(r.max_cents, 1e-4) for r in sub], ls, marker=_SCHEME_MARKERS.get(s, "o"),
                     color=colors[s], label=label)  # fmt: skip
            ax2.plot(x, [r.spectral_error_db for r in sub], ls, marker=_SCHEME_MARKERS.get(s, "o"), color=colors[s])
            ax3.plot(x, [max(r.momentum_error, 1e-16) for r in sub], ls,
                     marker=_SCHEME_MARKERS.get(s, "o"), color=colors[s])  # fmt: skip
            ax3.plot(x, [max(abs(r.energy_drift), 1e-16) for r in sub], ls, marker=_SCHEME_MARKERS.get(s, "o"),
                     mfc="none", color=colors[s], alpha=0.7)  # fmt: skip
            labels1 += [(r.cpu_s_per_audio_s, max(r.max_cents, 1e-4), f"{r.elements}/{r.oversample}") for r in sub]
            labels2 += [(r.cpu_s_per_audio_s, r.spectral_error_db, f"{r.elements}/{r.oversample}") for r in sub]
    ref = result.reference
    ax1.axhline(max(ref.uncertainty_max_cents, 1e-4), color="k", ls=":", lw=1,
                label=f"reference uncertainty ({ref.scheme}, N = {ref.elements} vs {ref.check_elements})")  # fmt: skip
    ax2.axhline(ref.uncertainty_spectral_db, color="k", ls=":", lw=1)
    if any(np.isfinite(r.momentum_error) or np.isfinite(r.energy_drift) for r in result.rows):
        ax3.set_yscale("log")
    else:  # a held end takes momentum and no run was long enough: nothing to show
        ax3.text(0.5, 0.5, "no conservation figures\n(held ends or failed runs)", ha="center", va="center", transform=ax3.transAxes)
    ax3.set_ylabel("relative momentum error (filled), |energy drift| (open), losses off")
    ax3.set_title(f"conservation at large amplitude (A = {result.large_amplitude:g}), after the excitation", fontsize=10)
    for ax in (ax1, ax2, ax3):
        ax.set_xscale("log")
        ax.xaxis.set_major_locator(matplotlib.ticker.LogLocator(base=10, subs=(1.0, 2.0, 5.0)))
        ax.xaxis.set_major_formatter(matplotlib.ticker.FuncFormatter(lambda v, _: f"{v:g}"))
        ax.xaxis.set_minor_formatter(matplotlib.ticker.NullFormatter())
        ax.set_xlabel("CPU seconds per second of audio")
        ax.grid(alpha=0.3, which="both")
        ax.margins(x=0.12, y=0.08)
    ax1.set_yscale("log")
    ax1.set_ylabel(f"largest pitch error below {result.band_hz:g} Hz (cents)")
    ax1.set_title(f"small amplitude (A = {result.small_amplitude:g}), {len(ref.partials_hz)} partials", fontsize=10)
    ax2.set_ylabel("spectral error (dB)")
    ax2.set_title(f"large amplitude (A = {result.large_amplitude:g}) against the nonlinear reference", fontsize=10)
    grid = sorted({r.elements for r in result.rows})
    fig.suptitle(f"Work–precision: {result.scene}, {result.duration_s:g} s renders, N = "
                 + ", ".join(map(str, grid)) + " (labels: elements/K)")  # fmt: skip
    fig.legend(loc="outside lower center", ncol=4, fontsize=8, frameon=False)
    place_labels(ax1, labels1)
    place_labels(ax2, labels2)
    return _save(fig, path)


def _category_position(values: np.ndarray, v: float) -> float | None:
    """Where ``v`` falls on an axis of equal-width columns centred on sorted ``values``
    (log interpolation between centres; None outside them)."""
    lv = np.log(np.asarray(values, float))
    if not lv[0] <= math.log(v) <= lv[-1]:
        return None
    return float(np.interp(math.log(v), lv, np.arange(len(lv)) + 0.5))


def plot_stability_map(maps: Sequence, path: str | os.PathLike) -> Path:
    """Stability maps of :func:`reissner_audio.studies.stability.stability_map`, one panel per scheme.

    Columns: the steps ``ω_max Δt`` of the grid, equally wide (not to scale) so that
    every cell has room for its text; rows: the excitation strengths. Each cell is
    coloured stable, inaccurate or failed, cross-hatched when refused at the front door
    (the letter says what the scheme does if forced: ``B`` blow-up, ``F`` finite), else
    labelled with its largest pitch error (cents) and, where the scheme substepped for the
    amplitude, the K it ran (``K=…``); the line ``ω_max Δt = 2`` and, for an
    explicit scheme, its limit with losses. One legend below the panels.
    """
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch, Rectangle

    maps = list(maps)
    fig, axes = plt.subplots(1, len(maps), figsize=(4.8 * len(maps), 4.8), constrained_layout=True, squeeze=False)
    limits = []
    for ax, m in zip(axes[0], maps):
        x = np.array(m.omega_dt)
        y = np.array(m.strengths)
        for i, row in enumerate(m.cells):
            for j, c in enumerate(row):
                ax.add_patch(Rectangle((j, i), 1, 1, facecolor=_CELL_COLORS[c.status], edgecolor="white", lw=1.0))
                if c.message.startswith("refused"):
                    ax.add_patch(Rectangle((j, i), 1, 1, facecolor="none", edgecolor="0.15", hatch="xx", lw=0.0))
                text = "" if c.status == "failed" else f"{c.error_cents:.2g}"
                if c.forced:
                    text = "B" if c.forced.startswith("unstable") else "F"
                if c.message.startswith("substepped"):  # the scheme shortened the step for the amplitude
                    text += f"\nK={c.oversample}"
                if text:
                    ax.text(j + 0.5, i + 0.5, text, ha="center", va="center", fontsize=7,
                            bbox=dict(boxstyle="round,pad=0.15", fc="white", ec="none", alpha=0.8))  # fmt: skip
        for v, ls in ((2.0, "-"), (m.limit_omega_dt, "--")):
            pos = None if v is None else _category_position(x, v)
            if pos is not None:
                ax.axvline(pos, color="k", ls=ls, lw=1.4 if ls == "-" else 1.0)
        if m.limit_omega_dt is not None:
            limits.append(m.limit_omega_dt)
        ax.set_xlim(0, len(x))
        ax.set_ylim(0, len(y))
        ax.set_xticks(np.arange(len(x)) + 0.5, [f"{v:.4g}" for v in x], rotation=45 if len(x) > 5 else 0, fontsize=8)
        ax.set_yticks(np.arange(len(y)) + 0.5, [f"{v:g}" for v in y], fontsize=8)
        ax.set_xlabel("ω_max Δt (columns not to scale)")
        ax.set_ylabel("excitation strength (× preset)")
        ax.set_title(f"{m.label}\nN = {m.elements}; tol. {m.tolerance_cents:g} cents", fontsize=10)
    handles = [Patch(facecolor=_CELL_COLORS[s], label=s) for s in ("stable", "inaccurate", "failed")]
    handles.append(Patch(facecolor=_CELL_COLORS["failed"], edgecolor="0.15", hatch="xx", label="refused (B/F: forced run blew up / stayed finite)"))
    handles.append(Line2D([], [], color="k", lw=1.4, label="ω_max Δt = 2"))
    if limits:
        handles.append(Line2D([], [], color="k", ls="--", lw=1.0, label="explicit limit with losses (" + ", ".join(f"{v:.4g}" for v in sorted(set(limits))) + ")"))
    fig.legend(handles=handles, loc="outside lower center", ncol=len(handles), fontsize=8, frameon=False)
    fig.suptitle(f"Stability map: {maps[0].scene} (cell text: largest pitch error against the reference, cents; "
                 "K=…: the scheme substepped for the amplitude)", fontsize=10)
    return _save(fig, path)

