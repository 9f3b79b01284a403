"""Independent textbook reference solutions for the ``reissner_audio`` tests.

Everything here is written from the classical literature, in SI units, using
only numpy and scipy.  Nothing is imported from ``reissner_audio``: the point
of this module is to be an *independent* oracle that the library's
discretisations can be compared against.

All frequency functions return **ordinary frequencies in Hz**, ascending, and
the first ``n`` values (zero / rigid-body modes excluded).

Sources
-------
* S. P. Timoshenko (1921), "On the correction for shear of the differential
  equation for transverse vibrations of prismatic bars", Phil. Mag. 41, 744.
* T. C. Huang (1961), "The effect of rotatory inertia and of shear deformation
  on the frequency and normal mode equations of uniform beams with simple end
  conditions", J. Appl. Mech. 28, 579-584.
* S. M. Han, H. Benaroya, T. Wei (1999), "Dynamics of transversely vibrating
  beams using four engineering theories", J. Sound Vib. 225(5), 935-988.
* G. R. Cowper (1966), "The shear coefficient in Timoshenko's beam theory",
  J. Appl. Mech. 33, 335-340.
* S. Woinowsky-Krieger (1950), "The effect of an axial force on the vibration
  of hinged bars", J. Appl. Mech. 17, 35-36.
* G. Kirchhoff (1877), Vorlesungen ueber Mechanik; G. F. Carrier (1945),
  "On the non-linear vibration problem of the elastic string",
  Q. Appl. Math. 3, 157-165; K. A. Legge, N. H. Fletcher (1984), "Nonlinear
  generation of missing modes on a vibrating string", JASA 76, 5-12.
* H. Fletcher (1964), "Normal vibration frequencies of a stiff piano string",
  JASA 36, 203-209.
* Elliptic-function solution of the undamped Duffing oscillator: e.g.
  A. H. Nayfeh, D. T. Mook (1979), "Nonlinear Oscillations";
  I. Kovacic, M. J. Brennan (eds., 2011), "The Duffing Equation".
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from scipy.optimize import brentq
from scipy.special import ellipk

__all__ = [
    "BENDING_BOUNDARY_CONDITIONS",
    "AXIAL_BOUNDARY_CONDITIONS",
    "cowper_shear_coefficient",
    "timoshenko_bending_frequencies",
    "timoshenko_pinned_pinned_closed_form",
    "timoshenko_frequency_determinant",
    "euler_bernoulli_bending_frequencies",
    "axial_frequencies",
    "torsional_frequencies",
    "string_frequencies",
    "timoshenko_string_frequencies",
    "duffing_frequency_ratio",
    "woinowsky_krieger_frequency_ratio",
    "KirchhoffCarrierShift",
    "kirchhoff_carrier_frequency_shift",
]

TWO_PI = 2.0 * math.pi

BENDING_BOUNDARY_CONDITIONS = ("free-free", "clamped-free", "pinned-pinned", "clamped-clamped")
AXIAL_BOUNDARY_CONDITIONS = ("free-free", "clamped-free", "clamped-clamped")


def _check_n(n: int) -> int:
    if int(n) != n or n < 1:
        raise ValueError(f"n must be a positive integer, got {n!r}")
    return int(n)


def _check_positive(**values: float) -> None:
    for name, value in values.items():
        if not (np.isfinite(value) and value > 0.0):
            raise ValueError(f"{name} must be finite and > 0, got {value!r}")


# ---------------------------------------------------------------------------
# Shear coefficient
# ---------------------------------------------------------------------------


def cowper_shear_coefficient(shape: str, poisson: float, inner_ratio: float | None = None) -> float:
    """Timoshenko shear coefficient k of Cowper (1966).

    * ``"circle"`` (solid circle):     k = 6(1+nu) / (7+6nu)
    * ``"rectangle"`` (solid):         k = 10(1+nu) / (12+11nu)
    * ``"tube"`` (hollow circle), m = r_inner/r_outer = ``inner_ratio``:
      k = 6(1+nu)(1+m^2)^2 / ((7+6nu)(1+m^2)^2 + (20+12nu) m^2);
      without ``inner_ratio`` the thin-walled limit (m -> 1) is returned,
      k = 2(1+nu) / (4+3nu).
    """
    nu = float(poisson)
    if not -1.0 < nu < 0.5 + 1e-12:
        raise ValueError(f"Poisson ratio must lie in (-1, 0.5], got {poisson!r}")
    shape = shape.lower()
    if shape == "circle":
        return 6.0 * (1.0 + nu) / (7.0 + 6.0 * nu)
    if shape == "rectangle":
        return 10.0 * (1.0 + nu) / (12.0 + 11.0 * nu)
    if shape == "tube":
        if inner_ratio is None:
            return 2.0 * (1.0 + nu) / (4.0 + 3.0 * nu)
        m = float(inner_ratio)
        if not 0.0 <= m <= 1.0:
            raise ValueError(f"inner_ratio must lie in [0, 1], got {inner_ratio!r}")
        s = (1.0 + m * m) ** 2
        return 6.0 * (1.0 + nu) * s / ((7.0 + 6.0 * nu) * s + (20.0 + 12.0 * nu) * m * m)
    raise ValueError(f"unknown cross-section shape {shape!r} (circle, rectangle, tube)")


# ---------------------------------------------------------------------------
# Euler-Bernoulli (for limits / comparison)
# ---------------------------------------------------------------------------

# Roots beta_n L of the Euler-Bernoulli frequency equations (classical tabulated
# values, e.g. Blevins, "Formulas for Natural Frequency and Mode Shape").  They
# are only used as documentation; every root is (re)computed with brentq.
_EB_ROOTS = {
    "free-free": (4.730040744862704, 7.853204624095838, 10.995607838001671, 14.137165491257464),
    "clamped-clamped": (4.730040744862704, 7.853204624095838, 10.995607838001671, 14.137165491257464),
    "clamped-free": (1.875104068711961, 4.694091132974175, 7.854757438237613, 10.995540734875467),
}


def euler_bernoulli_bending_frequencies(bc, n, length_m, density, young, area, inertia):
    """Euler-Bernoulli beam: omega_n = (beta_n L)^2 / L^2 * sqrt(EI / (rho A)).

    beta_n L from the classical frequency equations cos(bL)cosh(bL) = 1
    (free-free, clamped-clamped), cos(bL)cosh(bL) = -1 (clamped-free),
    sin(bL) = 0 (pinned-pinned).  The tabulated roots are refined with brentq.
    """
    n = _check_n(n)
    _check_positive(length_m=length_m, density=density, young=young, area=area, inertia=inertia)
    if bc == "pinned-pinned":
        bl = math.pi * np.arange(1, n + 1)
    elif bc in _EB_ROOTS:
        sign = -1.0 if bc == "clamped-free" else 1.0

        # Scaled so that it stays O(1): cos(x) - sign/cosh(x).
        def g(x):
            return math.cos(x) - sign / math.cosh(x)

        bl = np.empty(n)
        for k in range(1, n + 1):
            guess = (k - 0.5) * math.pi if bc == "clamped-free" else (k + 0.5) * math.pi
            bl[k - 1] = brentq(g, guess - 0.5, guess + 0.5, xtol=1e-15, rtol=4 * np.finfo(float).eps)
    else:
        raise ValueError(f"unknown boundary condition {bc!r}; expected one of {BENDING_BOUNDARY_CONDITIONS}")
    omega = bl**2 / length_m**2 * math.sqrt(young * inertia / (density * area))
    return omega / TWO_PI


# ---------------------------------------------------------------------------
# Timoshenko beam
# ---------------------------------------------------------------------------
#
# Equations (Timoshenko 1921; as in Han, Benaroya & Wei 1999):
#     rho A w_tt   = kGA (w'' - psi')
#     rho I psi_tt = EI psi'' + kGA (w' - psi)
# Harmonic motion w = W(x) e^{i omega t}, psi = Psi(x) e^{i omega t}; with the
# dimensionless coordinate xi = x/L and Psi_hat = L Psi the system becomes
#     Psi_hat' = W'' + lam W                                   (1)
#     Psi_hat'' + (mu - gamma) Psi_hat + gamma W' = 0          (2)
# where the dimensionless groups are
#     lam   = rho omega^2 L^2 / (k G)     (shear-wave / "translational" term)
#     mu    = rho omega^2 L^2 / E         (rotary-inertia term)
#     gamma = k G A L^2 / (E I)           (shear stiffness relative to bending)
# For exp(s xi) solutions, sigma = s^2 obeys the characteristic quadratic
#     sigma^2 + (lam + mu) sigma + lam (mu - gamma) = 0.        (3)
# Its discriminant (lam - mu)^2 + 4 lam gamma is positive, so both roots are
# real: sigma_2 < 0 always (oscillatory wavenumber beta = sqrt(-sigma_2));
# sigma_1 > 0 below the cut-off mu = gamma, i.e. omega_c = sqrt(kGA/(rho I)),
# and sigma_1 < 0 above it (second spectrum, Huang 1961; Han et al. 1999).
#
# Instead of switching between cosh/sinh and cos/sin bases at the cut-off, each
# root sigma uses the basis that is *analytic in sigma* (no discontinuity
# anywhere, in particular at sigma_1 = 0):
#     C(sigma, xi) = cosh(sqrt(sigma) xi)         (= cos(sqrt(-sigma) xi))
#     S(sigma, xi) = sinh(sqrt(sigma) xi)/sqrt(sigma)   (= xi at sigma = 0)
# with C' = sigma S, S' = C, and from (1) Psi_hat = (sigma + lam) * (primitive of W):
#     column A: W = C,        Psi = (sigma+lam) S,  W' = sigma S,  Psi' = (sigma+lam) C
#     column B: W = sigma S,  Psi = (sigma+lam) C,  W' = sigma C,  Psi' = (sigma+lam) sigma S
# and the shear strain W' - Psi_hat is -lam S (A) and -lam C (B).
# When sqrt(sigma_1) is large the hyperbolic functions overflow the dynamic
# range, so for sqrt(sigma_1) > 1 the pair is replaced by the bounded pair
#     E1 = exp(-alpha xi) = A - B/alpha,  E2 = exp(alpha (xi-1)) = e^{-alpha}(A + B/alpha),
# a change of basis with positive determinant 2 e^{-alpha}/alpha, so the sign
# of the boundary determinant is unchanged by the switch.  Every column is
# normalised by the (always non-zero, continuous) Euclidean norm of its full
# end-state vector (W, Psi, W', Psi' at both ends), so the determinant is a
# continuous real function of omega bounded by 1 (Hadamard) without poles.

_SWITCH_ALPHA = 1.0  # use exponential basis for sqrt(sigma_1) above this


def _timoshenko_groups(length_m, density, young, shear_modulus, area, inertia, shear_coeff):
    """Return (tau_s, tau_r, gamma): lam = tau_s omega^2, mu = tau_r omega^2."""
    _check_positive(
        length_m=length_m,
        density=density,
        young=young,
        shear_modulus=shear_modulus,
        area=area,
        inertia=inertia,
        shear_coeff=shear_coeff,
    )
    tau_s = density * length_m**2 / (shear_coeff * shear_modulus)
    tau_r = density * length_m**2 / young
    gamma = shear_coeff * shear_modulus * area * length_m**2 / (young * inertia)
    return tau_s, tau_r, gamma


def _char_roots(lam, mu, gamma):
    """Roots (sigma_1, sigma_2) of eq. (3), computed without cancellation."""
    disc = (lam - mu) ** 2 + 4.0 * lam * gamma
    sigma2 = -0.5 * ((lam + mu) + math.sqrt(disc))  # always < 0
    sigma1 = lam * (mu - gamma) / sigma2  # Vieta: sigma1 * sigma2 = lam (mu - gamma)
    return sigma1, sigma2


def _c_s(sigma, xi):
    """Analytic pair C = cosh(sqrt(sigma) xi), S = sinh(sqrt(sigma) xi)/sqrt(sigma)."""
    if sigma > 0.0:
        r = math.sqrt(sigma)
        return math.cosh(r * xi), (math.sinh(r * xi) / r if r > 0 else xi)
    r = math.sqrt(-sigma)
    if r * xi < 1e-8:
        return math.cos(r * xi), xi * (1.0 - (r * xi) ** 2 / 6.0)
    return math.cos(r * xi), math.sin(r * xi) / r


def _analytic_columns(sigma, lam):
    """End states of columns A and B: array (2 columns, 2 ends, [W, Psi, W', Psi', shear])."""
    out = np.empty((2, 2, 5))
    for e, xi in enumerate((0.0, 1.0)):
        c, s = _c_s(sigma, xi)
        p = sigma + lam
        # column A: W = C
        out[0, e] = (c, p * s, sigma * s, p * c, -lam * s)
        # column B: W = sigma S
        out[1, e] = (sigma * s, p * c, sigma * c, p * sigma * s, -lam * c)
    return out


def _exponential_columns(sigma, lam):
    """End states of E1 = exp(-alpha xi), E2 = exp(alpha (xi - 1)) for sigma = alpha^2 > 0."""
    a = math.sqrt(sigma)
    p = sigma + lam
    out = np.empty((2, 2, 5))
    for e, xi in enumerate((0.0, 1.0)):
        g1 = math.exp(-a * xi)
        g2 = math.exp(a * (xi - 1.0))
        # E1: W = g1, Psi = -(p/a) g1, W' = -a g1, Psi' = p g1, shear = (lam/a) g1
        out[0, e] = (g1, -p / a * g1, -a * g1, p * g1, lam / a * g1)
        # E2: W = g2, Psi = (p/a) g2, W' = a g2, Psi' = p g2, shear = -(lam/a) g2
        out[1, e] = (g2, p / a * g2, a * g2, p * g2, -lam / a * g2)
    return out


# indices into the 5-component end state [W, Psi, W', Psi', shear]
_W, _PSI, _DW, _DPSI, _SHEAR = range(5)
_END_ROWS = {
    "free": (_DPSI, _SHEAR),  # bending moment EI psi' = 0, shear force kGA(w' - psi) = 0
    "clamped": (_W, _PSI),  # w = 0, psi = 0
    "pinned": (_W, _DPSI),  # w = 0, EI psi' = 0
}


def _split_bc(bc):
    if bc not in BENDING_BOUNDARY_CONDITIONS:
        raise ValueError(f"unknown boundary condition {bc!r}; expected one of {BENDING_BOUNDARY_CONDITIONS}")
    left, right = bc.split("-")
    return _END_ROWS[left], _END_ROWS[right]


def _determinant(omega, bc_rows, tau_s, tau_r, gamma):
    lam = tau_s * omega * omega
    mu = tau_r * omega * omega
    sigma1, sigma2 = _char_roots(lam, mu, gamma)
    if sigma1 > _SWITCH_ALPHA**2:
        cols1 = _exponential_columns(sigma1, lam)
    else:
        cols1 = _analytic_columns(sigma1, lam)
    cols = np.concatenate((cols1, _analytic_columns(sigma2, lam)), axis=0)  # (4, 2, 5)
    # normalise each column by its full end-state vector (W, Psi, W', Psi')
    norms = np.sqrt(np.sum(cols[:, :, :4] ** 2, axis=(1, 2)))
    cols = cols / norms[:, None, None]
    left, right = bc_rows
    mat = np.array([[cols[j, 0, r] for j in range(4)] for r in left] + [[cols[j, 1, r] for j in range(4)] for r in right])
    return float(np.linalg.det(mat))


def timoshenko_frequency_determinant(bc, omega, length_m, density, young, shear_modulus, area, inertia, shear_coeff):
    """Normalised real boundary determinant D(omega) of the uniform Timoshenko beam.

    Zeros in omega (rad/s) are the natural circular frequencies.  The equations
    and boundary conditions are those of Timoshenko (1921) / Han, Benaroya &
    Wei (1999): free (EI psi' = 0, kGA(w' - psi) = 0), clamped
    (w = psi = 0), pinned (w = 0, EI psi' = 0).  |D| <= 1; D is continuous in
    omega > 0 (including at the cut-off omega_c = sqrt(kGA/(rho I))).
    """
    groups = _timoshenko_groups(length_m, density, young, shear_modulus, area, inertia, shear_coeff)
    return _determinant(float(omega), _split_bc(bc), *groups)


def _omega_of_beta(beta, tau_s, tau_r, gamma):
    """Lower-branch dispersion: omega with sigma_2 = -beta^2 (dimensionless beta).

    From eq. (3) with sigma = -beta^2:
        tau_s tau_r W^2 - (beta^2 (tau_s + tau_r) + tau_s gamma) W + beta^4 = 0,  W = omega^2.
    Returns the lower root in the cancellation-free form 2c / (b + sqrt(D)).
    """
    p = beta**2 * tau_s
    q = beta**2 * tau_r
    r = tau_s * gamma
    b = p + q + r
    disc = (p - q) ** 2 + r * r + 2.0 * r * (p + q)  # = b^2 - 4 p q, written as a sum of squares
    return np.sqrt(2.0 * beta**4 / (b + np.sqrt(disc)))


def timoshenko_bending_frequencies(
    bc, n, length_m, density, young, shear_modulus, area, inertia, shear_coeff, *, resolution=0.01
):
    """Exact natural frequencies (Hz) of a uniform Timoshenko beam, one bending plane.

    Timoshenko (1921) equations with rotary inertia and shear,
        rho A w_tt = kGA (w'' - psi'),  rho I psi_tt = EI psi'' + kGA (w' - psi),
    solved exactly by the four-term general solution (Huang 1961; Han,
    Benaroya & Wei 1999) for both regimes below and above the cut-off
    omega_c = sqrt(kGA/(rho I)).  The frequency equation is the 4x4 boundary
    determinant (see :func:`timoshenko_frequency_determinant`); its roots are
    bracketed by sign changes on a grid with step ``resolution`` in the
    dimensionless wavenumbers (beta L and |alpha| L) and refined with brentq.
    Brackets whose "root" is not a genuine small value of the determinant are
    rejected.  Modes of the second spectrum (above omega_c) are included, as
    is the pure-rotation mode at exactly omega_c of the pinned-pinned beam.
    Rigid-body (zero) modes of the free-free beam are excluded.  Two roots
    closer together than one grid step could cancel each other's sign change;
    lower ``resolution`` if that is a concern (the default resolves all
    spectra checked in the self-tests, including above the cut-off).

    ``bc``: "free-free", "clamped-free", "pinned-pinned", "clamped-clamped".
    """
    n = _check_n(n)
    bc_rows = _split_bc(bc)
    tau_s, tau_r, gamma = _timoshenko_groups(length_m, density, young, shear_modulus, area, inertia, shear_coeff)

    def det(omega):
        return _determinant(omega, bc_rows, tau_s, tau_r, gamma)

    def alpha_abs(omega):
        s1, _ = _char_roots(tau_s * omega**2, tau_r * omega**2, gamma)
        return math.sqrt(abs(s1))

    roots: list[float] = []
    beta_lo = 0.2  # below the lowest flexible root (1.875 for clamped-free)
    chunk = 8.0
    while len(roots) < n:
        betas = np.arange(beta_lo, beta_lo + chunk + 0.5 * resolution, resolution)
        omegas = list(_omega_of_beta(betas, tau_s, tau_r, gamma))
        # refine where |alpha| (second-spectrum wavenumber) moves faster than beta
        grid = [omegas[0]]
        for w0, w1 in zip(omegas[:-1], omegas[1:]):
            steps = int(math.ceil(abs(alpha_abs(w1) - alpha_abs(w0)) / resolution))
            if steps > 1:
                grid.extend(np.linspace(w0, w1, steps + 1)[1:-1])
            grid.append(w1)
        values = [det(w) for w in grid]
        for (w0, f0), (w1, f1) in zip(zip(grid[:-1], values[:-1]), zip(grid[1:], values[1:])):
            if f0 == 0.0:
                candidates = [w0]
            elif f0 * f1 < 0.0:
                root = brentq(det, w0, w1, xtol=1e-300, rtol=4 * np.finfo(float).eps, maxiter=200)
                # guard against sign changes that are not roots (jumps / poles)
                if abs(det(root)) > 1e-6 * max(abs(f0), abs(f1)):
                    continue
                candidates = [root]
            else:
                continue
            for root in candidates:
                if not roots or root > roots[-1] * (1.0 + 1e-12):
                    roots.append(root)
        beta_lo = beta_lo + chunk
    return np.array(roots[:n]) / TWO_PI


def timoshenko_pinned_pinned_closed_form(n, length_m, density, young, shear_modulus, area, inertia, shear_coeff):
    """Closed-form Timoshenko frequencies (Hz) of the pinned-pinned (hinged) beam.

    With w = sin(kappa x), psi ~ cos(kappa x), kappa = k pi / L, the Timoshenko
    equations give for each k the quadratic in Omega = omega^2 (Timoshenko 1921;
    Huang 1961; Han, Benaroya & Wei 1999):
        rho A rho I Omega^2 - [rho A kGA + kappa^2 (rho I kGA + rho A EI)] Omega
          + kGA EI kappa^4 = 0
    (evaluated in dimensionless form, lower root as 2c/(b + sqrt(b^2 - 4ac))
    to avoid cancellation for slender beams).  Both roots are natural frequencies:
    the lower branch (flexural) and the upper branch (second spectrum, above
    omega_c).  k = 0 contributes the pure-rotation mode w = 0, psi = const at
    exactly omega_c = sqrt(kGA/(rho I)).  All values are merged and sorted.
    """
    n = _check_n(n)
    tau_s, tau_r, gamma = _timoshenko_groups(length_m, density, young, shear_modulus, area, inertia, shear_coeff)
    k = np.arange(1, n + 1, dtype=float)
    beta = k * math.pi
    p = beta**2 * tau_s
    q = beta**2 * tau_r
    r = tau_s * gamma
    b = p + q + r
    sqrt_disc = np.sqrt((p - q) ** 2 + r * r + 2.0 * r * (p + q))
    lower = 2.0 * beta**4 / (b + sqrt_disc)  # Omega_low (cancellation-free)
    upper = (b + sqrt_disc) / (2.0 * tau_s * tau_r)  # Omega_high
    cutoff = gamma / tau_r  # k = 0 upper root: kGA / (rho I)
    omegas = np.sort(np.sqrt(np.concatenate((lower, upper, [cutoff]))))
    return omegas[:n] / TWO_PI


# ---------------------------------------------------------------------------
# Axial and torsional bars (one-dimensional wave equation)
# ---------------------------------------------------------------------------


def _wave_frequencies(bc, n, length_m, speed):
    """Wave equation u_tt = c^2 u_xx: fixed-fixed / free-free f_k = k c/(2L),
    fixed-free f_k = (2k - 1) c/(4L) (e.g. Rayleigh, Theory of Sound;
    Graff, Wave Motion in Elastic Solids).  Zero mode excluded."""
    n = _check_n(n)
    k = np.arange(1, n + 1, dtype=float)
    if bc in ("free-free", "clamped-clamped"):
        return k * speed / (2.0 * length_m)
    if bc == "clamped-free":
        return (2.0 * k - 1.0) * speed / (4.0 * length_m)
    raise ValueError(f"unknown boundary condition {bc!r}; expected one of {AXIAL_BOUNDARY_CONDITIONS}")


def axial_frequencies(bc, n, length_m, density, young):
    """Longitudinal bar frequencies (Hz), c = sqrt(E/rho): k c/(2L) for
    free-free and clamped-clamped, (2k-1) c/(4L) for clamped-free."""
    _check_positive(length_m=length_m, density=density, young=young)
    return _wave_frequencies(bc, n, length_m, math.sqrt(young / density))


def torsional_frequencies(bc, n, length_m, density, shear_modulus, polar_inertia, torsion_constant):
    """Torsional bar frequencies (Hz) from rho I_p theta_tt = G I_t theta_xx,
    c = sqrt(G I_t / (rho I_p)) (I_p polar second moment, I_t Saint-Venant
    torsion constant; equal for a circle).  Same end-condition formulas as the
    axial bar (e.g. Timoshenko, Vibration Problems in Engineering)."""
    _check_positive(
        length_m=length_m,
        density=density,
        shear_modulus=shear_modulus,
        polar_inertia=polar_inertia,
        torsion_constant=torsion_constant,
    )
    speed = math.sqrt(shear_modulus * torsion_constant / (density * polar_inertia))
    return _wave_frequencies(bc, n, length_m, speed)


# ---------------------------------------------------------------------------
# Strings
# ---------------------------------------------------------------------------


def string_frequencies(n, length_m, tension_n, mass_per_length, young=None, inertia=None):
    """String partials (Hz), pinned ends.

    Ideal string (Mersenne / Taylor): f_k = k/(2L) sqrt(T/mu).
    With bending stiffness EI (Fletcher 1964, hinged ends, exact for the
    model mu w_tt = T w_xx - EI w_xxxx):
        f_k = k f_0 sqrt(1 + B k^2),   B = pi^2 E I / (T L^2).
    Pass both ``young`` and ``inertia`` to include stiffness.
    """
    n = _check_n(n)
    _check_positive(length_m=length_m, tension_n=tension_n, mass_per_length=mass_per_length)
    k = np.arange(1, n + 1, dtype=float)
    f0 = math.sqrt(tension_n / mass_per_length) / (2.0 * length_m)
    if young is None and inertia is None:
        return k * f0
    if young is None or inertia is None:
        raise ValueError("pass both young and inertia (or neither) for a stiff string")
    _check_positive(young=young, inertia=inertia)
    b = math.pi**2 * young * inertia / (tension_n * length_m**2)
    return k * f0 * np.sqrt(1.0 + b * k * k)


def stiff_string_decay_rates(n, length_m, mass_per_length, young, inertia, drag_per_s, kv_time_s):
    """Amplitude decay rates (1/s) of the first ``n`` partials of a stiff string, pinned
    ends, with air drag and Kelvin–Voigt damping on the material's stress only:
    ``mu w_tt = T w_xx − EI (w + eta w_t)_xxxx − alpha mu w_t``. Mode ``k``
    (wavenumber ``kπ/L``) decays at ``alpha/2 + (eta/2) EI (kπ/L)^4 / mu``: the tension's
    stiffness ``T (kπ/L)^2`` is held, not a material strain, and is not damped.
    """
    n = _check_n(n)
    _check_positive(length_m=length_m, mass_per_length=mass_per_length, young=young, inertia=inertia)
    kap = np.arange(1, n + 1, dtype=float) * math.pi / length_m
    return 0.5 * drag_per_s + 0.5 * kv_time_s * young * inertia * kap**4 / mass_per_length


def timoshenko_string_frequencies(n, length_m, density, young, shear_modulus, area, inertia, shear_coeff, tension_n):
    """Transverse partials (Hz) of a pretensioned Timoshenko beam with pinned ends, one plane.

    Reissner kinematics linearised about the straight state carrying the axial force T
    (the force follows the section normal, so it rotates with psi): the transverse
    force is n = T psi + kGA (w' - psi) = (kGA - T)(w' - psi) + T w', and
        rho A w_tt = (kGA - T)(w'' - psi') + T w'',
        rho I psi_tt = EI psi'' + (kGA - T)(w' - psi).
    Pinned ends (w = 0, EI psi' = 0) give w = sin(kappa x), psi ~ cos(kappa x),
    kappa = k pi / L, and for each k the 2x2 determinant
        | (S + T) kappa^2 - rho A W    -S kappa              |
        | -S kappa                      EI kappa^2 + S - rho I W | = 0,  S = kGA - T,
    a quadratic in W = omega^2 whose lower root is the k-th partial (T = 0: the
    pinned-pinned Timoshenko beam; EI, rho I -> 0 with S -> inf: the ideal string;
    shear -> inf: Fletcher's stiff string). The upper roots (second spectrum) are
    not returned.
    """
    n = _check_n(n)
    _check_positive(length_m=length_m, density=density, young=young, shear_modulus=shear_modulus,
                    area=area, inertia=inertia, shear_coeff=shear_coeff)
    s = shear_coeff * shear_modulus * area - tension_n
    if not s > 0.0 or tension_n < 0.0:
        raise ValueError("need 0 <= T < kGA")
    out = []
    for k in range(1, n + 1):
        kap = k * math.pi / length_m
        a = density * area * density * inertia
        b = density * area * (young * inertia * kap**2 + s) + density * inertia * (s + tension_n) * kap**2
        c = (s + tension_n) * kap**2 * (young * inertia * kap**2 + s) - s * s * kap**2
        w2 = 2.0 * c / (b + math.sqrt(b * b - 4.0 * a * c))  # lower root, cancellation-free
        out.append(math.sqrt(w2) / TWO_PI)
    return np.array(out)


# ---------------------------------------------------------------------------
# Duffing oscillator and its two applications
# ---------------------------------------------------------------------------


def duffing_frequency_ratio(eps_amp2):
    """Exact omega/omega_0 of the undamped Duffing oscillator a'' + omega_0^2 (a + eps a^3) = 0.

    ``eps_amp2`` = eps A^2 for amplitude A (a(0) = A, a'(0) = 0).  The exact
    solution is a = A cn(omega t, m) with omega^2 = omega_0^2 (1 + eps A^2),
    m = eps A^2 / (2 (1 + eps A^2)); cn has period 4 K(m), hence
        omega_nl / omega_0 = pi sqrt(1 + eps A^2) / (2 K(m))
    (e.g. Nayfeh & Mook 1979; Kovacic & Brennan 2011).
    K is the complete elliptic integral of the first kind with *parameter* m
    (scipy.special.ellipk).  Valid for eps A^2 > -1 (softening below the
    separatrix gives m < 0, which ellipk also handles).  Vectorised.
    """
    x = np.asarray(eps_amp2, dtype=float)
    if np.any(x <= -1.0):
        raise ValueError("eps*A^2 must be > -1 (bounded oscillation)")
    m = x / (2.0 * (1.0 + x))
    ratio = math.pi * np.sqrt(1.0 + x) / (2.0 * ellipk(m))
    return float(ratio) if ratio.ndim == 0 else ratio


def woinowsky_krieger_frequency_ratio(amplitude_over_gyration_radius):
    """Fundamental omega/omega_0 of a hinged beam with immovable ends (Woinowsky-Krieger 1950).

    Euler-Bernoulli beam, pinned ends that cannot approach each other, so the
    stretching force is N = (EA/(2L)) int_0^L w'^2 dx.  For w = a(t) sin(pi x/L)
    (exact, since N is uniform in x), N = EA pi^2 a^2 / (4 L^2) and
        a'' + omega_0^2 a (1 + a^2 / (4 r_g^2)) = 0,   r_g = sqrt(I/A),
    i.e. a Duffing oscillator with eps A^2 = (A/r_g)^2 / 4.  Returns the exact
    elliptic-integral ratio; small amplitudes give 1 + (3/32)(A/r_g)^2.
    """
    x = np.asarray(amplitude_over_gyration_radius, dtype=float)
    return duffing_frequency_ratio(0.25 * x * x)


class KirchhoffCarrierShift(NamedTuple):
    """Fundamental frequency (Hz) of the Kirchhoff-Carrier string at finite amplitude."""

    exact_hz: float  # elliptic-integral (exact for the single-mode Duffing model)
    first_order_hz: float  # Lindstedt-Poincare first-order estimate


def kirchhoff_carrier_frequency_shift(tension_n, area, young, length_m, mass_per_length, amplitude_m):
    """Amplitude-dependent fundamental of a string (Kirchhoff 1877; Carrier 1945).

    Kirchhoff-Carrier model: mu w_tt = T(t) w_xx with the length-averaged
    tension T = T0 + (EA/(2L)) int_0^L w_x^2 dx.  For w = a sin(pi x/L):
        T = T0 + EA pi^2 a^2 / (4 L^2),
        a'' + omega_0^2 a + (EA pi^4 / (4 mu L^4)) a^3 = 0,  omega_0 = (pi/L) sqrt(T0/mu),
    a Duffing oscillator with eps a^2 = EA pi^2 a^2 / (4 T0 L^2).  Returns
    ``(exact_hz, first_order_hz)`` where the first-order (Lindstedt) estimate is
        omega_0 (1 + 3 EA pi^2 a^2 / (32 T0 L^2))
    (cf. Legge & Fletcher 1984).
    """
    _check_positive(
        tension_n=tension_n, area=area, young=young, length_m=length_m, mass_per_length=mass_per_length
    )
    f0 = math.sqrt(tension_n / mass_per_length) / (2.0 * length_m)
    eps_a2 = young * area * math.pi**2 * amplitude_m**2 / (4.0 * tension_n * length_m**2)
    exact = f0 * duffing_frequency_ratio(eps_a2)
    first = f0 * (1.0 + 3.0 * eps_a2 / 8.0)
    return KirchhoffCarrierShift(float(exact), float(first))


def spin_cents(split, omega_el: np.ndarray, coriolis_el: np.ndarray) -> float:
    """The shift (cents) a turn at Ω leaves out of a carried linear voice: centrifugal,
    ``ω² = ω₀² ± 2Ω²`` on the lowest elastic mode (Southwell), and Coriolis to second
    order, ``δω_i/ω_i = Σ_j G_ij² / 2|ω_i² − ω_j²|`` (``G`` the modal gyroscopic coupling
    ``coriolis_el (3, E, E)`` of the elastic modes ``omega_el`` (rad/s); a degenerate pair
    it couples: infinite, no hand-off); ``split`` a ``carried.Split``. The NumPy reference of
    the hop check's in-place ``_split_kernels.spin_shift`` (tests/test_noalloc.py,
    benchmarks/bench_hop_check.py)."""
    w = float(np.linalg.norm(split.omega))
    if w == 0.0:
        return 0.0
    centrifugal = 2.0 * (w / omega_el.min(initial=math.inf)) ** 2
    G = np.einsum("a,aik->ik", split.R.T @ split.omega, coriolis_el)
    w2 = omega_el**2
    gap = np.abs(w2[:, None] - w2[None, :])
    G2 = G * G
    with np.errstate(divide="ignore", invalid="ignore"):
        c = np.where(G2 > (1e-9 * w) ** 2, G2 / (2.0 * gap), 0.0)  # (round-off couplings: none)
    np.fill_diagonal(c, 0.0)
    rel = centrifugal + float(c.sum(axis=1).max(initial=0.0))
    return 1200.0 * math.log2(1.0 + rel) if math.isfinite(rel) else math.inf
