"""The planar scheme "lgvi-planar" against the 3D "lgvi" it specialises: helpers, whole
trajectories at large amplitude, conservation, linear partials, refusals, scene checks."""
from __future__ import annotations

import math

import numpy as np
import pytest

import reissner_audio as ra
from reissner_audio.model import lie
from reissner_audio.studies.analysis import fit_sinusoids
from reissner_audio.audio.excitation import Hammer, Strike
from reissner_audio.model.loads import LoadMap
from reissner_audio.audio.pickup import Pickup
from reissner_audio.engine.scene import RenderSettings, Scene
from reissner_audio.schemes import _lgvi_kernels as k3
from reissner_audio.schemes import _planar_kernels as kp
from reissner_audio.schemes.lgvi import LieGroupScheme
from reissner_audio.schemes.planar import PlanarLieGroupScheme, inplane_modes, inplane_omega_max

STEEL = ra.Material.steel()
SOFT = ra.Material(1200.0, 5e6, 0.45)  # a rubbery bar: large rotations at modest forces


def bar(n=16, material=STEEL, **kw) -> ra.Beam:
    return ra.Beam(0.5, ra.Section.circle(0.005), material, elements=n, **kw)


def rel(a, b) -> float:
    """max |a − b| / max |b|."""
    return float(np.abs(a - b).max() / np.abs(b).max())


# ----------------------------------------------------------------------- (1) helpers


def _planar_args(rng, n):
    """n random planar (twist, wrench) pairs of size up to ~1 (rad, element lengths)."""
    w = rng.uniform(-1.5, 1.5, n)
    v = rng.normal(size=(n, 2))
    m = rng.normal(size=n)
    f = rng.normal(size=(n, 2))
    return w, v, m, f


def test_planar_helpers_equal_the_3d_helpers_on_planar_arguments():
    rng = np.random.default_rng(7)
    for w, v, m, f in zip(*_planar_args(rng, 200)):
        x6 = (0.0, 0.0, w, v[0], v[1], 0.0)
        mu6 = (0.0, 0.0, m, f[0], f[1], 0.0)
        checks = [
            (kp.dcayinvT_p(w, *v, m, *f), np.array(lie.dcayinvT_s(*x6, *mu6))[[2, 3, 4]]),
            (kp.coad_p(w, *v, m, *f), np.array(lie.coad_s(*x6, *mu6))[[2, 3, 4]]),
        ]
        for s in (0, 1):
            checks.append((kp.dcayinvT_pair_p(w, *v, m, *f)[s], np.array(lie.dcayinvT_pair_s(*x6, *mu6)[s])[[2, 3, 4]]))
            checks.append((kp.dexpinvT_pair_p(w, *v, m, *f)[s], np.array(lie.dexpinvT_pair_s(*x6, *mu6)[s])[[2, 3, 4]]))
        c = lie.cay_s(*x6)
        checks.append((kp.cay_p(w, *v), np.array(c)[[0, 3, 4, 5]]))
        qw, qz = c[0], c[3]
        checks.append((kp.cayinv_p(qw, qz, *v), np.array(lie.cayinv_s(qw, 0.0, 0.0, qz, v[0], v[1], 0.0))[[2, 3, 4]]))
        checks.append((kp.logrel_p(qw, qz, *v), np.array(lie.logrel_s(qw, 0.0, 0.0, qz, v[0], v[1], 0.0))[[2, 3, 4]]))
        checks.append((kp.qrot_p(qw, qz, *f), np.array(lie.qrot_s(qw, 0.0, 0.0, qz, f[0], f[1], 0.0))[:2]))
        checks.append((kp.qrotT_p(qw, qz, *f), np.array(lie.qrotT_s(qw, 0.0, 0.0, qz, f[0], f[1], 0.0))[:2]))
        bw, bz = math.cos(m), math.sin(m)
        checks.append((kp.qmul_p(qw, qz, bw, bz), np.array(lie.qmul_s(qw, 0.0, 0.0, qz, bw, 0.0, 0.0, bz))[[0, 3]]))
        checks.append((kp.cayley_solve_p(0.3, w, *v), np.array(k3.cayley_solve_s(0.3, 0.0, 0.0, w, v[0], v[1], 0.0))[:2]))
        # the node solve, free and pinned, at a step where it takes a few iterations
        dt, J2, rhoA = 0.05, 0.7, 1.3
        for pinned in (False, True):
            got = kp.solve_node_p(m, f[0], f[1], dt, J2, 1 / J2, 1 / rhoA, pinned, 8)
            ref = k3.solve_node(
                0.0, 0.0, m, f[0], f[1], 0.0, dt, 1.0, 1.0, J2, 1.0, 1.0, 1 / J2, 1 / rhoA,
                0.0, 0.0, m / J2, pinned, 8,
            )  # fmt: skip
            checks.append((got, np.array(ref)[[2, 3, 4]]))
        for got, ref in checks:
            # the reductions keep every surviving operation of the 3D helpers, in order,
            # so they agree to the last bit; 1e-15 leaves room for nothing else
            np.testing.assert_allclose(np.array(got, float), ref, rtol=1e-15, atol=0)
    # and the 3D helpers do keep exact zeros out of the plane (what makes the reduction exact)
    out = np.array(lie.dcayinvT_s(0.0, 0.0, 0.4, 0.2, -0.3, 0.0, 0.0, 0.0, 1.1, 0.5, 0.7, 0.0))
    assert np.all(out[[0, 1, 5]] == 0.0)


