"""The rigid-body motion a free–free beam's pickups would hear, from its momentum.

A strike sets a free beam moving as a whole. Its pickups then read the vibration plus
the rigid-body velocity field ``V + Ω × (x − x_cm)``, a step at the strike that the
output high-pass turns into a sub-40 Hz bump. The spatial momentum ``(L, P)`` is
conserved (docs/theory.md §3.9) but for the air drag, which lets it decay by
``e^{−αΔt}`` per step, so the rigid field follows from it: ``V = P/m``,
``Ω = I_cm⁻¹ (L − x_cm × P)``, evaluated in the rest geometry (``m``, ``x_cm``,
``I_cm`` of the rest shape). :class:`RigidBodyField` gives, for every pickup, the
rigid velocity along its direction per unit momentum; the Synth subtracts it (and its
time integral for displacement pickups), refreshed from the scheme's momentum while
an excitation acts and on a fixed grid of frames otherwise.
"""
from __future__ import annotations

import math

import numpy as np

from ..audio._pickup_kernels import subtract_rigid
from ..audio.pickup import MATERIAL_AXES
from ..model.beam import rest_configuration
from ..model.lie import quat_to_matrix

def rest_arm(beam, position_m: float, offset) -> np.ndarray:
    """A body-frame offset (m) at a point of the beam, turned by the rest rotation there."""
    if not np.any(offset):
        return np.zeros(3)
    q0, _ = rest_configuration(beam)
    j, t = beam.node_index(position_m)
    return ((1 - t) * quat_to_matrix(q0[j]) + t * quat_to_matrix(q0[j + 1])) @ np.asarray(offset, float)


REFRESH_FRAMES = 256  # grid (output frames) of the momentum refresh between excitations


class RigidBodyField:
    """Rigid-body velocity at each pickup, per unit spatial momentum (rest geometry).

    Parameters
    ----------
    scene : Scene
        A scene with both ends free (else there is no rigid-body motion to remove).
    """

    def __init__(self, scene) -> None:
        beam = scene.beam
        q0, r0 = rest_configuration(beam)
        rho_a = beam.inertia[3]
        m_j = rho_a * beam.spacing_m * beam.node_weights
        mass = float(m_j.sum())
        x_cm = (m_j[:, None] * r0).sum(axis=0) / mass
        rot = beam.node_inertia[:3]
        inertia = np.zeros((3, 3))
        for j in range(beam.nodes):
            d = r0[j] - x_cm
            R = quat_to_matrix(q0[j])
            inertia += m_j[j] * (d @ d * np.eye(3) - np.outer(d, d))
            inertia += beam.spacing_m * beam.node_weights[j] * R @ np.diag(rot) @ R.T
        inv_i = np.linalg.inv(inertia)
        self.coefficients = np.zeros((len(scene.pickups), 6))  # v_p = c_p · (L, P)
        self.code = np.array([pk.code for pk in scene.pickups], np.int64)
        for p, pk in enumerate(scene.pickups):
            if pk.quantity not in ("velocity", "displacement"):
                continue  # strain has no rigid part; acceleration only during contact
            j, t = beam.node_index(pk.position_m)
            x = (1 - t) * r0[j] + t * r0[j + 1] + rest_arm(beam, pk.position_m, (0.0, *pk.surface_offset_m))
            if isinstance(pk.direction, str):
                k = MATERIAL_AXES[pk.direction]
                u = (1 - t) * quat_to_matrix(q0[j])[:, k] + t * quat_to_matrix(q0[j + 1])[:, k]
                u /= np.linalg.norm(u)
            else:
                u = np.asarray(pk.direction, float)
            w = inv_i @ np.cross(x - x_cm, u)  # u · (Ω × d) = Ω · (d × u) = (I⁻¹ (d × u)) · L_cm
            # L_cm = L − x_cm × P, so the P part is u/m − (x_cm × ·)ᵀ w = u/m + x_cm × w
            self.coefficients[p, :3] = w
            self.coefficients[p, 3:] = u / mass + np.cross(x_cm, w)
        self.decay_per_s = beam.loss_coefficients[0]  # air drag α: momentum ∝ e^{−α t}

    @staticmethod
    def applies(scene) -> bool:
        """Only a beam with both ends free moves as a rigid body."""
        b = scene.beam.boundary
        return b.left == "free" and b.right == "free"

    def subtract(self, pk: np.ndarray, n_steps: int, step0: int, ref: np.ndarray, dt_s: float) -> None:
        """Remove the rigid field from the per-step pickup signals ``pk[:n_steps]`` of
        global steps ``step0 …``, in place, allocating nothing.

        ``ref`` is ``(v, d, s)``: the field ``v`` (m/s) refreshed after global step
        ``s − 1``, and the displacement ``d`` (m) removed up to that step. The field
        decays by the drag, ``v e^{−α Δt k}`` at step ``s + k``; displacement pickups lose
        its running integral ``d + v Δt Σ_{i≤k} e^{−α Δt i}``. Both are functions of the
        global step only, so the output does not depend on how a render is cut.
        """
        subtract_rigid(pk, n_steps, step0, ref, self.code, self.decay_per_s * dt_s, dt_s)

    def refresh(self, ref: np.ndarray, step: int, dt_s: float, angular_momentum, linear_momentum) -> None:
        """Refresh ``ref`` (in place) after global step ``step − 1`` from the momenta now."""
        n_p = self.code.shape[0]
        k = float(step - 1 - int(ref[2 * n_p]))
        a = self.decay_per_s * dt_s
        ramp = (k + 1.0) if a == 0.0 else -math.expm1(-a * (k + 1.0)) / -math.expm1(-a)
        ref[n_p : 2 * n_p] += dt_s * ramp * ref[:n_p]  # the displacement removed so far
        ref[:n_p] = self.coefficients[:, :3] @ angular_momentum + self.coefficients[:, 3:] @ linear_momentum
        ref[2 * n_p] = step
