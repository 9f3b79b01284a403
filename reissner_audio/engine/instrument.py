"""A polyphonic instrument of one preset: notes, voices, damper, stealing, threads
(docs/instrument.md, docs/theory.md §10).

Every note plays the preset's scene scaled to its pitch (:mod:`.tuning`); each sounding
note is a :class:`~reissner_audio.engine.voice.Voice` that starts on the scene's
nonlinear scheme, is handed to the linear model of the same discretisation once its
amplitude-dependent shift has stayed below half of ``render.tolerance_cents``, and is
freed 100 dB below its peak. A voice on a step-filtered scheme runs the step its note-on's
velocity class needs (``[instrument] velocity_class_db``: the amplitude pilot at the class's
loudest strength, docs/theory.md §15.6): one voice per note and step; a louder re-strike than
the ringing voice's step allows hands the ringing state to the finer voice, which is struck
(:mod:`.restrike`; with ``common_latency``, else the finer one strikes from rest and the
ringing one rings on: docs/instrument.md, "K per velocity"). Plugin contract as :class:`~reissner_audio.Synth`:
``prepare`` allocates, ``process`` takes any block, ``reset`` clears the state. Events
are sample accurate (``offset_frames`` into the next block); the output is the same bit
for bit however it is cut into blocks and whatever the thread count: every decision is
taken on a fixed grid of frames, and the voices are summed in note order.

Examples
--------
>>> import reissner_audio as ra
>>> inst = ra.Instrument.from_preset("glockenspiel-bar", {"beam.elements": 8}, voices=2, threads=1)
>>> inst.prepare(48_000, 256)
>>> inst.note_on(81, 100)
>>> block = inst.process(256)           # (256, n_channels), physical units (m/s)
>>> inst.note_off(81, offset_frames=100)
>>> block = inst.process(256)
"""
from __future__ import annotations

import heapq
import os

import numpy as np

from ..audio.decimate import common_latency_frames
from ..errors import ParameterError
from .scene import Scene
from .restrike import HandOver
from .tuning import MESHES, InstrumentSettings, TunedScene, check_note, check_velocity, note_hz, tune_scene
from ._voice_kernels import gain_ramp
from .synth import Synth
from .voice import FREE, HOP_FRAMES, LEAPFROG_SCHEMES, LINEAR, MODAL_SCHEMES, Voice, check_scheme
from .voice_bank import LinearBank
from .voice_workers import VoiceWorkers

#: Most tuned voices kept (sounding or not) besides the sounding ones.
CACHE_VOICES = 16


def _frames(value, field: str) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 0:
        raise ParameterError(field, value, "an integer >= 0 (output frames from the start of the next block)")
    return int(value)


def _check_arguments(voices, threads, mesh, common_latency=True) -> None:
    """Refuse (``ParameterError``) a voice count, thread count, mesh or latency choice out of range."""
    if not isinstance(common_latency, (bool, np.bool_)):
        raise ParameterError("common_latency", common_latency, "True (one latency for every K) or False")
    if isinstance(voices, bool) or not isinstance(voices, (int, np.integer)) or not 1 <= voices <= 128:
        raise ParameterError("voices", voices, "an integer from 1 to 128")
    if threads is not None and (isinstance(threads, bool) or not isinstance(threads, (int, np.integer)) or not 1 <= threads <= 256):
        raise ParameterError("threads", threads, "an integer from 1 to 256, or None (one per core)")
    if mesh is not None and (not isinstance(mesh, str) or mesh not in MESHES):
        raise ParameterError("mesh", mesh, "'preset' (every note on the preset's mesh), 'planned' or None (the preset's [instrument] mesh)")


def _banked(v: Voice) -> bool:
    """A linear voice the bank steps: one at rest (a voice carrying a turning free beam's
    rigid motion, docs/theory.md §10.5, steps itself, as a nonlinear one)."""
    return v.mode == LINEAR and not v.carried


