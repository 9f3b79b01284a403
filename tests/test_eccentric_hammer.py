"""A hammer off the axis (surface_offset_m): torsion heard, momentum exact, zero offset unchanged
(issue 11, item 4)."""
from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

import reissner_audio as ra
from reissner_audio.engine.scene import RenderSettings, Scene
from reissner_audio.model.beam import rest_configuration
from reissner_audio.model.lie import quat_to_matrix
from reissner_audio.schemes.lgvi import LieGroupScheme
from reissner_audio.schemes.modal import ModalScheme
from reissner_audio.schemes.planar import PlanarLieGroupScheme
from test_preset_tuning import family_frequencies_hz, played_hz
from test_surface_offset import R, rod

X0 = 0.1  # m, where the hammer meets the rod


def hammer(offset, **kw) -> ra.Hammer:
    return ra.Hammer(position_m=X0, direction=(0, 0, 1), mass_kg=0.005, speed_m_s=0.5, stiffness=1e7,
                     surface_offset_m=offset, name="excitation[0]", **kw)  # fmt: skip


def _peak_hz(x: np.ndarray, f_hz: float, fs: float = 48_000.0) -> float:
    """The frequency (Hz) of the largest Hann-windowed DTFT magnitude within ±15 Hz of f
    (zoomed to 0.01 Hz)."""
    t = np.arange(len(x)) / fs
    xw = x * np.hanning(len(x))
    grid = np.arange(f_hz - 15.0, f_hz + 15.0, 0.01)
    mag = np.abs(np.exp(-2j * np.pi * np.outer(grid, t)) @ xw)
    return float(grid[np.argmax(mag)])


def test_a_rod_hammered_off_axis_sounds_its_torsional_partials_within_a_cent():
    """Free–free round rod, L = 1 m, lossless: the partials read at the struck surface
    line sit within 1 cent of n √(G J_t/(ρ I_p))/(2L) = n √(G/ρ)/(2L) (J_t = I_p for a
    circle); the same hammer on the axis leaves them 40 dB quieter."""
    beam = rod(56)
    m = beam.material
    exact = np.arange(1, 3) * math.sqrt(m.young_pa / (2 * (1 + m.poisson)) / m.density_kg_m3) / (2 * beam.length_m)

    def render(offset):
        pk = [ra.Pickup(0.0, "velocity", (0, 0, 1), surface_offset_m=offset)]
        scene = Scene(beam, [hammer(offset)], pk, RenderSettings(duration_s=0.25, tail="cut", normalize="none"))
        return scene, ra.render(scene).audio[:, 0]

    scene, heard = render((R, 0.0))
    _, silent = render((0.0, 0.0))
    f = np.array([_peak_hz(heard, fx) for fx in exact])
    assert np.all(np.abs(1200 * np.log2(f / exact)) < 1.0), 1200 * np.log2(f / exact)
    # the discrete partials as the scheme plays them agree (the reference is not the scheme's)
    _, dt = scene.oversampling()
    played = played_hz(family_frequencies_hz(beam, "torsion")[:2], "lgvi", dt)
    assert np.all(np.abs(1200 * np.log2(played / exact)) < 1.0)
    t = np.arange(len(heard)) / 48_000
    for fx in exact:
        probe = np.exp(-2j * np.pi * fx * t) * np.hanning(len(t))
        assert abs(probe @ silent) < 0.01 * abs(probe @ heard)


def _contact_point(rec_row, nodes, w, offset) -> np.ndarray:
    """Σ w (r + R r_off) of a recorded row (layout r, q, ξ)."""
    x = np.zeros(3)
    for j, wj in zip(nodes, w):
        r, q = rec_row[j, :3], rec_row[j, 3:7]
        x += wj * (r + quat_to_matrix(q) @ np.array([0.0, *offset]))
    return x


