"""reissner_audio: sound from the nonlinear physics of geometrically exact Reissner beams.

The public face: the physical model (:class:`Beam` and its parts), the time schemes
behind :func:`solve`, the instrument (:class:`Synth`, :class:`Instrument`, :func:`render`,
:func:`load_preset`) and the errors.
"""
from .model.beam import Beam, Boundary, Losses, Material, Section
from .errors import InstabilityError, ParameterError, PresetError, ReissnerError
from .audio.excitation import Force, Hammer, Pluck, Strike
from .model.linear import LinearModel, linear_model
from .audio.pickup import Pickup
from .engine.scene import RenderSettings, Scene
from .schemes import SCHEMES, Load, get_scheme, solve
from .engine.synth import Synth
from .engine.instrument import Instrument


def load_preset(name_or_path, overrides=None):
    """A :class:`Scene` from a shipped preset name or a TOML file (see :mod:`.presets`)."""
    from .presets.loader import load_preset as _load

    return _load(name_or_path, overrides)


def render(preset, overrides=None, **kwargs):
    """Render a preset or scene to audio (see :func:`reissner_audio.engine.renderer.render`)."""
    from .engine.renderer import render as _render

    return _render(preset, overrides, **kwargs)


__version__ = "0.1.0"

__all__ = [
    "Beam", "Boundary", "Losses", "Material", "Section",
    "Strike", "Hammer", "Pluck", "Force", "Pickup", "RenderSettings", "Scene",
    "InstabilityError", "ParameterError", "PresetError", "ReissnerError",
    "LinearModel", "linear_model", "SCHEMES", "Load", "get_scheme", "solve",
    "Synth", "Instrument", "load_preset", "render",
]
