"""The NumPy strains and forces of ``model/_rows`` (the linear model's stiffness and the
schemes' rest strains, no compiled code) against the numba kernels of ``_discrete`` that
the step kernels share: equal to round-off in a large random configuration, every chart,
and the linear frequencies of a model built with either to 1e-9."""
from __future__ import annotations

import numpy as np
import pytest

import reissner_audio as ra
from reissner_audio.model import _discrete, _rows, linear
from reissner_audio.model.beam import rest_configuration
from reissner_audio.model.linear import LinearModel

CHARTS = {"cayley": {}, "exp": {}, "mean": {}, "mean4": {},
          "mean6": {"inertia_lumping": "segment"}}  # fmt: skip


def beam_of(chart: str, n: int = 12) -> ra.Beam:
    bc = ra.Boundary("pinned", "pinned", tension_n=200.0) if chart == "mean6" else ra.Boundary()
    return ra.Beam(0.5, ra.Section.rectangle(0.02, 0.004), ra.Material.steel(), elements=n, boundary=bc,
                   strain_map=chart, **CHARTS[chart])  # fmt: skip


def random_configuration(beam: ra.Beam, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """Every node turned by up to ~0.5 rad about a random axis and moved by ~h/3."""
    rng = np.random.default_rng(seed)
    q, r = rest_configuration(beam)
    n = beam.nodes
    t = _rows.T.cay_s(*rng.normal(0, 0.3, (3, n)), *rng.normal(0, beam.spacing_m / 3, (3, n)))
    q = np.stack(_rows.T.qmul_s(*q.T, *t[:4]), axis=1)
    return q, r + np.stack(_rows.T.qrot_s(*q.T, *t[4:]), axis=1)


@pytest.mark.parametrize("chart", list(CHARTS))
def test_numpy_forces_and_strains_equal_the_kernels_off_rest(chart):
    beam = beam_of(chart)
    q, r = random_configuration(beam, seed=len(chart))
    h = beam.spacing_m
    inv_hw = 1.0 / (h * beam.node_weights)
    C, eps0, code = beam.stiffness, beam.stress_free_strain, beam.strain_map_code
    ref = np.empty((beam.nodes, 6))
    _discrete.element_forces(q, r, h, inv_hw, C, eps0, code, ref)
    got = _rows.element_forces(q, r, h, inv_hw, C, eps0, code)
    assert np.abs(got - ref).max() <= 1e-13 * np.abs(ref).max()
    ref_x = np.empty((beam.elements, 6))
    _discrete.compute_strains(q, r, code, ref_x)
    got_x = np.empty((beam.elements, 6))
    _rows.compute_strains(q, r, code, got_x)
    assert np.abs(got_x - ref_x).max() <= 1e-14 * np.abs(ref_x).max()


@pytest.mark.parametrize("chart", ["cayley", "mean4", "mean6"])
def test_linear_frequencies_equal_those_of_the_kernel_forces(chart, monkeypatch):
    beam = beam_of(chart, n=16)
    ours = LinearModel(beam).frequencies_hz

    def kernel_forces(q, r, h, inv_hw, C, eps0, strain_map):  # q (…, N+1, 4): one call per configuration
        out = np.empty((*q.shape[:-1], 6))
        for i in np.ndindex(q.shape[:-2]):
            _discrete.element_forces(q[i], r[i], h, inv_hw, C, eps0, strain_map, out[i])
        return out

    monkeypatch.setattr(linear, "element_forces", kernel_forces)
    theirs = LinearModel(beam).frequencies_hz
    elastic = theirs > 1e-3 * theirs.max()
    assert elastic.sum() > 10
    assert np.abs(ours[elastic] / theirs[elastic] - 1.0).max() <= 1e-9
