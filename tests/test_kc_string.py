"""The steel string's KC voice against its full scheme: the axial modes' answer to the pair beats
(docs/theory.md §10.6, "A string's axial modes"; ``kc_voice.axial_inertia_softening``).

The string's axial fundamental is only ~16× its transverse one, so the beat of partials a, b
(at ω_a + ω_b) drives the axial mode |n_a − n_b| near resonance (partials 7 and 8: r ≈ 0.93).
Without that answer the KC voice's partials 1–8 sat 0.3–1.1 cent sharp of the full scheme's
(benchmarks/string_melody_notes.py; A4 at velocity 116: 1.09 cent at 3691 Hz in the first 0.1 s).
"""
import math
import sys
from pathlib import Path

import numpy as np
import pytest

import reissner_audio as ra
from reissner_audio.engine.kc_voice import axial_inertia_softening, geometric_softening

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
import bench_voices as bv  # noqa: E402

FS, BLOCK = 48_000, 256


def _sine_modes(beam, count):
    """Sine modes n = 1..count in one plane, then the same in the other: G_kk = (nπ)²/(ρA L³), ω ∝ n."""
    rho_a_l = beam.material.density_kg_m3 * beam.section.area_m2 * beam.length_m
    n = np.tile(np.arange(1, count + 1), 2).astype(float)
    g = (n * math.pi) ** 2 / (rho_a_l * beam.length_m**2)
    direction = np.repeat(np.eye(2), count, axis=0)
    return n, g, direction


def test_the_string_s_axial_answer_tends_to_the_bar_s_pair_term_as_axial_waves_stiffen():
    """r → 0 (E → ∞ at the same transverse frequencies): the pair terms are geometric_softening's
    (its first order), the self term its kinetic twelfth; crossed planes do not couple."""
    scene = ra.load_preset("steel-string")
    import dataclasses

    beam = scene.beam
    stiff = dataclasses.replace(beam, material=dataclasses.replace(beam.material, young_pa=beam.material.young_pa * 1e8))
    n, g, direction = _sine_modes(beam, 6)
    omega = 2 * math.pi * 196.0 * n
    Q = axial_inertia_softening(stiff, omega, g, direction)
    bar = geometric_softening(stiff, omega, g, direction)
    off = ~np.eye(len(n), dtype=bool)
    np.testing.assert_allclose(Q[off], bar[off], rtol=1e-6, atol=1e-12 * np.abs(bar).max())
    np.testing.assert_allclose(np.diag(Q), omega**2 * g / 12.0, rtol=1e-6)
    assert np.all(Q[:6, 6:] == 0.0)  # (crossed planes)


def test_a_pair_below_its_axial_resonance_softens_more_and_above_it_stiffens():
    """The beat of partials a, a+1 at ω_a + ω_{a+1} against the axial fundamental Ω_1: the resonance
    factor 1/(1 − r²) on the sum component, r from the continuum's Ω_1 = π√(E/ρ)/L."""
    beam = ra.load_preset("steel-string").beam
    n, g, direction = _sine_modes(beam, 10)
    omega_1 = math.pi * math.sqrt(beam.material.young_pa / beam.material.density_kg_m3) / beam.length_m
    f_t = 0.9 * omega_1 / 15.0  # partials 7 + 8 beat at 0.9 Ω_1, 8 + 9 at 1.02 Ω_1
    omega = f_t * n
    Q = axial_inertia_softening(beam, omega, g, direction)
    bar = geometric_softening(beam, omega, g, direction)
    a, b = 6, 7  # partials 7 and 8 (index from 0)
    base = bar[a, b] / (omega[a] ** 2 + omega[b] ** 2)  # 2 C_ab
    r_sum = (omega[a] + omega[b]) / omega_1
    lobe_1, lobe_15 = 1.0, 1.0 / 15.0**2  # the axial modes |Δn| = 1 and Σn = 15 share C_ab's lobes
    share = lobe_1 / (lobe_1 + lobe_15)
    want = base * (share * 0.5 * ((omega[a] + omega[b]) ** 2 / (1 - r_sum**2) + (omega[a] - omega[b]) ** 2)
                   + (1 - share) * (omega[a] ** 2 + omega[b] ** 2))  # fmt: skip
    assert Q[a, b] == pytest.approx(want, rel=0.02)  # (the Σn lobe's and the difference's r² ≤ 0.01 left out)
    assert Q[a, b] > 3 * bar[a, b] > 0
    assert Q[7, 8] < 0 < bar[7, 8]  # 8 + 9 above the resonance: the axial mode lags, the beat stiffens


