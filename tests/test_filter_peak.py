"""Tests of the lower filter peak (``filter_peak``, docs/theory.md §15.14) and of the pilot that
plans it for a loud held beam (``engine/pilot.py``).

References the code does not produce: the coefficients' peak and series read off a dense grid;
the closed-form phase ``arccos(1 − xφ(x)/2)`` of the linear model's in-plane modes (the
time-stepper is not used to predict it); the strip's blow-up at the shipped peak and the same K.
"""
from __future__ import annotations

import math

import numpy as np
import pytest

import reissner_audio as ra
from reissner_audio.errors import InstabilityError, ParameterError
from reissner_audio.engine import planner
from reissner_audio.engine.pilot import LOWER_PEAK, piloted_step
from reissner_audio.engine.rigid import excitation_load_map
from reissner_audio.schemes.filtered import MAX_FILTERED_X, filter_coefficients
from reissner_audio.schemes.planar import inplane_modes
from reissner_audio.schemes.planar_filtered import PlanarFilteredScheme
from reissner_audio.studies.analysis import fit_sinusoids
from _schemes import ring_bump

FS = 48000.0


def gain(x, beta, c):
    return 1.0 / (1.0 + beta * x + c * x * x)


@pytest.mark.parametrize("beta, peak", [(None, 3.5), (0.06, 3.5), (0.07, 2.5), (0.12, 3.0)])
def test_filter_peak_coefficients_keep_the_peak_and_the_series(beta, peak):
    """``max x φ(x)`` is the asked peak (dense grid) and ``φ(y) = 1 − β y + O(y²)``: the
    resolved partials keep the planner's β."""
    b, c = filter_coefficients(beta, peak)
    x = np.logspace(-4, 6, 400001)
    p = x * gain(x, b, c)
    assert p.max() == pytest.approx(peak, rel=1e-6) and p.max() < MAX_FILTERED_X
    y = 1e-7
    assert (gain(y, b, c) - 1.0) / y == pytest.approx(-(1 / 12 if beta is None else beta), rel=1e-4)


@pytest.mark.parametrize("kw", [dict(filter_peak=4.0), dict(filter_peak=1.5), dict(filter_peak=True),
                                dict(filter_peak=3.5, filter_floor=2.0)])  # fmt: skip
def test_a_bad_filter_peak_is_refused(kw):
    beam = ra.Beam(0.5, ra.Section.circle(0.005), ra.Material.steel(), 8)
    with pytest.raises(ParameterError):
        PlanarFilteredScheme(beam, 1 / FS, **kw)


def strip(n=16) -> ra.Beam:
    return ra.Beam(0.15, ra.Section.rectangle(0.02, 0.002), ra.Material.steel(), n,
                   boundary=ra.Boundary("pinned", "pinned"))  # fmt: skip


def test_lower_peak_partials_ring_at_their_phase_and_within_a_cent_of_the_shipped_filter():
    """Small amplitude, K = 3 at 48 kHz: the in-plane bending partials below 5 kHz of a pinned
    strip ring at ``arccos(1 − xφ(x)/2)/Δt`` of the linear model's modes with the lower peak's
    φ (to 0.05 cent), and the peak moves none by 1 cent or more from the shipped filter's
    (its phase is the same to far below that: ``c`` enters at ``(ωΔt)⁴``)."""
    beam, dt, beta = strip(16), 1 / (3 * FS), 0.06
    w = inplane_modes(beam, 2 * math.pi * 5000.0)[0]
    w = w[w > 1.0]
    rings = {}
    for peak in (LOWER_PEAK, None):
        s = PlanarFilteredScheme(beam, dt, filter_beta=beta, filter_peak=peak)
        b, c = filter_coefficients(beta, peak)
        n = 6000
        ringing = ring_bump(s, 1e-5, 0.02, 0.02, 3, n)
        z2 = (w * dt) ** 2
        pred = np.arccos(1 - 0.5 * z2 * gain(z2, b, c)) / (2 * math.pi * dt)
        f, _ = fit_sinusoids(np.arange(1, n + 1) * dt, ringing, pred)
        assert np.max(np.abs(1200 * np.log2(np.asarray(f) / pred))) < 0.05
        rings[peak] = np.asarray(f)
    assert np.max(np.abs(1200 * np.log2(rings[LOWER_PEAK] / rings[None]))) < 1.0


def test_the_pilot_plans_fewer_substeps_at_the_lower_peak_where_the_stretch_refused_them():
    """The strip's loudest note (E4, the preset's strike): the shipped pilot needs K ≥ 8; with a
    lower peak from K = 1 it keeps fewer, and at that K the shipped filter blows up within the
    pilot's window while the lower peak stays bounded (the stretch's geometric stiffness lifts
    the stiffest modes past 4 at 3.874, not at 3.5)."""
    inst = ra.Instrument.from_preset("pinned-strip", voices=1, threads=1)
    inst.prepare(FS, 256)
    scene = inst.tuned(64).scene
    planar, _ = planner.planar_frame(scene, allow_turn=True)
    beta = 0.06
    k_shipped, none = piloted_step(planar, 2, FS, beta, "lgvi-planar-filtered")
    k_low, options = piloted_step(planar, 2, FS, beta, "lgvi-planar-filtered", lower_from=1)
    assert none == {} and k_shipped >= 8
    assert options == {"filter_peak": LOWER_PEAK} and k_low < k_shipped

    def runs(peak):
        dt = 1 / (k_low * FS)
        s = PlanarFilteredScheme(planar.beam, dt, check_stability=False, filter_beta=beta, filter_peak=peak)
        s.set_loads(excitation_load_map(planar.beam, planar.loads))
        n = int(round(0.01 / dt))
        sig = np.zeros((max(len(planar.loads), 1), n))
        for i, e in enumerate(planar.loads):
            e.fill(0, dt, sig[i])
        try:
            s.advance(n, sig)
        except InstabilityError:
            return False
        return True

    assert runs(LOWER_PEAK) and not runs(None)


def test_a_ringing_voice_takes_a_re_strike_only_at_the_same_filter_peak():
    """A lower peak's K and the shipped one's are not ordered (the strip's E4: 5 at 3.5, but 8 at
    3.874 blows up), so a voice is "finer" than a class's only on the same scheme and peak."""
    from types import SimpleNamespace as NS

    from reissner_audio.engine.instrument import _finer

    def voice(k, peak):
        return NS(K=k, synth=NS(scheme_name="lgvi-planar-filtered", filter_peak=peak))

    assert _finer(voice(8, None), voice(4, None)) and _finer(voice(5, LOWER_PEAK), voice(4, LOWER_PEAK))
    assert not _finer(voice(8, None), voice(5, LOWER_PEAK)) and not _finer(voice(5, LOWER_PEAK), voice(4, None))
