"""What the work–precision and stability studies share: argument checks, the scenes of
one study render (scheme, mesh, step, strength set by dotted keys), and plain-data
conversion. Private to :mod:`.work_precision` and :mod:`.stability`."""
from __future__ import annotations

import math
import numbers
import os
from collections.abc import Mapping, Sequence

import numpy as np

from .compare import strength_overrides
from ..errors import ParameterError
from ..model.linear import linear_model
from ..presets.loader import load_preset
from ..engine.renderer import render
from ..engine.scene import Scene

#: Model of each scheme name (``render.model``).
_MODEL = {"lgvi": "nonlinear", "lgvi-planar": "nonlinear", "intrinsic": "nonlinear", "lgvi-filtered": "nonlinear",
          "lgvi-planar-filtered": "nonlinear", "modal": "linear", "modal-leapfrog": "linear"}  # fmt: skip


# ===================================================================== checks
def _names(field: str, value: object, allowed: Sequence[str]) -> tuple[str, ...]:
    if isinstance(value, str):
        value = (value,)
    if not isinstance(value, (Sequence, np.ndarray)) or not len(value):
        raise ParameterError(field, value, "one or more of " + ", ".join(allowed))
    for v in value:
        if v not in allowed:
            raise ParameterError(field, value, "one or more of " + ", ".join(allowed))
    return tuple(value)


def _numbers(field: str, value: object, *, integer: bool = False, lo: float = 0.0, hi: float = math.inf) -> tuple:
    """A non-empty sequence of finite numbers in ``(lo, hi]`` (integers if asked), sorted."""
    kind = "integers" if integer else "numbers"
    allowed = f"one or more distinct finite {kind} > {lo:g}" + (f" and <= {hi:g}" if math.isfinite(hi) else "")
    if isinstance(value, (str, bytes)) or not isinstance(value, (Sequence, np.ndarray)) or not len(value):
        raise ParameterError(field, value, allowed)
    out = []
    for v in value:
        ok = isinstance(v, numbers.Integral) if integer else isinstance(v, numbers.Real)
        if isinstance(v, (bool, np.bool_)) or not ok or not math.isfinite(float(v)) or not lo < float(v) <= hi:
            raise ParameterError(field, list(value), allowed)
        out.append(int(v) if integer else float(v))
    if len(set(out)) != len(out):
        raise ParameterError(field, list(value), allowed + " (a value is repeated)")
    return tuple(sorted(out))


def _positive(field: str, value: object, hi: float = math.inf) -> float:
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Real) or not math.isfinite(float(value)) \
            or not 0 < float(value) <= hi:  # fmt: skip
        raise ParameterError(field, value, "a finite number > 0" + (f" and <= {hi:g}" if math.isfinite(hi) else ""))
    return float(value)


def _channel_and_count(channel: object, n_partials: object) -> None:
    """Check a pickup index and a number of partials (1 … 64)."""
    if isinstance(channel, bool) or not isinstance(channel, numbers.Integral) or channel < 0:
        raise ParameterError("channel", channel, "a pickup index >= 0")
    if isinstance(n_partials, bool) or not isinstance(n_partials, numbers.Integral) or not 1 <= n_partials <= 64:
        raise ParameterError("n_partials", n_partials, "an integer from 1 to 64")


def _preset(scene: object) -> str | os.PathLike:
    if isinstance(scene, Scene) or not isinstance(scene, (str, os.PathLike)):
        raise ParameterError("scene", type(scene).__name__, "a preset name or a .toml path (the study sets its keys)")
    return scene


# ===================================================================== scenes
def _scene_overrides(preset, overrides: Mapping, scheme: str, elements: int | None, k: int | str | None,
                     strength: float, duration_s: float, fs_hz: float | None = None,
                     scheme_options: Mapping | None = None) -> dict:  # fmt: skip
    """Dotted keys for one render of the study (physical units, the preset's pickups)."""
    out = dict(overrides)
    out["render.scheme_options"] = {}  # the study sets the scheme: only its own options
    out.update({f"render.scheme_options.{name}": v for name, v in (scheme_options or {}).items()})
    if elements is not None:
        out["beam.elements"] = int(elements)
    out.update({"render.model": _MODEL[scheme], "render.scheme": scheme, "render.duration_s": float(duration_s), "render.tail": "cut",
                "render.normalize": "none"})  # fmt: skip
    if k is not None:
        out["render.oversample"] = k
    if fs_hz is not None:
        out["render.sample_rate_hz"] = float(fs_hz)
    base = load_preset(preset, out)
    out.update(strength_overrides(base, strength))
    return out


def _render(preset, over: dict, channel: int):
    """``(signal, fs, cpu s per audio s, K, Δt)`` of one render."""
    scene = load_preset(preset, over)
    res = render(scene)
    if channel >= res.audio.shape[1]:
        raise ParameterError("channel", channel, f"a pickup index from 0 to {res.audio.shape[1] - 1}")
    return res.audio[:, channel], res.sample_rate_hz, res.wall_time_s / res.duration_s, res.oversample, res.dt_s


def _auto_k(preset, over: Mapping, scheme: str, elements: int) -> int:
    o = dict(over)
    o.update({"beam.elements": int(elements), "render.model": _MODEL[scheme], "render.scheme": scheme,
              "render.oversample": "auto"})  # fmt: skip
    return load_preset(preset, o).oversampling()[0]


def _jsonable(obj):
    if isinstance(obj, dict):
        return {k: _jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_jsonable(v) for v in obj]
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    return obj


def _omega_max(scheme: str, beam) -> float:
    """The ω_max that sets the scheme's step (rad/s): the in-plane one for the planar
    scheme (it moves only the in-plane modes), else the linearised model's."""
    if scheme in ("lgvi-planar", "lgvi-planar-filtered"):
        from ..schemes.planar import inplane_omega_max

        return float(inplane_omega_max(beam))
    return linear_model(beam).omega_max