# -------------------------------------------------------------- (2) same trajectories


def _strike(beam, dt, force, position, n_on=200):
    pulse = lambda t: np.where(t < n_on * dt, np.sin(np.pi * t / (n_on * dt)) ** 2, 0.0)
    return [ra.Load(force, position, signal=pulse)]


@pytest.mark.parametrize("left, right, min_bend_deg", [("free", "free", 40), ("clamped", "free", 60), ("pinned", "pinned", 20)])
def test_planar_reproduces_lgvi_at_large_amplitude(left, right, min_bend_deg):
    beam = bar(16, SOFT, boundary=ra.Boundary(left, right))
    dt = LieGroupScheme.default_step_s(beam)
    n = 10_000
    loads = _strike(beam, dt, (0.0, 2.0, 0.0), 0.37)
    nodes = list(range(beam.nodes))
    ref = ra.solve(beam, n * dt, method="lgvi", dt_s=dt, loads=loads, record_nodes=nodes, diagnostics_every=2500)
    got = ra.solve(beam, n * dt, method="lgvi-planar", dt_s=dt, loads=loads, record_nodes=nodes, diagnostics_every=2500)
    a, b = got.records, ref.records
    assert a.shape == b.shape == (n, beam.nodes, 13)
    # large amplitude: the sections turn by tens of degrees relative to node 0
    theta = 2 * np.arctan2(b[:, :, 6], b[:, :, 3])
    assert np.degrees(np.abs(theta - theta[:, :1]).max()) > min_bend_deg
    # positions, quaternions and velocities agree to round-off (in fact bit for bit:
    # a 1e-15 change of the load alone moves the velocities by ~1e-11 here)
    assert rel(a[:, :, 0:3], b[:, :, 0:3]) < 1e-12
    assert rel(a[:, :, 3:7], b[:, :, 3:7]) < 1e-12
    assert rel(a[:, :, 9:10], b[:, :, 9:10]) < 1e-12
    assert rel(a[:, :, 10:12], b[:, :, 10:12]) < 1e-12
    assert np.all(a[:, :, [2, 4, 5, 7, 8, 12]] == 0.0)
    assert rel(got.energy_j, ref.energy_j) < 1e-12
    assert rel(got.momentum, ref.momentum) < 1e-12


