"""One note of an instrument over its life: nonlinear while loud, linear after, then free
(docs/theory.md §10, docs/instrument.md); also the life of an auto :class:`~reissner_audio.Synth`
run (which never frees).

A :class:`Voice` drives a prepared :class:`~reissner_audio.Synth` of its scene (the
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

A free beam that turns hands only its elastic part to the linear model, which then
carries the rigid motion (:mod:`.carried`, docs/theory.md §10.5).
"""
from __future__ import annotations

import math

import numpy as np

from ..errors import ParameterError
from ..model.beam import rest_configuration
from ..model.lie import quat_to_matrix
from ..model.linear import linear_model
from ..schemes.modal import exact_transitions
from ..schemes.filtered import filter_gain
from ..schemes.planar_filtered import FILTERED_SCHEMES, IN_PLANE, PLANAR_TWINS
from ..audio._filter_design import highpass_biquad
from ._carried_kernels import (ANCHOR_LEN, A_AFTER, A_BEFORE, AXIS, CENTRE, CHANNELS, OMEGA, POSE_LEN, ROT, S_, decay_sum,
                               carried_block, pose_at, rest_log)  # fmt: skip
from ._voice_kernels import (dcayinv_rows, gain_ramp, hop_mismatch, linear_voice_advance, modal_history, modal_peak_energy,
                             stretch_shift)  # fmt: skip
from ._split_kernels import EST_ENERGY, EST_LEN, EST_OMEGA_B, leapfrog_transitions, spin_shift, split_estimate
from .handoff import FREE, KC, LINEAR, NONLINEAR, HandOff
from .carried import RigidFrame, anchor_array, carries, point_modes
from .kc_voice import KCModel, held, stretch_shift_weights, stretching_matrix, to_physical
from .planner import nonlinear_shift_cents
from .rigid import RigidBodyField, _hat
from .tuning import pickup_mode_weights, scaled_excitation

#: The hand-off criterion is checked on this grid of output frames (global clock).
HOP_FRAMES = 128
#: The shift must stay below half the tolerance for this many checks in a row.
HOLD_HOPS = 4
#: A voice is freed this far (dB, energy) below its peak; a mode is zeroed further down.
FREE_DB, FLUSH_DB = 100.0, 130.0

#: A free beam that will still turn by more than this (rad) hands off with its rigid
#: motion carried (docs/theory.md §10.5); below, the rest frame's error is below 1e-6.
SPIN_RAD = 1e-6
#: Schemes whose linearisation is the leapfrog of docs/theory.md §5.4 (its v a half step old).
#: ``lgvi-planar-filtered``'s is the leapfrog of the filtered stiffness (docs/theory.md §15.10).
LEAPFROG_SCHEMES = ("lgvi", "lgvi-planar", "lgvi-planar-filtered", "modal-leapfrog")
#: Schemes whose state is modal already (docs/theory.md §5.3, §5.4).
MODAL_SCHEMES = ("modal", "modal-leapfrog")


def check_scheme(name: str) -> None:
    """Refuse (``render.scheme``) a scheme a voice cannot hand to its linear model."""
    if name not in LEAPFROG_SCHEMES + MODAL_SCHEMES:
        raise ParameterError("render.scheme", name,
                             f"a scheme an instrument's voice can hand to its linear model: {sorted(LEAPFROG_SCHEMES + MODAL_SCHEMES)}")  # fmt: skip


