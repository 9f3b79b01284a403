"""SE(3) algebra: twists, wrenches, the Cayley map and its differential (docs/theory.md §1, §3).

Two layers live here.

* Scalar helpers (names ending in ``_s``) take and return tuples of floats. They are
  what the time-stepping kernels call in their inner loops: numba keeps the tuples in
  registers, so nothing is allocated.
* Array functions (``hat``, ``ad``, ``coad``, ``cayley``, ``cayley_inv``,
  ``dcayinv_T``, ``exp_se3``, ``log_se3``, ...) wrap them for tests and set-up code.

Conventions (docs/theory.md §1): a twist is ``xi = (omega, v)`` (angular first), a wrench
``mu = (m, f)``; a configuration is ``H = (R, r)`` with ``R`` stored as a unit
quaternion ``q = (w, x, y, z)`` that maps body to spatial vectors.
"""
from __future__ import annotations

import math

import numpy as np

from .._numba import helper, kernel

# --------------------------------------------------------------------------- 3-vectors


@helper
def cross_s(a0, a1, a2, b0, b1, b2):
    """Cross product ``a × b`` of two 3-vectors given by components."""
    return a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0


# -------------------------------------------------------------------------- quaternions


@helper
def qmul_s(aw, ax, ay, az, bw, bx, by, bz):
    """Hamilton product ``a ⊗ b`` (rotation ``R(a) R(b)``)."""
    return (
        aw * bw - ax * bx - ay * by - az * bz,
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
    )


@helper
def qconjmul_s(aw, ax, ay, az, bw, bx, by, bz):
    """``conj(a) ⊗ b`` (rotation ``R(a)ᵀ R(b)``)."""
    return qmul_s(aw, -ax, -ay, -az, bw, bx, by, bz)


@helper
def qrot_s(qw, qx, qy, qz, v0, v1, v2):
    """Rotate a body vector to the spatial frame, ``R(q) v`` (q a unit quaternion)."""
    # v + 2 w (u × v) + 2 u × (u × v), u = vector part
    t0, t1, t2 = cross_s(qx, qy, qz, v0, v1, v2)
    t0 *= 2.0
    t1 *= 2.0
    t2 *= 2.0
    c0, c1, c2 = cross_s(qx, qy, qz, t0, t1, t2)
    return v0 + qw * t0 + c0, v1 + qw * t1 + c1, v2 + qw * t2 + c2


@helper
def qrotT_s(qw, qx, qy, qz, v0, v1, v2):
    """Rotate a spatial vector to the body frame, ``R(q)ᵀ v``."""
    return qrot_s(qw, -qx, -qy, -qz, v0, v1, v2)


# ------------------------------------------------------------------- Cayley map (§3)


@helper
def cay_s(w0, w1, w2, v0, v1, v2):
    """Cayley map ``τ(x)`` of ``x = (ω, v)``: returns the quaternion and translation.

    Rotation: quaternion ``(1, ω/2)/√(1+|ω|²/4)``; translation
    ``4/(4+|ω|²) (v + ½ ω×v + ¼ ω (ω·v))`` (docs/theory.md §3).
    """
    ww = w0 * w0 + w1 * w1 + w2 * w2
    s = 1.0 / math.sqrt(1.0 + 0.25 * ww)
    c = s * s  # = 4/(4+|ω|²)
    wv = w0 * v0 + w1 * v1 + w2 * v2
    x0, x1, x2 = cross_s(w0, w1, w2, v0, v1, v2)
    return (
        s,
        0.5 * w0 * s,
        0.5 * w1 * s,
        0.5 * w2 * s,
        c * (v0 + 0.5 * x0 + 0.25 * w0 * wv),
        c * (v1 + 0.5 * x1 + 0.25 * w1 * wv),
        c * (v2 + 0.5 * x2 + 0.25 * w2 * wv),
    )


@helper
def cayinv_s(qw, qx, qy, qz, p0, p1, p2):
    """Inverse Cayley map of ``G = (R(q), p)``: ``ω = 2 q_vec/q_w``, ``v = p − ½ ω×p``.

    The sign of ``q`` is irrelevant (``q`` and ``−q`` give the same ω). Undefined for a
    half-turn (``q_w = 0``).
    """
    inv = 2.0 / qw
    w0 = qx * inv
    w1 = qy * inv
    w2 = qz * inv
    c0, c1, c2 = cross_s(w0, w1, w2, p0, p1, p2)
    return w0, w1, w2, p0 - 0.5 * c0, p1 - 0.5 * c1, p2 - 0.5 * c2


