"""The node solve of docs/theory.md §3.6 with its stopping rule (``_lgvi_solve_kernels.converged_s``:
stop once the next correction, predicted from the linear rate, is at round-off).

Reference the code does not produce: the discrete Euler–Poincaré equation of each node,
``D(Δt ξ)ᵀ 𝕁 ξ = b``, evaluated in numpy from the closed form of ``D(x)ᵀ`` (§3) at the
velocity the kernel returns and the ``b`` it solved for.
"""
from __future__ import annotations

import numpy as np
import pytest

import reissner_audio as ra
from reissner_audio.schemes import _lgvi_kernels as lk
from reissner_audio.schemes.filtered import FilteredLieGroupScheme
from reissner_audio.schemes.lgvi import LieGroupScheme


def _dT(x, mu):
    """``D(x)ᵀ μ = (m + ½ ω×m + ¼ ω(ω·m) + ½ v×g, g)``, ``g = f + ½ ω×f`` (docs/theory.md §3), rows: nodes."""
    w, v, m, f = x[:, :3], x[:, 3:], mu[:, :3], mu[:, 3:]
    g = f + 0.5 * np.cross(w, f)
    top = m + 0.5 * np.cross(w, m) + 0.25 * w * np.sum(w * m, axis=1, keepdims=True) + 0.5 * np.cross(v, g)
    return np.hstack([top, g])


@pytest.mark.parametrize("cls, k", [(FilteredLieGroupScheme, 1), (FilteredLieGroupScheme, 2), (LieGroupScheme, None)])
def test_the_node_solve_meets_its_equation_to_round_off(cls, k):
    """A clamped rod whirling fast (|ω| up to ~500 rad/s, |v| ~ 10 m/s: the fixed point's rate
    ``½Δt|ω|`` ≈ 5·10⁻³ at one step per sample): after 200 steps, every inner node's velocity
    solves ``D(Δt ξ)ᵀ J ξ = b`` to 10⁻¹⁴ of ``|b|`` — the early stop leaves no more than
    round-off (a rule that stopped a correction too soon would leave ~10⁻¹¹)."""
    beam = ra.load_preset("whirling-rod", {"beam.elements": 16}).beam
    dt = 1.0 / (k * 48000.0) if k else LieGroupScheme.default_step_s(beam)
    s = cls(beam, dt, check_stability=False) if k else cls(beam, dt)
    x = np.linspace(0.0, 1.0, beam.nodes)
    v = np.zeros((beam.nodes, 6))
    v[:, 0], v[:, 1], v[:, 2] = 300.0 * x, 200.0 * x * x, -150.0 * x
    v[:, 4], v[:, 5] = 10.0 * x * x, 6.0 * x * x
    v[0] = 0.0
    s.set_velocity(v)
    s.advance(200)
    s.advance(1)
    inner = slice(1, beam.nodes - 1)  # (node 0 clamped; the tip's offset centre has its own 𝕁)
    b = s._work[lk.W_E : lk.W_E + 6, inner].T
    xi = s.xi[inner]
    assert np.abs(xi[:, :3]).max() * s.dt_s > 1e-3  # the iteration has something to converge
    residual = _dT(s.dt_s * xi, s._J[None, :] * xi) - b
    for rows in (slice(0, 3), slice(3, 6)):  # angular and linear rows apart (their units differ)
        rel = np.abs(residual[:, rows]).max() / np.abs(b[:, rows]).max()
        assert rel <= 1e-14, rel
