"""A ``lgvi-filtered`` run that drops from its pilot's ``K`` to one step per sample once the
motion allows it, and goes back up for every load (docs/theory.md §15.13;
``render.step_switch``).

The two schemes are the planned one at ``K`` and one at ``K = 1`` with the floored filter
(``filter_floor`` = :data:`FLOOR`, §15.11), which keeps the stiff modes at ``x φ(x) ≈ F``
inside the leapfrog's stable interval ``(0, 4)`` instead of softening them to 0. What the
rest-state filter does not see is the geometric stiffness of the bending moment, which
shifts that stiff cluster by about ``S·G``, ``G = x₁ max |h κ|`` (``x₁ = (ω_max Δt₁)²`` of
the ``K = 1`` step, ``κ`` the curvature next to a clamp, where a cantilever's moment
peaks), ``S`` ≈ 0.1 measured on ``whirling-rod`` (§15.11's frozen spectra). So the run

* goes down at a decision frame (every :data:`DECIDE_FRAMES`) when no load acts or is
  due within the next piece, none acted over the last :data:`WINDOW_S`, and the largest
  ``G`` read at every step over the last one to two windows is below :data:`G_DOWN`
  (``F − S·G`` ≥ 0.5: the stiff cluster off zero);
* goes up at once (the next piece) when a load is due, a live event or state change
  comes (``Synth._to_nonlinear``), or ``G`` read over a piece at ``K = 1`` exceeds
  :data:`G_UP`.

A beam free at both ends (docs/theory.md §15.13, "A free beam") has no held end: its largest
moment may be anywhere, and its ``K`` was raised by the folds (§15.12), not by the pilot's
bound. Its ``K = 1`` scheme has the plain filter of the ``K = 1`` plan's β, whose highest mode
keeps ``m = x₁φ(x₁)`` (:func:`free_margin`) above 0; ``G`` over every element is bounded by the
elastic energy, ``|hκ_j|² ≤ 2 h V / EI ≤ 2 h E / EI``, read at each decision frame (with
:data:`ENERGY_BAND` for the band the energy swings in), against the same rule ``m − S·G ≥``
:data:`KEPT_MARGIN` (down) and :data:`UP_MARGIN` (up), and at the top of the spectrum, which the
shift lifts towards the leapfrog's 4 (measured on the bar: :data:`TOP_SHIFT_PER_G`), ``4 − 3.874 −
S_top·G ≥`` :data:`TOP_KEPT` / :data:`TOP_UP`; the window is the wait after the
excitations until one step per sample folds nothing heard (``fold_level.quiet_switch_s``,
at least one decision cell). Its rigid-body field keeps its time through a switch.

Each change is the variational hand-over ``schemes.substeps.change_step`` (spatial
momentum unchanged, second order), and the output goes through
:class:`~reissner_audio.audio.step_switch.StepSwitchDecimator` (one latency for both
steps: no click). Decisions fall on a grid of frames, so the output does not depend on
the block partition. It is a measured criterion, not a proof: see §15.13 for the runs it
separates and what it does not cover.
"""
from __future__ import annotations

import math
from collections.abc import Mapping

import numpy as np

from ..audio._pickup_kernels import ACCELERATION
from ..audio.step_switch import StepSwitchDecimator
from ..errors import ParameterError
from ..model._discrete import CLAMPED, FREE
from ..schemes.filtered import MAX_FILTERED_X, FilteredLieGroupScheme, filter_coefficients, filter_gain
from ..schemes.substeps import HandOverScratch, change_step
from ._switching_kernels import held_end_bending
from .fold_level import quiet_switch_s

