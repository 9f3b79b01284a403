"""The modal scheme (docs/theory.md §5, §7) against closed forms it does not compute itself:
exact stepping of an undamped and a damped oscillator, the leapfrog recursion, the
impulse–momentum law, and sample-by-sample agreement with the nonlinear scheme at
tiny amplitude."""
from __future__ import annotations

import math

import numpy as np
import pytest

import reissner_audio as ra
from reissner_audio.model.beam import LN1000, rest_configuration
from reissner_audio.model.loads import LoadMap
from reissner_audio.schemes.lgvi import LieGroupScheme
from reissner_audio.schemes.modal import ModalScheme

STEEL = ra.Material.steel()
LOSSES = ra.Losses(t60_low_s=2.0, t60_high_s=0.5, freq_low_hz=200.0, freq_high_hz=4000.0)


def bar(n=16, **kw) -> ra.Beam:
    """The reference steel bar: 0.5 m, r = 5 mm, free–free unless told."""
    return ra.Beam(0.5, ra.Section.circle(0.005), STEEL, elements=n, **kw)


def shape(beam: ra.Beam, k: int) -> np.ndarray:
    """Mass-normalised mode ``k`` as an ``(N+1, 6)`` body-velocity field."""
    return ra.linear_model(beam).mode_shapes[:, k].reshape(beam.nodes, 6)


def test_modal_is_registered_and_linear():
    assert ra.get_scheme("modal") is ModalScheme
    assert ModalScheme.nonlinear is False


# ---------------------------------------------------------------- exact time map
# N = 8 keeps the exact map's set-up (one matrix exponential per mode) cheap
CANTILEVER = bar(8, boundary=ra.Boundary("clamped", "free"))  # no rigid-body modes


