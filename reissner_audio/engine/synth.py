"""The plugin-style lifecycle (JUCE / pedalboard): prepare, process, reset, state.

``prepare(sample_rate, max_block)`` allocates everything (and compiles); ``process``
takes any block size, zero included, and allocates nothing; ``reset()`` clears the
state and keeps the parameters. The output is bit-identical however a render is cut
into blocks: every load is a function of the global step index, and every stage
(scheme, pickups, decimator) carries its state across calls.

Examples
--------
>>> import reissner_audio as ra
>>> synth = ra.Synth.from_preset("steel-bar", {"beam.elements": 8})
>>> synth.prepare(48_000, 256)
>>> block = synth.process(256)          # (256, n_channels), physical units
>>> synth.strike(position_m=0.25, impulse_ns=1e-3)   # a live event, now

A nonlinear scene without a chosen scheme whose excitations and pickups keep it in a
plane runs on a planar scheme, ``"lgvi-planar"`` or ``"lgvi-planar-filtered"`` (turned about x
as :func:`~reissner_audio.engine.planner.planar_equivalent` turns it), until a live event
leaves the plane: then the state moves into its 3D twin, ``"lgvi"`` or ``"lgvi-filtered"``
(the same step and β), and the render goes on in 3D. A planar scheme is its twin restricted
to the plane, so the output is that of a 3D ``Synth`` (bit for bit in x–y, to round-off once
turned), at a fraction of the cost while the motion stays planar. The scheme is the cheapest
of ``"lgvi-planar"``, ``"lgvi-planar-filtered"``, ``"lgvi"``, ``"lgvi-filtered"`` whose partials
stay within ``render.tolerance_cents`` on its mesh
(:func:`~reissner_audio.engine.planner.nonlinear_scheme`); a filtered one runs at
least the K its pilot of the scene's excitations asks for
(:func:`~reissner_audio.engine.planner.filtered_oversample`, docs/theory.md §15.6).
:attr:`scheme_name` says which runs, :attr:`oversample` at what K.
"""
from __future__ import annotations

import dataclasses
import functools
import threading
from collections.abc import Mapping

import numpy as np

from ..audio._filter_design import highpass_biquad
from ..audio._filter_kernels import biquad_inplace
from ..audio._pickup_kernels import STRAIN, pickup_signals
from ..model.beam import rest_configuration
from ..audio.decimate import Decimator
from ..errors import ParameterError, ReissnerError
from ..audio.excitation import Excitation, Strike, unit_direction
from .rigid import RigidBodyField, refresh_piece, rest_arm
from .scene import Scene
from .loads_map import LoadMapping
from .run_plan import RunPlan, plan_run
from .step_switching import StepSwitching
from .strike_queue import StrikeQueue
from ..schemes import FILTERED_SCHEMES, PLANAR_TWINS, Diagnostics, get_scheme
from ..schemes.base import RECORD_WIDTH
from ..model.loads import LoadMap


CHUNK_STEPS = 16_384  # simulation steps per internal chunk
#: Most live strikes scheduled ahead (not yet sounding); more are refused.
MAX_PENDING_EVENTS = 100_000
#: Most live strikes sounding at once, or within ``max_block`` frames of each other (each
#: has a load signal); more are refused.
MAX_SOUNDING_EVENTS = 256
#: The keys of a :meth:`Synth.get_state` snapshot.
STATE_KEYS = ("scheme", "decimator", "highpass", "pickup_prev", "rigid", "frames", "live")
#: The name of the thread in which ``prepare()`` compiles a planar run's 3D twin.
WARM_3D_THREAD = "reissner-warm-3d"


class ConcurrentUseError(ReissnerError):
    """A :class:`Synth` was called from a second thread while a call was running: use
    one Synth per thread (or serialise the calls yourself)."""


def _exclusive(method):
    """Refuse (:class:`ConcurrentUseError`) a call while another thread is inside one;
    the same thread may re-enter (prepare runs process and reset)."""

    @functools.wraps(method)
    def wrapper(self, *args, **kwargs):
        if not self._lock.acquire(blocking=False):
            raise ConcurrentUseError(
                f"Synth.{method.__name__}() called while another thread is using this Synth: "
                "use one Synth per thread"
            )
        try:
            return method(self, *args, **kwargs)
        finally:
            self._lock.release()

    return wrapper