#: The floored filter's floor ``F`` of a clamped beam's ``K = 1`` scheme (docs/theory.md §15.11).
FLOOR = 2.0
#: Go down below this ``G`` (the stiff cluster's shift ``S·G`` ≈ 1.5 at ``S`` = 0.1).
G_DOWN = 15.0
#: Go back up above it at ``K = 1`` (§15.13: runs blew up at 23, none below 17.4).
G_UP = 17.0
#: ``S``: the stiff cluster's shift per unit ``G``, measured on ``whirling-rod`` (§15.11).
SHIFT_PER_G = 0.1
#: What the stiff cluster keeps above 0 to go down / before going back up (``F − S·G`` at
#: :data:`G_DOWN` and :data:`G_UP`); a free beam's bounds are the same rule on its margin.
KEPT_MARGIN, UP_MARGIN = 0.5, 0.3
#: A free beam's top: the leapfrog's 4 above the filter's peak ``max x φ`` = 3.874 is all the room the
#: stiffest modes have, and the geometric shift lifts them by up to this per unit ``G`` (measured on the
#: forced-3D bar, its strikes ×30 to ×1000: 0.004–0.021, ``free_switch_criterion.py --spectra``).
TOP_SHIFT_PER_G = 0.025
#: What the top keeps below 4 to go down / before going back up.
TOP_KEPT, TOP_UP = 0.05, 0.02
#: A free beam: the elastic energy bound on ``G`` takes this much over the energy read
#: (the filtered scheme's ``T + V`` swings in a band: 7–10 % measured at K = 1, §15.3).
ENERGY_BAND = 2.0
#: The window ``G`` is read over before going down (s): one whirl of ``whirling-rod``.
WINDOW_S = 0.04
#: Decisions every this many frames (the pieces of a switching run end on this grid).
DECIDE_FRAMES = 256
#: A free beam's pieces at ``K = 1`` (frames): a piece costs ≈ 40 µs beyond its steps, 6 % of
#: the bar's K = 1 render at 256 frames; the rigid field's refresh grid (``rigid.REFRESH_FRAMES``).
LOW_CELL_FRAMES = 1024
#: The switches :attr:`StepSwitching.switches` keeps (the latest).
SWITCHES_KEPT = 64


