"""SE(3) algebra (reissner_audio.model.lie) against independent references (docs/theory.md §1, §3).

References are scipy.linalg.expm / logm, finite differences and the definitions written
out with numpy; nothing here is checked against another function of the module alone.
"""
import numpy as np
import pytest
import scipy.linalg as sla

from reissner_audio.model import lie

SEED = 20261212
# |ω| from the small-angle series (1e-9) across the exp switch (1e-2) up to ~2 rad.
ANGLES = [0.0, 1e-9, 1e-6, 0.99e-2, 1.01e-2, 0.3, 1.0, 1.7, 2.0]


def _twists():
    """Twists (ω, v) with the |ω| of ANGLES, v ~ N(0, 1), plus a few fully tiny ones."""
    rng = np.random.default_rng(SEED)
    out = []
    for a in ANGLES:
        w = rng.normal(size=3)
        out.append(np.concatenate([a * w / np.linalg.norm(w), rng.normal(size=3)]))
    out += [1e-9 * rng.normal(size=6) for _ in range(2)]
    return out


TWISTS = _twists()
IDS = [f"w{np.linalg.norm(x[:3]):.3g}_v{np.linalg.norm(x[3:]):.2g}" for x in TWISTS]
NONZERO = [x for x in TWISTS if np.linalg.norm(x[:3]) > 0]
NZ_IDS = [i for i, x in zip(IDS, TWISTS) if np.linalg.norm(x[:3]) > 0]
twist = pytest.mark.parametrize("x", TWISTS, ids=IDS)


def _rng(x):
    """A Generator seeded per test case (reproducible, independent of test order)."""
    return np.random.default_rng([SEED, int(1e6 * abs(x).sum()) % 2**32])


def _tau_ref(x):
    """Cayley map from its definition, (I − x̂/2)⁻¹ (I + x̂/2)."""
    X = lie.hat(x)
    return np.linalg.inv(np.eye(4) - X / 2) @ (np.eye(4) + X / 2)


def _rand_quat(rng):
    q = rng.normal(size=4)
    return q / np.linalg.norm(q)


def _assert_se3(G):
    R = G[:3, :3]
    np.testing.assert_allclose(R.T @ R, np.eye(3), atol=1e-14)
    assert abs(np.linalg.det(R) - 1.0) < 1e-14
    np.testing.assert_array_equal(G[3], [0.0, 0.0, 0.0, 1.0])


def _rel(a, b):
    return np.linalg.norm(np.asarray(a) - b) / max(np.linalg.norm(b), 1e-300)


@twist
def test_hat_vee_skew(x):
    """hat/vee are inverse; skew(w) @ a is the cross product; hat is [[ŵ, v], [0, 0]]."""
    a = _rng(x).normal(size=3)
    np.testing.assert_array_equal(lie.vee(lie.hat(x)), x)
    scale = np.linalg.norm(x[:3]) * np.linalg.norm(a)
    np.testing.assert_allclose(lie.skew(x[:3]) @ a, np.cross(x[:3], a), rtol=0, atol=1e-15 * scale)
    X = lie.hat(x)
    assert np.all(X[3] == 0) and np.all(X[:3, :3] == -X[:3, :3].T)
    np.testing.assert_array_equal(X[:3, 3], x[3:])


@twist
def test_cayley_definition(x):
    """cayley(x) equals (I − x̂/2)⁻¹(I + x̂/2) and lies in SE(3)."""
    G = lie.cayley(x)
    np.testing.assert_allclose(G, _tau_ref(x), rtol=0, atol=1e-13)
    _assert_se3(G)


@twist
def test_cayley_inverse(x):
    """cayley_inv(cayley(x)) == x (relative 1e-12) and cayley(cayley_inv(G)) == G."""
    if not x.any():
        pytest.skip("relative error undefined at x = 0")
    assert _rel(lie.cayley_inv(lie.cayley(x)), x) < 1e-12
    G = _tau_ref(x)
    np.testing.assert_allclose(lie.cayley(lie.cayley_inv(G)), G, rtol=0, atol=1e-13)


