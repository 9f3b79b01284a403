"""What is heard, where (docs/theory.md §8): pickups along the beam.

A pickup reads, at ``position_m`` (interpolated between the two nearest nodes),
displacement (m), velocity (m/s), acceleration (m/s²) along a spatial direction or a
material axis, or the surface strain (dimensionless) of the fibre on a material axis.
Several pickups are several output channels.
"""
from __future__ import annotations

import math
import numbers
from dataclasses import dataclass
from typing import Literal

import numpy as np

from ..errors import ParameterError
from .excitation import surface_offset, unit_direction

QUANTITIES = {"displacement": 0, "velocity": 1, "acceleration": 2, "strain": 3}
MATERIAL_AXES = {"e1": 0, "e2": 1, "e3": 2}


@dataclass(frozen=True)
class Pickup:
    """One output channel.

    Parameters
    ----------
    position_m : float
        Position along the beam (m), in ``[0, L]``.
    quantity : {"displacement", "velocity", "acceleration", "strain"}
    direction : sequence of 3 floats or {"e1", "e2", "e3"}
        A spatial direction (normalised), or a material axis of the section (it turns
        with the beam). For ``"strain"`` it must be ``"e2"`` or ``"e3"``: the surface
        fibre on that axis, whose strain is the axial stretch plus the bending strain
        (``−c κ3`` on e2, ``+c κ2`` on e3, ``c`` the distance to the surface).
    name : str
        Field prefix for error messages.
    surface_offset_m : (y, z)
        Read the point at this offset (m) in the section plane (material frame) instead
        of the centreline: its displacement and velocity include the section's rotation
        (``R r``, ``R (V + Ω × r)``). Not for strain pickups.
    """

    position_m: float
    quantity: Literal["displacement", "velocity", "acceleration", "strain"] = "velocity"
    direction: object = (0.0, 0.0, 1.0)
    name: str = "pickup"
    surface_offset_m: tuple[float, float] = (0.0, 0.0)

    def __post_init__(self) -> None:
        p = self.name + "."
        x = self.position_m
        if isinstance(x, bool) or not isinstance(x, numbers.Real) or not math.isfinite(x) or x < 0:
            raise ParameterError(p + "position_m", x, "a finite position >= 0 (m) on the beam")
        object.__setattr__(self, "position_m", float(x))
        if not isinstance(self.quantity, str) or self.quantity not in QUANTITIES:
            raise ParameterError(p + "quantity", self.quantity, f"one of {sorted(QUANTITIES)}")
        object.__setattr__(self, "surface_offset_m", surface_offset(p + "surface_offset_m", self.surface_offset_m))
        if self.quantity == "strain" and self.surface_offset_m != (0.0, 0.0):
            raise ParameterError(p + "surface_offset_m", list(self.surface_offset_m), "[0, 0] for a strain pickup (it reads its own surface fibre)")
        d = self.direction
        if isinstance(d, str):
            if d not in MATERIAL_AXES:
                raise ParameterError(p + "direction", d, "a vector [x, y, z] or a material axis 'e1', 'e2', 'e3'")
            if self.quantity == "strain" and d == "e1":
                raise ParameterError(p + "direction", d, "'e2' or 'e3' for a strain pickup")
        else:
            if self.quantity == "strain":
                raise ParameterError(p + "direction", d, "'e2' or 'e3' for a strain pickup (a material axis)")
            object.__setattr__(self, "direction", tuple(unit_direction(p + "direction", d)))

    @property
    def code(self) -> int:
        return QUANTITIES[self.quantity]

    def axis_vector(self) -> tuple[int, np.ndarray]:
        """``(material axis index or −1, spatial direction or zeros)`` for the kernel."""
        if isinstance(self.direction, str):
            return MATERIAL_AXES[self.direction], np.zeros(3)
        return -1, np.asarray(self.direction, dtype=np.float64)
