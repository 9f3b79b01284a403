"""The Lie-group variational integrator restricted to the plane, scheme ``"lgvi-planar"``.

A straight (or in-plane curved) beam whose loads, supports and initial state all lie in
the x–y plane moves in that plane: reflection ``z → −z`` is a symmetry of the problem,
so the out-of-plane components of every node stay exactly zero. The scheme ``"lgvi"``
(docs/theory.md §3) keeps them exactly zero too, in floating point, so on such a scene it
computes three of its six unknowns per node only to carry zeros around. This scheme is
the same discrete Euler–Poincaré step on SE(2): a node is ``H = (R_z(θ), (x, y))`` and
its velocity ``ξ = (ω, v1, v2)`` (rotation about ``e3 = z``, linear along e1, e2).

Its kernels (``_planar_kernels``) are the 3D ones with the vanishing products dropped
and the order of the surviving operations kept, so the result equals ``"lgvi"`` on the
same planar problem bit for bit (tests/test_planar.py). A third of the arithmetic, and
a step organised as SIMD sweeps over the nodes instead of one latency-bound node at a
time, make it about 8× faster on the reference bar (benchmarks/bench_planar.py). Its
stable step is set by the in-plane modes only (:func:`inplane_omega_max`): the same as
in 3D for a circular section, up to ~3× larger for a flat bar bent edgewise.
Records, diagnostics, states and velocities use the 3D layouts with zeros out of plane,
so pickups, the Synth and :func:`~reissner_audio.solve` work unchanged, and a state can
move between the two schemes.

A planar motion can be unstable to out-of-plane perturbations that neither scheme sees
(both keep them exactly zero): a driven string whirls, a deep section loaded in its
stiff plane buckles laterally. The planar model is the planar *solution*, not a proof
that nature stays in the plane.
"""
from __future__ import annotations

import math
import numpy as np

from ..model.beam import Beam, rest_configuration
from ..errors import ParameterError
from ..model.linear import linear_model
from ..model.loads import LoadMap
from ..model._discrete import CLAMPED, PINNED
from ..model._rows import element_strains
from ._load_kernels import distinct_nodes, out_of_plane_share
from ._planar_kernels import WORK_ROWS, planar_advance, planar_diagnostics
from .base import Diagnostics, register_scheme
from .lgvi import ExplicitLieGroupScheme

#: Body twist / wrench components that live in the plane: rotation about e3, linear e1, e2.
IN_PLANE = np.array([2, 3, 4])
#: ... and those that must vanish.
OUT_OF_PLANE = np.array([0, 1, 5])
#: Relative size of an out-of-plane component that is refused.
PLANAR_TOL = 1e-12


def inplane_modes(beam: Beam, omega_max_rad_s: float = math.inf) -> tuple[np.ndarray, np.ndarray]:
    """Angular frequencies (rad/s, ascending) and mass-normalised shapes ``(6(N+1), k)``
    of the in-plane modes (those up to ``omega_max_rad_s``) of the linearised discrete
    model: ``K φ = ω² M φ`` of :func:`~reissner_audio.model.linear.linear_model`
    restricted to the unknowns 2, 3, 4 (rotation about e3, linear e1, e2) of every free
    node (:meth:`~reissner_audio.model.linear.LinearModel.modes`). About a planar rest
    shape the in-plane and out-of-plane unknowns decouple, so these are exactly the
    model's ``bend3`` and ``axial`` modes (and the in-plane rigid-body modes), with shapes
    that have no out-of-plane part even where a circular section makes bend2 and bend3
    degenerate."""
    return linear_model(beam).modes(omega_max_rad_s, components=IN_PLANE)


def inplane_omega_max(beam: Beam) -> float:
    """Largest in-plane angular frequency (rad/s) of the linearised discrete model,
    certified (never below the true one, :attr:`~reissner_audio.model.linear.LinearModel.omega_max`):
    what limits the planar scheme's step."""
    return linear_model(beam).omega_max_of(IN_PLANE)