@twist
def test_exp_log(x):
    """exp_se3 == expm∘hat; log_se3 inverts it; log_se3 == vee(logm)."""
    E = sla.expm(lie.hat(x))
    np.testing.assert_allclose(lie.exp_se3(x), E, rtol=0, atol=1e-12)
    scale = max(1.0, np.linalg.norm(x))
    assert np.linalg.norm(lie.log_se3(lie.exp_se3(x)) - x) <= 1e-12 * scale
    np.testing.assert_allclose(lie.log_se3(E), lie.vee(sla.logm(E).real), rtol=0, atol=1e-12 * scale)


def test_log_large_angle():
    """log_se3 inverts exp_se3 up to |ω| = π − 0.1 and matches logm there."""
    rng = np.random.default_rng(SEED)
    for a in [2.5, 3.0, np.pi - 0.1]:
        w = rng.normal(size=3)
        x = np.concatenate([a * w / np.linalg.norm(w), rng.normal(size=3)])
        E = sla.expm(lie.hat(x))
        assert _rel(lie.log_se3(E), x) < 1e-12
        np.testing.assert_allclose(lie.log_se3(E), lie.vee(sla.logm(E).real), rtol=0, atol=1e-11)


def _dtau_fd(x, h=1e-6):
    """6×6 matrix of the right-trivialised differential vee(∂τ(x+sδ)|₀ τ(x)⁻¹) (central FD)."""
    Ti = np.linalg.inv(_tau_ref(x))
    cols = [lie.vee((_tau_ref(x + h * e) - _tau_ref(x - h * e)) / (2 * h) @ Ti) for e in np.eye(6)]
    return np.array(cols).T


@twist
def test_dcayinv_finite_differences(x):
    """dcayinv_matrix(x) inverts the right-trivialised differential of τ; dcayinv_T is its transpose."""
    D = lie.dcayinv_matrix(x)
    np.testing.assert_allclose(D @ _dtau_fd(x), np.eye(6), rtol=0, atol=1e-8)
    mu = _rng(x).normal(size=6)
    np.testing.assert_allclose(lie.dcayinv_T(x, mu), D.T @ mu, rtol=0, atol=1e-14)


def test_dcayinv_first_order():
    """D(x)ᵀ = I − ½ ad*_x + O(|x|²)."""
    rng = np.random.default_rng(SEED)
    x0, mu = rng.normal(size=6), rng.normal(size=6)
    errs = []
    for s in [1e-1, 1e-2, 1e-3]:
        x = s * x0
        errs.append(np.linalg.norm(lie.dcayinv_T(x, mu) - (mu - 0.5 * lie.coad(x, mu))))
    assert errs[1] / errs[0] < 0.011 and errs[2] / errs[1] < 0.011  # second order
    assert errs[2] < 1e-5


@twist
def test_ad_coad(x):
    """ad is the matrix commutator, ad_matrix its matrix, coad its transpose (duality)."""
    rng = _rng(x)
    eta, mu = rng.normal(size=6), rng.normal(size=6)
    X, Y = lie.hat(x), lie.hat(eta)
    np.testing.assert_allclose(lie.ad(x, eta), lie.vee(X @ Y - Y @ X), rtol=0, atol=1e-14)
    np.testing.assert_allclose(lie.ad_matrix(x) @ eta, lie.ad(x, eta), rtol=0, atol=1e-14)
    assert abs(lie.coad(x, mu) @ eta - mu @ lie.ad(x, eta)) < 1e-13


def _Ad_ref(H):
    """6×6 matrix of Ad_H from its definition hat(Ad_H ξ) = H hat(ξ) H⁻¹."""
    Hi = np.linalg.inv(H)
    return np.array([lie.vee(H @ lie.hat(e) @ Hi) for e in np.eye(6)]).T


