"""A pluginval-style validation suite: every check on any preset, built-in or a user file.

``reissner-audio validate PRESET [--seed N] [--strictness 1..10] [--set KEY=VALUE ...]``
runs the checks below and prints one line each (:mod:`reissner_audio.cli.main`; this module
never prints). Each check is a function ``check_xxx(ctx) -> CheckResult``; a higher
strictness tries more cases and renders longer excerpts. Every check renders SHORT
excerpts (strictness 1: 0.02 s for the structural checks).

Which scene each check runs
---------------------------
*As-is* (the preset with the user's ``--set``, nothing reduced): ``block-sizes``,
``lifecycle``, ``guard``, ``wav``.

*Cost-capped* (``beam.elements`` lowered, only if the preset's cost ``nodes × K × fs``
is above the check's budget; the figure says ``elements N→n``): ``sample-rates``,
``automation``, ``values``, ``allocation``, ``long-runs``. The oversampling ``K`` of this
package is set by the cross-section, not the mesh, so fewer elements only shorten the
node loop; the code paths are the same. ``fuzz`` caps ``beam.elements`` at 6 in every
generated scene and skips (counted as "skipped (cost)") the render of scenes with
``K > 32`` or ``nodes × K > 2000``, after validating them.

Checks
------
block-sizes
    Bit-identical output for block sizes 1, 2, 3, 7, 31, 32, 33, 64, 127, 128, 512, 1024,
    8193, the whole excerpt in one call and random partitions with zero-length blocks
    (``out=`` for blocks above ``max_block`` = 512), with a live strike at a fixed frame.
lifecycle
    ``reset()``, a second ``prepare()`` (other ``max_block``; and via another rate),
    ``get_state()``/``set_state()`` mid-render (same and a fresh instance; the state
    re-read byte-identical), and two instances in two threads: all equal a fresh render.
sample-rates
    22.05, 44.1, 48, 96, 192 kHz (3 at strictness ≤ 2, 4 at ≤ 4): the fundamental
    within 1 cent and its level within 0.5 dB of the 48 kHz render, per channel
    (physical units, same physical time window after the excitation, damped
    variable-projection fit).
automation
    The Synth has no parameter-automation API: drive level and position are automated by
    live ``strike()`` events every 32 frames; losses and pickup positions by moving the
    state (``get_state``/``set_state``) into a Synth prepared with the new value every
    32 frames (K pinned; the pickups move by 0.25 % of L per step). The strikes are soft
    (2 ms), so that the signal's own sample-to-sample steps are small. Click criterion:
    per channel, ``max|y[n+1] − y[n]|`` of the automated render ≤ ``CLICK_FACTOR`` (2) ×
    the same figure of the un-automated reference (the same strikes, all at the top
    level, the preset's losses and pickups); and its RMS level within −6 … +6 dB of the
    reference (−20 … +6 dB when the drive level is automated), so that a state move that
    silences a filter is caught too.
values
    No NaN, Inf or subnormal in the output or any state array (scheme and Synth, every 8
    blocks) over a decaying tail of 0.5 s × strictness; the time per 256-frame block at
    the end within ``SLOWDOWN_LIMIT`` (1.5) × the start (the fastest of 8 blocks, re-run
    from snapshots three times, interleaved). A far-tail probe (rest shape, velocities
    scaled to 1e-300) reports its speed and the subnormals the arithmetic produces; it
    is not judged (no render reaches it within the 600 s limit).
guard
    A NaN injected into ``_scheme.xi`` stops the render with an InstabilityError naming
    the step, time and node; stepping again raises; ``reset()`` recovers; a NaN in every
    array of a ``set_state`` snapshot is refused, raises, or never reaches the output; a
    Synth render loop that writes at the end and ``render_to_wav`` of a runaway strike
    write no file.
allocation
    ``process()`` after ``prepare()``: numba NRT allocations inside kernels (the NRT
    count minus the one MemInfo that unboxing makes per array argument, counted per
    kernel call) must be 0; tracemalloc: net < 64 B per call and peak < 8 KiB per call
    (a 1024-frame output block is ≥ 8 KiB, so any block-sized temporary shows).
fuzz
    ``hypothesis`` (seeded, no database, no shrinking) mutates the preset's TOML dict
    (values, types, keys, unit suffixes, tables, kinds, shapes; 200 × strictness scenes):
    each renders 32 finite frames, or is refused by a ReissnerError naming a field, or
    stops with an InstabilityError; anything else (another exception, a refusal naming
    no field, a non-finite sample, a case over the time box) is a failure.
wav
    Round trips over PCM_16/24/32, FLOAT, DOUBLE and channel counts (1, 2, the preset's;
    8 from strictness 3, 64 from 7), exact ±1 included: PCM within 1 LSB, float exact;
    full-scale overshoot clipped, counted, warned, never wrapped; NaN/Inf refused before
    the file is opened (an existing target untouched); an interrupted (KeyboardInterrupt)
    or failing (OSError, RuntimeError) write, a render_to_wav interrupted in the write or
    in the synthesis: no file, no temporary left.
long-runs
    100 live strikes in a row: the fundamental after the last within 1 cent of the one
    after the first; a 60 s lossless render keeps the energy within the bound of the
    package's own energy test (band ≤ 2 % of the mean, drift ≤ 10 % of the band), with
    the nonlinear scheme on a coarse beam when affordable, else the linear model.
"""
from __future__ import annotations

import contextlib
import copy
import dataclasses
import math
import os
import queue
import re
import sys
import tempfile
import threading
import time
import tomllib
import tracemalloc
import warnings
from collections.abc import Callable, Iterable, Iterator, Mapping
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import InstabilityError, ParameterError, PresetError, ReissnerError
from ..engine.scene import Scene
from ..engine.synth import Synth

__all__ = [
    "CheckResult", "Hooks", "Context", "CHECKS", "DEFAULT_STRICTNESS", "BLOCK_SIZES", "RATES_HZ",
    "check_block_sizes", "check_lifecycle", "check_sample_rates", "check_automation", "check_values",
    "check_guard", "check_allocation", "check_fuzz", "check_wav", "check_long_runs",
    "check_names", "iter_validation", "run_validation",
]  # fmt: skip

DEFAULT_STRICTNESS = 5
BLOCK_SIZES = (1, 2, 3, 7, 31, 32, 33, 64, 127, 128, 512, 1024, 8193)
RATES_HZ = (22_050.0, 44_100.0, 48_000.0, 96_000.0, 192_000.0)
MAX_BLOCK = 512
CENTS_LIMIT = 1.0
LEVEL_DB_LIMIT = 0.5
CLICK_FACTOR = 2.0
SLOWDOWN_LIMIT = 1.5
NET_BYTES_PER_CALL = 64
PEAK_BYTES_PER_CALL = 8192
ENERGY_BAND_LIMIT = 0.02
ENERGY_DRIFT_FLOOR = 1e-9
PICKUP_STEP = 0.0025
STRIKE_S = 2e-3  # automation strikes: a soft mallet, so that a click stands out of the signal
FUZZ_ELEMENTS = 6
FUZZ_FRAMES = 32
FUZZ_MAX_K = 32
FUZZ_MAX_NODE_K = 2000
FUZZ_TIMEOUT_S = 60.0
_TINY = np.finfo(np.float64).tiny


# ------------------------------------------------------------------------ results
@dataclass(frozen=True)
class CheckResult:
    """The outcome of one check.

    Attributes
    ----------
    name : str
        Short name (``"block-sizes"`` …).
    cases : int
        Cases tried (partitions, comparisons, scenes …).
    failures : int
        Cases that failed.
    figure : str
        The measured figure, one line.
    passed : bool
    detail : str
        What ran (scene, reductions) and, on failure, the first failing cases.
    skipped : int
        Cases not run (``fuzz``: valid scenes over the cost cap).
    seconds : float
        Wall time of the check (s).
    notes : tuple of str
        One line per failed case (at most 200).
    """

    name: str
    cases: int
    failures: int
    figure: str
    passed: bool
    detail: str = ""
    skipped: int = 0
    seconds: float = 0.0
    notes: tuple[str, ...] = ()


class _Tally:
    """Cases, failures and the first few failure notes of a check."""

    def __init__(self, shown: int = 6, kept: int = 200) -> None:
        self.cases = 0
        self.failures = 0
        self.notes: list[str] = []
        self.shown = shown
        self.kept = kept

    def case(self, ok: bool, note: str = "") -> bool:
        self.cases += 1
        if not ok:
            self.failures += 1
            if len(self.notes) < self.kept:
                self.notes.append(note or "(no note)")
        return ok

    def result(self, name: str, figure: str, scope: str = "", extra: str = "", skipped: int = 0) -> CheckResult:
        parts = [p for p in (scope, extra) if p]
        if self.notes:
            shown = self.notes[: self.shown]
            parts.append("failed: " + "; ".join(shown) + (" …" if self.failures > len(shown) else ""))
        return CheckResult(name, self.cases, self.failures, figure, self.failures == 0 and self.cases > 0,
                           " | ".join(parts), skipped, notes=tuple(self.notes))  # fmt: skip


# ------------------------------------------------------------------------ context
def _default_scene_from_dict(*args, **kwargs):
    from ..presets.loader import scene_from_dict

    return scene_from_dict(*args, **kwargs)


def _default_write_wav(*args, **kwargs):
    from ..audio.wav_io import write_wav

    return write_wav(*args, **kwargs)


def _default_read_wav(*args, **kwargs):
    from ..audio.wav_io import read_wav

    return read_wav(*args, **kwargs)


def _default_render_to_wav(*args, **kwargs):
    from ..engine.renderer import render_to_wav

    return render_to_wav(*args, **kwargs)


@dataclass
class Hooks:
    """What the checks call, replaceable to prove that a check catches a broken part.

    ``synth`` builds every Synth the checks drive; ``scene_from_dict`` builds the fuzzed
    scenes; ``write_wav``/``read_wav``/``render_to_wav`` are the WAV paths under test.
    """

    synth: Callable[[Scene], Synth] = Synth
    scene_from_dict: Callable[..., Scene] = _default_scene_from_dict
    write_wav: Callable = _default_write_wav
    read_wav: Callable = _default_read_wav
    render_to_wav: Callable = _default_render_to_wav


def _check_int(field_name: str, value: object, lo: int, hi: int) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or not lo <= int(value) <= hi:
        raise ParameterError(field_name, value, f"an integer from {lo} to {hi}")
    return int(value)


