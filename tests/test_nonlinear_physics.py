"""Amplitude-dependent physics of the geometrically exact beam against published laws:
Woinowsky-Krieger's hinged beam, the Kirchhoff–Carrier string, longitudinal partials,
energy with and without losses."""
from __future__ import annotations

import math

import numpy as np
import pytest

import reference_solutions as ref
import reissner_audio as ra
from reissner_audio.schemes.lgvi import LieGroupScheme

STEEL = ra.Material.steel()


def sine_shape(beam: ra.Beam, amplitude_m: float, equilibrium: bool = True):
    """``w = a sin(πx/L)`` along y on the held length, sections normal to the centre
    line; the axial displacement either in quasi-static equilibrium (uniform stretch
    ``u' + w'²/2``, as Woinowsky-Krieger and Kirchhoff assume) or zero."""
    L, a = beam.length_m, amplitude_m
    x = np.linspace(0.0, L, beam.nodes)
    w = a * np.sin(np.pi * x / L)
    wp = a * np.pi / L * np.cos(np.pi * x / L)
    c = (a * np.pi / L) ** 2 / 4  # w'²/2 = c (1 + cos 2πx/L), mean c
    u = -c * L / (2 * np.pi) * np.sin(2 * np.pi * x / L) if equilibrium else 0 * x
    up = -c * np.cos(2 * np.pi * x / L) if equilibrium else 0 * x
    th = np.arctan2(wp, 1 + up)
    q = np.zeros((beam.nodes, 4))
    q[:, 0], q[:, 3] = np.cos(th / 2), np.sin(th / 2)
    return q, np.stack([x + u, w, 0 * x], axis=1)


def upward_crossing_frequency(x: np.ndarray, dt: float) -> float:
    s = np.sign(x)
    i = np.flatnonzero((s[:-1] < 0) & (s[1:] >= 0))
    tc = (i - x[i] / (x[i + 1] - x[i])) * dt
    return 1.0 / np.diff(tc).mean()


def free_vibration(beam: ra.Beam, amplitude_m: float, periods: float, equilibrium=True, record=None):
    lm = ra.linear_model(beam)
    f_lin = lm.modes_of("bend3")[0]
    dt = LieGroupScheme.default_step_s(beam)
    s = LieGroupScheme(beam, dt)
    s.set_configuration(*sine_shape(beam, amplitude_m, equilibrium))
    mid = beam.nodes // 2
    s.set_recording([mid] if record is None else record)
    n = int(periods / f_lin / dt)
    rec = np.zeros((n, len(s.record_nodes), 13))
    s.advance(n, None, rec)
    return rec, dt


@pytest.mark.parametrize("n_el, tol", [(16, 3e-3), (32, 1e-3)])
def test_hinged_beam_hardens_as_woinowsky_krieger(n_el, tol):
    """Pinned–pinned, axially held: ω(A)/ω(0) against Woinowsky-Krieger's exact
    elliptic-integral law (J. Appl. Mech. 17, 1950) up to A = 2 r_g; within 1 %
    required, and converging with N."""
    beam = ra.Beam(0.5, ra.Section.circle(0.005), STEEL, elements=n_el, boundary=ra.Boundary("pinned", "pinned"))
    rg = beam.section.radius_of_gyration_m[1]
    f = {}
    for a in (0.01, 1.0, 2.0):
        rec, dt = free_vibration(beam, a * rg, periods=10)
        f[a] = upward_crossing_frequency(rec[:, 0, 1], dt)
    for a in (1.0, 2.0):
        ratio = f[a] / f[0.01]
        wk = float(ref.woinowsky_krieger_frequency_ratio(a))
        assert abs(ratio / wk - 1) < min(tol, 1e-2), (a, ratio, wk)
    assert f[2.0] / f[0.01] > 1.3  # the effect is there: +32 % at 2 r_g


def wire(tension=2000.0, n=16):
    return ra.Beam(0.65, ra.Section.circle(0.001), STEEL, elements=n,
                   boundary=ra.Boundary("pinned", "pinned", tension_n=tension))  # fmt: skip