@helper
def dcayinvT_s(w0, w1, w2, v0, v1, v2, m0, m1, m2, f0, f1, f2):
    """``D(x)ᵀ μ`` with ``D(x) = dτ⁻¹_x`` right-trivialised, ``x = (ω, v)``, ``μ = (m, f)``.

    ``D(x)ᵀ (m, f) = (m + ½ ω×m + ¼ ω(ω·m) + ½ v×g, g)``, ``g = f + ½ ω×f``
    (docs/theory.md §3).
    """
    a0, a1, a2 = cross_s(w0, w1, w2, f0, f1, f2)
    g0 = f0 + 0.5 * a0
    g1 = f1 + 0.5 * a1
    g2 = f2 + 0.5 * a2
    b0, b1, b2 = cross_s(w0, w1, w2, m0, m1, m2)
    wm = 0.25 * (w0 * m0 + w1 * m1 + w2 * m2)
    c0, c1, c2 = cross_s(v0, v1, v2, g0, g1, g2)
    return (
        m0 + 0.5 * b0 + wm * w0 + 0.5 * c0,
        m1 + 0.5 * b1 + wm * w1 + 0.5 * c1,
        m2 + 0.5 * b2 + wm * w2 + 0.5 * c2,
        g0,
        g1,
        g2,
    )


@helper
def dcayinvT_pair_s(w0, w1, w2, v0, v1, v2, m0, m1, m2, f0, f1, f2):
    """``D(x)ᵀ μ`` and ``D(−x)ᵀ μ`` together (they share every product).

    With ``a = ω×f``, ``b = ω×m``, ``c1 = v×f``, ``c2 = v×a``:
    ``D(±x)ᵀμ = (m + ¼ω(ω·m) + ¼ c2 ± ½(b + c1), f ± ½ a)``.
    """
    a0, a1, a2 = cross_s(w0, w1, w2, f0, f1, f2)
    b0, b1, b2 = cross_s(w0, w1, w2, m0, m1, m2)
    c0, c1, c2 = cross_s(v0, v1, v2, f0, f1, f2)
    d0, d1, d2 = cross_s(v0, v1, v2, a0, a1, a2)
    wm = 0.25 * (w0 * m0 + w1 * m1 + w2 * m2)
    e0 = m0 + wm * w0 + 0.25 * d0
    e1 = m1 + wm * w1 + 0.25 * d1
    e2 = m2 + wm * w2 + 0.25 * d2
    o0, o1, o2 = 0.5 * (b0 + c0), 0.5 * (b1 + c1), 0.5 * (b2 + c2)
    h0, h1, h2 = 0.5 * a0, 0.5 * a1, 0.5 * a2
    return (
        (e0 + o0, e1 + o1, e2 + o2, f0 + h0, f1 + h1, f2 + h2),
        (e0 - o0, e1 - o1, e2 - o2, f0 - h0, f1 - h1, f2 - h2),
    )


# ------------------------------------------------------------------ array functions


def _vec6(x: np.ndarray) -> np.ndarray:
    x = np.asarray(x, dtype=np.float64)
    if x.shape != (6,):
        raise ValueError(f"expected a 6-vector (omega, v), got shape {x.shape}")
    return x


def skew(w: np.ndarray) -> np.ndarray:
    """The 3×3 matrix ``ŵ`` with ``ŵ a = w × a``."""
    w = np.asarray(w, dtype=np.float64)
    return np.array([[0.0, -w[2], w[1]], [w[2], 0.0, -w[0]], [-w[1], w[0], 0.0]])


def hat(xi: np.ndarray) -> np.ndarray:
    """4×4 matrix of a twist: ``hat(ω, v) = [[ω̂, v], [0, 0]]``."""
    xi = _vec6(xi)
    out = np.zeros((4, 4))
    out[:3, :3] = skew(xi[:3])
    out[:3, 3] = xi[3:]
    return out


