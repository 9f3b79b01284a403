"""The tension-modulated (Kirchhoff–Carrier) voice of a held beam (docs/theory.md §10.6):
its stretching matrix against the continuum, its kernel against the exact Duffing
period, its energy, and its life inside an Instrument against the all-nonlinear voice."""
from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.special

import reissner_audio as ra
from reissner_audio.engine import instrument as instrument_mod
from reissner_audio.engine import kc_voice
from reissner_audio.engine._kc_kernels import kc_steps, kc_voice_advance
from reissner_audio.engine.kc_voice import KCModel, stretching_matrix
from reissner_audio.errors import ParameterError
from reissner_audio.model.linear import linear_model
from reissner_audio.presets import load_preset
from reissner_audio.schemes.modal import exact_transitions
from _schemes import EXPLICIT
from _spectra import assert_inaudible
from reissner_audio.validate.instrument import play

FS = 48_000
NO_SOFTENING = np.zeros((1, 1))  # the kernels' "no geometric softening"


@pytest.fixture(autouse=True)
def _explicit_voices(monkeypatch):
    """The KC voice is the explicit schemes' (a held beam's voice on lgvi-planar-filtered,
    where the planner now puts the strip, hands off straight to the linear model,
    docs/theory.md §15.10): the instruments here plan on those."""
    monkeypatch.setattr(instrument_mod, "LEAPFROG_SCHEMES", EXPLICIT)


def _held_beam(elements=16, tension_n=0.0):
    scene = load_preset("pinned-strip", {"beam.elements": elements, "boundary.tension_n": tension_n})
    return scene.beam


def _bending_g(elements):
    """``G_kk`` of the three lowest bending modes and their off-diagonal block."""
    beam = _held_beam(elements)
    lm = linear_model(beam)
    w, phi = lm.modes(2 * math.pi * 3000.0)
    G = stretching_matrix(beam, phi)
    shapes = phi.reshape(beam.nodes, 6, -1)
    bend = [k for k in range(len(w)) if w[k] > 1 and np.abs(shapes[:, 5, k]).max() > 10 * np.abs(shapes[:, 3, k]).max()]
    sub = G[np.ix_(bend[:3], bend[:3])]
    return np.diag(sub), sub - np.diag(np.diag(sub)), beam


def test_the_stretching_matrix_converges_to_the_continuum_s_on_the_sine_modes():
    """Pinned ends: the modes are sines, ``G_kl = (1/L)∫φ_k'φ_l' dx = δ_kl (kπ)²/(ρA L³)``
    (mass-normalised ``φ_k = √(2/ρAL) sin(kπx/L)``); the discrete ``G`` is diagonal and
    converges to it at second order (N = 16 → 32: the error falls 4×, to below
    (kπ/N)²/8)."""
    err = []
    for n in (16, 32):
        d, off, beam = _bending_g(n)
        rho_a = beam.material.density_kg_m3 * beam.section.area_m2
        exact = (np.arange(1, 4) * math.pi) ** 2 / (rho_a * beam.length_m**3)
        err.append(np.abs(d / exact - 1))
        assert np.abs(off).max() < 1e-6 * d.max()
    assert np.all(err[1] < (np.arange(1, 4) * math.pi / 32) ** 2 / 8)
    assert np.all((3.5 < err[0] / err[1]) & (err[0] / err[1] < 4.5))


def _duffing_hz(omega, beta, a):
    """Exact frequency (Hz) of ``q̈ + ω²q + βq³ = 0`` at amplitude ``a`` (Jacobi elliptic)."""
    w2 = omega**2 + beta * a * a
    m = beta * a * a / (2 * w2)
    return math.pi * math.sqrt(w2) / (2 * scipy.special.ellipk(m)) / (2 * math.pi)


