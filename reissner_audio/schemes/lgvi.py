"""The explicit discrete variational Lie-group integrator (docs/theory.md §3), scheme ``"lgvi"``."""
from __future__ import annotations

import numpy as np

from ..model.beam import Beam, rest_configuration
from ..errors import ParameterError
from ..model.linear import linear_model
from ..model.loads import LoadMap
from ..model._discrete import CAYLEY
from ..model._rows import T, compute_strains
from ._lgvi_kernels import WORK_ROWS, lgvi_advance, lgvi_diagnostics
from .base import Diagnostics, Scheme, register_scheme

#: The load map of a call whose load signals are all zero: adding a zero load changes
#: no value (``x + 0 = x``; at most the sign of a zero), so the steps are the same.
_NO_LOADS = LoadMap.empty()
#: The kernel's stress-filter arguments when there is no filter (``"lgvi"``): ``None``,
#: which numba prunes, so that an "lgvi" scene does not compile the filter's sweep (the
#: two schemes' step kernels share their compiled node sweeps, docs/performance.md §7).
NO_FILTER = (None, None, None, None, None)


class ExplicitLieGroupScheme(Scheme):
    """What the explicit Lie-group schemes (``"lgvi"``, ``"lgvi-planar"``) share: the
    ``n_iter`` and stability checks, the stable step from the highest linear mode they
    step (:meth:`highest_omega`), and the beam's constants their kernels take."""

    #: How the refusal names the limit.
    _limit_label = "stability limit"
    strain_maps = ("cayley", "exp", "mean", "mean4", "mean6")
    scene_options = {"n_iter": range(1, 21)}

    def __init__(self, beam: Beam, dt_s: float, n_iter: int = 8, check_stability: bool = True) -> None:
        super().__init__(beam, dt_s)
        if isinstance(n_iter, bool) or not isinstance(n_iter, (int, np.integer)) or not 1 <= n_iter <= 20:
            raise ParameterError("n_iter", n_iter, "an integer from 1 to 20")
        self._check_beam(beam)
        self.n_iter = int(n_iter)
        if check_stability:
            limit = self.stability_limit_s(beam)
            if not self.dt_s < limit:
                w = self.highest_omega(beam)
                raise ParameterError(
                    "dt_s", dt_s, f"below the {self._limit_label} {limit:.6g} s (ω_max = {w:.6g} rad/s, ω_max·limit = {w * limit:.4g})"
                )
        self._hw = beam.spacing_m * beam.node_weights
        self._inv_hw = 1.0 / self._hw
        self._J = beam.node_inertia
        self._end_c = beam.end_offset_m
        self._C = beam.stiffness
        self._eps0 = beam.stress_free_strain
        alpha, eta = beam.loss_coefficients
        self._drag, self._kv_over_dt = alpha, eta / self.dt_s
        self._bc = beam.boundary.codes
        self._diag = np.zeros(7)
        # None (Cayley) or the strain-map code: the step kernel's pruned chart argument
        self._chart = None if beam.strain_map_code == CAYLEY else beam.strain_map_code

    def set_extra_drag(self, alpha_per_s: float) -> None:
        self._drag = self.beam.loss_coefficients[0] + float(alpha_per_s)

    def _check_beam(self, beam: Beam) -> None:
        """Refuse a beam the scheme cannot step (``ParameterError``)."""

    @classmethod
    def highest_omega(cls, beam: Beam) -> float:
        """Largest angular frequency (rad/s) of the linear modes the scheme steps."""
        return linear_model(beam).omega_max

    @classmethod
    def stability_limit_s(cls, beam: Beam) -> float:
        """Largest stable step (s): the explicit limit with the beam's losses at
        :meth:`highest_omega` (:meth:`LinearModel.explicit_stability_limit_s`), ``2/ω_max``
        when lossless."""
        return linear_model(beam).explicit_stability_limit_s(cls.highest_omega(beam))

    @classmethod
    def default_step_s(cls, beam: Beam, margin: float = 0.8) -> float:
        """``margin`` times :meth:`stability_limit_s` (``ω_max Δt = 1.6`` when lossless)."""
        return margin * cls.stability_limit_s(beam)