def test_planar_reproduces_lgvi_with_losses_exp_strains_moments_and_a_hammer():
    """Everything the kernel does at once: Kelvin–Voigt and drag, exponential strains,
    an in-plane curved rest shape, a distributed moment, an oblique in-plane hammer."""
    beam = ra.Beam(0.5, ra.Section.rectangle(0.012, 0.004), SOFT, elements=12, boundary=ra.Boundary("pinned", "clamped"),
                   losses=ra.Losses(2.0, 0.5), strain_map="exp", curvature_per_m=(0.0, 0.0, 3.0))  # fmt: skip
    dt = 0.9 * LieGroupScheme.default_step_s(beam)
    n = 8000
    pulse = np.sin(np.pi * np.arange(n) / 200) ** 2 * (np.arange(n) < 200)
    out = {}
    for cls in (LieGroupScheme, PlanarLieGroupScheme):
        s = cls(beam, dt)
        lm = LoadMap.empty()
        lm.add(beam, 0.37, (0.3, 1.5, 0.0), 0)
        lm.add(beam, 0.2, (0.0, 0.0, 0.0), 1, width_m=0.1, moment_nm=(0.0, 0.0, 0.02))
        s.set_loads(lm)
        s.set_hammers([Hammer(time_s=50 * dt, position_m=0.1, direction=(0.6, -0.8, 0.0), mass_kg=0.01,
                              speed_m_s=2.0, stiffness=1e5, name="hammer")])  # fmt: skip
        s.set_recording(range(beam.nodes))
        rec = np.zeros((n, beam.nodes, 13))
        s.advance(n, np.vstack([pulse, pulse]), rec)
        out[cls.name] = rec, s.diagnostics(), s.state()
    (a, da, sa), (b, db, sb) = out["lgvi-planar"], out["lgvi"]
    assert rel(a, b) < 1e-12
    assert abs(da.energy_j / db.energy_j - 1) < 1e-12
    for key in ("q", "r", "xi", "strain_prev", "hammer_state"):
        assert rel(sa[key], sb[key]) < 1e-12, key


def test_state_moves_between_the_planar_and_the_3d_scheme():
    beam = bar(8, SOFT, boundary=ra.Boundary("clamped", "free"))
    dt = LieGroupScheme.default_step_s(beam)
    p, s3 = PlanarLieGroupScheme(beam, dt), LieGroupScheme(beam, dt)
    v = np.zeros((beam.nodes, 6))
    v[:, 4] = np.linspace(0, 3.0, beam.nodes)
    v[:, 2] = np.linspace(0, 10.0, beam.nodes)
    p.set_velocity(v)
    p.advance(500)
    snap = p.state()
    s3.set_state(snap)  # a planar state is a 3D state
    p.advance(500)
    s3.advance(500)
    assert rel(p.r, s3.r) < 1e-12 and rel(p.xi, s3.xi) < 1e-12
    p.set_state(s3.state())  # and back
    assert np.array_equal(p.q, s3.q) and p.step_count == s3.step_count == 1000
    s3.advance(10)
    bad = s3.state()
    bad["xi"][3, 5] = 1.0  # out of plane
    with pytest.raises(ra.ParameterError, match="state"):
        p.set_state(bad)


def test_the_synth_renders_a_planar_scene_like_lgvi():
    beam = bar(12)
    exc = [Strike(position_m=0.11, direction=(0.0, 1.0, 0.0), impulse_ns=2e-3, name="strike")]
    pk = [Pickup(0.5, "velocity", (0.0, 1.0, 0.0), name="tip"), Pickup(0.3, "strain", "e2", name="fibre")]
    audio = {}
    for scheme in ("lgvi", "lgvi-planar"):
        scene = Scene(beam, exc, pk, RenderSettings(sample_rate_hz=48_000, duration_s=0.01, scheme=scheme, highpass_hz=0.0))
        synth = ra.Synth(scene)
        synth.prepare(48_000, 256)
        audio[scheme] = synth.process(480).copy()
    assert np.abs(audio["lgvi"]).max() > 0
    assert rel(audio["lgvi-planar"], audio["lgvi"]) < 1e-12


# ------------------------------------------------------------------- (3) conservation