def _finer(v: Voice, than: Voice) -> bool:
    """Whether ``v`` steps the same scheme as ``than`` at least as finely (so a strike
    ``than``'s velocity class planned for is stable on it too): with the same filter peak (a
    lower peak's K and the shipped one's are not ordered, docs/theory.md §15.14)."""
    return (v.synth.scheme_name == than.synth.scheme_name and v.K >= than.K
            and v.synth.filter_peak == than.synth.filter_peak)  # fmt: skip


def _step(run) -> tuple:
    """A planned run's scheme, K and filter peak (two velocity classes of a note with the same
    share a voice)."""
    return run.scheme_name, run.oversample, run.filter_peak


class Instrument:
    """A preset played by notes.

    Parameters
    ----------
    scene : Scene
        The preset's scene: its pitch partial is tuned to each note.
    settings : InstrumentSettings, optional
        The preset's ``[instrument]`` table.
    voices : int
        Most notes sounding at once (≥ 1); a further note steals the quietest voice
        (a fade of ``steal_ramp_s``).
    threads : int, optional
        Worker threads that advance the voices (default: one per core); any count gives
        the same output, bit for bit.
    switching : bool
        False keeps every voice on the nonlinear scheme for its whole life (the
        reference the hand-off is measured against; costly).
    mesh : {"preset", "planned"}, optional
        Default (None) the preset's ``[instrument] mesh``.
        ``"preset"``: every note keeps the preset's element count. ``"planned"``: each
        note takes the coarsest mesh, never finer than the preset's, whose partials
        below 5 kHz the planner finds within ``render.tolerance_cents``
        (:func:`~reissner_audio.engine.planner.plan`), and is tuned on it. A note
        tuned higher is a shorter beam: with the preset's mesh its elements shrink, its
        highest mode rises and the explicit step with it (docs/instrument.md, "Speed").
    common_latency : bool
        True: every decimated voice's anti-alias filter padded to a delay of ``D + 1/K``
        frames (``D`` = :func:`~reissner_audio.audio.decimate.common_latency_frames`, 42 at
        48 kHz), so that frame m of every K carries the beam at ``(m − D)/fs``: velocity
        classes of different K sound at one time, and a louder re-strike hands the ringing
        voice to the finer one (:mod:`.restrike`) (default); False: each K's own (38.5–41.1
        frames for K = 2 … 64 at 48 kHz; a louder re-strike then strikes the finer voice from
        rest and the ringing one rings on). docs/instrument.md, "K per velocity".
    """

    def __init__(self, scene: Scene, settings: InstrumentSettings | None = None, voices: int = 8,
                 threads: int | None = None, switching: bool = True, mesh: str | None = None,
                 common_latency: bool = True) -> None:  # fmt: skip
        if not isinstance(scene, Scene):
            raise ParameterError("scene", scene, "a Scene (see reissner_audio.load_preset)")
        _check_arguments(voices, threads, mesh, common_latency)
        self.scene = scene
        self.settings = settings if settings is not None else InstrumentSettings()
        if not isinstance(self.settings, InstrumentSettings):
            raise ParameterError("settings", settings, "an InstrumentSettings")
        self.max_voices = int(voices)
        self.switching = bool(switching)
        self.mesh = self.settings.mesh if mesh is None else mesh
        self.common_latency = bool(common_latency)
        self.threads = int(threads) if threads is not None else max(1, os.cpu_count() or 1)
        self._tuned: dict[tuple[float, int], TunedScene] = {}
        self._prepared = False
        self._pool: VoiceWorkers | None = None

    @classmethod
    def from_preset(cls, name_or_path, overrides: dict | None = None, voices: int = 8, threads: int | None = None,
                    switching: bool = True, mesh: str | None = None, common_latency: bool = True) -> "Instrument":  # fmt: skip
        """From a preset name or TOML path (its ``[instrument]`` table), with dotted-key
        ``overrides`` (``{"instrument.damper_t60_s": 0.3}``)."""
        from ..presets.loader import load_instrument

        _check_arguments(voices, threads, mesh, common_latency)  # before the preset is read: a refused call is cheap
        scene, settings = load_instrument(name_or_path, overrides)
        return cls(scene, settings, voices, threads, switching, mesh, common_latency)

    # ------------------------------------------------------------------ lifecycle
    @property
    def n_channels(self) -> int:
        return len(self.scene.pickups)

    def prepare(self, sample_rate_hz: float | None = None, max_block: int = 512) -> None:
        """Allocate for blocks of at most ``max_block`` frames at ``sample_rate_hz``
        (default the scene's); voices already tuned are rebuilt at the new rate."""
        if isinstance(max_block, bool) or not isinstance(max_block, (int, np.integer)) or not 1 <= max_block <= 1 << 16:
            raise ParameterError("max_block", max_block, "an integer from 1 to 65536")
        import dataclasses

        fs = self.scene.render.sample_rate_hz if sample_rate_hz is None else sample_rate_hz
        render = dataclasses.replace(self.scene.render, sample_rate_hz=fs)  # validates fs
        self._scene = dataclasses.replace(self.scene, render=render)
        self.sample_rate_hz = float(fs)
        self.max_block = int(max_block)
        self._latency = common_latency_frames(self.sample_rate_hz) if self.common_latency else None
        self._voices: dict[tuple[int, int], Voice] = {}  # (note, the velocity class it was built for)
        self._class_voice: dict[tuple[int, int], tuple[int, int]] = {}  # (note, class) -> the key of its voice
        self._hand_overs: dict[tuple, HandOver] = {}  # (ringing key, struck key) -> its re-strike's hand-over
        self._bank = LinearBank(self.n_channels, self.max_block)
        self._bank.advance(0, 0, HOP_FRAMES)  # compile (or load) the kernels now
        self._bank.mix(0, np.zeros((1, self.n_channels)))
        gain_ramp(np.zeros((1, self.n_channels)), 0, 1.0, 0.0, 1.0)
        self._heavy: list[Voice] = []  # the nonlinear voices, in note order
        self._out = np.zeros((self.max_block, self.n_channels))
        if self._pool is None and self.threads > 1:
            self._pool = VoiceWorkers(self.threads)
        self._prepared = True
        self.reset()

    def reset(self) -> None:
        """Silence, time 0, no pending event, pedal up; tuning and voices kept."""
        self._require_prepared()
        for v in self._voices.values():
            v.reset()
            v.frames_alive = {k: 0 for k in v.frames_alive}
        self._bank.reset()
        self._members()
        self._frames = 0
        self._events: list = []
        self._seq = 0
        self._sustain = False
        self._held: set[int] = set()  # keys down
        self._stolen: set[tuple[int, int]] = set()  # voices fading out (stolen, or handed over)
        self._current: dict[int, tuple[int, int]] = {}  # note -> its voice last struck
        self._last_on: dict[int, tuple] = {}  # note -> (class key, keys of its plans) of its last note_on

    def close(self) -> None:
        """Stop the worker threads (also at garbage collection)."""
        if self._pool is not None:
            self._pool.close()
            self._pool = None

    def __del__(self) -> None:
        try:
            self.close()
        except Exception:
            pass

    @property
    def frames_done(self) -> int:
        return self._frames

    @property
    def latency_frames(self) -> float:
        """The anti-alias filter's delay (output frames) of the first voice built (NaN before
        any is); with ``common_latency`` 42 frames and a step at 48 kHz (``D + 1/K``)."""
        return next(iter(self._voices.values())).synth.latency_frames if self._prepared and self._voices else float("nan")

    # ------------------------------------------------------------------ tuning
    def tuned(self, note: int) -> TunedScene:
        """The scene scaled to sound ``note`` (cached; docs/instrument.md)."""
        note = check_note(note)
        self._require_prepared()
        key = (self.sample_rate_hz, note)
        if key not in self._tuned:
            hz = note_hz(note, self.settings.a4_hz)
            tuned = tune_scene(self._scene, hz, self.settings.pitch_partial, field="note")
            if self.mesh == "planned":
                tuned = self._on_planned_mesh(tuned)
            self._tuned[key] = tuned
        return self._tuned[key]

    def _on_planned_mesh(self, tuned: TunedScene) -> TunedScene:
        """The note re-tuned on the coarsest mesh the planner finds within the
        tolerance at its tuned length (never finer than the preset's)."""
        import dataclasses

        from .planner import plan

        beam = self._scene.beam
        # on the schemes its voices run (they hand over to their linear model)
        planned = plan(tuned.scene, self._scene.render.tolerance_cents, allow_linear=False,
                       schemes=LEAPFROG_SCHEMES + MODAL_SCHEMES)  # fmt: skip
        n = planned.elements
        if n >= beam.elements:
            return tuned
        coarse = dataclasses.replace(self._scene, beam=dataclasses.replace(beam, elements=n))
        if planned.filter_beta is not None and coarse.render.filter_beta == "auto":  # the mesh was planned with it
            coarse = dataclasses.replace(coarse, render=dataclasses.replace(coarse.render, filter_beta=planned.filter_beta))
        return tune_scene(coarse, tuned.target_hz, self.settings.pitch_partial, field="note")

    def voice(self, note: int, velocity: int | None = None) -> Voice:
        """The (cached) voice that plays ``note`` at ``velocity``, built and compiled on
        first use; without a velocity the voice of the note's last ``note_on`` (the one it
        strikes, or struck; else velocity 127's)."""
        note = check_note(note)
        if velocity is None:
            key, last = (self._current.get(note), self._last_on.get(note)) if self._prepared else (None, None)
            if last is not None:  # the ringing voice if it takes the strike (as _apply decides), else the class's
                key = key if self._ringing(key) and key in last[1] else last[0]
            if key in self._voices:
                return self._voices[key]
            velocity = 127
        return self._voices[self._class_key(note, self.settings.velocity_class(check_velocity(velocity)))]

    def _class_key(self, note: int, velocity_class: int) -> tuple[int, int]:
        """The key of the voice of ``note`` for a velocity class: its K planned by the
        amplitude pilot for the class's loudest strength (docs/instrument.md, "K per
        velocity"); a voice of the note already built on the same scheme and K serves it
        (the class's run planned first, :meth:`Synth.plan`: no synth prepared for it).
        A softer class never drops a decimated step (velocity 127's K ≥ 2) to K = 1: without
        the decimator every stiff mode of the filtered scheme sounds (folded, docs/theory.md
        §15.10), the linear voice keeps them all and the output's latency changes by ~39 frames."""
        key = self._class_voice.get((note, velocity_class))
        if key in self._voices:
            return key
        floor = 2 if velocity_class > 0 and self._voices[self._class_key(note, 0)].K >= 2 else 1
        tuned = self.tuned(note)
        if tuned.scene.render.model != "auto":  # refused before the costly prepare
            check_scheme(tuned.scene.render.scheme_name)
        synth = Synth(tuned.scene, switching=False)  # the voice switches, not its synth
        synth.nonlinear_defaults = LEAPFROG_SCHEMES + MODAL_SCHEMES  # the schemes it can hand to its linear model
        synth.pilot_gain = self.settings.class_gain(velocity_class)
        synth.min_oversample, synth.lower_peak = floor, True  # (a lower filter peak where it saves substeps, §15.14)
        synth.latency_pad_frames = self._latency  # (common_latency: every decimated voice this late, one latency for all K)
        run = synth.plan(self.sample_rate_hz)  # the class's scheme, K and filter peak, nothing allocated yet
        same = [k for k, v in self._voices.items() if k[0] == note and _step(v.synth.plan(self.sample_rate_hz)) == _step(run)]
        if same:  # that voice serves this class too: no synth prepared and dropped
            key = same[0]
        else:
            synth.prepare(self.sample_rate_hz, self.max_block)
            v = Voice(synth, self._scene.render.tolerance_cents, self.settings.damper_drag_per_s, self.switching,
                      kc_shift_cents=self.settings.kc_shift_cents)  # fmt: skip
            self._evict()
            self._bank.attach(v)
            key = (note, velocity_class)
            self._voices[key] = v
        self._class_voice[(note, velocity_class)] = key
        return key

    def preload(self, notes, velocities=(127,)) -> None:
        """Tune and build the voices of these notes at these velocities now (not at their
        first note-on)."""
        for n in notes:
            for vel in velocities:
                self.voice(check_note(n), check_velocity(vel))

    def _evict(self) -> None:
        pending = {k for e in self._events for k in (e[3][3] if e[2] == "on" else ())} if self._prepared else set()
        idle = [k for k, v in self._voices.items() if not v.sounding and k not in pending]
        while len(self._voices) >= CACHE_VOICES + self.max_voices and idle:
            gone = idle.pop(0)
            self._bank.detach(self._voices.pop(gone))
            self._hand_overs = {k: h for k, h in self._hand_overs.items() if gone not in k}

    # ------------------------------------------------------------------ events
    def _queue(self, offset_frames: int, kind: str, *args) -> None:
        heapq.heappush(self._events, (self._frames + offset_frames, self._seq, kind, args))
        self._seq += 1

    def note_on(self, note: int, velocity: int, offset_frames: int = 0) -> None:
        """Strike ``note`` (0–127) at ``velocity`` (1–127), ``offset_frames`` into the
        next block. The note is tuned now (a refused note changes nothing)."""
        self._require_prepared()
        note, velocity = check_note(note), check_velocity(velocity)
        offset = _frames(offset_frames, "offset_frames")
        key = self._class_key(note, self.settings.velocity_class(velocity))  # tune and build now: a bad note is refused here
        target, gain = self._voices[key], self.settings.velocity_gain(velocity)
        # its excitations and load rows made now, not inside process() (docs/instrument.md), for
        # every voice of the note that may take the strike: the class's, and any of a finer step
        plans = {k: (v, v.plan_strike(gain)) for k, v in self._voices.items() if k == key or (k[0] == note and _finer(v, target))}
        for h in [h for (_, k), h in self._hand_overs.items() if k == key]:
            h.ready()  # (a free target back on its plane now, not inside process(); a new hand-over readies itself)
        for k, v in self._voices.items():  # a ringing voice that will not take it: its hand-over to the class's
            if k[0] == note and k not in plans and (k, key) not in self._hand_overs and HandOver.possible(v, target):
                self._hand_overs[(k, key)] = HandOver(v, target)
        self._queue(offset, "on", note, velocity, key, plans)
        self._last_on[note] = (key, frozenset(plans))  # (the keys: an evicted voice is not kept alive)

    def note_off(self, note: int, offset_frames: int = 0) -> None:
        """Release ``note``: the damper acts (unless the sustain pedal is down)."""
        self._require_prepared()
        note = check_note(note)
        self._queue(_frames(offset_frames, "offset_frames"), "off", note)

    def sustain(self, on: bool, offset_frames: int = 0) -> None:
        """Sustain pedal (MIDI CC64): down keeps released notes undamped until it is up."""
        self._require_prepared()
        if not isinstance(on, (bool, np.bool_)):
            raise ParameterError("sustain", on, "True (pedal down) or False")
        self._queue(_frames(offset_frames, "offset_frames"), "sustain", bool(on))

    def all_notes_off(self, offset_frames: int = 0) -> None:
        """Release every note and lift the pedal."""
        self._require_prepared()
        self._queue(_frames(offset_frames, "offset_frames"), "all_off")

    def _apply(self, kind: str, args) -> None:
        if kind == "on":
            note, velocity, key, plans = args
            self._held.add(note)
            cur = self._current.get(note)
            if self._ringing(cur) and cur in plans and plans[cur][0] is self._voices[cur]:
                key = cur  # re-struck on its own voice: its step takes this strike
            elif self._ringing(cur):  # louder than its step allows: handed to the class's voice (restrike.py)
                self._hand_over(cur, key)
            v, plan = plans[key]  # (built at note_on: _evict keeps every voice a pending note-on may strike)
            if not v.sounding or key in self._stolen:
                self._stolen.discard(key)
                self._make_room(key)
            if _banked(v):
                self._bank.leave(v)
            v.strike(self.settings.velocity_gain(velocity), plan)
            self._current[note] = key
        elif kind == "off":
            (note,) = args
            self._held.discard(note)
            if not self._sustain:
                for k, v in self._voices.items():
                    if k[0] == note:
                        self._release(v)
        elif kind == "sustain":
            (self._sustain,) = args
            if not self._sustain:
                for k, v in self._voices.items():
                    if k[0] not in self._held:
                        self._release(v)
        elif kind == "all_off":
            self._held.clear()
            self._sustain = False
            for v in self._voices.values():
                self._release(v)
        self._members()

    def _hand_over(self, cur: tuple[int, int], key: tuple[int, int]) -> None:
        """The ringing voice of ``cur`` handed to the voice of ``key`` (then struck) where it
        can be; else it rings on and that voice strikes from rest (docs/instrument.md, "K per
        velocity"). A hand-over kept holds its keys' voices (``_evict`` drops it with either)."""
        h = self._hand_overs.get((cur, key))
        if h is None or not h.applies():
            return
        if _banked(h.src):
            self._bank.leave(h.src)
        h.apply()

    def _ringing(self, key) -> bool:
        """Whether the voice of ``key`` sounds and is not fading out."""
        v = self._voices.get(key)
        return v is not None and v.sounding and key not in self._stolen

    def _release(self, v: Voice) -> None:
        if _banked(v):  # the damper countdown runs in the bank
            self._bank.leave(v)
            v.release()
            self._bank.enter(v)
        else:
            v.release()

    def _make_room(self, key: tuple[int, int]) -> None:
        """Steal the quietest voice if ``voices`` notes sound already."""
        live = [k for k, v in sorted(self._voices.items()) if v.sounding and k not in self._stolen and k != key]
        if len(live) < self.max_voices:
            return
        self._fade(min(live, key=lambda k: (self._bank.energy(self._voices[k]), k)))

    def _fade(self, key: tuple[int, int]) -> None:
        """Fade a voice out over ``steal_ramp_s`` (then it is free)."""
        v = self._voices[key]
        linear = _banked(v)
        if linear:
            self._bank.leave(v)
        v.fade_out(round(self.settings.steal_ramp_s * self.sample_rate_hz))
        if linear:
            self._bank.enter(v)
        self._stolen.add(key)

    # ----------------------------------------------------------------- process
    def process(self, n_frames: int, out: np.ndarray | None = None) -> np.ndarray:
        """Render the next ``n_frames`` frames, applying the queued events at their frames.

        Returns
        -------
        ndarray (n_frames, n_channels)
            The sum of the voices (pickup units, e.g. m/s), in note order.
        """
        self._require_prepared()
        if isinstance(n_frames, bool) or not isinstance(n_frames, (int, np.integer)) or n_frames < 0:
            raise ParameterError("n_frames", n_frames, "an integer >= 0")
        mine = out is None
        if mine:
            out = self._out if n_frames <= self.max_block else np.zeros((n_frames, self.n_channels))
        elif not (isinstance(out, np.ndarray) and out.dtype == np.float64 and out.flags.writeable and out.ndim == 2):
            raise ParameterError("out", type(out).__name__ if not isinstance(out, np.ndarray) else f"{out.dtype} {out.shape}",
                                 f"a writeable float64 array of shape (>= {n_frames}, {self.n_channels})")  # fmt: skip
        elif out.shape[0] < n_frames or out.shape[1:] != (self.n_channels,):
            raise ParameterError("out", out.shape, f"an array of shape (>= {n_frames}, {self.n_channels})")
        done = 0
        end = self._frames + n_frames
        if n_frames <= self.max_block and not (self._events and self._events[0][0] < end):
            if n_frames:  # no event in this block: one segment
                self._segment(n_frames, out[:n_frames])
            done = n_frames
        while done < n_frames:
            while self._events and self._events[0][0] <= self._frames:
                _, _, kind, args = heapq.heappop(self._events)
                self._apply(kind, args)
            nxt = self._events[0][0] if self._events else end
            m = min(end, nxt, self._frames + self.max_block) - self._frames
            self._segment(m, out[done : done + m])
            done += m
        result = out[:n_frames]
        if mine and out is self._out:  # like Synth.process: a read-only view, valid until the next call
            result = result.view()
            result.flags.writeable = False
        return result

    def _members(self) -> None:
        """The bank's members and the mixing order after a change of who sounds how."""
        sounding = [v for _, v in sorted(self._voices.items()) if v.mode != FREE]
        self._heavy = [v for v in sounding if not _banked(v)]  # nonlinear, or carrying a rigid motion
        self._bank.set_members([v for v in sounding if _banked(v)], sounding)

    def _segment(self, m: int, out: np.ndarray) -> None:
        """Advance every sounding voice ``m`` frames and sum them in note order: the
        nonlinear voices each by its synth (on the workers), the linear ones all in one
        kernel call of the bank (here, meanwhile)."""
        f0 = self._frames
        heavy, bank = self._heavy, self._bank
        if not heavy:  # the steady state: two kernel calls
            n_freed = bank.advance(m, f0, HOP_FRAMES)
            self._mix(m, out)
            self._frames += m
            if n_freed:
                self._free(bank.freed_voices())
                self._changed()
            return
        pool = self._pool if len(heavy) > 1 else None
        if pool is None:
            n_freed = bank.advance(m, f0, HOP_FRAMES)
            for v in heavy:
                v.process(m, f0)
        else:  # the workers' share meanwhile (persistent threads woken by a lock: nothing allocated)
            pool.start(heavy, m, f0)
            try:
                n_freed = bank.advance(m, f0, HOP_FRAMES)
                for k in pool.mine(heavy):
                    heavy[k].process(m, f0)
            finally:
                pool.join()
        self._mix(m, out)
        self._frames += m
        changed = n_freed > 0
        if n_freed:
            self._free(bank.freed_voices())
        for v in heavy:
            if _banked(v):  # handed off to a resting linear voice in this segment
                bank.enter(v)
            changed = changed or _banked(v) or v.mode == FREE
        if changed:
            self._changed()

    def _mix(self, m: int, out: np.ndarray) -> None:
        if out.flags.c_contiguous:
            self._bank.mix(m, out)
        else:  # a strided block of the caller's: mix in our buffer (one layout compiled)
            self._bank.mix(m, self._out)
            out[:] = self._out[:m]

    def _free(self, voices: list[Voice]) -> None:
        """Linear voices the bank found below their free level (or faded out)."""
        for v in voices:
            self._bank.leave(v)
            v.reset_to_free()

    def _changed(self) -> None:
        """A voice changed its mode in a segment: a free one is no longer stolen."""
        for k, v in self._voices.items():
            if not v.sounding:
                self._stolen.discard(k)
        self._members()

    # -------------------------------------------------------------- reporting
    def voice_time_s(self) -> dict[str, float]:
        """Voice-seconds spent nonlinear, linear and free since the last reset, over
        the voices built."""
        tot = {"nonlinear": 0.0, "kc": 0.0, "linear": 0.0, "free": 0.0}
        for v in self._voices.values():
            for k, f in v.frames_alive.items():
                tot[k] += f / self.sample_rate_hz
            tot[LINEAR] += self._bank.linear_frames(v) / self.sample_rate_hz
        return tot

    def _require_prepared(self) -> None:
        if not self._prepared:
            raise ParameterError("Instrument", "not prepared", "prepared first: call prepare(sample_rate_hz, max_block)")
