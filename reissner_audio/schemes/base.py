"""The interface that every time scheme implements, and the scheme registry.

Like ``scipy.integrate.solve_ivp``'s methods, schemes are classes registered by name;
the front-end (:func:`reissner_audio.schemes.solve`) and the synth drive any of them
through this interface only.

Every scheme keeps the configuration of the recorded nodes in one layout, a row of 13
numbers per node: position ``r`` (3, m), unit quaternion ``q`` (4) and body velocity
``ξ = (Ω, V)`` (6, rad/s and m/s), so pickups read all schemes alike.
"""
from __future__ import annotations

import difflib
import math
from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from ..model.beam import Beam
from ..errors import InstabilityError, ParameterError
from ..model.loads import LoadMap
from ._load_kernels import nodes_in_range

RECORD_WIDTH = 13

SCHEMES: dict[str, type["Scheme"]] = {}


def register_scheme(cls: type["Scheme"]) -> type["Scheme"]:
    """Class decorator: make a scheme available by its ``name``."""
    SCHEMES[cls.name] = cls
    return cls


def get_scheme(name: str) -> type["Scheme"]:
    """The scheme class registered as ``name`` (a ParameterError names the choices)."""
    try:
        return SCHEMES[name]
    except (KeyError, TypeError):
        close = difflib.get_close_matches(str(name), SCHEMES, n=1)
        hint = f" (did you mean {close[0]!r}?)" if close else ""
        raise ParameterError("render.scheme", name, f"one of {sorted(SCHEMES)}{hint}") from None


@dataclass(frozen=True)
class Diagnostics:
    """Invariants of the current state (spatial frame).

    Attributes
    ----------
    energy_j : float
        Kinetic + elastic energy (J).
    angular_momentum : ndarray (3,)
        About the origin (N·m·s).
    linear_momentum : ndarray (3,)
        (N·s).
    """

    energy_j: float
    angular_momentum: np.ndarray
    linear_momentum: np.ndarray


