"""The physical beam: section, material, losses, boundary conditions (docs/theory.md §2, §7).

All quantities are SI. Field names match the preset keys (``radius_m``,
``density_kg_m3`` ...), and every validation error names the field it rejects.

Examples
--------
>>> from reissner_audio.model.beam import Beam, Section, Material
>>> bar = Beam(length_m=0.5, section=Section.circle(radius_m=0.005),
...            material=Material.steel(), elements=32)
>>> round(bar.mass_kg, 4)
0.3082
"""
from __future__ import annotations

import math
import numbers
from dataclasses import dataclass, field
from typing import Literal

import numpy as np

from ..errors import ParameterError

BoundaryKind = Literal["free", "clamped", "pinned"]
BOUNDARY_CODES: dict[str, int] = {"free": 0, "clamped": 1, "pinned": 2}
STRAIN_MAPS: dict[str, int] = {"cayley": 0, "exp": 1, "mean": 2, "mean4": 3, "mean6": 4}
#: Strain maps read in the mean chart ½(τ⁻¹ + log) (straight beams only).
MEAN_CHARTS = ("mean", "mean4", "mean6")
INERTIA_LUMPINGS = ("segment", "point")
#: Most elements of a beam: what the sparse linear model (:mod:`.linear`) prepares in
#: seconds and well under 1 GB (README "Reliability", "Engine").
MAX_ELEMENTS = 5_000
LN1000 = math.log(1000.0)  # T60 = ln(1000)/decay_rate


def _real(value: object) -> float | None:
    """``float(value)`` for a real number (not bool, not str), else None."""
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        return None
    return float(value)


def _positive(field_name: str, value: float) -> float:
    x = _real(value)
    if x is None or not math.isfinite(x) or x <= 0.0:
        raise ParameterError(field_name, value, "a positive finite number")
    return x


def _dimension(field_name: str, value: float) -> float:
    """A section dimension (m): from 1 µm to 10 m (the model's step underflows below)."""
    x = _real(value)
    if x is None or not math.isfinite(x) or not 1e-6 <= x <= 10.0:
        raise ParameterError(field_name, value, "a positive dimension from 1e-06 to 10 m")
    return x


def _nonnegative(field_name: str, value: float) -> float:
    x = _real(value)
    if x is None or not math.isfinite(x) or x < 0.0:
        raise ParameterError(field_name, value, "a finite number >= 0")
    return x


def _instance(field_name: str, value: object, cls: type, allowed: str) -> None:
    if not isinstance(value, cls):
        raise ParameterError(field_name, value, allowed)


# --------------------------------------------------------------------------- material


@dataclass(frozen=True)
class Material:
    """An isotropic linear-elastic material.

    Parameters
    ----------
    density_kg_m3 : float
        Mass density ρ (kg/m³), > 0.
    young_pa : float
        Young's modulus E (Pa), > 0.
    poisson : float, optional
        Poisson's ratio ν in (−1, 0.5); default 0.3, or the one implied by ``shear_pa``.
    shear_pa : float, optional
        Shear modulus G (Pa), > 0. Defaults to ``E / (2(1+ν))``; if both are given they
        must agree (to 1e-3 in ν).
    """

    density_kg_m3: float
    young_pa: float
    poisson: float | None = None
    shear_pa: float | None = None

    def __post_init__(self) -> None:
        p = "beam.material."
        object.__setattr__(self, "density_kg_m3", _positive(p + "density_kg_m3", self.density_kg_m3))
        object.__setattr__(self, "young_pa", _positive(p + "young_pa", self.young_pa))
        if self.shear_pa is not None:
            object.__setattr__(self, "shear_pa", _positive(p + "shear_pa", self.shear_pa))
        implied = None if self.shear_pa is None else self.young_pa / (2.0 * self.shear_pa) - 1.0
        if self.poisson is None:
            nu = 0.3 if implied is None else implied
            name, value = (p + "shear_pa", self.shear_pa) if implied is not None else (p + "poisson", nu)
        else:
            nu = _real(self.poisson)
            name, value = p + "poisson", self.poisson
            if nu is not None and implied is not None and abs(nu - implied) > 1e-3:
                raise ParameterError(
                    p + "shear_pa", self.shear_pa,
                    f"consistent with young_pa and poisson (E/(2(1+ν)) = {self.young_pa / (2 * (1 + nu)):.6g} Pa), "
                    "or give only one of poisson and shear_pa",
                )  # fmt: skip
        if nu is None or not math.isfinite(nu) or not -1.0 < nu < 0.5:
            raise ParameterError(name, value, "a Poisson's ratio in (-1, 0.5)")
        object.__setattr__(self, "poisson", float(nu))

    @property
    def shear_modulus_pa(self) -> float:
        """Shear modulus G (Pa)."""
        if self.shear_pa is not None:
            return self.shear_pa
        return self.young_pa / (2.0 * (1.0 + float(self.poisson)))

    @property
    def wave_speed_m_s(self) -> float:
        """Bar (axial) wave speed ``√(E/ρ)`` (m/s)."""
        return math.sqrt(self.young_pa / self.density_kg_m3)

    @classmethod
    def steel(cls) -> "Material":
        """Structural steel: ρ = 7850 kg/m³, E = 200 GPa, ν = 0.3."""
        return cls(7850.0, 200e9, 0.3)

    @classmethod
    def aluminium(cls) -> "Material":
        """Aluminium alloy: ρ = 2700 kg/m³, E = 69 GPa, ν = 0.33."""
        return cls(2700.0, 69e9, 0.33)


