"""reissner_audio: sound from the nonlinear physics of geometrically exact Reissner beams.

The public face: the physical model (:class:`Beam` and its parts), the time schemes
behind :func:`solve`, the instrument (:class:`Synth`, :class:`Instrument`, :func:`render`,
:func:`load_preset`) and the errors.

The names are loaded on first use (PEP 562), so ``import reissner_audio`` is quick and
numba, scipy and the kernels are imported only when something needs them.
"""
from importlib import import_module

from ._version import __version__
from .errors import InstabilityError, ParameterError, PresetError, ReissnerError

#: public name → the module that defines it
_LAZY = {
    "Beam": ".model.beam", "Boundary": ".model.beam", "Losses": ".model.beam", "Material": ".model.beam",
    "Section": ".model.beam",
    "Force": ".audio.excitation", "Hammer": ".audio.excitation", "Pluck": ".audio.excitation",
    "Strike": ".audio.excitation",
    "LinearModel": ".model.linear", "linear_model": ".model.linear",
    "Pickup": ".audio.pickup",
    "RenderSettings": ".engine.scene", "Scene": ".engine.scene",
    "SCHEMES": ".schemes", "Load": ".schemes", "get_scheme": ".schemes", "solve": ".schemes",
    "Synth": ".engine.synth",
    "Instrument": ".engine.instrument",
}


def __getattr__(name: str):
    if name in _LAZY:
        value = getattr(import_module(_LAZY[name], __name__), name)
        globals()[name] = value  # once
        return value
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__():
    return sorted(set(globals()) | set(_LAZY))


def load_preset(name_or_path, overrides=None):
    """A :class:`Scene` from a shipped preset name or a TOML file (see :mod:`.presets`)."""
    from .presets.loader import load_preset as _load

    return _load(name_or_path, overrides)


def render(preset, overrides=None, **kwargs):
    """Render a preset or scene to audio (see :func:`reissner_audio.engine.renderer.render`)."""
    from .engine.renderer import render as _render

    return _render(preset, overrides, **kwargs)


__all__ = [
    "__version__",
    "Beam", "Boundary", "Losses", "Material", "Section",
    "Strike", "Hammer", "Pluck", "Force", "Pickup", "RenderSettings", "Scene",
    "InstabilityError", "ParameterError", "PresetError", "ReissnerError",
    "LinearModel", "linear_model", "SCHEMES", "Load", "get_scheme", "solve",
    "Synth", "Instrument", "load_preset", "render",
]
