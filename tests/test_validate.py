"""The validation suite (reissner_audio.validate, ``reissner-audio validate``).

1. Every shipped preset at strictness 1: the full suite on four presets, the cheap
   checks on the three expensive ones (K ≈ 70–170 substeps per sample: the as-is
   checks prepare many Synths, and at such K each prepare spends ~1 s designing the
   anti-alias FIR, so the full suite takes 60–130 s per preset — run it with
   ``reissner-audio validate PRESET --strictness 1``). A check may fail only with the
   signatures of the known bugs listed in ``KNOWN_BUGS`` (each has its own strict xfail
   reproduction below).
2. Every guard proven: a deliberately broken part (a Synth that allocates, a decimator
   whose state is not kept, a render that returns NaN, a writer that wraps …) and the
   check that must report it as failed.
"""
from __future__ import annotations

import itertools
import time
from pathlib import Path
from types import SimpleNamespace

import numba
import numpy as np
import pytest
import soundfile as sf

import reissner_audio as ra
import reissner_audio.validate as V
from reissner_audio.cli.main import main
from reissner_audio.errors import InstabilityError, PresetError, ReissnerError
from reissner_audio.presets.loader import list_presets
from reissner_audio.engine.synth import Synth
from _child import run_child

# whirling-rod needs 88 elements to be in tune (docs/presets.md §1): spinning-rod (3D lgvi,
# 32 elements) covers the 3D scheme in full
FULL = ("steel-bar", "glockenspiel-bar", "spinning-rod", "chime-tube")
EXPENSIVE = ("pinned-strip", "ruler-twang", "steel-string", "whirling-rod", "hammered-string")
CHEAP_CHECKS = ("values", "guard", "fuzz", "long-runs")

#: Failure notes that the suite reports today, each a real bug in the package
#: (reproduced by the strict xfail tests at the end of this file).
KNOWN_BUGS: dict[str, tuple[str, ...]] = {}  # every bug the suite found is fixed


def unexplained(result: V.CheckResult) -> list[str]:
    sigs = KNOWN_BUGS.get(result.name, ())
    return [n for n in result.notes if not any(s in n for s in sigs)]


def test_every_shipped_preset_is_covered():
    assert {n for n, _ in list_presets()} == set(FULL) | set(EXPENSIVE)


@pytest.mark.parametrize("preset", FULL + EXPENSIVE)
def test_validate_every_preset_at_strictness_1(preset):
    only = None if preset in FULL else CHEAP_CHECKS
    results = V.run_validation(preset, strictness=1, only=only)
    assert [r.name for r in results] == list(only or V.CHECKS)
    for r in results:
        assert r.cases > 0, r
        assert r.passed or (r.failures > 0 and not unexplained(r)), (r.name, r.figure, unexplained(r)[:3])


# ----------------------------------------------------------------------- helpers
def run_one(check: str, preset: str = "steel-bar", strictness: int = 1, overrides=None, **hooks) -> V.CheckResult:
    ctx = V.Context(preset, overrides, strictness=strictness, hooks=V.Hooks(**hooks))
    return V.CHECKS[check](ctx)


def failed_with(result: V.CheckResult, text: str) -> bool:
    return not result.passed and any(text in n for n in result.notes)


# ----------------------------------------------------------------- block sizes
class ForgetfulDecimatorSynth(Synth):
    """The decimator's state is not kept from one process() call to the next."""

    def process(self, n_frames, force=None, out=None):
        y = super().process(n_frames, force, out)
        self._decimator.reset()
        return y


def test_block_sizes_catches_a_decimator_that_forgets_its_state():
    """At K = 9 (lgvi-planar): as shipped the steel bar runs lgvi-planar-filtered (K = 2,
    docs/theory.md §15.12; at K = 1 the decimator passed the samples through and had no
    state to forget); a given K keeps the explicit scheme and its decimator."""
    assert run_one("block-sizes").passed
    r = run_one("block-sizes", synth=ForgetfulDecimatorSynth, overrides={"render.oversample": 9})
    assert failed_with(r, "blocks 1:") and failed_with(r, "blocks random0")
    assert not any("blocks whole" in n for n in r.notes)  # one call: nothing to forget


# -------------------------------------------------------------------- lifecycle
class LeakyResetSynth(Synth):
    """reset() forgets to clear the high-pass filter."""

    def reset(self):
        keep = self._hp_state.copy()
        super().reset()
        self._hp_state[:] = keep


