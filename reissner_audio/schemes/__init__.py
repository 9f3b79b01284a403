"""Time schemes behind one front-end (cf. ``scipy.integrate.solve_ivp``).

``SCHEMES`` maps a name to its class; :func:`get_scheme` looks one up.
"""
from .base import SCHEMES, Diagnostics, Scheme, Solution, get_scheme, register_scheme
from . import lgvi  # noqa: F401  (registers "lgvi")

__all__ = ["SCHEMES", "Diagnostics", "Scheme", "Solution", "get_scheme", "register_scheme"]