@pytest.mark.parametrize("shift_cents", [5.0, 100.0, 600.0])
def test_one_mode_glides_at_the_exact_duffing_frequency(shift_cents):
    """One mode, lossless: the split step (half kick, exact rotation, half kick) keeps
    the Duffing period of its amplitude within 0.05 cent (its error is O((ωΔt)²))."""
    f0, G11, c = 200.0, 2.0, 3.0e3  # Hz, 1/(kg m), EA L (N m): β = c G²/2
    omega, beta = 2 * math.pi * f0, 0.5 * c * G11**2
    r = 2 ** (shift_cents / 1200) - 1  # first order: 3βa²/(8ω²) = r
    a = math.sqrt(8 * r * omega**2 / (3 * beta))
    A = exact_transitions(np.array([omega]), np.array([0.0]), 1 / FS)[0]
    q, v = np.array([a]), np.array([0.0])
    n = FS // 2
    out = np.zeros((n, 1))
    kc_voice_advance(q, v, A, np.array([0]), np.array([[G11]]), 0.5 * c / FS, 0.5 * c / FS, np.array([[1.0]]), np.array([[0.0]]),
                     n, out, np.zeros(5), False, np.zeros((1, 2)), np.zeros(1), NO_SOFTENING, 0.0, 0.0)  # fmt: skip
    y = out[:, 0]
    # upward zero crossings, linearly interpolated: the period
    i = np.flatnonzero((y[:-1] < 0) & (y[1:] >= 0))
    t = i + y[i] / (y[i] - y[i + 1])
    f = (len(t) - 1) / ((t[-1] - t[0]) / FS)
    exact = _duffing_hz(omega, beta, a)
    assert abs(1200 * math.log2(f / exact)) < 0.05
    assert 1200 * math.log2(exact / f0) > 0.5 * shift_cents  # it does glide (the reference is not the linear pitch)


