"""The linearised beam stepped mode by mode (docs/theory.md §5), scheme ``"modal"``."""
from __future__ import annotations

import math

import numpy as np

from .._lazy import lazy_scipy
from ..model.beam import Beam, rest_configuration
from ..errors import ParameterError
from ..model.lie import quat_to_matrix
from ..model.linear import linear_model
from ..model.loads import LoadMap, body_frame_wrenches
from ._modal_kernels import modal_advance
from .base import Diagnostics, Scheme, register_scheme

scipy = lazy_scipy("scipy.linalg")  # imported at its first use (reissner_audio/_lazy.py)


def exact_transitions(omega: np.ndarray, decay: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact per-mode transition ``A (M, 2, 2)`` of ``[q, v]`` over ``dt`` (s, any sign:
    a negative ``dt`` steps back) and the response ``B (M, 2)`` to a unit modal force
    held over the step, for ``q̈ + 2γ q̇ + ω² q = p`` (docs/theory.md §5.3)."""
    w, g = np.asarray(omega, float), np.asarray(decay, float)
    M = len(w)
    A, B = np.zeros((M, 2, 2)), np.zeros((M, 2))
    # [q, v]' = S [q, v] + [0, p], S = [[0, 1], [−ω², −2γ]], p held over the step.
    # Under-damped modes in closed form; the rest (rigid, over-damped) via expm.
    wd2 = w * w - g * g
    ok = wd2 > (1e-3 * w) ** 2
    wd = np.sqrt(np.where(ok, wd2, 1.0))
    e, cs, sn = np.exp(-g * dt), np.cos(wd * dt), np.sin(wd * dt)
    A[:, 0, 0] = e * (cs + g / wd * sn)
    A[:, 0, 1] = e * sn / wd
    A[:, 1, 0] = -e * w * w / wd * sn
    A[:, 1, 1] = e * (cs - g / wd * sn)
    w2 = np.where(ok, w * w, 1.0)
    B[:, 0] = (1.0 - A[:, 1, 1] - 2 * g * A[:, 0, 1]) / w2  # S⁻¹(A − I) e2
    B[:, 1] = A[:, 0, 1]
    for k in np.flatnonzero(~ok):
        S = np.array([[0.0, 1.0, 0.0], [-w[k] ** 2, -2 * g[k], 1.0], [0.0, 0.0, 0.0]])
        E = scipy.linalg.expm(S * dt)
        A[k], B[k] = E[:2, :2], E[:2, 2]
    return A, B


#: Most drags whose transitions a modal scheme keeps (:meth:`ModalScheme.set_extra_drag`).
MAX_KEPT_DRAGS = 8


@register_scheme
class ModalScheme(Scheme):
    """Modes of the linearised discrete model, each a damped two-pole resonator.

    Parameters
    ----------
    beam : Beam
    dt_s : float
        Time step (s).
    time_map : {"exact", "leapfrog"}
        ``"exact"`` steps every mode exactly (force held over the step): the pitch
        reference, stable for any step. ``"leapfrog"`` uses the explicit scheme's own
        time discretisation (numerical frequency ``(2/Δt) asin(ωΔt/2)``), so that a
        sample-by-sample comparison with ``"lgvi"`` at small amplitude isolates the
        nonlinearity; it needs ``ω_max Δt < 2``.
    max_freq_hz : float, optional
        Keep only the modes below this frequency (Hz).

    Notes
    -----
    Losses: mode k decays at ``α/2 + η s_k ω_k²/2``, the same rates as the drag and
    Kelvin–Voigt damping of the nonlinear scheme (docs/theory.md §7.2), ``s_k`` the share
    of its stiffness the damping acts on (1 without pretension;
    :meth:`~reissner_audio.model.linear.LinearModel.decay_rates`).
    """

    name = "modal"
    nonlinear = False
    strain_maps = ("cayley", "exp", "mean", "mean4", "mean6")  # the linear model's, any chart
    auto_oversample = 2

    def __init__(self, beam: Beam, dt_s: float, time_map: str = "exact", max_freq_hz: float | None = None) -> None:
        super().__init__(beam, dt_s)
        if time_map not in ("exact", "leapfrog"):
            raise ParameterError("time_map", time_map, "'exact' or 'leapfrog'")
        lm = linear_model(beam)
        if max_freq_hz is None:
            w, Phi = lm.modes()
        else:
            fmax = None if isinstance(max_freq_hz, bool) or not isinstance(max_freq_hz, (int, float)) else float(max_freq_hz)
            w, Phi = lm.modes(2 * math.pi * fmax) if fmax is not None and math.isfinite(fmax) else (np.zeros(0), None)
            if w.size == 0:  # (a rigid-body mode, ω = 0, is below any fmax ≥ 0)
                lowest = lm.lowest_elastic_omega()
                raise ParameterError("max_freq_hz", max_freq_hz, f"a frequency (Hz) >= the lowest mode, {lowest / (2 * math.pi):.6g} Hz")
        w, Phi = w.copy(), Phi.copy()
        if time_map == "leapfrog":
            limit = lm.explicit_stability_limit_s(w.max())
            if not self.dt_s < limit:
                raise ParameterError("dt_s", dt_s, f"below the leapfrog stability limit {limit:.6g} s (ω_max = {w.max():.6g} rad/s)")
        self.time_map = time_map
        self.omega = w
        self.shapes = Phi
        self.decay = lm.decay_rates(w, Phi)  # (Kelvin–Voigt through C alone: a string's tension is not damped)
        self._A, self._B = self._transitions()
        # extra drag (1/s) -> (decay, A, B), made by set_extra_drag (not seeded with these: its decay
        # of 0 is summed in another order, so a first set_extra_drag(0) gives the bits it always gave)
        self._drags: dict = {}
        self._q0, self._r0 = rest_configuration(beam)
        self._R0 = np.array([quat_to_matrix(q) for q in self._q0])
        M = len(w)
        self.qm = np.zeros(M)
        self.vm = np.zeros(M)
        self._force = np.zeros(M)
        self._load_modal = self._load_modal_buf = np.zeros((0, M))  # (set_loads writes into the buffers)
        self._load_R_buf, self._load_body_buf, self._load_shape_buf = np.zeros((0, 3, 3)), np.zeros((0, 6)), np.zeros((0, 6, M))
        # spatial momentum per unit modal velocity: Σ_j Ad*_{H0_j⁻¹} (h w_j 𝕁_j φ_j)
        mom = (lm.mass_sparse @ Phi).reshape(beam.nodes, 6, M)
        ang = np.einsum("jab,jbk->ak", self._R0, mom[:, :3])
        lin = np.einsum("jab,jbk->jak", self._R0, mom[:, 3:])
        ang += np.cross(self._r0[:, :, None], lin, axisa=1, axisb=1, axisc=1).sum(axis=0)
        self._momentum_map = np.vstack([ang, lin.sum(axis=0)])  # Ad*_{H0⁻¹} per node, summed
        self._ham_modal = np.zeros((0, M))
        self._ham_rest = np.zeros(0)
        self._rec_shape = np.zeros((0, 6, M))
        self._rec_q = np.zeros((0, 4))
        self._rec_r = np.zeros((0, 3))

    def _transitions(self) -> tuple[np.ndarray, np.ndarray]:
        dt, w, g = self.dt_s, self.omega, self.decay
        M = len(w)
        A, B = np.zeros((M, 2, 2)), np.zeros((M, 2))
        if self.time_map == "leapfrog":
            # v⁺ = v + Δt(−ω² q − 2γ v + p); q⁺ = q + Δt v⁺  (symplectic Euler / leapfrog)
            c = 1.0 - 2 * g * dt
            A[:, 0, 0], A[:, 0, 1] = 1.0 - (w * dt) ** 2, dt * c
            A[:, 1, 0], A[:, 1, 1] = -w * w * dt, c
            B[:, 0], B[:, 1] = dt * dt, dt
            return A, B
        return exact_transitions(w, g, dt)

    def set_extra_drag(self, alpha_per_s: float) -> None:
        """As :meth:`Scheme.set_extra_drag`; the transitions of each drag are made once and
        kept (a few: an instrument's damper and none), so setting one again, as a re-strike
        inside ``process()`` does, allocates nothing."""
        key = float(alpha_per_s)
        kept = self._drags.get(key)
        if kept is None:
            self.decay = linear_model(self.beam).decay_rates(self.omega, self.shapes, key)
            self._A, self._B = self._transitions()
            if len(self._drags) < MAX_KEPT_DRAGS:
                self._drags[key] = (self.decay, self._A, self._B)
        else:
            self.decay, self._A, self._B = kept

    def _hammers_changed(self) -> None:
        # contact position along d: Σ_i w_i d·(r0_i + a_i + R0_i Φ_lin,i q + θ_i × a_i),
        # a_i = R0_i r_off the rest arm, θ_i = R0_i Φ_rot,i q (d·(θ × a) = θ·(a × d))
        n = len(self.hammers)
        self._ham_modal = np.zeros((n, len(self.omega)))
        self._ham_rest = np.zeros(n)
        shapes = self.shapes.reshape(self.beam.nodes, 6, -1)
        for i, hm in enumerate(self.hammers):
            d = self.ham_dir[i]
            for node, w in zip(self.ham_node[i], self.ham_w[i]):
                a = self._R0[node] @ np.array([0.0, *hm.surface_offset_m])
                self._ham_modal[i] += w * (d @ self._R0[node]) @ shapes[node, 3:]
                self._ham_rest[i] += w * d @ self._r0[node]
                if np.any(a):
                    self._ham_modal[i] += w * (np.cross(a, d) @ self._R0[node]) @ shapes[node, :3]
                    self._ham_rest[i] += w * d @ a

    def reset(self) -> None:
        self.qm[:] = 0.0
        self.vm[:] = 0.0
        self.ham_state[:] = 0.0
        self.step_count = 0
        self._failed = None

    def set_velocity(self, body_velocity: np.ndarray) -> None:
        v = self._body_velocity(body_velocity)
        # mass-weighted projection: φᵀ M v
        self.vm[:] = self.shapes.T @ (linear_model(self.beam).mass_sparse @ v.ravel())

    def set_loads(self, loads: LoadMap) -> None:
        super().set_loads(loads)
        m = len(loads.node)
        self.reserve_loads(m)
        P = self._load_modal_buf[:m]  # (in place: nothing of its size allocated once reserved)
        R, body, S = self._load_R_buf[:m], self._load_body_buf[:m], self._load_shape_buf[:m]
        np.take(self._R0, loads.node, axis=0, out=R, mode="clip")  # (checked in range: "raise" buffers)
        body_frame_wrenches(R, loads.vec, body)
        np.take(self.shapes.reshape(self.beam.nodes, 6, -1), loads.node, axis=0, out=S, mode="clip")
        np.matmul(body[:, None, :], S, out=P[:, None, :])  # row i: body_i · φ at its node
        self._load_modal = P

    def reserve_loads(self, rows: int) -> None:
        if self._load_modal_buf.shape[0] < rows:
            M = len(self.omega)
            self._load_modal_buf = np.zeros((rows, M))
            self._load_R_buf, self._load_body_buf, self._load_shape_buf = np.zeros((rows, 3, 3)), np.zeros((rows, 6)), np.zeros((rows, 6, M))

    def set_recording(self, nodes) -> None:
        super().set_recording(nodes)
        idx = self.record_nodes
        self._rec_shape = np.ascontiguousarray(self.shapes.reshape(self.beam.nodes, 6, -1)[idx])
        self._rec_q = self._q0[idx].copy()
        self._rec_r = self._r0[idx].copy()

    def _advance(self, n_steps, signals, rec_out):
        return modal_advance(
            self.qm, self.vm, self._A, self._B, self.dt_s, n_steps, self._load_modal, self.loads.chan, signals,
            self.step_count, self._ham_modal, self._ham_rest, self.ham_par, self.ham_state,
            self._rec_shape, self._rec_q, self._rec_r, rec_out, self._force,
        )  # fmt: skip

    def diagnostics(self) -> Diagnostics:
        e = 0.5 * float(np.sum(self.vm**2 + (self.omega * self.qm) ** 2))
        p = self._momentum_map @ self.vm
        return Diagnostics(e, p[:3].copy(), p[3:].copy())

    def get_state(self) -> dict[str, np.ndarray]:
        return {"qm": self.qm.copy(), "vm": self.vm.copy(), "step_count": np.array(self.step_count)}

    def _set_state_arrays(self, state):
        self.qm[:] = state["qm"]
        self.vm[:] = state["vm"]


@register_scheme
class LeapfrogModalScheme(ModalScheme):
    """The modal model with the explicit scheme's time map (``time_map="leapfrog"``):
    at the same step as ``"lgvi"`` it differs from it only by the nonlinearity, so a
    sample-by-sample comparison isolates what geometry does (docs/theory.md §5)."""

    name = "modal-leapfrog"
    auto_oversample = None  # the explicit step, like "lgvi"

    def __init__(self, beam: Beam, dt_s: float, max_freq_hz: float | None = None) -> None:
        super().__init__(beam, dt_s, time_map="leapfrog", max_freq_hz=max_freq_hz)

    @staticmethod
    def stability_limit_s(beam: Beam) -> float:
        """The explicit limit of the linearised model (the same as ``"lgvi"``'s)."""
        return linear_model(beam).explicit_stability_limit_s()

    @classmethod
    def default_step_s(cls, beam: Beam, margin: float = 0.8) -> float:
        return margin * cls.stability_limit_s(beam)
