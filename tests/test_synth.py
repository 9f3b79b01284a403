"""The plugin-style block API: block-size invariance, lifecycle, live events, rates,
anti-aliasing — on scenes built in code."""
from __future__ import annotations

import dataclasses

import numpy as np
import pytest

import reissner_audio as ra
from reissner_audio.studies.analysis import fit_sinusoids


def bar_scene(model="nonlinear", fs=48_000.0, duration=0.05, n=12, **render):
    beam = ra.Beam(0.5, ra.Section.circle(0.005), ra.Material.steel(), elements=n, losses=ra.Losses(4.0, 1.0))
    ex = [
        ra.Strike(time_s=0.0, position_m=0.02, impulse_ns=2e-3, duration_s=2e-4, name="excitation[0]"),
        ra.Hammer(time_s=0.01, position_m=0.31, direction=(0, 0.6, 0.8), mass_kg=0.01, speed_m_s=1.0,
                  stiffness=1e8, exponent=2.0, name="excitation[1]"),
    ]  # fmt: skip
    pk = [ra.Pickup(0.0, "velocity", (0, 0, 1)), ra.Pickup(0.37, "acceleration", "e2"), ra.Pickup(0.2, "strain", "e3")]
    return ra.Scene(beam, ex, pk, ra.RenderSettings(sample_rate_hz=fs, duration_s=duration, model=model, **render))


def render_blocks(synth: ra.Synth, sizes) -> np.ndarray:
    return np.concatenate([synth.process(int(m)).copy() for m in sizes], axis=0)