@register_scheme
class PlanarLieGroupScheme(ExplicitLieGroupScheme):
    """The explicit Lie-group variational integrator on SE(2) (motion in the x–y plane).

    Reproduces :class:`~reissner_audio.schemes.lgvi.LieGroupScheme` exactly on planar
    motion. The beam's rest shape must lie in the plane: straight along x, or curved
    about e3 only (``curvature_per_m = (0, 0, κ3)``); any boundaries, both strain maps,
    Kelvin–Voigt and drag losses. Loads, hammers, velocities and configurations with
    out-of-plane components are refused (:class:`ParameterError`).

    Parameters
    ----------
    beam : Beam
    dt_s : float
        Time step (s), below the in-plane limit :meth:`stability_limit_s`.
    n_iter : int
        Most fixed-point iterations of each node's implicit solve.
    check_stability : bool
        Refuse a step at or beyond the linear stability limit.

    Attributes
    ----------
    qp, rp, xip : ndarray (2, N+1), (2, N+1), (3, N+1)
        The state, component-major: half-angle quaternions ``(w, z)``, positions
        ``(x, y)`` (m), body velocities ``(ω, v1, v2)``. The properties ``q``, ``r``,
        ``xi`` give copies in the 3D layout.

    Examples
    --------
    >>> from reissner_audio.model.beam import Beam, Section, Material
    >>> s = PlanarLieGroupScheme(Beam(0.5, Section.circle(0.005), Material.steel(), 16), 1e-6)
    >>> s.advance(100)
    """

    name = "lgvi-planar"
    nonlinear = True

    _limit_label = "in-plane stability limit"

    def __init__(self, beam: Beam, dt_s: float, n_iter: int = 8, check_stability: bool = True) -> None:
        super().__init__(beam, dt_s, n_iter, check_stability)
        n = beam.nodes
        self.qp = np.zeros((2, n))
        self.rp = np.zeros((2, n))
        self.xip = np.zeros((3, n))
        self.strain_prev = np.zeros((3, n - 1))
        self._node_force = np.zeros((3, n))
        self._work = np.zeros((WORK_ROWS, n))
        self._rest = None  # the rest state (reset)
        self._load_vec = np.zeros((0, 3))
        self._loaded = np.zeros(0, np.int64)
        # what set_loads derives, written in place (reserve_loads grows the first)
        self._load_vec_buf, self._loaded_buf, self._node_mark = np.zeros((0, 3)), np.zeros(n, np.int64), np.zeros(n, np.bool_)
        h = beam.spacing_m  # a moment counts as the force couple M/h across an element (set_loads)
        self._wrench_weights = np.array([1 / h, 1 / h, 1 / h, 1.0, 1.0, 1.0])
        self._velocity_weights = np.sqrt(self._J)  # rad/s and m/s compared as kinetic energy
        # the 3D kernel's C/h and C ε0 (same IEEE operations), in-plane entries
        self._Ch = np.ascontiguousarray((self._C / beam.spacing_m)[IN_PLANE])
        self._Ce0 = np.ascontiguousarray((self._C * self._eps0)[IN_PLANE])
        # (self._chart, the kernel's pruned strain-map argument: set by ExplicitLieGroupScheme)
        self._filt = (None,) * 5  # the stress filter of "lgvi-planar-filtered" (planar_filtered.py)
        self._plain = 0  # the kernel's unfiltered sweeps: None for "lgvi-planar-filtered" (pruned)
        self.reset()

    def _check_beam(self, beam: Beam) -> None:
        k = beam.curvature_per_m
        if k[0] != 0.0 or k[1] != 0.0:
            raise ParameterError(
                "beam.curvature_per_m", k, "(0, 0, κ3) for the planar scheme (a rest shape in the x–y plane); use 'lgvi'"
            )

    # ------------------------------------------------------------------ stability
    @classmethod
    def highest_omega(cls, beam: Beam) -> float:
        """The in-plane modes' largest (:func:`inplane_omega_max`): the step limit is at
        least the 3D one."""
        return inplane_omega_max(beam)

    # ------------------------------------------------------------------ planarity
    @classmethod
    def directed_in_plane(cls, direction) -> bool:
        """A load or hammer direction with no z component (to :data:`PLANAR_TOL`)."""
        return abs(float(direction[2])) <= PLANAR_TOL

    @classmethod
    def is_planar(cls, scene) -> tuple[bool, str]:
        """Whether a :class:`~reissner_audio.engine.scene.Scene` keeps the motion in the x–y plane
        (and its pickups listen in it), so that this scheme renders it exactly like
        ``"lgvi"``.

        Checks: a rest shape in the plane (straight along x, or curved about e3 only);
        every excitation (strike, pluck, force, hammer) directed in the plane; no pickup
        that would read zero (on the material axis e3, or on the spatial z axis). A pickup
        on another spatial direction reads its in-plane part, all there is of a planar
        motion. Boundaries, pretension (axial), load widths (along
        the beam) and the sections (principal axes e2, e3) never break the symmetry.

        Returns
        -------
        (bool, str)
            The verdict and the reason (the first offending field when not planar).
        """
        beam = scene.beam
        k = beam.curvature_per_m
        if k[0] != 0.0 or k[1] != 0.0:
            return False, f"beam.curvature_per_m = {k}: twist or curvature about e2 takes the rest shape out of the x–y plane"
        for e in scene.excitations:
            if not cls.directed_in_plane(e.direction):
                return False, f"{e.name}.direction = {tuple(e.direction)} has a z component (out-of-plane {e.kind})"
            if e.surface_offset_m[1] != 0.0:
                return False, f"{e.name}.surface_offset_m = {list(e.surface_offset_m)}: an arm along e3 twists the beam out of the plane"
        for pk in scene.pickups:
            d = pk.direction
            if pk.quantity == "strain":
                continue  # axial stretch ± in-plane bending (κ2 = 0 in the plane)
            if isinstance(d, str):
                if d == "e3":
                    return False, f"{pk.name}.direction = 'e3' listens out of the plane (it would read zero)"
            elif math.hypot(d[0], d[1]) <= PLANAR_TOL * math.hypot(*d):
                return False, f"{pk.name}.direction = {tuple(d)} listens out of the plane (it would read zero)"
        shape = "straight along x" if k[2] == 0.0 else f"curved in the plane (κ3 = {k[2]:g} 1/m)"
        return True, f"beam {shape}, every excitation in the x–y plane"

    # ---------------------------------------------------------------- 3D layouts
    @property
    def q(self) -> np.ndarray:
        """Quaternions ``(N+1, 4)`` in the 3D layout ``(w, 0, 0, z)`` (a copy)."""
        out = np.zeros((self.beam.nodes, 4))
        out[:, 0], out[:, 3] = self.qp
        return out

    @property
    def r(self) -> np.ndarray:
        """Positions ``(N+1, 3)`` (m), ``z = 0`` (a copy)."""
        out = np.zeros((self.beam.nodes, 3))
        out[:, :2] = self.rp.T
        return out

    @property
    def xi(self) -> np.ndarray:
        """Body velocities ``(N+1, 6)`` in the 3D layout (a copy)."""
        out = np.zeros((self.beam.nodes, 6))
        out[:, IN_PLANE] = self.xip.T
        return out

    # ------------------------------------------------------------------ lifecycle
    def reset(self) -> None:
        if self._rest is None:  # made once: a reset inside process() (a note-on) allocates nothing
            self.set_configuration(*rest_configuration(self.beam))
            self._rest = (self.qp.copy(), self.rp.copy(), self.strain_prev.copy())
        self.qp[:], self.rp[:], self.strain_prev[:] = self._rest
        self.xip[:] = 0.0
        self._node_force[:] = 0.0  # scratch: stale only after a failed step
        self.ham_state[:] = 0.0
        self.step_count = 0
        self._failed = None

    def set_configuration(self, q: np.ndarray, r: np.ndarray) -> None:
        """Place the nodes at quaternions ``q (N+1, 4)`` and positions ``r (N+1, 3)`` (m),
        which must describe rotations about z and positions with ``z = 0``."""
        n = self.beam.nodes
        q = np.asarray(q, dtype=np.float64)
        r = np.asarray(r, dtype=np.float64)
        if q.shape != (n, 4):
            raise ParameterError("q", q.shape, f"an array of shape {(n, 4)}")
        if r.shape != (n, 3):
            raise ParameterError("r", r.shape, f"an array of shape {(n, 3)}")
        q = q / np.linalg.norm(q, axis=1, keepdims=True)  # as the 3D scheme does
        if not np.all(np.isfinite(q)) or np.abs(q[:, 1:3]).max() > PLANAR_TOL:
            raise ParameterError("q", "out-of-plane rotation", "rotations about z only, (w, 0, 0, z), for the planar scheme")
        scale = max(np.abs(r).max(), self.beam.length_m)
        if not np.all(np.isfinite(r)) or np.abs(r[:, 2]).max() > PLANAR_TOL * scale:
            raise ParameterError("r", "z ≠ 0", "positions in the x–y plane (z = 0) for the planar scheme")
        self.qp[0] = q[:, 0]
        self.qp[1] = q[:, 3]
        self.rp[:] = r[:, :2].T
        # the 3D strains of the planar configuration (NumPy, docs/theory.md §3): their
        # in-plane entries are the planar kernels' to the bit (the same operations)
        self.strain_prev[:] = element_strains(self.q, self.r, self.beam.strain_map_code)[:, IN_PLANE].T

    def set_velocity(self, body_velocity: np.ndarray) -> None:
        """Set the body velocity ``(N+1, 6)`` of every node; the out-of-plane components
        (0, 1, 5) must vanish: above 1e-12 of the largest component (each weighted by
        ``√J``, so rad/s and m/s compare as kinetic energy) they are refused."""
        v = self._body_velocity(body_velocity)
        share = out_of_plane_share(np.ascontiguousarray(v), self._velocity_weights, OUT_OF_PLANE)
        if not np.all(np.isfinite(v)) or share > PLANAR_TOL:
            raise ParameterError(
                "body_velocity", f"out-of-plane share {share:.3g}",
                "in-plane velocities (components 0, 1, 5 zero) for the planar scheme; use 'lgvi'",
            )  # fmt: skip
        self.xip[:] = v[:, IN_PLANE].T
        self._zero_held()

    def _zero_held(self) -> None:
        for node, code in ((0, self._bc[0]), (-1, self._bc[1])):
            if code == CLAMPED:
                self.xip[:, node] = 0.0
            elif code == PINNED:
                self.xip[1:, node] = 0.0

    def set_loads(self, loads: LoadMap) -> None:
        """Use this load map; every wrench must lie in the plane (moment about z, force
        in x–y): out-of-plane parts above 1e-12 of the largest component (moments
        counted as the force couple ``M/h`` across an element) are refused."""
        vec = np.asarray(loads.vec, dtype=np.float64).reshape(-1, 6)
        share = out_of_plane_share(vec, self._wrench_weights, OUT_OF_PLANE)  # (a kernel: no numpy temporaries)
        if share > PLANAR_TOL:
            i = int(np.argmax(np.abs(vec[:, OUT_OF_PLANE]).max(axis=1)))
            raise ParameterError(
                "loads.vec", vec[i].tolist(),
                "in-plane wrenches (moment about z, force in x–y) for the planar scheme; use 'lgvi'",
            )  # fmt: skip
        super().set_loads(loads)
        self.reserve_loads(vec.shape[0])
        self._load_vec = self._load_vec_buf[: vec.shape[0]]  # (in place: no allocation once reserved)
        np.take(vec, IN_PLANE, axis=1, out=self._load_vec, mode="clip")  # (mode "raise" buffers out)
        self._loads_changed()

    def reserve_loads(self, rows: int) -> None:
        if self._load_vec_buf.shape[0] < rows:
            self._load_vec_buf = np.zeros((rows, 3))

    def _loads_changed(self) -> None:
        """The distinct nodes that loads or hammers reach (the kernel's ``loaded``), ascending."""
        self._node_force[:] = 0.0
        n = distinct_nodes(self.loads.node, self.ham_node, self._node_mark, self._loaded_buf)
        self._loaded = self._loaded_buf[:n]

    def _hammers_changed(self) -> None:
        self._loads_changed()

    def set_hammers(self, hammers: list) -> None:
        """As :meth:`Scheme.set_hammers`; every hammer must move in the x–y plane."""
        for hm in hammers:
            if abs(hm.direction[2]) > PLANAR_TOL:
                raise ParameterError(
                    hm.name + ".direction", tuple(hm.direction), "a direction in the x–y plane (z = 0) for the planar scheme"
                )
        super().set_hammers(hammers)

    # ------------------------------------------------------------------ stepping
    def _advance(self, n_steps, signals, rec_out):
        b = self.beam
        return planar_advance(
            self.qp, self.rp, self.xip, self.strain_prev, self._node_force, self._loaded, self._work,
            n_steps, self.dt_s, b.spacing_m, self._inv_hw, self._J[2], self._J[3], self._end_c, self._Ch, self._Ce0,
            self._kv_over_dt, self._drag, self._bc[0], self._bc[1], self.n_iter, self._chart, self._plain,
            self.loads.node, self._load_vec, self.loads.chan, signals,
            self.step_count, self.ham_node, self.ham_w, self.ham_dir, self.ham_par, self.ham_state,
            self.record_nodes, rec_out, *self._filt,
        )  # fmt: skip

    def diagnostics(self) -> Diagnostics:
        self._diagnose(self.beam.strain_map_code)
        return Diagnostics(float(self._diag[0]), self._diag[1:4].copy(), self._diag[4:7].copy())

    def momenta(self) -> tuple[np.ndarray, np.ndarray]:
        """As :meth:`diagnostics`' momenta, without the elastic energy (the kernel's
        strain code not compiled: the Synth's rigid-body refresh needs only these)."""
        self._diagnose(None)
        return self._diag[1:4].copy(), self._diag[4:7].copy()

    def _diagnose(self, strain_map) -> None:
        planar_diagnostics(
            self.qp, self.rp, self.xip, self.dt_s, self.beam.spacing_m, self._hw, self._J, self._end_c, self._C, self._eps0,
            strain_map, self._diag,
        )  # fmt: skip

    # --------------------------------------------------------------------- state
    def get_state(self) -> dict[str, np.ndarray]:
        """The state in the 3D layout of ``"lgvi"`` (``q, r, xi, strain_prev``), so it can
        be restored into either scheme."""
        sp = np.zeros((self.beam.elements, 6))
        sp[:, IN_PLANE] = self.strain_prev.T
        return {"q": self.q, "r": self.r, "xi": self.xi, "strain_prev": sp, "step_count": np.array(self.step_count)}

    def is_planar_state(self, state) -> bool:
        """Whether a well-formed 3D-layout state (:meth:`check_state` of ``"lgvi"``) lies
        in the plane: rotations about z, z = 0, in-plane velocities (to :data:`PLANAR_TOL`)."""
        q, r, xi = (np.asarray(state[k], dtype=np.float64) for k in ("q", "r", "xi"))
        return not (np.abs(q[:, 1:3]).max() > PLANAR_TOL or np.abs(r[:, 2]).max() > PLANAR_TOL * max(np.abs(r).max(), 1.0)
                    or out_of_plane_share(np.ascontiguousarray(xi), self._velocity_weights, OUT_OF_PLANE) > PLANAR_TOL)  # fmt: skip

    def check_state(self, state, field: str = "state", finite: bool = True) -> None:
        super().check_state(state, field, finite)
        if not self.is_planar_state(state):
            raise ParameterError(field, "out-of-plane state", "a planar state (rotations about z, z = 0, in-plane velocities)")

    def _set_state_arrays(self, state):
        q, r, xi, sp = (np.asarray(state[k], dtype=np.float64) for k in ("q", "r", "xi", "strain_prev"))
        self.qp[0], self.qp[1] = q[:, 0], q[:, 3]
        self.rp[:] = r[:, :2].T
        for i, k in enumerate(IN_PLANE):  # (basic indexing: a fancy index allocates its iterator)
            self.xip[i] = xi[:, k]
            self.strain_prev[i] = sp[:, k]
