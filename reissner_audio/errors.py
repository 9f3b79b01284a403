"""Exceptions raised by reissner_audio.

Every error a user can trigger by bad input is a :class:`ReissnerError`; none is an
``assert`` or a bare traceback from deep inside the numerics.
"""
from __future__ import annotations


class ReissnerError(Exception):
    """Base class of every error the library raises on purpose."""


class ParameterError(ReissnerError, ValueError):
    """A parameter is outside its allowed range.

    Parameters
    ----------
    field : str
        Dotted name of the offending parameter, e.g. ``"beam.section.radius_m"``.
    value : object
        The value that was given.
    allowed : str
        Human-readable description of the allowed range, e.g. ``"> 0 and finite"``.
    """

    def __init__(self, field: str, value: object, allowed: str) -> None:
        self.field = field
        self.value = value
        self.allowed = allowed
        super().__init__(f"{field} = {value!r} is not allowed: must be {allowed}")


class PresetError(ReissnerError, ValueError):
    """A preset file cannot be found, parsed or validated."""


class InstabilityError(ReissnerError, RuntimeError):
    """The time scheme blew up (a non-finite or runaway state).

    Parameters
    ----------
    step : int
        Index of the time step at which the state left the finite range.
    time_s : float
        Simulated time of that step, in seconds.
    node : int
        Index of the first node whose state is not finite.
    scheme : str
        Name of the scheme that failed.
    """

    def __init__(self, step: int, time_s: float, node: int, scheme: str = "") -> None:
        self.step = int(step)
        self.time_s = float(time_s)
        self.node = int(node)
        self.scheme = scheme
        what = f"scheme {scheme!r}" if scheme else "the scheme"
        super().__init__(
            f"{what} became unstable at step {self.step} (t = {self.time_s:.6g} s), "
            f"node {self.node}: the state is no longer finite. Use a smaller time step "
            f"(more oversampling) or a weaker excitation."
        )
