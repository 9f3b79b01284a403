"""The rigid-body motion a free–free beam's pickups would hear, from its momentum.

A strike sets a free beam moving as a whole. Its pickups then read the vibration plus
the rigid-body velocity field ``V + Ω × (x − x_cm)``, a step at the strike that the
output high-pass turns into a sub-40 Hz bump. The spatial momentum ``(L, P)`` is
conserved (docs/theory.md §3.9) but for the air drag, which lets it decay by
``e^{−αΔt}`` per step (``e^{−(α+α_d)Δt}`` under a damper's extra drag α_d), so the
rigid field follows from it: ``(Ω, V) = 𝕀⁻¹ (L, P)``, 𝕀 the locked inertia of the
nodes' own 6×6 inertias (``Beam.node_mass_matrices``, end offsets included) in the rest
geometry; that is the mass-orthogonal projection onto the linear model's rigid modes
(what an instrument's linear voice drops). :class:`RigidBodyField` gives, for every pickup, the
rigid velocity along its direction per unit momentum; the Synth subtracts it (and its
time integral for displacement pickups), refreshed from the scheme's momentum while
an excitation acts (on a fine grid of frames, and once it ends) and on a coarse
grid otherwise.
"""
from __future__ import annotations

import math

import numpy as np

from ..audio._pickup_kernels import subtract_rigid
from ..audio.pickup import MATERIAL_AXES
from ..model.beam import rest_configuration
from ..model.lie import quat_to_matrix
from ..model.loads import LoadMap

def rest_arm(beam, position_m: float, offset) -> np.ndarray:
    """A body-frame offset (m) at a point of the beam, turned by the rest rotation there."""
    if not np.any(offset):
        return np.zeros(3)
    q0, _ = rest_configuration(beam)
    j, t = beam.node_index(position_m)
    return ((1 - t) * quat_to_matrix(q0[j]) + t * quat_to_matrix(q0[j + 1])) @ np.asarray(offset, float)


def excitation_load_map(beam, excitations) -> LoadMap:
    """The load map of these excitations, channel ``i`` for the ``i``-th; off the axis
    the contact's arm ``r`` (:func:`rest_arm`) adds the moment ``r × F``."""
    rows = [load_rows(beam, e) for e in excitations]
    if not rows:
        return LoadMap.empty()
    chan = [np.full(len(nodes), i, np.int64) for i, (nodes, _) in enumerate(rows)]
    return LoadMap(np.concatenate([n for n, _ in rows]), np.concatenate([v for _, v in rows]), np.concatenate(chan))


def load_rows(beam, e) -> tuple[np.ndarray, np.ndarray]:
    """The rows of one excitation's load map: its nodes ``(k,)`` and their spatial
    wrenches per unit signal ``(k, 6)`` (:meth:`~reissner_audio.model.loads.LoadMap.add`)."""
    arm = rest_arm(beam, e.position_m, (0.0, *e.surface_offset_m))
    lm = LoadMap.empty()
    lm.add(beam, e.position_m, np.asarray(e.direction), 0, e.width_m, e.name + ".position_m", np.cross(arm, e.direction))
    return lm.node, lm.vec


def _hat(v) -> np.ndarray:
    """The cross-product matrix: ``_hat(a) @ b = a × b``."""
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


def rest_adjoints(beam) -> np.ndarray:
    """``(nodes, 6, 6)``: ``Ad_{H0_j⁻¹}``, the body velocity ``(ω, v)`` of node j at rest
    when the beam moves rigidly with spatial twist ``(Ω, V)`` (point velocity
    ``V + Ω × x``): ``ω = Rⱼᵀ Ω``, ``v = Rⱼᵀ (V − r̂ⱼ Ω)``. Its columns are the rigid modes."""
    q0, r0 = rest_configuration(beam)
    B = np.zeros((beam.nodes, 6, 6))
    for j, (q, r) in enumerate(zip(q0, r0)):
        R = quat_to_matrix(q)
        B[j, :3, :3] = R.T
        B[j, 3:, :3] = -R.T @ _hat(r)
        B[j, 3:, 3:] = R.T
    return B


def locked_inertia(beam) -> np.ndarray:
    """The locked inertia 𝕀 = Σ Bⱼᵀ 𝕁ⱼ Bⱼ (6×6, about the origin, ``(L, P) = 𝕀 (Ω, V)``)
    of the nodes' own inertias (``Beam.node_mass_matrices``, the schemes' and the
    linear model's, end offsets included), ``B`` the :func:`rest_adjoints`."""
    B = rest_adjoints(beam)
    return np.einsum("jai,jab,jbk->ik", B, beam.node_mass_matrices(), B)