@register_scheme
class LieGroupScheme(ExplicitLieGroupScheme):
    """Explicit-in-space variational integrator on SE(3), Cayley time map.

    Conserves the discrete spatial momentum exactly (to the node solve's tolerance) and
    keeps the energy bounded. Stable for ``ω_max Δt < 2`` with ``ω_max`` the largest
    frequency of the linearised discrete model; a larger step is refused.

    Parameters
    ----------
    beam : Beam
    dt_s : float
        Time step (s), below ``2/ω_max``.
    n_iter : int
        Most fixed-point iterations of each node's implicit solve (it stops earlier at
        round-off), so the cost per step is bounded.
    check_stability : bool
        Refuse a step at or beyond the linear stability limit.

    Examples
    --------
    >>> from reissner_audio.model.beam import Beam, Section, Material
    >>> s = LieGroupScheme(Beam(0.5, Section.circle(0.005), Material.steel(), 16), 1e-6)
    >>> s.advance(100)
    """

    name = "lgvi"
    nonlinear = True
    #: The step kernel (``"lgvi-filtered"``: its FMA-contracted twin, ``lgvi_filtered_advance``).
    _step_kernel = staticmethod(lgvi_advance)

    def __init__(self, beam: Beam, dt_s: float, n_iter: int = 8, check_stability: bool = True) -> None:
        super().__init__(beam, dt_s, n_iter, check_stability)
        n = beam.nodes
        self.q = np.zeros((n, 4))
        self.r = np.zeros((n, 3))
        self.xi = np.zeros((n, 6))
        self.strain_prev = np.zeros((n - 1, 6))
        self._node_force = np.zeros((n, 6))
        self._node_loaded = np.zeros(n, dtype=np.bool_)
        self._work = np.zeros((WORK_ROWS, n))  # kernel scratch (component-major rows)
        self._loaded = np.zeros(n, dtype=np.int64)
        self._rest = None  # the rest state (reset)
        self._filter = NO_FILTER  # the stress filter of "lgvi-filtered" (schemes/filtered.py)
        # the "mean4"/"mean6" couplings of its unfiltered sweep (the kernel's twin: the same operations)
        self._cpl = tuple(float(c) for c in T.bending_couplings(beam.strain_map_code, self._C, self._eps0, beam.spacing_m))
        self.reset()

    def reset(self) -> None:
        if self._rest is None:  # made once: a reset inside process() (a note-on) allocates nothing
            self.set_configuration(*rest_configuration(self.beam))
            self._rest = (self.q.copy(), self.r.copy(), self.strain_prev.copy())
        self.q[:], self.r[:], self.strain_prev[:] = self._rest
        self.xi[:] = 0.0
        self.ham_state[:] = 0.0
        self._node_force[:] = 0.0  # a blow-up returns mid-step with loads accumulated
        self.step_count = 0
        self._failed = None

    def set_configuration(self, q: np.ndarray, r: np.ndarray) -> None:
        """Place the nodes at quaternions ``q (N+1, 4)`` and positions ``r (N+1, 3)`` (m)."""
        self.q[:] = q / np.linalg.norm(q, axis=1, keepdims=True)
        self.r[:] = r
        compute_strains(self.q, self.r, self.beam.strain_map_code, self.strain_prev)

    def set_velocity(self, body_velocity: np.ndarray) -> None:
        v = self._body_velocity(body_velocity)
        self.xi[:] = v
        self._zero_held()

    def _zero_held(self) -> None:
        for node, code in ((0, self._bc[0]), (-1, self._bc[1])):
            if code == 1:
                self.xi[node] = 0.0
            elif code == 2:
                self.xi[node, 3:] = 0.0

    def _advance(self, n_steps, signals, rec_out):
        b = self.beam
        loads = self._call_loads(n_steps, signals)
        return self._step_kernel(
            self.q, self.r, self.xi, self.strain_prev, self._node_force, self._node_loaded, self._work, self._loaded,
            n_steps, self.dt_s, b.spacing_m, self._inv_hw, self._J, self._end_c, self._C, self._eps0,
            self._kv_over_dt, self._drag, self._bc[0], self._bc[1], self.n_iter, self._chart,
            self._cpl if self._filter is NO_FILTER else None,
            loads.node, loads.vec, loads.chan, signals,
            self.step_count, self.ham_node, self.ham_w, self.ham_dir, self.ham_par, self.ham_state,
            self.record_nodes, rec_out, *self._filter,
        )  # fmt: skip

    def _call_loads(self, n_steps: int, signals: np.ndarray):
        """The load map of this call: none when no hammer is coupled and the load signals
        of these steps are all zero (the same steps, without the load sweeps)."""
        if self.loads.node.size and not self.ham_node.shape[0] and not np.count_nonzero(signals[:, :n_steps]):  # (no buffer: `any` has one)
            return _NO_LOADS
        return self.loads

    def diagnostics(self) -> Diagnostics:
        lgvi_diagnostics(
            self.q, self.r, self.xi, self.dt_s, self.beam.spacing_m, self._hw, self._J, self._end_c, self._C, self._eps0,
            self.beam.strain_map_code, self._diag,
        )
        return Diagnostics(float(self._diag[0]), self._diag[1:4].copy(), self._diag[4:7].copy())

    def get_state(self) -> dict[str, np.ndarray]:
        return {
            "q": self.q.copy(), "r": self.r.copy(), "xi": self.xi.copy(),
            "strain_prev": self.strain_prev.copy(), "step_count": np.array(self.step_count),
        }  # fmt: skip

    def _set_state_arrays(self, state):
        for key in ("q", "r", "xi", "strain_prev"):
            getattr(self, key)[:] = state[key]