def vee(X: np.ndarray) -> np.ndarray:
    """Inverse of :func:`hat` (reads the skew part and the last column)."""
    X = np.asarray(X, dtype=np.float64)
    return np.array([X[2, 1], X[0, 2], X[1, 0], X[0, 3], X[1, 3], X[2, 3]])


def ad(xi: np.ndarray, eta: np.ndarray) -> np.ndarray:
    """``ad_ξ η = (ω1×ω2, ω1×v2 − ω2×v1)``."""
    xi, eta = _vec6(xi), _vec6(eta)
    w1, v1, w2, v2 = xi[:3], xi[3:], eta[:3], eta[3:]
    return np.concatenate([np.cross(w1, w2), np.cross(w1, v2) - np.cross(w2, v1)])


def coad(xi: np.ndarray, mu: np.ndarray) -> np.ndarray:
    """``ad*_ξ μ = (m×ω + f×v, f×ω)`` (the transpose of ``ad_ξ``)."""
    xi, mu = _vec6(xi), _vec6(mu)
    w, v, m, f = xi[:3], xi[3:], mu[:3], mu[3:]
    return np.concatenate([np.cross(m, w) + np.cross(f, v), np.cross(f, w)])


def ad_matrix(xi: np.ndarray) -> np.ndarray:
    """6×6 matrix of ``ad_ξ``."""
    xi = _vec6(xi)
    out = np.zeros((6, 6))
    out[:3, :3] = skew(xi[:3])
    out[3:, 3:] = skew(xi[:3])
    out[3:, :3] = skew(xi[3:])
    return out


def quat_to_matrix(q: np.ndarray) -> np.ndarray:
    """Rotation matrix of a unit quaternion ``(w, x, y, z)``."""
    w, x, y, z = np.asarray(q, dtype=np.float64)
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


def matrix_to_quat(R: np.ndarray) -> np.ndarray:
    """Unit quaternion ``(w, x, y, z)`` with ``w ≥ 0`` of a rotation matrix (Shepperd)."""
    R = np.asarray(R, dtype=np.float64)
    tr = np.trace(R)
    cands = np.array([tr, R[0, 0], R[1, 1], R[2, 2]])
    k = int(np.argmax(cands))
    if k == 0:
        w = 0.5 * math.sqrt(1.0 + tr)
        q = [w, (R[2, 1] - R[1, 2]) / (4 * w), (R[0, 2] - R[2, 0]) / (4 * w), (R[1, 0] - R[0, 1]) / (4 * w)]
    elif k == 1:
        x = 0.5 * math.sqrt(1.0 + 2 * R[0, 0] - tr)
        q = [(R[2, 1] - R[1, 2]) / (4 * x), x, (R[0, 1] + R[1, 0]) / (4 * x), (R[0, 2] + R[2, 0]) / (4 * x)]
    elif k == 2:
        y = 0.5 * math.sqrt(1.0 + 2 * R[1, 1] - tr)
        q = [(R[0, 2] - R[2, 0]) / (4 * y), (R[0, 1] + R[1, 0]) / (4 * y), y, (R[1, 2] + R[2, 1]) / (4 * y)]
    else:
        z = 0.5 * math.sqrt(1.0 + 2 * R[2, 2] - tr)
        q = [(R[1, 0] - R[0, 1]) / (4 * z), (R[0, 2] + R[2, 0]) / (4 * z), (R[1, 2] + R[2, 1]) / (4 * z), z]
    q = np.array(q)
    return q if q[0] >= 0 else -q


def se3_matrix(q: np.ndarray, r: np.ndarray) -> np.ndarray:
    """4×4 homogeneous matrix of ``H = (R(q), r)``."""
    out = np.eye(4)
    out[:3, :3] = quat_to_matrix(q)
    out[:3, 3] = r
    return out


def coad_group_inv(q: np.ndarray, r: np.ndarray, mu: np.ndarray) -> np.ndarray:
    """``Ad*_{H⁻¹} (m, f) = (R m + r × R f, R f)``: body wrench to spatial frame."""
    mu = _vec6(mu)
    R = quat_to_matrix(q)
    Rf = R @ mu[3:]
    return np.concatenate([R @ mu[:3] + np.cross(r, Rf), Rf])


def cayley(x: np.ndarray) -> np.ndarray:
    """Cayley map ``τ(x) = (I − x̂/2)⁻¹ (I + x̂/2)`` as a 4×4 matrix."""
    c = cay_s(*_vec6(x))
    return se3_matrix(np.array(c[:4]), np.array(c[4:]))


