"""The state maps of a :class:`~reissner_audio.engine.voice.Voice`'s hand-offs between the
nonlinear scheme and the linear model (docs/theory.md §10.2, §10.5, §10.6; a mixin of
the Voice, whose module doc says what they do).
"""
from __future__ import annotations

import numpy as np

from ..model._discrete import CAYLEY
from ..model._discrete import compute_strains as strains_kernel
from ..model._rows import compute_strains
from ._carried_kernels import AXIS, POSE_LEN, carried_output, pose_at, rest_log
from ._voice_kernels import cay_compose_rows, dcayinv_rows, hop_mismatch, in_plane_rows, modal_history
from .carried import cross, qmul, quat_matrices, solve_rows
from ..model.lie import matrix_to_quat
from .kc_voice import from_physical, slave_axial, to_physical
from ..schemes.planar_filtered import FILTERED_SCHEMES, PLANAR_TWINS

FREE, NONLINEAR, LINEAR, KC = "free", "nonlinear", "linear", "kc"
#: The LGVI schemes, planar and 3D, filtered or not (each planar scheme and its twin).
LGVI_SCHEMES = frozenset(PLANAR_TWINS) | frozenset(PLANAR_TWINS.values())
#: A voice on a step-filtered scheme hands off only once the linear model has predicted the
#: last hop's motion so well that what it missed, added up over every mode's remaining
#: ring, stays this far (dB) below the voice's peak (docs/instrument.md, "the linear prediction").
PREDICT_DB = 60.0
#: The most hops a mode's misses are added up over (a lossless mode's ring has no end).
PREDICT_MAX_HOPS = 1000.0