class AliasedStateSynth(Synth):
    """get_state() hands out the live high-pass array instead of a copy."""

    def get_state(self):
        st = super().get_state()
        st["highpass"] = self._hp_state
        return st


def test_lifecycle_catches_a_reset_that_keeps_state():
    r = run_one("lifecycle", synth=LeakyResetSynth)
    assert failed_with(r, "reset()")


def test_lifecycle_catches_a_state_that_is_not_a_snapshot():
    r = run_one("lifecycle", synth=AliasedStateSynth)
    assert failed_with(r, "set_state() mid-render")


# ------------------------------------------------------------------ sample rates
class FastClockSynth(Synth):
    """The simulation clock runs 0.2 % fast at every rate but 48 kHz."""

    def prepare(self, sample_rate_hz=None, max_block=512):
        super().prepare(sample_rate_hz, max_block)
        if self.sample_rate_hz != 48_000:
            self._scheme.dt_s *= 1.002


class LouderAtHighRatesSynth(Synth):
    """The output level grows with the rate (0.6 dB at 96 kHz)."""

    def process(self, n_frames, force=None, out=None):
        y = super().process(n_frames, force, out)
        if not y.flags.writeable:  # process() without out: a read-only view (README "Engine")
            return y * (self.sample_rate_hz / 48_000) ** 0.1
        y *= (self.sample_rate_hz / 48_000) ** 0.1
        return y


def test_sample_rates_catch_a_pitch_error():
    r = run_one("sample-rates", synth=FastClockSynth)
    assert failed_with(r, "cent)")


def test_sample_rates_catch_a_level_error():
    r = run_one("sample-rates", synth=LouderAtHighRatesSynth)
    assert failed_with(r, "96 kHz ch0: level") and not any("cent)" in n for n in r.notes)


def test_sample_rates_measure_the_step_sensitivity_of_a_loud_scene_only():
    """The limit grows by the fundamental's own change from K to 2K at 48 kHz: about
    0.1 cent on the pinned strip (its pitch follows its amplitude), ~0 on the nearly
    linear steel bar, whose limit stays 1 cent (FastClockSynth above is caught there).
    The steel bar at its explicit K = 9: at "auto" it runs lgvi-planar-filtered (K = 2)
    and the check's 2K run, a given K, lgvi-planar (the nonlinear default weighs no
    filtered scheme at a given K), so it would measure the two schemes' difference (0.039
    cent, measured), not a step's. (The pinned strip's figure is main's, 0.099.)"""
    import re

    def sensitivity(preset, overrides=None):
        r = run_one("sample-rates", preset=preset, overrides=overrides)
        return float(re.search(r"step sensitivity ([0-9.]+)", r.figure).group(1))

    assert sensitivity("steel-bar", {"render.oversample": 9}) < 0.01
    assert sensitivity("pinned-strip") > 0.05


# -------------------------------------------------------------------- automation
class StateMoveDropsDecimatorSynth(Synth):
    """Restoring a state leaves the decimator empty (a click at every state move)."""

    def set_state(self, state):
        super().set_state(state)
        self._decimator.reset()


def test_automation_catches_a_click_at_parameter_changes():
    r = run_one("automation", synth=StateMoveDropsDecimatorSynth)
    assert failed_with(r, "losses ch0: level") and failed_with(r, "pickup positions ch0: level")
    assert not any(n.startswith("drive") for n in r.notes)  # no state moves there


class StateMoveDropsHighpassSynth(Synth):
    """Restoring a state zeroes the output high-pass: a step of the DC it had removed."""

    def set_state(self, state):
        super().set_state(state)
        self._hp_state[:] = 0.0


def test_automation_catches_a_click_at_parameter_changes_2():
    # pinned at one end, the struck bar swings about the pin: a DC the high-pass removes
    # (a free–free bar's pickups no longer carry its rigid-body motion, engine/rigid.py)
    r = run_one("automation", overrides={"boundary.left": "pinned", "pickup[0].position_m": 0.3}, synth=StateMoveDropsHighpassSynth)
    assert failed_with(r, "× the reference")


# ------------------------------------------------------------------------ values
class SubnormalSynth(Synth):
    def process(self, n_frames, force=None, out=None):
        y = super().process(n_frames, force, out)
        if not y.flags.writeable:  # process() without out: a read-only view (README "Engine")
            y = y.copy()
        if n_frames:
            y[0, 0] = 1e-310
        return y