REFRESH_FRAMES = 1024  # grid (output frames) of the momentum refresh between excitations
#: Grid (output frames) of the refresh while a load or a hammer acts (and once it ends).
TRACK_FRAMES = 16
#: Grid (output frames) of the refresh under a load without an end (a live force).
UNBOUNDED_REFRESH_FRAMES = 256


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
        locked = locked_inertia(beam)
        inv_locked = np.linalg.inv(locked)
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
            # u · (V + Ω × x) = (x × u, u) · (Ω, V), and (Ω, V) = 𝕀⁻¹ (L, P)
            self.coefficients[p] = inv_locked.T @ np.concatenate([np.cross(x, u), u])
        self.beam_drag_per_s = beam.loss_coefficients[0]  # air drag α: momentum ∝ e^{−α t}
        self.decay_per_s = self.beam_drag_per_s  # plus a damper's (set_extra_drag)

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
        decays by the drag, ``v e^{−α Δt (k+1)}`` in the record of step ``s + k`` (after
        the step); displacement pickups lose its running integral
        ``d + v Δt Σ_{i≤k} e^{−α Δt (i+1)}``. Both are functions of the
        global step only, so the output does not depend on how a render is cut.
        """
        subtract_rigid(pk, n_steps, step0, ref, self.code, self.decay_per_s * dt_s, dt_s)

    def refresh(self, ref: np.ndarray, step: int, dt_s: float, angular_momentum, linear_momentum) -> None:
        """Refresh ``ref`` (in place) after global step ``step − 1`` from the momenta now."""
        n_p = self.code.shape[0]
        self.rebase(ref, step, dt_s)
        ref[:n_p] = self.coefficients[:, :3] @ angular_momentum + self.coefficients[:, 3:] @ linear_momentum

    def rebase(self, ref: np.ndarray, step: int, dt_s: float) -> None:
        """Move ``ref`` (in place) to global step ``step`` without new momenta: the field
        decayed by the drag so far, the displacement removed up to step ``step − 1``
        (what :meth:`subtract` removes is unchanged; a drag change then starts there)."""
        n_p = self.code.shape[0]
        k = float(step - 1 - int(ref[2 * n_p]))
        a = self.decay_per_s * dt_s
        ramp = (k + 1.0) if a == 0.0 else math.exp(-a) * (-math.expm1(-a * (k + 1.0)) / -math.expm1(-a))
        ref[n_p : 2 * n_p] += dt_s * ramp * ref[:n_p]  # the displacement removed so far
        ref[:n_p] *= math.exp(-a * (k + 1.0))
        ref[2 * n_p] = step

    def set_extra_drag(self, ref: np.ndarray, step: int, dt_s: float, alpha_per_s: float) -> None:
        """A damper's extra drag (1/s) from global step ``step`` on: the momentum, so the
        field, decays by ``e^{−(α + α_extra) Δt}`` per step from there."""
        self.rebase(ref, step, dt_s)
        self.decay_per_s = self.beam_drag_per_s + float(alpha_per_s)


def refresh_piece(f: int, frames: int, fs: float, dt_s: float, loads, pending, hammers) -> tuple[int, int]:
    """``(m, end)``: the frames of a free beam's next piece from output frame ``f`` (at
    most ``frames``) and the frame after which the rigid field is refreshed next.

    While a hammer may touch the beam, one frame (its contact's end is not known ahead);
    while a load of known span acts, up to the next point of the TRACK_FRAMES grid, the
    frame after its end or the next excitation's start; else up to the next point of the
    REFRESH_FRAMES grid (UNBOUNDED_REFRESH_FRAMES under a load without an end, a live
    force) or the next start. Those points depend on the schedule only (a block boundary
    cuts a piece without moving them), so the refreshes are the same however a render
    is cut into blocks. ``loads``: the excitations with a load signal; ``pending``: the
    queued ``(time_s, seq, Strike)``, sorted; ``hammers``: ``(phase, start step)`` each.
    """
    # the frames (first, last) in which something may push the beam
    spans = [(math.floor(e.time_s * fs), math.floor(e.end_s * fs)) for e in loads if e.end_s < np.inf]
    for t_s, _, x in pending:  # queued strikes count from their start, as if already built
        if math.floor(t_s * fs) > f + frames:
            break
        spans.append((math.floor(t_s * fs), math.floor(x.end_s * fs)))
    touching = False
    for phase, start_step in hammers:  # in contact now, or still to come
        start = math.floor(start_step * dt_s * fs)
        if phase == 1.0 or (phase == 0.0 and start <= f):
            touching = True
        elif phase != 2.0:
            spans.append((start, math.inf))
    ahead = [a for a, _ in spans if a > f]
    acting = [b for a, b in spans if a <= f <= b]
    grid = UNBOUNDED_REFRESH_FRAMES if any(e.end_s == np.inf for e in loads) else REFRESH_FRAMES
    if touching:
        end = f + 1
    elif acting:
        end = min([f + TRACK_FRAMES - f % TRACK_FRAMES] + [b + 1 for b in acting] + ahead)
    else:
        end = min([f + grid - f % grid] + ahead)
    return min(frames, end - f), (end if touching or acting else f + grid - f % grid)
