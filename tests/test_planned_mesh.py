"""The planned mesh (``[instrument] mesh = "planned"``) against the preset's, at the bench
melody's loudest note and velocity (docs/instrument.md, "The mesh"): where it keeps the
sound within ``render.tolerance_cents`` and where it does not (so the default is the preset's)."""
from __future__ import annotations

import numpy as np
import pytest

import reissner_audio as ra
from _spectra import glide_difference_cents
from reissner_audio.engine.tuning import InstrumentSettings
from reissner_audio.errors import ParameterError
from reissner_audio.presets.loader import load_instrument
from reissner_audio.validate.instrument import play

FS = 48_000
VELOCITY = 116  # benchmarks/bench_voices.py's loudest


def _note(preset, mesh, note, frames):
    """One note kept nonlinear (no hand-off), and its instrument."""
    inst = ra.Instrument.from_preset(preset, None, voices=1, threads=1, switching=False, mesh=mesh)
    inst.prepare(FS, 256)
    y = play(inst, frames, [(0, "note_on", (note, VELOCITY))], 256)
    assert np.isfinite(y).all()
    return y.sum(axis=1), inst


def _partials_differ(preset, note, frames, bands):
    """The largest glide difference (cents) between the planned and the preset mesh over the
    partials whose first window lies in ``bands`` (multiples of the note's frequency)."""
    a, planned = _note(preset, "planned", note, frames)
    b, own = _note(preset, "preset", note, frames)
    assert planned.tuned(note).scene.beam.elements < own.tuned(note).scene.beam.elements
    f0 = own.tuned(note).target_hz
    return max(glide_difference_cents(a, b, FS, lo * f0, hi * f0) for lo, hi in bands), own


def test_the_planned_mesh_keeps_the_glockenspiel_s_loudest_note_within_the_tolerance():
    """C7 (note 93) at velocity 116: 8 elements instead of 24; its two partials below 5 kHz
    (1760 and 4776 Hz) within 0.31 cent of the preset mesh's (measured, benchmarks/mesh_glide.py)."""
    worst, inst = _partials_differ("glockenspiel-bar", 93, FS // 5, [(0.98, 1.02), (2.6, 2.8)])
    assert worst < inst.scene.render.tolerance_cents


def test_the_planned_mesh_moves_the_strip_s_glide_beyond_the_tolerance_so_the_default_is_the_preset_s():
    """E4 (note 64) at velocity 116 glides from about 1.9× its pitch: on its planned 12 elements
    the fundamental glides 2.4 cents from the preset mesh's 32 (and 2.35 from 64 elements', the
    preset mesh 0.3 from them; benchmarks/mesh_glide.py). The tolerance is the planner's
    small-amplitude budget; the glide's stretching converges only at second order
    (docs/instrument.md). When a planned mesh keeps the glide within it this test fails:
    then the default may change."""
    worst, inst = _partials_differ("pinned-strip", 64, FS // 4, [(1.3, 2.5)])
    assert worst > inst.scene.render.tolerance_cents
    assert InstrumentSettings().mesh == "preset" and load_instrument("pinned-strip")[1].mesh == "preset"


def test_the_preset_key_chooses_the_mesh_and_the_argument_overrides_it():
    assert ra.Instrument.from_preset("glockenspiel-bar").mesh == "preset"
    assert ra.Instrument.from_preset("glockenspiel-bar", {"instrument.mesh": "planned"}).mesh == "planned"
    assert ra.Instrument.from_preset("glockenspiel-bar", {"instrument.mesh": "planned"}, mesh="preset").mesh == "preset"
    with pytest.raises(ParameterError, match="instrument.mesh"):
        ra.Instrument.from_preset("glockenspiel-bar", {"instrument.mesh": "fine"})
    with pytest.raises(ParameterError, match="mesh"):
        ra.Instrument.from_preset("glockenspiel-bar", mesh="fine")