class StepSwitching:
    """The step changes of one :class:`~reissner_audio.engine.synth.Synth` run (it calls
    :meth:`piece`, :meth:`before`, :meth:`after`, :meth:`up`, :meth:`reset`).

    Attributes
    ----------
    k : int
        The steps per output sample now (the pilot's ``K`` or 1).
    frames_low : int
        Output frames rendered at ``K = 1`` since the last reset.
    n_switches : int
        The changes since the last reset.
    """

    @classmethod
    def for_synth(cls, synth, nodes: list) -> "StepSwitching | None":
        """The step switch of ``synth`` (``nodes``: its recorded nodes), or None where it does
        not apply: a ``lgvi-filtered`` run at ``K ≥ 2`` of a straight beam, with no hammer (their
        contact state is the high scheme's) and no live force, clamped at an end, or free at
        both (:func:`free_margin`: the plain ``K = 1`` filter keeps its stiff modes off 0, and
        a finite wait until the folds are unheard)."""
        s, b = synth._scheme, synth.scene.beam
        if not (s.name == "lgvi-filtered" and synth.oversample >= 2 and not np.any(b.stress_free_strain[:3])
                and not synth.scene.hammers and not synth._live_force_chan):  # fmt: skip
            return None
        held = CLAMPED in b.boundary.codes  # (a clamped beam has no rigid field: rigid.RigidBodyField.applies)
        if not (held or all(c == FREE for c in b.boundary.codes)):
            return None  # (before the K = 1 β, which may plan meshes)
        beta_low = _low_beta(synth)
        if held:
            return cls(synth, nodes, beta_low)
        margin = free_margin(b, synth.sample_rate_hz, beta_low)
        if not margin > KEPT_MARGIN:
            return None
        wait = _fold_wait_s(synth, beta_low)
        return cls(synth, nodes, beta_low, margin, wait) if math.isfinite(wait) else None

    def __init__(self, synth, nodes: list, beta_low, margin: float | None = None, fold_wait_s: float | None = None) -> None:
        """``nodes``: the recorded nodes (the pickups'); :attr:`nodes` is them and then the
        held ends' elements (the Synth records those; ``nodes`` itself is not changed).
        ``beta_low``, and for a free beam ``margin`` and ``fold_wait_s``: :meth:`for_synth`'s."""
        beam, fs = synth.scene.beam, synth.sample_rate_hz
        self._synth = synth
        self.high = synth._scheme
        self.k_high = synth.oversample
        self.held = CLAMPED in beam.boundary.codes
        # a clamped beam: the floored filter at K = 1 (§15.11); a free one the plain filter (its margin, "A free beam")
        self.low = FilteredLieGroupScheme(beam, 1.0 / fs, filter_beta=beta_low, filter_floor=FLOOR if self.held else 0.0)
        self._scratch = HandOverScratch(beam)  # a switch inside process() allocates nothing of the beam's size
        change_step(self.high, self.low, self._scratch)  # its kernels compiled (or loaded) now, not at the first switch
        pairs = [(0, 1)] if beam.boundary.codes[0] == CLAMPED else []
        pairs += [(beam.elements - 1, beam.elements)] if beam.boundary.codes[1] == CLAMPED else []
        nodes = list(nodes)
        for a, b in pairs:
            nodes += [nd for nd in (a, b) if nd not in nodes]
        self.nodes = nodes
        for s in (self.high, self.low):
            s.set_recording(nodes)
        self.low.set_loads(self.high.loads)  # (no load acts at K = 1: its signals are zero)
        self._col_a = np.array([nodes.index(a) for a, _ in pairs], np.int64)
        self._col_b = np.array([nodes.index(b) for _, b in pairs], np.int64)
        self._x1 = (FilteredLieGroupScheme.highest_omega(beam) / fs) ** 2
        if self.held:
            self._window = max(DECIDE_FRAMES, int(round(WINDOW_S * fs / DECIDE_FRAMES)) * DECIDE_FRAMES)
        else:  # G bounded by the energy at each decision frame; the window: until the folds are unheard
            room = 4.0 - MAX_FILTERED_X  # (the margin at the bottom, the room at the top)
            self.g_down = min((margin - KEPT_MARGIN) / SHIFT_PER_G, (room - TOP_KEPT) / TOP_SHIFT_PER_G)
            self.g_up = min((margin - UP_MARGIN) / SHIFT_PER_G, (room - TOP_UP) / TOP_SHIFT_PER_G)
            self._energy_to_g = self._x1 * math.sqrt(2.0 * ENERGY_BAND * beam.spacing_m / min(beam.stiffness[1:3]))
            self._window = DECIDE_FRAMES * max(1, math.ceil(fold_wait_s * fs / DECIDE_FRAMES))
        self._kept = np.zeros((SWITCHES_KEPT, 2), np.int64)  # a ring of (frame, k): written in process()
        self._last_read = np.zeros(synth.n_channels)
        self.decimator = _SwitchingDecimator(self.k_high, synth.n_channels, fs, synth._chunk_frames, self)
        self.reset()

    def reset(self) -> None:
        """Back at ``K`` (the Synth resets the scheme and the decimator)."""
        self.k = self.k_high
        self._synth._scheme = self.high
        self.frames_low = 0
        self.n_switches = 0
        self._peak = np.zeros(2)  # the largest G of the current and of the previous window
        self._window_start = 0
        self._quiet_since = 0  # the first frame after the last load
        self._last_read[:] = 0.0  # the last pickup sample read (an acceleration pickup's alignment)

    def piece(self, frames: int) -> int:
        """At most ``frames``, ending on the decision grid (a free beam at ``K = 1``: on the
        coarser :data:`LOW_CELL_FRAMES` grid, whose points are decision frames too)."""
        f = self._synth._frames
        cell = self._cell()
        return min(frames, cell - f % cell)

    def _cell(self) -> int:
        return LOW_CELL_FRAMES if self.k == 1 and not self.held else DECIDE_FRAMES

    def before(self, frames: int) -> int:
        """Decide the step of the next ``frames`` (within one grid cell); returns it."""
        syn = self._synth
        f = syn._frames
        fs = syn.sample_rate_hz
        cell = DECIDE_FRAMES if self.held else LOW_CELL_FRAMES
        t1 = (f - f % cell + cell) / fs  # a load due in this cell: up (or not down) at its start, however blocks cut it
        loaded = any(e.time_s < t1 and e.end_s > f / fs - 1.0 / fs for e in syn._load_list)
        loaded = loaded or (bool(syn._pending) and syn._pending[0][0] < t1 + DECIDE_FRAMES / fs)  # (live ones: in _load_list)
        if loaded:
            self._quiet_since = f + frames
            self._peak[:] = np.inf  # a load: the window starts again after it
            self.up()
        elif self.k != 1 and f % DECIDE_FRAMES == 0 and f - self._quiet_since >= self._window \
                and max(self._peak[0], self._peak[1]) < (G_DOWN if self.held else self.g_down):  # fmt: skip
            self._switch(1)
        return self.k

    def after(self, n_steps: int, frames: int) -> None:
        """Read ``G`` over the piece just stepped (records ``syn._rec``)."""
        syn = self._synth
        if n_steps:
            self._last_read[:] = syn._pk[n_steps - 1]
        end = syn._frames + frames
        if self.held:  # the clamp's element at every step
            g = self._x1 * held_end_bending(syn._rec, n_steps, self._col_a, self._col_b)
        else:  # every element's bound by the energy (V ≥ ½ h EI κ²), read on the decision grid
            g = self._energy_to_g * math.sqrt(syn._scheme.diagnostics().energy_j) if end % self._cell() == 0 else 0.0
        if end - self._window_start >= self._window:  # a new window
            self._peak[1] = self._peak[0]
            self._peak[0] = 0.0
            self._window_start = end - end % self._window
        self._peak[0] = max(self._peak[0], g)
        if self.k == 1:
            self.frames_low += frames
            if g > (G_UP if self.held else self.g_up):
                self._peak[:] = np.inf
                self._quiet_since = end  # a fresh window at K before going down again
                self.up(end)  # (at the piece's end: the Synth advances its frame count after this)

    def decision_state(self) -> np.ndarray:
        """``(G peak now, G peak of the last window, window start, quiet since, frames at
        K = 1, k, the last pickup sample read per channel)``: what decides the next switch,
        the step the run is at and what aligns an acceleration pickup at the next switch (a
        snapshot's)."""
        return np.array([*self._peak, self._window_start, self._quiet_since, self.frames_low, self.k, *self._last_read], float)

    def check_decision_state(self, state, field: str) -> None:
        """:class:`ParameterError` naming ``field`` unless ``state`` is a :meth:`decision_state`."""
        a = np.asarray(state if state is not None else (), float)
        if a.shape != (6 + self._last_read.shape[0],) or np.isnan(a).any() or (a[:6] < 0).any() or not np.isfinite(a[2:]).all() \
                or a[5] not in (1, self.k_high):  # fmt: skip
            raise ParameterError(field, a.shape, "a step switch's decision state from Synth.get_state()")

    def set_decision_state(self, state) -> None:
        """Restore a :meth:`decision_state` (checked), the run at its step (its scheme's state
        is the snapshot's: no hand-over)."""
        self._peak[:] = state[:2]
        self._window_start, self._quiet_since, self.frames_low, self.k = (int(x) for x in state[2:6])
        self._last_read[:] = state[6:]
        self._synth._scheme = self.low if self.k == 1 else self.high

    def up(self, frame: int | None = None) -> None:
        """Back at ``K`` now (before a load, a live event or a state change), at output frame
        ``frame`` (default the Synth's: a piece's start)."""
        if self.k == 1:
            self._switch(self.k_high, frame)

    def _switch(self, k: int, frame: int | None = None) -> None:
        syn = self._synth
        f = syn._frames if frame is None else frame
        src, dst = (self.high, self.low) if k == 1 else (self.low, self.high)
        change_step(src, dst, self._scratch)
        syn._scheme = dst
        if syn._rigid is not None:  # the field removed is one of time: its reference step in the new step's count
            syn._rigid.rebase(syn._rigid_ref, f * self.k, src.dt_s)
            syn._rigid_ref[-1] = f * k
        self._align_acceleration(k)
        self.k = k
        self._kept[self.n_switches % SWITCHES_KEPT] = f, k
        self.n_switches += 1

    @property
    def switches(self) -> list[tuple[int, int]]:
        """``(frame, k)`` of the last :data:`SWITCHES_KEPT` changes since the last reset,
        oldest first (a record for tests and benchmarks, bounded however long a live
        session runs)."""
        n = min(self.n_switches, SWITCHES_KEPT)
        return [(int(f), int(k)) for f, k in np.roll(self._kept, -self.n_switches, axis=0)[SWITCHES_KEPT - n :]]

    def switch_times(self) -> tuple[tuple[float, int], ...]:
        """:attr:`switches` in simulated time: ``(time_s, k)``."""
        fs = self._synth.sample_rate_hz
        return tuple((f / fs, k) for f, k in self.switches)

    def steps_per_sample(self, frames: int) -> float:
        """The mean steps per output sample over the first ``frames`` output frames since
        the last reset (``frames`` ≥ :attr:`frames_low`)."""
        return (self.frames_low + (frames - self.frames_low) * self.k_high) / max(frames, 1)

    def _align_acceleration(self, k: int) -> None:
        """An acceleration pickup differences the half-step velocities ``ξⁿ``, which sit
        ``Δt/2`` after each step: move the last one read to the new step's half step (by the
        last acceleration read), so that the first difference after the switch spans one step."""
        syn = self._synth
        fs = syn.sample_rate_hz
        shift = 0.5 * (1.0 / fs - 1.0 / (self.k_high * fs)) * (-1.0 if k == 1 else 1.0)
        for p in range(syn._code.shape[0]):
            if syn._code[p] == ACCELERATION:
                syn._prev[p] += shift * self._last_read[p]