@pytest.mark.parametrize("k", range(6))
def test_coad_group_inv(k):
    """coad_group_inv(q, r, μ) = Ad_H⁻ᵀ μ, so <Ad*_{H⁻¹} μ, Ad_H ξ> = <μ, ξ>."""
    rng = np.random.default_rng([SEED, k])
    q, r = _rand_quat(rng), 2 * rng.normal(size=3)
    mu, xi = rng.normal(size=6), rng.normal(size=6)
    Ad = _Ad_ref(lie.se3_matrix(q, r))
    out = lie.coad_group_inv(q, r, mu)
    np.testing.assert_allclose(out, np.linalg.solve(Ad.T, mu), rtol=0, atol=1e-13)
    assert abs(out @ (Ad @ xi) - mu @ xi) < 1e-12
    assert np.linalg.norm(Ad.T @ mu - out) > 1e-3  # the other candidate is wrong


@pytest.mark.parametrize("x", NONZERO, ids=NZ_IDS)
def test_dcayinv_group_identity(x):
    """Ad*_{τ(x)⁻¹} D(−x)ᵀ μ = D(x)ᵀ μ (the identity behind momentum conservation)."""
    mu = _rng(x).normal(size=6)
    c = lie.cay_s(*[float(t) for t in x])
    lhs = lie.coad_group_inv(np.array(c[:4]), np.array(c[4:]), lie.dcayinv_T(-x, mu))
    np.testing.assert_allclose(lhs, lie.dcayinv_T(x, mu), rtol=0, atol=1e-13)
    # the same with Ad built from the definition and D(±x) from finite differences
    Ad = _Ad_ref(_tau_ref(x))
    Dp, Dm = np.linalg.inv(_dtau_fd(x)), np.linalg.inv(_dtau_fd(-x))
    np.testing.assert_allclose(np.linalg.solve(Ad.T, Dm.T @ mu), Dp.T @ mu, rtol=0, atol=1e-7)


@pytest.mark.parametrize("k", range(6))
def test_quaternions(k):
    """qmul/qrot/qrotT/qconjmul agree with rotation matrices; quat_to_matrix == expm; round trip."""
    rng = np.random.default_rng([SEED, 100 + k])
    a, b, v = _rand_quat(rng), _rand_quat(rng), rng.normal(size=3)
    if k == 0:  # half-turn and near it: the non-trace branches of matrix_to_quat
        a = np.array([0.0, 1.0, 0.0, 0.0])
        b = np.array([1e-3, 0.0, 0.6, 0.8]) / np.linalg.norm([1e-3, 0.0, 0.6, 0.8])
    Ra, Rb = lie.quat_to_matrix(a), lie.quat_to_matrix(b)
    theta = 2 * np.arctan2(np.linalg.norm(a[1:]), a[0])
    axis = a[1:] / np.linalg.norm(a[1:])
    np.testing.assert_allclose(Ra, sla.expm(lie.skew(theta * axis)), rtol=0, atol=1e-13)
    fa, fb, fv = [float(t) for t in a], [float(t) for t in b], [float(t) for t in v]
    R_ab = lie.quat_to_matrix(np.array(lie.qmul_s(*fa, *fb)))
    np.testing.assert_allclose(R_ab, Ra @ Rb, rtol=0, atol=1e-14)
    R_aTb = lie.quat_to_matrix(np.array(lie.qconjmul_s(*fa, *fb)))
    np.testing.assert_allclose(R_aTb, Ra.T @ Rb, rtol=0, atol=1e-14)
    np.testing.assert_allclose(lie.qrot_s(*fa, *fv), Ra @ v, rtol=0, atol=1e-14)
    np.testing.assert_allclose(lie.qrotT_s(*fa, *fv), Ra.T @ v, rtol=0, atol=1e-14)
    for q, R in [(a, Ra), (b, Rb)]:
        p = lie.matrix_to_quat(R)
        assert min(np.linalg.norm(p - q), np.linalg.norm(p + q)) < 1e-14
        assert p[0] >= 0


@twist
def test_cayley_quaternion(x):
    """cay_s returns the quaternion of the reference Cayley rotation and its translation."""
    G = _tau_ref(x)
    c = lie.cay_s(*[float(t) for t in x])
    q = np.array(c[:4])
    assert abs(np.linalg.norm(q) - 1) < 1e-15 and q[0] > 0
    np.testing.assert_allclose(lie.quat_to_matrix(q), G[:3, :3], rtol=0, atol=1e-14)
    np.testing.assert_allclose(c[4:], G[:3, 3], rtol=0, atol=1e-14)