def planar_large_state(beam, seed):
    """A bar bent in the plane through tens of degrees with smooth random in-plane
    velocities (momentum in every in-plane direction)."""
    rng = np.random.default_rng(seed)
    n = beam.nodes
    s = np.linspace(0.0, 1.0, n)
    q = np.zeros((n, 4))
    r = np.zeros((n, 3))
    q[0] = [1, 0, 0, 0]
    for j in range(n - 1):
        k3_ = 2.5 / beam.length_m * (1 + 0.4 * np.sin(3 * s[j]))
        t = lie.cay_s(0.0, 0.0, beam.spacing_m * k3_, beam.spacing_m, 0.0, 0.0)
        q[j + 1] = lie.qmul_s(*q[j], *t[:4])
        r[j + 1] = r[j] + np.array(lie.qrot_s(*q[j], *t[4:]))
    c = rng.normal(size=(3, 3))
    v = np.zeros((n, 6))
    v[:, [2, 3, 4]] = c[0] + np.outer(s, c[1]) + np.outer(s**2, c[2])
    v[:, 2] *= 20.0
    return q, r, v


def test_momentum_is_conserved_at_large_amplitude():
    beam = bar(16)
    s = PlanarLieGroupScheme(beam, PlanarLieGroupScheme.default_step_s(beam))
    q, r, v = planar_large_state(beam, seed=3)
    s.set_configuration(q, r)
    s.set_velocity(v)
    d0 = s.diagnostics()
    assert d0.angular_momentum[:2].tolist() == [0.0, 0.0] and d0.linear_momentum[2] == 0.0
    assert abs(d0.angular_momentum[2]) > 0 and np.all(np.abs(d0.linear_momentum[:2]) > 0)
    turned = []
    for _ in range(10):
        s.advance(1000)
        d = s.diagnostics()
        assert abs(d.angular_momentum[2] - d0.angular_momentum[2]) < 1e-11 * abs(d0.angular_momentum[2])
        assert np.linalg.norm(d.linear_momentum - d0.linear_momentum) < 1e-11 * np.linalg.norm(d0.linear_momentum)
        assert abs(d.energy_j / d0.energy_j - 1) < 0.05  # bounded
        theta = 2 * np.arctan2(s.qp[1], s.qp[0])
        turned.append(np.degrees(np.abs(theta - theta[0]).max()))
    assert max(turned) > 60.0, "the test must bend the bar by tens of degrees"


# ------------------------------------------------------------- (4) linear partials


def test_inplane_modes_are_the_bend3_and_axial_modes_of_the_3d_model():
    beam = bar(16)
    lm = ra.linear_model(beam)
    w, shapes = inplane_modes(beam)
    ref = np.sort(np.concatenate([lm.angular_frequencies[lm.family_indices(f)] for f in ("bend3", "axial")]))
    el = w[w > 1e-6 * w.max()]
    assert len(el) == len(ref)
    np.testing.assert_allclose(el, ref, rtol=1e-9)
    assert np.all(shapes.reshape(beam.nodes, 6, -1)[:, [0, 1, 5]] == 0.0)


@pytest.mark.parametrize("family, index", [("bend3", 0), ("bend3", 1), ("bend3", 3), ("bend3", 5), ("axial", 0), ("axial", 1)])
def test_tiny_amplitude_partials_match_the_3d_linear_model(family, index):
    """Start in one in-plane mode at 0.1 µm: the planar scheme rings at the 3D linear
    model's (leapfrog-warped) frequency of that mode to 1e-4."""
    beam = bar(32)
    lm = ra.linear_model(beam)
    dt = 0.85e-6
    w_ref = lm.modes_of(family)[index] * 2 * math.pi
    w, shapes = inplane_modes(beam)
    k = int(np.argmin(np.abs(w - w_ref)))
    assert abs(w[k] / w_ref - 1) < 1e-9
    phi = shapes[:, k].reshape(beam.nodes, 6)
    v = phi * (1e-7 * w[k] / np.abs(phi[:, 3:]).max())
    n_steps = int(3 * 2 * math.pi / w[k] / dt)
    node = int(np.argmax(np.abs(phi[:, 3:]).max(axis=1)))
    sol = ra.solve(beam, n_steps * dt, method="lgvi-planar", dt_s=dt, initial_velocity=v, record_nodes=[node])
    axis = int(np.argmax(np.abs(phi[node, 3:])))  # 0: axial (x), 1: transverse (y)
    x = sol.records[:, 0, axis] - sol.records[0, 0, axis]
    f_fit, _ = fit_sinusoids(sol.t_s, x, [w[k] / (2 * math.pi)])
    f_leapfrog = 2 / dt * math.asin(w_ref * dt / 2) / (2 * math.pi)
    assert abs(f_fit[0] / f_leapfrog - 1) < 1e-4


