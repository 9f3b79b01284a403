"""No stiff mode folded into the audible band by the step-filtered schemes (docs/theory.md
§15.12, issues 10/15).

The filter gives a mode ω the phase per step cos θ = 1 − xφ(x)/2, x = (ωΔt)², which is
below π for every mode: at one step per sample there is no decimator and a mode far above
hearing sounds at θ/Δt (the glockenspiel bar's 150 kHz shear modes at 4.4–4.8 kHz,
−32 dB of its loudest partial, before the planner raised K). The references here are the
phase formula of §15.4 written out from the theory (not the scheme's code) and the explicit
``lgvi-planar`` render, whose stiff modes lie above Nyquist and are decimated.
"""
from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

import test_preset_tuning as tpt
from _spectra import unpartnered_peaks
import reissner_audio as ra
from reissner_audio.engine.planner import nonlinear_choice, planar_equivalent
from reissner_audio.model.linear import linear_model

AUDIBLE_HZ = 20000.0
INPLANE = (2, 3, 4)
MAX_X_PHI = 1.0 / (2.0 * math.sqrt(1.1 / 144.0) + 1.0 / 12.0)  # §15.4: max xφ(x) with μ = 0.1


def sounding_hz(omega: np.ndarray, dt_s: float, beta: float) -> np.ndarray:
    """θ/(2πΔt) of the filtered leapfrog (§15.4) with φ = 1/(1 + βx + cx²), c keeping
    max xφ = 1/(2√c + β) at the shipped margin (§15.7)."""
    c = (1.0 / MAX_X_PHI - beta) ** 2 / 4.0
    x = (omega * dt_s) ** 2
    return np.arccos(1.0 - 0.5 * x / (1.0 + beta * x + c * x * x)) / (2 * math.pi * dt_s)


@pytest.mark.parametrize("name", ["steel-bar"])
def test_no_mesh_mode_above_nyquist_sounds_in_the_audible_band(name):
    """Every in-plane mode of the shipped mesh whose true frequency is above the output
    Nyquist sounds, at the planned K and β, at 20 kHz or above: the steel bar, whose
    fold at K = 1 is heard (−48 dB over 0.3 s), is planned fold-free. (The chime tube and
    the glockenspiel are planned where their folds are below −60 dB:
    ``tests/test_fold_level.py``, and the render test below.)"""
    scene = ra.load_preset(name)
    scheme, k, beta = nonlinear_choice(scene)
    assert scheme == "lgvi-planar-filtered"
    fs = scene.render.sample_rate_hz
    w, _ = linear_model(planar_equivalent(scene).beam).modes(components=INPLANE)
    w = np.asarray(w)
    above = w > math.pi * fs
    assert above.sum() > 10  # the mesh has stiff modes to fold
    f = sounding_hz(w[above], 1.0 / (k * fs), 1.0 / 12.0 if beta is None else beta)
    assert f.min() >= AUDIBLE_HZ, (k, np.round(np.sort(f)[:5]))


def test_the_glockenspiel_render_has_no_peak_that_is_neither_a_partial_nor_in_the_explicit_render():
    """The shipped glockenspiel bar (0.3 s, physical units) on its planned filtered scheme:
    no spectral peak below 16 kHz within 60 dB of its loudest partial, at either pickup, that
    is neither an exact Timoshenko partial (both bending planes, torsion) nor within 5 cents
    of a peak of the same scene on ``lgvi-planar`` (same mesh, K = 17)."""
    base = {"render.duration_s": 0.3, "render.tail": "cut", "render.normalize": "none"}
    filt = ra.render("glockenspiel-bar", base)
    assert filt.scheme == "lgvi-planar-filtered"
    moved = planar_equivalent(ra.load_preset("glockenspiel-bar", base))
    expl = ra.render(dataclasses.replace(moved, render=dataclasses.replace(moved.render, scheme="lgvi-planar")))
    assert expl.scheme == "lgvi-planar" and expl.audio.shape == filt.audio.shape
    beam = moved.beam
    exact = np.concatenate([tpt.exact_frequencies_hz(beam, fam, 40) for fam in ("bend2", "bend3", "torsion")])
    fs = filt.sample_rate_hz
    for ch in range(filt.audio.shape[1]):
        extra = unpartnered_peaks(filt.audio[:, ch], expl.audio[:, ch], fs, exact, -60.0, 5.0, 16000.0)
        assert not extra, (ch, [(round(f), round(db, 1)) for f, db in extra])