# ---------------------------------------------------------------------------- section


@dataclass(frozen=True)
class Section:
    """A uniform cross-section: solid circle, rectangle or circular tube.

    Build one with :meth:`circle`, :meth:`rectangle` or :meth:`tube`. The material
    axes are ``e2`` (along ``width_m`` for a rectangle) and ``e3`` (along
    ``thickness_m``); ``I2 = ∫ x3² dA`` is the second moment for bending about
    ``e2``.
    """

    shape: Literal["circle", "rectangle", "tube"]
    radius_m: float | None = None
    width_m: float | None = None
    thickness_m: float | None = None
    outer_radius_m: float | None = None
    inner_radius_m: float | None = None

    def __post_init__(self) -> None:
        p = "beam.section."
        if not isinstance(self.shape, str):
            raise ParameterError(p + "shape", self.shape, "one of 'circle', 'rectangle', 'tube'")
        if self.shape == "circle":
            object.__setattr__(self, "radius_m", _dimension(p + "radius_m", self.radius_m))
        elif self.shape == "rectangle":
            object.__setattr__(self, "width_m", _dimension(p + "width_m", self.width_m))
            object.__setattr__(self, "thickness_m", _dimension(p + "thickness_m", self.thickness_m))
        elif self.shape == "tube":
            ro = _dimension(p + "outer_radius_m", self.outer_radius_m)
            ri = _nonnegative(p + "inner_radius_m", self.inner_radius_m)
            if not ri < ro or (ri > 0 and ro - ri < 1e-6):
                raise ParameterError(p + "inner_radius_m", self.inner_radius_m, f"0, or a wall of at least 1e-06 m below outer_radius_m = {ro!r}")
            object.__setattr__(self, "outer_radius_m", ro)
            object.__setattr__(self, "inner_radius_m", ri)
        else:
            raise ParameterError(p + "shape", self.shape, "one of 'circle', 'rectangle', 'tube'")

    @classmethod
    def circle(cls, radius_m: float) -> "Section":
        """Solid circle of radius ``radius_m`` (m)."""
        return cls("circle", radius_m=radius_m)

    @classmethod
    def rectangle(cls, width_m: float, thickness_m: float) -> "Section":
        """Solid rectangle, ``width_m`` along e2 and ``thickness_m`` along e3 (m)."""
        return cls("rectangle", width_m=width_m, thickness_m=thickness_m)

    @classmethod
    def tube(cls, outer_radius_m: float, inner_radius_m: float) -> "Section":
        """Circular tube (m); ``inner_radius_m`` may be 0 (a solid circle)."""
        return cls("tube", outer_radius_m=outer_radius_m, inner_radius_m=inner_radius_m)

    @property
    def area_m2(self) -> float:
        """Cross-section area A (m²)."""
        if self.shape == "circle":
            return math.pi * self.radius_m**2
        if self.shape == "rectangle":
            return self.width_m * self.thickness_m
        return math.pi * (self.outer_radius_m**2 - self.inner_radius_m**2)

    @property
    def second_moments_m4(self) -> tuple[float, float]:
        """``(I2, I3)`` (m⁴): bending about e2 and about e3."""
        if self.shape == "circle":
            i = math.pi * self.radius_m**4 / 4.0
            return i, i
        if self.shape == "rectangle":
            b, t = self.width_m, self.thickness_m
            return b * t**3 / 12.0, t * b**3 / 12.0
        i = math.pi * (self.outer_radius_m**4 - self.inner_radius_m**4) / 4.0
        return i, i

    @property
    def polar_moment_m4(self) -> float:
        """Polar moment ``I1 = I2 + I3`` (m⁴), which sets the rotary inertia in torsion."""
        i2, i3 = self.second_moments_m4
        return i2 + i3

    @property
    def torsion_constant_m4(self) -> float:
        """Saint-Venant torsion constant It (m⁴): ``I1`` for circles and tubes; for a
        rectangle ``a b³ (1/3 − 0.21 (b/a)(1 − b⁴/(12 a⁴)))``, a ≥ b (Roark, table 10.7)."""
        if self.shape != "rectangle":
            return self.polar_moment_m4
        a, b = max(self.width_m, self.thickness_m), min(self.width_m, self.thickness_m)
        return a * b**3 * (1.0 / 3.0 - 0.21 * (b / a) * (1.0 - b**4 / (12.0 * a**4)))

    def shear_coefficient(self, poisson: float) -> float:
        """Cowper's (1966) Timoshenko shear coefficient k for this shape."""
        nu = poisson
        if self.shape == "circle":
            return 6.0 * (1.0 + nu) / (7.0 + 6.0 * nu)
        if self.shape == "rectangle":
            return 10.0 * (1.0 + nu) / (12.0 + 11.0 * nu)
        m2 = (self.inner_radius_m / self.outer_radius_m) ** 2
        return 6.0 * (1.0 + nu) * (1.0 + m2) ** 2 / ((7.0 + 6.0 * nu) * (1.0 + m2) ** 2 + (20.0 + 12.0 * nu) * m2)

    @property
    def radius_of_gyration_m(self) -> tuple[float, float]:
        """``(√(I2/A), √(I3/A))`` (m)."""
        i2, i3 = self.second_moments_m4
        return math.sqrt(i2 / self.area_m2), math.sqrt(i3 / self.area_m2)