def test_an_off_axis_hammer_gives_the_beam_exactly_its_impulse_and_moment():
    """Lossless free rod: after the contact the spatial momentum is P = Σ Δt F_n d and
    L = Σ Δt F_n (x_n × d), F_n from the hammer's own change of speed and x_n the contact
    point Σ w (r + R r_off) rebuilt here from the recorded nodes at each step's start."""
    beam = rod(16)
    offset = (0.6 * R, 0.5 * R)
    dt = 0.5 * LieGroupScheme.default_step_s(beam)
    s = LieGroupScheme(beam, dt)
    hm = hammer(offset)
    s.set_hammers([hm])
    nodes, w = s.ham_node[0], s.ham_w[0]
    s.set_recording(range(beam.nodes))
    rec = np.zeros((1, beam.nodes, 13))
    d = np.array(hm.direction)
    q0, r0 = rest_configuration(beam)
    row = np.concatenate([r0, q0], axis=1)  # at rest before the first step
    P, L = np.zeros(3), np.zeros(3)
    for _ in range(4000):
        v0 = s.ham_state[0, 1] if s.ham_state[0, 2] == 1.0 else hm.speed_m_s  # (it appears at its speed)
        x = _contact_point(row, nodes, w, offset)
        s.advance(1, None, rec)
        if s.ham_state[0, 2] != 0.0:
            f_dt = hm.mass_kg * (v0 - s.ham_state[0, 1])
            P += f_dt * d
            L += f_dt * np.cross(x, d)
        row = rec[0].copy()
        if s.ham_state[0, 2] == 2.0:
            break
    assert s.ham_state[0, 2] == 2.0 and P[2] > 0.5 * hm.mass_kg * hm.speed_m_s  # the hammer bounced off
    dg = s.diagnostics()
    scale = np.linalg.norm(P) * beam.length_m
    np.testing.assert_allclose(dg.linear_momentum, P, atol=1e-9 * np.linalg.norm(P))
    np.testing.assert_allclose(dg.angular_momentum, L, atol=1e-9 * scale)
    # the arm matters: without it L is off by far more than the tolerance
    assert np.linalg.norm(np.cross(np.array([X0, 0.0, 0.0]), P) - L) > 1e-3 * R * np.linalg.norm(P)


def _run(cls, beam, dt, hm, steps):
    s = cls(beam, dt)
    s.set_hammers([hm])
    s.set_recording(range(beam.nodes))
    rec = np.zeros((steps, beam.nodes, 13))
    s.advance(steps, None, rec)
    return rec


@pytest.mark.parametrize("offset", [(0.0, 0.0), (0.8 * R, 0.0)])
def test_the_planar_scheme_hammers_in_plane_offsets_bit_for_bit_like_lgvi(offset):
    """An in-plane offset (e2) on the x–y plane: lgvi-planar and lgvi, bit for bit; the
    hammer has an axial component, so the arm's moment acts."""
    beam = rod(12)
    dt = 0.5 * LieGroupScheme.default_step_s(beam)
    hm = ra.Hammer(position_m=0.13, direction=(0.6, -0.8, 0.0), mass_kg=0.005, speed_m_s=0.5, stiffness=1e7,
                   surface_offset_m=offset, name="excitation[0]")  # fmt: skip
    a = _run(LieGroupScheme, beam, dt, hm, 800)
    assert np.array_equal(a, _run(PlanarLieGroupScheme, beam, dt, hm, 800))
    centre = _run(LieGroupScheme, beam, dt, dataclasses.replace(hm, surface_offset_m=(0.0, 0.0)), 800)
    assert np.array_equal(a, centre) == (offset == (0.0, 0.0))


def test_an_out_of_plane_offset_makes_the_scene_3d():
    scene = Scene(rod(8), [ra.Hammer(position_m=0.1, direction=(0, 1, 0), surface_offset_m=(0.0, R), name="excitation[0]")],
                  [ra.Pickup(0.0, "velocity", (0, 1, 0))], RenderSettings(duration_s=0.01))  # fmt: skip
    ok, why = PlanarLieGroupScheme.is_planar(scene)
    assert not ok and "surface_offset_m" in why


def test_the_modal_scheme_hammers_off_axis_like_lgvi_at_small_amplitude():
    """The linear contact (rest arm, d·(θ × a) read, its moment as a modal force) agrees
    with lgvi for a gentle off-axis blow; the torsion it starts agrees too."""
    beam = rod(12)
    dt = 0.5 * LieGroupScheme.default_step_s(beam)
    hm = ra.Hammer(position_m=0.13, direction=(0, 0, 1), mass_kg=0.005, speed_m_s=1e-3, stiffness=1e7,
                   surface_offset_m=(0.6 * R, 0.8 * R), name="excitation[0]")  # fmt: skip
    a, b = (_run(cls, beam, dt, hm, 3000)[..., 7:] for cls in (LieGroupScheme, ModalScheme))
    assert np.abs(a - b).max() < 3e-3 * np.abs(a).max()
    twist = np.abs(a[..., 0]).max()
    assert twist > 0.1 * np.abs(a[..., :3]).max() and np.abs(a[..., 0] - b[..., 0]).max() < 3e-3 * twist