@pytest.mark.parametrize("model", ["nonlinear", "linear"])
def test_output_is_bit_identical_whatever_the_block_sizes(model):
    synth = ra.Synth(bar_scene(model))
    synth.prepare(48_000, 1000)
    total = 2400
    ref = render_blocks(synth, [total])
    rng = np.random.default_rng(0)
    for sizes in ([1] * total, [7] * (total // 7) + [total % 7], [64] * (total // 64) + [total % 64], [1000, 1000, 400]):
        synth.reset()
        assert np.array_equal(render_blocks(synth, sizes), ref)
    sizes = []
    while sum(sizes) < total:
        sizes.append(min(int(rng.choice([0, 0, 1, 3, 50, 333, 1000])), total - sum(sizes)))
    synth.reset()
    assert np.array_equal(render_blocks(synth, sizes), ref)
    assert np.all(np.isfinite(ref)) and np.abs(ref).max() > 0


def test_reset_and_second_prepare_match_a_fresh_instance():
    a = ra.Synth(bar_scene())
    a.prepare(48_000, 256)
    x = render_blocks(a, [600])
    a.reset()
    assert np.array_equal(render_blocks(a, [600]), x)
    a.prepare(48_000, 128)
    assert np.array_equal(render_blocks(a, [600]), x)
    b = ra.Synth(bar_scene())
    b.prepare(48_000, 512)
    assert np.array_equal(render_blocks(b, [600]), x)


def test_a_second_prepare_for_larger_blocks_matches_a_fresh_instance():
    """The load signals are of the chunk prepared: a second prepare for larger blocks
    makes them anew (it kept the first's, and the scheme read past them: garbage)."""
    a = ra.Synth(bar_scene())
    a.prepare(48_000, 64)
    a.prepare(48_000, 512)
    b = ra.Synth(bar_scene())
    b.prepare(48_000, 512)
    assert np.array_equal(render_blocks(a, [512, 88]), render_blocks(b, [512, 88]))


def test_state_round_trip_mid_render():
    s = ra.Synth(bar_scene())
    s.prepare(48_000, 256)
    s.process(500)  # through the strike, into the hammer's flight
    state = s.get_state()
    rest = render_blocks(s, [700])
    s.process(100)
    s.set_state(state)
    assert np.array_equal(render_blocks(s, [700]), rest)


def test_process_accepts_zero_frames_and_larger_than_max_block():
    s = ra.Synth(bar_scene())
    s.prepare(48_000, 64)
    assert s.process(0).shape == (0, 3)
    out = np.zeros((300, 3))
    y = s.process(300, out=out)
    assert y.shape == (300, 3) and np.shares_memory(y, out)
    s.reset()
    assert np.array_equal(render_blocks(s, [64] * 4 + [44]), out)


def test_live_strike_equals_the_same_strike_in_the_scene():
    beam = bar_scene().beam
    pk = [ra.Pickup(0.0)]
    quiet = ra.Scene(beam, [], pk, ra.RenderSettings(duration_s=0.05))
    s = ra.Synth(quiet)
    s.prepare(48_000, 100)
    s.process(100)
    s.strike(position_m=0.25, impulse_ns=1e-3, offset_frames=23)
    live = render_blocks(s, [1, 99, 300])
    t = 123 / 48_000
    scripted = ra.Scene(beam, [ra.Strike(time_s=t, position_m=0.25, impulse_ns=1e-3)], pk, ra.RenderSettings(duration_s=0.05))
    s2 = ra.Synth(scripted)
    s2.prepare(48_000, 100)
    s2.process(100)
    assert np.array_equal(render_blocks(s2, [400]), live)
    assert np.abs(live).max() > 0


def test_live_force_input_drives_the_beam():
    beam = ra.Beam(0.5, ra.Section.circle(0.005), ra.Material.steel(), elements=8)
    scene = ra.Scene(beam, [ra.Force(signal="input", position_m=0.1)], [ra.Pickup(0.0)], ra.RenderSettings(duration_s=0.05))
    s = ra.Synth(scene)
    s.prepare(48_000, 64)
    silent = s.process(64).copy()
    assert np.all(silent == 0)
    y = s.process(64, force=np.sin(np.arange(64) * 0.3))
    assert np.abs(y).max() > 0
    with pytest.raises(ra.ParameterError, match="force"):
        s.process(10, force=np.zeros(3))


def partials(audio: np.ndarray, fs: float, guesses) -> np.ndarray:
    t = np.arange(len(audio)) / fs
    return fit_sinusoids(t, audio, guesses)[0]


def test_same_pitch_at_every_sample_rate():
    """The fundamental (and a high partial) within 1 cent at 44.1, 48 and 96 kHz."""
    beam = ra.Beam(0.5, ra.Section.circle(0.005), ra.Material.steel(), elements=12)
    f = {}
    for fs in (44_100.0, 48_000.0, 96_000.0):
        scene = ra.Scene(beam, [ra.Strike(position_m=0.0, impulse_ns=1e-4)], [ra.Pickup(0.25)],
                         ra.RenderSettings(sample_rate_hz=fs, duration_s=0.06, normalize="none"))  # fmt: skip
        audio = ra.render(scene).audio[:, 0]  # centre pickup: only the symmetric modes
        sym = ra.linear_model(beam).modes_of("bend3")[0:6:2]
        f[fs] = partials(audio, fs, sym)
    cents = np.array([1200 * np.log2(f[a] / f[48_000.0]) for a in f])
    assert np.abs(cents).max() < 1.0, cents


def test_modes_above_nyquist_do_not_fold_into_the_band():
    """At fs = 8 kHz the bar's partials above 4 kHz must not alias: the decimator removes
    them (a plain sub-sampling of the same simulation shows them folded)."""
    fs, k = 8_000.0, 8
    beam = ra.Beam(0.5, ra.Section.circle(0.005), ra.Material.steel(), elements=16)
    scene = ra.Scene(beam, [ra.Strike(position_m=0.0, impulse_ns=1e-3, duration_s=2e-5)], [ra.Pickup(0.0)],
                     ra.RenderSettings(sample_rate_hz=fs, duration_s=0.5, model="linear", oversample=k, normalize="none"))  # fmt: skip
    audio = ra.render(scene).audio[:, 0]
    partials = ra.linear_model(beam).modes_of("bend3")
    above = partials[(partials > fs / 2) & (partials < 1.5 * fs)]
    aliases = fs - above[above < fs]
    # judge only aliases clear of every real partial (window leakage would mask them)
    aliases = [a for a in aliases if np.abs(partials - a).min() > 60]
    assert len(aliases) >= 2
    spec = np.abs(np.fft.rfft(audio * np.hanning(len(audio))))
    freqs = np.fft.rfftfreq(len(audio), 1 / fs)

    def level(f0):
        band = np.abs(freqs - f0) < 15
        return 20 * np.log10(spec[band].max() / spec.max())

    for a in aliases:
        assert level(a) < -90, (a, level(a))
    # the in-band partials are there
    for p in partials[partials < 0.4 * fs][:4]:
        assert level(p) > -60


@pytest.mark.parametrize("pickup", [ra.Pickup(0.0, "velocity", (0, 0.6, 0.8)), ra.Pickup(0.1, "acceleration", "e2"),
                                    ra.Pickup(0.2, "strain", "e3"), ra.Pickup(0.5, "displacement", "e3")])  # fmt: skip
def test_the_linear_model_is_heard_linearly(pickup):
    """Superposition: the linear render of a strike 100× stronger is exactly 100× the
    render (to round-off) for every pickup quantity and direction."""
    beam = ra.Beam(0.5, ra.Section.circle(0.005), ra.Material.steel(), elements=8)

    def render(impulse):
        scene = ra.Scene(beam, [ra.Strike(position_m=0.1, direction=(0, 0.6, 0.8), impulse_ns=impulse)], [pickup],
                         ra.RenderSettings(duration_s=0.05, model="linear", normalize="none"))  # fmt: skip
        return ra.render(scene).audio[:, 0]

    small, big = render(1e-3), render(1e-1)
    assert np.abs(big - 100 * small).max() < 1e-9 * np.abs(big).max()


# ------------------------------------------- planar until a live event leaves the plane
def planar_scene(direction, n=12, duration=0.03):
    """A lossy free–free bar struck along ``direction`` (in the x–y or x–z plane),
    heard along it: a scene the planar scheme can run. (Not an axial pickup: once the
    motion is 3D, axial velocity and acceleration carry a bounded round-off floor — a
    1e-12 change of a strike moves them by ~5e-5 of their peak, at once and no more
    later — so only transverse ones compare to 1e-9.)"""
    beam = ra.Beam(0.5, ra.Section.rectangle(0.02, 0.006), ra.Material.steel(), elements=n, losses=ra.Losses(4.0, 1.0))
    ex = [ra.Strike(time_s=0.0, position_m=0.02, direction=direction, impulse_ns=2e-3, duration_s=2e-4, name="excitation[0]")]
    pk = [ra.Pickup(0.0, "velocity", direction), ra.Pickup(0.3, "displacement", direction)]
    return ra.Scene(beam, ex, pk, ra.RenderSettings(duration_s=duration))


def live_run(scene, out_of_plane, scheme=None, defaults=None, beta="auto", oversample="auto"):
    """600 frames in plane, a live strike (out of the plane if asked), 600 more
    (``defaults``: the Synth's ``nonlinear_defaults``; ``beta``, ``oversample``: the render's)."""
    render = dataclasses.replace(scene.render, filter_beta=beta, oversample=oversample)
    scene = dataclasses.replace(scene, render=render if scheme is None else dataclasses.replace(render, scheme=scheme))
    synth = ra.Synth(scene)
    synth.nonlinear_defaults = defaults
    synth.prepare(48_000, 256)
    first = render_blocks(synth, [256, 256, 88])
    before = synth.scheme_name
    synth.strike(0.41, 1e-3, direction=out_of_plane, offset_frames=10)
    second = render_blocks(synth, [100, 500])
    return np.concatenate([first, second]), before, synth


@pytest.mark.parametrize("twins", [("lgvi-planar", "lgvi"), ("lgvi-planar-filtered", "lgvi-filtered")])
@pytest.mark.parametrize("plane, out_of_plane, exact", [
    ((0.0, 1.0, 0.0), (0.0, 0.0, 1.0), True),    # x–y: bit for bit
    ((0.0, 0.0, 1.0), (0.0, 1.0, 0.0), False),   # x–z: turned, to round-off
])  # fmt: skip
def test_a_planar_synth_leaves_the_plane_with_a_live_strike_and_sounds_as_3d(plane, out_of_plane, exact, twins, monkeypatch):
    """Each planar scheme (the one the planner picks of the pair) and its 3D twin: the
    same output as the twin chosen from the start (the filtered pair: with the β the
    planner gave the planar run, docs/theory.md §15.9). The shipped 3D filtered step fuses
    multiply-adds (docs/theory.md §15.3), the planar twin does not: in x–y the pair is the same
    to round-off, and bit for bit with the 3D step's uncontracted arithmetic (``lgvi_advance``)."""
    scene = planar_scene(plane)

    def runs():
        got, before, synth = live_run(scene, out_of_plane, defaults=twins)
        k = "auto" if twins[0] == "lgvi-planar" else synth.oversample  # (a filtered pick's K: none fits this coarse x–z mesh)
        ref, ref_before, ref_synth = live_run(scene, out_of_plane, scheme=twins[1], beta=synth.scene.render.filter_beta, oversample=k)
        assert (before, synth.scheme_name) == twins and ref_before == twins[1]
        assert synth.oversample == ref_synth.oversample  # the 3D scheme's step
        return got, ref, synth, ref_synth

    got, ref, synth, ref_synth = runs()
    if exact and twins[1] == "lgvi-filtered":
        assert np.abs(got - ref).max() < 1e-9 * np.abs(ref).max()
        from reissner_audio.schemes._lgvi_kernels import lgvi_advance
        from reissner_audio.schemes.filtered import FilteredLieGroupScheme

        monkeypatch.setattr(FilteredLieGroupScheme, "_step_kernel", staticmethod(lgvi_advance))
        got, ref, synth, ref_synth = runs()
    if exact:
        assert np.array_equal(got, ref)
    else:
        assert np.abs(got - ref).max() < 1e-9 * np.abs(ref).max()
    d, d_ref = synth.diagnostics(), ref_synth.diagnostics()  # momenta turned back
    assert d.energy_j == pytest.approx(d_ref.energy_j, rel=1e-9)
    scale = max(np.abs(d_ref.linear_momentum).max(), 1e-30)
    assert np.abs(d.linear_momentum - d_ref.linear_momentum).max() < 1e-9 * scale
    assert np.abs(d_ref.linear_momentum[[1, 2]]).min() > 1e-6 * scale  # both strikes' directions are there


@pytest.mark.parametrize("twins", [("lgvi-planar", "lgvi"), ("lgvi-planar-filtered", "lgvi-filtered")])
def test_a_planar_synth_returns_to_the_plane_on_reset_and_takes_a_3d_state(twins):
    scene = planar_scene((0.0, 1.0, 0.0))
    synth = ra.Synth(scene)
    synth.nonlinear_defaults = twins
    synth.prepare(48_000, 256)
    synth.process(100)
    synth.strike(0.41, 1e-3, direction=(0.0, 0.0, 1.0))
    synth.process(100)
    snap = synth.get_state()
    tail = synth.process(300).copy()
    synth.reset()
    assert synth.scheme_name == twins[0]
    synth.set_state(snap)  # out of the plane: the synth goes on in 3D
    assert synth.scheme_name == twins[1]
    assert np.array_equal(synth.process(300), tail)
    synth.reset()
    in_plane = render_blocks(synth, [400])
    fresh = ra.Synth(scene)
    fresh.nonlinear_defaults = twins
    fresh.prepare(48_000, 256)
    assert np.array_equal(in_plane, render_blocks(fresh, [400]))


def test_an_axisymmetric_string_plucked_diagonally_runs_planar_turned_onto_its_plane():
    """A round wire plucked along (0, 0.8, 0.6) and heard along y and z moves in one
    plane through its axis: it runs on the planar scheme turned onto that plane (a
    symmetry of the round section) and sounds as the 3D run; a live strike across the
    plane takes it into 3D."""
    over = {"beam.elements": 16, "render.normalize": "none"}
    scene = ra.load_preset("steel-string", over)
    ref_scene = dataclasses.replace(scene, render=dataclasses.replace(scene.render, scheme="lgvi"))
    outs, synths = [], []
    for sc in (scene, ref_scene):
        synth = ra.Synth(sc)
        synth.prepare(48_000, 512)
        a = render_blocks(synth, [512] * 6)
        name = synth.scheme_name
        synth.strike(0.2, 1e-4, direction=(0.0, -0.6, 0.8), offset_frames=3)  # across the pluck's plane
        outs.append(np.concatenate([a, render_blocks(synth, [512] * 4)]))
        synths.append((name, synth))
    (name, synth), (ref_name, ref) = synths
    assert (name, synth.scheme_name, ref_name) == ("lgvi-planar", "lgvi", "lgvi")
    assert synth.oversample == ref.oversample
    assert np.abs(outs[1][:, 0]).max() > 0 and np.abs(outs[1][:, 1]).max() > 0  # both pickups hear it
    assert np.abs(outs[0] - outs[1]).max() < 1e-9 * np.abs(outs[1]).max()
    d, d_ref = synth.diagnostics(), ref.diagnostics()
    assert d.energy_j == pytest.approx(d_ref.energy_j, rel=1e-9)
    assert np.abs(d.linear_momentum - d_ref.linear_momentum).max() < 1e-9 * np.abs(d_ref.linear_momentum).max()


def test_a_failing_3d_warm_up_prints_no_traceback_and_raises_where_the_run_leaves_the_plane(monkeypatch):
    """The 3D twin compiles in a thread at prepare(): a failure there prints no traceback
    (nothing escapes a thread); the call that takes the run into 3D meets it. (The bar's
    N = 12 plans lgvi-planar since the fold-free K, docs/theory.md §15.12: without it, as
    a scene whose modes fold nowhere audible, the filtered twin.)"""
    import threading

    import reissner_audio.schemes.filtered as filtered
    from reissner_audio.schemes.lgvi import LieGroupScheme

    monkeypatch.setattr(filtered, "FOLD_FLOOR_HZ", 0.0)

    escaped = []
    monkeypatch.setattr(threading, "excepthook", lambda args: escaped.append(args.exc_value))

    def broken(self):
        raise RuntimeError("3D momenta broken")

    monkeypatch.setattr(LieGroupScheme, "momenta", broken)  # (lgvi-filtered's too)
    synth = ra.Synth(planar_scene((0.0, 1.0, 0.0)))
    synth.prepare(48_000, 256)
    synth._join_warm_up()
    assert escaped == [] and synth.scheme_name == "lgvi-planar-filtered"  # (lgvi-planar before docs/theory.md §15.9)
    synth.strike(0.41, 1e-3, direction=(0.0, 0.0, 1.0))
    with pytest.raises(RuntimeError, match="3D momenta broken"):  # the free beam's rigid-field refresh
        synth.process(256)
    assert synth.scheme_name == "lgvi-filtered"