def steps_taken(synth, frames: int) -> tuple[tuple[tuple[float, int], ...], int, float]:
    """``(step changes, their number, mean steps per output sample)`` of ``synth``'s first
    ``frames`` output frames since its reset (:class:`~reissner_audio.engine.renderer.RenderResult`'s
    ``step_changes``, ``n_step_changes``, ``steps_per_sample``): ``((), 0, K)`` at one K."""
    sw = synth._switch
    if sw is None:
        return (), 0, float(synth.oversample)
    return sw.switch_times(), sw.n_switches, sw.steps_per_sample(frames)


def free_margin(beam, sample_rate_hz: float, filter_beta) -> float:
    """``x φ(x)`` of the highest mode at one step per sample with the plain filter of
    ``filter_beta``: the least a stiff mode keeps above 0 (``x φ`` falls past its peak), what the
    geometric shift ``S·G`` may use up (docs/theory.md §15.13, "A free beam")."""
    x1 = (FilteredLieGroupScheme.highest_omega(beam) / sample_rate_hz) ** 2
    return float(x1 * filter_gain(x1, *filter_coefficients(filter_beta)))


def _fold_wait_s(synth, beta_low) -> float:
    """How long after the scene's excitations end a free beam waits at ``K`` before one step per
    sample folds nothing heard (``fold_level.quiet_switch_s`` on the decision grid; at most 1 s,
    else — or without a scene excitation to predict from — the run stays at ``K``: an infinite wait)."""
    scene, fs = synth.scene, synth.sample_rate_hz
    t = quiet_switch_s(scene, synth.oversample, fs, scene.render.filter_beta_value, beta_low, DECIDE_FRAMES / fs)
    end = max((e.end_s for e in scene.excitations), default=0.0)
    return math.inf if t is None else t - end