class Context:
    """A preset loaded for validation, with the settings every check reads.

    Parameters
    ----------
    preset : str or path
        A preset name or a ``.toml`` file.
    overrides : dict, optional
        Dotted keys → values (as ``--set``), applied before every check.
    seed : int
        Seed of every random choice (partitions, strikes, hypothesis).
    strictness : int
        1 … 10: more cases and longer excerpts as it grows.
    jobs : int, optional
        Threads for independent renders (default: up to 2).
    hooks : Hooks, optional

    Raises
    ------
    ReissnerError
        The preset cannot be found, parsed or validated (bad input).
    """

    def __init__(self, preset, overrides: Mapping | None = None, *, seed: int = 0,
                 strictness: int = DEFAULT_STRICTNESS, jobs: int | None = None, hooks: Hooks | None = None) -> None:  # fmt: skip
        from ..presets.loader import apply_overrides, find_preset, load_preset

        self.seed = _check_int("seed", seed, 0, 2**32 - 1)
        self.strictness = _check_int("strictness", strictness, 1, 10)
        self.jobs = max(1, min(2, os.cpu_count() or 1)) if jobs is None else _check_int("jobs", jobs, 1, 64)
        self.hooks = hooks or Hooks()
        self.overrides = dict(overrides or {})
        self.path = find_preset(preset)
        self.scene = load_preset(self.path, self.overrides)  # bad input raises here
        try:
            raw = tomllib.loads(self.path.read_text(encoding="utf-8"))
        except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError) as exc:  # pragma: no cover - load_preset read it
            raise PresetError(f"{self.path}: {exc}") from None
        self.data = apply_overrides(copy.deepcopy(raw), self.overrides) if self.overrides else raw
        self.base_dir = self.path.resolve().parent
        self.name = self.scene.name

    # ---------------------------------------------------------------- scenes
    def derive(self, overrides: Mapping | None = None, *, lossless: bool = False) -> Scene:
        """The preset (with the user's overrides) plus ``overrides``; ``lossless`` drops
        the ``[beam.loss]`` table."""
        from ..presets.loader import scene_from_dict

        data = copy.deepcopy(self.data)
        if lossless and isinstance(data.get("beam"), dict):
            data["beam"].pop("loss", None)
        return scene_from_dict(data, overrides=dict(overrides or {}), base_dir=self.base_dir,
                               source=str(self.path), default_name=self.path.stem)  # fmt: skip

    def reduced(self, budget: float, overrides: Mapping | None = None, *, lossless: bool = False,
                min_elements: int = 2) -> tuple[Scene, str]:  # fmt: skip
        """The derived scene with the most elements (≤ the preset's) whose cost
        ``nodes × K × fs`` (node-steps per audio second) is at most ``budget``.

        Returns the scene and a note (``"as-is (32 elements)"`` or ``"elements 48→12"``).
        """
        overrides = dict(overrides or {})
        base = self.derive(overrides, lossless=lossless)
        n0 = base.beam.elements
        if _cost(base) <= budget:
            return base, f"as-is ({n0} elements)"
        k = base.oversampling()[0]
        n = max(min_elements, min(n0 - 1, int(budget / (k * base.render.sample_rate_hz)) - 1))
        tried: set[int] = set()
        best = None
        while n not in tried:
            tried.add(n)
            try:
                sc = self.derive({**overrides, "beam.elements": n}, lossless=lossless)
            except ParameterError:  # e.g. a curvature that needs a finer mesh
                n = min(n0, n + max(1, n // 4))
                continue
            best = sc
            if _cost(sc) <= budget or n <= min_elements:
                break
            n = max(min_elements, int(n * 0.8))
        if best is None:
            return base, f"as-is ({n0} elements; no coarser mesh is valid)"
        return best, f"elements {n0}→{best.beam.elements}"

    def new_synth(self, scene: Scene, fs: float | None = None, max_block: int = MAX_BLOCK) -> Synth:
        synth = self.hooks.synth(scene)
        synth.prepare(scene.render.sample_rate_hz if fs is None else fs, max_block)
        return synth

    def rng(self, salt: str) -> np.random.Generator:
        return np.random.default_rng([self.seed, *salt.encode()])

    # ---------------------------------------------------------------- strictness
    @property
    def excerpt_s(self) -> float:
        """Length of the as-is excerpts (s): 0.02 × strictness."""
        return 0.02 * self.strictness

    @property
    def budget(self) -> float:
        """Node-steps per audio second a cost-capped check may use."""
        return 2.6e7 * self.strictness


def _cost(scene: Scene) -> float:
    return scene.beam.nodes * scene.oversampling()[0] * scene.render.sample_rate_hz


def _frames(scene: Scene, seconds: float) -> int:
    return max(1, int(round(seconds * scene.render.sample_rate_hz)))


def _render(synth: Synth, n: int, block: int = MAX_BLOCK) -> np.ndarray:
    out = np.zeros((n, synth.n_channels))
    done = 0
    while done < n:
        m = min(block, n - done)
        synth.process(m, out=out[done : done + m])
        done += m
    return out


def _same(a: np.ndarray, b: np.ndarray) -> bool:
    return a.shape == b.shape and a.dtype == b.dtype and a.tobytes() == b.tobytes()


def _first_diff(a: np.ndarray, b: np.ndarray) -> str:
    if a.shape != b.shape:
        return f"shape {a.shape} vs {b.shape}"
    bad = np.argwhere(a.view(np.uint64) != b.view(np.uint64)) if a.dtype == np.float64 else np.argwhere(a != b)
    if not bad.size:
        return "equal"
    i = tuple(bad[0])
    return f"first difference at frame {i[0]}: {a[i]!r} vs {b[i]!r} (max |Δ| {np.nanmax(np.abs(a - b)):.3g})"


def _strike_spec(scene: Scene) -> tuple[float, tuple[float, float, float], float]:
    """(position, direction, impulse) of the checks' live strikes: the preset's first
    excitation's point and direction (else 0.3 L, z), an impulse giving the whole beam
    2 mm/s."""
    beam = scene.beam
    L = beam.length_m
    pos, d = 0.3 * L, (0.0, 0.0, 1.0)
    if scene.excitations:
        e = scene.excitations[0]
        pos, d = float(e.position_m), tuple(float(c) for c in e.direction)
    held = {"left": beam.boundary.left != "free", "right": beam.boundary.right != "free"}
    h = beam.spacing_m
    if held["left"] and pos < h:
        pos = min(L, 0.3 * L)
    if held["right"] and pos > L - h:
        pos = 0.7 * L
    return pos, d, 2e-3 * beam.mass_kg


def _excitation_end_s(scene: Scene) -> float:
    """When the scene's excitations have stopped pushing (s); inf for a live input."""
    from ..audio.excitation import Hammer

    end = 0.0
    for e in scene.excitations:
        if isinstance(e, Hammer):
            end = max(end, e.time_s + 4.0 * e.contact_time_estimate_s())
        else:
            end = max(end, e.end_s)
    return end


def _lowest_elastic_hz(scene: Scene) -> float:
    from ..model.linear import linear_model

    f = linear_model(scene.beam).frequencies_hz
    f = f[f > max(1.0, 1e-6 * f.max())]
    return float(f[0]) if f.size else 100.0


def _state_arrays(state: Mapping, prefix: str = "") -> Iterator[tuple[str, np.ndarray]]:
    for k, v in state.items():
        if isinstance(v, Mapping):
            yield from _state_arrays(v, f"{prefix}{k}.")
        elif isinstance(v, np.ndarray) and v.dtype.kind == "f":
            yield f"{prefix}{k}", v


def _subnormals(a: np.ndarray) -> int:
    a = np.abs(np.asarray(a, dtype=np.float64))
    return int(np.count_nonzero((a > 0) & (a < _TINY)))


# ------------------------------------------------------------------ fundamentals
def _peaks_with_levels(x: np.ndarray, fs: float, fmin: float, n: int = 10) -> tuple[np.ndarray, np.ndarray]:
    from ..studies.analysis import spectral_peaks

    f = spectral_peaks(x, fs, n, fmin_hz=fmin, rel_height=1e-4)
    t = np.arange(len(x)) / fs
    xm = (x - x.mean()) * np.hanning(len(x))
    mags = np.array([abs(np.dot(xm, np.exp(-2j * np.pi * fk * t))) for fk in f])
    return f, mags


def _guesses(x: np.ndarray, fs: float, fmin: float, n: int = 5, rel_db: float = -30.0, floor_db: float = -40.0,
             near: float | None = None) -> list[float]:
    """The fundamental (lowest peak within ``rel_db`` of the strongest) first, then the
    strongest other peaks, ``n`` in all (fitted together, against leakage)."""
    f, m = _peaks_with_levels(x, fs, fmin, n=12)
    if not f.size:
        return []
    keep = m >= m.max() * 10 ** (rel_db / 20)
    f0 = float(f[keep].min())
    if near is not None:  # the same partial as in another window
        f0 = float(f[np.argmin(np.abs(f - near))])
    others = [float(fk) for fk, mk in sorted(zip(f, m), key=lambda p: -p[1])
              if abs(fk - f0) > 1e-9 and mk >= m.max() * 10 ** (floor_db / 20) and fk < 0.4 * fs]
    sep = 4.5 * fs / len(x)  # Hann sidelobes sit 2.5 and 3.5 bins off a partial
    chosen = [f0]
    for fk in others:
        if len(chosen) == n:
            break
        if all(abs(fk - c) > sep for c in chosen):
            chosen.append(fk)
    return chosen


def _analysis_rate(x: np.ndarray, fs: float, f_low: float) -> tuple[np.ndarray, float]:
    """``x`` (the whole render, one channel) resampled for fitting to ``20 f_low``
    rounded up to a multiple of 1 kHz (at least 4 kHz): partials up to ~9 f_low stay, the
    fit gets cheap. The rate depends on ``f_low`` only, not on ``fs``, so every sample
    rate is fitted on the same partials through the same filter (with a rate-dependent
    decimation, a gliding partial's fit differed by up to 10 cents between 22.05 and
    48 kHz). ``resample_poly`` is linear-phase with its delay removed, so times and
    frequencies are kept."""
    import fractions

    import scipy.signal

    target = 1000.0 * math.ceil(max(4000.0, 20.0 * f_low) / 1000.0)
    if target >= fs:
        return x, fs
    r = fractions.Fraction(int(round(target)), int(round(fs)))
    return scipy.signal.resample_poly(x, r.numerator, r.denominator), fs * r.numerator / r.denominator


def _fit_first(t: np.ndarray, x: np.ndarray, guesses: list[float]) -> tuple[float, float]:
    from ..studies.analysis import fit_sinusoids

    f, a = fit_sinusoids(t, x, guesses, damped=True)
    return float(f[0]), float(a[0])


# =================================================================== block sizes
def _partitions(n: int, rng: np.random.Generator, n_random: int) -> list[tuple[str, list[int]]]:
    parts = []
    for b in BLOCK_SIZES:
        sizes = [b] * (n // b) + ([n % b] if n % b else [])
        parts.append((str(b), sizes))
    parts.append(("whole", [n]))
    choices = np.array([0, 0, 0, 1, 2, 5, 31, 32, 33, 100, 257, 511, 512, 513, 1500, 9000])
    choices = choices[choices <= max(1, n // 3)]  # at least three blocks with samples
    for i in range(n_random):
        sizes: list[int] = []
        while sum(sizes) < n:
            sizes.append(min(int(rng.choice(choices)), n - sum(sizes)))
        sizes.insert(int(rng.integers(0, len(sizes) + 1)), 0)  # at least one empty block
        sizes.append(0)
        parts.append((f"random{i}", sizes))
    return parts


def _render_partition(synth: Synth, sizes: list[int], n: int, strike_at: int, spec) -> np.ndarray:
    pos, d, imp = spec
    out = np.zeros((n, synth.n_channels))
    done, struck = 0, False
    for m in sizes:
        if not struck and done + m > strike_at:
            synth.strike(pos, imp, d, offset_frames=strike_at - done)
            struck = True
        if m > synth.max_block:
            synth.process(m, out=out[done : done + m])
        else:
            out[done : done + m] = synth.process(m)
        done += m
    return out


def check_block_sizes(ctx: Context) -> CheckResult:
    """Bit-identical output however the excerpt is cut into blocks (as-is)."""
    scene = ctx.scene
    n = _frames(scene, ctx.excerpt_s)
    parts = _partitions(n, ctx.rng("blocks"), 2 + ctx.strictness)
    spec = _strike_spec(scene)
    strike_at = n // 3
    ref_synth = ctx.new_synth(scene)
    ref = _render_partition(ref_synth, [n], n, strike_at, spec)
    tally = _Tally()
    results: dict[str, np.ndarray] = {}
    lock = threading.Lock()
    work = list(parts)

    def worker(synth: Synth) -> None:
        while True:
            with lock:
                if not work:
                    return
                label, sizes = work.pop(0)
            synth.reset()
            try:
                y = _render_partition(synth, sizes, n, strike_at, spec)
            except Exception as exc:  # reported as the case's failure
                y = exc
            with lock:
                results[label] = y

    synths = [ref_synth] + [ctx.new_synth(scene) for _ in range(ctx.jobs - 1)]
    threads = [threading.Thread(target=worker, args=(s,), daemon=True) for s in synths]
    for th in threads:
        th.start()
    for th in threads:
        th.join()
    worst = ""
    for label, _ in parts:
        y = results[label]
        if isinstance(y, Exception):
            tally.case(False, f"blocks {label}: {type(y).__name__}: {y}")
        elif not tally.case(_same(y, ref), f"blocks {label}: {_first_diff(y, ref)}"):
            worst = worst or label
    finite = bool(np.all(np.isfinite(ref)))
    tally.case(finite and np.abs(ref).max() > 0, "the reference render is silent or not finite")
    big = [b for b in BLOCK_SIZES if b >= n]
    note = f"blocks ≥ {big[0]} are the whole excerpt in one call" if big else ""
    figure = f"{len(parts)} partitions of {n} frames (live strike at frame {strike_at}): {tally.failures} differ"
    return tally.result("block-sizes", figure, f"as-is ({scene.beam.elements} elements, K={ref_synth.oversample})", note)


# ===================================================================== lifecycle
def check_lifecycle(ctx: Context) -> CheckResult:
    """reset, second prepare, state round trips and threads against a fresh render (as-is)."""
    scene = ctx.scene
    fs = scene.render.sample_rate_hz
    n = _frames(scene, ctx.excerpt_s)
    half = n // 2
    pos, d, imp = _strike_spec(scene)
    tally = _Tally()

    def play(synth: Synth, start: int = 0, stop: int = n, block: int = 100) -> np.ndarray:
        """Frames start…stop; a live strike at frame half//2 (before the snapshot)."""
        out = np.zeros((stop - start, synth.n_channels))
        done = start
        while done < stop:
            m = min(block, stop - done)
            if done <= half // 2 < done + m:
                synth.strike(pos, imp, d, offset_frames=half // 2 - done)
            synth.process(m, out=out[done - start : done - start + m])
            done += m
        return out

    fresh = ctx.new_synth(scene)
    ref = play(fresh)
    tally.case(bool(np.all(np.isfinite(ref))) and np.abs(ref).max() > 0, "the fresh render is silent or not finite")
    # reset
    fresh.reset()
    tally.case(_same(play(fresh), ref), "reset(): " + "differs from a fresh instance")
    # second prepare, another max_block
    fresh.prepare(fs, 128)
    y = play(fresh, block=128)
    tally.case(_same(y, ref), f"second prepare(fs, 128): {_first_diff(y, ref)}")
    # prepare at another rate, then back
    other = 44_100.0 if fs != 44_100.0 else 48_000.0
    fresh.prepare(other, 256)
    fresh.process(37)
    fresh.prepare(fs, 256)
    y = play(fresh, block=256)
    tally.case(_same(y, ref), f"prepare({other:g}) then prepare({fs:g}): {_first_diff(y, ref)}")
    # state round trip mid-render
    a = ctx.new_synth(scene)
    first = play(a, 0, half)
    snap = a.get_state()
    second = play(a, half, n)
    tally.case(_same(np.concatenate([first, second]), ref), "a render cut by get_state() differs")
    a.process(51)  # move on, then go back
    a.set_state(snap)
    reread = a.get_state()
    same_state = _state_equal(snap, reread)
    tally.case(same_state, "get_state() after set_state() is not byte-identical to the snapshot")
    again = play(a, half, n)
    tally.case(_same(again, second), f"set_state() mid-render, same instance: {_first_diff(again, second)}")
    b = ctx.new_synth(scene, max_block=64)
    b.process(13)
    b.set_state(snap)
    other_inst = play(b, half, n, block=64)
    tally.case(_same(other_inst, second), f"set_state() into another instance: {_first_diff(other_inst, second)}")
    # threads
    n_threads = 2 if ctx.strictness < 6 else 3
    outs: list[object] = [None] * n_threads
    synths = [ctx.new_synth(scene) for _ in range(n_threads)]
    barrier = threading.Barrier(n_threads)

    def run(i: int) -> None:
        try:
            barrier.wait()
            outs[i] = play(synths[i], block=64)
        except Exception as exc:
            outs[i] = exc

    threads = [threading.Thread(target=run, args=(i,), daemon=True) for i in range(n_threads)]
    t0 = time.perf_counter()
    for th in threads:
        th.start()
    for th in threads:
        th.join()
    wall = time.perf_counter() - t0
    for i, y in enumerate(outs):
        if isinstance(y, Exception):
            tally.case(False, f"thread {i}: {type(y).__name__}: {y}")
        else:
            tally.case(_same(y, ref), f"thread {i}: {_first_diff(y, ref)}")
    figure = (f"{tally.cases} comparisons over {n} frames (reset, 2 re-prepares, 4 state round trips, "
              f"{n_threads} threads in {wall:.2f} s): {tally.failures} differ")  # fmt: skip
    return tally.result("lifecycle", figure, f"as-is ({scene.beam.elements} elements)")


def _state_equal(a: object, b: object) -> bool:
    if isinstance(a, Mapping):
        return isinstance(b, Mapping) and set(a) == set(b) and all(_state_equal(a[k], b[k]) for k in a)
    if isinstance(a, np.ndarray):
        return isinstance(b, np.ndarray) and a.shape == b.shape and a.dtype == b.dtype and a.tobytes() == b.tobytes()
    if isinstance(a, (list, tuple)):
        return isinstance(b, (list, tuple)) and len(a) == len(b) and all(_state_equal(x, y) for x, y in zip(a, b))
    return a == b


# ================================================================== sample rates
def _rates(strictness: int) -> tuple[float, ...]:
    if strictness <= 2:
        return (44_100.0, 48_000.0, 96_000.0)
    if strictness <= 4:
        return (22_050.0, 44_100.0, 48_000.0, 96_000.0)
    return RATES_HZ


def _measurement_scene(ctx: Context, budget: float, extra: Mapping) -> tuple[Scene, str]:
    """The cost-capped scene; a live force input (no sound of its own) is replaced by a
    strike."""
    scene, note = ctx.reduced(budget, extra)
    if not scene.excitations or not math.isfinite(_excitation_end_s(scene)):
        pos, d, imp = _strike_spec(scene)
        strike = {"kind": "strike", "time_s": 0.0, "position_m": pos, "direction": list(d), "impulse_ns": 10 * imp, "duration_s": 2e-4}
        scene, note = ctx.reduced(budget, {**extra, "excitation": [strike]})
        note += "; excitations replaced by a strike (the preset has no sound of its own)"
    return scene, note


def check_sample_rates(ctx: Context) -> CheckResult:
    """The fundamental within 1 cent and its level within 0.5 dB at every rate (cost-capped).

    Each rate runs its own step ``1/(K fs)``, a few per cent from 48 kHz's. Where the
    scene's fundamental itself depends on the step (a strongly nonlinear scene: its
    pitch follows its amplitude, which follows the step's O(Δt²) error), that
    dependence is measured at 48 kHz (K against 2K) and added to the 1-cent limit:
    the check is of the audio path, not of the step. A nearly linear scene measures
    ~0 there, so its limit stays 1 cent.
    """
    from ..engine.renderer import render

    rates = _rates(ctx.strictness)
    scene, note = _measurement_scene(ctx, ctx.budget / len(rates), {"render.normalize": "none", "render.highpass_hz": 0.0})
    f_low = _lowest_elastic_hz(scene)
    t_a = _excitation_end_s(scene) + 2e-3
    cycles = 6 + ctx.strictness
    t_b = t_a + max(cycles / f_low, 0.02)
    tally = _Tally()
    fits: dict[float, list[tuple[float, float]]] = {}
    guesses: list[list[float]] = []
    ref_fs = 48_000.0
    k_ref = dataclasses.replace(scene, render=dataclasses.replace(scene.render, sample_rate_hz=ref_fs)).oversampling()[0]
    halved = (ref_fs, 2 * k_ref)  # 48 kHz at half the step: the step sensitivity
    order = [ref_fs] + [r for r in rates if r != ref_fs] + [halved]
    for key in order:
        fs, k = key if isinstance(key, tuple) else (key, scene.render.oversample)
        sc = dataclasses.replace(scene, render=dataclasses.replace(scene.render, sample_rate_hz=fs, duration_s=t_b + 5e-3, tail="cut",
                                                                   oversample=k))  # fmt: skip
        if ctx.hooks.synth is Synth:
            audio = render(sc).audio
        else:  # the Synth under test, in the same loop as render()
            synth = ctx.new_synth(sc, fs, 1024)
            lead = int(round(synth.latency_frames))
            audio = _render(synth, _frames(sc, t_b + 5e-3) + lead, 1024)[lead:]
        fits[key] = []
        for c in range(audio.shape[1]):
            y, fr = _analysis_rate(audio[:, c], fs, f_low)
            t = np.arange(len(y)) / fr
            win = (t >= t_a) & (t < t_b)
            x = y[win]
            if key == ref_fs:
                guesses.append(_guesses(x, fr, 0.5 * f_low) if np.abs(x).max() > 0 else [])
                g = guesses[c]
            else:
                g = _guesses(x, fr, 0.5 * f_low, near=guesses[c][0]) if guesses[c] and np.abs(x).max() > 0 else []
            if not g:
                fits[key].append((math.nan, math.nan))
                continue
            try:
                fits[key].append(_fit_first(t[win], x, g))
            except Exception as exc:  # a fit that cannot converge
                fits[key].append((math.nan, math.nan))
                tally.case(False, f"{fs / 1000:g} kHz (K = {k}) ch{c}: fit failed ({exc})")

    def cents_db(key, c):
        (f, a), (f0, a0) = fits[key][c], fits[ref_fs][c]
        cents = 1200 * math.log2(f / f0) if f > 0 and f0 > 0 else math.inf
        return cents, (20 * math.log10(a / a0) if a > 0 and a0 > 0 else math.inf)

    # the scene's own step sensitivity (cents), per channel; NaN-free: a failed fit counts as none
    step_c = [abs(cents_db(halved, c)[0]) if guesses[c] else 0.0 for c in range(len(guesses))]
    step_c = [s if math.isfinite(s) else 0.0 for s in step_c]
    worst_c, worst_db = 0.0, 0.0
    for fs in order[1:-1]:
        for c in range(len(fits[fs])):
            if not guesses[c]:
                continue
            cents, db = cents_db(fs, c)
            f, f0 = fits[fs][c][0], fits[ref_fs][c][0]
            worst_c = max(worst_c, abs(cents)) if math.isfinite(cents) else math.inf
            worst_db = max(worst_db, abs(db)) if math.isfinite(db) else math.inf
            tally.case(abs(cents) <= CENTS_LIMIT + step_c[c],
                       f"{fs / 1000:g} kHz ch{c}: {f:.4f} Hz vs {f0:.4f} Hz ({cents:+.3f} cent)")  # fmt: skip
            tally.case(abs(db) <= LEVEL_DB_LIMIT, f"{fs / 1000:g} kHz ch{c}: level {db:+.3f} dB")
    if not any(guesses):
        tally.case(False, "no partial found in the 48 kHz render")
    f_ref = ", ".join(f"{f:.3f}" for f, _ in fits[ref_fs])
    limit_c = CENTS_LIMIT + max(step_c, default=0.0)
    figure = (f"{len(rates)} rates ({', '.join(f'{r / 1000:g}' for r in rates)} kHz), fundamental {f_ref} Hz: "
              f"worst {worst_c:.4f} cent (≤ {CENTS_LIMIT:g} + step sensitivity {max(step_c, default=0.0):.3f} "
              f"= {limit_c:.3f}), {worst_db:.4f} dB (≤ {LEVEL_DB_LIMIT:g})")  # fmt: skip
    scope = (f"{note}; output high-pass off (its transient biases the fit); window {t_a * 1e3:.1f}–{t_b * 1e3:.1f} ms "
             f"({cycles} periods of {f_low:.1f} Hz)")  # fmt: skip
    return tally.result("sample-rates", figure, scope)


# ==================================================================== automation
def _triangle(k: int, levels: int, period: int) -> int:
    """Index 0 … levels−1 of a triangle sweep with the given period (segments)."""
    if levels == 1:
        return 0
    ph = (k % period) / period
    x = 2 * ph if ph < 0.5 else 2 - 2 * ph
    return int(round(x * (levels - 1)))


def check_automation(ctx: Context) -> CheckResult:
    """Drive level/position by live strikes, losses and pickups by state moves every
    32 frames; no NaN and no click above CLICK_FACTOR × the reference (cost-capped)."""
    seg = 32
    base, note = ctx.reduced(ctx.budget / 6, {"render.normalize": "none", "excitation": []})
    k_base = base.oversampling()[0]
    fs = base.render.sample_rate_hz
    n_seg = max(8, _frames(base, ctx.excerpt_s) // seg)
    L = base.beam.length_m
    rng = ctx.rng("automation")
    levels = np.exp(rng.uniform(math.log(0.2), 0.0, n_seg))
    positions = rng.uniform(0.05 * L, 0.95 * L, n_seg)
    theta = rng.uniform(0, 2 * math.pi, n_seg)
    directions = [(0.0, math.cos(a), math.sin(a)) for a in theta]
    top = _strike_spec(base)[2]
    # the variants a Synth is prepared for: losses × pickup offsets
    losses = base.beam.losses
    if losses is not None:
        loss_sets = [None, 0.6, 1.6]  # None = the preset's; else both T60 scaled
    else:
        loss_sets = [None, "add"]
    n_pos = 3 + 2 * ctx.strictness  # odd: offset 0 is in the middle
    offsets = PICKUP_STEP * L * (np.arange(n_pos) - n_pos // 2)
    mid = n_pos // 2
    pk0 = [p.position_m for p in base.pickups]
    synths: dict[tuple[int, int], Synth] = {}
    refused: list[str] = []

    def variant(li: int, pi: int) -> Synth | None:
        key = (li, pi)
        if key in synths:
            return synths[key]
        ov: dict = {"render.normalize": "none", "excitation": [], "render.oversample": k_base, "beam.elements": base.beam.elements}
        ls = loss_sets[li]
        if ls == "add":
            ov["beam.loss"] = {"t60_low_s": 4.0, "t60_high_s": 1.0}
        elif ls is not None:
            ov["beam.loss.t60_low_s"] = losses.t60_low_s * ls
            ov["beam.loss.t60_high_s"] = losses.t60_high_s * ls
        for i, x in enumerate(pk0):
            ov[f"pickup[{i}].position_m"] = float(np.clip(x + offsets[pi], 0.0, L))
        try:
            synths[key] = ctx.new_synth(ctx.derive(ov), fs, seg)
        except ParameterError as exc:
            refused.append(f"{ls}: {exc}")
            synths[key] = None
        return synths[key]

    def run(loss_auto: bool, pick_auto: bool, level_auto: bool) -> np.ndarray:
        cur = variant(0, mid)
        cur.reset()
        out = np.zeros((n_seg * seg, cur.n_channels))
        for k in range(n_seg):
            li = (k % len(loss_sets)) if loss_auto else 0
            pi = _triangle(k, n_pos, 2 * (n_pos - 1)) if pick_auto else mid
            nxt = variant(li, pi) or cur
            if nxt is not cur:
                nxt.set_state(cur.get_state())
                cur = nxt
            lv = levels[k] if level_auto else 1.0
            cur.strike(float(positions[k]), float(top * lv), directions[k], duration_s=STRIKE_S, offset_frames=0)
            cur.process(seg, out=out[k * seg : (k + 1) * seg])
        return out

    tally = _Tally()
    ref = run(False, False, False)
    step_ref = np.abs(np.diff(ref, axis=0)).max(axis=0)
    runs = {
        "drive level+position": (False, False, True),
        "losses": (True, False, False),
        "pickup positions": (False, True, False),
        "all at once": (True, True, True),
    }
    ratios, levels_db = {}, {}
    rms_ref = np.sqrt(np.mean(ref**2, axis=0))
    for label, flags in runs.items():
        try:
            y = run(*flags)
        except Exception as exc:
            tally.case(False, f"{label}: {type(exc).__name__}: {exc}")
            continue
        finite = bool(np.all(np.isfinite(y)))
        tally.case(finite, f"{label}: non-finite output")
        steps = np.abs(np.diff(y, axis=0)).max(axis=0)
        r = steps / np.where(step_ref > 0, step_ref, np.inf)
        ratios[label] = float(np.max(r))
        for c in range(y.shape[1]):
            tally.case(bool(r[c] <= CLICK_FACTOR),
                       f"{label} ch{c}: max|Δy| {steps[c]:.3g} = {r[c]:.2f} × the reference {step_ref[c]:.3g}")  # fmt: skip
        # nor may it lose the signal (a state move that drops a filter's history is
        # quiet, not loud): the level within 6 dB of the reference, or −20 dB … +6 dB
        # when the drive level itself is automated (0.2 … 1 × the reference's)
        lvl = 20 * np.log10(np.sqrt(np.mean(y**2, axis=0)) / np.where(rms_ref > 0, rms_ref, np.inf))
        lo = -20.0 if flags[2] else -6.0
        levels_db[label] = float(np.min(lvl))
        for c in range(y.shape[1]):
            tally.case(bool(lo <= lvl[c] <= 6.0), f"{label} ch{c}: level {lvl[c]:+.1f} dB of the reference (allowed {lo:g} … +6)")
    tally.case(bool(np.all(step_ref > 0)), "the reference render is silent")
    n_prep = sum(1 for s in synths.values() if s is not None)
    events = n_seg * (2 + 2 + 1)
    figure = (f"{n_seg} segments of {seg} frames, {events} automation events, {n_prep} prepared variants: worst "
              + ", ".join(f"{k} {v:.2f}×" for k, v in ratios.items()) + f" of the reference max|Δy| (≤ {CLICK_FACTOR:g}×); "
              + "levels " + ", ".join(f"{v:+.1f}" for v in levels_db.values()) + " dB")  # fmt: skip
    api = (f"no automation API: drive = live strike() of {STRIKE_S * 1e3:g} ms every 32 frames (level 0.2–1 × "
           f"{top:.3g} N·s, random position/direction); losses (T60 × {[s for s in loss_sets]}) and pickup "
           f"positions (steps of {100 * PICKUP_STEP:g} % L, {n_pos} positions) = get_state() → set_state() into a Synth prepared for the new "
           f"value, K pinned at {k_base}")  # fmt: skip
    extra = api + (f"; refused variants: {refused}" if refused else "")
    return tally.result("automation", figure, note, extra)


# ======================================================================== values
def _bad_values(arrays: Iterable[tuple[str, np.ndarray]]) -> tuple[int, int, list[str]]:
    nonfinite = sub = 0
    where = []
    for name, a in arrays:
        nf = int(np.count_nonzero(~np.isfinite(a)))
        sn = _subnormals(a[np.isfinite(a)])
        if nf or sn:
            where.append(f"{name} ({nf} non-finite, {sn} subnormal)")
        nonfinite += nf
        sub += sn
    return nonfinite, sub, where


def check_values(ctx: Context) -> CheckResult:
    """No NaN/Inf/subnormal and no slowdown over a decaying tail (cost-capped)."""
    T = 0.5 * ctx.strictness
    scene, note = _measurement_scene(ctx, 5e6 * ctx.strictness / T, {})
    block = 256
    synth = ctx.new_synth(scene, max_block=block)
    n_blocks = max(32, _frames(scene, T) // block)
    tally = _Tally()
    out_nf = out_sub = 0
    state_checks = state_bad = 0
    state_where: list[str] = []
    peak_first = peak_last = 0.0
    snap_first = snap_last = None
    for b in range(n_blocks):
        if b == 1:
            snap_first = synth.get_state()
        if b == n_blocks - 9:
            snap_last = synth.get_state()
        y = synth.process(block)
        nf, sn, _ = _bad_values([("out", y)])
        out_nf += nf
        out_sub += sn
        fin = np.abs(y[np.isfinite(y)])
        if b < 9:
            peak_first = max(peak_first, float(fin.max(initial=0)))
        if b >= n_blocks - 8:
            peak_last = max(peak_last, float(fin.max(initial=0)))
        if b % 8 == 7 or b == n_blocks - 1:
            arrays = list(_state_arrays(synth._scheme.get_state(), "scheme.")) + list(_state_arrays(synth.get_state(), "synth."))
            nf, sn, where = _bad_values(arrays)
            state_checks += 1
            state_bad += not tally.case(nf == 0 and sn == 0, f"block {b}: state " + ", ".join(where))
            state_where += where
    tally.case(out_nf == 0, f"{out_nf} non-finite output samples")
    tally.case(out_sub == 0, f"{out_sub} subnormal output samples")

    def timed(snap) -> float:
        """Fastest of 8 blocks from a snapshot (min: robust to a busy machine)."""
        synth.set_state(snap)
        best = math.inf
        for _ in range(8):
            t0 = time.perf_counter()
            synth.process(block)
            best = min(best, time.perf_counter() - t0)
        return best

    # far-tail probe: the rest shape with the tail's velocities scaled to 1e-300 (the
    # arithmetic of a tail that decayed for ever); reported, not judged
    st = synth._scheme.get_state()
    vel_key = "xi" if "xi" in st else ("vm" if "vm" in st else None)
    probe = None
    probe_sub = 0
    if vel_key is not None:
        v = st[vel_key].copy()
        scale = float(np.abs(v).max())
        synth.reset()
        st0 = synth._scheme.state()
        st0[vel_key] = v * (1e-300 / scale) if scale > 0 else np.full_like(v, 1e-300)
        synth._scheme.set_state(st0)
        probe = synth.get_state()
        for b in range(8):
            y = synth.process(block)
            probe_sub += _bad_values([("out", y)])[1]
        probe_sub += _bad_values(_state_arrays(synth._scheme.get_state()))[1]
    firsts, lasts, probes = [], [], []
    for _ in range(3):  # interleaved, so that a change of machine load hits all alike
        firsts.append(timed(snap_first))
        lasts.append(timed(snap_last))
        if probe is not None:
            probes.append(timed(probe))
    first = min(firsts)
    slow = min(lasts) / first
    probe_ratio = min(probes) / first if probes else math.nan
    tally.case(slow <= SLOWDOWN_LIMIT, f"tail blocks {slow:.2f}× slower than the first")
    decay_db = 20 * math.log10(peak_last / peak_first) if peak_first > 0 and peak_last > 0 else -math.inf
    figure = (f"{n_blocks} blocks of {block} ({n_blocks * block / scene.render.sample_rate_hz:.2f} s, tail {decay_db:.1f} dB): "
              f"{out_nf} non-finite, {out_sub} subnormal out, state clean in {state_checks - state_bad}/{state_checks} "
              f"snapshots; tail/start block time {slow:.2f}× (≤ {SLOWDOWN_LIMIT:g}); far-tail probe {probe_ratio:.2f}×, "
              f"{probe_sub} subnormals (reported, not judged)")  # fmt: skip
    extra = "state arrays: " + ", ".join(sorted(set(state_where))) if state_where else ""
    return tally.result("values", figure, note, extra)


# ========================================================================= guard
def _inject_nan(scheme, node: int) -> tuple[str, int]:
    """Put a NaN into the scheme's velocity state at ``node``; returns (where, the node an
    InstabilityError should name, or −1 if the scheme's layout does not say)."""
    xi = getattr(scheme, "xi", None)
    if isinstance(xi, np.ndarray) and xi.ndim == 2 and xi.shape[0] > node:
        xi[node, 0] = np.nan
        if np.isnan(scheme.state()["xi"][node]).any():
            return f"_scheme.xi[{node}, 0]", node
    st = scheme.state()
    if isinstance(st.get("xi"), np.ndarray) and st["xi"].ndim == 2 and st["xi"].shape[0] > node:
        st["xi"][node, 3] = np.nan  # the axial velocity: in every scheme's layout
        scheme.set_state(st)
        return f"state['xi'][{node}, 3] (via set_state)", node
    key = next((k for k in ("xi", "vm", "Y", "v") if isinstance(st.get(k), np.ndarray) and st[k].size), None)
    if key is None:
        key = next(k for k, v in st.items() if isinstance(v, np.ndarray) and v.dtype.kind == "f" and v.size)
    st[key].reshape(-1)[min(node, st[key].size - 1)] = np.nan
    scheme.set_state(st)
    return f"state[{key!r}] (via set_state)", -1


def check_guard(ctx: Context) -> CheckResult:
    """The runaway/NaN guard: injected NaN, set_state with NaN, stepping again, files (as-is)."""
    import copy as _copy

    scene = ctx.scene
    tally = _Tally()
    n_pre = 32 * ctx.strictness + 32  # frames before the injection
    probe = ctx.new_synth(scene)
    ref = _render(probe, n_pre + 64)
    nodes = scene.beam.nodes
    j = min(3, nodes - 2)
    # 1. NaN in xi mid-render
    s = ctx.new_synth(scene)
    s.process(n_pre, out=np.zeros((n_pre, s.n_channels)))
    k, dt = s.oversample, s.dt_s
    where, want_node = _inject_nan(s._scheme, j)
    out = np.zeros((64, s.n_channels))
    err = None
    try:
        s.process(64, out=out)
    except InstabilityError as exc:
        err = exc
    except Exception as exc:
        tally.case(False, f"NaN in {where}: {type(exc).__name__} instead of InstabilityError")
    named = ""
    if err is None:
        tally.case(False, f"NaN in {where}: no InstabilityError")
    else:
        want_step = n_pre * k
        node_ok = err.node == want_node if want_node >= 0 else 0 <= err.node < nodes
        ok = err.step == want_step and math.isclose(err.time_s, want_step * dt, rel_tol=1e-12) and node_ok
        named = f"step {err.step}, t = {err.time_s:.6g} s, node {err.node}"
        tally.case(ok, f"NaN in {where}: named {named}, expected step {want_step}, node {want_node}")
        tally.case(str(err.step) in str(err) and f"node {err.node}" in str(err), "the message does not name step and node")
    tally.case(bool(np.all(np.isfinite(out))), "non-finite samples left in the output buffer")
    try:
        s.process(1)
        tally.case(False, "stepping again after the InstabilityError did not raise")
    except InstabilityError:
        tally.case(True)
    s.reset()
    y = _render(s, n_pre + 64)
    tally.case(_same(y, ref), f"reset() after a failure: {_first_diff(y, ref)}")
    scheme_name = s.scene.render.scheme_name
    # 2. set_state with a NaN in each array
    s2 = probe
    s2.reset()
    s2.process(n_pre)
    snap = s2.get_state()
    inert = []
    for name, arr in _state_arrays(snap):
        if arr.size == 0:
            continue
        bad = _copy.deepcopy(snap)
        target = bad
        parts = name.split(".")
        for p in parts[:-1]:
            target = target[p]
        a = target[parts[-1]]
        a.reshape(-1)[min(3 * (a.shape[-1] if a.ndim > 1 else 1), a.size - 1)] = np.nan
        try:
            s2.set_state(bad)
        except ReissnerError:
            tally.case(True)
            continue
        try:
            z = s2.process(16).copy()
        except InstabilityError as exc:
            tally.case(exc.step == n_pre * k and 0 <= exc.node < nodes, f"set_state NaN in {name}: named step {exc.step}, node {exc.node}")
            continue
        except Exception as exc:
            tally.case(False, f"set_state NaN in {name}: {type(exc).__name__}: {exc}")
            continue
        nan_out = int(np.count_nonzero(~np.isfinite(z)))
        if tally.case(nan_out == 0, f"set_state NaN in {name}: no error, {nan_out} non-finite output samples"):
            inert.append(name)
        s2.reset()
    # 3. a Synth render loop that writes at the end, NaN injected: no file
    with tempfile.TemporaryDirectory(prefix="reissner-validate-") as tmp:
        d3 = Path(tmp) / "loop"
        d3.mkdir()
        path = d3 / "nan.wav"
        s3 = probe
        s3.reset()
        try:
            blocks = []
            for b in range(4):
                if b == 2:
                    _inject_nan(s3._scheme, j)
                blocks.append(s3.process(32).copy())
            ctx.hooks.write_wav(path, np.concatenate(blocks), int(round(scene.render.sample_rate_hz)), "FLOAT")
            tally.case(False, "render loop with a NaN: no error, a file was written")
        except InstabilityError:
            tally.case(not list(d3.iterdir()), "render loop with a NaN: a file was left")
        except ReissnerError as exc:
            tally.case(not list(d3.iterdir()), f"render loop with a NaN: {exc}; a file was left")
        # 4. render_to_wav of a runaway strike (only a nonlinear scheme can run away)
        from ..schemes import get_scheme

        if get_scheme(scheme_name).nonlinear:
            pos, d, _ = _strike_spec(scene)
            wild = {"kind": "strike", "time_s": 0.0, "position_m": pos, "direction": list(d),
                    "impulse_ns": 1e4 * scene.beam.mass_kg, "duration_s": 1e-4}  # fmt: skip
            ws = ctx.derive({"excitation": [wild], "render.duration_s": 0.002})
            d4 = Path(tmp) / "runaway"
            d4.mkdir()
            path = d4 / "runaway.wav"
            try:
                ctx.hooks.render_to_wav(ws, path)
                tally.case(False, "render_to_wav of a runaway strike: no InstabilityError")
            except InstabilityError as exc:
                tally.case(not list(d4.iterdir()), "render_to_wav of a runaway strike left a file")
                tally.case(0 <= exc.node < nodes and exc.step >= 0 and math.isfinite(exc.time_s), f"runaway: {exc}")
    figure = (f"NaN at {where} after {n_pre} frames → InstabilityError ({named or 'none'}); "
              f"{tally.cases} guard cases, {tally.failures} not caught")  # fmt: skip
    extra = f"NaN inert (never reached the output) in: {', '.join(inert)}" if inert else ""
    return tally.result("guard", figure, f"as-is ({scene.beam.elements} elements)", extra)


# ==================================================================== allocation
@contextlib.contextmanager
def _counting_kernels():
    """Wrap every numba dispatcher that the package's modules call from Python; count,
    per kernel, calls, array arguments and NRT allocations during the call."""
    from numba.core.dispatcher import Dispatcher
    from numba.core.runtime import rtsys

    counts: dict[str, list[int]] = {}  # name -> [calls, array args, nrt allocs]
    patched = []

    def wrap(name: str, disp):
        def counted(*args, **kwargs):
            before = rtsys.get_allocation_stats().alloc
            try:
                return disp(*args, **kwargs)
            finally:
                c = counts.setdefault(name, [0, 0, 0])
                c[0] += 1
                c[1] += sum(isinstance(a, np.ndarray) for a in (*args, *kwargs.values()))
                c[2] += rtsys.get_allocation_stats().alloc - before

        return counted

    for modname, mod in list(sys.modules.items()):
        if not modname.startswith("reissner_audio") or mod is None:
            continue
        for attr, val in list(vars(mod).items()):
            if isinstance(val, Dispatcher):
                patched.append((mod, attr, val))
                setattr(mod, attr, wrap(f"{val.py_func.__module__.rsplit('.', 1)[-1]}.{val.py_func.__name__}", val))
    try:
        yield counts
    finally:
        for mod, attr, val in patched:
            setattr(mod, attr, val)


@contextlib.contextmanager
def _nrt_stats():
    from numba.core.runtime import _nrt_python as nrt

    was = nrt.memsys_stats_enabled()
    if not was:
        nrt.memsys_enable_stats()
    try:
        yield
    finally:
        if not was:
            nrt.memsys_disable_stats()


def check_allocation(ctx: Context) -> CheckResult:
    """No allocation in process() after prepare(): NRT and tracemalloc (cost-capped)."""
    from numba.core.runtime import rtsys

    scene, note = ctx.reduced(ctx.budget / 4, {})
    block = 1024
    synth = ctx.new_synth(scene, max_block=block)
    ch = synth.n_channels
    out = np.zeros((block, ch))
    big = np.zeros((block * 2 + 77, ch))
    calls = {
        "process(1024, out)": lambda: synth.process(block, out=out),
        "process(1024)": lambda: synth.process(block),
        f"process({big.shape[0]}, out)": lambda: synth.process(big.shape[0], out=big),
        "process(7)": lambda: synth.process(7),
        "process(0)": lambda: synth.process(0),
    }
    pos, d, imp = _strike_spec(scene)
    synth.strike(pos, imp, d)  # a live event in flight during the measurement
    for f in calls.values():  # warm up
        f()
    m = 2 + ctx.strictness
    tally = _Tally()
    internal_total = 0
    args_total = 0
    per_kernel: dict[str, int] = {}
    with _nrt_stats():
        with _counting_kernels() as counts:
            for f in calls.values():
                for _ in range(m):
                    f()
        for name, (n_calls, n_args, n_alloc) in counts.items():
            extra = n_alloc - n_args
            args_total += n_args
            internal_total += extra
            if extra:
                per_kernel[name] = extra
        n_calls_total = m * len(calls)
        a0 = rtsys.get_allocation_stats()
        for f in calls.values():
            for _ in range(m):
                f()
        a1 = rtsys.get_allocation_stats()
    raw = a1.alloc - a0.alloc
    leaked = (a1.alloc - a1.free) - (a0.alloc - a0.free)
    tally.case(internal_total == 0, "NRT allocations inside kernels: " + ", ".join(f"{k} {v / n_calls_total:.2g}/process call" for k, v in per_kernel.items()))
    tally.case(raw == args_total + internal_total, f"NRT count {raw} != {args_total} unboxed arguments + {internal_total} inside kernels")
    tally.case(leaked == 0, f"NRT: {leaked} allocations not freed")
    # tracemalloc
    was = tracemalloc.is_tracing()
    if not was:
        tracemalloc.start()
    nets, peaks = {}, {}
    try:
        for label, f in calls.items():
            f()
            cur0 = tracemalloc.get_traced_memory()[0]
            peak = 0
            for _ in range(m * 4):
                tracemalloc.reset_peak()
                c = tracemalloc.get_traced_memory()[0]
                f()
                peak = max(peak, tracemalloc.get_traced_memory()[1] - c)
            nets[label] = (tracemalloc.get_traced_memory()[0] - cur0) / (m * 4)
            peaks[label] = peak
    finally:
        if not was:
            tracemalloc.stop()
    for label in calls:
        tally.case(nets[label] < NET_BYTES_PER_CALL, f"{label}: net {nets[label]:.0f} B per call")
        tally.case(peaks[label] < PEAK_BYTES_PER_CALL, f"{label}: peak {peaks[label]} B during a call")
    figure = (f"{m * len(calls)} calls of 5 kinds: NRT {args_total / n_calls_total:.1f} unboxed array arguments per call (baseline), "
              f"{internal_total / n_calls_total:.2g} allocations inside kernels per call (= 0); tracemalloc net ≤ "
              f"{max(nets.values()):.0f} B/call (< {NET_BYTES_PER_CALL}), peak ≤ {max(peaks.values())} B (< {PEAK_BYTES_PER_CALL})")  # fmt: skip
    return tally.result("allocation", figure, note)


# ========================================================================== fuzz
_ENUM_WORDS = [
    "circle", "rectangle", "tube", "square", "free", "clamped", "pinned", "fixed", "strike", "hammer", "pluck",
    "force", "bow", "displacement", "velocity", "acceleration", "strain", "pressure", "e1", "e2", "e3", "e4",
    "x", "nonlinear", "linear", "lgvi", "modal", "modal-leapfrog", "intrinsic", "rk4", "auto", "peak", "none",
    "cayley", "exp", "input", "", " ", "0.5", "1e3", "0.5 m", "2 kHz", "200 GPa", "nan", "inf", "true", "é", "\n",
]  # fmt: skip
_UNIT_SWAPS = [
    ("_m", "_mm"), ("_m", "_cm"), ("_m", "_in"), ("_s", "_ms"), ("_hz", "_khz"), ("_pa", "_gpa"), ("_ns", "_ms"),
    ("_kg", "_g"), ("_kg_m3", "_g_cm3"), ("_n", "_kn"), ("_m_s", "_km_h"), ("_per_m", "_per_mm"),
]  # fmt: skip


def _paths(node: object, prefix: tuple = ()) -> tuple[list[tuple], list[tuple]]:
    """(leaf paths, table paths) of parsed TOML data; list indices are ints."""
    leaves, tables = [], []
    if isinstance(node, dict):
        tables.append(prefix)
        for k, v in node.items():
            sub_l, sub_t = _paths(v, prefix + (k,))
            leaves += sub_l
            tables += sub_t
    elif isinstance(node, list) and node and all(isinstance(x, dict) for x in node):
        for i, v in enumerate(node):
            sub_l, sub_t = _paths(v, prefix + (i,))
            leaves += sub_l
            tables += sub_t
    else:
        leaves.append(prefix)
    return leaves, tables


def _get_parent(data: dict, path: tuple) -> tuple[object, object] | None:
    node = data
    for p in path[:-1]:
        try:
            node = node[p]
        except (KeyError, IndexError, TypeError):
            return None
    if isinstance(node, dict) or (isinstance(node, list) and isinstance(path[-1], int)):
        return node, path[-1]
    return None


def _apply_op(data: dict, op: tuple) -> None:
    from ..presets.loader import KIND_KEYS, SHAPE_KEYS

    kind = op[0]
    if kind in ("set", "scale", "delete", "unit", "table"):
        where = _get_parent(data, op[1])
        if where is None:
            return
        node, key = where
        if isinstance(node, list) and not (0 <= key < len(node)):
            return
        if isinstance(node, dict) and key not in node and kind != "set":
            return
        if kind == "set" or kind == "table":
            node[key] = op[2]
        elif kind == "scale":
            v = node[key]
            if isinstance(v, bool) or not isinstance(v, (int, float)):
                return
            node[key] = type(v)(v * op[2]) if isinstance(v, float) else int(round(v * op[2]))
        elif kind == "delete":
            del node[key]
        elif kind == "unit" and isinstance(node, dict) and isinstance(key, str):
            old, new = op[2]
            if key.endswith(old):
                node[key[: -len(old)] + new] = node.pop(key)
    elif kind == "unknown":  # a new key in a table: a typo of a real one, or any word
        where = _get_parent(data, op[1] + ("_",)) if op[1] else (data, "_")
        if where is None or not isinstance(where[0], dict):
            return
        table = where[0]
        word, value = op[2], op[3]
        if table and word.startswith("~"):  # a typo of an existing key
            keys = sorted(map(str, table))
            key = keys[hash(word) % len(keys)]
            i = len(word) % max(1, len(key))
            word = key[:i] + key[i + 1 :] + key[i : i + 1] if len(key) > 1 else key + "x"
        table[word] = value
    elif kind == "append":  # another excitation or pickup, copied from the first, mutated
        arr = data.get(op[1])
        if not isinstance(arr, list) or not arr or not isinstance(arr[0], dict):
            return
        new = copy.deepcopy(arr[min(op[2], len(arr) - 1)])
        if new and op[3] is not None:
            key = sorted(map(str, new))[op[2] % len(new)]
            new[key] = op[3]
        arr.append(new)
    elif kind == "kind":  # switch an excitation's kind, with its keys or not
        arr = data.get("excitation")
        if not isinstance(arr, list) or not arr or not isinstance(arr[op[1] % len(arr)], dict):
            return
        e = arr[op[1] % len(arr)]
        e["kind"] = op[2]
        if op[3] and op[2] in KIND_KEYS:
            defaults = {"impulse_ns": 1e-3, "duration_s": 2e-4, "width_m": 0.0, "mass_kg": 0.01, "speed_m_s": 1.0,
                        "stiffness": 1e8, "exponent": 2.0, "displacement_m": 1e-3, "signal": "input", "gain_n": 1.0}  # fmt: skip
            for ks in KIND_KEYS.values():
                for kk in ks:
                    e.pop(kk, None)
            for kk in KIND_KEYS[op[2]]:
                e[kk] = defaults[kk]
            if op[2] == "pluck":
                e["duration_s"] = 1e-3
    elif kind == "shape":
        sec = data.get("beam", {}).get("section") if isinstance(data.get("beam"), dict) else None
        if not isinstance(sec, dict):
            return
        sec["shape"] = op[1]
        if op[2] and op[1] in SHAPE_KEYS:
            dims = {"radius_m": 0.004, "width_m": 0.02, "thickness_m": 0.004, "outer_radius_m": 0.01, "inner_radius_m": 0.008}
            for ks in SHAPE_KEYS.values():
                for kk in ks:
                    sec.pop(kk, None)
            for kk in SHAPE_KEYS[op[1]]:
                sec[kk] = dims[kk]


def _fuzz_strategy(base: dict):
    import hypothesis.strategies as st

    from ..presets.loader import KIND_KEYS, SHAPE_KEYS

    leaves, tables = _paths(base)
    leaves = [p for p in leaves if p]
    numeric = []
    for p in leaves:
        where = _get_parent(base, p)
        v = where[0][where[1]] if where else None
        if isinstance(v, (int, float)) and not isinstance(v, bool):
            numeric.append(p)
    unit_leaves = [p for p in leaves if isinstance(p[-1], str) and any(p[-1].endswith(a) for a, _ in _UNIT_SWAPS)]
    numbers = st.one_of(
        st.floats(allow_nan=True, allow_infinity=True, width=64),
        st.integers(min_value=-(2**70), max_value=2**70),
        st.sampled_from([0, 0.0, -0.0, 1, -1, 2, 1e-300, 5e-324, 1e300, 1.7976931348623157e308, math.inf, -math.inf,
                         math.nan, 2**63, 10**400, 0.5, 1e-9, 1e9]),
    )  # fmt: skip
    words = st.one_of(st.sampled_from(_ENUM_WORDS), st.text(max_size=10))
    scalars = st.one_of(numbers, words, st.booleans(), st.dates(), st.datetimes(), st.times())
    values = st.one_of(
        scalars,
        st.lists(st.one_of(numbers, words), max_size=4),
        st.lists(st.floats(-2, 2), min_size=3, max_size=3),
        st.dictionaries(st.sampled_from(["shape", "radius_m", "kind", "position_m", "x"]), st.one_of(numbers, words), max_size=3),
        st.lists(st.dictionaries(st.sampled_from(["kind", "position_m", "quantity"]), st.one_of(numbers, words), max_size=2), max_size=2),
        st.none(),
    )
    ops = []
    if numeric:
        ops.append(st.tuples(st.just("scale"), st.sampled_from(numeric), st.floats(0.2, 5.0)))
        ops.append(st.tuples(st.just("scale"), st.sampled_from(numeric), st.sampled_from([0.0, -1.0, 1e-6, 1e6, 0.999, 1.001])))
        ops.append(st.tuples(st.just("set"), st.sampled_from(numeric), numbers))
    ops += [
        st.tuples(st.just("set"), st.sampled_from(leaves), values),
        st.tuples(st.just("delete"), st.sampled_from(leaves + [t for t in tables if t])),
        st.tuples(st.just("unknown"), st.sampled_from(tables), st.one_of(st.text(min_size=1, max_size=3).map(lambda s: "~" + s),
                                                                       st.sampled_from(["length_mm", "elements ", "Radius_m", "loss", "t60_s", "tension", "rate_hz", "x"])), values),
        st.tuples(st.just("table"), st.sampled_from([t for t in tables if t] or [("beam",)]), values),
        st.tuples(st.just("append"), st.sampled_from(["excitation", "pickup"]), st.integers(0, 4), st.one_of(st.none(), values)),
        st.tuples(st.just("kind"), st.integers(0, 3), st.sampled_from(sorted(KIND_KEYS) + ["bow", "Strike", ""]), st.booleans()),
        st.tuples(st.just("shape"), st.sampled_from(sorted(SHAPE_KEYS) + ["square", "Circle"]), st.booleans()),
    ]  # fmt: skip
    if unit_leaves:
        ops.append(st.tuples(st.just("unit"), st.sampled_from(unit_leaves), st.sampled_from(_UNIT_SWAPS)))
    return st.lists(st.one_of(*ops), min_size=1, max_size=3)


_FIELD_RE = re.compile(r"\b(schema|name|description|beam|boundary|excitation|pickup|render)(\[\d+\])?(\.[A-Za-z_][\w-]*|\b)")


def _names_field(exc: ReissnerError) -> bool:
    f = getattr(exc, "field", None)
    if isinstance(f, str) and f.strip():
        return True
    msg = str(exc)
    if "cannot be built" in msg:  # the catch-all wrapper of presets.scene_from_dict
        return False
    return bool(_FIELD_RE.search(msg))


class _Worker:
    """One daemon thread that runs fuzz cases, so that a hang is seen (time box)."""

    def __init__(self) -> None:
        self.jobs: queue.Queue = queue.Queue()
        self.results: queue.Queue = queue.Queue()
        self.thread = threading.Thread(target=self._loop, daemon=True, name="validate-fuzz")
        self.thread.start()

    def _loop(self) -> None:
        while True:
            fn = self.jobs.get()
            if fn is None:
                return
            try:
                self.results.put(("ok", fn()))
            except BaseException as exc:  # noqa: BLE001 - classified by the caller
                self.results.put(("raised", exc))

    def run(self, fn, timeout: float):
        self.jobs.put(fn)
        return self.results.get(timeout=timeout)

    def stop(self) -> None:
        self.jobs.put(None)


def check_fuzz(ctx: Context) -> CheckResult:
    """Hypothesis-generated scenes from the preset's TOML dict (seeded)."""
    from hypothesis import HealthCheck, Phase, given, settings
    from hypothesis import seed as hseed

    n_examples = 200 * ctx.strictness
    base = copy.deepcopy(ctx.data)
    counts = {"rendered": 0, "refused": 0, "unstable": 0, "skipped (cost)": 0}
    fields: dict[str, int] = {}
    tally = _Tally()
    worker = _Worker()
    state = {"hung": False, "slowest": 0.0, "n": 0}

    def case(data: dict):
        try:
            scene = ctx.hooks.scene_from_dict(data, base_dir=ctx.base_dir, source="fuzz", default_name="fuzz")
        except ReissnerError as exc:
            return ("refused", exc)
        k = scene.oversampling()[0]
        if k > FUZZ_MAX_K or k * scene.beam.nodes > FUZZ_MAX_NODE_K:
            return ("skipped (cost)", None)
        try:
            synth = ctx.hooks.synth(scene)
            synth.prepare(scene.render.sample_rate_hz, FUZZ_FRAMES)
            y = synth.process(FUZZ_FRAMES).copy()
        except InstabilityError as exc:
            return ("unstable", exc)
        except ReissnerError as exc:
            return ("refused", exc)
        return ("rendered", y)

    def classify(ops: list, outcome) -> None:
        status, val = outcome
        desc = repr(ops)[:160]
        if status == "raised":
            tally.case(False, f"{type(val).__name__}: {str(val)[:120]} from {desc}")
            return
        kind, obj = val
        if kind == "refused":
            if tally.case(_names_field(obj), f"refused without naming a field: {str(obj)[:120]} from {desc}"):
                f = getattr(obj, "field", None) or "(message)"
                f = re.sub(r"\[\d+\]", "[i]", str(f))
                fields[f] = fields.get(f, 0) + 1
            counts["refused"] += 1
        elif kind == "rendered":
            counts["rendered"] += 1
            tally.case(bool(np.all(np.isfinite(obj))), f"non-finite audio from {desc}")
        elif kind == "unstable":
            counts["unstable"] += 1
            tally.case(math.isfinite(obj.time_s) and obj.node >= 0, f"odd InstabilityError {obj} from {desc}")
        else:
            counts["skipped (cost)"] += 1

    def one(ops):
        if state["hung"] or state["n"] >= n_examples:
            return
        state["n"] += 1
        data = copy.deepcopy(base)
        for op in ops:
            try:
                _apply_op(data, op)
            except Exception:  # a mutation that does not apply to this shape
                pass
        b = data.get("beam")
        if isinstance(b, dict):
            e = b.get("elements")
            if isinstance(e, int) and not isinstance(e, bool) and e > FUZZ_ELEMENTS:
                b["elements"] = FUZZ_ELEMENTS
        t0 = time.perf_counter()
        try:
            outcome = worker.run(lambda: case(data), FUZZ_TIMEOUT_S)
        except queue.Empty:
            state["hung"] = True
            tally.case(False, f"hang: no answer within {FUZZ_TIMEOUT_S:g} s from {repr(ops)[:160]}")
            return
        state["slowest"] = max(state["slowest"], time.perf_counter() - t0)
        classify(ops, outcome)

    strategy = _fuzz_strategy(base)
    for round_ in range(4):  # hypothesis may stop short of max_examples (duplicates): go on with another seed
        missing = n_examples - state["n"]
        if missing <= 0 or state["hung"]:
            break
        run = hseed(ctx.seed + round_ * 7919)(
            settings(max_examples=missing, deadline=None, database=None, derandomize=False, phases=[Phase.generate],
                     suppress_health_check=list(HealthCheck), report_multiple_bugs=False)(given(strategy)(one))
        )  # fmt: skip
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            run()
    if not state["hung"]:
        worker.stop()
    n = state["n"]
    top = sorted(fields.items(), key=lambda kv: -kv[1])[:6]
    figure = (f"{n} scenes: {counts['rendered']} rendered finite, {counts['refused']} refused naming a field, "
              f"{counts['unstable']} unstable (guarded), {counts['skipped (cost)']} skipped (cost); "
              f"{tally.failures} other outcomes; slowest case {state['slowest']:.2f} s")  # fmt: skip
    scope = (f"seed {ctx.seed}, elements capped at {FUZZ_ELEMENTS}, {FUZZ_FRAMES} frames, render skipped when K > {FUZZ_MAX_K} "
             f"or nodes×K > {FUZZ_MAX_NODE_K}, time box {FUZZ_TIMEOUT_S:g} s")  # fmt: skip
    extra = "most refused fields: " + ", ".join(f"{k} {v}" for k, v in top) if top else ""
    if n < n_examples:
        extra += f"; hypothesis generated {n} of {n_examples}"
    return tally.result("fuzz", figure, scope, extra, skipped=counts["skipped (cost)"])


# =========================================================================== wav
@contextlib.contextmanager
def _soundfile_write_raises(exc_type: type[BaseException], after_frames: int = 0):
    """Make ``soundfile.SoundFile.write`` write ``after_frames`` frames, then raise."""
    import soundfile as sf

    orig = sf.SoundFile.write

    def broken(self, data):
        if after_frames:
            orig(self, data[:after_frames])
        raise exc_type("validate: simulated interruption")

    sf.SoundFile.write = broken
    try:
        yield
    finally:
        sf.SoundFile.write = orig


def check_wav(ctx: Context) -> CheckResult:
    """WAV round trips, clipping without wrap, NaN refusal, atomic writes (as-is excerpt)."""
    from ..audio.wav_io import ClippingWarning

    tally = _Tally()
    rng = ctx.rng("wav")
    write, read = ctx.hooks.write_wav, ctx.hooks.read_wav
    fs = int(round(ctx.scene.render.sample_rate_hz))
    subtypes = {"PCM_16": 16, "PCM_24": 24, "PCM_32": 32, "FLOAT": None, "DOUBLE": None}
    chans = sorted({1, 2, len(ctx.scene.pickups)} | ({8} if ctx.strictness >= 3 else set()) | ({64} if ctx.strictness >= 7 else set()))
    worst_lsb = 0.0
    clipped_total = wrapped = 0
    with tempfile.TemporaryDirectory(prefix="reissner-validate-") as tmp:
        d = Path(tmp)

        def leftovers(keep: set[str] = frozenset()) -> list[str]:
            return sorted(p.name for p in d.iterdir() if p.name not in keep)

        # the render path: the preset's excerpt through render_to_wav
        excerpt = dataclasses.replace(ctx.scene, render=dataclasses.replace(ctx.scene.render, duration_s=ctx.excerpt_s, tail="cut"))
        res = ctx.hooks.render_to_wav(excerpt, d / "render.wav")
        y, r = read(d / "render.wav")
        lsb = 2.0**-23 if res.wav.subtype == "PCM_24" else 0.0
        err = float(np.abs(y - res.audio).max()) if y.shape == res.audio.shape else math.inf
        tally.case(y.shape == res.audio.shape and r == fs and err <= lsb, f"render_to_wav round trip: error {err:.3g} ({res.wav.subtype})")
        (d / "render.wav").unlink()
        # round trips of full-scale noise with exact ±1 and near-full-scale values
        n = 2000 + 500 * ctx.strictness
        for c in chans:
            x = rng.uniform(-1, 1, (n, c))
            x[:8].flat[:8] = [1.0, -1.0, 1 - 2**-17, -(1 - 2**-17), 1e-12, -1e-12, 0.0, -0.0]
            for st_name, bits in subtypes.items():
                p = d / f"rt_{c}_{st_name}.wav"
                try:
                    rep = write(p, x, fs, st_name)
                    y, r = read(p)
                except Exception as exc:
                    tally.case(False, f"{st_name} × {c} ch: {type(exc).__name__}: {exc}")
                    continue
                if bits is None:
                    want = x.astype(np.float32).astype(np.float64) if st_name == "FLOAT" else x
                    ok = y.shape == x.shape and np.array_equal(y, want)
                    e = float(np.abs(y - want).max()) if y.shape == x.shape else math.inf
                else:
                    e = float(np.abs(y - x).max()) / 2.0 ** (1 - bits) if y.shape == x.shape else math.inf
                    worst_lsb = max(worst_lsb, e)
                    ok = e <= 1.0
                tally.case(ok and r == fs and rep.clipped_samples == 0, f"{st_name} × {c} ch: error {e:.3g}{' LSB' if bits else ''}")
                p.unlink()
        # overshoot: clipped, counted, never wrapped
        for st_name, bits in subtypes.items():
            x = np.concatenate([rng.uniform(1.0001, 4.0, 300), -rng.uniform(1.0001, 4.0, 300), rng.uniform(-1, 1, 400)])[:, None]
            over = int(np.count_nonzero(np.abs(x) > 1))
            p = d / f"over_{st_name}.wav"
            with warnings.catch_warnings(record=True) as w:
                warnings.simplefilter("always")
                rep = write(p, x, fs, st_name)
            y, _ = read(p)
            p.unlink()
            if bits is None:
                tally.case(rep.clipped_samples == 0 and np.allclose(y, x, rtol=1e-7), f"{st_name}: values above full scale not kept")
                continue
            big = np.abs(x[:, 0]) > 1
            wrap = int(np.count_nonzero((np.sign(y[big, 0]) != np.sign(x[big, 0])) | (np.abs(y[big, 0]) < 1 - 2.0 ** (2 - bits))))
            wrapped += wrap
            clipped_total += rep.clipped_samples
            warned = any(issubclass(x_.category, ClippingWarning) for x_ in w)
            tally.case(wrap == 0, f"{st_name}: {wrap} samples above full scale wrapped or not at full scale")
            tally.case(rep.clipped_samples == over and warned, f"{st_name}: {rep.clipped_samples} clipped reported of {over} (warning {warned})")
        # NaN / Inf refused before the file is opened
        for bad in (math.nan, math.inf, -math.inf):
            x = rng.uniform(-0.5, 0.5, (500, 2))
            x[123, 1] = bad
            for existing in (False, True):
                p = d / "bad.wav"
                if existing:
                    p.write_bytes(b"keep me")
                try:
                    write(p, x, fs, "PCM_24")
                    tally.case(False, f"{bad!r}: written")
                except ReissnerError:
                    kept = p.read_bytes() == b"keep me" if existing else not p.exists()
                    tally.case(kept and leftovers({"bad.wav"}) == [], f"{bad!r}: the target or a temporary was touched")
                except Exception as exc:
                    tally.case(False, f"{bad!r}: {type(exc).__name__}: {exc}")
                if p.exists():
                    p.unlink()
        # interrupted or failing writes leave no file (and an existing one untouched)
        x = rng.uniform(-0.5, 0.5, (20_000, 2))
        for exc_type in (KeyboardInterrupt, OSError, RuntimeError):
            for existing in (False, True):
                p = d / "cut.wav"
                if existing:
                    p.write_bytes(b"keep me")
                try:
                    with _soundfile_write_raises(exc_type, after_frames=5000):
                        write(p, x, fs, "PCM_16")
                    tally.case(False, f"interrupted write ({exc_type.__name__}) did not raise")
                except BaseException as exc:  # noqa: BLE001 - the interruption itself
                    if isinstance(exc, (SystemExit, GeneratorExit)):
                        raise
                    kept = p.read_bytes() == b"keep me" if existing else not p.exists()
                    expected = isinstance(exc, KeyboardInterrupt) if exc_type is KeyboardInterrupt else isinstance(exc, ReissnerError)
                    tally.case(kept and expected and leftovers({"cut.wav"}) == [],
                               f"interrupted write ({exc_type.__name__} → {type(exc).__name__}): file {'changed' if existing else 'left'} or leftovers {leftovers({'cut.wav'})}")  # fmt: skip
                if p.exists():
                    p.unlink()
        # ... through the render path: during the write, and during the synthesis
        p = d / "render_cut.wav"
        try:
            with _soundfile_write_raises(KeyboardInterrupt, after_frames=100):
                ctx.hooks.render_to_wav(excerpt, p)
            tally.case(False, "render_to_wav interrupted in the write did not raise")
        except KeyboardInterrupt:
            tally.case(not p.exists() and leftovers() == [], f"render_to_wav interrupted in the write left {leftovers()}")

        def interrupt(done: int, total: int) -> None:
            if done >= total // 2:
                raise KeyboardInterrupt

        try:
            ctx.hooks.render_to_wav(excerpt, p, progress=interrupt)
            tally.case(False, "render_to_wav interrupted in the synthesis did not raise")
        except KeyboardInterrupt:
            tally.case(not p.exists() and leftovers() == [], f"render_to_wav interrupted in the synthesis left {leftovers()}")
        except TypeError:  # a render_to_wav without progress (a replaced hook)
            pass
    figure = (f"{len(subtypes)} subtypes × channels {chans}: PCM error ≤ {worst_lsb:.2f} LSB, float exact; "
              f"{clipped_total} overshoots clipped, {wrapped} wrapped; NaN/Inf refused untouched; "
              f"{tally.cases} cases, {tally.failures} failed")  # fmt: skip
    return tally.result("wav", figure, f"as-is render of {ctx.excerpt_s:g} s through render_to_wav, then synthetic signals")


# ===================================================================== long runs
def check_long_runs(ctx: Context) -> CheckResult:
    """100 live strikes without pitch drift; 60 s lossless within the energy bound (cost-capped)."""
    tally = _Tally()
    notes = []
    # ---- 100 strikes in a row
    n_strikes = 100
    quiet = {"excitation": [], "render.normalize": "none", "render.highpass_hz": 0.0}
    probe = ctx.derive(quiet)
    f_low = _lowest_elastic_hz(probe)
    cycles = 20 + ctx.strictness  # a string's harmonics leak into 6-cycle fits (1.8–6 cents)
    fs = probe.render.sample_rate_hz
    window = int(round((cycles / f_low + 2e-3) * fs))
    tail = int(round(0.01 * fs))  # rendered past the window: resample_poly's edge
    half = max(1, int(round(fs / (2 * f_low))))
    audio_s = (2 * window + (n_strikes - 2) * half + 0.02 * fs) / fs
    work = 1e7 * ctx.strictness
    scene, note = ctx.reduced(work / audio_s, quiet)
    model = "nonlinear"
    if _cost(scene) * audio_s > 2 * work and scene.render.model == "nonlinear":
        scene, note = ctx.reduced(work / audio_s, {**quiet, "render.model": "linear"})
        model = "linear (nonlinear over budget)"
    pos, d, imp = _strike_spec(scene)
    imp *= 0.05  # tiny: 100 coherent strikes stay in the linear regime
    synth = ctx.new_synth(scene, max_block=1024)
    lead = int(round(synth.latency_frames))

    def strike(i: int) -> None:
        sgn = 1.0 if i % 2 == 0 else -1.0
        synth.strike(pos, imp, tuple(sgn * c for c in d), duration_s=5e-4)

    strike(0)
    w1 = _render(synth, window + tail + lead, 1024)[lead:]
    for i in range(1, n_strikes - 1):
        strike(i)
        _render(synth, half, 1024)
    strike(n_strikes - 1)
    w2 = _render(synth, window + tail + lead, 1024)[lead:]
    drifts = []
    f_first = []
    for c in range(w1.shape[1]):
        y1, fr = _analysis_rate(w1[:, c], fs, f_low)
        y2, _ = _analysis_rate(w2[:, c], fs, f_low)
        t = np.arange(len(y1)) / fr
        win = (t >= 2e-3) & (t < window / fs)  # the strike (0.5 ms) is over
        # every partial kept by the analysis rate is fitted (a string has ~9): an
        # unfitted one leaks into the fundamental's fit differently in each window
        g = _guesses(y1[win], fr, 0.5 * f_low, n=10) if np.abs(y1).max() > 0 else []
        if not g:
            continue
        try:
            fa, _ = _fit_first(t[win], y1[win], g)
            fb, _ = _fit_first(t[win], y2[win], _guesses(y2[win], fr, 0.5 * f_low, n=10, near=g[0]))
        except Exception as exc:
            tally.case(False, f"ch{c}: fit failed ({exc})")
            continue
        cents = 1200 * math.log2(fb / fa)
        drifts.append(abs(cents))
        f_first.append(fa)
        tally.case(abs(cents) < CENTS_LIMIT, f"ch{c}: {fa:.4f} Hz after strike 1, {fb:.4f} Hz after strike {n_strikes} ({cents:+.3f} cent)")
    if not drifts:
        tally.case(False, "no partial found after the first strike")
    notes.append(f"strikes: {note}, {model}, {audio_s:.2f} s")
    # ---- 60 s lossless: a live strike through the Synth, then its scheme for 60 s
    # (the pickups and the decimator do not feed back into the energy, so they are not run)
    duration = 60.0
    work60 = 3e7 * ctx.strictness
    over = {"excitation": [], "render.normalize": "none", "render.highpass_hz": 0.0}
    sc60, note60 = ctx.reduced(work60 / duration, over, lossless=True)
    model60 = "nonlinear"
    if _cost(sc60) * duration > 1.5 * work60 and sc60.render.model == "nonlinear":
        n_lin = min(ctx.scene.beam.elements, 4 * ctx.strictness)
        sc60, note60 = ctx.reduced(1e12, {**over, "render.model": "linear", "beam.elements": n_lin}, lossless=True)
        note60 = f"elements {ctx.scene.beam.elements}→{n_lin}" if n_lin < ctx.scene.beam.elements else note60
        model60 = "linear model (the nonlinear scheme is over budget)"
    s60 = ctx.new_synth(sc60, max_block=4800)
    p60, d60, i60 = _strike_spec(sc60)
    s60.strike(p60, 5 * i60, d60, duration_s=1e-3)
    s60.process(int(0.01 * fs))  # the strike is over
    scheme = s60._scheme
    scheme.set_recording([])  # nothing listens any more
    steps = int(round(0.01 * fs)) * s60.oversample
    sig = np.zeros((max(1, scheme.loads.n_channels), steps))
    rec = np.zeros((steps, len(scheme.record_nodes), 13))
    n_blocks = int(round(duration / 0.01))
    energy = np.zeros(n_blocks)
    t0 = time.perf_counter()
    for b in range(n_blocks):
        scheme.advance(steps, sig, rec)
        energy[b] = scheme.diagnostics().energy_j
    wall60 = time.perf_counter() - t0
    mean = float(energy.mean())
    band = float(energy.max() - energy.min()) / mean if mean > 0 else math.inf
    k10 = max(1, n_blocks // 10)
    drift = abs(float(energy[-k10:].mean() - energy[:k10].mean())) / mean if mean > 0 else math.inf
    tally.case(bool(np.all(np.isfinite(energy))) and mean > 0, "energy not finite or zero")
    tally.case(band <= ENERGY_BAND_LIMIT, f"60 s lossless: energy band {band:.3g} of the mean (≤ {ENERGY_BAND_LIMIT:g})")
    tally.case(drift <= max(0.1 * band, ENERGY_DRIFT_FLOOR),
               f"60 s lossless: drift {drift:.3g} of the mean (≤ 10 % of the band {band:.3g} or {ENERGY_DRIFT_FLOOR:g})")
    notes.append(f"60 s lossless: {note60}, {model60}, K={s60.oversample}, {n_blocks * steps} steps in {wall60:.1f} s")
    worst = max(drifts) if drifts else math.nan
    figure = (f"{n_strikes} strikes: fundamental {', '.join(f'{f:.3f}' for f in f_first)} Hz drifts {worst:.4f} cent (< {CENTS_LIMIT:g}); "
              f"60 s lossless ({n_blocks} energy samples): band {band:.2e}, drift {drift:.2e} of the mean")  # fmt: skip
    return tally.result("long-runs", figure, "; ".join(notes))


# ======================================================================== runner
CHECKS: dict[str, Callable[[Context], CheckResult]] = {
    "block-sizes": check_block_sizes,
    "lifecycle": check_lifecycle,
    "sample-rates": check_sample_rates,
    "automation": check_automation,
    "values": check_values,
    "guard": check_guard,
    "allocation": check_allocation,
    "fuzz": check_fuzz,
    "wav": check_wav,
    "long-runs": check_long_runs,
}


def check_names(only: Iterable[str] | None = None) -> list[str]:
    """The checks to run: all, or ``only`` (each a key of :data:`CHECKS`)."""
    names = list(CHECKS) if only is None else list(only)
    for name in names:
        if name not in CHECKS:
            import difflib

            close = difflib.get_close_matches(name, CHECKS, n=1, cutoff=0.5)
            raise ParameterError("check", name, f"one of {', '.join(CHECKS)}" + (f" (did you mean {close[0]!r}?)" if close else ""))
    return names


def iter_validation(ctx: Context, only: Iterable[str] | None = None) -> Iterator[CheckResult]:
    """Run the checks (all, or those named in ``only``) one by one, yielding each result.

    A check that raises is reported as failed (its exception in ``detail``); nothing
    escapes but ``KeyboardInterrupt``.
    """
    names = check_names(only)
    for name in names:
        t0 = time.perf_counter()
        try:
            res = CHECKS[name](ctx)
        except Exception as exc:  # a check that cannot run is a failed check
            res = CheckResult(name, 1, 1, f"could not run: {type(exc).__name__}: {exc}", False,
                              f"{type(exc).__name__}: {exc}", notes=(f"could not run: {type(exc).__name__}: {exc}",))  # fmt: skip
        yield dataclasses.replace(res, seconds=time.perf_counter() - t0)


def run_validation(preset, overrides: Mapping | None = None, *, seed: int = 0, strictness: int = DEFAULT_STRICTNESS,
                   only: Iterable[str] | None = None, hooks: Hooks | None = None, jobs: int | None = None) -> list[CheckResult]:  # fmt: skip
    """Every check (or ``only`` those) on a preset; see the module docstring."""
    ctx = Context(preset, overrides, seed=seed, strictness=strictness, hooks=hooks, jobs=jobs)
    return list(iter_validation(ctx, only))