# ----------------------------------------------------------------------- stability


def test_inplane_step_limit_and_a_flat_bar_bent_edgewise():
    circle = bar(32)
    assert PlanarLieGroupScheme.stability_limit_s(circle) == pytest.approx(LieGroupScheme.stability_limit_s(circle), rel=1e-9)
    # stiff plane = x–y; with point lumping the out-of-plane shear cut-off ρ k G A/(ρ I)
    # of the thin direction limits the 3D step (segment lumping's ρA h²/12 lowers it)
    flat = ra.Beam(0.5, ra.Section.rectangle(0.03, 0.005), STEEL, elements=32, inertia_lumping="point")
    lim_p, lim_3 = PlanarLieGroupScheme.stability_limit_s(flat), LieGroupScheme.stability_limit_s(flat)
    assert lim_p > 2.5 * lim_3  # the out-of-plane shear cut-off no longer limits the step
    assert inplane_omega_max(flat) * lim_p == pytest.approx(2.0)
    with pytest.raises(ra.ParameterError, match="dt_s"):
        LieGroupScheme(flat, 0.95 * lim_p)
    with pytest.raises(ra.ParameterError, match="in-plane stability limit"):
        PlanarLieGroupScheme(flat, 1.01 * lim_p)
    s = PlanarLieGroupScheme(flat, 0.95 * lim_p)
    v = np.zeros((flat.nodes, 6))
    v[:, [2, 3, 4]] = 1e-3 * np.random.default_rng(5).normal(size=(flat.nodes, 3))
    s.set_velocity(v)
    peaks = []
    for _ in range(20):
        s.advance(1000)
        peaks.append(np.abs(s.xip).max())
    assert max(peaks[-5:]) < 3 * max(peaks[:5])  # bounded
    assert PlanarLieGroupScheme.default_step_s(flat) == pytest.approx(0.8 * lim_p)


def test_blow_up_raises_and_leaves_a_finite_state():
    beam = bar(8)
    s = PlanarLieGroupScheme(beam, 1.2 * PlanarLieGroupScheme.stability_limit_s(beam), check_stability=False)
    v = np.zeros((beam.nodes, 6))
    v[:, [2, 3, 4]] = 1e-3 * np.random.default_rng(3).normal(size=(beam.nodes, 3))
    s.set_velocity(v)
    with pytest.raises(ra.InstabilityError) as info:
        s.advance(100_000)
    assert 0 < info.value.step < 100_000 and 0 <= info.value.node < beam.nodes
    assert all(np.all(np.isfinite(x)) for x in (s.qp, s.rp, s.xip))
    with pytest.raises(ra.InstabilityError):
        s.advance(1)
    s.reset()
    s.advance(10)  # usable again


# ------------------------------------------------------------------ (5) refusals