class SlowTailSynth(Synth):
    """Slower and slower as the render goes on (as subnormal arithmetic would be)."""

    def process(self, n_frames, force=None, out=None):
        time.sleep(0.03 * self.frames_done / self.sample_rate_hz)
        return super().process(n_frames, force, out)


def test_values_catch_subnormal_output():
    r = run_one("values", synth=SubnormalSynth)
    assert failed_with(r, "subnormal output samples")


def test_values_catch_a_slow_tail():
    r = run_one("values", synth=SlowTailSynth)
    assert failed_with(r, "slower than the first")


# ------------------------------------------------------------------------- guard
class NanSwallowingSynth(Synth):
    """A render that writes NaN: the InstabilityError is swallowed, NaN returned."""

    def process(self, n_frames, force=None, out=None):
        try:
            return super().process(n_frames, force, out)
        except InstabilityError:
            self._scheme._failed = None
            buf = self._out if out is None or out.shape[0] < n_frames else out
            buf[:n_frames] = np.nan
            return buf[:n_frames]


def leaky_render_to_wav(scene, path, **kwargs):
    """Opens the target before rendering (no atomic write)."""
    from reissner_audio.engine.renderer import render_to_wav

    Path(path).write_bytes(b"RIFF")
    return render_to_wav(scene, path, **kwargs)


def test_guard_catches_a_render_that_returns_nan():
    r = run_one("guard", synth=NanSwallowingSynth)
    assert failed_with(r, "no InstabilityError")
    assert failed_with(r, "stepping again after the InstabilityError did not raise")
    assert failed_with(r, "non-finite samples left in the output buffer")


def test_guard_catches_a_render_path_that_leaves_a_file():
    r = run_one("guard", render_to_wav=leaky_render_to_wav)
    assert failed_with(r, "render_to_wav of a runaway strike left a file")


# -------------------------------------------------------------------- allocation
class AllocatingSynth(Synth):
    """A scratch buffer of the block's size, allocated (and freed) in every call."""

    def process(self, n_frames, force=None, out=None):
        scratch = np.zeros((n_frames, self.n_channels))
        y = super().process(n_frames, force, out)
        scratch += y
        return y


@numba.njit(cache=False)
def _allocating_kernel(n):
    return np.ones(n).sum()


class NrtAllocatingSynth(Synth):
    """Calls a numba kernel that allocates in the NRT (invisible to tracemalloc)."""

    def process(self, n_frames, force=None, out=None):
        _allocating_kernel(8)
        return super().process(n_frames, force, out)


LINEAR = {"render.model": "linear"}  # the modal scheme allocates nothing in its kernels


def test_allocation_catches_a_python_level_allocation():
    assert run_one("allocation", overrides=LINEAR).passed
    r = run_one("allocation", overrides=LINEAR, synth=AllocatingSynth)
    assert failed_with(r, "process(1024, out): peak")
    assert not any("NRT" in n for n in r.notes)


def test_allocation_catches_an_nrt_allocation():
    _allocating_kernel(8)  # compiled outside the measurement
    r = run_one("allocation", overrides=LINEAR, synth=NrtAllocatingSynth)
    assert failed_with(r, "NRT count")
    assert not any("peak" in n or "net" in n for n in r.notes)



def _lazy_kernel(x):
    return x + 1.0


def _fresh_kernel():
    """A new dispatcher of :func:`_lazy_kernel`, not yet compiled: a module-level one
    compiles at a process's first call only, so a test of it would pass once."""
    return numba.njit(cache=False)(_lazy_kernel)


def _lazily_compiling_synth() -> type:
    """A Synth whose first process() call after prepare() compiles a kernel (a real-time
    glitch), with a kernel of its own."""
    kernel = _fresh_kernel()

    class LazilyCompilingSynth(Synth):
        def prepare(self, *args, **kwargs):
            self._prepared_once = False
            super().prepare(*args, **kwargs)
            self._prepared_once = True

        def process(self, n_frames, force=None, out=None):
            if self._prepared_once:
                kernel(np.float64(n_frames))
            return super().process(n_frames, force, out)

    return LazilyCompilingSynth


