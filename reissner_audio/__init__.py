"""reissner_audio: sound from the nonlinear physics of geometrically exact Reissner beams."""
from .beam import Beam, Boundary, Losses, Material, Section
from .errors import InstabilityError, ParameterError, PresetError, ReissnerError
from .linear import LinearModel, linear_model
from .schemes import SCHEMES, Load, get_scheme, solve

__version__ = "0.1.0"

__all__ = [
    "Beam", "Boundary", "Losses", "Material", "Section",
    "InstabilityError", "ParameterError", "PresetError", "ReissnerError",
    "LinearModel", "linear_model", "SCHEMES", "Load", "get_scheme", "solve",
]