def test_out_of_plane_input_is_refused():
    beam = bar(8)
    dt = PlanarLieGroupScheme.default_step_s(beam)
    s = PlanarLieGroupScheme(beam, dt)
    for force, moment in (((0.0, 0.0, 1.0), (0.0, 0.0, 0.0)), ((0.0, 1.0, 1e-6), (0.0, 0.0, 0.0)), ((0.0, 1.0, 0.0), (0.1, 0.0, 0.0))):
        lm = LoadMap.empty()
        lm.add(beam, 0.2, force, 0, moment_nm=moment)
        with pytest.raises(ra.ParameterError, match="loads.vec"):
            s.set_loads(lm)
    with pytest.raises(ra.ParameterError, match="loads.vec"):
        ra.solve(beam, 10 * dt, method="lgvi-planar", loads=[ra.Load((0.0, 0.0, 1.0), 0.25)])
    lm = LoadMap.empty()
    lm.add(beam, 0.2, (1.0, 2.0, 1e-14), 0, moment_nm=(0.0, 0.0, 0.5))  # round-off level: accepted
    s.set_loads(lm)
    v = np.zeros((beam.nodes, 6))
    v[:, 4] = 1.0
    s.set_velocity(v)
    for k in (0, 1, 5):
        bad = v.copy()
        bad[3, k] = 1e-6
        with pytest.raises(ra.ParameterError, match="body_velocity"):
            s.set_velocity(bad)
    with pytest.raises(ra.ParameterError, match="body_velocity"):
        s.set_velocity(np.zeros((beam.nodes, 3)))
    q, r = np.tile([1.0, 0.0, 0.0, 0.0], (beam.nodes, 1)), np.zeros((beam.nodes, 3))
    r[:, 0] = np.linspace(0, 0.5, beam.nodes)
    s.set_configuration(q, r)
    qb = q.copy()
    qb[4] = [math.cos(0.1), math.sin(0.1), 0.0, 0.0]  # a twist about x
    with pytest.raises(ra.ParameterError, match="q"):
        s.set_configuration(qb, r)
    rb = r.copy()
    rb[4, 2] = 1e-3
    with pytest.raises(ra.ParameterError, match="r"):
        s.set_configuration(q, rb)
    with pytest.raises(ra.ParameterError, match="hammer.direction"):
        s.set_hammers([Hammer(position_m=0.2, direction=(0.0, 0.0, 1.0), name="hammer")])
    with pytest.raises(ra.ParameterError, match="curvature_per_m"):
        PlanarLieGroupScheme(bar(8, curvature_per_m=(0.0, 1.0, 0.0)), dt)


# ---------------------------------------------------------------- (6) is_planar


@pytest.mark.parametrize(
    "changes, planar, word",
    [
        ({}, True, "straight"),
        ({"curvature_per_m": (0.0, 0.0, 2.0)}, True, "curved in the plane"),
        ({"curvature_per_m": (0.5, 0.0, 0.0)}, False, "curvature_per_m"),
        ({"strike_dir": (0.0, 0.0, 1.0)}, False, "strike.direction"),
        ({"strike_dir": (1.0, 1.0, 0.0)}, True, "x–y plane"),
        ({"pickup_dir": "e3"}, False, "tip.direction"),
        ({"pickup_dir": (0.0, 0.6, 0.8)}, True, "x–y plane"),  # reads the in-plane part
        ({"pickup_dir": (0.0, 0.0, 1.0)}, False, "tip.direction"),  # would read zero
        ({"pickup_dir": "e2"}, True, "x–y plane"),
        ({"pickup_dir": "e1"}, True, "x–y plane"),
        ({"hammer_dir": (0.0, 0.0, -1.0)}, False, "hammer.direction"),
        ({"hammer_dir": (0.0, -1.0, 0.0)}, True, "x–y plane"),
        ({"boundary": ra.Boundary("pinned", "pinned", tension_n=50.0)}, True, "x–y plane"),
    ],
)
def test_is_planar(changes, planar, word):
    kw = {k: changes[k] for k in ("curvature_per_m", "boundary") if k in changes}
    beam = ra.Beam(0.5, ra.Section.rectangle(0.02, 0.004), STEEL, elements=8, **kw)
    exc = [Strike(position_m=0.1, direction=changes.get("strike_dir", (0.0, 1.0, 0.0)), name="strike")]
    if "hammer_dir" in changes:
        exc.append(Hammer(time_s=0.01, position_m=0.3, direction=changes["hammer_dir"], name="hammer"))
    pickups = [Pickup(0.5, "velocity", changes.get("pickup_dir", (0.0, 1.0, 0.0)), name="tip"),
               Pickup(0.25, "strain", "e3", name="fibre")]  # fmt: skip
    scene = Scene(beam, exc, pickups, RenderSettings(duration_s=0.01))
    ok, why = PlanarLieGroupScheme.is_planar(scene)
    assert ok is planar
    assert word in why
    assert ra.get_scheme("lgvi-planar") is PlanarLieGroupScheme and PlanarLieGroupScheme.nonlinear