def test_allocation_catches_a_kernel_compiled_in_process():
    r = run_one("allocation", overrides=LINEAR, synth=_lazily_compiling_synth())
    assert failed_with(r, "kernels compiled in process() after prepare(): test_validate._lazy_kernel")


def test_allocation_counting_leaves_the_package_globals_alone():
    """Kernels compiled while the check counts resolve their globals to the real
    dispatchers (they once were replaced by Python closures: numba's typing failed)."""
    from numba.core.dispatcher import Dispatcher

    from reissner_audio.audio._filter_kernels import biquad_inplace
    from reissner_audio.schemes import _planar_kernels
    from reissner_audio.validate.allocation import _counting_kernels, _nrt_stats

    helper = _planar_kernels.curvature_coupling
    y, coef, st = np.zeros((4, 1)), np.array([1.0, 0.0, 0.0, 0.0, 0.0]), np.zeros((1, 2))
    biquad_inplace(y, 4, coef, st)
    fresh = _fresh_kernel()
    with _nrt_stats(), _counting_kernels() as (counts, compiled):
        assert _planar_kernels.curvature_coupling is helper and isinstance(helper, Dispatcher)
        biquad_inplace(y, 4, coef, st)  # counted through the class, with its 3 array arguments
        fresh(3.0)  # a compile meanwhile is noted
    assert counts["_filter_kernels.biquad_inplace"][:2] == [1, 3]
    assert compiled == ["test_validate._lazy_kernel"]  # (the py_func's name)
    assert "__call__" not in vars(Dispatcher)  # numba's own call path again


FRESH_ALLOCATION_CHECK = """
import sys, reissner_audio as ra, reissner_audio.validate as V
r = V.CHECKS["allocation"](V.Context(sys.argv[1], {"beam.elements": 4}, strictness=5))
print(r.passed, r.notes)
"""


@pytest.mark.parametrize("preset, kinds", [("steel-bar", ["strike"]), ("glockenspiel-bar", ["hammer"])])
def test_allocation_passes_in_a_fresh_process(preset, kinds):
    """In a fresh process (in this one, other tests have compiled what the check must see
    compiled). ``steel-bar``: the flagship's shape (nonlinear, planar, free-free: a
    rigid-field refresh every few blocks) at strictness 5; prepare() now compiles the
    refresh's momenta kernel, and the NRT counts of one window agree (two windows once did
    not: the refresh grid cuts them into different pieces). ``glockenspiel-bar``: a
    hammer-only scene that the check strikes live; prepare() now compiles the strike's
    signal kernel. Each was compiled in process() before."""
    synth = Synth.from_preset(preset, {"beam.elements": 4})
    synth.prepare(48_000, 64, warm_3d=False)
    # free-free: refreshed; on a planar scheme (glockenspiel-bar: lgvi-planar-filtered, docs/theory.md §15.9)
    assert synth.scheme_name in ("lgvi-planar", "lgvi-planar-filtered") and synth._rigid is not None
    assert [e.kind for e in synth.scene.excitations] == kinds
    out = run_child(FRESH_ALLOCATION_CHECK, preset, timeout_s=300)
    assert out.strip() == "True ()", out


# -------------------------------------------------------------------------- fuzz
def test_fuzz_catches_unnamed_refusals_and_other_exceptions():
    from reissner_audio.presets.loader import scene_from_dict

    # by call count, not by what hypothesis happens to generate (that differs between
    # hypothesis versions): a third of the scenes each raise, the rest are parsed
    calls = itertools.count()

    def brittle(data, **kwargs):
        k = next(calls) % 3
        if k == 0:
            raise TypeError("can't multiply sequence by non-int of type 'float'")
        if k == 1:
            raise PresetError("something is wrong")  # names no field
        return scene_from_dict(data, **kwargs)

    r = run_one("fuzz", scene_from_dict=brittle)
    assert failed_with(r, "TypeError: can't multiply")
    assert failed_with(r, "refused without naming a field: something is wrong")


# --------------------------------------------------------------------------- wav
def wrapping_write_wav(path, audio, sample_rate_hz, subtype=None):
    """PCM_16 by integer conversion modulo 2^16 (the classic wrap-around)."""
    from reissner_audio.audio.wav_io import write_wav

    if subtype != "PCM_16":
        return write_wav(path, audio, sample_rate_hz, subtype)
    x = np.asarray(audio, float).reshape(len(audio), -1)
    ints = np.round(x * 32768.0).astype(np.int64)
    ints = (ints + 32768) % 65536 - 32768
    sf.write(str(path), ints.astype(np.int16), sample_rate_hz, subtype="PCM_16")
    return SimpleNamespace(clipped_samples=0)