def test_string_fundamental_shift_follows_kirchhoff_carrier():
    """Pretensioned wire: the rise of the fundamental with amplitude against the
    Kirchhoff (1877) – Carrier (1945) averaged-tension model, within 5 % of the shift."""
    beam = wire()
    mu = STEEL.density_kg_m3 * beam.section.area_m2
    E_A = STEEL.young_pa * beam.section.area_m2
    f = {}
    for a in (1e-5, 2e-3, 4e-3):
        rec, dt = free_vibration(beam, a, periods=8)
        f[a] = upward_crossing_frequency(rec[:, 0, 1], dt)
    f_ideal = ref.string_frequencies(1, 0.65, 2000.0, mu)[0]
    for a in (2e-3, 4e-3):
        exact, first = ref.kirchhoff_carrier_frequency_shift(2000.0, beam.section.area_m2, STEEL.young_pa, 0.65, mu, a)
        predicted = exact / f_ideal - 1  # relative shift of the KC model
        measured = f[a] / f[1e-5] - 1
        assert abs(measured / predicted - 1) < 0.05, (a, measured, predicted, first / f_ideal - 1)
    del E_A


def test_string_shows_longitudinal_partials_the_linear_model_lacks():
    """Released out of axial equilibrium, the nonlinear wire rings at its longitudinal
    mode 2c/(2L), c = √(E/ρ) (fixed–fixed bar, closed form), in the axial motion: the
    stretch w'²/2 of a sin(πx/L) shape is ∝ 1 + cos(2πx/L), which drives the even
    longitudinal modes only. The linearised model has no axial motion at all for a
    transverse excitation."""
    beam = wire()
    node = beam.nodes // 4
    rec, dt = free_vibration(beam, 4e-3, periods=12, equilibrium=False, record=[node])
    # axial velocity in the spatial frame at a quarter of the length
    from reissner_audio.model.lie import qrot_s

    vx = np.array([qrot_s(*row[3:7], *row[10:13])[0] for row in rec[:, 0]])
    vx = vx - vx.mean()
    spec = np.abs(np.fft.rfft(vx * np.hanning(len(vx))))
    freqs = np.fft.rfftfreq(len(vx), dt)
    c = math.sqrt(STEEL.young_pa / STEEL.density_kg_m3)
    for k in (2,):
        f_ax = k * c / (2 * 0.65)
        band = np.abs(freqs - f_ax) < 0.03 * f_ax
        peak = freqs[band][np.argmax(spec[band])]
        assert abs(peak / f_ax - 1) < 0.01, (k, peak, f_ax)
        assert spec[band].max() > 30 * np.median(spec[(freqs > 0.5 * f_ax) & (freqs < 1.5 * f_ax)])
    # the linear model of the same beam: transverse and axial motions are decoupled
    lm = ra.linear_model(beam)
    Phi = lm.mode_shapes.reshape(beam.nodes, 6, -1)
    transverse = np.abs(Phi[:, 4]).max(axis=0) > 1e-6 * np.abs(Phi).max()
    assert np.abs(Phi[:, 3][:, transverse]).max() < 1e-8 * np.abs(Phi).max()


@pytest.mark.parametrize("model", ["nonlinear", "linear"])
def test_energy_decays_monotonically_with_losses_and_is_kept_without(model):
    bar = ra.Beam(0.5, ra.Section.circle(0.005), STEEL, elements=8, losses=ra.Losses(0.5, 0.2))
    ex = [ra.Strike(position_m=0.02, impulse_ns=5e-3, duration_s=2e-4)]
    pk = [ra.Pickup(0.0)]
    lossy = ra.render(ra.Scene(bar, ex, pk, ra.RenderSettings(duration_s=0.3, model=model)), diagnostics_every_s=0.01)
    e = lossy.diagnostics[:, 1]
    after = e[1:]  # the strike is over after 0.2 ms
    assert np.all(np.diff(after) < 0), "energy must fall at every 10 ms sample"
    assert after[-1] < 0.2 * after[0]
    lossless = ra.Beam(0.5, ra.Section.circle(0.005), STEEL, elements=8)
    # the half-step energy oscillates O(Δt): at a 1.3 µs step (oversample 16) within 1 %
    settings = ra.RenderSettings(duration_s=0.3, model=model, oversample=16)
    kept = ra.render(ra.Scene(lossless, ex, pk, settings), diagnostics_every_s=0.01)
    e = kept.diagnostics[1:, 1]
    assert (e.max() - e.min()) < 0.01 * e.mean()  # the scheme's O(Δt) bound
