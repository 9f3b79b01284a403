"""Scheme sets the tests share."""
from __future__ import annotations

import numpy as np

import reissner_audio as ra
from reissner_audio.engine.rigid import excitation_load_map
from reissner_audio.schemes.substeps import change_step

#: The explicit leapfrog schemes, step-filtered one aside: they sound a partial at
#: ``arcsin(π f Δt)/(π Δt)`` (docs/theory.md §12.4), and a held beam's voice glides (KC)
#: on them on its way to the linear model (on lgvi-planar-filtered it has no KC phase,
#: §15.10); the voice tests plan their instruments on them (``LEAPFROG_SCHEMES``).
EXPLICIT = ("lgvi", "lgvi-planar", "modal-leapfrog")


def ring_bump(scheme, amplitude: float, centre_m: float, width_m: float, node: int, n_steps: int):
    """The bending rotation rate (record column 11) of ``node`` over ``n_steps`` of ``scheme``
    set ringing by a Gaussian transverse velocity bump (``amplitude`` m/s on e3, centred at
    ``centre_m`` with width ``width_m``): the small-amplitude partials' sound."""
    beam = scheme.beam
    v = np.zeros((beam.nodes, 6))
    xs = np.arange(beam.nodes) * beam.spacing_m
    v[:, 4] = amplitude * np.exp(-(((xs - centre_m) / width_m) ** 2))
    scheme.set_velocity(v)
    scheme.set_recording([node])
    rec = np.zeros((n_steps, 1, 13))
    scheme.advance(n_steps, rec_out=rec)
    return rec[:, 0, 11]


def uncontracted_filtered():
    """``"lgvi-filtered"`` stepping through ``lgvi_advance``: its step without the FMA contraction
    it ships with (``_numba.CONTRACT``, docs/theory.md §15.3), the arithmetic of ``"lgvi"`` and of
    the planar twin, operation for operation (a reference the contracted step is compared to)."""
    from reissner_audio.schemes._lgvi_kernels import lgvi_advance
    from reissner_audio.schemes.filtered import FilteredLieGroupScheme

    class Uncontracted(FilteredLieGroupScheme):
        _step_kernel = staticmethod(lgvi_advance)

    return Uncontracted


def strike(beam, scheme, steps, direction=(0.0, 0.6, 0.8)):
    """An off-centre 1 ms strike (oblique by default: it twists the rod and moves it) on
    ``scheme`` from rest; returns its impulse vector (N·s): the load signal summed times Δt."""
    e = ra.Strike(time_s=0.0, position_m=0.33, direction=direction, impulse_ns=0.02, duration_s=1e-3,
                  width_m=0.04, name="s")  # fmt: skip
    scheme.set_loads(excitation_load_map(beam, [e]))
    sig = np.zeros((1, steps))
    e.fill(0, scheme.dt_s, sig[0])
    scheme.advance(steps, sig)
    return float(np.sum(sig[0])) * scheme.dt_s * np.array(e.direction) / np.linalg.norm(e.direction)


def assert_momenta_kept(a, b, xi, spin_rad_s, least_miss):
    """Set ``xi`` on ``a``, step, hand over a → b → a → b (stepping between): both momenta
    unchanged to 1e-9, where a hand-over that kept ξ misses ¼ |Δt_b² − Δt_a²| ω² of the spin's
    (asserted above ``least_miss``: what the test tells apart)."""
    a.set_velocity(xi)
    a.advance(50)
    a0, l0 = a.momenta()
    assert 0.25 * abs(b.dt_s**2 - a.dt_s**2) * spin_rad_s**2 > least_miss
    for src, dst in ((a, b), (b, a), (a, b)):
        change_step(src, dst)
        ang, lin = dst.momenta()
        assert np.abs(ang - a0).max() <= 1e-9 * np.abs(a0).max()
        assert np.abs(lin - l0).max() <= 1e-9 * np.abs(l0).max()
        dst.advance(100)
    ang, lin = b.momenta()
    assert np.abs(ang - a0).max() <= 1e-9 * np.abs(a0).max() and np.abs(lin - l0).max() <= 1e-9 * np.abs(l0).max()