# ----------------------------------------------------------------------------- losses


@dataclass(frozen=True)
class Losses:
    """Frequency-dependent losses given as two T60 targets (docs/theory.md §7).

    Air drag ``−α J χ`` (amplitude decay ``α/2``) plus Kelvin–Voigt damping
    ``σ_d = η C ė`` (decay ``η ω²/2``; of a pretensioned beam only the material's share of a
    mode's stiffness is damped, docs/theory.md §7.2): the two targets fix ``α`` and ``η``.

    Parameters
    ----------
    t60_low_s, t60_high_s : float
        Time (s) for a partial at ``freq_low_hz`` / ``freq_high_hz`` to decay by 60 dB.
        The higher partial must not ring longer than the lower one.
    freq_low_hz, freq_high_hz : float
        Frequencies (Hz) of the two targets, ``freq_low_hz < freq_high_hz``.
    """

    t60_low_s: float
    t60_high_s: float
    freq_low_hz: float = 200.0
    freq_high_hz: float = 4000.0

    def __post_init__(self) -> None:
        p = "beam.loss."
        for name in ("t60_low_s", "t60_high_s", "freq_low_hz", "freq_high_hz"):
            object.__setattr__(self, name, _positive(p + name, getattr(self, name)))
        if not self.freq_low_hz < self.freq_high_hz:
            raise ParameterError(p + "freq_high_hz", self.freq_high_hz, f"above freq_low_hz = {self.freq_low_hz!r}")
        if self.t60_high_s > self.t60_low_s:
            raise ParameterError(p + "t60_high_s", self.t60_high_s, f"at most t60_low_s = {self.t60_low_s!r}")
        # the drag α ≥ 0 iff decay(f_high) ≤ decay(f_low) (f_high/f_low)²
        shortest = self.t60_low_s * (self.freq_low_hz / self.freq_high_hz) ** 2
        if self.t60_high_s < shortest * (1 - 1e-12):
            raise ParameterError(
                p + "t60_high_s", self.t60_high_s,
                f"at least t60_low_s·(freq_low_hz/freq_high_hz)² = {shortest:.6g} s (faster decay needs negative air drag)",
            )  # fmt: skip

    def coefficients(self) -> tuple[float, float]:
        """``(α, η)``: drag rate (1/s) and Kelvin–Voigt time (s)."""
        g1, g2 = LN1000 / self.t60_low_s, LN1000 / self.t60_high_s
        w1, w2 = 2 * math.pi * self.freq_low_hz, 2 * math.pi * self.freq_high_hz
        eta = 2.0 * (g2 - g1) / (w2 * w2 - w1 * w1)
        alpha = 2.0 * g1 - eta * w1 * w1
        return max(alpha, 0.0), eta  # α < 0 only by round-off (checked above)

    def decay_rate(self, freq_hz: float) -> float:
        """Amplitude decay rate (1/s) of a partial at ``freq_hz``."""
        alpha, eta = self.coefficients()
        w = 2 * math.pi * freq_hz
        return 0.5 * alpha + 0.5 * eta * w * w


