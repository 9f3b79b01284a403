"""One note of an instrument over its life: nonlinear while loud, linear after, then free
(docs/theory.md §10, docs/instrument.md).

A :class:`Voice` owns a :class:`~reissner_audio.Synth` of its tuned scene (the
nonlinear scheme, at its oversampling, through the decimator) and the linear model *of
the same discretisation* (the running scene's beam), reduced to the modes below the
decimator's stopband (the output Nyquist fs/2; a hard mallet reaches the transition band
above the passband) and stepped exactly at the output rate (``_voice_kernels``).

State maps (docs/theory.md §10.2), Cayley chart, the one the linear model is defined in:

* nonlinear → linear: ``δ_j = τ⁻¹(H0_j⁻¹ H_j)``, ``δ̇_j = dτ⁻¹_{δ_j} ξ_j``, then
  ``q = Φᵀ M δ``, ``q̇ = Φᵀ M δ̇`` (mass-normalised modes); the scheme's velocity is a
  half step old, so ``q̇`` is moved half a step on by the modal equation.
* linear → nonlinear: ``H_j = H0_j τ(δ_j)``, ``ξ_j = (dτ⁻¹_{δ_j})⁻¹ δ̇_j`` with
  ``δ = Φ q``; the previous strain (Kelvin–Voigt rate) from the state a step earlier;
  the decimator's history and the pickups' previous value from the linear model.

Time alignment (§10.4): the synth's output frame ``m`` carries the beam at time
``m/fs − D/fs + Δt`` (``D`` the decimator's latency, output frames; ``Δt`` one step, the
record after the step). The linear voice's state is kept at the time of the next frame
it writes, so a hand-off steps the modal state back (or on) by ``D/fs − Δt`` exactly.
"""
from __future__ import annotations

import math

import numpy as np

from ..audio.decimate import design_antialias_fir
from ..errors import ParameterError
from ..model.beam import rest_configuration
from ..model._discrete import compute_strains
from ..model.lie import quat_to_matrix
from ..model.linear import linear_model
from ..schemes.modal import exact_transitions
from ._voice_kernels import dcayinv_rows, gain_ramp, linear_voice_advance, modal_history
from .planner import nonlinear_shift_cents
from .rigid import RigidBodyField
from .synth import Synth, _butterworth_highpass
from .tuning import TunedScene, pickup_mode_weights, scaled_excitation

#: The hand-off criterion is checked on this grid of output frames (global clock).
HOP_FRAMES = 128
#: The shift must stay below half the tolerance for this many checks in a row.
HOLD_HOPS = 4
#: A voice is freed this far (dB, energy) below its peak; a mode is zeroed further down.
FREE_DB, FLUSH_DB = 100.0, 130.0

FREE, NONLINEAR, LINEAR = "free", "nonlinear", "linear"
#: Schemes whose linearisation is the leapfrog of docs/theory.md §5.4 (its v a half step old).
LEAPFROG_SCHEMES = ("lgvi", "lgvi-planar", "modal-leapfrog")
#: Schemes whose state is modal already (docs/theory.md §5.3, §5.4).
MODAL_SCHEMES = ("modal", "modal-leapfrog")


def _check_scheme(name: str) -> None:
    if name not in LEAPFROG_SCHEMES + MODAL_SCHEMES:
        raise ParameterError("render.scheme", name,
                             f"a scheme an instrument's voice can hand to its linear model: {sorted(LEAPFROG_SCHEMES + MODAL_SCHEMES)}")  # fmt: skip


def _qmul(a, b):
    """Quaternion products of rows ``a ⊗ b`` (w first)."""
    aw, av, bw, bv = a[:, :1], a[:, 1:], b[:, :1], b[:, 1:]
    return np.hstack([aw * bw - np.sum(av * bv, axis=1, keepdims=True), aw * bv + bw * av + np.cross(av, bv)])


def _cay_rows(x):
    """Cayley map of rows ``x = (ω, v)``: ``(n, 7)`` quaternion and translation (model.lie.cay_s)."""
    w, v = x[:, :3], x[:, 3:]
    ww = np.sum(w * w, axis=1, keepdims=True)
    s = 1.0 / np.sqrt(1.0 + 0.25 * ww)
    c = s * s
    t = c * (v + 0.5 * np.cross(w, v) + 0.25 * w * np.sum(w * v, axis=1, keepdims=True))
    return np.hstack([s, 0.5 * w * s, t])


def _conj(q):
    return q * np.array([1.0, -1.0, -1.0, -1.0])