class HandOff:
    """The state maps of a Voice's hand-offs (mixed into it)."""

    def _restart_buffers(self) -> None:
        """The buffers of a re-strike mapped back in place (:meth:`_restart_in_place`), at build."""
        n, M = self.scene.beam.nodes, len(self.omega)
        self._rs_modal = tuple(np.zeros(M) for _ in range(5))  # q, v shifted; a step earlier; scratch
        self._rs_rows = (np.zeros((n, 4)), np.zeros((n, 3)), np.zeros((n, 6)), np.zeros((n, 4)), np.zeros((n, 3)), np.zeros((n - 1, 6)))
        self._rs_hist = np.zeros((self.taps_len - 1, len(self.scene.pickups)))
        self._hist_ab = (np.zeros(M), np.zeros(M))  # the scratch modal_history steps back (not copied in the kernel)
        self._split_scratch = None if self.frame is None else self.frame.scratch(n)  # (a free beam's hand-off, _to_linear)
        if self.frame is not None:  # a carried voice's re-strike: the composed rows, the pose's terms, its history's
            L, CP = self.taps_len - 1, self.raw_qc.shape[0]
            self._rs_carry = (np.zeros((n, 3, 3)), np.zeros((n, 3)), np.zeros((n, 3)), np.zeros((n, 3)), np.zeros((n, 4)),
                              np.zeros((n, 3)))  # fmt: skip
            self._rs_chist = (np.zeros((CP, L)), np.zeros((POSE_LEN, L)), np.zeros(L))
            self._rs_pose = (np.zeros((3, 3)), np.zeros(3), np.zeros(3), np.zeros(3), np.zeros(3), np.zeros(6))
            self._rs_pose_c = np.zeros((1, 3))
        cay_compose_rows(self.q0, self.r0, self.R0, self._delta, self.planar, *self._rs_rows[:2])  # (compiled now)
        in_plane_rows(self._rs_rows[0], self._rs_rows[1])
        strains_kernel(self.q0, self.r0, self.scene.beam.strain_map_code, self._rs_rows[5])

    def _prediction_buffers(self, hop_frames: int) -> None:
        """The hop check's linear prediction (:meth:`_linear_predicts`), at build: on a step-filtered
        scheme only, whose stiff modes' hidden strain (docs/theory.md §15.6) keeps them nonlinear
        where the shift estimate (bending) sees none."""
        self.predicts = self.synth.scheme_name in FILTERED_SCHEMES
        self.pred, self.pred_valid = np.zeros((2, len(self.omega))), False
        self.pred_peak = np.array([0.0, 10 ** (-PREDICT_DB / 20)])  # the output's peak so far; the bound's ratio to it
        el, w = self.elastic, self.omega_step
        g = np.where(el, (np.abs(self.raw_q) + w * np.abs(self.raw_v)).max(axis=0, initial=0.0), 0.0)
        acc = np.minimum(1.0 / -np.expm1(-2.0 * np.maximum(self.gamma, 1e-300) * hop_frames / self.fs), PREDICT_MAX_HOPS)
        self._pred_w = np.ascontiguousarray([g, np.where(el, 1.0 / np.where(el, w, 1.0), 0.0), acc])
        self._pred_steps = hop_frames * self.K

    def _linear_predicts(self, done: bool) -> bool:
        """At a hop check of a nonlinear voice (its modal state now in ``_qm_now, _vm_now``, after
        :meth:`shift_cents`): did the linear model, stepped over the last hop from the state at its
        start, land on this one so closely that the misses, added up over each mode's remaining
        ring (``1/(1 − e^{−γT})`` hops) and read by its largest pickup weight, stay
        :data:`PREDICT_DB` below the voice's peak? A hop with a load in it (not ``done`` at its
        start), a strike or a release is not judged (True: the hold's next checks judge theirs).
        Allocates nothing."""
        A = self._transition(self._gamma_now(), self._pred_steps)
        close = hop_mismatch(self._qm_now, self._vm_now, self.pred, A, self._pred_w, self.pred_peak)
        valid, self.pred_valid = self.pred_valid, done
        return close or not valid

    def _restarts_in_place(self) -> bool:
        """A voice whose re-strike :meth:`_restart_in_place` makes: a nonlinear one, or a
        linear one (KC, carrying a rigid motion or neither) on an LGVI scheme, filtered or
        not, or on a modal one (else
        ``_run_state``/``_nonlinear_state`` and ``_set_run_state``)."""
        if self.mode == NONLINEAR:
            return True
        return self.mode in (LINEAR, KC) and (self.modal or self.synth._scheme.name in LGVI_SCHEMES)

    def _restart_in_place(self, frames: int = 0) -> None:
        """A re-strike inside ``process()``: the synth's run restarted at step 0, on its own
        state (a nonlinear voice) or on the state :meth:`_nonlinear_state` maps back (the
        exp map — of a KC voice in its chart, of a carried one with its rigid pose — or
        the modal state of a modal scheme, the decimator's history from the linear model),
        written into its arrays without copying its state twice (``_run_state``,
        ``_set_run_state``: 15–38 kB); the same operations, so the same bits (test). After ``set_excitations`` (it resets the
        hammers and drops the live events). ``frames``: the run's clock instead (a linear
        voice mapped back at its own frame, an auto Synth's ``to_nonlinear``)."""
        syn, P = self.synth, len(self.scene.pickups)
        if self.mode == NONLINEAR:  # its own state goes on, on a clock restarted at step 0
            syn._rigid_ref[2 * P] -= syn._scheme.step_count
            syn._scheme.step_count = 0
            syn._scheme._failed = None
            syn._frames = 0
            return
        qa, va, tmp = self._rs_modal[0], self._rs_modal[1], self._rs_modal[4]
        self._shift(self.qm, self.vm, self.shift_steps, self.mode, (qa, va, tmp))
        if self.modal:  # the scheme's own modes: ours are its first (_nonlinear_state's)
            sch, M = syn._scheme, len(self.omega)
            sch.qm[M:] = sch.vm[M:] = 0.0
            sch.qm[:M], sch.vm[:M] = qa, va
            sch.step_count, sch._failed = frames * self.K, None
        else:
            self._configure_in_place(qa, va, frames, self._rigid_pose() if self.carried else None)
        self._history_into(qa, va, self._rs_hist)
        syn._decimator.set_history(self._rs_hist)
        syn._hp_state[:] = self.hp_state
        np.matmul(self.vel_w, va, out=syn._prev)
        if self.carried:  # the removed field, at the synth's step
            self._ref_at(self.lin_frames * self.K, out=syn._rigid_ref)
        else:
            np.matmul(self.rigid_w, va, out=syn._rigid_ref[:P])  # (the rigid part removed, at step 0)
            np.matmul(self.rigid_w, qa, out=syn._rigid_ref[P : 2 * P])
        syn._rigid_ref[2 * P] = frames * self.K
        syn._frames = frames

    def _configure_in_place(self, qa: np.ndarray, va: np.ndarray, frames: int, pose=None) -> None:
        """The LGVI scheme's state from the modal one ``qa, va`` (:meth:`_configuration_rows`,
        written into the re-strike's rows: :meth:`_restart_in_place`), at step ``frames·K``."""
        rows = self._configuration_rows(qa, va, pose)
        rows["step_count"] = frames * self.K
        self.synth._scheme._restore(rows)

    def _configuration(self, qm: np.ndarray, vm: np.ndarray, pose=None) -> dict:
        """``q, r, xi, strain_prev`` of the nonlinear scheme from a modal state (arrays of
        its own: :meth:`_configuration_rows` copied)."""
        return {key: rows.copy() for key, rows in self._configuration_rows(qm, vm, pose).items()}

    def _configuration_rows(self, qa: np.ndarray, va: np.ndarray, pose=None) -> dict:
        """``q, r, xi, strain_prev`` of the nonlinear scheme from a modal state ``qa, va``
        (the exp map, docs/theory.md §10.2), carried by the rigid ``pose`` ``(R, p, ζ)`` if
        given (§10.5; ``carried.compose``'s operations); ``va`` in the scheme's own
        (half-step) sense; a KC voice's in its chart, the axial displacement the stretch
        slaves and its rate (§10.6); a planar one exactly in the plane. Into the
        re-strike's rows (allocates nothing)."""
        qb, vb, tmp = self._rs_modal[2:]
        qq, rr, xi, qp, rp, sp = self._rs_rows
        delta, ddelta, D = self._delta, self._ddelta, self._D
        np.matmul(self.phi, qa, out=delta.reshape(-1))  # (_configuration's rows, then compose)
        np.matmul(self.phi, va, out=ddelta.reshape(-1))
        kc = self.mode == KC
        qe, re = (qq, rr) if pose is None else self._rs_carry[4:]
        cay_compose_rows(self.q0, self.r0, self.R0, delta, self.planar and pose is None and not kc, qe, re)
        dcayinv_rows(delta, D)
        solve_rows(D, ddelta, xi)
        if pose is not None:
            R, p, zeta = pose
            Re, c, a, b = self._rs_carry[:4]
            quat_matrices(qe, Re)
            np.add(zeta[3:], cross(zeta[:3], re, c), out=c)
            np.add(xi[:, :3], np.matmul(Re.transpose(0, 2, 1), zeta[:3], out=a), out=xi[:, :3])
            np.add(xi[:, 3:], np.einsum("jba,jb->ja", Re, c, out=b), out=xi[:, 3:])
            qmul(matrix_to_quat(R)[None], qe, qq)
            np.add(np.matmul(re, R.T, out=rr), p, out=rr)
        beam, ks = self.scene.beam, self.kc.scratch if kc else None
        if kc:  # the KC chart, the axial displacement the stretch slaves (_configuration's)
            from_physical(qq, rr, xi, self.r0, self.R0, delta, ddelta, ks)
            du = slave_axial(beam, qq, rr, scratch=ks, which=0)
        self._shift(qa, va, -1, self.mode, (qb, vb, tmp))  # the state a step earlier: the strains
        np.matmul(self.phi, qb, out=delta.reshape(-1))
        cay_compose_rows(self.q0, self.r0, self.R0, delta, self.planar and not kc, qp, rp)
        if kc:
            from_physical(qp, rp, None, self.r0, self.R0, delta, None, ks)
            xi[:, 3] += np.divide(np.subtract(du, slave_axial(beam, qp, rp, scratch=ks, which=1), out=ks.du), self.dt, out=ks.du)
        if self.planar and (pose is not None or kc):  # (_configuration's: exactly in the plane)
            in_plane_rows(qq, rr)
            if kc:
                in_plane_rows(qp, rp)
        if self.planar:
            xi[:, 0] = xi[:, 1] = xi[:, 5] = 0.0
        sp[:] = 0.0
        code = self.scene.beam.strain_map_code  # (the kernel's Cayley strains are the NumPy twin's bits, model/_rows.py)
        (strains_kernel if code == CAYLEY else compute_strains)(qp, rp, code, sp)
        return {"q": qq, "r": rr, "xi": xi, "strain_prev": sp}

    def _modal_from_synth(self, physical: bool = False) -> tuple[np.ndarray, np.ndarray]:
        """Modal ``(q, q̇)`` of the state now, into buffers (a hand-off's; ``physical``: the KC chart, ``to_physical``)."""
        if self.modal:  # the same modes, ascending: ours are the first (the passband's)
            return self.synth._scheme.qm[:len(self.omega)], self.synth._scheme.vm[:len(self.omega)]
        q, r, xi = self._scheme_now()  # read in place, into the hand-off's buffers
        delta, D, ddelta = self._delta, self._D, self._ddelta
        rest_log(q, r, self.q0, self.r0, delta)
        dcayinv_rows(delta, D)
        np.einsum("jik,jk->ji", D, xi, out=ddelta)
        if physical:
            to_physical(q, r, xi, self.r0, self.R0, delta, ddelta)
        np.matmul(self.m_phi.T, delta.reshape(-1), out=self._qm_now)
        np.matmul(self.m_phi.T, ddelta.reshape(-1), out=self._vm_now)
        return self._qm_now, self._vm_now

    def _nonlinear_state(self) -> dict:
        """A synth state (at the synth's time of the next frame) from the linear voice:
        the exp map and the decimator's history from the linear model (module doc)."""
        qm, vm = self._shift(self.qm, self.vm, self.shift_steps, self.mode)
        state = self.synth._run_state()
        if self.modal:
            M = len(self.omega)
            for key, x in (("qm", qm), ("vm", vm)):
                state["scheme"][key][:] = 0.0
                state["scheme"][key][:M] = x
        else:
            state["scheme"].update(self._configuration(qm, vm, self._rigid_pose() if self.carried else None))
        P = len(self.scene.pickups)
        hist = np.zeros((self.taps_len - 1, P))
        self._history_into(qm, vm, hist)
        if self.carried:  # the removed field, at the synth's step
            rigid = self._ref_at(self.lin_frames * self.K)
        else:  # the rigid part of the pickups (engine/rigid.py): field and displacement removed
            rigid = np.concatenate([self.rigid_w @ vm, self.rigid_w @ qm, [0.0]])  # (its step: below)
        state["decimator"]["history"] = hist
        state["highpass"] = self.hp_state.copy()
        state["pickup_prev"] = self.vel_w @ vm
        state["rigid"][:] = rigid
        # on the synth's clock as if it had run on: frame lin_frames (a re-strike restarts it)
        state["frames"] = self.lin_frames
        state["scheme"]["step_count"] = np.array(self.lin_frames * self.K)
        state["rigid"][2 * P] = self.lin_frames * self.K
        return state

    def _history_into(self, qm: np.ndarray, vm: np.ndarray, hist: np.ndarray) -> None:
        """The decimator's history of a map back from the modal state ``qm, vm`` into ``hist``
        (the last L−1 input frames, oldest first, at times T − (L−2−j) Δt): the elastic
        channels and then the rigid motion they ride on, step by step (a carried voice),
        the KC glide, or the linear modes stepped back."""
        back = self._transition(self._gamma_now(), -1)
        if self.carried:
            S = self.lin_frames * self.K
            modal_history(qm, vm, back, self.raw_qc, self.raw_vc, self.comp_hist, *self._hist_ab)
            self._carried_history(self.anchor, self.cref, hist, S - (self.taps_len - 2))
        elif self.mode == KC:  # the glide goes on in the history too
            self.kc.history(qm, vm, self.raw_q, self.raw_v, hist)
        else:
            modal_history(qm, vm, back, self.raw_q, self.raw_v, hist, *self._hist_ab)

    def _carried_history(self, anchor: np.ndarray, ref: np.ndarray, hist: np.ndarray, S0: int = 0) -> None:
        """``hist``: the pickups of :attr:`comp_hist` (its last ``len(hist)`` rows) at the
        steps from ``S0`` on, the pose in closed form at each (a re-strike's decimator history)."""
        n = len(hist)
        if n == self.taps_len - 1:  # (a re-strike's: into buffers)
            comp, pose, Y = self._rs_chist
            comp[:] = self.comp_hist.T
        else:
            comp, pose, Y = np.ascontiguousarray(self.comp_hist[-n:].T), np.zeros((POSE_LEN, n)), np.zeros(n)
        carried_output(comp, n, S0, 1, anchor, ref, self.cref_decay, self.u, self.axis, self.R0p, self.xp, self.frame.c0,
                       self.codes, self.dt, hist, pose, Y)  # fmt: skip

    def _rigid_pose(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The carried frame ``(R, p)`` and its body twist at the synth's next step, into
        buffers (read only; np.cross's operations, ``carried.cross``: a re-strike inside ``process()``)."""
        w, c0, c1, c2, v0, v1, v2 = pose_at(float(self.lin_frames * self.K), self.anchor, self.rot)
        R, omega, Rc, p, pdot, zeta = self._rs_pose
        R[:] = self.rot
        np.multiply(w / self.dt, self.anchor[AXIS : AXIS + 3], out=omega)
        np.matmul(R, self.frame.c0, out=Rc)
        p[0], p[1], p[2] = c0, c1, c2
        p -= Rc
        pdot[0], pdot[1], pdot[2] = v0, v1, v2
        pdot /= self.dt
        pdot -= cross(omega, Rc[None], self._rs_pose_c)[0]
        np.matmul(R.T, omega, out=zeta[:3])
        np.matmul(R.T, pdot, out=zeta[3:])
        return R, p, zeta
