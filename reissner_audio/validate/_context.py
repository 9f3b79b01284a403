"""Context, results and helpers shared by the validation checks (:mod:`reissner_audio.validate`)."""
from __future__ import annotations

import copy
import math
import os
import tomllib
from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass

import numpy as np

from ..errors import ParameterError, PresetError
from ..engine.scene import Scene
from ..engine.synth import Synth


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
        Seed of every random choice (partitions, strikes, fuzz cases).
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

    lm = linear_model(scene.beam)
    f = lm.modes(math.pi * scene.render.sample_rate_hz)[0] / (2 * math.pi)  # up to Nyquist
    f = f[f > max(1.0, 1e-6 * lm.omega_max / (2 * math.pi))]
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