class Voice:
    """One note: its tuned scene's synth, its linear model and where it is in its life.

    Parameters
    ----------
    tuned : TunedScene
    sample_rate_hz : float
    max_block : int
    tolerance_cents : float
        Hand the voice to the linear model when the estimated amplitude-dependent
        shift has stayed below half of this (docs/theory.md §10.3).
    damper_drag_per_s : float
        Extra drag α (1/s) while released (the damper).
    switching : bool
        False: the voice stays on the nonlinear scheme (the reference of the tests).
    """

    def __init__(self, tuned: TunedScene, sample_rate_hz: float, max_block: int, tolerance_cents: float,
                 damper_drag_per_s: float, switching: bool = True) -> None:  # fmt: skip
        self.tuned = tuned
        if tuned.scene.render.model != "auto":
            _check_scheme(tuned.scene.render.scheme_name)
        self.synth = Synth(tuned.scene)
        self.synth.prepare(sample_rate_hz, max_block)
        self.fs = float(sample_rate_hz)
        self.tolerance_cents = float(tolerance_cents)
        self.damper = float(damper_drag_per_s)
        self.switching = bool(switching)
        syn = self.synth
        self.scene = syn.scene  # the running scene (maybe turned into the plane)
        self.base_excitations = syn.scene.excitations
        beam = self.scene.beam
        lm = linear_model(beam)
        self.dt = syn.dt_s
        w = lm.angular_frequencies
        # every mode the decimator lets through: its stopband starts at fs/2 (≥ 100 dB
        # down above it); the transition band (passband edge to fs/2) at its FIR gain below
        keep = w < math.pi * self.fs
        self.omega = w[keep]
        self.phi = lm.mode_shapes[:, keep]
        self.m_phi = lm.mass_matrix @ self.phi
        alpha, eta = beam.loss_coefficients
        self.gamma = 0.5 * alpha + 0.5 * eta * self.omega**2
        self.gamma_damped = self.gamma + 0.5 * self.damper
        self.omega2 = self.omega**2
        # an explicit scheme's own time map (docs/theory.md §5.4): the voice steps the
        # linearised scheme, K steps per frame, so it keeps the scheme's partials exactly
        self.leapfrog = syn.scheme_name in LEAPFROG_SCHEMES
        self.modal = syn.scheme_name in MODAL_SCHEMES
        _check_scheme(syn.scheme_name)  # a planned one
        self.K = syn.oversample
        self.A = self._transition(self.gamma, self.K)
        self.A_damped = self._transition(self.gamma_damped, self.K)
        self.elastic = self.omega > 1e-6 * max(w.max(), 1.0)
        shapes = self.phi.reshape(beam.nodes, 6, -1)
        self.peak_shape = np.abs(shapes[:, 3:, :]).max(axis=(0, 1))
        # pickups: raw weights (what the decimator is fed) and output weights (its gain)
        W = pickup_mode_weights(beam, self.scene.pickups)[:, keep]
        codes = np.array([p.code for p in self.scene.pickups])[:, None]
        g = self.gamma[None, :]
        self.raw_q = np.where(codes == 0, W, 0.0) + np.where(codes == 2, -self.omega2[None, :] * W, 0.0) + np.where(codes == 3, W, 0.0)
        self.raw_v = np.where(codes == 1, W, 0.0) + np.where(codes == 2, -2 * g * W, 0.0)
        self.vel_w = W  # what a velocity reading is (the pickups' "previous" value)
        # a free beam: the synth takes the rigid-body motion out of its velocity and
        # displacement pickups (engine/rigid.py); the rigid modes are that motion (the
        # mass-orthogonal projection onto them is the rigid field of the momentum)
        rigid = np.isin(codes, (0, 1)) & ~self.elastic[None, :] if RigidBodyField.applies(self.scene) else np.zeros_like(W, bool)
        self.rigid_w = np.where(rigid, W, 0.0)
        self.raw_q = np.where(rigid, 0.0, self.raw_q)
        self.raw_v = np.where(rigid, 0.0, self.raw_v)
        taps = design_antialias_fir(syn.oversample, self.fs)
        self.taps_len = len(taps)
        self.shift_steps = (len(taps) - 1) // 2 - 1  # D/fs − Δt in steps (L odd)
        gain = np.abs(np.exp(-1j * np.outer(self.omega * self.dt, np.arange(len(taps)))) @ taps)
        self.wq = np.ascontiguousarray(self.raw_q * gain)
        self.wv = np.ascontiguousarray(self.raw_v * gain)
        hp = _butterworth_highpass(self.scene.render.highpass_hz, self.fs)
        self.has_hp = hp is not None
        self.hp = np.zeros(5) if hp is None else hp
        self.q0, self.r0 = rest_configuration(beam)
        self.R0 = np.array([quat_to_matrix(x) for x in self.q0])
        self.planar = syn.scheme_name == "lgvi-planar"
        P, M = len(self.scene.pickups), len(self.omega)
        self.qm, self.vm = np.zeros(M), np.zeros(M)
        self.hp_state = np.zeros((P, 2))
        self.level = np.zeros(4)
        self.buf = np.zeros((max_block, P))
        self.mode = FREE
        self.frames_alive = {FREE: 0, NONLINEAR: 0, LINEAR: 0}
        self._compile()
        self.reset()

    def _compile(self) -> None:
        """Run every kernel once (on scratch copies) so that no block compiles."""
        M = len(self.omega)
        q, v, hp = np.zeros(M), np.zeros(M), np.zeros_like(self.hp_state)
        linear_voice_advance(q, v, self.A, self.wq, self.wv, 1, self.buf, self.hp, self.has_hp, hp, self.omega2,
                             np.zeros(4), 1, HOP_FRAMES)  # fmt: skip
        dcayinv_rows(np.zeros((1, 6)), np.empty((1, 6, 6)))
        modal_history(q, v, self.A, self.raw_q, self.raw_v, np.zeros((1, self.raw_q.shape[0])))

    # ------------------------------------------------------------------ life
    def reset(self) -> None:
        self.mode = FREE
        self.synth.reset()
        self.qm[:] = 0.0
        self.vm[:] = 0.0
        self.hp_state[:] = 0.0
        self.peak = 0.0
        self.energy = 0.0
        self.hold = 0
        self.released = False
        self.damper_frames = None  # frames until a linear voice's damper starts
        self.gain, self.gain_step, self.gain_target = 1.0, 0.0, 1.0
        self.excitation_end_s = 0.0

    @property
    def sounding(self) -> bool:
        return self.mode != FREE

    def strike(self, gain: float) -> None:
        """Note-on with the preset's excitations times ``gain``: the voice (re)starts on
        the nonlinear scheme, its state carried over (docs/theory.md §10.2)."""
        ex = [scaled_excitation(e, gain) for e in self.base_excitations]
        syn = self.synth
        if self.mode == FREE:
            syn.reset()
            syn.set_excitations(ex)
        else:
            state = syn.get_state() if self.mode == NONLINEAR else self._nonlinear_state()
            syn.set_excitations(ex)
            n_h = len(syn.scene.hammers)
            state["rigid"][-1] -= int(np.asarray(state["scheme"]["step_count"]))  # onto the restarted clock
            state["scheme"]["step_count"] = np.array(0)
            state["scheme"]["hammer_state"] = np.zeros((n_h, 3))
            state["frames"], state["live"] = 0, []
            syn.set_state(state)
        syn.set_extra_drag(0.0)
        syn.refresh_rigid()  # the rigid field of the carried-over momentum (a no-op from rest)
        self.released = False
        self.damper_frames = None
        self.mode = NONLINEAR
        self.hold = 0
        self.gain_target, self.gain_step = 1.0, abs(self.gain_step)
        loads = [e.end_s for e in syn.scene.loads]
        self.excitation_end_s = max(loads, default=0.0)

    def release(self) -> None:
        """The damper: every mode decays a further 60 dB in the damper's T60."""
        if self.released or self.mode == FREE:
            return
        self.released = True
        if self.mode == NONLINEAR:
            self.synth.set_extra_drag(self.damper)
        else:  # the linear state is shift_steps behind the output: the damper starts that much later
            self.damper_frames, r = divmod(self.shift_steps, self.K)
            self.A_mixed = self._transition(self.gamma_damped, self.K - r) @ self._transition(self.gamma, r)

    def fade_out(self, ramp_frames: int) -> None:
        """Stolen: a linear fade to silence over ``ramp_frames``, then free."""
        self.gain_target = 0.0
        self.gain_step = 1.0 / max(int(ramp_frames), 1)

    # -------------------------------------------------------------- state maps
    def _modal_from_synth(self, exact: bool) -> tuple[np.ndarray, np.ndarray]:
        """Modal ``(q, q̇)`` of the synth's state now (log map; ``exact``: with dτ⁻¹)."""
        st = self.synth.get_state()["scheme"]
        if self.modal:  # the same modes, ascending: ours are the first (the passband's)
            M = len(self.omega)
            return st["qm"][:M].copy(), st["vm"][:M].copy()
        q, r, xi = st["q"], st["r"], st["xi"]
        rel = _qmul(_conj(self.q0), q)
        rel *= np.where(rel[:, :1] < 0, -1.0, 1.0)
        p = np.einsum("jba,jb->ja", self.R0, r - self.r0)  # R0ᵀ (r − r0)
        w = 2.0 * rel[:, 1:] / rel[:, :1]
        delta = np.hstack([w, p - 0.5 * np.cross(w, p)])
        if exact:
            D = np.empty((len(delta), 6, 6))
            dcayinv_rows(delta, D)
            ddelta = np.einsum("jik,jk->ji", D, xi)
        else:
            ddelta = xi
        return self.m_phi.T @ delta.ravel(), self.m_phi.T @ ddelta.ravel()

    def _gamma_now(self) -> np.ndarray:
        return self.gamma_damped if self.released else self.gamma

    def _transition(self, gamma: np.ndarray, n_steps: int) -> np.ndarray:
        """``(M, 2, 2)``: ``n_steps`` (any sign) steps of the linearised scheme."""
        if not self.leapfrog:
            return exact_transitions(self.omega, gamma, n_steps * self.dt)[0]
        dt, w = self.dt, self.omega
        c = 1.0 - 2 * gamma * dt  # v⁺ = c v − Δt ω² q, q⁺ = q + Δt v⁺
        A1 = np.zeros((len(w), 2, 2))
        A1[:, 0, 0], A1[:, 0, 1] = 1.0 - (w * dt) ** 2, dt * c
        A1[:, 1, 0], A1[:, 1, 1] = -w * w * dt, c
        if n_steps < 0:
            A1, n_steps = np.linalg.inv(A1), -n_steps
        return np.linalg.matrix_power(A1, n_steps)

    def _advance_modal(self, qm, vm, n_steps: int) -> tuple[np.ndarray, np.ndarray]:
        A = self._transition(self._gamma_now(), n_steps)
        return A[:, 0, 0] * qm + A[:, 0, 1] * vm, A[:, 1, 0] * qm + A[:, 1, 1] * vm

    def _nonlinear_state(self) -> dict:
        """A synth state (at the synth's time of the next frame) from the linear voice:
        the exp map and the decimator's history from the linear model (module doc)."""
        qm, vm = self._advance_modal(self.qm, self.vm, self.shift_steps)
        g = self._gamma_now()
        beam = self.scene.beam
        n = beam.nodes
        state = self.synth.get_state()
        if self.modal:
            M = len(self.omega)
            for key, x in (("qm", qm), ("vm", vm)):
                state["scheme"][key][:] = 0.0
                state["scheme"][key][:M] = x
        else:
            state["scheme"].update(self._configuration(qm, vm))
        # decimator history: the last L−1 input frames, oldest first (times T − (L−2−j) Δt)
        L = self.taps_len
        hist = np.zeros((L - 1, len(self.scene.pickups)))
        modal_history(qm, vm, self._transition(g, -1), self.raw_q, self.raw_v, hist)
        state["decimator"]["history"] = hist
        state["highpass"] = self.hp_state.copy()
        state["pickup_prev"] = self.vel_w @ vm
        # the rigid part of the pickups (engine/rigid.py): field and displacement removed
        P = len(self.scene.pickups)
        state["rigid"][:P] = self.rigid_w @ vm
        state["rigid"][P : 2 * P] = self.rigid_w @ qm
        state["rigid"][2 * P] = int(np.asarray(state["scheme"]["step_count"]))
        return state

    def _configuration(self, qm: np.ndarray, vm: np.ndarray) -> dict:
        """``q, r, xi, strain_prev`` of the nonlinear scheme from a modal state (the exp
        map, docs/theory.md §10.2); ``vm`` in the scheme's own (half-step) sense."""
        beam = self.scene.beam
        n = beam.nodes

        def config(qmod, vmod):
            delta = (self.phi @ qmod).reshape(n, 6)
            dd = (self.phi @ vmod).reshape(n, 6)
            t = _cay_rows(delta)
            qq = _qmul(self.q0, t[:, :4])
            rr = self.r0 + np.einsum("jab,jb->ja", self.R0, t[:, 4:])
            return delta, dd, qq, rr

        delta, dd, qq, rr = config(qm, vm)
        D = np.empty((n, 6, 6))
        dcayinv_rows(delta, D)
        xi = np.linalg.solve(D, dd[:, :, None])[:, :, 0]
        q_prev, v_prev = self._advance_modal(qm, vm, -1)
        _, _, qp, rp = config(q_prev, v_prev)
        if self.planar:  # in-plane to round-off: make it exactly so
            for a in (qq, qp):
                a[:, 1:3] = 0.0
                a /= np.linalg.norm(a, axis=1, keepdims=True)
            rr[:, 2] = rp[:, 2] = 0.0
            xi[:, [0, 1, 5]] = 0.0
        sp = np.zeros((n - 1, 6))
        compute_strains(qp, rp, beam.strain_map_code, sp)
        return {"q": qq, "r": rr, "xi": xi, "strain_prev": sp}

    def _to_linear(self) -> None:
        qm, vm = self._modal_from_synth(exact=True)
        self.qm[:], self.vm[:] = self._advance_modal(qm, vm, -self.shift_steps)
        self.hp_state[:] = self.synth.get_state()["highpass"]
        self.level[0] = self.peak * 10 ** (-FLUSH_DB / 10)
        self.level[1] = self.peak * 10 ** (-FREE_DB / 10)
        self.mode = LINEAR

    # ----------------------------------------------------------------- process
    def shift_cents(self) -> float:
        """Estimated amplitude-dependent shift (cents) of the current state, as the
        planner estimates a scene's (docs/theory.md §12.2): the largest modal amplitude
        times its mode's largest displacement."""
        qm, vm = self._modal_from_synth(exact=False)
        el = self.elastic
        amp = np.sqrt(qm[el] ** 2 + (vm[el] / self.omega[el]) ** 2) * self.peak_shape[el]
        self.energy = 0.5 * float(np.sum(vm**2 + self.omega2 * qm**2))
        self.peak = max(self.peak, self.energy)
        return nonlinear_shift_cents(self.scene, float(amp.max(initial=0.0)))

    def _check(self) -> None:
        """At a hop boundary: hand a quiet nonlinear voice to the linear model."""
        syn = self.synth
        done = syn.frames_done / self.fs > self.excitation_end_s
        if done and syn.scene.hammers:
            done = bool(np.all(syn.get_state()["scheme"]["hammer_state"][:, 2] == 2))
        shift = self.shift_cents()
        self.hold = self.hold + 1 if (done and shift < 0.5 * self.tolerance_cents) else 0
        if self.hold >= HOLD_HOPS and self.switching:
            self._to_linear()
        elif done and self.energy < self.peak * 10 ** (-FREE_DB / 10):
            self.reset_to_free()  # a voice kept nonlinear is freed all the same

    def process(self, n: int, frame0: int) -> np.ndarray:
        """The next ``n`` frames (``frame0``: the global frame of the first) into
        :attr:`buf`; returns ``buf[:n]``."""
        out = self.buf[:n]
        alive = self.frames_alive
        if self.mode == LINEAR:  # the common case, kept short
            self._linear(out, frame0)
        elif self.mode == FREE:
            out[:] = 0.0
        else:
            done = 0
            while done < n:
                if self.mode != NONLINEAR:  # handed off at the last boundary
                    self._linear(out[done:], frame0 + done)
                    break
                m = min(n - done, HOP_FRAMES - (frame0 + done) % HOP_FRAMES)
                self.synth.process(m, out=out[done : done + m])
                alive[NONLINEAR] += m
                done += m
                if (frame0 + done) % HOP_FRAMES == 0:
                    self._check()
        if self.gain_target != 1.0 or self.gain != 1.0:
            self._apply_gain(out)
        return out

    def _linear(self, out: np.ndarray, frame0: int) -> None:
        n, done = out.shape[0], 0
        while done < n:
            wait = self.damper_frames
            if wait is None:
                A, m = (self.A_damped if self.released else self.A), n - done
            elif wait > 0:
                A, m = self.A, min(n - done, wait)
            else:  # the frame in which the damper starts (docs/instrument.md)
                A, m = self.A_mixed, 1
            k = linear_voice_advance(self.qm, self.vm, A, self.wq, self.wv, m, out[done : done + m], self.hp,
                                     self.has_hp, self.hp_state, self.omega2, self.level, frame0 + done, HOP_FRAMES)  # fmt: skip
            self.energy = self.level[2]
            self.frames_alive[LINEAR] += m if k < 0 else k
            if k >= 0:
                out[done + m :] = 0.0
                self.reset_to_free()
                return
            self.damper_frames = None if wait is None or wait == 0 else wait - m
            done += m

    def _apply_gain(self, out: np.ndarray) -> None:
        self.gain = gain_ramp(out, out.shape[0], self.gain, self.gain_step, self.gain_target)  # frame by frame
        if self.gain == 0.0 and self.gain_target == 0.0:
            self.reset_to_free()

    def reset_to_free(self) -> None:
        alive = self.frames_alive
        self.reset()
        self.frames_alive = alive
