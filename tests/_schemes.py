"""Scheme sets the tests share."""
from __future__ import annotations

#: The explicit leapfrog schemes, step-filtered one aside: they sound a partial at
#: ``arcsin(π f Δt)/(π Δt)`` (docs/theory.md §12.4), and a held beam's voice glides (KC)
#: on them on its way to the linear model (on lgvi-planar-filtered it has no KC phase,
#: §15.10); the voice tests plan their instruments on them (``LEAPFROG_SCHEMES``).
EXPLICIT = ("lgvi", "lgvi-planar", "modal-leapfrog")


def ring_bump(scheme, amplitude: float, centre_m: float, width_m: float, node: int, n_steps: int):
    """The bending rotation rate (record column 11) of ``node`` over ``n_steps`` of ``scheme``
    set ringing by a Gaussian transverse velocity bump (``amplitude`` m/s on e3, centred at
    ``centre_m`` with width ``width_m``): the small-amplitude partials' sound."""
    import numpy as np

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