@pytest.mark.parametrize(
    "which, w_dt", [("first", 0.05), ("first", 5.0), ("middle", 0.731), ("last", 2.0), ("last", 5.0), ("last", 17.3)]
)
def test_exact_map_follows_sin_over_omega_for_any_step(which, w_dt):
    """Unit velocity in one mass-normalised mode: q(t) = sin(ωt)/ω, v(t) = cos(ωt) at
    every step, even at ωΔt = 5 or 17 (far beyond any explicit limit), and the nodes
    move along that mode shape only."""
    beam = CANTILEVER
    lm = ra.linear_model(beam)
    W = lm.angular_frequencies
    k = {"first": 0, "middle": len(W) // 2, "last": len(W) - 1}[which]
    w = W[k]
    dt = w_dt / w
    s = ModalScheme(beam, dt, time_map="exact")
    s.set_velocity(shape(beam, k))
    nodes = np.arange(beam.nodes)
    s.set_recording(nodes)
    n_steps = max(int(60.0 / w_dt), 4)  # about ten periods (60 rad) of mode k
    rec = np.zeros((n_steps, beam.nodes, 13))
    others = np.arange(len(W)) != k
    for n in range(n_steps):
        s.advance(1, rec_out=rec[n : n + 1])
        t = (n + 1) * dt
        assert abs(w * s.qm[k] - math.sin(w * t)) < 1e-12
        assert abs(s.vm[k] - math.cos(w * t)) < 1e-12
        assert np.abs(W[others] * s.qm[others]).max() < 1e-12  # no leak into other modes
    # recorded positions: r0 + φ_v sin(ωt)/ω (straight beam: material = spatial axes)
    _, r0 = rest_configuration(beam)
    t = (np.arange(n_steps) + 1) * dt
    phi = shape(beam, k)
    ref = r0[None] + phi[None, :, 3:] * (np.sin(w * t) / w)[:, None, None]
    assert np.abs(rec[:, :, :3] - ref).max() < 1e-10 * np.abs(phi).max() / w
    # and the recorded body velocity is φ cos(ωt)
    assert np.abs(rec[:, :, 7:] - phi[None] * np.cos(w * t)[:, None, None]).max() < 1e-10 * np.abs(phi).max()


def test_exact_map_is_step_independent():
    """The same time reached with different steps gives the same state (1e-12)."""
    beam = CANTILEVER
    v = shape(beam, 3) + 0.5 * shape(beam, 20) - 0.2 * shape(beam, 40)
    states = []
    for dt, n in [(2e-5, 50), (1e-3, 1), (1e-6, 1000)]:
        s = ModalScheme(beam, dt, time_map="exact")
        s.set_velocity(v)
        s.advance(n)
        states.append(np.concatenate([s.qm * s.omega, s.vm]))
    for st in states[1:]:
        assert np.abs(st - states[0]).max() < 1e-12 * np.abs(states[0]).max()


# ---------------------------------------------------------------------- losses
def test_losses_hit_their_two_t60_targets():
    """rate(ω) = α/2 + ηω²/2 passes through both targets exactly."""
    assert LOSSES.decay_rate(200.0) == pytest.approx(LN1000 / 2.0, rel=1e-13)
    assert LOSSES.decay_rate(4000.0) == pytest.approx(LN1000 / 0.5, rel=1e-13)
    # quadratic in f (not log-linear in T60): through the two targets,
    # rate(f) = g1 + (g2 − g1)(f² − f1²)/(f2² − f1²)
    g1, g2 = math.log(1000) / 2.0, math.log(1000) / 0.5
    for f in [0.0, 50.0, 1000.0, 2000.0, 10000.0]:
        quad = g1 + (g2 - g1) * (f * f - 200.0**2) / (4000.0**2 - 200.0**2)
        assert LOSSES.decay_rate(f) == pytest.approx(quad, rel=1e-12)
    loglin = LN1000 / math.exp(math.log(2.0) + (math.log(0.5) - math.log(2.0)) * math.log(1000 / 200) / math.log(20))
    assert abs(LOSSES.decay_rate(1000.0) / loglin - 1) > 0.1  # and that is a different model


def _damped_energy(q, v, w, g):
    """½(v² + 2γqv + ω²q²): exactly ∝ e^{−2γt} for q'' + 2γq' + ω²q = 0."""
    return 0.5 * (v * v + 2 * g * q * v + w * w * q * q)


@pytest.mark.parametrize("which", ["audio", "last"])
def test_each_mode_decays_at_its_closed_form_rate(which):
    """Start in several modes of a lossy free bar whose frequencies we do not choose
    (the modes are uncoupled, so each is read off its own coordinate); the measured
    decay of each modal energy over 0.2 s is ``Losses.decay_rate(f_k)`` to 1e-9, the
    implied T60 is the closed form through the two targets, and the trajectory is the
    closed-form damped oscillation."""
    beam = bar(losses=LOSSES)
    lm = ra.linear_model(beam)
    W, F = lm.angular_frequencies, lm.frequencies_hz
    elastic = np.flatnonzero(W > 1.0)
    if which == "audio":  # a rigid mode, the first partial, the partials nearest 4 and 10 kHz
        ks = [0, elastic[0], elastic[np.argmin(abs(F[elastic] - 4000))], elastic[np.argmin(abs(F[elastic] - 10000))]]
        T = 0.2
    else:  # the highest mode, over a shorter time (it would underflow in 0.2 s)
        ks = [len(W) - 1]
        T = 5.0 / LOSSES.decay_rate(F[-1])
    assert W[0] == 0.0
    n = 2000
    s = ModalScheme(beam, T / n, time_map="exact")
    s.set_velocity(sum(shape(beam, k) for k in ks))
    rates = [LOSSES.decay_rate(F[k]) for k in ks]
    e0 = [_damped_energy(s.qm[k], s.vm[k], W[k], g) for k, g in zip(ks, rates)]
    s.advance(n)
    g1, g2 = math.log(1000) / 2.0, math.log(1000) / 0.5
    for k, g, e in zip(ks, rates, e0):
        w = W[k]
        measured = -math.log(_damped_energy(s.qm[k], s.vm[k], w, g) / e) / (2 * T)
        assert measured == pytest.approx(g, rel=1e-9), k
        # implied T60 against the closed form through the two targets (not the code's
        # α, η): rate(f) = g1 + (g2 − g1)(f² − f1²)/(f2² − f1²)
        f = w / (2 * math.pi)
        rate = g1 + (g2 - g1) * (f * f - 200.0**2) / (4000.0**2 - 200.0**2)
        assert LN1000 / measured == pytest.approx(LN1000 / rate, rel=1e-9), k
        if w == 0.0:  # rigid: v' = −2γv, so the velocity decays at 2γ = α (the air drag)
            assert s.vm[k] == pytest.approx(math.exp(-2 * g * T), rel=1e-12)
            assert s.qm[k] == pytest.approx(-math.expm1(-2 * g * T) / (2 * g), rel=1e-12)
        else:  # q = e^{−γT} sin(ω_d T)/ω_d, ω_d = √(ω² − γ²)
            wd = math.sqrt(w * w - g * g)
            q_ref = math.exp(-g * T) * math.sin(wd * T) / wd
            v_ref = math.exp(-g * T) * (math.cos(wd * T) - g * math.sin(wd * T) / wd)
            scale = math.exp(-g * T)
            assert abs(s.qm[k] - q_ref) * w < 1e-9 * scale, k
            assert abs(s.vm[k] - v_ref) < 1e-9 * scale, k
    if which == "audio":  # higher partials die sooner
        assert np.all(np.diff(rates[1:]) > 0)


def test_lossless_modes_keep_their_energy():
    beam = bar(8)
    s = ModalScheme(beam, 1e-5, time_map="exact")
    rng = np.random.default_rng(4)
    s.set_velocity(rng.normal(size=(beam.nodes, 6)))
    e0 = s.diagnostics().energy_j
    s.advance(20_000)
    assert s.diagnostics().energy_j == pytest.approx(e0, rel=1e-11)


# -------------------------------------------------------------- leapfrog time map
@pytest.mark.parametrize("w_dt", [0.1, 1.0, 1.6, 1.99])
@pytest.mark.parametrize("which", ["first", "last"])
def test_leapfrog_map_is_the_explicit_recursion(which, w_dt):
    """q^{n+1} − 2q^n + q^{n−1} = −ω²Δt² q^n from q⁰ = 0, v^{−½} = 1 has the closed form
    q^n = Δt sin(nθ)/sin θ with θ = 2 asin(ωΔt/2): numerical frequency
    (2/Δt) asin(ωΔt/2), not ω."""
    beam = bar()
    lm = ra.linear_model(beam)
    W = lm.angular_frequencies
    k = {"first": int(np.flatnonzero(W > 1.0)[0]), "last": len(W) - 1}[which]
    w = W[k]
    # the largest mode sets the leapfrog limit: scale the step to it
    dt = w_dt / w if which == "last" else w_dt / lm.omega_max
    s = ModalScheme(beam, dt, time_map="leapfrog")
    s.set_velocity(shape(beam, k))
    theta = 2 * math.asin(w * dt / 2)
    amp = dt / math.sin(theta)
    n_chunk, chunks = 50, 20
    # round-off of the recursion grows like n ε / sin θ: 1e-12 at ωΔt ≤ 1.6, 5e-12 at 1.99
    tol = 1e-12 * max(1.0, 1.0 / math.sin(theta))
    for c in range(1, chunks + 1):
        s.advance(n_chunk)
        n = c * n_chunk
        assert abs(s.qm[k] - amp * math.sin(n * theta)) < tol * amp
    # it is not the exact oscillator (except at tiny ωΔt)
    if w * dt > 0.5:
        assert abs(s.qm[k] - math.sin(w * n * dt) / w) > 1e-3 * amp


def test_leapfrog_numerical_frequency_from_a_fit():
    """Count the zero crossings of the highest mode near the limit: their spacing
    gives (2/Δt) asin(ωΔt/2), 32 % above ω at ωΔt = 1.9."""
    beam = bar()
    lm = ra.linear_model(beam)
    k = len(lm.angular_frequencies) - 1
    w = lm.omega_max
    dt = 1.9 / w
    s = ModalScheme(beam, dt, time_map="leapfrog")
    s.set_velocity(shape(beam, k))
    q = np.empty(4000)
    for n in range(len(q)):
        s.advance(1)
        q[n] = s.qm[k]
    # sub-sample zero crossings by linear interpolation
    i = np.flatnonzero(np.sign(q[:-1]) != np.sign(q[1:]))
    z = i - q[i] / (q[i + 1] - q[i])
    half_period = np.polyfit(np.arange(len(z)), z, 1)[0] * dt
    expected = (2 / dt) * math.asin(w * dt / 2)
    assert math.pi / half_period == pytest.approx(expected, rel=1e-6)
    assert expected / w > 1.3


@pytest.mark.parametrize("factor", [1.0000001, 1.5, 10.0])
def test_leapfrog_refuses_a_step_at_or_beyond_two_over_omega_max(factor):
    beam = bar()
    w = ra.linear_model(beam).omega_max
    with pytest.raises(ra.ParameterError) as info:
        ModalScheme(beam, factor * 2.0 / w, time_map="leapfrog")
    assert info.value.field == "dt_s"
    ModalScheme(beam, 0.9999 * 2.0 / w, time_map="leapfrog")


def test_exact_map_takes_a_step_far_beyond_the_leapfrog_limit():
    beam = bar(8)
    s = ModalScheme(beam, 10.0 * 2.0 / ra.linear_model(beam).omega_max, time_map="exact")
    s.set_velocity(np.random.default_rng(5).normal(size=(beam.nodes, 6)))
    e0 = s.diagnostics().energy_j
    s.advance(1000)
    assert s.diagnostics().energy_j == pytest.approx(e0, rel=1e-11)  # round-off only


def test_leapfrog_with_losses_refuses_steps_beyond_the_damped_limit():
    """With explicit damping c = α + ηω² the leapfrog recursion is the same as the
    explicit scheme's, stable only below LieGroupScheme.stability_limit_s."""
    beam = bar(losses=LOSSES)
    w = ra.linear_model(beam).omega_max
    limit = LieGroupScheme.stability_limit_s(beam)
    assert limit < 2 / w
    dt = 0.5 * (limit + 2 / w)
    with pytest.raises(ra.ParameterError):
        ModalScheme(beam, dt, time_map="leapfrog")


# ----------------------------------------------------------------------- impulse
@pytest.mark.parametrize("time_map", ["exact", "leapfrog"])
@pytest.mark.parametrize("position", [0.123, 0.2])
def test_point_impulse_changes_momentum_by_exactly_the_impulse(time_map, position):
    """A point force pulse on the free bar: linear momentum changes by F·ΣsignalΔt and
    the angular momentum about the origin by x × F·ΣsignalΔt (1e-12)."""
    beam = bar()
    dt = 1e-6
    F = np.array([0.3, -2.0, 5.0])
    n_on, n_steps = 8, 10
    pulse = lambda t: np.where(t < (n_on - 0.5) * dt, np.sin(np.pi * (t / dt + 0.5) / n_on) ** 2, 0.0)
    sol = ra.solve(
        beam, n_steps * dt, method="modal", dt_s=dt, loads=[ra.Load(F, position, signal=pulse)], time_map=time_map
    )
    impulse = F * pulse(np.arange(n_steps) * dt).sum() * dt
    dp = sol.momentum[-1] - sol.momentum[0]
    assert np.abs(dp[3:] - impulse).max() < 1e-12 * np.abs(impulse).max()
    dL = np.cross([position, 0.0, 0.0], impulse)
    assert np.abs(dp[:3] - dL).max() < 1e-12 * np.abs(impulse).max() * beam.length_m


def test_held_force_over_one_step_gives_exactly_force_times_step():
    """Exact map, force held over the step: the rigid-body modes gain F Δt (B = Δt),
    whatever the step (here ω_max Δt = 12)."""
    beam = bar(8)
    w = ra.linear_model(beam).omega_max
    dt = 12.0 / w
    s = ModalScheme(beam, dt, time_map="exact")
    F = np.array([1.0, 0.5, -0.25])
    lm_ = LoadMap.empty()
    lm_.add(beam, 0.2, F, 0)
    s.set_loads(lm_)
    s.advance(1, np.array([[1.0]]))
    assert np.abs(s.diagnostics().linear_momentum - F * dt).max() < 1e-12 * np.abs(F).max() * dt


def test_momentum_stays_put_after_the_impulse():
    beam = bar()
    dt = 1e-6
    s = ModalScheme(beam, dt, time_map="exact")
    F = np.array([0.3, -1.0, 2.0])
    lm_ = LoadMap.empty()
    lm_.add(beam, 0.2, F, 0)
    s.set_loads(lm_)
    sig = np.zeros((1, 20_000))
    sig[0, :20] = np.sin(np.pi * (np.arange(20) + 0.5) / 20) ** 2
    s.advance(20_000, sig)
    impulse = F * sig.sum() * dt
    assert np.abs(s.diagnostics().linear_momentum - impulse).max() < 1e-10 * np.abs(impulse).max()


# -------------------------------------------------------- modal vs nonlinear scheme
def _kick(beam: ra.Beam):
    """A smooth transverse velocity of 1e-4 m/s, symmetric about the middle and of zero
    (lumped) mean, so that it carries no momentum: a rigid rotation would add a
    geometric (second-order) axial motion well above the 1e-12 bar."""
    L, w = beam.length_m, beam.node_weights

    def v(s):
        p = np.cos(2 * np.pi * s / L)
        p -= np.sum(w * p) / np.sum(w)
        out = np.zeros((len(s), 6))
        out[:, 5] = 1e-4 * p / np.abs(p).max()
        out[:, 4] = 0.3e-4 * p / np.abs(p).max()
        return out

    return v


def test_modal_leapfrog_matches_lgvi_sample_by_sample_at_tiny_amplitude():
    beam = bar(16)
    dt = 0.8 * LieGroupScheme.stability_limit_s(beam)
    n = 20_000
    _, r0 = rest_configuration(beam)
    rec = [0, 8]
    out = {}
    for method, opt in [("lgvi", {}), ("modal", {"time_map": "leapfrog"}), ("exact", {"time_map": "exact"})]:
        sol = ra.solve(
            beam, n * dt, method="lgvi" if method == "lgvi" else "modal", dt_s=dt,
            initial_velocity=_kick(beam), record_nodes=rec, **opt,
        )  # fmt: skip
        assert sol.records.shape == (n, 2, 13)
        out[method] = sol.records[:, :, :3] - r0[rec]
    a, m = out["lgvi"], out["modal"]
    energy = np.sum(a**2)
    assert np.abs(a).max() > 1e-8  # it moved
    assert np.sum((a - m) ** 2) / energy < 1e-12
    # the transverse motion agrees to round-off; what is left is lgvi's axial
    # (second-order geometric) motion, which the linear model has not
    assert np.sum((a - m)[..., 1:] ** 2) / energy < 1e-15
    # the comparison can tell the time maps apart: the exact map drifts in phase
    # (by (ωΔt)²/24 per radian) far above the bar
    assert np.sum((a - out["exact"]) ** 2) / energy > 1e-10


# ------------------------------------------------------------------ max_freq_hz
def test_max_freq_hz_drops_the_modes_above_it():
    beam = bar()
    lm = ra.linear_model(beam)
    F = lm.frequencies_hz
    f_cut = 5000.0
    s = ModalScheme(beam, 1e-6, time_map="leapfrog", max_freq_hz=f_cut)
    kept = F <= f_cut
    assert 6 < kept.sum() < len(F)
    assert len(s.omega) == kept.sum() and s.shapes.shape == (6 * beam.nodes, kept.sum())
    assert s.omega.max() <= 2 * math.pi * f_cut
    # a mode above the cut is invisible: starting in it, nothing moves
    hi = int(np.flatnonzero(~kept)[0])
    s.set_velocity(shape(beam, hi))
    assert np.abs(s.vm).max() < 1e-10
    s.set_recording(range(beam.nodes))
    rec = np.zeros((100, beam.nodes, 13))
    s.advance(100, rec_out=rec)
    _, r0 = rest_configuration(beam)
    assert np.abs(rec[:, :, :3] - r0[None]).max() < 1e-15
    # a mode below the cut rings as without the cut
    lo = int(np.flatnonzero(kept & (lm.angular_frequencies > 1.0))[-1])
    full = ModalScheme(beam, 1e-6, time_map="leapfrog")
    for sch in (s, full):
        sch.reset()
        sch.set_velocity(shape(beam, lo))
        sch.set_recording([3])
    r_cut, r_full = np.zeros((200, 1, 13)), np.zeros((200, 1, 13))
    s.advance(200, rec_out=r_cut)
    full.advance(200, rec_out=r_full)
    assert np.abs(r_cut - r_full).max() < 1e-12
    # the leapfrog limit follows the kept modes: a step far beyond 2/ω_max is accepted
    dt = 10.0 / lm.omega_max
    ModalScheme(beam, dt, time_map="leapfrog", max_freq_hz=f_cut)
    assert 2 * math.pi * f_cut * dt < 2


def test_a_drag_set_again_takes_the_transitions_it_made_bit_for_bit():
    """``set_extra_drag`` keeps the transitions of each drag it is given (an instrument's
    re-strike sets 0 inside ``process()``: nothing recomputed there); what it takes again
    are the bits a fresh scheme computes for that drag, and a scheme never given a drag
    keeps its own (it is not seeded with them: a first drag of 0 sums its decay in another order)."""
    beam, dt = bar(8, losses=LOSSES), 1e-5
    s = ModalScheme(beam, dt)
    own = s._A.copy()
    for alpha in (3.0, 0.0, 3.0, 0.0):
        s.set_extra_drag(alpha)
        ref = ModalScheme(beam, dt)
        ref.set_extra_drag(alpha)
        assert np.array_equal(s._A, ref._A) and np.array_equal(s._B, ref._B) and np.array_equal(s.decay, ref.decay)
    drag = ModalScheme(beam, dt)
    drag.set_extra_drag(3.0)
    assert not np.array_equal(drag._A, own)  # (a drag does change them)
    assert not ModalScheme(beam, dt)._drags  # (not seeded: a fresh scheme has kept no drag's transitions)