# --------------------------------------------------------------------------- boundary


@dataclass(frozen=True)
class Boundary:
    """End conditions of the beam.

    Parameters
    ----------
    left, right : {"free", "clamped", "pinned"}
        ``pinned`` holds the position and lets the section rotate; it also holds the
        beam axially (immovable ends).
    tension_n : float
        Axial pretension (N) of a beam held at both ends (a string), ≥ 0.
    """

    left: BoundaryKind = "free"
    right: BoundaryKind = "free"
    tension_n: float = 0.0

    def __post_init__(self) -> None:
        for side in ("left", "right"):
            if not isinstance(getattr(self, side), str) or getattr(self, side) not in BOUNDARY_CODES:
                raise ParameterError(f"boundary.{side}", getattr(self, side), "one of 'free', 'clamped', 'pinned'")
        t = _nonnegative("boundary.tension_n", self.tension_n)
        object.__setattr__(self, "tension_n", t)
        if t > 0 and (self.left == "free" or self.right == "free"):
            raise ParameterError(
                "boundary.tension_n", self.tension_n, "0 unless both ends are held (clamped or pinned)"
            )

    @property
    def codes(self) -> np.ndarray:
        """``[left, right]`` as kernel codes (0 free, 1 clamped, 2 pinned)."""
        return np.array([BOUNDARY_CODES[self.left], BOUNDARY_CODES[self.right]], dtype=np.int64)


# ------------------------------------------------------------------------------- beam