class Voice(HandOff):
    """One note (or one auto-switching :class:`~reissner_audio.Synth` run): a prepared
    synth of its scene, the linear model of the same discretisation and where it is in
    its life.

    Parameters
    ----------
    synth : Synth
        Prepared, not itself switching (``Synth(scene, switching=False)``), or the
        auto Synth that owns this voice: the voice drives its nonlinear run through
        ``_advance``, ``_run_state``, ``_set_run_state`` and ``_reset_run``.
    tolerance_cents : float
        Hand the voice to the linear model when the estimated amplitude-dependent
        shift has stayed below half of this (docs/theory.md §10.3).
    damper_drag_per_s : float
        Extra drag α (1/s) while released (the damper).
    switching : bool
        False: the voice stays on the nonlinear scheme (the reference of the tests).
    frees : bool
        Free the voice 100 dB below its peak (an instrument's); False keeps it
        sounding, linear, however quiet (a Synth run).
    kc_shift_cents : float, optional
        A held beam's entry shift into the tension-modulated voice (docs/theory.md
        §10.6; default ``kc_voice.KC_SHIFT_CENTS``, 0: no KC phase).
    """

    def __init__(self, synth, tolerance_cents: float, damper_drag_per_s: float, switching: bool = True,
                 frees: bool = True, kc_shift_cents: float | None = None) -> None:  # fmt: skip
        self.synth = synth
        self.frees = bool(frees)
        max_block = synth.max_block
        self.fs = float(synth.sample_rate_hz)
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
        # a step-filtered scheme's linearisation is the leapfrog at ω̃ = ω√φ((ωΔt)²), its
        # Kelvin–Voigt rate filtered too (docs/theory.md §15.4, §15.10); an explicit one's at ω
        sch = syn._scheme
        filtered = syn.scheme_name in FILTERED_SCHEMES
        w_step = w * np.sqrt(filter_gain((w * self.dt) ** 2, sch._beta, sch._c, sch._a)) if filtered else w
        # every mode the decimator lets through: its stopband starts at fs/2 (≥ 100 dB
        # down above it); the transition band (passband edge to fs/2) at its FIR gain below.
        # A filtered mode sounds at its phase per step θ (< π: at K = 1 every mode is heard)
        theta = 2 * np.arcsin(np.minimum(0.5 * w_step * self.dt, 1.0)) if filtered else w * self.dt
        keep = theta < math.pi * self.fs * self.dt if filtered else w < math.pi * self.fs
        self.omega = w[keep]
        self.omega_step = w_step[keep]  # the leapfrog's ω (ω, or ω̃ of a filtered scheme)
        self.phi = lm.mode_shapes[:, keep]
        self.m_phi = lm.mass_matrix @ self.phi
        self.gamma = lm.decay_rates(self.omega_step, self.phi)  # (a string's tension is not damped, §7.2)
        self.gamma_damped = self.gamma + 0.5 * self.damper
        self.omega2 = self.omega_step**2  # (the leapfrog's energy, acceleration)
        # an explicit scheme's own time map (docs/theory.md §5.4): the voice steps the
        # linearised scheme, K steps per frame, so it keeps the scheme's partials exactly
        self.leapfrog = syn.scheme_name in LEAPFROG_SCHEMES
        self.modal = syn.scheme_name in MODAL_SCHEMES
        check_scheme(syn.scheme_name)  # a planned one
        self.K = syn.oversample
        self._kept: dict = {}  # (damped, steps) -> the transitions process() takes (_keep_transitions)
        self.A = self._transition(self.gamma, self.K)
        self.A_damped = self._transition(self.gamma_damped, self.K)
        self.elastic = self.omega > 1e-6 * max(w.max(), 1.0)
        shapes = self.phi.reshape(beam.nodes, 6, -1)
        self.peak_shape = np.abs(shapes[:, 3:, :]).max(axis=(0, 1))
        # a held beam's shift estimate reads its whole stretch, every mode's (docs/theory.md §10.6)
        #: A held beam's stretching matrix of its modes (kc_voice.stretching_matrix; None for a free end).
        self.stretching = stretching_matrix(beam, self.phi) if held(self.scene) else None
        self._stretch = None if self.stretching is None else stretch_shift_weights(beam, self.stretching, self.omega, self.elastic)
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
        # C order whatever W's (F for two or more pickups): one signature of the history kernels
        self.raw_q = np.ascontiguousarray(np.where(rigid, 0.0, self.raw_q))
        self.raw_v = np.ascontiguousarray(np.where(rigid, 0.0, self.raw_v))
        taps = syn._decimator.taps  # (read-only; a voice's scheme never switches its step: check_scheme)
        self.taps_len = len(taps)
        self.shift_steps = (len(taps) - 1) // 2 - 1  # D/fs − Δt in steps (L odd)
        self._prediction_buffers(HOP_FRAMES)  # (a step-filtered scheme's hop check, HandOff._linear_predicts)
        self._keep_transitions()  # what a hand-off, a re-strike or a release in process() needs
        self.A_mixed = self._mixed()
        gain = np.abs(np.exp(-1j * np.outer(theta[keep], np.arange(len(taps)))) @ taps)
        self.wq = np.ascontiguousarray(self.raw_q * gain)
        self.wv = np.ascontiguousarray(self.raw_v * gain)
        hp = highpass_biquad(self.scene.render.highpass_hz, self.fs)
        self.has_hp = hp is not None
        self.hp = np.zeros(5) if hp is None else hp
        self.q0, self.r0 = rest_configuration(beam)
        self.R0 = np.array([quat_to_matrix(x) for x in self.q0])
        self.planar = syn.scheme_name in PLANAR_TWINS
        n = beam.nodes  # the hop check's buffers (_modal_now): it allocates nothing
        self._now = (np.zeros((n, 4)), np.zeros((n, 3)), np.zeros((n, 6)))
        self._delta, self._m_phiT = np.zeros((n, 6)), np.ascontiguousarray(self.m_phi.T)
        self._ddelta, self._D = np.zeros((n, 6)), np.zeros((n, 6, 6))  # (and the hand-off's, _modal_from_synth)
        self._qm_now, self._vm_now = np.zeros(len(self.omega)), np.zeros(len(self.omega))
        P, M = len(self.scene.pickups), len(self.omega)
        self.qm, self.vm = np.zeros(M), np.zeros(M)
        self.hp_state = np.zeros((P, 2))
        self.level = np.zeros(4)
        self.buf = np.zeros((max_block, P))
        # a free beam's linear voice may carry its rigid motion (docs/theory.md §10.5):
        # 6 channels per pickup, the elastic displacement and velocity at its point
        self.frame = RigidFrame(beam) if RigidBodyField.applies(self.scene) and not self.modal else None
        if self.frame is not None:
            self.carries = carries(self.scene.pickups)
            pt = point_modes(beam, self.scene.pickups, self.phi, self.R0)
            C = CHANNELS
            cq, cv = np.zeros((C * P, M)), np.zeros((C * P, M))
            for p, pk in enumerate(self.scene.pickups):
                if pk.quantity == "strain":
                    cq[C * p] = W[p]
                else:  # displacement, velocity, rotation at the point
                    cq[C * p : C * p + 3], cv[C * p + 3 : C * p + 6], cq[C * p + 6 : C * p + 9] = pt[p, 3:], pt[p, 3:], pt[p, :3]
            self.raw_qc, self.raw_vc = cq, cv
            # the Coriolis coupling of the modes in the turning frame, per unit ω along x, y, z
            # (translational inertia: −2m Ω × v at each node, docs/theory.md §10.5)
            mass = beam.node_mass_matrices()[:, 3, 3]
            tr = shapes[:, 3:, :]
            hats = np.array([[_hat(self.R0[j].T[:, a]) for a in range(3)] for j in range(beam.nodes)])  # (n, 3, 3, 3)
            self.coriolis = 2.0 * np.einsum("j,jci,jacd,jdk->aik", mass, tr, hats, tr)
            # the hop check's buffers (_split_now, _split_kernels): it allocates nothing
            el = self.elastic
            self._coriolis_el, self._w2_el = np.ascontiguousarray(self.coriolis[:, el][:, :, el]), self.omega[el] ** 2  # (physical)
            self._G_el, self._est, self._G7 = np.zeros((int(el.sum()),) * 2), np.zeros(EST_LEN), np.zeros(7)
            self._rigid_modes = np.flatnonzero(~el)
            self._inv_inertia_c = np.linalg.inv(self.frame.inertia_c)
            self.wq_c, self.wv_c = np.ascontiguousarray(cq * gain), np.ascontiguousarray(cv * gain)
            self.R0p = np.zeros((P, 3, 3))
            self.axis = np.zeros(P, np.int64)
            self.u = np.zeros((P, 3))
            for p, pk in enumerate(self.scene.pickups):
                j, t = beam.node_index(pk.position_m)
                qa, qb = self.q0[j], self.q0[j + 1]
                qi = (1 - t) * qa + t * (1.0 if qa @ qb >= 0 else -1.0) * qb
                self.R0p[p] = quat_to_matrix(qi / np.linalg.norm(qi))
                self.axis[p], d = pk.axis_vector()
                self.u[p] = self.R0p[p][:, self.axis[p]] if self.axis[p] >= 0 else d
            self.xp = np.array([(1 - t) * self.r0[j] + t * self.r0[j + 1]
                                for j, t in (beam.node_index(pk.position_m) for pk in self.scene.pickups)])  # fmt: skip
            self.codes = np.ascontiguousarray(codes[:, 0], dtype=np.int64)
            self._carried_channels()
            self.comp = np.zeros((C * P, max_block))  # channel-major (frames inner); rows not in chan stay 0
            self.comp_hist = np.zeros((self.taps_len - 1, C * P))
            self.anchor, self.cref, self.cref_decay = np.zeros(ANCHOR_LEN), np.zeros(2 * P + 1), np.zeros(2)
            self.rot, self.cidx = np.zeros((3, 3)), np.zeros(M, np.int64)
            self.cscratch, self.pose = np.zeros((2 * M + 5, max(max_block, M))), np.zeros((POSE_LEN, max_block))
        self.mode = FREE
        self.frames_alive = {FREE: 0, NONLINEAR: 0, KC: 0, LINEAR: 0}
        # a held beam glides on its tension modulation (docs/theory.md §10.6; on a step-filtered
        # scheme too: its tension passes the filter, §15.10)
        kc_on = self.switching and held(self.scene) and not self.modal and kc_shift_cents != 0.0
        self._restart_buffers()  # (before the KC model: its history steps in their scratch)
        self.kc = KCModel(self, kc_shift_cents) if kc_on else None
        self._compile()
        self.reset()

    def _carried_channels(self) -> None:
        """The elastic channels a carried voice's pickups read (docs/instrument.md,
        "Speed"): strain, the displacement, the velocity of a velocity pickup, the
        section's rotation of a material-axis one; each a sum over the modes of ``q``
        (``chan_v`` False) or ``v``; a channel whose weights are all 0 is left out (it is 0)."""
        C, chan, rows, on_v = CHANNELS, [], [], []
        for p, code in enumerate(self.codes):
            c = C * p
            used = [(c, False)] if code == 3 else [(c + i, False) for i in range(3)]
            if code == 1:
                used += [(c + 3 + i, True) for i in range(3)]
            if code != 3 and self.axis[p] >= 0:
                used += [(c + 6 + i, False) for i in range(3)]
            for ch, by_v in used:
                w = (self.wv_c if by_v else self.wq_c)[ch]
                if np.any(w != 0.0):
                    chan.append(ch), rows.append(w), on_v.append(by_v)
        M = len(self.omega)
        self.chan = np.array(chan, np.int64)
        self.chan_w = np.ascontiguousarray(np.reshape(rows, (len(chan), M)))
        self.chan_v = np.array(on_v, np.bool_)

    def _compile(self) -> None:
        """Run every kernel once (on scratch copies) so that no block compiles."""
        M = len(self.omega)
        q, v, hp = np.zeros(M), np.zeros(M), np.zeros_like(self.hp_state)
        linear_voice_advance(q, v, self.A, self.wq, self.wv, 1, self.buf, self.hp, self.has_hp, hp, self.omega2,
                             np.zeros(4), 1, HOP_FRAMES)  # fmt: skip
        dcayinv_rows(np.zeros((1, 6)), np.empty((1, 6, 6)))
        rest_log(self.q0, self.r0, self.q0, self.r0, self._delta)  # the hop check's (and the KC chart's, below)
        to_physical(self.q0, self.r0, np.zeros((len(self.q0), 6)), self.r0, self.R0, self._delta, self._ddelta)
        modal_peak_energy(q, v, self.omega, self.omega2, self.peak_shape, self.elastic)
        stretch_shift(q, v, self.omega, q, q)
        if self.modal and self.damper > 0.0:  # the modal scheme keeps the damper's transitions (a release, a re-strike)
            self.synth._scheme.set_extra_drag(self.damper)
            self.synth._scheme.set_extra_drag(0.0)
        hop_mismatch(q, v, np.zeros((2, M)), self.A, self._pred_w, np.zeros(2))
        modal_history(q, v, self.A, self.raw_q, self.raw_v, np.zeros((1, self.raw_q.shape[0])), *self._hist_ab)
        if self.frame is not None:
            anchor = np.zeros(ANCHOR_LEN)
            anchor[AXIS + 2] = 1.0
            carried_block(q, v, self.A, self.chan, self.chan_w, self.chan_v, 1, self.comp, self.buf, 0, self.K, anchor,
                          self.cref.copy(), self.cref_decay, self.u, self.axis, self.R0p, self.xp, self.frame.c0, self.codes,
                          self.dt, self.omega2, np.zeros(4), 0.0, 0.0, True, 1, HOP_FRAMES, self.hp, self.has_hp, hp,
                          self.cscratch, self.cidx, self.pose)  # fmt: skip
            self._carried_history(anchor, self.cref.copy(), np.zeros((1, len(self.codes))))
            decay_sum(np.float64(0.0), 0.0, 0.0), pose_at(0.0, anchor, np.zeros((3, 3)))  # a release's re-anchoring
            self._split_now()  # the hop check's, and the hand-off's split
            spin_shift(self._est[EST_OMEGA_B:], self._coriolis_el, self._w2_el, self._G_el)
            self.frame.split(self.q0, self.r0, np.zeros((len(self.q0), 6)), into=self._split_scratch)

    # ------------------------------------------------------------------ life
    def reset(self) -> None:
        self.synth._reset_run()
        self._clear()

    def _clear(self) -> None:
        """The voice's own state cleared (free); its synth as it is."""
        self.mode = FREE
        self.qm[:] = 0.0
        self.vm[:] = 0.0
        self.hp_state[:] = 0.0
        self.peak = 0.0
        self.energy = 0.0
        self.hold = 0
        self.pred_valid = False  # (the linear prediction's, HandOff._linear_predicts)
        self.pred_peak[0] = 0.0
        self.released = False
        self.damper_frames = None  # frames until a linear voice's damper starts
        self.gain, self.gain_step, self.gain_target = 1.0, 0.0, 1.0
        self.excitation_end_s = 0.0
        self.carried = False  # a linear voice carrying the rigid motion (§10.5)
        self.lin_frames = 0  # the synth's frame clock of a linear voice's next frame
        self.rigid_energy = 0.0  # J, at the anchor

    @property
    def sounding(self) -> bool:
        return self.mode != FREE

    def plan_strike(self, gain: float) -> tuple:
        """What :meth:`strike` at ``gain`` needs made beforehand (at the note-on event): the
        scaled excitations, their load rows and the scene with them (``Synth.plan_excitations``)."""
        ex = [scaled_excitation(e, gain) for e in self.base_excitations]
        return ex, self.synth.plan_excitations(ex)

    def strike(self, gain: float, plan: tuple | None = None) -> None:
        """Note-on with the preset's excitations times ``gain`` (``plan``: its
        :meth:`plan_strike`, made at the event): the voice (re)starts on the nonlinear
        scheme, its state carried over (docs/theory.md §10.2)."""
        ex, planned = self.plan_strike(gain) if plan is None else plan
        syn = self.synth
        if self.mode == FREE:
            syn._reset_run()
            syn.set_excitations(ex, planned)
        elif self._restarts_in_place():  # a linear voice mapped back without copies (allocates nothing)
            syn.set_excitations(ex, planned)
            self._restart_in_place()
        else:
            state = syn._run_state() if self.mode == NONLINEAR else self._nonlinear_state()
            syn.set_excitations(ex, planned)
            n_h = len(syn.scene.hammers)
            state["rigid"][-1] -= int(np.asarray(state["scheme"]["step_count"]))  # onto the restarted clock
            state["scheme"]["step_count"] = np.array(0)
            state["scheme"]["hammer_state"] = np.zeros((n_h, 3))
            state["frames"], state["live"] = 0, []
            syn._set_run_state(state)
        self.carried = False
        syn.set_extra_drag(0.0)
        syn.refresh_rigid()  # the rigid field of the carried-over momentum (a no-op from rest)
        self.released = False
        self.damper_frames = None
        self.mode = NONLINEAR
        self.hold = 0
        self.pred_valid = False
        self.gain_target, self.gain_step = 1.0, abs(self.gain_step)
        loads = [e.end_s for e in syn.scene.loads]
        self.excitation_end_s = max(loads, default=0.0)

    def release(self) -> None:
        """The damper: every mode decays a further 60 dB in the damper's T60."""
        if self.released or self.mode == FREE:
            return
        self.released = True
        self.pred_valid = False  # (a hop with the damper's start in it is not predicted)
        if self.mode == NONLINEAR:
            self.synth.set_extra_drag(self.damper)
        else:
            if self.shift_steps < 0 and self.mode == LINEAR:  # no decimator (K = 1): the state is a step ahead of the
                self._apply(self.A_release, self.qm, self.vm, self._rs_modal[:2] + self._rs_modal[4:])  # output: redone damped
                self.qm[:], self.vm[:] = self._rs_modal[:2]  # (before: a damper_frames of -1 stepped it a frame per call)
            else:  # the linear state is shift_steps behind the output: the damper starts that much later
                self.damper_frames = self.shift_steps // self.K  # (A_mixed: made with the damper, set_drag)
            if self.carried:  # so does the rigid motion's (and the removed field's) faster decay
                self._reanchor(self.lin_frames * self.K, self._drag_now() * self.dt)

    def _drag_now(self) -> float:
        """The air drag α (1/s) acting now: the beam's, plus the damper's once released."""
        return self.scene.beam.loss_coefficients[0] + (self.damper if self.released else 0.0)

    def _reanchor(self, step: int, decay_per_step: float) -> None:
        """Move the carried rigid motion and the removed field to ``step``; a new decay
        from there on (the damper)."""
        a = self.anchor
        e = decay_sum(step - a[S_], a[A_BEFORE], a[A_AFTER])[0]
        w, *centre_velocity = pose_at(float(step), a, self.rot)
        a[S_], a[A_BEFORE], a[A_AFTER], a[OMEGA] = step, a[A_AFTER], decay_per_step, w
        a[CENTRE : CENTRE + 6] = centre_velocity
        a[ROT:] = self.rot.ravel()
        self.rigid_energy *= e * e
        self.cref[:] = self._ref_at(step)
        self.cref_decay[:] = self.cref_decay[1], decay_per_step

    def _ref_at(self, step: int, out: np.ndarray | None = None) -> np.ndarray:
        """The removed rigid field ``(v, d, s)`` moved to ``step`` (``RigidBodyField.rebase``); ``out``: into it."""
        P = len(self.scene.pickups)
        ref = self.cref.copy() if out is None else out
        if out is not None:
            ref[:] = self.cref
        er, sr = decay_sum(step - ref[2 * P], self.cref_decay[0], self.cref_decay[1])
        ref[P : 2 * P] += self.dt * sr * ref[:P]
        ref[:P] *= er
        ref[2 * P] = step
        return ref

    def _mixed(self) -> np.ndarray:
        """The transition of the frame in which a linear voice's damper starts; and
        (``A_release``) a voice a step ahead of its output's (``shift_steps`` −1) step redone damped."""
        r, s = self.shift_steps % self.K, self.shift_steps
        self.A_release = self._transition(self.gamma_damped, -s) @ self._transition(self.gamma, s) if s < 0 else None
        return self._transition(self.gamma_damped, self.K - r) @ self._transition(self.gamma, r)

    # ------------------------------------------------- a Synth's own run (auto)
    def start(self) -> None:
        """Begin the nonlinear run of the synth's own scene as it is (an auto Synth's
        reset: its excitations, no strike)."""
        self.mode = NONLINEAR
        self.hold = 0
        self.pred_valid = False

    def to_nonlinear(self) -> None:
        """Map a linear run back onto the nonlinear scheme at the synth's next frame (an
        auto Synth before a live event or a state change; docs/instrument.md)."""
        if self.mode not in (LINEAR, KC):
            return
        if self.mode == LINEAR and self._restarts_in_place():  # (allocates nothing: a queued strike inside process())
            self._restart_in_place(self.lin_frames)
            self.synth._take_soon()
        else:
            self.synth._set_run_state(self._nonlinear_state())
        self.mode = NONLINEAR
        self.hold = 0
        self.pred_valid = False
        self.carried = False
        self.damper_frames = None

    def process_run(self, n_frames: int, out: np.ndarray) -> None:
        """``n_frames`` of an auto Synth's run into ``out`` (blocks of its ``max_block``);
        a queued live strike maps a linear run back at the frame it starts in (a fixed
        frame: the output does not depend on the blocks)."""
        syn, done = self.synth, 0
        while done < n_frames:
            m = min(syn.max_block, n_frames - done)
            if self.mode != NONLINEAR and syn._pending:
                due = math.floor(syn._pending[0][0] * syn.sample_rate_hz) - syn._out_frames
                if due <= 0:
                    self.to_nonlinear()
                else:
                    m = min(m, due)
            out[done : done + m] = self.process(m, syn._out_frames)
            syn._out_frames += m
            done += m

    def set_drag(self, alpha_per_s: float) -> None:
        """An auto Synth's extra drag (1/s) from now on, on a nonlinear run: the linear
        voice it may hand off to decays with it too."""
        self.damper = float(alpha_per_s)
        self.gamma_damped = self.gamma + 0.5 * self.damper
        self._keep_transitions(damped_only=True)  # (first: they are of the new losses)
        self.A_damped = self._transition(self.gamma_damped, self.K)
        self.A_mixed = self._mixed()
        self.released = self.damper > 0.0

    #: What :meth:`get_state` snapshots (an auto Synth's ``get_state()["voice"]``).
    STATE = ("mode", "qm", "vm", "hp_state", "level", "peak", "energy", "hold", "released", "damper_frames", "damper",
             "carried", "lin_frames", "rigid_energy", "anchor", "cref", "cref_decay", "frames_alive", "pred", "pred_valid",
             "pred_peak")  # fmt: skip

    def get_state(self) -> dict:
        """The voice's own state (copies)."""
        out = {}
        for k in self.STATE:
            x = getattr(self, k, None)
            out[k] = x.copy() if isinstance(x, (np.ndarray, dict)) else x
        return out

    def check_state(self, state, field: str = "state.voice") -> None:
        """Refuse (``ParameterError`` naming the key) a voice state :meth:`set_state`
        could not restore; changes nothing."""
        if not isinstance(state, dict) or sorted(state) != sorted(self.STATE):
            raise ParameterError(field, type(state).__name__, f"a dict with the keys {list(self.STATE)} (from get_state)")
        if state["mode"] not in (NONLINEAR, KC, LINEAR) or (state["mode"] == KC and self.kc is None):
            raise ParameterError(f"{field}.mode", state["mode"], f"{NONLINEAR!r}, {LINEAR!r}" + (f" or {KC!r}" if self.kc else ""))
        for k in ("qm", "vm", "hp_state", "level", "anchor", "cref", "cref_decay", "pred", "pred_peak"):
            ref = getattr(self, k, None)
            if ref is None:
                continue
            a = state[k]
            if not isinstance(a, np.ndarray) or a.shape != ref.shape or not np.all(np.isfinite(a)):
                raise ParameterError(f"{field}.{k}", getattr(a, "shape", type(a).__name__), f"finite floats of shape {ref.shape}")

    def set_state(self, state: dict) -> None:
        """Restore :meth:`get_state` (checked first by the caller: :meth:`check_state`)."""
        for k in self.STATE:
            x = state[k]
            if isinstance(x, np.ndarray) and getattr(self, k, None) is not None:
                getattr(self, k)[:] = x
            elif isinstance(x, (np.ndarray, dict)):
                setattr(self, k, x.copy())
            else:
                setattr(self, k, x)
        self.set_drag(self.damper)
        self.released = bool(state["released"])
        if self.damper_frames is not None:
            self.A_mixed = self._mixed()

    def fade_out(self, ramp_frames: int) -> None:
        """Stolen: a linear fade to silence over ``ramp_frames``, then free."""
        self.gain_target = 0.0
        self.gain_step = 1.0 / max(int(ramp_frames), 1)

    # -------------------------------------------------------------- state maps
    def _scheme_now(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The scheme's ``q, r, xi`` now, not copied (a planar run's written into buffers
        in the 3D layout); read only."""
        sch = self.synth._scheme
        if sch.name not in PLANAR_TWINS:  # (a planar run may have moved into 3D since)
            return sch.q, sch.r, sch.xi
        q, r, xi = self._now
        q[:, 0], q[:, 3] = sch.qp
        r[:, 0], r[:, 1] = sch.rp
        for i, k in enumerate(IN_PLANE):
            xi[:, k] = sch.xip[i]
        return q, r, xi

    def _modal_now(self) -> tuple[np.ndarray, np.ndarray]:
        """Modal ``(q, q̇)`` of the synth's state as the hop check estimates them (log map,
        ``q̇ = Φᵀ M ξ``), into buffers: no allocation (docs/instrument.md, "Speed")."""
        if self.modal:
            M = len(self.omega)
            return self.synth._scheme.qm[:M], self.synth._scheme.vm[:M]
        q, r, xi = self._scheme_now()
        rest_log(q, r, self.q0, self.r0, self._delta)
        np.dot(self._m_phiT, self._delta.reshape(-1), out=self._qm_now)
        np.dot(self._m_phiT, xi.reshape(-1), out=self._vm_now)
        return self._qm_now, self._vm_now

    def _gamma_now(self) -> np.ndarray:
        return self.gamma_damped if self.released else self.gamma

    def _transition(self, gamma: np.ndarray, n_steps: int) -> np.ndarray:
        """``(M, 2, 2)``: ``n_steps`` (any sign) steps of the linearised scheme (read only);
        those ``process()`` takes are made beforehand (:meth:`_keep_transitions`)."""
        if gamma is self.gamma or gamma is self.gamma_damped:
            A = self._kept.get((gamma is self.gamma_damped, n_steps))
            if A is not None:
                return A
        return self._make_transition(gamma, n_steps)

    def _keep_transitions(self, damped_only: bool = False) -> None:
        """The transitions of a hand-off, a re-strike, the damper (undamped and damped; at build, set_drag)."""
        r = self.shift_steps % self.K
        steps = {self.K, -self.K, r, -r, self.shift_steps, -self.shift_steps, -1, self._pred_steps} - {0}
        for damped, g in ((False, self.gamma), (True, self.gamma_damped))[1 if damped_only else 0 :]:
            for n in steps:
                self._kept[(damped, n)] = self._make_transition(g, n)

    def _make_transition(self, gamma: np.ndarray, n_steps: int) -> np.ndarray:
        if not self.leapfrog:
            return exact_transitions(self.omega, gamma, n_steps * self.dt)[0]
        return leapfrog_transitions(self.omega_step, gamma, self.dt, n_steps)

    def _advance_modal(self, qm, vm, n_steps: int, out=None) -> tuple[np.ndarray, np.ndarray]:
        """The modal state moved ``n_steps``; ``out``: into its ``(q, v, scratch)`` buffers."""
        return self._apply(self._transition(self._gamma_now(), n_steps), qm, vm, out)

    @staticmethod
    def _apply(A, qm, vm, out=None) -> tuple[np.ndarray, np.ndarray]:
        """The transitions ``A (M, 2, 2)`` applied to the modal state; ``out``: into its ``(q, v, scratch)``."""
        if out is None:
            return A[:, 0, 0] * qm + A[:, 0, 1] * vm, A[:, 1, 0] * qm + A[:, 1, 1] * vm
        q, v, tmp = out
        np.add(np.multiply(A[:, 0, 0], qm, out=q), np.multiply(A[:, 0, 1], vm, out=tmp), out=q)
        np.add(np.multiply(A[:, 1, 0], qm, out=v), np.multiply(A[:, 1, 1], vm, out=tmp), out=v)
        return q, v

    def _shift(self, qm, vm, n_steps: int, mode: str, out=None) -> tuple[np.ndarray, np.ndarray]:
        """The modal state moved ``n_steps`` on: by the split KC dynamics in ``mode`` KC
        (``out``: :meth:`_advance_modal`'s buffers, otherwise)."""
        if mode == KC:
            return self.kc.shifted(qm, vm, n_steps, None if out is None else out[:2])
        return self._advance_modal(qm, vm, n_steps, out)

    def _to_linear(self, mode: str = LINEAR) -> bool:
        """Hand the voice to the linear model (``mode`` KC: with its tension modulation,
        §10.6); False (it stays nonlinear) for a spinning free beam whose rigid motion
        the linear voice cannot carry exactly (§10.5)."""
        syn = self.synth
        split = None
        if self.frame is not None:  # (the exact split: its linear state is the one the voice goes on from)
            split = self.frame.split(*self._scheme_now(), into=self._split_scratch)  # (in its buffers)
            alpha = self._drag_now()
            w = float(np.linalg.norm(split.omega))
            turn = w / alpha if alpha > 0 else (math.inf if w > 0 else 0.0)  # rad it will still turn
            if turn <= SPIN_RAD:
                split = None
            elif not self.carries or split.misalignment * turn > SPIN_RAD:
                return False
        if split is None:
            qm, vm = self._modal_from_synth(physical=mode == KC)
        else:
            qm = np.matmul(self.m_phi.T, split.delta.reshape(-1), out=self._qm_now)
            vm = np.matmul(self.m_phi.T, split.ddelta.reshape(-1), out=self._vm_now)
            qm[self._rigid_modes] = vm[self._rigid_modes] = 0.0
            self.anchor[:] = anchor_array(split, syn._scheme.step_count, alpha * self.dt, self.dt)
            self.cref[:] = syn._rigid_ref
            self.cref_decay[:] = alpha * self.dt
            self.rigid_energy = split.energy_j
        self.lin_frames = syn._frames  # the run's own clock
        self.carried = split is not None
        self.qm[:], self.vm[:] = self._shift(qm, vm, -self.shift_steps, mode, self._rs_modal[:2] + self._rs_modal[4:])
        self.hp_state[:] = syn._hp_state
        self.level[0] = self.peak * 10 ** (-FLUSH_DB / 10)
        # 100 dB down an instrument's voice is freed, and an auto Synth's run of a held beam falls silent (its state
        # zeroed, still linear); not a free beam's (zeroing its rigid modes would move it: −1, never below)
        held = not RigidBodyField.applies(self.scene)
        self.level[1] = self.peak * 10 ** (-FREE_DB / 10) if self.frees or held else -1.0
        self.mode = mode
        return True

    # ----------------------------------------------------------------- process
    def shift_cents(self) -> float:
        """Estimated amplitude-dependent shift (cents) of the current state, as the
        planner estimates a scene's (docs/theory.md §12.2): the largest modal amplitude
        times its mode's largest displacement; a held beam's from the stretch of all its
        modes, the tension every partial feels (Kirchhoff–Carrier, §10.6). A free beam's
        elastic part is measured in the frame that moves with it (§10.5; about rest, a turned beam's log map is
        far from its elastic motion), its energy is the elastic plus the rigid one, and
        its turn at Ω adds the centrifugal shift the linear voice leaves out, bounded by
        ``ω² = ω₀² ± 2Ω²`` on its lowest elastic mode (Southwell, docs/theory.md §10.5)."""
        el = self.elastic
        if self.mode == KC:  # the modal state itself (its energy measured as a nonlinear voice's: quadratic)
            qm, vm = self.qm, self.vm
            rigid = spin_cents = 0.0
        elif self.frame is not None:  # estimated in place (a hand-off splits the state itself)
            qm, vm = self._split_now()
            rigid = float(self._est[EST_ENERGY])
            rel = spin_shift(self._est[EST_OMEGA_B:], self._coriolis_el, self._w2_el, self._G_el)
            spin_cents = 1200.0 * math.log2(1.0 + rel) if math.isfinite(rel) else math.inf
        else:
            qm, vm = self._modal_now()
            rigid = spin_cents = 0.0
        amp, energy = modal_peak_energy(qm, vm, self.omega, self.omega2, self.peak_shape, el)
        self.energy = energy + rigid
        self.peak = max(self.peak, self.energy)
        if self._stretch is not None:  # a held beam: its whole stretch (Kirchhoff–Carrier, §10.6)
            return 1200.0 * math.log2(1.0 + stretch_shift(qm, vm, self.omega, *self._stretch))
        return nonlinear_shift_cents(self.scene, amp) + spin_cents

    def _split_now(self) -> tuple[np.ndarray, np.ndarray]:
        """Modal ``(q, q̇)`` of the elastic state now (``RigidFrame.split`` estimated into buffers,
        rigid modes zeroed; the rigid energy and body angular velocity into ``_est``)."""
        f = self.frame
        q, r, xi = self._scheme_now()
        split_estimate(q, r, xi, f.q0, f.r0, f.BJ, f.J, f.inv_locked, f.mid, f.c0, self._inv_inertia_c, f.mass, self._G7,
                       self._delta, self._ddelta, self._est)  # fmt: skip
        np.dot(self._m_phiT, self._delta.reshape(-1), out=self._qm_now)
        np.dot(self._m_phiT, self._ddelta.reshape(-1), out=self._vm_now)
        self._qm_now[self._rigid_modes] = 0.0
        self._vm_now[self._rigid_modes] = 0.0
        return self._qm_now, self._vm_now

    def _check(self) -> None:
        """At a hop boundary: hand a quiet nonlinear voice to the linear model."""
        syn = self.synth
        done = syn._frames / self.fs > max(self.excitation_end_s, syn._pushing_until_s())
        if done and syn.scene.hammers:
            done = float(syn._scheme.ham_state[:, 2].min()) == 2.0  # every hammer gone (not a copy of the state)
        shift = self.shift_cents()
        lin = 0.5 * self.tolerance_cents
        limit = lin if self.kc is None or self.mode == KC else max(lin, self.kc.shift_cents)
        # (on a step-filtered scheme, bound for the linear model: and it predicted the last hop,
        # HandOff._linear_predicts; a KC voice's glide is not the linear model's)
        predicted = self._linear_predicts(done) if self.predicts and self.mode == NONLINEAR and self.kc is None else True
        self.hold = self.hold + 1 if (done and shift < limit and predicted) else 0
        if self.hold >= HOLD_HOPS and self.switching:
            if self.mode == KC:  # the same state: the tension term dropped
                self.mode = LINEAR
            elif self._to_linear(LINEAR if shift < lin or self.kc is None else KC):
                self.hold = 0
        elif done and self.frees and self.energy < self.peak * 10 ** (-FREE_DB / 10):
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
                if self.mode not in (NONLINEAR, KC):  # handed off at the last boundary
                    self._linear(out[done:], frame0 + done)
                    break
                m = min(n - done, HOP_FRAMES - (frame0 + done) % HOP_FRAMES)
                if self.mode == KC:
                    self._linear(out[done : done + m], frame0 + done)
                else:
                    self.synth._advance(m, out[done : done + m])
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
            if self.carried:
                k = self._carried(A, m, out[done : done + m], frame0 + done)
            elif self.mode == KC:  # loud yet: never freed (its checks are _check's)
                self.kc.advance(A, m, out[done : done + m])
                k = -1
            else:
                k = linear_voice_advance(self.qm, self.vm, A, self.wq, self.wv, m, out[done : done + m], self.hp,
                                         self.has_hp, self.hp_state, self.omega2, self.level, frame0 + done, HOP_FRAMES)  # fmt: skip
                self.energy = self.level[2]
            self.frames_alive[KC if self.mode == KC else LINEAR] += m if k < 0 or not self.frees else k
            self.lin_frames += m
            if k >= 0 and self.frees:
                out[done + m :] = 0.0
                self.reset_to_free()
                return
            # (k >= 0 of a Synth's run: silent from frame k on, its state exactly 0: each block then costs one check)
            self.damper_frames = None if wait is None or wait <= 0 else wait - m  # (a wait < 0: a KC voice at K = 1)
            done += m

    def _carried(self, A: np.ndarray, m: int, out: np.ndarray, frame0: int) -> int:
        """``m`` frames of a linear voice carrying the rigid motion (§10.5), one kernel
        call: freed when the elastic and the rigid energy together are below the free
        level (``_carried_kernels.carried_block``)."""
        S = self.lin_frames * self.K - self.shift_steps  # the modal state's step
        k = carried_block(self.qm, self.vm, A, self.chan, self.chan_w, self.chan_v, m, self.comp, out, S, self.K, self.anchor,
                          self.cref, self.cref_decay, self.u, self.axis, self.R0p, self.xp, self.frame.c0, self.codes,
                          self.dt, self.omega2, self.level, self.rigid_energy, self.peak * 10 ** (-FREE_DB / 10),
                          self.frees, frame0, HOP_FRAMES, self.hp, self.has_hp, self.hp_state, self.cscratch, self.cidx,
                          self.pose)  # fmt: skip
        self.energy = self.level[2] + self.level[3]
        return k

    def _apply_gain(self, out: np.ndarray) -> None:
        self.gain = gain_ramp(out, out.shape[0], self.gain, self.gain_step, self.gain_target)  # frame by frame
        if self.gain == 0.0 and self.gain_target == 0.0:
            self.reset_to_free()

    def reset_to_free(self) -> None:
        """Free the voice (inside ``process()``): its synth is reset at its next strike
        (:meth:`strike` from free resets it; a reset allocates), not here."""
        alive = self.frames_alive
        self._clear()
        self.frames_alive = alive
