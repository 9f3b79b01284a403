"""A free beam's state split into its rigid motion and the elastic motion it carries
(docs/theory.md §10.5, docs/instrument.md).

An off-centre strike sets a free–free beam turning and flying. Its linear model is the
linearisation about rest, so a voice hands the linear model only the *elastic* part of
the state, measured in a frame ``G ∈ SE(3)`` that moves with the beam:
``H_j = G · H0_j · τ(δ_j)`` with ``δ`` mass-orthogonal to the rigid modes (``G`` found
by a few Newton steps ``G ← G τ(η)``, ``η = 𝕀⁻¹ Σ Bⱼᵀ 𝕁ⱼ δ_j`` the rigid part of the
current ``δ``). The velocities: ``ξ_j = Ad_{E_j⁻¹} ζ + (dτ⁻¹_{δ_j})⁻¹ δ̇_j``
(``E_j = G⁻¹ H_j``), ``ζ = 𝕀⁻¹ Ad*_G μ`` the body twist of ``G`` from the spatial
momentum ``μ`` (conserved but for the drag, docs/theory.md §3.9). The rigid motion
itself is then a free rigid body of the locked inertia: the centre of mass flies straight
and the beam turns about a fixed axis through it, both slowed by the drag, exactly when
the angular momentum about the centre lies along a principal axis (a planar run always);
:attr:`Split.misalignment` says how far it is from that.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
try:  # np.linalg.solve's LAPACK gufunc, into a buffer (private: NumPy 1.x and 2.x have it)
    from numpy.linalg import _umath_linalg
except ImportError:  # pragma: no cover - a NumPy without it allocates the result instead
    _umath_linalg = None

from ..model.beam import rest_configuration
from ..model.lie import matrix_to_quat, quat_to_matrix
from ._carried_kernels import ANCHOR_LEN, AXIS, CENTRE, OMEGA, ROT, VELOCITY, A_AFTER, A_BEFORE, S_, rigid_newton
from ._voice_kernels import cross_rows, dcayinv_rows, qmul_rows, quat_matrix_rows
from .rigid import _hat, locked_inertia, rest_adjoints


def cross(a, b, out=None):
    """Row-wise ``a × b`` of ``(n, 3)`` arrays (``np.cross`` without its overhead);
    ``out`` (n, 3): into it (``a`` may be one row)."""
    if out is not None:  # (a kernel of the same operations: no NumPy temporaries)
        cross_rows(a.reshape(-1, 3), b, out)
        return out
    a0, a1, a2, b0, b1, b2 = a[..., 0], a[..., 1], a[..., 2], b[..., 0], b[..., 1], b[..., 2]
    return np.stack([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0], -1)


def qmul(a, b, out=None):
    """Quaternion products of rows ``a ⊗ b`` (w first); ``out``: into it (n, 4), by a
    kernel of the same operations (``_voice_kernels.qmul_rows``: no NumPy temporaries)."""
    if out is not None:
        qmul_rows(np.ascontiguousarray(a), b, out)
        return out
    aw, av, bw, bv = a[:, :1], a[:, 1:], b[:, :1], b[:, 1:]
    return np.hstack([aw * bw - np.sum(av * bv, axis=1, keepdims=True), aw * bv + bw * av + cross(av, bv)])


_CONJ = np.array([1.0, -1.0, -1.0, -1.0])


def conj(q):
    return q * _CONJ


def cay_rows(x):
    """Cayley map of rows ``x = (ω, v)``: ``(n, 7)`` quaternion and translation (model.lie.cay_s)."""
    w, v = x[:, :3], x[:, 3:]
    ww = np.sum(w * w, axis=1, keepdims=True)
    s = 1.0 / np.sqrt(1.0 + 0.25 * ww)
    c = s * s
    t = c * (v + 0.5 * cross(w, v) + 0.25 * w * np.sum(w * v, axis=1, keepdims=True))
    return np.hstack([s, 0.5 * w * s, t])


def quat_matrices(q, out=None) -> np.ndarray:
    """Rotation matrices ``(n, 3, 3)`` of unit quaternion rows (``model.lie.quat_to_matrix``);
    ``out``: into it."""
    if out is not None:  # (a kernel of the same operations: no NumPy temporaries)
        quat_matrix_rows(q, out)
        return out
    w, x, y, z = q[:, 0], q[:, 1], q[:, 2], q[:, 3]
    return np.stack([
        np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], -1),
        np.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], -1),
        np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], -1),
    ], 1)  # fmt: skip


@dataclass(slots=True)  # (no per-instance dict: a hand-off inside process() makes one)
class Split:
    """A state split at one step: elastic ``delta, ddelta (n, 6)`` in the moving frame
    ``(R, p)`` (``x ↦ R x + p``), its body twist ``zeta (6,)``, and the rigid body:
    centre ``centre`` (m), its velocity ``velocity`` (m/s), spatial angular velocity
    ``omega`` (rad/s), kinetic ``energy_j`` and the ``misalignment`` (rad) of its
    angular momentum from a principal axis."""

    delta: np.ndarray
    ddelta: np.ndarray
    R: np.ndarray
    p: np.ndarray
    zeta: np.ndarray
    centre: np.ndarray
    velocity: np.ndarray
    omega: np.ndarray
    energy_j: float
    misalignment: float


class RigidFrame:
    """The rigid part of a free beam (rest geometry of ``beam``)."""

    def __init__(self, beam) -> None:
        self.B = rest_adjoints(beam)
        self.J = beam.node_mass_matrices()
        self.BJ = np.einsum("jai,jab->jib", self.B, self.J)  # Bⱼᵀ 𝕁ⱼ
        locked = locked_inertia(beam)
        self.inv_locked = np.linalg.inv(locked)
        self.mass = locked[3, 3]
        C = -locked[3:, :3] / self.mass  # P = m (V + Ω × c0): the block is −m ĉ0
        self.c0 = np.array([C[2, 1], C[0, 2], C[1, 0]])
        self.inertia_c = locked[:3, :3] + locked[:3, 3:] @ _hat(self.c0)  # about the centre (V = c0 × Ω)
        self.q0, self.r0 = rest_configuration(beam)
        self.R0 = quat_matrices(self.q0)
        self.mid = beam.nodes // 2

    def momentum(self, q, r, xi, into=None) -> tuple[np.ndarray, np.ndarray]:
        """Spatial momentum ``(L, P)`` (about the origin) of a state (``into``: the
        :meth:`scratch` its node-sized arrays are made in)."""
        b = self.scratch(len(q)) if into is None else into
        mu = np.einsum("jab,jb->ja", self.J, xi, out=b["mu"])
        R = quat_matrices(q, b["R"])
        P_j = np.einsum("jab,jb->ja", R, mu[:, 3:], out=b["P_j"])
        return np.einsum("jab,jb->a", R, mu[:, :3]) + cross(r, P_j, b["c"]).sum(0), P_j.sum(0)

    @staticmethod
    def scratch(n: int) -> dict:
        """The node-sized arrays of a :meth:`split` of ``n`` nodes (a voice makes them at
        build: its hand-off inside ``process()`` then allocates nothing of the mesh's size)."""
        shapes = {"G": (7,), "delta": (n, 6), "ddelta": (n, 6), "qe": (n, 4), "r_p": (n, 3), "re": (n, 3), "mu": (n, 6),
                  "R": (n, 3, 3), "P_j": (n, 3), "c": (n, 3), "c1": (1, 3), "Re": (n, 3, 3), "w": (n, 3), "v": (n, 3), "xr": (n, 6),
                  "D": (n, 6, 6)}
        return {k: np.zeros(s) for k, s in shapes.items()}  # fmt: skip

    def split(self, q, r, xi, into=None) -> Split:
        """Split a state ``q (n, 4), r (n, 3), xi (n, 6)`` (module doc); ``into``: a
        :meth:`scratch` to make it in (its ``delta``, ``ddelta`` are the split's then)."""
        b = self.scratch(len(q)) if into is None else into
        G, delta = b["G"], b["delta"]
        G[:] = 0.0
        rigid_newton(q, r, self.q0, self.r0, self.BJ, self.inv_locked, self.mid, 1e-12, G, delta)
        qG, pG = G[None, :4], G[4:]
        RG = quat_to_matrix(G[:4])
        qe, re = qmul(conj(qG), q, b["qe"]), np.matmul(np.subtract(r, pG, out=b["r_p"]), RG, out=b["re"])
        L, P = self.momentum(q, r, xi, b)
        c1 = b["c1"]  # (a cross product of two 3-vectors by the kernel: NumPy's 0-d temporaries hold ~1 kB)
        zeta = self.inv_locked @ np.concatenate([RG.T @ (L - cross(pG, P.reshape(1, 3), c1)[0]), RG.T @ P])
        Re = quat_matrices(qe, b["Re"])  # E_j = G⁻¹ H_j: Ad_{E⁻¹} ζ = (Rᵀ Ω, Rᵀ (V + Ω × r))
        rigid = b["xr"]  # (then xi − rigid, in place)
        rigid[:, :3] = np.matmul(Re.transpose(0, 2, 1), zeta[:3], out=b["w"])
        v = np.add(zeta[3:], cross(zeta[:3], re, b["v"]), out=b["v"])
        rigid[:, 3:] = np.einsum("jba,jb->ja", Re, v, out=b["w"])
        D = b["D"]
        dcayinv_rows(delta, D)
        ddelta = np.einsum("jik,jk->ji", D, np.subtract(xi, rigid, out=rigid), out=b["ddelta"])
        centre = RG @ self.c0 + pG
        L_c = L - cross(centre, P.reshape(1, 3), c1)[0]
        l_b = RG.T @ L_c
        w_b = np.linalg.solve(self.inertia_c, l_b)
        den = np.linalg.norm(w_b) * np.linalg.norm(l_b)
        mis = float(np.arcsin(min(1.0, np.linalg.norm(cross(w_b, l_b.reshape(1, 3), c1)[0]) / den))) if den > 0 else 0.0
        energy = 0.5 * (P @ P / self.mass + w_b @ l_b)
        return Split(delta, ddelta, RG, pG, zeta, centre, P / self.mass, RG @ w_b, float(energy), mis)


def solve_rows(D, b, out):
    """``out[j] = D[j]⁻¹ b[j]`` of rows ``D (n, 6, 6)``, ``b (n, 6)`` into ``out (n, 6)``:
    ``np.linalg.solve``'s LAPACK gufunc, so its bits, without its result array and error
    state (2.5 kB a call at n = 25, inside ``process()``; ``D = dτ⁻¹`` is never singular)."""
    if _umath_linalg is None:
        out[:] = np.linalg.solve(D, b[:, :, None])[:, :, 0]
    else:
        _umath_linalg.solve(D, b[:, :, None], out=(out[:, :, None],), signature="dd->d")
    return out


def compose(q0, r0, R0, delta, ddelta, R=None, p=None, zeta=None):
    """The state ``(q, r, xi)`` of rows ``H_j = G H0_j τ(δ_j)``,
    ``ξ_j = (dτ⁻¹_{δ_j})⁻¹ δ̇_j + Ad_{E_j⁻¹} ζ`` (``E_j = H0_j τ(δ_j)``): elastic
    ``delta, ddelta`` carried by the frame ``G = (R, p)`` moving with body twist ``zeta``
    (none: at rest), the inverse of :meth:`RigidFrame.split`."""
    t = cay_rows(delta)
    qe = qmul(q0, t[:, :4])
    re = r0 + np.einsum("jab,jb->ja", R0, t[:, 4:])
    D = np.empty((len(delta), 6, 6))
    dcayinv_rows(delta, D)
    xi = solve_rows(D, ddelta, np.empty((len(delta), 6)))
    if R is None:
        return qe, re, xi
    Re = quat_matrices(qe)
    xi += np.hstack([Re.transpose(0, 2, 1) @ zeta[:3], np.einsum("jba,jb->ja", Re, zeta[3:] + cross(zeta[:3], re))])
    return qmul(matrix_to_quat(R)[None], qe), re @ R.T + p, xi


def anchor_array(split: Split, step: int, decay_per_step: float, dt_s: float) -> np.ndarray:
    """The anchor of ``_carried_kernels.pose_at`` for a split taken at global ``step``."""
    a = np.zeros(ANCHOR_LEN)
    w = float(np.linalg.norm(split.omega))
    a[S_], a[A_BEFORE], a[A_AFTER] = step, decay_per_step, decay_per_step
    a[OMEGA] = w * dt_s
    a[AXIS : AXIS + 3] = split.omega / w if w > 0 else (0.0, 0.0, 1.0)
    a[CENTRE : CENTRE + 3] = split.centre
    a[VELOCITY : VELOCITY + 3] = split.velocity * dt_s
    a[ROT:] = split.R.ravel()
    return a


def point_modes(beam, pickups, phi, R0) -> np.ndarray:
    """``(P, 6, modes)``: per unit of each mode, the elastic rotation (body frame, rad)
    and translation (rest frame, m) at each pickup's point, interpolated between its two
    nodes as the pickups read them."""
    shapes = phi.reshape(beam.nodes, 6, -1)
    out = np.zeros((len(pickups), 6, shapes.shape[2]))
    for p, pk in enumerate(pickups):
        j, t = beam.node_index(pk.position_m)
        out[p, :3] = (1 - t) * shapes[j, :3] + t * shapes[j + 1, :3]
        out[p, 3:] = (1 - t) * R0[j] @ shapes[j, 3:] + t * R0[j + 1] @ shapes[j + 1, 3:]
    return out


def carries(pickups) -> bool:
    """Pickups a carried linear voice reads exactly (to first order): strain, or
    velocity and displacement along a spatial direction or a material axis, on the axis
    (no surface offset). Not acceleration (a turn's centripetal part)."""
    return all(pk.quantity == "strain" or (pk.quantity in ("velocity", "displacement")
               and not np.any(pk.surface_offset_m)) for pk in pickups)  # fmt: skip

