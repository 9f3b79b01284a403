"""Spatial-frame loads on the nodes (docs/theory.md §3 "Forcing").

A load is a spatial wrench (moment N·m, force N) times a signal. It reaches the kernels
as a sparse map: ``node[i]`` receives ``vec[i] * signals[chan[i], step]``. A point load between
two nodes is shared linearly between them; a distributed load of full width
``width_m`` uses a raised-cosine (Hann) window whose node weights sum to one, so the
total force is the same whatever the mesh.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .beam import Beam
from ..errors import ParameterError


def node_weights(beam: Beam, position_m: float, width_m: float = 0.0, field: str = "position_m") -> tuple[np.ndarray, np.ndarray]:
    """Nodes and weights (summing to 1) that carry a load at ``position_m`` (m).

    ``width_m = 0`` gives a point load interpolated between the two nearest nodes;
    otherwise a Hann window of full width ``width_m`` centred at ``position_m``
    (clipped to the beam, renormalised).
    """
    j, t = beam.node_index(position_m, field)
    if not (isinstance(width_m, (int, float)) and math.isfinite(width_m) and width_m >= 0):
        raise ParameterError(field.rsplit(".", 1)[0] + ".width_m" if "." in field else "width_m", width_m, "a finite number >= 0 (m)")
    if width_m <= beam.spacing_m:
        nodes = np.array([j, j + 1])
        w = np.array([1.0 - t, t])
    else:
        s = np.arange(beam.nodes) * beam.spacing_m
        u = (s - position_m) / width_m
        w = np.where(np.abs(u) < 0.5, np.cos(np.pi * u) ** 2, 0.0) * beam.node_weights
        nodes = np.flatnonzero(w > 0)
        w = w[nodes]
    keep = w > 0
    nodes, w = nodes[keep], w[keep]
    return nodes.astype(np.int64), w / w.sum()


@dataclass
class LoadMap:
    """Sparse node load map for the kernels (arrays of equal length m)."""

    node: np.ndarray  # (m,) int64
    vec: np.ndarray  # (m, 6) float64: moment (N·m) and force (N) per unit signal
    chan: np.ndarray  # (m,) int64

    @classmethod
    def empty(cls) -> "LoadMap":
        return cls(np.zeros(0, np.int64), np.zeros((0, 6)), np.zeros(0, np.int64))

    @property
    def n_channels(self) -> int:
        return int(self.chan.max()) + 1 if self.chan.size else 0

    def add(
        self, beam: Beam, position_m: float, force_n, channel: int, width_m: float = 0.0,
        field: str = "position_m", moment_nm=(0.0, 0.0, 0.0),
    ) -> None:
        """Add a spatial force ``force_n`` (N) and moment ``moment_nm`` (N·m) per unit
        signal on ``channel``."""
        direction = np.concatenate([np.asarray(moment_nm, np.float64), np.asarray(force_n, np.float64)])
        nodes, w = node_weights(beam, position_m, width_m, field)
        self.node = np.concatenate([self.node, nodes])
        self.vec = np.concatenate([self.vec, w[:, None] * direction[None, :]])
        self.chan = np.concatenate([self.chan, np.full(len(nodes), channel, np.int64)])


def body_frame_wrenches(R: np.ndarray, vec: np.ndarray, out: np.ndarray) -> np.ndarray:
    """Load rows' spatial wrenches ``vec`` (m, 6) in the rest body frames ``R`` (m, 3, 3) of
    their nodes, ``(Rᵀ vec[:3], Rᵀ vec[3:])`` — the frame the modal shapes are in (the
    linear modes, docs/theory.md §5) — into ``out`` (m, 6), which is returned; nothing else
    allocated."""
    Rt = R.transpose(0, 2, 1)
    np.matmul(Rt, vec[:, :3, None], out=out[:, :3, None])
    np.matmul(Rt, vec[:, 3:, None], out=out[:, 3:, None])
    return out
