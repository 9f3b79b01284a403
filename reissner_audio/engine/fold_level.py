"""The predicted level of the stiff modes a step-filtered scheme folds into the audible
band (docs/theory.md §15.12, "Fold only what is heard").

A mode of true ``ω`` above the output Nyquist steps, at ``Δt = 1/(K fs)``, with the phase
``θ``, ``cos θ = 1 − xφ(x)/2``, ``x = (ωΔt)²`` (§15.4), and no decimator removes it when
``θ/Δt`` is below the output Nyquist. Its level is read off the linear model of the scene:
the filter softens the stiffness, not the mass (§15.4: the leapfrog of ``Kφ(Δt²M⁻¹K)``
with the modes of §5 unchanged), so an impulse ``J`` through the excitation's load shape
``b`` gives the mass-normalised mode ``m`` the velocity ``φ_mᵀb J`` whatever the filter,
its displacement ``φ_mᵀb J / ω̃_m`` (``ω̃ = ω√φ``; the leapfrog's orbit ×``1/cos(θ/2)``), the pulse's spectrum ``|P(ω_s)|/J`` at
the frequency ``ω_s = θ/Δt`` the mode sounds at (the sampled force's component there),
read by a pickup's modal weight ``w_m`` times ``ω̃^k`` (``k`` = −1 displacement or strain,
0 velocity, 1 acceleration). The audible partials (``ω`` below the output Nyquist) the
same way; a level is in dB re the loudest partial at that pickup.

Examples
--------
>>> import reissner_audio as ra
>>> from reissner_audio.engine.planner import planar_equivalent
>>> scene = planar_equivalent(ra.load_preset("glockenspiel-bar"))
>>> p = predicted_folds(scene, 1, scheme="lgvi-planar-filtered")
>>> bool(p.loudest_db > FOLD_AUDIBLE_DB)  # K = 1 folds a heard mode
True
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from ..audio.excitation import Hammer, Strike
from ..model.beam import rest_configuration
from ..model.lie import quat_to_matrix
from ..model.linear import linear_model
from ..model.loads import body_frame_wrenches
from ..schemes import PLANAR_TWINS
from ..schemes.filtered import filter_coefficients, filter_gain, numerical_phase, fold_floor_hz
from .rigid import load_rows
from .tuning import pickup_mode_weights

#: A folded mode predicted quieter than this (dB re the loudest partial at every pickup)
#: is not heard: the issue's own inaudibility threshold for hand-offs (issues 10/15).
FOLD_AUDIBLE_DB = -60.0
#: The levels are those of a spectrum over the first this many seconds of the strike
#: (the attack, where the folded modes ring: they decay at their sounding frequency's
#: rate; ``tests/test_folded_modes.py`` measures the same window).
FOLD_HEARD_WINDOW_S = 0.3

_POWER = {0: -1, 1: 0, 2: 1, 3: -1}  # pickup code -> power of ω̃ (displacement, velocity, acceleration, strain)


#: The spectra are taken to ``u = ωT`` of this (beyond: ``∝ u⁻²``, slower than either pulse's tail).
_U_MAX = 64 * math.pi
_U_GRID = np.linspace(0.0, _U_MAX, 1025)


def _strike_shape(u: np.ndarray) -> np.ndarray:
    """``|P(ω)|/J`` of the raised cosine ``(1 − cos 2πt/T)/T``, ``u = ωT``: ``sin y/(y(1 − y²/π²))``, ``y = u/2``."""
    y = 0.5 * u
    with np.errstate(divide="ignore", invalid="ignore"):
        s = np.abs(np.sinc(y / math.pi) / (1.0 - (y / math.pi) ** 2))
    return np.where(np.abs(y - math.pi) < 1e-9, 0.5, s)  # (the removable zero over zero)


@lru_cache(maxsize=16)
def hertz_pulse(exponent: float, samples: int = 2000) -> tuple[float, np.ndarray]:
    """``(s_c, f)``: a mass thrown at a rigid stop through the felt ``F = k δ^p``, in the
    units ``τ = (m/k)^{1/(p+1)} v^{(1−p)/(1+p)}`` (``δ'' = −δ^p``, ``δ'(0) = 1``): the
    contact time ``s_c`` (3.218 at ``p = 1.5``, Johnson's; π at ``p = 1``) and the force
    ``δ^p`` at the midpoints of ``samples`` equal cells of it (energy: ``δ' = √(1 − 2δ^{p+1}/(p+1))``,
    the time to ``δ`` by quadrature of ``1/δ'``)."""
    p = float(exponent)
    d_max = (0.5 * (p + 1.0)) ** (1.0 / (p + 1.0))
    xi = np.sin(np.linspace(0.0, 0.5 * math.pi, 4001)) * d_max  # (dense near the turning point)
    speed = np.sqrt(np.maximum(1.0 - (xi / d_max) ** (p + 1.0), 0.0))
    dt = np.diff(xi) * 2.0 / (speed[1:] + speed[:-1] + 1e-300)
    dt[-1] = 2.0 * (xi[-1] - xi[-2]) / (speed[-2] + 1e-300)  # (the last cell: δ' → 0 as a square root)
    t = np.concatenate([[0.0], np.cumsum(dt)])
    s_c = 2.0 * t[-1]
    mid = (np.arange(samples) + 0.5) * s_c / samples
    f = np.interp(np.minimum(mid, s_c - mid), t, xi) ** p
    return s_c, f / f.sum()


@lru_cache(maxsize=16)
def _envelope(kind: str, exponent: float = 0.0) -> np.ndarray:
    """The non-increasing upper envelope ``max_{u' ≥ u} |P(u')|/J`` of a pulse's spectrum on
    :data:`_U_GRID` (``u = ω × its duration``): a mode at a spectral zero is not counted
    silent (the zeros move with the contact and the window)."""
    if kind == "strike":
        s = _strike_shape(_U_GRID)
    else:
        _, f = hertz_pulse(exponent)
        tt = (np.arange(len(f)) + 0.5) / len(f)
        s = np.abs(np.exp(-1j * np.outer(_U_GRID, tt)) @ f)
    return np.maximum.accumulate(s[::-1])[::-1]


def pulse_spectrum(e, omega_rad_s: np.ndarray) -> np.ndarray | None:
    """``|P(ω)|/J``, the upper envelope (:func:`_envelope`) of an excitation's force pulse
    spectrum: a :class:`Strike`'s raised cosine of ``duration_s``, a :class:`Hammer`'s
    Hertzian pulse against a rigid stop (:func:`hertz_pulse`; the beam's compliance
    lengthens it, so this errs loud). None for the others (a pluck's release, a force
    signal: no pulse spectrum here)."""
    w = np.abs(np.asarray(omega_rad_s, dtype=float))
    if isinstance(e, Strike):
        env, T = _envelope("strike"), e.duration_s
    elif isinstance(e, Hammer):
        s_c, _ = hertz_pulse(e.exponent)
        p = e.exponent
        env = _envelope("hammer", p)
        T = s_c * (e.mass_kg / e.stiffness) ** (1 / (p + 1)) * e.speed_m_s ** ((1 - p) / (1 + p))
    else:
        return None
    u = w * T
    tail = env[-1] * (_U_MAX / np.maximum(u, _U_MAX)) ** 2
    return np.where(u <= _U_MAX, np.interp(u, _U_GRID, env), tail)


_BLACKMAN_HARRIS = (0.35875, -0.48829, 0.14128, -0.01168)  # w(u) = Σ a_n cos 2πnu on [0, 1]


def window_gain(decay_per_s: np.ndarray, window_s: float) -> np.ndarray:
    """A decaying tone's spectral peak in a Blackman–Harris window of ``window_s`` over a
    steady one's: ``∫ w(u) e^{−gu} du / ∫ w`` with ``g = γT``, in closed form
    (``∫₀¹ e^{−gu} cos 2πnu du = g(1 − e^{−g})/(g² + (2πn)²)``)."""
    g = np.maximum(np.asarray(decay_per_s, dtype=float) * window_s, 1e-12)
    tot = sum(a * g * -np.expm1(-g) / (g * g + (2 * math.pi * n) ** 2) for n, a in enumerate(_BLACKMAN_HARRIS))
    return tot / _BLACKMAN_HARRIS[0]


def _impulse_ns(e) -> float:
    """The pulse's impulse (N·s): a hammer's momentum ``m v`` (what it gives on a rigid stop, within 2×)."""
    return e.impulse_ns if isinstance(e, Strike) else e.mass_kg * e.speed_m_s


@dataclass(frozen=True)
class FoldPrediction:
    """The folded modes of a plan and their predicted levels.

    Attributes
    ----------
    true_hz, sounds_hz : ndarray
        The folded modes' true frequency and the frequency they sound at (Hz), those
        above the output Nyquist that sound below ``min(FOLD_FLOOR_HZ, 0.45 fs)``.
    levels_db : ndarray
        ``(pickups, folds)``: each one's level re the loudest partial at that pickup (dB).
    loudest_db : float
        The largest of ``levels_db`` (−inf without a fold).
    """

    true_hz: np.ndarray
    sounds_hz: np.ndarray
    levels_db: np.ndarray
    loudest_db: float


def predicted_folds(scene, oversample: int, sample_rate_hz: float | None = None, filter_beta=None,
                    scheme: str = "lgvi-filtered", window_s: float | None = None, drive=None) -> FoldPrediction | None:
    """The folded modes of ``scene`` stepped ``oversample`` times per sample (module doc);
    ``scheme``: a planar twin reads the in-plane modes (``scene`` already in the x–y
    plane); ``window_s``: the levels of a spectrum over that long (each mode decaying at
    ``γ = α/2 + ηω̃²/2``, the filtered Kelvin–Voigt rate of §15.10, :func:`window_gain`;
    None: at the strike, before any decay). None — the level not predicted — when an
    excitation has no pulse spectrum here (:func:`pulse_spectrum`), there is no excitation
    or pickup, or the mesh is past the dense modes (``DENSE_MAX_ELEMENTS``: the folds are
    the highest modes); ``drive``: :func:`_modal_drive`'s, computed once for many K."""
    fs = scene.render.sample_rate_hz if sample_rate_hz is None else float(sample_rate_hz)
    drive = _modal_drive(scene, scheme) if drive is None else drive
    if drive is None:
        return None
    beam = scene.beam
    w, kicks, W = drive
    dt = 1.0 / (int(oversample) * fs)
    w_tilde, w_sound, orbit = _stepped(w, dt, filter_beta)
    # modal impulse of every excitation: Σ_e |φᵀ b_e| J_e |P_e(ω_s)| (phases ignored: an upper bound)
    force = np.zeros(len(w))
    for e, kick in zip(scene.excitations, kicks):
        spec = pulse_spectrum(e, w_sound)
        if spec is None:
            return None
        force += kick * spec
    decay = None if window_s is None else _decay_per_s(beam, w_tilde)
    return _levels(scene, w, w_tilde, w_sound, W * (force * orbit)[None, :], decay, window_s, fs)


def _stepped(w: np.ndarray, dt: float, filter_beta):
    """``(ω̃, ω_s, orbit)`` of the modes ``w`` at the step ``dt``: the filtered frequency
    ``ω√φ``, the one they sound at (``θ/Δt``) and the leapfrog's orbit ``1/cos(θ/2)``: a kick
    ``J`` from rest swings the half-step velocity (and ``ω̃`` × the displacement) by
    ``J/cos(θ/2)``, not ``J`` (``x₁ = ΔtJ = A sin θ``, ``v = 2A sin(θ/2)/Δt``)."""
    beta, c = filter_coefficients(filter_beta)
    w_sound = numerical_phase(w * dt, beta, c) / dt
    return w * np.sqrt(filter_gain((w * dt) ** 2, beta, c)), w_sound, 1.0 / np.cos(0.5 * w_sound * dt)


def _decay_per_s(beam, w_tilde: np.ndarray) -> np.ndarray:
    """``γ = α/2 + ηω̃²/2``: the filtered Kelvin–Voigt rate of §15.10 (1/s)."""
    alpha, eta = beam.loss_coefficients
    return 0.5 * alpha + 0.5 * eta * w_tilde**2


def _levels(scene, w, w_tilde, w_sound, velocity, decay, window_s, fs) -> FoldPrediction:
    """The folds' levels of modal half-step velocity amplitudes ``velocity`` ``(pickups,
    modes)`` (the pickups' weights in): each pickup's ``ω̃`` power, the window's gain at
    ``decay`` (None: no window), re the loudest partial at that pickup."""
    elastic = w > 1e-6 * max(float(w.max()), 1.0)
    power = np.array([_POWER[p.code] for p in scene.pickups])[:, None]
    with np.errstate(divide="ignore"):
        amp = velocity * np.where(elastic, w_tilde, 1.0)[None, :] ** power
    if window_s is not None:
        amp = amp * window_gain(decay, window_s)[None, :]
    partial = elastic & (w < math.pi * fs)
    fold = elastic & (w >= math.pi * fs) & (w_sound / (2 * math.pi) < fold_floor_hz(fs))
    ref = amp[:, partial].max(axis=1, initial=0.0)[:, None]
    folded = amp[:, fold]
    f_fold = w_sound[fold] / (2 * math.pi)
    if window_s is not None and len(f_fold):  # modes within a bin of each other: one peak, amplitudes added
        folded = folded @ (np.abs(f_fold[:, None] - f_fold[None, :]) <= 1.0 / window_s)
    with np.errstate(divide="ignore"):
        lv = 20.0 * np.log10(folded / np.where(ref > 0, ref, np.inf))
    return FoldPrediction(w[fold] / (2 * math.pi), f_fold, lv,
                          float(lv.max(initial=-math.inf)))  # fmt: skip


def switched_folds(scene, k_high: int, switch_s: float, sample_rate_hz: float | None = None, beta_high=None,
                   beta_low=None, window_s: float = FOLD_HEARD_WINDOW_S, drive=None) -> FoldPrediction | None:
    """The folds of a run of ``scene`` at ``k_high`` steps per sample (filter ``beta_high``)
    handed to one step per sample (``beta_low``) at ``switch_s``, after its excitations
    (docs/theory.md §15.13, "A free beam"): the levels over ``window_s`` from the switch.

    Each mode rings from its excitations at ``k_high``, where no decimator lets a mode above
    the output Nyquist through, decaying at that step's ``γ`` (:func:`_decay_per_s`) from
    each pulse's end; from the switch it sounds at the ``K = 1`` phase and rate with the half-step
    velocity it had (an upper bound: the hand-over keeps the configuration and the velocity,
    and ``ω̃₁ ≤ ω̃_K``, so the orbit's velocity amplitude does not grow), times the ``K = 1``
    orbit. The partials the same way. None where :func:`predicted_folds` is (no pulse spectrum)."""
    fs = scene.render.sample_rate_hz if sample_rate_hz is None else float(sample_rate_hz)
    drive = _modal_drive(scene, "lgvi-filtered") if drive is None else drive
    parts = _switch_parts(scene, k_high, fs, beta_high, beta_low, drive) if drive is not None else None
    return None if parts is None else _switched_levels(scene, parts, switch_s, window_s, fs)


def _switch_parts(scene, k_high, fs, beta_high, beta_low, drive):
    """What :func:`switched_folds` reads that does not depend on the switch's time: each
    excitation's velocity at its end and its decay at ``k_high``, the ``K = 1`` phases and
    orbits; None where an excitation has no pulse spectrum."""
    w, kicks, W = drive
    wt_h, ws_h, orbit_h = _stepped(w, 1.0 / (int(k_high) * fs), beta_high)
    decay_h = _decay_per_s(scene.beam, wt_h)
    w_tilde, w_sound, orbit = _stepped(w, 1.0 / fs, beta_low)
    pulses = []
    for e, kick in zip(scene.excitations, kicks):
        spec = pulse_spectrum(e, ws_h)
        if spec is None:
            return None
        pulses.append((kick * spec * orbit_h, e.end_s))
    return w, W, decay_h, pulses, w_tilde, w_sound, orbit, _decay_per_s(scene.beam, w_tilde)


def _switched_levels(scene, parts, switch_s, window_s, fs) -> FoldPrediction:
    """:func:`switched_folds` at ``switch_s`` from its :func:`_switch_parts`."""
    w, W, decay_h, pulses, w_tilde, w_sound, orbit, decay_low = parts
    velocity = np.zeros(len(w))
    for at_end, end_s in pulses:
        velocity += at_end * np.exp(-decay_h * max(float(switch_s) - end_s, 0.0))
    return _levels(scene, w, w_tilde, w_sound, W * (velocity * orbit)[None, :], decay_low, window_s, fs)


def _modal_drive(scene, scheme: str):
    """What :func:`predicted_folds` reads that does not depend on the step: the modes'
    ``ω``, each excitation's ``|φᵀ b_e| J_e`` and the pickups' ``|weights|``; None without
    an excitation or pickup, with one that has no pulse spectrum here (neither a strike nor
    a hammer, :func:`pulse_spectrum`), or past the dense modes."""
    if not scene.excitations or not scene.pickups or not all(isinstance(e, (Strike, Hammer)) for e in scene.excitations):
        return None
    beam = scene.beam
    lm = linear_model(beam)
    if not lm.dense:
        return None
    w, phi = lm.modes(components=(2, 3, 4) if scheme in PLANAR_TWINS else None)
    q0, _ = rest_configuration(beam)
    kicks = []
    for e in scene.excitations:
        nodes, vec = load_rows(beam, e)
        b = np.zeros((beam.nodes, 6))
        R = np.array([quat_to_matrix(q0[j]) for j in nodes]).reshape(-1, 3, 3)
        np.add.at(b, nodes, body_frame_wrenches(R, vec, np.zeros((len(nodes), 6))))  # body frame, as the shapes
        kicks.append(np.abs(b.ravel() @ phi) * _impulse_ns(e))
    return np.asarray(w), kicks, np.abs(pickup_mode_weights(beam, scene.pickups, phi))


def heard_fold_oversample(scene, oversample: int, k_fold_free: int, sample_rate_hz: float | None = None,
                          filter_beta=None, scheme: str = "lgvi-filtered") -> int:
    """The smallest K from ``oversample`` up to ``k_fold_free`` (the K at which nothing
    folds, :func:`~reissner_audio.schemes.filtered.fold_free_oversample`) whose folded
    modes are all predicted below :data:`FOLD_AUDIBLE_DB`; ``k_fold_free`` where the
    level is not predicted (:func:`predicted_folds` None)."""
    drive = _modal_drive(scene, scheme)  # (the modes and weights: the same at every K)
    for k in range(int(oversample), int(k_fold_free)):
        p = predicted_folds(scene, k, sample_rate_hz, filter_beta, scheme, FOLD_HEARD_WINDOW_S, drive) if drive else None
        if p is None:
            return int(k_fold_free)
        if p.loudest_db < FOLD_AUDIBLE_DB:
            return k
    return max(int(oversample), int(k_fold_free))


def quiet_switch_s(scene, k_high: int, sample_rate_hz: float, beta_high, beta_low, step_s: float,
                   max_s: float = 1.0) -> float | None:
    """The first ``t = end + i·step_s`` (``end`` the scene's last excitation's end, ``t ≤ end +
    max_s``) at which a switch from ``k_high`` to one step per sample folds nothing heard
    (:func:`switched_folds` below :data:`FOLD_AUDIBLE_DB`), or None (never within ``max_s``, or
    not predicted: also without an excitation, when nothing says what a live one will ring)."""
    if not scene.excitations:
        return None
    end = max(e.end_s for e in scene.excitations)
    drive = _modal_drive(scene, "lgvi-filtered")
    parts = _switch_parts(scene, k_high, float(sample_rate_hz), beta_high, beta_low, drive) if drive is not None else None
    if parts is None:
        return None
    for i in range(int(max_s / step_s) + 1):
        if _switched_levels(scene, parts, end + i * step_s, FOLD_HEARD_WINDOW_S, float(sample_rate_hz)).loudest_db < FOLD_AUDIBLE_DB:
            return end + i * step_s
    return None
