"""Eccentric contact (surface_offset_m): torsion heard, momentum exact (issue 11, item 4)."""
from __future__ import annotations

import math

import numpy as np
import pytest

import reissner_audio as ra
from reissner_audio.engine.scene import RenderSettings, Scene
from reissner_audio.errors import ParameterError
from test_preset_tuning import family_frequencies_hz, played_hz

R = 0.005  # m, a round steel rod


def rod(n: int, length_m: float = 1.0, losses=None) -> ra.Beam:
    return ra.Beam(length_m, ra.Section.circle(R), ra.Material.steel(), elements=n, losses=losses)


def struck(beam, offset, **render) -> Scene:
    ex = [ra.Strike(position_m=0.1, direction=(0, 0, 1), impulse_ns=1e-3, duration_s=1e-4, surface_offset_m=offset,
                    name="excitation[0]")]  # fmt: skip
    pk = [ra.Pickup(0.0, "velocity", (0, 0, 1), surface_offset_m=offset)]
    return Scene(beam, ex, pk, RenderSettings(tail="cut", normalize="none", **render))


def test_an_off_axis_strike_delivers_exactly_its_impulse_and_moment():
    """Linear momentum J d, angular momentum (x + r) × J d (x the contact on the axis,
    r the arm), both kept to round-off after the strike (free, lossless rod, lgvi)."""
    J = 1e-3
    synth = ra.Synth(struck(rod(16), (R, 0.0), duration_s=0.02, highpass_hz=0.0))
    synth.prepare(48_000, 64)
    synth.process(48)  # 1 ms: the 0.1 ms strike is over
    d0 = synth.diagnostics()
    np.testing.assert_allclose(d0.linear_momentum, [0, 0, J], atol=1e-9 * J)
    np.testing.assert_allclose(d0.angular_momentum, np.cross([0.1, 0, 0], [0, 0, J]) + np.cross([0, R, 0], [0, 0, J]),
                               atol=1e-9 * J * R)
    synth.process(900)
    d1 = synth.diagnostics()
    np.testing.assert_allclose(d1.linear_momentum, d0.linear_momentum, atol=1e-12 * J)
    np.testing.assert_allclose(d1.angular_momentum, d0.angular_momentum, atol=1e-12 * J * R)


def _peak_db(x: np.ndarray, f_hz: float) -> tuple[float, float]:
    """(frequency of the largest bin within ±2 bins of f, its level above the median)."""
    X = np.abs(np.fft.rfft(x * np.hanning(len(x))))
    fr = np.fft.rfftfreq(len(x), 1 / 48_000)
    i = int(np.argmin(np.abs(fr - f_hz)))
    w = slice(i - 2, i + 3)
    return float(fr[w][np.argmax(X[w])]), 20 * math.log10(X[w].max() / np.median(X))


def test_a_rod_struck_off_axis_sounds_its_torsional_partials():
    """Free–free round rod, L = 1 m: torsion at n √(G J_t/(ρ I_p))/(2L) = n √(G/ρ)/(2L).
    The discrete torsion partials, as the scheme plays them, are within 1 cent of it; a
    strike and a pickup at the surface make them sound (peaks 40 dB above the spectrum's
    median), a strike on the axis leaves them silent."""
    beam = rod(56, losses=ra.Losses(4.0, 1.0))
    off = struck(beam, (R, 0.0), duration_s=0.1)
    _, dt = off.oversampling()
    m = beam.material
    exact = np.arange(1, 3) * math.sqrt(m.young_pa / (2 * (1 + m.poisson)) / m.density_kg_m3) / (2 * beam.length_m)
    f = played_hz(family_frequencies_hz(beam, "torsion")[:2], "lgvi", dt)
    assert np.all(np.abs(1200 * np.log2(f / exact)) < 1.0), 1200 * np.log2(f / exact)
    heard = ra.render(off).audio[:, 0]
    silent = ra.render(struck(beam, (0.0, 0.0), duration_s=0.1)).audio[:, 0]
    for fx in exact:
        at, level = _peak_db(heard, fx)
        assert abs(at - fx) <= 10.0 and level > 40.0, (fx, at, level)
        assert _peak_db(silent, fx)[1] < level - 40.0


@pytest.mark.parametrize("make", [
    lambda: ra.Pickup(0.1, "strain", "e2", surface_offset_m=(R, 0.0), name="pickup[0]"),
    lambda: ra.Strike(position_m=0.1, surface_offset_m=(R, 0.0, 0.0), name="excitation[0]"),
])
def test_surface_offset_is_validated(make):
    with pytest.raises(ParameterError) as err:
        make()
    assert "surface_offset_m" in str(err.value)