def naive_write_wav(path, audio, sample_rate_hz, subtype=None):
    """Straight to the target, no checks (NaN written, partial files left)."""
    sf.write(str(path), np.asarray(audio, float), sample_rate_hz, subtype=subtype or "PCM_24")
    return SimpleNamespace(clipped_samples=0)


def test_wav_catches_wrap_around():
    r = run_one("wav", write_wav=wrapping_write_wav)
    assert failed_with(r, "PCM_16: 600 samples above full scale wrapped")
    assert failed_with(r, "PCM_16 × 1 ch: error")  # exact full scale (1.0) wrapped too


def test_wav_catches_nan_written_and_partial_files():
    r = run_one("wav", write_wav=naive_write_wav)
    assert failed_with(r, "nan: written")
    assert failed_with(r, "interrupted write (KeyboardInterrupt")


# --------------------------------------------------------------------- long runs
class DriftingSynth(Synth):
    """Every live strike nudges the clock (2e-5): 100 strikes drift 3.5 cents."""

    def strike(self, *args, **kwargs):
        super().strike(*args, **kwargs)
        self._scheme.dt_s *= 1 + 2e-5


class EnergyPumpSynth(Synth):
    """Every scheme step call adds 2e-5 of velocity: energy grows in a lossless run."""

    def prepare(self, sample_rate_hz=None, max_block=512):
        super().prepare(sample_rate_hz, max_block)
        scheme = self._scheme
        advance = scheme.advance

        def pumped(n_steps, signals=None, rec_out=None):
            advance(n_steps, signals, rec_out)
            # the array the scheme steps (modal velocities, planar xip, or the 3D xi)
            v = next(getattr(scheme, a) for a in ("vm", "xip", "xi") if hasattr(scheme, a))
            v *= 1 + 2e-5

        scheme.advance = pumped


def test_long_runs_catch_pitch_drift():
    r = run_one("long-runs", synth=DriftingSynth)
    assert failed_with(r, "after strike 100")


def test_long_runs_catch_energy_growth():
    r = run_one("long-runs", synth=EnergyPumpSynth)
    assert failed_with(r, "60 s lossless: drift")