class Scheme(ABC):
    """A fixed-step time scheme for one beam.

    Parameters
    ----------
    beam : Beam
    dt_s : float
        Time step (s).
    """

    name: ClassVar[str]
    #: True when the scheme carries the geometric nonlinearity.
    nonlinear: ClassVar[bool]
    #: The strain maps (``Beam.strain_map``) it steps.
    strain_maps: ClassVar[tuple[str, ...]] = ("cayley", "exp", "mean")
    #: Fixed oversampling for ``render.oversample = "auto"`` (None: from the step).
    auto_oversample: ClassVar[int | None] = None
    #: Constructor options a scene may set (``render.scheme_options``): name → the
    #: allowed values, a tuple of choices or a ``range`` of integers.
    scene_options: ClassVar[dict[str, tuple | range]] = {}

    @classmethod
    def default_step_s(cls, beam: Beam) -> float:
        """A step (s) this scheme runs well at for ``beam`` (a margin below any limit)."""
        from ..model.linear import linear_model

        return linear_model(beam).stable_step_s()

    def __init__(self, beam: Beam, dt_s: float) -> None:
        if isinstance(dt_s, bool) or not isinstance(dt_s, (int, float)) or not math.isfinite(dt_s) or dt_s <= 0:
            raise ParameterError("dt_s", dt_s, "a positive finite time step (s)")
        if beam.strain_map not in self.strain_maps:
            raise ParameterError("beam.strain_map", beam.strain_map, f"one of {self.strain_maps} for scheme {self.name!r}")
        self.beam = beam
        self.dt_s = float(dt_s)
        self.step_count = 0
        self._failed: InstabilityError | None = None
        self.loads = LoadMap.empty()
        self.record_nodes = np.zeros(0, np.int64)
        self.hammers: list = []
        self.ham_node = np.zeros((0, 2), np.int64)
        self.ham_w = np.zeros((0, 2))
        self.ham_dir = np.zeros((0, 3))
        self.ham_par = np.zeros((0, 7))
        self.ham_state = np.zeros((0, 3))

    # ---------------------------------------------------------------- lifecycle
    @abstractmethod
    def reset(self) -> None:
        """Back to the rest state at step 0, keeping the beam, step, loads and recording."""

    @abstractmethod
    def set_velocity(self, body_velocity: np.ndarray) -> None:
        """Set the body velocity of every node, ``(N+1, 6)`` (rad/s, m/s)."""

    def _body_velocity(self, body_velocity) -> np.ndarray:
        """``body_velocity`` as a float array of shape ``(N+1, 6)``, else ParameterError."""
        v = np.asarray(body_velocity, dtype=np.float64)
        if v.shape != (self.beam.nodes, 6):
            raise ParameterError("body_velocity", v.shape, f"an array of shape {(self.beam.nodes, 6)}")
        return v

    @abstractmethod
    def _advance(self, n_steps: int, signals: np.ndarray, rec_out: np.ndarray) -> tuple[int, int]:
        """Kernel call; returns ``(-1, -1)`` or the failing ``(step, node)``."""

    @abstractmethod
    def diagnostics(self) -> Diagnostics:
        """Energy and momenta of the current state."""

    def momenta(self) -> tuple[np.ndarray, np.ndarray]:
        """Spatial angular (N·m·s) and linear (N·s) momentum of the current state: those
        of :meth:`diagnostics` (a scheme may skip the energy)."""
        d = self.diagnostics()
        return d.angular_momentum, d.linear_momentum

    @abstractmethod
    def get_state(self) -> dict[str, np.ndarray]:
        """Copies of the state arrays (restore with :meth:`set_state`)."""

    @abstractmethod
    def _set_state_arrays(self, state: dict[str, np.ndarray]) -> None: ...

    # ---------------------------------------------------------------- shared
    @property
    def time_s(self) -> float:
        """Simulated time (s)."""
        return self.step_count * self.dt_s

    def check_state(self, state, field: str = "state", finite: bool = True) -> None:
        """Refuse a state :meth:`set_state` could not restore exactly: not a mapping, a key
        missing or unknown, an array of another shape or (``finite``) with a non-finite
        value, a step count that is not an integer ≥ 0 (:class:`ParameterError` naming
        ``field.key``). Changes nothing."""
        from collections.abc import Mapping

        ref = self.state()
        if not isinstance(state, Mapping):
            raise ParameterError(field, type(state).__name__, "a dict from state() / get_state()")
        extra = sorted(str(k) for k in state if k not in ref)
        if extra:
            raise ParameterError(field, extra, f"only the keys {sorted(ref)}")
        for key, want in ref.items():
            name = f"{field}.{key}"
            if key not in state:
                if key == "hammer_state":
                    continue  # a get_state() without the hammers: they are kept
                raise ParameterError(name, "missing", "the arrays of a state from get_state()")
            if key == "step_count":
                raw = np.asarray(state[key]) if not isinstance(state[key], bool) else np.asarray(0.5)
                if raw.shape != () or raw.dtype.kind not in "iu" or int(raw) < 0:
                    raise ParameterError(name, state[key], "an integer >= 0")
                continue
            try:
                a = np.asarray(state[key], dtype=np.float64)
            except (TypeError, ValueError):
                raise ParameterError(name, type(state[key]).__name__, f"a float array of shape {want.shape}") from None
            if a.shape != want.shape:
                raise ParameterError(name, a.shape, f"a float array of shape {want.shape}")
            if finite and not np.all(np.isfinite(a)):
                raise ParameterError(name, "non-finite", "finite values (a state from get_state)")

    def set_state(self, state: dict[str, np.ndarray]) -> None:
        """Restore a state from :meth:`get_state` (bit-exact). Its layout is checked
        (:meth:`check_state`); a non-finite value is taken, and stops the next step with
        an :class:`~reissner_audio.errors.InstabilityError` (the Synth refuses it)."""
        self.check_state(state, finite=False)
        self._restore(state)

    def _restore(self, state) -> None:
        """:meth:`set_state` unchecked (a state the engine made itself; allocates nothing)."""
        self._set_state_arrays(state)
        self.step_count = int(state["step_count"])
        if "hammer_state" in state:
            self.ham_state[:] = state["hammer_state"]
        self._failed = None

    def state(self) -> dict[str, np.ndarray]:
        """:meth:`get_state` plus the hammers' state (what :meth:`set_state` restores)."""
        st = self.get_state()
        st["hammer_state"] = self.ham_state.copy()
        return st

    def set_loads(self, loads: LoadMap) -> None:
        """Use this sparse load map from now on."""
        if not nodes_in_range(loads.node, self.beam.nodes):  # (a kernel: no numpy reductions)
            raise ParameterError("loads.node", loads.node, f"node indices in [0, {self.beam.nodes - 1}]")
        self.loads = loads

    def reserve_loads(self, rows: int) -> None:
        """Room for load maps of up to ``rows`` rows: a later :meth:`set_loads` of at most
        that many derives what it needs into buffers (allocates nothing of its size;
        an event reserves, ``process()`` sets). Nothing to reserve here."""

    def set_hammers(self, hammers: list) -> None:
        """Couple these :class:`~reissner_audio.audio.excitation.Hammer` s to the beam (each
        touches it at its ``time_s``, rounded up to a step). Resets their state."""
        from ..model.loads import node_weights

        n = len(hammers)
        self.hammers = list(hammers)
        self.ham_node = np.zeros((n, 2), np.int64)
        self.ham_w = np.zeros((n, 2))
        self.ham_dir = np.zeros((n, 3))
        self.ham_par = np.zeros((n, 7))
        self.ham_state = np.zeros((n, 3))
        for i, hm in enumerate(hammers):
            nodes, w = node_weights(self.beam, hm.position_m, 0.0, hm.name + ".position_m")
            self.ham_node[i, : len(nodes)] = nodes
            self.ham_node[i, len(nodes) :] = nodes[-1]
            self.ham_w[i, : len(w)] = w
            self.ham_dir[i] = hm.direction
            self.ham_par[i] = [hm.mass_kg, hm.stiffness, hm.exponent, math.ceil(hm.time_s / self.dt_s - 1e-9), hm.speed_m_s,
                              *hm.surface_offset_m]
        self._hammers_changed()

    def _hammers_changed(self) -> None:
        """Hook for schemes that precompute hammer data."""

    def set_extra_drag(self, alpha_per_s: float) -> None:
        """Add ``alpha_per_s`` (1/s, ≥ 0) to the beam's air drag α from now on: every mode
        decays ``α/2`` faster (docs/theory.md §7); 0 restores the beam's own losses. An
        instrument's damper (docs/instrument.md)."""
        raise ParameterError("scheme", self.name, "a scheme with a variable drag (lgvi, lgvi-planar, modal)")

    def set_recording(self, nodes) -> None:
        """Record the state of these nodes after every step (see module docstring)."""
        nodes = np.asarray(nodes, dtype=np.int64).reshape(-1)
        if nodes.size and (nodes.min() < 0 or nodes.max() >= self.beam.nodes):
            raise ParameterError("record_nodes", nodes.tolist(), f"node indices in [0, {self.beam.nodes - 1}]")
        self.record_nodes = nodes

    def advance(self, n_steps: int, signals: np.ndarray | None = None, rec_out: np.ndarray | None = None) -> None:
        """Advance ``n_steps`` steps.

        Parameters
        ----------
        n_steps : int
            Steps to take (0 allowed).
        signals : ndarray (n_channels, ≥ n_steps), optional
            Load signals of these steps; missing means no load.
        rec_out : ndarray (≥ n_steps, len(record_nodes), 13), optional
            Receives the recorded node states (preallocated by the caller).

        Raises
        ------
        InstabilityError
            If the state leaves its finite range; the scheme then refuses to step
            again until :meth:`reset` or :meth:`set_state`.
        """
        if self._failed is not None:
            raise self._failed
        if n_steps == 0:
            return
        if signals is None:
            signals = np.zeros((max(self.loads.n_channels, 1), n_steps))
        else:  # a column slice would compile the kernel again for an 'A'-layout array
            signals = np.ascontiguousarray(signals, dtype=np.float64)
        if rec_out is None:
            rec_out = np.zeros((n_steps, len(self.record_nodes), RECORD_WIDTH))
        step, node = self._advance(n_steps, signals, rec_out)
        if step >= 0:
            self.step_count += step
            self._failed = InstabilityError(self.step_count, self.time_s, node, self.name)
            raise self._failed
        self.step_count += n_steps


@dataclass
class Solution:
    """Result of :func:`solve` (cf. ``scipy.integrate.OdeResult``).

    Attributes
    ----------
    t_s : ndarray (n,)
        Times of the recorded states (s).
    records : ndarray (n, k, 13)
        Recorded node states (see :mod:`reissner_audio.schemes.base`).
    diag_t_s, energy_j, momentum : ndarray
        Diagnostics times (s), energy (J) and spatial momentum ``(n_d, 6)``
        (angular about the origin N·m·s, then linear N·s).
    status : int
        0 success, −1 the scheme became unstable.
    message : str
    scheme : Scheme
        The scheme object, in its final state.
    """

    t_s: np.ndarray
    records: np.ndarray
    diag_t_s: np.ndarray
    energy_j: np.ndarray
    momentum: np.ndarray
    status: int
    message: str
    scheme: Scheme

    @property
    def success(self) -> bool:
        return self.status == 0