@dataclass(frozen=True)
class Beam:
    """A uniform Reissner beam and its spatial discretisation.

    Parameters
    ----------
    length_m : float
        Length L (m) between the ends (for a pretensioned beam, the held length).
    section : Section
    material : Material
    elements : int
        Number of elements N ≥ 2; nodes ``j = 0 … N`` at spacing ``h = L/N``.
    boundary : Boundary
    losses : Losses or None
        None for a lossless beam.
    curvature_per_m : tuple of 3 floats
        Initial (rest) curvature and twist ``κ0`` (1/m) in the material frame:
        ``(twist, κ2, κ3)``. The rest shape is a helix of constant strain.
    strain_map : {"cayley", "exp", "mean", "mean4", "mean6"}
        Local coordinates of the element strain (docs/theory.md §3): ``"cayley"`` is cheap
        and second order; ``"exp"`` makes every constant-strain shape (helix, circle)
        exact at any N, at about twice the cost of the element stress; ``"mean"``,
        ½(τ⁻¹ + log), cancels a pretension's O(h²) error (strings converge at fourth
        order; straight beams only; not for the intrinsic scheme; docs/presets.md §7).
        ``"mean4"``: the mean chart plus a coupling of neighbouring elements' bending
        strains, ``−T h²/360`` (docs/theory.md §3.2.1), that cancels the tension term's
        next error, O(h⁴) (strings; ``lgvi``, ``lgvi-planar``, linear and modal).
        ``"mean6"`` (pinned–pinned beams, segment lumping): retunes that coupling, adds
        one scaled with EI and a local tension term, and lumps ``3ρA h²/40`` instead of
        ``ρA h²/12``, which cancels the bending term's O(h⁴) as well (§3.2.2).
    inertia_lumping : {"segment", "point"}
        What each node carries (docs/theory.md §3, corrected). ``"segment"``: the exact inertia
        of the rigid piece of beam it stands for — the interior node's segment
        ``[x_j − h/2, x_j + h/2]`` adds ``ρA h²/12`` to the bending rotary inertia, and
        an end node's half segment has its centre of mass ``h/4`` inside the beam. This
        cancels the leading O(h²) error of the bending partials (about 10× smaller
        errors at the same N) and halves the highest (shear cut-off) frequency, hence
        the explicit step count. ``"point"``: the lumped ``h w_j J`` of docs/theory.md §3.
    """

    length_m: float
    section: Section
    material: Material
    elements: int = 32
    boundary: Boundary = field(default_factory=Boundary)
    losses: Losses | None = None
    curvature_per_m: tuple[float, float, float] = (0.0, 0.0, 0.0)
    strain_map: Literal["cayley", "exp", "mean", "mean4", "mean6"] = "cayley"
    inertia_lumping: Literal["segment", "point"] = "segment"

    def __post_init__(self) -> None:
        object.__setattr__(self, "length_m", _positive("beam.length_m", self.length_m))
        if not isinstance(self.inertia_lumping, str) or self.inertia_lumping not in INERTIA_LUMPINGS:
            raise ParameterError("beam.inertia_lumping", self.inertia_lumping, "'segment' or 'point'")
        _instance("beam.section", self.section, Section, "a Section (circle, rectangle or tube)")
        _instance("beam.material", self.material, Material, "a Material")
        _instance("boundary", self.boundary, Boundary, "a Boundary")
        if self.losses is not None:
            _instance("beam.loss", self.losses, Losses, "a Losses (T60 targets) or None")
        if not isinstance(self.strain_map, str) or self.strain_map not in STRAIN_MAPS:
            raise ParameterError("beam.strain_map", self.strain_map, "'cayley', 'exp', 'mean', 'mean4' or 'mean6'")
        n = self.elements
        if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 2 or n > MAX_ELEMENTS:
            raise ParameterError("beam.elements", n, f"an integer from 2 to {MAX_ELEMENTS}")
        object.__setattr__(self, "elements", int(n))
        try:
            k = tuple(_real(c) for c in self.curvature_per_m)
        except TypeError:
            k = ()
        if len(k) != 3 or not all(c is not None and math.isfinite(c) for c in k):
            raise ParameterError("beam.curvature_per_m", self.curvature_per_m, "three finite numbers (1/m)")
        if self.spacing_m * math.sqrt(sum(c * c for c in k)) >= 1.0:
            raise ParameterError("beam.curvature_per_m", self.curvature_per_m, "below 1/h: refine the mesh")
        object.__setattr__(self, "curvature_per_m", k)
        if self.strain_map in MEAN_CHARTS and any(self.curvature_per_m):
            raise ParameterError("beam.strain_map", self.strain_map, "'cayley' or 'exp' for a curved beam (the mean chart has no closed inverse)")
        if self.boundary.tension_n >= 0.5 * self.material.young_pa * self.section.area_m2:
            raise ParameterError("boundary.tension_n", self.boundary.tension_n, "below E·A/2 (a strain under 50 %)")
        if self.strain_map == "mean6" and (self.inertia_lumping != "segment" or self.boundary.left != "pinned"
                                           or self.boundary.right != "pinned"):  # fmt: skip
            raise ParameterError("beam.strain_map", "mean6",
                                 "'mean' or 'mean4' unless both ends are pinned and beam.inertia_lumping is 'segment' (docs/theory.md §3.2.2)")  # fmt: skip
        self._check_derived_finite()

    def _check_derived_finite(self) -> None:
        """Refuse inputs whose node masses and inertias overflow float64, naming the
        field: the section and material (ρA, ρI) or, when those are finite, the element
        length h = L/N (``ρA h²/12``)."""
        with np.errstate(over="ignore", invalid="ignore"):
            try:
                per_length = bool(np.all(np.isfinite(self.inertia))) and math.isfinite(self.mass_kg)
            except OverflowError:
                per_length = False
            if not per_length:
                raise ParameterError("beam.material.density_kg_m3", self.material.density_kg_m3,
                                     "a density whose mass per length ρA, rotary inertia ρI and mass ρAL are finite with this section and length")  # fmt: skip
            try:
                ok = bool(np.all(np.isfinite(self.node_mass_matrices())))
            except OverflowError:
                ok = False
        if not ok:
            raise ParameterError("beam.length_m", self.length_m,
                                 f"a length whose node masses and inertias are finite (h = L/N = {self.spacing_m:.3g} m: ρA h²/12 overflows)")  # fmt: skip

    # ------------------------------------------------------------------ derived
    @property
    def spacing_m(self) -> float:
        """Element length h = L/N (m)."""
        return self.length_m / self.elements

    @property
    def nodes(self) -> int:
        """Number of nodes N + 1."""
        return self.elements + 1

    @property
    def mass_kg(self) -> float:
        """Total mass ρ A L (kg)."""
        return self.material.density_kg_m3 * self.section.area_m2 * self.length_m

    @property
    def node_weights(self) -> np.ndarray:
        """Lumped-mass weights ``w_j``: 1 inside, ½ at the two ends."""
        w = np.ones(self.nodes)
        w[0] = w[-1] = 0.5
        return w

    @property
    def inertia(self) -> np.ndarray:
        """``J = diag(ρI1, ρI2, ρI3, ρA, ρA, ρA)`` per unit length (kg·m, kg/m)."""
        rho, s = self.material.density_kg_m3, self.section
        i2, i3 = s.second_moments_m4
        a = s.area_m2
        return np.array([rho * (i2 + i3), rho * i2, rho * i3, rho * a, rho * a, rho * a])

    @property
    def node_inertia(self) -> np.ndarray:
        """Diagonal of each node's inertia about the node, per unit length (kg·m, kg):
        :attr:`inertia` plus, for ``"segment"`` lumping, ``ρA h²/12`` on the two bending
        axes — the rotary inertia of a segment of length h about its centre, and that of
        an end's half segment about its end (``ρA (h/2)(h²/48 + h²/16) = ρA (h/2) h²/12``).
        The same for every node; the nodes' masses are ``h w_j`` times this."""
        j = self.inertia.copy()
        if self.inertia_lumping == "segment":  # "mean6": 3/40 (docs/theory.md §3.2.2)
            j[1:3] += j[3] * self.spacing_m**2 * (0.075 if self.strain_map == "mean6" else 1.0 / 12.0)
        return j

    @property
    def end_offset_m(self) -> float:
        """Distance (m) from an end node to the centre of mass of its half segment,
        inward along the material axis e1: ``h/4`` for ``"segment"`` lumping, else 0.
        The left end's centre is at ``+h/4 e1``, the right end's at ``−h/4 e1``."""
        return 0.25 * self.spacing_m if self.inertia_lumping == "segment" else 0.0

    def node_mass_matrices(self) -> np.ndarray:
        """Each node's 6×6 body-frame inertia ``h w_j 𝕁_j``, shape (N+1, 6, 6), angular
        first (kg·m², kg·m, kg). Diagonal but at the two ends, where a centre of mass at
        ``c e1`` couples rotation and translation: ``𝕁 = [[J, ρA ĉ], [ρA ĉᵀ, ρA I]]``
        with ``J`` about the node (:attr:`node_inertia`)."""
        hw = self.spacing_m * self.node_weights
        out = np.zeros((self.nodes, 6, 6))
        idx = np.arange(6)
        out[:, idx, idx] = hw[:, None] * self.node_inertia[None, :]
        rho_a = self.inertia[3]
        for j, c in ((0, self.end_offset_m), (self.nodes - 1, -self.end_offset_m)):
            m_c = hw[j] * rho_a * c  # ρA ĉ with ĉ = c hat(e1): entries (1, 5) = −mc, (2, 4) = +mc
            out[j, 1, 5] = out[j, 5, 1] = -m_c
            out[j, 2, 4] = out[j, 4, 2] = m_c
        return out

    @property
    def stiffness(self) -> np.ndarray:
        """``C = diag(G It, E I2, E I3, E A, k G A, k G A)`` (N·m², N)."""
        m, s = self.material, self.section
        e, g = m.young_pa, m.shear_modulus_pa
        i2, i3 = s.second_moments_m4
        a, k = s.area_m2, s.shear_coefficient(float(m.poisson))
        return np.array([g * s.torsion_constant_m4, e * i2, e * i3, e * a, k * g * a, k * g * a])

    @property
    def reference_strain(self) -> np.ndarray:
        """Strain of the rest shape between the supports: ``(κ0, 1, 0, 0)``."""
        return np.array([*self.curvature_per_m, 1.0, 0.0, 0.0])

    @property
    def stress_free_strain(self) -> np.ndarray:
        """``ε0`` of ``σ = C(ε − ε0)``: the rest strain less the pretension stretch
        ``T/(EA)``, so the held rest shape carries the axial force T."""
        e0 = self.reference_strain
        e0[3] -= self.boundary.tension_n / (self.material.young_pa * self.section.area_m2)
        return e0

    @property
    def loss_coefficients(self) -> tuple[float, float]:
        """``(α, η)`` of the losses, (0, 0) when lossless."""
        return (0.0, 0.0) if self.losses is None else self.losses.coefficients()

    @property
    def strain_map_code(self) -> int:
        """Kernel code of the strain map (0 Cayley, 1 exp, 2 mean, 3 mean4, 4 mean6)."""
        return STRAIN_MAPS[self.strain_map]

    def node_index(self, position_m: float, field_name: str = "position_m") -> tuple[int, float]:
        """Element index and fraction ``(j, t)`` of a position along the beam (m)."""
        try:
            x = float(position_m)
        except (TypeError, ValueError):
            raise ParameterError(field_name, position_m, f"a number in [0, {self.length_m}] m") from None
        if not math.isfinite(x) or x < 0.0 or x > self.length_m:
            raise ParameterError(field_name, position_m, f"a number in [0, {self.length_m}] m (on the beam)")
        u = x / self.spacing_m
        j = min(int(u), self.elements - 1)
        return j, u - j


