"""Time schemes behind one front-end (cf. ``scipy.integrate.solve_ivp``).

``SCHEMES`` maps a name to its class; :func:`get_scheme` looks one up and
:func:`solve` runs one.
"""
from .base import SCHEMES, Diagnostics, Scheme, Solution, get_scheme, register_scheme
from . import filtered, intrinsic, lgvi, modal, planar, planar_filtered  # noqa: F401  (register the schemes)
from .planar_filtered import FILTERED_SCHEMES, PLANAR_TWINS
from .solve import Load, solve

__all__ = ["FILTERED_SCHEMES", "PLANAR_TWINS", "SCHEMES", "Diagnostics", "Load", "Scheme", "Solution", "get_scheme",
           "register_scheme", "solve"]
