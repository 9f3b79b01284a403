"""Self-checks of the independent reference formulas in ``reference_solutions``.

These tests validate the oracle itself (against classical limits, closed forms,
published figures and independent numerical methods), so that the library
tests can rely on it.  Nothing here imports ``reissner_audio``.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.linalg
from scipy.integrate import solve_ivp

try:  # rootdir-less import (tests/ on sys.path, pytest's default "prepend" mode)
    import reference_solutions as ref
except ImportError:  # pragma: no cover - tests/ collected as a package
    from tests import reference_solutions as ref


# ---------------------------------------------------------------------------
# shared cross-sections / materials
# ---------------------------------------------------------------------------

STEEL = dict(density=7850.0, young=200e9, poisson=0.3)
STEEL_G = STEEL["young"] / (2.0 * (1.0 + STEEL["poisson"]))
K_CIRCLE = 6.0 * (1.0 + 0.3) / (7.0 + 6.0 * 0.3)


def circle(radius):
    area = math.pi * radius**2
    inertia = math.pi * radius**4 / 4.0
    return area, inertia


def timo_args(length_m, radius):
    area, inertia = circle(radius)
    return dict(
        length_m=length_m,
        density=STEEL["density"],
        young=STEEL["young"],
        shear_modulus=STEEL_G,
        area=area,
        inertia=inertia,
        shear_coeff=K_CIRCLE,
    )


# ---------------------------------------------------------------------------
# Cowper shear coefficient
# ---------------------------------------------------------------------------


def test_cowper_coefficients():
    nu = 0.3
    assert ref.cowper_shear_coefficient("circle", nu) == pytest.approx(6 * 1.3 / (7 + 1.8), rel=1e-15)
    assert ref.cowper_shear_coefficient("rectangle", nu) == pytest.approx(10 * 1.3 / (12 + 3.3), rel=1e-15)
    assert ref.cowper_shear_coefficient("tube", nu) == pytest.approx(2 * 1.3 / (4 + 0.9), rel=1e-15)
    # thick tube: m = 0 is the solid circle, m -> 1 the thin-walled tube
    assert ref.cowper_shear_coefficient("tube", nu, inner_ratio=0.0) == pytest.approx(
        ref.cowper_shear_coefficient("circle", nu), rel=1e-15
    )
    assert ref.cowper_shear_coefficient("tube", nu, inner_ratio=1.0) == pytest.approx(
        ref.cowper_shear_coefficient("tube", nu), rel=1e-15
    )
    # nu = 0: circle 6/7, rectangle 5/6 (classical values)
    assert ref.cowper_shear_coefficient("circle", 0.0) == pytest.approx(6 / 7)
    assert ref.cowper_shear_coefficient("rectangle", 0.0) == pytest.approx(5 / 6)
    with pytest.raises(ValueError):
        ref.cowper_shear_coefficient("hexagon", nu)


# ---------------------------------------------------------------------------
# Timoshenko beam
# ---------------------------------------------------------------------------

# beta_n L of the Euler-Bernoulli beam (values from the brief / Blevins Table 8-1)
EB_BETA_L = {
    "free-free": [4.7300407, 7.8532046, 10.9956078],
    "clamped-clamped": [4.7300407, 7.8532046, 10.9956078],
    "clamped-free": [1.8751041, 4.6940911, 7.8547574],
    "pinned-pinned": [math.pi, 2 * math.pi, 3 * math.pi],
}


@pytest.mark.parametrize("bc", sorted(EB_BETA_L))
def test_timoshenko_slender_limit_is_euler_bernoulli(bc):
    args = timo_args(length_m=1.0, radius=2e-4)  # L / r_g = 10^4
    f = ref.timoshenko_bending_frequencies(bc, 3, **args)
    ei_over_rhoa = args["young"] * args["inertia"] / (args["density"] * args["area"])
    bl = np.array(EB_BETA_L[bc])
    f_eb = bl**2 / args["length_m"] ** 2 * math.sqrt(ei_over_rhoa) / (2 * math.pi)
    np.testing.assert_allclose(f, f_eb, rtol=1e-4)
    # shear and rotary inertia can only lower the frequencies
    assert np.all(f < f_eb * (1 + 1e-7))
    # the helper EB function agrees with the tabulated roots
    np.testing.assert_allclose(
        ref.euler_bernoulli_bending_frequencies(
            bc, 3, args["length_m"], args["density"], args["young"], args["area"], args["inertia"]
        ),
        f_eb,
        rtol=2e-7,
    )


def test_reference_bar_free_free_partials():
    """Design-notes reference bar: L = 0.5 m steel rod, radius 5 mm, free-free."""
    f = ref.timoshenko_bending_frequencies("free-free", 6, **timo_args(0.5, 5e-3))
    expected = [179.5, 493.9, 965.5, 1590.0, 2364.1, 3283.6]
    np.testing.assert_allclose(f, expected, atol=0.1, rtol=0)


@pytest.mark.parametrize(
    "length_m, radius, n",
    [
        (0.5, 5e-3, 8),  # slender, all below cut-off
        (1.0, 1e-4, 5),  # very slender
        (0.1, 1e-2, 12),  # stubby: crosses the cut-off, second spectrum
        (0.05, 1e-2, 14),  # very stubby
    ],
)
def test_pinned_pinned_determinant_matches_closed_form(length_m, radius, n):
    args = timo_args(length_m, radius)
    f_det = ref.timoshenko_bending_frequencies("pinned-pinned", n, **args)
    f_closed = ref.timoshenko_pinned_pinned_closed_form(n, **args)
    np.testing.assert_allclose(f_det, f_closed, rtol=1e-9)


def test_pinned_pinned_closed_form_structure():
    args = timo_args(0.1, 1e-2)
    f = ref.timoshenko_pinned_pinned_closed_form(12, **args)
    fc = math.sqrt(args["shear_coeff"] * args["shear_modulus"] * args["area"] / (args["density"] * args["inertia"]))
    fc /= 2 * math.pi
    assert np.all(np.diff(f) > 0)
    # the pure-rotation mode w = 0, psi = const sits exactly at the cut-off
    assert np.min(np.abs(f / fc - 1)) < 1e-14


def _timoshenko_collocation(bc, length_m, density, young, shear_modulus, area, inertia, shear_coeff, npts=60):
    """Independent check: Chebyshev collocation of the Timoshenko eigenproblem.

    Dimensionless form on xi in [0, 1] (Psi = L psi):
        -(W'' - Psi')             = (rho L^2/(kG)) omega^2 W
        -(Psi'' + g (W' - Psi))   = (rho L^2/E)    omega^2 Psi,  g = kGA L^2/(EI)
    with the end rows replaced by the boundary conditions.
    """
    j = np.arange(npts + 1)
    x = np.cos(np.pi * j / npts)  # Gauss-Lobatto points, x[0] = 1, x[-1] = -1
    c = np.where((j == 0) | (j == npts), 2.0, 1.0) * (-1.0) ** j
    dx = x[:, None] - x[None, :]
    d = np.outer(c, 1.0 / c) / (dx + np.eye(npts + 1))
    d -= np.diag(d.sum(axis=1))
    d *= 2.0  # xi = (x + 1)/2
    d2 = d @ d
    eye = np.eye(npts + 1)
    zero = np.zeros_like(eye)
    tau_s = density * length_m**2 / (shear_coeff * shear_modulus)
    tau_r = density * length_m**2 / young
    g = shear_coeff * shear_modulus * area * length_m**2 / (young * inertia)
    stiff = np.block([[-d2, d], [-g * d, -d2 + g * eye]])
    mass = np.block([[tau_s * eye, zero], [zero, tau_r * eye]])
    size = 2 * (npts + 1)
    left, right = bc.split("-")
    for node, kind in ((npts, left), (0, right)):  # xi = 0 is x = -1
        w_val = np.zeros(size)
        w_val[node] = 1.0
        p_val = np.zeros(size)
        p_val[npts + 1 + node] = 1.0
        w_der = np.zeros(size)
        w_der[: npts + 1] = d[node]
        p_der = np.zeros(size)
        p_der[npts + 1 :] = d[node]
        rows = {"free": (w_der - p_val, p_der), "clamped": (w_val, p_val), "pinned": (w_val, p_der)}[kind]
        for eq, row in zip((node, npts + 1 + node), rows):
            stiff[eq] = row
            mass[eq] = 0.0
    ev = scipy.linalg.eig(stiff, mass, right=False)
    ev = ev[np.isfinite(ev)]
    ev = np.sort(ev[np.abs(ev.imag) <= 1e-8 * np.abs(ev)].real)
    return np.sqrt(ev[ev > 0]) / (2 * math.pi)


@pytest.mark.parametrize("bc", ref.BENDING_BOUNDARY_CONDITIONS)
def test_timoshenko_matches_chebyshev_collocation_across_cutoff(bc):
    args = timo_args(0.1, 1e-2)  # L/r = 10: cut-off near the 8th mode
    f_det = ref.timoshenko_bending_frequencies(bc, 12, **args)
    f_col = _timoshenko_collocation(bc, **args)
    f_col = f_col[f_col > 1.0][:12]  # drop the numerical rigid-body modes (free-free)
    np.testing.assert_allclose(f_det, f_col, rtol=1e-7)
    fc = math.sqrt(args["shear_coeff"] * args["shear_modulus"] * args["area"] / (args["density"] * args["inertia"]))
    assert f_det[-1] > fc / (2 * math.pi)  # really exercised the second spectrum


def test_determinant_properties():
    args = timo_args(0.1, 1e-2)
    wc = math.sqrt(args["shear_coeff"] * args["shear_modulus"] * args["area"] / (args["density"] * args["inertia"]))
    for bc in ref.BENDING_BOUNDARY_CONDITIONS:
        for w in np.linspace(0.05, 2.0, 37) * wc:
            assert abs(ref.timoshenko_frequency_determinant(bc, w, **args)) <= 1.0 + 1e-12
        # continuous through the cut-off
        below = ref.timoshenko_frequency_determinant(bc, wc * (1 - 1e-9), **args)
        above = ref.timoshenko_frequency_determinant(bc, wc * (1 + 1e-9), **args)
        assert abs(below - above) < 1e-6
        # and (numerically) zero at the returned roots
        for f in ref.timoshenko_bending_frequencies(bc, 10, **args):
            assert abs(ref.timoshenko_frequency_determinant(bc, 2 * math.pi * f, **args)) < 1e-9


def test_timoshenko_rejects_bad_input():
    with pytest.raises(ValueError):
        ref.timoshenko_bending_frequencies("free-pinned", 3, **timo_args(0.5, 5e-3))
    with pytest.raises(ValueError):
        ref.timoshenko_bending_frequencies("free-free", 0, **timo_args(0.5, 5e-3))


# ---------------------------------------------------------------------------
# Axial and torsional bars
# ---------------------------------------------------------------------------


def test_axial_frequencies():
    length, rho, e = 0.5, 7850.0, 200e9
    c = math.sqrt(e / rho)
    k = np.arange(1, 6)
    np.testing.assert_allclose(ref.axial_frequencies("free-free", 5, length, rho, e), k * c / (2 * length))
    np.testing.assert_allclose(ref.axial_frequencies("clamped-clamped", 5, length, rho, e), k * c / (2 * length))
    np.testing.assert_allclose(ref.axial_frequencies("clamped-free", 5, length, rho, e), (2 * k - 1) * c / (4 * length))
    # steel: c ~ 5048 m/s, first free-free partial of a 0.5 m bar ~ 5048 Hz
    assert ref.axial_frequencies("free-free", 1, length, rho, e)[0] == pytest.approx(5047.5, abs=0.5)
    with pytest.raises(ValueError):
        ref.axial_frequencies("pinned-pinned", 3, length, rho, e)


def test_torsional_frequencies():
    length, rho = 0.5, 7850.0
    area, inertia = circle(5e-3)
    polar = 2 * inertia  # circle: I_p = I_t = 2 I
    f = ref.torsional_frequencies("free-free", 4, length, rho, STEEL_G, polar, polar)
    np.testing.assert_allclose(f, np.arange(1, 5) * math.sqrt(STEEL_G / rho) / (2 * length))
    # a smaller torsion constant (non-circular section) lowers the speed by sqrt(I_t/I_p)
    g = ref.torsional_frequencies("clamped-free", 3, length, rho, STEEL_G, polar, 0.25 * polar)
    np.testing.assert_allclose(g, np.array([1, 3, 5]) * 0.5 * math.sqrt(STEEL_G / rho) / (4 * length))


# ---------------------------------------------------------------------------
# Strings
# ---------------------------------------------------------------------------


def test_ideal_string():
    f = ref.string_frequencies(5, 0.65, 70.0, 0.4e-3)
    f0 = math.sqrt(70.0 / 0.4e-3) / (2 * 0.65)
    np.testing.assert_allclose(f, f0 * np.arange(1, 6), rtol=1e-15)


def test_stiff_string_matches_hinged_dispersion():
    length, tension, radius, rho, e = 0.65, 70.0, 0.5e-3, 7850.0, 200e9
    area, inertia = circle(radius)
    mu = rho * area
    f = ref.string_frequencies(8, length, tension, mu, young=e, inertia=inertia)
    # hinged string, w = sin(kappa x): mu omega^2 = T kappa^2 + EI kappa^4
    kappa = np.arange(1, 9) * math.pi / length
    np.testing.assert_allclose(f, np.sqrt((tension * kappa**2 + e * inertia * kappa**4) / mu) / (2 * math.pi), rtol=1e-13)
    assert np.all(f > ref.string_frequencies(8, length, tension, mu))  # sharpened partials
    with pytest.raises(ValueError):
        ref.string_frequencies(3, length, tension, mu, young=e)


# ---------------------------------------------------------------------------
# Duffing / Woinowsky-Krieger / Kirchhoff-Carrier
# ---------------------------------------------------------------------------


def _duffing_period_numerical(eps_amp2):
    """Period of a'' + a + eps a^3 = 0 (omega_0 = 1, A = 1) from solve_ivp zero crossings."""

    def rhs(t, y):
        return [y[1], -(y[0] + eps_amp2 * y[0] ** 3)]

    def crossing(t, y):
        return y[0]

    sol = solve_ivp(rhs, (0.0, 30.0), [1.0, 0.0], method="DOP853", rtol=1e-11, atol=1e-13, events=crossing)
    times = sol.t_events[0]  # a = 0 every half period, first at T/4
    assert len(times) >= 4
    return 2.0 * (times[-1] - times[0]) / (len(times) - 1)


def test_duffing_small_amplitude_lindstedt():
    for x in (1e-4, 1e-3):
        assert ref.duffing_frequency_ratio(x) == pytest.approx(1 + 3 * x / 8, abs=x * x)
    assert ref.duffing_frequency_ratio(0.0) == 1.0


@pytest.mark.parametrize("eps_amp2", [0.25, 1.0, 5.0, -0.3])
def test_duffing_exact_matches_ode(eps_amp2):
    ratio_num = 2 * math.pi / _duffing_period_numerical(eps_amp2)
    assert ref.duffing_frequency_ratio(eps_amp2) == pytest.approx(ratio_num, rel=1e-6)


def test_woinowsky_krieger_small_amplitude():
    for a in (1e-3, 1e-2):
        assert ref.woinowsky_krieger_frequency_ratio(a) == pytest.approx(1 + 3 * a * a / 32, abs=a**4)
    vec = ref.woinowsky_krieger_frequency_ratio(np.array([0.0, 0.5, 1.0]))
    assert vec.shape == (3,) and np.all(np.diff(vec) > 0)


@pytest.mark.parametrize("a_over_rg", [1.0, 2.0])
def test_woinowsky_krieger_matches_ode(a_over_rg):
    ratio_num = 2 * math.pi / _duffing_period_numerical(a_over_rg**2 / 4)
    assert ref.woinowsky_krieger_frequency_ratio(a_over_rg) == pytest.approx(ratio_num, rel=1e-6)


def test_woinowsky_krieger_known_value():
    # A = r_g: eps A^2 = 1/4, m = 0.1, K(0.1) = 1.6124413487202194
    assert ref.woinowsky_krieger_frequency_ratio(1.0) == pytest.approx(
        math.pi * math.sqrt(1.25) / (2 * 1.6124413487202194), rel=1e-14
    )


def test_kirchhoff_carrier():
    tension, length, radius, rho, e = 70.0, 0.65, 0.5e-3, 7850.0, 200e9
    area = math.pi * radius**2
    mu = rho * area
    f0 = math.sqrt(tension / mu) / (2 * length)
    # zero amplitude: linear string
    res = ref.kirchhoff_carrier_frequency_shift(tension, area, e, length, mu, 0.0)
    assert res.exact_hz == pytest.approx(f0, rel=1e-15)
    assert res.first_order_hz == pytest.approx(f0, rel=1e-15)
    # small amplitude: exact and first-order agree, shift = 3 EA pi^2 a^2 / (32 T0 L^2)
    a = 1e-4
    exact, first = ref.kirchhoff_carrier_frequency_shift(tension, area, e, length, mu, a)
    assert first == pytest.approx(f0 * (1 + 3 * e * area * math.pi**2 * a**2 / (32 * tension * length**2)), rel=1e-15)
    assert exact == pytest.approx(first, rel=1e-6)
    # large amplitude (1 cm): direct integration of the dimensional modal ODE
    a = 1e-2
    exact, first = ref.kirchhoff_carrier_frequency_shift(tension, area, e, length, mu, a)
    w0 = 2 * math.pi * f0
    cubic = e * area * math.pi**4 / (4 * mu * length**4)
    eps_amp2 = cubic / w0**2 * a**2
    assert eps_amp2 > 1.0  # genuinely nonlinear regime
    period = _duffing_period_numerical(eps_amp2) / w0
    assert exact == pytest.approx(1.0 / period, rel=1e-6)
    assert first > exact  # first-order Lindstedt overestimates a strong hardening shift


# ---------------------------------------------------------------------------
# pretensioned pinned Timoshenko string
# ---------------------------------------------------------------------------


def test_timoshenko_string_limits():
    """T = 0: the pinned-pinned Timoshenko beam; a slender wire: Fletcher's stiff string
    (shear and rotary inertia shift it by less than (r k pi/L)^2); no stiffness: Mersenne."""
    L, r = 0.65, 0.0005
    a, i = circle(r)
    args = dict(length_m=L, density=STEEL["density"], young=STEEL["young"], shear_modulus=STEEL_G,
                area=a, inertia=i, shear_coeff=K_CIRCLE)
    beam = ref.timoshenko_pinned_pinned_closed_form(5, **args)
    np.testing.assert_allclose(ref.timoshenko_string_frequencies(5, **args, tension_n=0.0), beam, rtol=1e-10)
    mu = STEEL["density"] * a
    stiff = ref.string_frequencies(20, L, 600.0, mu, STEEL["young"], i)
    timo = ref.timoshenko_string_frequencies(20, **args, tension_n=600.0)
    k = np.arange(1, 21)
    assert np.all(timo < stiff) and np.all(stiff / timo - 1 < (r * k * math.pi / L) ** 2)
    # no bending, rigid in shear: the ideal string, lowered only by the rotary inertia rho I
    soft = dict(args, young=1e-3, shear_modulus=1e15)
    np.testing.assert_allclose(ref.timoshenko_string_frequencies(3, **soft, tension_n=600.0),
                               ref.string_frequencies(3, L, 600.0, mu), rtol=(r * 3 * math.pi / L) ** 2)
