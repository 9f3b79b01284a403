"""Every shipped preset, at its defaults, plays its partials below 5 kHz within 1 cent
of the exact continuum frequencies (issue 11, item 1).

At small amplitude a preset plays the partials of the linearised *discrete* model
(docs/theory.md §5) warped by its scheme's step (§12.4: the explicit leapfrog of
``lgvi``/``lgvi-planar`` sounds ω as (2/Δt) asin(ωΔt/2)). The references are closed
forms computed here from the section and material alone (``reference_solutions``):
exact Timoshenko frequency equations with Cowper's shear coefficient for free and
clamped ends, in both bending planes; the pretensioned pinned Timoshenko string; the
torsional wave equation for presets whose excitations twist the beam. The discrete
families are separated exactly: about the straight rest state the unknowns
(rotation e2, displacement e3), (rotation e3, displacement e2), torsion and axial
decouple, so each family's modes come from its own block of K and M. Losses shift
discrete and exact partials alike (by (γ/ω)²/2, below 1e-3 cent here) and are left out.
"""
from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.linalg

import reference_solutions as ref
from _schemes import EXPLICIT
from reissner_audio.model.linear import linear_model
from reissner_audio.presets.loader import list_presets, load_preset

BAND_HZ = 5000.0
TOL_CENTS = 1.0
FAMILY_UNKNOWNS = {"bend2": (1, 5), "bend3": (2, 4), "torsion": (0,)}  # angular first (§5.1)


def family_frequencies_hz(beam, family: str) -> np.ndarray:
    """Elastic mode frequencies (Hz) of one decoupled family of the discrete model."""
    lm = linear_model(beam)
    free = set(lm.free_dofs.tolist())
    dofs = [6 * j + c for j in range(beam.nodes) for c in FAMILY_UNKNOWNS[family] if 6 * j + c in free]
    lam = scipy.linalg.eigh(lm.stiffness_matrix[np.ix_(dofs, dofs)], lm.mass_matrix[np.ix_(dofs, dofs)], eigvals_only=True)
    w = np.sqrt(np.clip(lam, 0.0, None))
    return np.sort(w[w > 1e-6 * w.max()]) / (2 * math.pi)


def _section_constants(beam):
    """A, I2, I3, Saint-Venant It (Roark for a rectangle) and Cowper's k, from the dimensions."""
    s = beam.section
    nu = beam.material.poisson
    if s.shape == "circle":
        a, i2 = math.pi * s.radius_m**2, math.pi * s.radius_m**4 / 4
        return a, i2, i2, 2 * i2, ref.cowper_shear_coefficient("circle", nu)
    if s.shape == "tube":
        ro, ri = s.outer_radius_m, s.inner_radius_m
        a, i2 = math.pi * (ro**2 - ri**2), math.pi * (ro**4 - ri**4) / 4
        return a, i2, i2, 2 * i2, ref.cowper_shear_coefficient("tube", nu, ri / ro)
    b, t = s.width_m, s.thickness_m
    hi, lo = max(b, t), min(b, t)
    it = hi * lo**3 * (1 / 3 - 0.21 * (lo / hi) * (1 - lo**4 / (12 * hi**4)))
    return b * t, b * t**3 / 12, t * b**3 / 12, it, ref.cowper_shear_coefficient("rectangle", nu)


def exact_frequencies_hz(beam, family: str, n: int) -> np.ndarray:
    """The first ``n`` exact partials (Hz) of one family."""
    m = beam.material
    rho, e = m.density_kg_m3, m.young_pa
    g = m.shear_pa if m.shear_pa is not None else e / (2 * (1 + m.poisson))
    a, i2, i3, it, k = _section_constants(beam)
    L, bc = beam.length_m, (beam.boundary.left, beam.boundary.right)
    if family == "torsion":  # a pinned end turns freely about the axis
        ends = tuple("clamped" if x == "clamped" else "free" for x in bc)
        return ref.torsional_frequencies("-".join(sorted(ends)), n, L, rho, g, i2 + i3, it)
    i = i2 if family == "bend2" else i3
    if bc == ("pinned", "pinned"):
        return ref.timoshenko_string_frequencies(n, L, rho, e, g, a, i, k, beam.boundary.tension_n)
    return ref.timoshenko_bending_frequencies("-".join(sorted(bc)), n, L, rho, e, g, a, i, k)


def played_hz(f_hz: np.ndarray, scheme: str, dt_s: float) -> np.ndarray:
    """What a scheme sounds for a discrete partial at step Δt (docs/theory.md §12.4)."""
    if scheme in EXPLICIT:
        return np.arcsin(np.pi * f_hz * dt_s) / (np.pi * dt_s)
    return f_hz


def played_families(scene) -> tuple[str, ...]:
    """Bending in both planes; torsion too where an excitation twists the beam."""
    twist = any(np.any(np.asarray(getattr(e, "surface_offset_m", (0.0, 0.0))) != 0) for e in scene.excitations)
    return ("bend2", "bend3", "torsion") if twist else ("bend2", "bend3")


def tuning_errors_cents(scene) -> list[tuple[str, int, float, float]]:
    """``(family, partial, exact Hz, played error in cents)`` below 5 kHz."""
    _, dt = scene.oversampling()
    rows = []
    for fam in played_families(scene):
        exact = exact_frequencies_hz(scene.beam, fam, 40)
        exact = exact[exact < BAND_HZ]
        f = played_hz(family_frequencies_hz(scene.beam, fam)[: len(exact)], scene.render.scheme_name, dt)
        assert len(f) == len(exact)
        rows += [(fam, n + 1, x, 1200 * math.log2(y / x)) for n, (x, y) in enumerate(zip(exact, f))]
    return rows


def _check(name: str) -> None:
    rows = tuning_errors_cents(load_preset(name))
    assert rows
    bad = [f"{fam} #{n} at {x:.0f} Hz: {c:+.2f} cents" for fam, n, x, c in rows if abs(c) > TOL_CENTS]
    assert not bad, f"{name}: " + "; ".join(bad)


@pytest.mark.parametrize("name", [n for n, _ in list_presets()])
def test_preset_in_tune_below_5khz(name):
    _check(name)


def test_string_meshes_are_in_tune_only_with_the_mean_chart():
    """The strings need the mean strain chart (docs/presets.md §7): with Cayley strains
    the same mesh is far out of tune (second order in the tension term)."""
    scene = load_preset("steel-string", {"beam.strain_map": "cayley"})
    assert max(abs(c) for *_, c in tuning_errors_cents(scene)) > 20 * TOL_CENTS


def test_the_check_can_fail():
    """A coarse mesh of a clamped preset is out of tune: the check sees it."""
    scene = load_preset("whirling-rod", {"beam.elements": 24})
    assert max(abs(c) for *_, c in tuning_errors_cents(scene)) > 5 * TOL_CENTS
