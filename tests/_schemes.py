"""Scheme sets the tests share."""
from __future__ import annotations

#: The explicit leapfrog schemes, step-filtered one aside: they sound a partial at
#: ``arcsin(π f Δt)/(π Δt)`` (docs/theory.md §12.4), and a held beam's voice glides (KC)
#: on them on its way to the linear model (on lgvi-planar-filtered it has no KC phase,
#: §15.10); the voice tests plan their instruments on them (``LEAPFROG_SCHEMES``).
EXPLICIT = ("lgvi", "lgvi-planar", "modal-leapfrog")