def test_the_split_step_conserves_the_energy_and_is_reversible():
    """Lossless, three coupled modes, the stretching 9 % of the energy: ``½Σ(v² + ω²q²)
    + c ē²/2`` stays within the splitting's O((ω_max Δt)²) of that share over a second,
    with no drift (symplectic: the last tenth no worse than the first), and stepping
    back undoes stepping on."""
    omega = 2 * math.pi * np.array([100.0, 400.0, 900.0])
    G = np.array([[1.0, 0.2, 0.0], [0.2, 4.0, 0.1], [0.0, 0.1, 9.0]])
    c = 5e8
    A = exact_transitions(omega, np.zeros(3), 1 / FS)[0]
    B = exact_transitions(omega, np.zeros(3), -1 / FS)[0]
    q0, v0 = np.array([0.02, 0.01, 0.004]), np.array([0.0, 3.0, -1.0])

    def energy(q, v):
        e = 0.5 * q @ G @ q
        return 0.5 * np.sum(v**2 + omega**2 * q**2) + 0.5 * c * e * e, 0.5 * c * e * e

    q, v = q0.copy(), v0.copy()
    e0, stretch = energy(q, v)
    assert stretch > 0.05 * e0  # the stretching is not negligible
    idx, g = np.arange(3), np.zeros(3)
    err = []
    for _ in range(480):
        kc_steps(q, v, A, idx, G, 0.5 * c / FS, 0.5 * c / FS, FS // 480, g, NO_SOFTENING, 0.0, 0.0)
        err.append(abs(energy(q, v)[0] / e0 - 1))
    assert max(err) < (omega.max() / FS) ** 2 * stretch / e0
    assert max(err[-48:]) <= 1.5 * max(err[:48])
    kc_steps(q, v, B, idx, G, -0.5 * c / FS, -0.5 * c / FS, FS, g, NO_SOFTENING, 0.0, 0.0)  # 48 000 steps back: round-off only (energy norm)
    assert math.sqrt(np.sum((v - v0) ** 2 + omega**2 * (q - q0) ** 2) / (2 * e0)) < 1e-9


def test_a_free_beam_has_no_tension_modulated_voice():
    inst = ra.Instrument.from_preset("glockenspiel-bar", {"beam.elements": 8}, voices=1, threads=1)
    inst.prepare(FS, 256)
    v = inst.voice(81)
    assert v.kc is None
    with pytest.raises(ParameterError, match="beam.boundary"):
        KCModel(v)


#: a small, fast-decaying pinned strip: nonlinear, then KC, then linear within 0.4 s
STRIP = {"beam.elements": 12, "beam.loss.t60_low_s": 0.4, "beam.loss.t60_high_s": 0.3}
NOTE, VELOCITY = 62, 70


def _strip(**kw):
    inst = ra.Instrument.from_preset("pinned-strip", STRIP, voices=2, threads=kw.pop("threads", 1), **kw)
    inst.prepare(FS, 256)
    return inst


def test_the_kc_hand_offs_are_inaudible_against_the_all_nonlinear_voice():
    """nonlinear → KC → linear against the voice kept nonlinear: every partial below
    5 kHz within the 1-cent tolerance, the difference after the first hand-off below
    −60 dB of the peak, no step at either hand-off larger than the signal's own
    sample-to-sample change."""
    ev = [(0, "note_on", (NOTE, VELOCITY))]
    inst = _strip()
    a = play(inst, FS * 2 // 5, ev, 256)
    b = play(_strip(switching=False), FS * 2 // 5, ev, 256)
    share = inst.voice_time_s()
    assert share["kc"] > 0.02 and share["linear"] > 0.02  # both hand-offs happened, early
    sw = int(round(share["nonlinear"] * FS))
    lin = int(round((share["nonlinear"] + share["kc"]) * FS))
    assert_inaudible(a, b, FS, sw, (sw, lin))


def test_a_re_strike_maps_a_kc_voice_back_onto_the_full_scheme():
    """Struck again while tension-modulated and still gliding (an estimated 59 cents): the
    state goes back (exp map; the KC steps back in time, and the decimator's history
    read off them) onto the nonlinear scheme, which follows the all-nonlinear voice
    (with the history of the linear steps instead: −39 dB)."""
    at = int(0.07 * FS)
    ev = [(0, "note_on", (NOTE, VELOCITY)), (at, "note_on", (NOTE, VELOCITY))]
    inst = _strip()
    play(inst, at, ev[:1], 256)
    assert inst.voice(NOTE).mode == "kc"
    first = inst.voice_time_s()["nonlinear"]
    inst.reset()
    a = play(inst, FS // 4, ev, 256)
    b = play(_strip(switching=False), FS // 4, ev, 256)
    assert inst.voice_time_s()["nonlinear"] > first + 0.02  # it ran nonlinear again (≥ 4 checks: 11 ms)
    peak = np.abs(b).max()
    assert 20 * np.log10(np.abs(a - b).max() / peak) < -60


@pytest.mark.parametrize("threads", [1, 2])
def test_kc_voices_are_bit_identical_whatever_the_blocks_and_threads(threads):
    ev = [(0, "note_on", (NOTE, VELOCITY)), (900, "note_on", (NOTE + 5, 90)), (7000, "note_off", (NOTE,)),
          (9000, "note_on", (NOTE, 60))]  # fmt: skip
    inst = _strip()
    ref = play(inst, 12000, ev, 256)
    assert inst.voice_time_s()["kc"] > 0.05  # the voices did glide on the KC model
    sizes = iter(list(np.random.default_rng(5).integers(0, 300, 400)))
    got = play(_strip(threads=threads), 12000, ev, sizes)
    assert np.array_equal(ref, got)
    assert np.abs(ref).max() > 0


def _zero_crossing_hz(y):
    i = np.flatnonzero((y[:-1] < 0) & (y[1:] >= 0))
    t = i + y[i] / (y[i] - y[i + 1])
    return (len(t) - 1) / ((t[-1] - t[0]) / FS)


@pytest.mark.parametrize("m", [0, pytest.param(1, marks=pytest.mark.xfail(strict=True, reason=(
    "docs/theory.md §10.6: mode 2 at 100 cents, the full scheme 0.0048 cent below the softened Duffing law and the "
    "KC voice 0.0055 above it (0.0068 at N = 64: not the mesh); it passed while the hand-off's velocity was half a "
    "substep's kick off (then +0.0018 and -0.0012)")))])
def test_one_strip_mode_glides_as_the_full_scheme_and_the_softened_duffing_law(m):
    """Lossless (T60 10⁶ s), one sine mode of the pinned strip (D3, N = 32) at an amplitude that
    shifts it by 100 cents, started in the KC chart (docs/theory.md §10.6): the full
    scheme glides at the exact Duffing frequency of ``β = EA L G²/2 − Q_kk`` (the
    stretch less the rotation–curvature and axial-kinetic softening, ``Q_kk = (13/12)
    ω² G_kk``: (13/72)(κh)² of the stretch) within 0.005 cent (mode 1: 0.0038),
    where Kirchhoff–Carrier's ``β = EA L G²/2`` alone is 0.015 cent or more off (mode 1:
    0.021, mode 2: 0.084); the KC voice follows the full scheme within 0.005 cent."""
    inst = ra.Instrument.from_preset("pinned-strip", {"beam.loss.t60_low_s": 1e6, "beam.loss.t60_high_s": 1e6},
                                     voices=1, threads=1)  # fmt: skip
    inst.prepare(FS, 256)
    v = inst.voice(50)
    beam = v.scene.beam
    kc = v.kc
    k, G = int(kc.idx[m]), kc.G[m, 0]
    w = v.omega[k]
    kappa2 = beam.material.density_kg_m3 * beam.section.area_m2 * beam.length_m * G  # (kπ/L)²
    r_g2 = min(beam.section.second_moments_m4) / beam.section.area_m2  # h²/12
    # (the discrete ω² and G against the continuum's: within the mesh's (kπ/N)²)
    assert kc.geo[m, m] / (0.5 * G * G) == pytest.approx(13 / 6 * kappa2 * r_g2, rel=((m + 1) * math.pi / 32) ** 2)
    beta_kc = 0.5 * kc.ea_l * G * G
    beta = beta_kc - kc.geo[m, m] * kc.ea_l
    a = math.sqrt(8 * (2 ** (100 / 1200) - 1) * w * w / (3 * beta_kc))
    hz = {}
    for model in ("full", "kc"):
        v.mode, v.lin_frames, v.switching = "kc", FS, False  # after the preset's strike: free vibration
        v.qm[:], v.vm[:], v.hp_state[:] = 0.0, 0.0, 0.0
        v.qm[k] = a
        if model == "full":
            v.to_nonlinear()
        y = np.concatenate([v.process(256, FS + 256 * i)[:, 0].copy() for i in range(57)])
        hz[model] = _zero_crossing_hz(y[4800:])  # (after the high-pass's start)
    cents = lambda f, g: 1200 * math.log2(f / g)
    assert cents(hz["full"], w / (2 * math.pi)) > 80  # it glides
    assert abs(cents(hz["full"], _duffing_hz(w, beta, a))) < 0.005
    assert abs(cents(hz["full"], _duffing_hz(w, beta_kc, a))) > 0.015
    assert abs(cents(hz["kc"], hz["full"])) < 0.005


def test_the_entry_shift_is_a_preset_key_checked_before_anything_is_built():
    """``[instrument] kc_shift_cents``: 0 … 1200 cents (0: no KC phase), else a
    ParameterError naming the field; the voices enter the KC model at it."""
    from reissner_audio.engine.tuning import InstrumentSettings

    for bad in (-1.0, 1300.0, float("nan"), True):
        with pytest.raises(ParameterError, match="instrument.kc_shift_cents"):
            InstrumentSettings(kc_shift_cents=bad)
    with pytest.raises(ParameterError, match="instrument.kc_shift_cents"):
        ra.Instrument.from_preset("pinned-strip", {**STRIP, "instrument.kc_shift_cents": "loud"})
    assert InstrumentSettings().kc_shift_cents == kc_voice.KC_SHIFT_CENTS
    for shift, expect in ((0.0, None), (50.0, 50.0)):
        inst = ra.Instrument.from_preset("pinned-strip", {**STRIP, "instrument.kc_shift_cents": shift}, voices=1, threads=1)
        inst.prepare(FS, 256)
        kc = inst.voice(NOTE).kc
        assert (kc is None) if expect is None else (kc.shift_cents == expect)


def test_the_softened_damped_step_conserves_or_loses_energy_and_is_reversible():
    """Three coupled modes with the softening ``−c Σ Q q_a² q_b²/4``, the fourth-order
    stretch ``ε̄ = ē − ē²/4`` and the stretch's Kelvin–Voigt damping (docs/theory.md
    §10.6): lossless (η = 0) the energy ``½Σ(v² + ω²q²) + c ε̄²/2 − c Σ Q q_a²q_b²/4``
    stays within the splitting's O((ω_max Δt)²) of the nonlinear share, with η it only
    falls (every 10 ms), and stepping back undoes stepping on in both cases."""
    omega = 2 * math.pi * np.array([100.0, 400.0, 900.0])
    Gd = np.array([[1.0], [4.0], [9.0]])
    c, quart = 5e8, 0.25
    # a few % of the stretch's own quartic coefficients c G_a G_b / 2, pair terms smaller
    Q = 0.05 * 0.5 * (Gd @ Gd.T) * np.array([[1.0, 0.5, 0.2], [0.5, 1.0, 0.3], [0.2, 0.3, 1.0]])
    A = exact_transitions(omega, np.zeros(3), 1 / FS)[0]
    B = exact_transitions(omega, np.zeros(3), -1 / FS)[0]
    q0, v0 = np.array([0.02, 0.01, 0.004]), np.array([0.0, 3.0, -1.0])
    idx, g = np.arange(3), np.zeros(3)

    def energy(q, v):
        e = 0.5 * np.sum(Gd[:, 0] * q * q)
        eps = e - quart * e * e
        nonlinear = 0.5 * c * eps * eps - 0.25 * c * (q * q) @ Q @ (q * q)
        return 0.5 * np.sum(v**2 + omega**2 * q**2) + nonlinear, abs(nonlinear)

    e0, share = energy(q0, v0)
    assert share > 0.05 * e0
    for eta in (0.0, 1e-6):
        q, v = q0.copy(), v0.copy()
        es = [e0]
        for _ in range(100):
            kc_steps(q, v, A, idx, Gd, 0.5 * c / FS, 0.5 * c / FS, FS // 100, g, Q, eta, quart)
            es.append(energy(q, v)[0])
        es = np.array(es)
        if eta == 0.0:
            assert np.abs(es / e0 - 1).max() < (omega.max() / FS) ** 2 * share / e0
        else:
            assert np.all(np.diff(es) < 0) and es[-1] < 0.9 * e0  # (from 710, the stretch 54 of it)
        kc_steps(q, v, B, idx, Gd, -0.5 * c / FS, -0.5 * c / FS, FS, g, Q, eta, quart)
        assert math.sqrt(np.sum((v - v0) ** 2 + omega**2 * (q - q0) ** 2) / (2 * e0)) < 1e-9


@pytest.mark.parametrize("K", [1, 2, 4])
def test_a_leapfrog_voice_s_kicks_keep_its_state_the_full_scheme_s(K):
    """The full scheme kicks at the start of each of its ``K`` leapfrog steps per frame,
    ``v += Δt(−ω²q + f(q)); q += Δt v`` (docs/theory.md §5.4, §10.6); the KC voice's frame
    is one linear transition between two kicks. Shifted by half a substep,
    ``EA L(τ ± Δt)/2``, its ``(q, v)`` is the leapfrog's own: the same at K = 1 to round-off,
    and within a tenth of the symmetric half kicks' error at K = 2, 4 (the velocity off by
    ``Δt f/2``). Reference: the plain leapfrog written out here, one mode of the
    stretching ``f = −c ē G q``, ``ē = G q²/2``, at a 300-cent shift."""
    from reissner_audio.engine._split_kernels import leapfrog_transitions

    f0, G, c = 300.0, 2.0, 3.0e3
    omega = 2 * math.pi * f0
    a = math.sqrt(8 * (2 ** (300 / 1200) - 1) * omega**2 / (3 * 0.5 * c * G * G))
    dt = 1.0 / (FS * K)
    frames = FS // 50
    q, v = a, 0.0
    ref = np.empty(frames)
    for i in range(frames):
        ref[i] = q
        for _ in range(K):
            v += dt * (-omega * omega * q - c * 0.5 * G * q * q * G * q)
            q += dt * v
    A = leapfrog_transitions(np.array([omega]), np.array([0.0]), dt, K)
    err = {}
    for name, kicks in (("shifted", (0.5 * c * (K + 1) * dt, 0.5 * c * (K - 1) * dt)), ("symmetric", (0.5 * c * K * dt,) * 2)):
        out = np.zeros((frames, 1))
        kc_voice_advance(np.array([a]), np.array([0.0]), A, np.array([0]), np.array([[G]]), *kicks, np.array([[1.0]]),
                         np.array([[0.0]]), frames, out, np.zeros(5), False, np.zeros((1, 2)), np.zeros(1), NO_SOFTENING,
                         0.0, 0.0)  # fmt: skip
        err[name] = np.abs(out[:, 0] - ref).max() / a
    if K == 1:
        assert err["shifted"] < 1e-12 < err["symmetric"]
    else:
        assert err["shifted"] < 0.1 * err["symmetric"]


@pytest.mark.parametrize("a2_over_a1", [0.0, 1.0, 0.5])
def test_a_held_beam_s_shift_estimate_reads_the_whole_stretch(a2_over_a1):
    """Two sine modes of a pinned Euler–Bernoulli strip, displacement amplitudes ``A₁, A₂``:
    the tension is ``EA/L ∫ ½ w'² dx`` over both, and mode 1's first-order (Kirchhoff–Carrier)
    shift is ``3EA/(32 EI) (A₁² + (8/3) A₂²)`` — the Duffing law ``3βa²/8ω²`` of its own
    amplitude plus the tension mode 2's stretch adds (``2 G₂₂ a₂²`` against ``3 G₁₁ a₁²``,
    ``G_kk ∝ k²``; mode 2's own shift is smaller, ``3EA/(128 EI)(A₁²/3 + 2A₂²)``). The estimate
    read off the largest amplitude alone is 3.7× short at ``A₂ = A₁`` (docs/theory.md §10.6).
    Within 1 %: the preset's N = 32 puts ``G₂₂`` within ``(2π/N)²/8 = 0.5 %`` of the continuum's."""
    inst = ra.Instrument.from_preset("pinned-strip", {"beam.loss.t60_low_s": 0.4, "beam.loss.t60_high_s": 0.3},
                                     voices=1, threads=1)  # fmt: skip
    inst.prepare(FS, 64)
    inst.note_on(NOTE, VELOCITY)
    inst.process(64)
    v = inst.voice(NOTE)
    beam = v.scene.beam
    x = beam.spacing_m * np.arange(beam.nodes)
    sh = v.phi.reshape(beam.nodes, 6, -1)[:, 4:6, :]  # the modes' transverse translations
    modes, w = [], np.zeros((beam.nodes, 2))
    for k in (1, 2):  # the weak bending's sine k: the lowest mode that is one
        s = np.sin(k * math.pi * x / beam.length_m)
        fit = np.abs(np.einsum("n,ncm->cm", s, sh)) / (np.linalg.norm(s) * np.linalg.norm(sh, axis=0)).clip(1e-300)
        m = min((j for j in range(sh.shape[2]) if v.omega[j] > 0 and fit[:, j].max() > 0.999), key=lambda j: v.omega[j])
        modes.append(m)
        w[:, k - 1] = sh[:, int(np.argmax(fit[:, m])), m]
    E = beam.material.young_pa
    EA, EI = E * beam.section.area_m2, E * min(beam.section.second_moments_m4)
    A1 = 0.2 * math.sqrt(12 * EI / EA)  # a fifth of the strip's thickness: a shift of ~75 cents
    A = (A1, a2_over_a1 * A1)
    v.mode = "kc"  # (its shift is read off the modal state itself)
    v.qm[:] = v.vm[:] = 0.0
    for i, (k, a) in enumerate(zip(modes, A)):
        v.qm[k] = a / np.abs(w[:, i]).max()
    closed = 1200 * math.log2(1 + 3 * EA / (32 * EI) * (A[0] ** 2 + 8 / 3 * A[1] ** 2))
    assert v.shift_cents() == pytest.approx(closed, rel=0.01)