def rest_configuration(beam: Beam) -> tuple[np.ndarray, np.ndarray]:
    """Quaternions ``(N+1, 4)`` and positions ``(N+1, 3)`` (m) of the rest shape.

    Node 0 sits at the origin with the material frame on the spatial axes, and
    ``H_{j+1} = H_j τ(h ε_ref)`` (or ``exp``, with the exp strain map; docs/theory.md §3),
    so every element has exactly the reference strain: a straight beam along x, or a
    helix for a curved one.
    """
    from .lie import exp_se3, matrix_to_quat
    from ._rows import T

    # the helpers' interpreted twins (the same IEEE operations, bit for bit): called from
    # Python, a compiled helper costs a cache load (or a compile) in every process
    cay_s, qmul_s, qrot_s = T.cay_s, T.qmul_s, T.qrot_s
    n = beam.nodes
    q = np.zeros((n, 4))
    r = np.zeros((n, 3))
    q[0, 0] = 1.0
    x = beam.spacing_m * beam.reference_strain
    if beam.strain_map == "exp":
        G = exp_se3(x)
        t = (*matrix_to_quat(G[:3, :3]), *G[:3, 3])
    else:
        t = cay_s(*x)
    for j in range(n - 1):
        q[j + 1] = qmul_s(*q[j], *t[:4])
        q[j + 1] /= np.linalg.norm(q[j + 1])
        r[j + 1] = r[j] + np.array(qrot_s(*q[j], *t[4:]))
    return q, r