def test_the_kick_s_band_keeps_the_nearest_pairs_of_the_matrix():
    from reissner_audio.engine.kc_voice import pair_band

    n = np.repeat(np.arange(1.0, 13.0), 2)
    Q = np.arange(24.0 * 24).reshape(24, 24)
    B = pair_band(Q, n, 3)
    w = 7
    assert B.shape == (24, 2 * w + 1)
    for a in range(24):
        for b in range(24):
            j = b - a + w
            want = Q[a, b] if abs(n[a] - n[b]) <= 3 else 0.0
            assert (B[a, j] if 0 <= j <= 2 * w else 0.0) == want


def test_the_string_s_kc_partials_are_within_the_tolerance_of_the_full_scheme():
    """A4 at velocity 116 (the bench melody's loudest), KC from 10 ms on, against the same note kept
    on the full scheme: every partial below 5 kHz within 40 dB of the largest, over the first
    0.1 s, within render.tolerance_cents (1); before the axial answer 1.09 cent at 3691 Hz
    (0.61 with every pair, 0.69 with the kick's band of |Δn| ≤ 3)."""
    out = {}
    for switching in (True, False):
        inst = ra.Instrument.from_preset("steel-string", voices=1, threads=1, switching=switching)
        inst.prepare(FS, BLOCK)
        inst.note_on(69, 116)
        y = np.zeros((FS // 10, inst.n_channels))
        for i in range(0, len(y), BLOCK):
            inst.process(min(BLOCK, len(y) - i), out=y[i : i + BLOCK])
        if switching:
            assert inst.voice(69).mode == "kc"
        out[switching] = y[:, 0]
    r = bv.partial_cents(out[True], out[False])
    assert r["missing"] == [] and r["extra"] == [] and r["partials"] >= 8
    assert r["worst_cents"] < 1.0, r["found"]


def test_the_kick_s_band_takes_its_width_from_two_planes_of_different_frequencies():
    """Two bending planes of different frequency interleave their wave numbers (not two per n
    ascending): the band is as wide as the kept pairs spread, dense when it would not be narrower."""
    from reissner_audio.engine.kc_voice import pair_band

    n = np.array([1.0, 2.0, 1.0, 3.0, 2.0, 4.0, 3.0, 5.0, 4.0, 6.0, 7.0, 8.0, 9.0, 10.0, 11.0, 12.0])
    m = len(n)
    Q = 1.0 + np.arange(m * m, dtype=float).reshape(m, m)
    near = np.abs(n[:, None] - n[None, :]) <= 1
    B = pair_band(Q, n, 1)
    a, b = np.nonzero(near)
    w = int(np.abs(a - b).max())  # (n = 2 at 1 and n = 3 at 6: 5 apart)
    assert w == 5 and B.shape == (m, 2 * w + 1)
    for i in range(m):
        for k in range(m):
            j = k - i + w
            assert (B[i, j] if 0 <= j <= 2 * w else 0.0) == (Q[i, k] if near[i, k] else 0.0)
    dense = pair_band(Q, n, 6)  # (the kept pairs spread over the whole matrix)
    np.testing.assert_array_equal(dense, np.where(np.abs(n[:, None] - n[None, :]) <= 6, Q, 0.0))


def test_a_tensioned_strip_plays_its_kc_voice():
    """pinned-strip under 5 N: its two bending planes ring at different frequencies (the kick's
    pairs are not a band of the mode order); it refused to build its voice before."""
    inst = ra.Instrument.from_preset("pinned-strip", {"boundary.tension_n": 5.0}, voices=1, threads=1)
    inst.prepare(FS, BLOCK)
    inst.note_on(60, 100)
    y = np.zeros((int(0.6 * FS), inst.n_channels))
    for i in range(0, len(y), BLOCK):
        inst.process(min(BLOCK, len(y) - i), out=y[i : i + BLOCK])
    assert inst.voice(60).mode == "kc"
    tail = y[-FS // 20 :]  # (in KC by then)
    assert np.all(np.isfinite(y)) and np.sqrt(np.mean(tail**2)) > 1e-3 * np.abs(y).max() > 0