class Synth(LoadMapping):
    """A beam instrument with a block-processing API.

    Parameters
    ----------
    scene : Scene
        The beam, excitations, pickups and render settings. The scene's
        ``render.sample_rate_hz`` is only the default of :meth:`prepare`.
    switching : bool
        ``render.model = "auto"`` planned nonlinear on ``lgvi``/``lgvi-planar``: start on
        the nonlinear scheme and hand the run to the linear model of the same
        discretisation once its estimated pitch shift stays below the tolerance, as an
        instrument's voice does (:class:`~reissner_audio.engine.voice.Voice`,
        docs/instrument.md "Synth"); a live event maps it back. The plan then weighs only
        the schemes that can hand over (not ``lgvi-filtered``). False: the planned model
        (any scheme) for the whole run.

    Attributes
    ----------
    scene : Scene
        After :meth:`prepare`, the scene that runs: the given one at the prepared rate,
        or its plan (``render.model = "auto"``), or its planar equivalent, turned a
        quarter turn about x when it moves in x–z (its pickups read the same signals;
        live strikes are turned with it). Every :meth:`prepare` starts again from the
        scene given here.
    """

    def __init__(self, scene: Scene, switching: bool = True) -> None:
        if not isinstance(scene, Scene):
            raise ParameterError("scene", scene, "a Scene (see reissner_audio.load_preset)")
        self.scene = scene
        self._switching = bool(switching)
        self._voice = None  # the run's life over time (render.model = "auto"), after prepare
        self._user_scene = scene  # what every prepare() starts from
        self._prepared = False
        self._rotation = None  # the running scene is turned about x by it (3×3): see strike()
        self._live: list[Excitation] = []
        self._planar_scheme = None  # set while a planar run may move into 3D
        self._scheme_3d = None
        self._lock = threading.RLock()  # one caller at a time (see _exclusive)
        self._warm_up = None  # the thread compiling the 3D twin (prepare)
        self._pending = StrikeQueue()  # live strikes not yet sounding
        self._longest_live_s = 0.0
        self._switch = None  # render.step_switch: the step changes of a filtered run (after prepare)
        #: The schemes a scene without a chosen one may run on, planned (``render.model =
        #: "auto"``) or nonlinear (None: any; set before :meth:`prepare`).
        self.nonlinear_defaults: tuple[str, ...] | None = None
        #: Set before :meth:`prepare` (an instrument's velocity class): the filtered schemes' pilot (§15.6)
        #: plans K for the excitations times ``pilot_gain``, K at least ``min_oversample``, with ``lower_peak``
        #: a lower filter peak (§15.14) where it saves substeps (``filter_peak``: the one that runs, None the shipped).
        self.pilot_gain, self.min_oversample, self.lower_peak, self.filter_peak = 1.0, 1, False, None
        #: Set before :meth:`prepare`: a decimated run's filter padded to this latency plus one step (output
        #: frames, :func:`~reissner_audio.audio.decimate.antialias_taps`: frame m then carries the beam at
        #: (m − latency_pad_frames)/fs whatever K, an instrument's one time for every K); None: its own.
        self.latency_pad_frames: float | None = None
        self._plan = None  # (its key, the RunPlan of plan())

    def plan(self, sample_rate_hz: float | None = None) -> RunPlan:
        """The run :meth:`prepare` makes at ``sample_rate_hz`` (default the scene's), planned
        without allocating (:mod:`.run_plan`); kept for the same rate and settings."""
        fs = self._user_scene.render.sample_rate_hz if sample_rate_hz is None else sample_rate_hz
        key = (fs, self.nonlinear_defaults, self.pilot_gain, self.min_oversample, self.lower_peak)
        if self._plan is None or self._plan[0] != key:
            self._plan = key, plan_run(self._user_scene, fs, nonlinear_defaults=self.nonlinear_defaults,
                                       switching=self._switching, pilot_gain=self.pilot_gain,
                                       min_oversample=self.min_oversample, lower_peak=self.lower_peak)  # fmt: skip
        return self._plan[1]

    @classmethod
    def from_preset(cls, name_or_path: str, overrides: dict | None = None, switching: bool = True) -> "Synth":
        """Build from a preset name or TOML path, with dotted-key ``overrides``
        (e.g. ``{"render.duration_s": 0.5}``)."""
        from ..presets.loader import load_preset

        return cls(load_preset(name_or_path, overrides), switching)

    # ------------------------------------------------------------------ properties
    @property
    def n_channels(self) -> int:  # one channel per pickup
        return len(self.scene.pickups)

    @property
    def latency_frames(self) -> float:
        """Delay of the anti-alias filter (output frames); :func:`render` removes it."""
        self._require_prepared()
        return self._decimator.delay_samples_out

    @property
    def frames_done(self) -> int:
        """Output frames produced since the last reset."""
        return self._frames if self._voice is None else self._out_frames

    @property
    def model_now(self) -> str:
        """``"linear"`` while an auto run is handed to the linear model, else ``render.model``."""
        self._require_prepared()
        return "linear" if self._voice is not None and self._voice.mode == "linear" else self.scene.render.model

    def voice_time_s(self) -> dict[str, float]:
        """Seconds rendered per model since the last reset (an auto run switches)."""
        if self._voice is None:
            return {self.scene.render.model: self._frames / self.sample_rate_hz}
        return {k: f / self.sample_rate_hz for k, f in self._voice.frames_alive.items() if k != "free"}

    # ------------------------------------------------------------------- lifecycle
    @_exclusive
    def prepare(self, sample_rate_hz: float | None = None, max_block: int = 512, warm_3d: bool = True) -> None:
        """Allocate and compile for blocks of at most ``max_block`` frames.

        Parameters
        ----------
        sample_rate_hz : float, optional
            Output rate (Hz); default the scene's ``render.sample_rate_hz``.
        max_block : int
            Largest block :meth:`process` will be asked for without an ``out`` array.
        warm_3d : bool
            For a planar run that may move into 3D: compile the 3D scheme in a
            background thread now (True), so that a live out-of-plane event finds it
            ready; a call that leaves the plane before it is ready waits for it. False:
            compile it only if the run leaves the plane (an offline render, whose
            excitations are all known, never does).
        """
        if isinstance(max_block, bool) or not isinstance(max_block, (int, np.integer)) or not 1 <= max_block <= 1 << 20:
            raise ParameterError("max_block", max_block, "an integer from 1 to 1048576")
        self._join_warm_up()
        self._voice = None
        fs = self._user_scene.render.sample_rate_hz if sample_rate_hz is None else sample_rate_hz
        run = self.plan(fs)
        self.scene, self._rotation = run.scene, run.rotation
        scene, beam = self.scene, self.scene.beam
        self.sample_rate_hz = float(fs)
        self.oversample, self.dt_s = run.oversample, run.dt_s
        cls = get_scheme(run.scheme_name)
        options = dict(scene.render.scheme_options)
        self.filter_peak = run.filter_peak
        if run.filter_peak is not None:  # (a lower filter peak where it saves substeps, §15.14)
            options["filter_peak"] = run.filter_peak
        if cls.name in FILTERED_SCHEMES and scene.render.filter_beta != "auto":
            options["filter_beta"] = scene.render.filter_beta_value
        if not cls.nonlinear:  # nothing above the oversampled Nyquist may fold
            options["max_freq_hz"] = 0.45 * self.oversample * self.sample_rate_hz
        self._scheme = cls(beam, self.dt_s, **options)
        # the 3D scheme a planar run that the user did not choose moves into; a (planned)
        # planar step the 3D scheme cannot take keeps the run planar (an out-of-plane
        # live event is then refused)
        twin = get_scheme(PLANAR_TWINS.get(cls.name, "lgvi"))  # (lgvi-filtered: no explicit limit, the same β)
        promotable = (cls.name in PLANAR_TWINS and self._user_scene.render.scheme is None
                      and (twin.stability_limit_s is None or self.dt_s < twin.stability_limit_s(beam)))  # fmt: skip
        self._planar_scheme = self._scheme if promotable else None
        self._scheme_3d = twin(beam, self.dt_s, **options) if promotable else None
        self.max_block = int(max_block)
        # internal chunks of at most CHUNK_STEPS simulation steps keep the buffers small
        self._chunk_frames = max(1, min(self.max_block, CHUNK_STEPS // self.oversample))
        n_steps = self._chunk_frames * self.oversample
        # pickups: the two nodes around each position, recorded every step
        nodes, col_a, col_b, frac = [], [], [], []
        for pk in scene.pickups:
            j, t = beam.node_index(pk.position_m, pk.name + ".position_m")
            for nd in (j, j + 1):
                if nd not in nodes:
                    nodes.append(nd)
            col_a.append(nodes.index(j))
            col_b.append(nodes.index(j + 1))
            frac.append(t)
        for s in (self._scheme, self._scheme_3d):
            if s is not None:
                s.set_recording(nodes)
        self._cols = np.array([col_a, col_b], np.int64)  # (2, pickups)
        self._frac = np.array(frac)
        self._code = np.array([pk.code for pk in scene.pickups], np.int64)
        axes = [pk.axis_vector() for pk in scene.pickups]
        self._axis = np.array([a for a, _ in axes], np.int64)
        self._dir = np.array([d for _, d in axes]).reshape(-1, 3)
        self._surface = np.array([self._surface_distance(pk) for pk in scene.pickups])
        q0, r0 = rest_configuration(beam)
        self._offset = np.array([(0.0, *pk.surface_offset_m) for pk in scene.pickups]).reshape(-1, 3)
        self._rest = np.array([(1 - t) * r0[j] + t * r0[j + 1] + rest_arm(beam, pk.position_m, o)
                               for (j, t), o in zip((beam.node_index(pk.position_m) for pk in scene.pickups), self._offset)])
        ja = [nodes[c] for c in col_a]
        jb = [nodes[c] for c in col_b]
        self._rest_qa, self._rest_qb = q0[ja].copy(), q0[jb].copy()
        self._rest_ra, self._rest_rb = r0[ja].copy(), r0[jb].copy()
        # a linearised model is read linearly; None: a nonlinear one without strain pickups
        # (the kernel then compiles its kinematic branches only)
        self._pk_linear = None if cls.nonlinear and STRAIN not in self._code else not cls.nonlinear
        self._prev = np.zeros(self.n_channels)
        self._rec = np.zeros((n_steps, len(nodes), RECORD_WIDTH))
        self._pk = np.zeros((n_steps, self.n_channels))
        self._out = np.zeros((self.max_block, self.n_channels))
        pad = None if self.latency_pad_frames is None else self.latency_pad_frames + 1.0 / self.oversample  # (the record: a step on)
        self._decimator = Decimator(self.oversample, self.n_channels, self.sample_rate_hz, latency_frames=pad)
        self._hp_coef = highpass_biquad(scene.render.highpass_hz, self.sample_rate_hz)
        self._hp_state = np.zeros((self.n_channels, 2))
        self._scheme.set_hammers(scene.hammers)
        # a free beam's rigid-body motion is taken out of its pickups (rigid.py)
        self._rigid = RigidBodyField(scene) if RigidBodyField.applies(scene) else None
        self._rigid_ref = np.zeros(2 * self.n_channels + 1)  # RigidBodyField.subtract's (v, d, step)
        self._new_load_map()  # (the signals of an earlier prepare were of its chunk length)
        self._build_loads()
        self._switch = StepSwitching.for_synth(self, nodes) if scene.render.step_switch else None  # K ⇄ 1 (§15.13)
        if self._switch is not None:  # (it records the held ends' nodes too)
            self._rec = np.zeros((n_steps, len(self._switch.nodes), RECORD_WIDTH))
            self._decimator = self._switch.decimator
        self._prepared = True
        self.reset()
        self.process(1)  # compile every kernel now, not in the first real block; and those it may not reach:
        Strike().fill(0, self.dt_s, np.zeros(1))  # a live strike's signal (a scene of hammers has no strike)
        if self._rigid is not None:  # a free beam's rigid-field refresh
            self._scheme.momenta()
        if self._scheme_3d is not None:  # and the 3D one a planar run may move into
            self._scheme_3d.set_hammers(scene.hammers)
            lm = self._scheme.loads  # (copied: its warm-up thread must not read the synth's buffers)
            self._scheme_3d.set_loads(LoadMap(lm.node.copy(), lm.vec.copy(), lm.chan.copy()))
            if warm_3d:
                args = (self._scheme_3d, self.oversample, np.zeros_like(self._signals), np.zeros_like(self._rec))
                # (not a daemon: the interpreter joins it at exit; killed while numba compiles, it dumped a fatal error)
                self._warm_up = threading.Thread(target=_warm_up, args=args, name=WARM_3D_THREAD, daemon=False)
                self._warm_up.start()
        self.reset()
        if self._switching and self._user_scene.render.model == "auto" and cls.nonlinear:
            from .voice import LEAPFROG_SCHEMES, Voice  # (only a switching run imports the voices)

            if cls.name in LEAPFROG_SCHEMES and not self._live_force_chan:
                self._voice = Voice(self, scene.render.tolerance_cents, 0.0, switching=True, frees=False)
                self.reset()

    @property
    def scheme_name(self) -> str:
        """The scheme running now (``"lgvi-planar"`` until a planar run moves into 3D)."""
        self._require_prepared()
        return self._scheme.name

    def _run_on(self, scheme) -> None:
        """Step with ``scheme`` from now on (the planar one or its 3D twin); the scene says so."""
        self._scheme = scheme
        self.scene = dataclasses.replace(self.scene, render=dataclasses.replace(self.scene.render, scheme=scheme.name))

    def _join_warm_up(self) -> None:
        """Wait for the 3D scheme's background compilation, if it runs."""
        warm = getattr(self, "_warm_up", None)
        if warm is not None:
            warm.join()
            self._warm_up = None

    def _leave_plane(self) -> None:
        """Move a planar run into the 3D scheme (same beam, step, hammers and state)."""
        self._join_warm_up()  # (a wait only if it is still compiling)
        state = self._scheme.state()  # the planar state comes in the 3D layout
        self._run_on(self._scheme_3d)
        self._scheme.set_hammers(self.scene.hammers)
        self._scheme.set_state(state)

    def _surface_distance(self, pk) -> float:
        """Distance (m) from the neutral axis to the surface fibre on the pickup's axis."""
        s = self.scene.beam.section
        if s.shape == "circle":
            return s.radius_m
        if s.shape == "tube":
            return s.outer_radius_m
        return 0.5 * (s.width_m if pk.direction == "e2" else s.thickness_m)

    @_exclusive
    def reset(self) -> None:
        """Rest state, time 0, live events dropped; the scene's parameters are kept."""
        self._require_prepared()
        self._reset_run()
        if self._voice is not None:
            self._voice.reset()
            self._voice.frames_alive = {k: 0 for k in self._voice.frames_alive}
            self._voice.start()
            self._out_frames = 0

    def _reset_run(self) -> None:
        """:meth:`reset` of the nonlinear run alone (what a voice drives)."""
        self._forget_strikes()
        if self._switch is not None:
            self._switch.reset()
        back = self._planar_scheme is not None and self._scheme is not self._planar_scheme
        if back:  # live events are dropped: the run starts in the plane again
            self._run_on(self._planar_scheme)
        self._scheme.reset()
        self._scheme.set_hammers(self.scene.hammers)
        self._decimator.reset()
        self._hp_state[:] = 0.0
        self._prev[:] = 0.0
        self._rigid_ref[:] = 0.0
        self._frames = 0
        if self._live or back:
            self._live = []
            self._build_loads()

    def process(self, n_frames: int, force: np.ndarray | None = None, out: np.ndarray | None = None) -> np.ndarray:
        """Render the next ``n_frames`` output frames.

        Parameters
        ----------
        n_frames : int
            Any number ≥ 0. Above ``max_block`` it is processed in chunks (give ``out``
            to avoid an allocation).
        force : ndarray (n_frames,), optional
            Live force (N) for a ``force`` excitation with ``signal = "input"``, held
            over each output frame.
        out : ndarray (≥ n_frames, n_channels), optional
            Where to write: a writeable, C-contiguous float64 array. With it, process()
            allocates nothing (the real-time path).

        Returns
        -------
        ndarray (n_frames, n_channels)
            Pickup signals in physical units (m, m/s, m/s², strain): ``out[:n_frames]``;
            without ``out``, a **read-only view of an internal buffer, valid until the
            next call** (copy it to keep it; no allocation either way), or for
            ``n_frames > max_block`` a new array.

        Raises
        ------
        InstabilityError
            If the scheme blows up (no non-finite value is returned).
        ParameterError
            For a bad argument, before anything changes.
        ConcurrentUseError
            If another thread is inside a call of this Synth.
        """
        self._require_prepared()
        if isinstance(n_frames, bool) or not isinstance(n_frames, (int, np.integer)) or n_frames < 0:
            raise ParameterError("n_frames", n_frames, "an integer >= 0")
        if force is not None:
            if not self._live_force_chan:
                raise ParameterError("force", "array", "None: the scene has no force excitation with signal = 'input'")
            try:
                force = np.asarray(force, dtype=np.float64)
            except (TypeError, ValueError):
                raise ParameterError("force", type(force).__name__, f"{n_frames} finite samples (N)") from None
            if force.shape != (n_frames,) or not np.all(np.isfinite(force)):
                raise ParameterError("force", force.shape, f"{n_frames} finite samples (N)")
        if out is not None:
            want = f"a writeable C-contiguous float64 array of shape (>= {n_frames}, {self.n_channels})"
            if not isinstance(out, np.ndarray):
                raise ParameterError("out", type(out).__name__, want)
            if out.dtype != np.float64 or out.ndim != 2 or not out.flags.writeable or not out.flags.c_contiguous:
                raise ParameterError("out", f"{out.dtype} {out.shape}{'' if out.flags.writeable else ' read-only'}", want)
            if out.shape[0] < n_frames or out.shape[1] != self.n_channels:
                raise ParameterError("out", out.shape, want)
        if self._voice is not None:
            return self._process_voice(n_frames, out)
        return self._process(n_frames, force, out)

    def _advance(self, n_frames: int, out: np.ndarray) -> None:
        """``n_frames`` of the nonlinear run into ``out`` (what a voice drives)."""
        self._process(n_frames, None, out)

    @_exclusive
    def _process_voice(self, n_frames: int, out) -> np.ndarray:
        """An auto run that switches: its voice renders it (``Voice.process_run``)."""
        mine = out is None
        if mine:
            out = self._out if n_frames <= self.max_block else np.zeros((n_frames, self.n_channels))
        self._voice.process_run(n_frames, out)
        result = out[:n_frames]
        if mine and out is self._out:
            result.flags.writeable = False
        return result

    def _pushing_until_s(self) -> float:
        """When the loads (scene and live) and the queued strikes have all ended (s)."""
        return max(max((e.end_s for e in self._load_list), default=0.0), self._pending.end_s)

    def _to_nonlinear(self) -> None:
        """Before a live event or a state change: an auto run handed to the linear model
        goes back onto the nonlinear scheme (the voice's exp map)."""
        if self._voice is not None:
            self._voice.to_nonlinear()
        if self._switch is not None:  # and a switched run to its planned K
            self._switch.up()

    @_exclusive
    def _process(self, n_frames: int, force, out) -> np.ndarray:
        mine = out is None
        if mine:
            out = self._out if n_frames <= self.max_block else np.zeros((n_frames, self.n_channels))
        done = 0
        while done < n_frames:
            m = min(self._chunk_frames, n_frames - done)
            if self._rigid is not None:  # pieces end on the refresh grid, frame by frame under a load
                m = self._rigid_piece(m)
            if self._switch is not None:  # and on the step switch's decision grid
                m = self._switch.piece(m)
            self._process_chunk(m, None if force is None else force[done : done + m], out[done : done + m])
            done += m
        result = out[:n_frames]
        if mine and out is self._out:  # the caller may read it, not write our buffer
            result.flags.writeable = False
        return result

    def _process_chunk(self, frames: int, force, out) -> None:
        k = self.oversample if self._switch is None else self._switch.before(frames)
        dt = self._scheme.dt_s
        n = frames * k
        step0 = self._frames * k
        t0, t1 = step0 * dt, (step0 + n) * dt
        if self._pending and self._pending[0][0] < t1:
            self._start_due(t1)
        for i, e in enumerate(self._load_list):
            row = self._signals[i, :n]
            if e.time_s < t1 and e.end_s > t0:
                e.fill(step0, dt, row)
            else:
                row[:] = 0.0
        for i in self._live_force_chan:
            row = self._signals[i, :n].reshape(frames, k)
            if force is None:
                row[:] = 0.0
            else:
                row[:] = force[:, None]
        self._scheme.advance(n, self._signals, self._rec)
        pickup_signals(
            self._rec, n, self._cols, self._frac, self._code, self._axis, self._dir,
            self._surface, self._rest, 1.0 / self.scene.beam.spacing_m, dt, self._prev, self._pk,
            self._pk_linear, self._rest_qa, self._rest_qb, self._rest_ra, self._rest_rb, self._offset,
        )  # fmt: skip
        if self._rigid is not None:
            self._remove_rigid(n, frames, step0, dt)
        self._decimator.process(self._pk[:n], out)
        if self._switch is not None:  # after the decimator: a step up there acts from the next piece
            self._switch.after(n, frames)
        if self._hp_coef is not None:
            biquad_inplace(out, frames, self._hp_coef, self._hp_state)
        self._frames += frames

    def _rigid_piece(self, frames: int) -> int:
        """Frames of the next piece, at most ``frames``; where the rigid field is refreshed
        next into ``_refresh_end`` (:func:`~reissner_audio.engine.rigid.refresh_piece`)."""
        s = self._scheme
        hammers = [(s.ham_state[i, 2], s.ham_par[i, 3]) for i in range(len(s.hammers))]
        m, self._refresh_end = refresh_piece(self._frames, frames, self.sample_rate_hz, self.dt_s, self._load_list,
                                             self._pending, hammers)  # fmt: skip
        return m

    def _remove_rigid(self, n: int, frames: int, step0: int, dt: float) -> None:
        """Subtract the rigid-body field from this piece's pickup signals; refresh it from
        the scheme's momentum where :meth:`_rigid_piece` says."""
        self._rigid.subtract(self._pk, n, step0, self._rigid_ref, dt)
        if self._frames + frames == self._refresh_end:
            self._rigid.refresh(self._rigid_ref, step0 + n, dt, *self._scheme.momenta())

    # ---------------------------------------------------------------- live events
    def strike(
        self,
        position_m: float,
        impulse_ns: float,
        direction=(0.0, 0.0, 1.0),
        duration_s: float = 5e-4,
        width_m: float = 0.0,
        offset_frames: int = 0,
    ) -> None:
        """Strike the beam ``offset_frames`` output frames from now (a live event).

        Finished live strikes are dropped, so a long performance keeps a bounded load.
        A strike due within the next ``max_block`` frames sounds at once (its load is
        built now); a later one waits in a time-sorted queue (O(log n) to schedule) and
        is built in the block it starts in. At most :data:`MAX_PENDING_EVENTS` wait and
        :data:`MAX_SOUNDING_EVENTS` sound at once (strikes within ``max_block`` frames of
        each other count as sounding together); beyond, :class:`ParameterError`. May
        allocate (an event, not :meth:`process`): the load signals a queued strike will
        need are grown here.
        """
        self._require_prepared()
        self._strike(position_m, impulse_ns, direction, duration_s, width_m, offset_frames)

    @_exclusive
    def _strike(self, position_m, impulse_ns, direction, duration_s, width_m, offset_frames) -> None:
        if isinstance(offset_frames, bool) or not isinstance(offset_frames, (int, np.integer)) or offset_frames < 0:
            raise ParameterError("offset_frames", offset_frames, "an integer >= 0")
        t = (self.frames_done + offset_frames) / self.sample_rate_hz
        if self._rotation is not None:  # the running scene is turned about x: so is the strike
            from .planner import rotate_vector

            direction = rotate_vector(self._rotation, unit_direction("strike.direction", direction))
        e = Strike(time_s=t, position_m=position_m, direction=direction, width_m=width_m,
                   impulse_ns=impulse_ns, duration_s=duration_s, name="strike")  # fmt: skip
        if e.position_m > self.scene.beam.length_m:
            raise ParameterError("strike.position_m", position_m, f"a position in [0, {self.scene.beam.length_m:g}] m")
        if self._stays_planar() and not self._scheme.directed_in_plane(e.direction):
            raise ParameterError("strike.direction", tuple(direction), "a direction in the plane of this planar run (no z component)")
        if offset_frames >= self.max_block and len(self._pending) >= MAX_PENDING_EVENTS:
            raise ParameterError("strike.offset_frames", offset_frames, f"at most {MAX_PENDING_EVENTS} strikes waiting (scheduled ahead)")
        now = self.frames_done / self.sample_rate_hz
        if self._sounding_with(e, now) >= MAX_SOUNDING_EVENTS:
            raise ParameterError("strike", f"{MAX_SOUNDING_EVENTS} strikes sounding at {e.time_s:.6g} s",
                                 f"at most {MAX_SOUNDING_EVENTS} live strikes sounding at once")  # fmt: skip
        self._longest_live_s = max(self._longest_live_s, e.end_s - e.time_s)
        self._reserve_loads((e,), len(self._live) + len(self._pending) + 1)  # (process() then never grows them)
        if offset_frames >= self.max_block:  # later: wait in the queue
            self._pending.push(e)
            return
        self._to_nonlinear()  # (an auto run on its linear model goes back first)
        self._live = [x for x in self._live if x.end_s > now] + [e]
        self._build_loads()

    def _stays_planar(self) -> bool:
        """A planar run that cannot move into 3D (its scheme chosen, or the step too long)."""
        return self._scheme.name in PLANAR_TWINS and self._scheme_3d is None

    def _sounding_with(self, e, now: float) -> int:
        """How many live strikes (sounding or waiting) overlap ``e`` in time, each span
        widened by ``max_block`` frames on both sides: every strike in one load map
        (:meth:`_start_due`) meets a window of ``max_block`` frames, so their widened spans
        share a point, and the load map never holds more than :data:`MAX_SOUNDING_EVENTS`."""
        pad = (self.max_block + 1) / self.sample_rate_hz
        t0, t1 = e.time_s - pad, e.end_s + pad
        waiting = self._pending.overlapping(t0, t1, self._longest_live_s, pad, MAX_SOUNDING_EVENTS)
        return waiting + sum(1 for x in self._live if x.end_s + pad > max(now, t0) and x.time_s - pad < t1)

    def _reserve_signals(self, n_live: int) -> None:
        """Rows of the load signals for the scene's loads and ``n_live`` live strikes (at
        most :data:`MAX_SOUNDING_EVENTS`, :meth:`_sounding_with`), grown at an event: the
        load map a queued strike joins inside :meth:`process` finds them there."""
        rows = max(len(self.scene.loads) + min(n_live, MAX_SOUNDING_EVENTS), 1)
        if self._signals.shape[0] < rows:
            self._signals = np.zeros((rows, self._signals.shape[1]))

    def set_extra_drag(self, alpha_per_s: float) -> None:
        """Extra air drag α (1/s) on top of the beam's losses from now on (a damper):
        :meth:`~reissner_audio.schemes.base.Scheme.set_extra_drag`."""
        self._require_prepared()
        self._to_nonlinear()
        if self._voice is not None:
            self._voice.set_drag(alpha_per_s)
        both = () if self._switch is None else (self._switch.high, self._switch.low)  # (a step switch's two steps)
        for scheme in {id(s): s for s in (self._scheme, self._planar_scheme, self._scheme_3d, *both) if s is not None}.values():
            scheme.set_extra_drag(alpha_per_s)
        if self._rigid is not None:  # the momentum decays faster: so does the rigid field removed
            self._rigid.set_extra_drag(self._rigid_ref, self._frames * self.oversample, self.dt_s, alpha_per_s)

    def refresh_rigid(self) -> None:
        """Refresh the rigid-body field removed from the pickups from the scheme's momentum
        now (after a :meth:`set_state` whose ``rigid`` entry is not this state's own, as an
        instrument's re-strike sets; engine/rigid.py). Nothing for a beam held somewhere."""
        self._require_prepared()
        self._to_nonlinear()
        if self._rigid is not None:
            self._rigid.refresh(self._rigid_ref, self._frames * self.oversample, self.dt_s, *self._scheme.momenta())

    # ---------------------------------------------------------------------- state
    @_exclusive
    def get_state(self) -> dict:
        """Everything that evolves (copies): restore with :meth:`set_state`. An auto run
        that switches adds ``"voice"``: where it is in its life, its linear state. A run
        on ``render.step_switch`` stays at its step (the state says which)."""
        self._require_prepared()
        st = self._run_state()
        if self._voice is not None:
            st["voice"] = self._voice.get_state()
        return st

    def _run_state(self) -> dict:
        """:meth:`get_state` of the nonlinear run alone (a step switch's step in its decimator's)."""
        return {
            "scheme": self._scheme.state(),
            "decimator": self._decimator.get_state(),
            "highpass": self._hp_state.copy(),
            "pickup_prev": self._prev.copy(),
            "rigid": self._rigid_ref.copy(),
            "frames": self._frames,
            "live": list(self._live) + self._pending.strikes(),
        }

    @_exclusive
    def set_state(self, state: dict) -> None:
        """Restore a :meth:`get_state` snapshot bit-exactly (same scene and rate).

        Everything is checked before anything is restored: a refused state
        (:class:`ParameterError` naming the key, e.g. ``state.highpass``) leaves the
        Synth as it was. An auto run that switches takes a state without ``"voice"`` on
        the nonlinear scheme."""
        self._require_prepared()
        voice = None
        if self._voice is not None and isinstance(state, Mapping) and "voice" in state:
            voice = state["voice"]
            self._voice.check_state(voice)
            state = {k: x for k, x in state.items() if k != "voice"}
        self._set_run_state(state)
        if self._voice is not None:
            if voice is None:
                self._voice.start()
                self._voice.carried = False
            else:
                self._voice.set_state(voice)
            self._out_frames = self._voice.lin_frames if self._voice.mode in ("linear", "kc") else self._frames

    def _set_run_state(self, state: dict) -> None:
        """:meth:`set_state` of the nonlinear run alone (checked first)."""
        leave_plane, live = self._check_state(state)
        self._decimator.set_state(state["decimator"])  # (first: a step switch's brings its step, so its scheme)
        if leave_plane:  # a 3D state for a planar run: go on in 3D
            self._leave_plane()
        self._scheme.set_state(state["scheme"])
        self._hp_state[:] = state["highpass"]
        self._prev[:] = state["pickup_prev"]
        self._rigid_ref[:] = state["rigid"]
        self._frames = int(state["frames"])
        now = self._frames / self.sample_rate_hz
        soon = [x.time_s < now + self.max_block / self.sample_rate_hz for x in live]
        self._live = [x for x, s in zip(live, soon) if s]
        self._pending.fill([x for x, s in zip(live, soon) if not s])
        self._longest_live_s = max([self._longest_live_s] + [x.end_s - x.time_s for x in live])
        self._reserve_loads(live, len(live))  # (the queued ones' rows too: made here, not when due)
        self._build_loads()

    def _check_state(self, state) -> tuple[bool, list]:
        """Refuse (ParameterError naming the key) what :meth:`set_state` could not
        restore; return whether the run must leave the plane, and the live events."""
        if not isinstance(state, Mapping):
            raise ParameterError("state", type(state).__name__, "a dict from Synth.get_state()")
        for key in STATE_KEYS:
            if key not in state:
                raise ParameterError(f"state.{key}", "missing", "a dict from Synth.get_state()")
        extra = sorted(str(k) for k in state if k not in STATE_KEYS)
        if extra:
            raise ParameterError("state", extra, f"only the keys {list(STATE_KEYS)}")
        leave = False
        if self._scheme is self._planar_scheme and self._planar_scheme is not None:
            self._scheme_3d.check_state(state["scheme"], "state.scheme")
            leave = not self._scheme.is_planar_state(state["scheme"])
        else:
            self._scheme.check_state(state["scheme"], "state.scheme")
        self._decimator.check_state(state["decimator"], "state.decimator")
        for key, shape in (("highpass", self._hp_state.shape), ("pickup_prev", self._prev.shape), ("rigid", self._rigid_ref.shape)):
            try:
                a = np.asarray(state[key], dtype=np.float64)
            except (TypeError, ValueError):
                raise ParameterError(f"state.{key}", type(state[key]).__name__, f"finite floats of shape {shape}") from None
            if a.shape != shape or not np.all(np.isfinite(a)):
                raise ParameterError(f"state.{key}", a.shape if a.shape != shape else "non-finite", f"finite floats of shape {shape}")
        frames = state["frames"]
        if isinstance(frames, bool) or not isinstance(frames, (int, np.integer)) or frames < 0:
            raise ParameterError("state.frames", frames, "an integer >= 0")
        steps = int(np.asarray(state["scheme"]["step_count"]))
        k = self.oversample if self._switch is None else int(state["decimator"]["switch"][5])  # (checked above)
        if steps != int(frames) * k:
            raise ParameterError("state.frames", frames, f"{steps} / {k} (the scheme's step count / oversampling)")
        live = state["live"]
        if not isinstance(live, (list, tuple)):
            raise ParameterError("state.live", type(live).__name__, "a list of live events (from get_state)")
        L = self.scene.beam.length_m
        for x in live:
            if not isinstance(x, Strike):
                raise ParameterError("state.live", type(x).__name__, "Strike events (from get_state)")
            if x.position_m > L:
                raise ParameterError("state.live", x.position_m, f"events on the beam, position in [0, {L:g}] m")
        if self._stays_planar():
            if not all(self._scheme.directed_in_plane(x.direction) for x in live):
                raise ParameterError("state.live", "out of plane", "events in the plane of this planar run")
        return leave, list(live)

    def diagnostics(self) -> Diagnostics:
        """Energy and momenta of the beam now (spatial frame)."""
        self._require_prepared()
        if self._voice is not None and self._voice.mode in ("linear", "kc"):  # of the state it would map back to
            kept = self._scheme.state()
            self._scheme.set_state(self._voice._nonlinear_state()["scheme"])
            d = self._scheme.diagnostics()
            self._scheme.set_state(kept)
        else:
            d = self._scheme.diagnostics()
        if self._rotation is None:
            return d
        back = self._rotation.T  # into the scene's frame
        return Diagnostics(d.energy_j, back @ d.angular_momentum, back @ d.linear_momentum)

    def _require_prepared(self) -> None:
        if not self._prepared:
            raise ParameterError("Synth", "not prepared", "prepared first: call prepare(sample_rate_hz, max_block)")


def _warm_up(scheme, n_steps: int, signals: np.ndarray, rec: np.ndarray) -> None:
    """Compile ``scheme``'s kernels by one call on scratch arrays, then reset it (its
    scratch too: set_state() restores only the state); its momenta too (a free beam's
    rigid-field refresh reads them in process(): no compilation there)."""
    try:
        scheme.advance(n_steps, signals, rec)
        scheme.momenta()
    except Exception:  # no traceback from a thread: leaving the plane compiles (and raises) in the caller
        pass
    scheme.reset()