def cayley_inv(G: np.ndarray) -> np.ndarray:
    """Inverse of :func:`cayley` for a 4×4 SE(3) matrix (rotation below a half-turn)."""
    G = np.asarray(G, dtype=np.float64)
    q = matrix_to_quat(G[:3, :3])
    return np.array(cayinv_s(q[0], q[1], q[2], q[3], G[0, 3], G[1, 3], G[2, 3]))


def dcayinv_T(x: np.ndarray, mu: np.ndarray) -> np.ndarray:
    """``D(x)ᵀ μ``: transpose of the right-trivialised inverse differential of τ."""
    return np.array(dcayinvT_s(*_vec6(x), *_vec6(mu)))


def dcayinv_matrix(x: np.ndarray) -> np.ndarray:
    """6×6 matrix of ``D(x) = dτ⁻¹_x`` (right-trivialised)."""
    cols = [dcayinv_T(x, e) for e in np.eye(6)]
    return np.array(cols)  # rows are D(x)ᵀ e_k, i.e. this is D(x)


# ------------------------------------------------------------- exponential map


@kernel
def _so3_coeffs(theta):
    """``(sin θ/θ, (1−cos θ)/θ², (θ − sin θ)/θ³)`` with series below θ = 1e-2."""
    if theta < 1e-2:
        t2 = theta * theta
        a = 1.0 - t2 / 6.0 * (1.0 - t2 / 20.0)
        b = 0.5 - t2 / 24.0 * (1.0 - t2 / 30.0)
        c = 1.0 / 6.0 - t2 / 120.0 * (1.0 - t2 / 42.0)
        return a, b, c
    s = math.sin(theta)
    return s / theta, (1.0 - math.cos(theta)) / (theta * theta), (theta - s) / theta**3


def exp_se3(xi: np.ndarray) -> np.ndarray:
    """Group exponential of a twist as a 4×4 matrix (Rodrigues, series near zero)."""
    xi = _vec6(xi)
    w, v = xi[:3], xi[3:]
    theta = float(np.linalg.norm(w))
    a, b, c = _so3_coeffs(theta)
    W = skew(w)
    W2 = W @ W
    out = np.eye(4)
    out[:3, :3] = np.eye(3) + a * W + b * W2
    out[:3, 3] = (np.eye(3) + b * W + c * W2) @ v
    return out


def log_se3(G: np.ndarray) -> np.ndarray:
    """Group logarithm of a 4×4 SE(3) matrix (rotation angle below π)."""
    G = np.asarray(G, dtype=np.float64)
    q = matrix_to_quat(G[:3, :3])
    s = float(np.linalg.norm(q[1:]))
    theta = 2.0 * math.atan2(s, q[0])
    w = q[1:] * (theta / s) if s > 1e-300 else 2.0 * q[1:]
    W = skew(w)
    if theta < 1e-2:
        t2 = theta * theta
        d = 1.0 / 12.0 + t2 / 720.0 + t2 * t2 / 30240.0
    else:
        # 1 − cos θ = 2 sin²(θ/2) avoids the cancellation just above the series switch
        half = 0.5 * theta
        d = (1.0 - half * math.cos(half) / math.sin(half)) / (theta * theta)
    Vinv = np.eye(3) - 0.5 * W + d * (W @ W)
    return np.concatenate([w, Vinv @ G[:3, 3]])


# --------------------------------------------------- exponential strain map (§3)

# B_k / k! for even k = 2 … 16 (Bernoulli numbers): dexp⁻¹_x = Σ_k B_k/k! ad_x^k
_BERNOULLI_OVER_FACTORIAL = (
    1.0 / 12.0,
    -1.0 / 720.0,
    1.0 / 30240.0,
    -1.0 / 1209600.0,
    1.0 / 47900160.0,
    -691.0 / 1307674368000.0,
    1.0 / 74724249600.0,
    -3617.0 / 10670622842880000.0,
)