# --------------------------------------------------------------------------- cli
def test_cli_prints_one_line_per_check_and_exits_0(capsys):
    assert main(["validate", "steel-bar", "--strictness", "1", "--only", "wav,block-sizes", "--seed", "3"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[0].startswith("validate steel-bar") and "strictness 1, seed 3" in lines[0]
    assert lines[1].startswith("PASS wav") and "cases" in lines[1] and "failures" in lines[1]
    assert lines[2].startswith("PASS block-sizes") and lines[-1].startswith("all 2 checks passed")


def test_cli_exits_1_when_a_check_fails(capsys, monkeypatch):
    monkeypatch.setitem(V.CHECKS, "wav", lambda ctx: V.CheckResult("wav", 3, 1, "1 of 3 broken", False, "", notes=("x",)))
    assert main(["validate", "steel-bar", "--strictness", "1", "--only", "wav"]) == 1
    out = capsys.readouterr().out
    assert "FAIL wav" in out and "1 of 1 checks failed (wav)" in out


def test_cli_reports_a_check_that_raises_as_one_fail_line(capsys, monkeypatch):
    def raising(ctx):  # as numba words a typing error: many lines, terminal colours
        raise RuntimeError("Failed in nopython mode pipeline\n\x1b[1mNameError: name 'x' is not defined\x1b[0m\n")

    monkeypatch.setitem(V.CHECKS, "allocation", raising)
    assert main(["validate", "steel-bar", "--only", "allocation"]) == 1
    out = capsys.readouterr()
    lines = out.out.splitlines()
    assert len(lines) == 4 and lines[1].startswith("FAIL allocation"), lines  # header, FAIL, its detail, summary
    assert "could not run: RuntimeError: Failed in nopython mode pipeline NameError: name 'x' is not defined" in lines[1]
    assert "\x1b" not in out.out and "Traceback" not in out.out + out.err


@pytest.mark.parametrize(
    "argv",
    [
        ["validate", "no-such-preset"],
        ["validate", "steel-bar", "--strictness", "0"],
        ["validate", "steel-bar", "--strictness", "11"],
        ["validate", "steel-bar", "--seed", "-1"],
        ["validate", "steel-bar", "--only", "blok"],
        ["validate", "steel-bar", "--set", "beam.lenght_m=1"],
        ["validate", "steel-bar", "--set", "beam.length_m=-1"],
    ],
)
def test_cli_exits_2_on_bad_input(argv, capsys):
    try:
        code = main(argv)
    except SystemExit as exc:  # argparse
        code = exc.code
    assert code == 2
    assert "Traceback" not in capsys.readouterr().err


def test_a_check_that_crashes_is_reported_as_failed(monkeypatch):
    def boom(ctx):
        raise RuntimeError("kaput")

    monkeypatch.setitem(V.CHECKS, "wav", boom)
    (r,) = V.run_validation("steel-bar", strictness=1, only=["wav"])
    assert not r.passed and "kaput" in r.figure


# ------------------------------------------------ the bugs the suite found (strict)
def test_set_state_with_nan_in_the_audio_path_is_guarded():
    s = Synth.from_preset("steel-bar", {"beam.elements": 8})
    s.prepare(48_000, 256)
    s.process(100)
    for key in ("decimator", "highpass"):
        st = s.get_state()
        arr = st["decimator"]["history"] if key == "decimator" else st["highpass"]
        arr.reshape(-1)[3] = np.nan
        try:
            s.set_state(st)
            y = s.process(64)
        except ReissnerError:
            continue
        assert np.all(np.isfinite(y)), f"NaN in {key} reached the output"


def test_mono_decimator_state_is_a_snapshot():
    from reissner_audio.audio.decimate import Decimator

    d = Decimator(4, 1, 48_000.0)
    d.process(np.ones((500, 1)), np.zeros((200, 1)))
    assert not np.shares_memory(d.get_state()["history"], d._ring)
    # and so the Synth's state round trip for a one-pickup scene:
    r = run_one("lifecycle", overrides={"pickup": [{"position_m": 0.0}]})
    assert r.passed, r.notes


def test_reset_after_an_instability_equals_a_fresh_instance():
    s = Synth.from_preset("whirling-rod", {"beam.elements": 8})
    s.prepare(48_000, 64)
    fresh = s.process(64).copy()
    s.reset()
    s.process(10)
    s._scheme.xi[3, 0] = np.nan
    with pytest.raises(InstabilityError):
        s.process(10)
    s.reset()
    assert np.array_equal(s.process(64), fresh)


def test_lgvi_process_allocates_nothing():
    r = run_one("allocation")
    assert r.passed, r.notes


def test_a_vanishing_section_is_refused_naming_the_field():
    with pytest.raises(ra.ParameterError) as info:
        ra.load_preset("glockenspiel-bar", {"beam.section.thickness_m": 7e-15, "beam.elements": 6})
    assert info.value.field.startswith("beam.")
    with pytest.raises(ra.ParameterError, match="thickness_m"):  # refused where it is made
        ra.Section.rectangle(0.025, 7e-15)


# ------------------------------------------------------------------- instrument
def test_instrument_check_passes_on_a_bar_and_catches_a_steal_that_clicks(monkeypatch):
    from reissner_audio.engine.voice import Voice

    r = V.run_validation("glockenspiel-bar", strictness=1, only=["instrument"])[0]
    assert r.passed and r.cases == 6, r
    fade = Voice.fade_out
    monkeypatch.setattr(Voice, "fade_out", lambda self, ramp_frames: fade(self, 1))  # cut, no ramp
    r = V.run_validation("glockenspiel-bar", strictness=1, only=["instrument"])[0]
    assert failed_with(r, "steal: the fade adds a step")


def test_instrument_check_catches_a_hand_off_that_depends_on_the_blocks(monkeypatch):
    from reissner_audio.engine.voice import NONLINEAR, Voice

    process = Voice.process

    def at_every_block(self, n, frame0):  # the hand-off criterion checked at block ends, not on the fixed grid
        out = process(self, n, frame0)
        if self.mode == NONLINEAR and n:
            self._check()
        return out

    monkeypatch.setattr(Voice, "process", at_every_block)
    r = V.run_validation("glockenspiel-bar", strictness=1, only=["instrument"])[0]
    assert failed_with(r, "blocks 1:") and not failed_with(r, "2 threads")