def _low_beta(synth) -> float | None:
    """The ``K = 1`` scheme's β: the planner's on this mesh at one step per sample where the
    run's was planned (the scene's ``filter_beta = "auto"``, the running one a number), else
    the run's own (None: the shipped 1/12)."""
    planned = synth._user_scene.render.filter_beta == "auto" and synth.scene.render.filter_beta != "auto"
    if not planned:
        return synth.scene.render.filter_beta_value
    from .planner import best_filter_beta, space_errors_cents

    fs = synth.sample_rate_hz
    f_band, space = space_errors_cents(synth.scene.beam, synth.scene.render.tolerance_band_hz)  # (at the prepared rate)
    return best_filter_beta(2.0 * math.pi * np.asarray(f_band) / fs, space)[0]


class _SwitchingDecimator(StepSwitchDecimator):
    """The Synth's decimator for a switching run: ``Decimator``'s ``process(x, out)`` at the
    run's current ``k``, its state with the switch's decision state."""

    def __init__(self, k_high, n_channels, fs, max_frames, switching) -> None:
        super().__init__(k_high, n_channels, fs, max_frames)
        self._sw = switching
        #: In :class:`Decimator`'s convention (frame ``m`` carries ``m/fs − D/fs + Δt``):
        #: ``D_low − 1 + 1/K``, so that :func:`render` trims what it trims at ``K``.
        self.delay_samples_out = self.latency_frames - 1 + 1.0 / k_high

    def process(self, x, out) -> None:  # (Decimator's signature: k is the run's)
        super().process(x, self._sw.k, out)

    def get_state(self) -> dict:  # with the switch's decision state: a restored run goes down when this one would
        return {**super().get_state(), "switch": self._sw.decision_state()}

    def check_state(self, state, field: str = "state"):
        super().check_state(state, field)
        self._sw.check_decision_state(state.get("switch") if isinstance(state, Mapping) else None, field + ".switch")

    def set_state(self, state) -> None:
        super().set_state(state)
        self._sw.set_decision_state(np.asarray(state["switch"], float))