@helper
def logrel_s(qw, qx, qy, qz, p0, p1, p2):
    """Group logarithm of ``G = (R(q), p)``, ``q_w ≥ 0``: returns ``x = (ω, v)``.

    ``ω = θ n`` from the quaternion, ``v = V⁻¹ p`` with
    ``V⁻¹ = I − ½ ω̂ + d ω̂²``, ``d = (1 − (θ/2) cot(θ/2))/θ²`` (series near 0).
    """
    s = math.sqrt(qx * qx + qy * qy + qz * qz)
    if s < 1e-4:
        k = 2.0 / qw * (1.0 - s * s / (3.0 * qw * qw))
    else:
        k = 2.0 * math.atan2(s, qw) / s
    w0, w1, w2 = k * qx, k * qy, k * qz
    t2 = w0 * w0 + w1 * w1 + w2 * w2
    if t2 < 1e-4:
        d = 1.0 / 12.0 + t2 / 720.0 + t2 * t2 / 30240.0
    else:
        half = 0.5 * math.sqrt(t2)
        d = (1.0 - half * math.cos(half) / math.sin(half)) / t2
    c0, c1, c2 = cross_s(w0, w1, w2, p0, p1, p2)
    e0, e1, e2 = cross_s(w0, w1, w2, c0, c1, c2)
    return w0, w1, w2, p0 - 0.5 * c0 + d * e0, p1 - 0.5 * c1 + d * e1, p2 - 0.5 * c2 + d * e2


@helper
def coad_s(w0, w1, w2, v0, v1, v2, m0, m1, m2, f0, f1, f2):
    """``ad*_(ω,v)(m, f) = (m×ω + f×v, f×ω)``."""
    a0, a1, a2 = cross_s(m0, m1, m2, w0, w1, w2)
    b0, b1, b2 = cross_s(f0, f1, f2, v0, v1, v2)
    c0, c1, c2 = cross_s(f0, f1, f2, w0, w1, w2)
    return a0 + b0, a1 + b1, a2 + b2, c0, c1, c2


@helper
def dexpinvT_pair_s(w0, w1, w2, v0, v1, v2, m0, m1, m2, f0, f1, f2):
    """``(dexp⁻¹_x)ᵀ μ`` and ``(dexp⁻¹_{−x})ᵀ μ`` (right-trivialised), by the Bernoulli
    series ``Σ B_k/k! (ad*_x)^k μ`` to order 16 (relative error below 1e-13 for
    rotations under 1 rad). The two share every even term; only ``B_1 = −½`` flips."""
    a0, a1, a2, a3, a4, a5 = coad_s(w0, w1, w2, v0, v1, v2, m0, m1, m2, f0, f1, f2)
    h0, h1, h2, h3, h4, h5 = 0.5 * a0, 0.5 * a1, 0.5 * a2, 0.5 * a3, 0.5 * a4, 0.5 * a5
    s0, s1, s2, s3, s4, s5 = m0, m1, m2, f0, f1, f2
    for c in _BERNOULLI_OVER_FACTORIAL:
        # a holds (ad*)^(k−1) μ; one application gives the even power k
        a0, a1, a2, a3, a4, a5 = coad_s(w0, w1, w2, v0, v1, v2, a0, a1, a2, a3, a4, a5)
        s0 += c * a0
        s1 += c * a1
        s2 += c * a2
        s3 += c * a3
        s4 += c * a4
        s5 += c * a5
        a0, a1, a2, a3, a4, a5 = coad_s(w0, w1, w2, v0, v1, v2, a0, a1, a2, a3, a4, a5)
    return (s0 - h0, s1 - h1, s2 - h2, s3 - h3, s4 - h4, s5 - h5), (s0 + h0, s1 + h1, s2 + h2, s3 + h3, s4 + h4, s5 + h5)


def dexpinv_T(x: np.ndarray, mu: np.ndarray) -> np.ndarray:
    """``(dexp⁻¹_x)ᵀ μ`` (right-trivialised inverse differential of the exponential)."""
    return np.array(dexpinvT_pair_s(*_vec6(x), *_vec6(mu))[0])


def log_rel(G: np.ndarray) -> np.ndarray:
    """Group logarithm of a 4×4 SE(3) matrix via the kernel helper (angle below π)."""
    G = np.asarray(G, dtype=np.float64)
    q = matrix_to_quat(G[:3, :3])
    return np.array(logrel_s(q[0], q[1], q[2], q[3], G[0, 3], G[1, 3], G[2, 3]))
