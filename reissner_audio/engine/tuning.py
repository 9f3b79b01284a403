"""Notes: a preset played at a pitch and a velocity (docs/instrument.md, docs/theory.md §10).

A note plays the preset's scene *scaled along its length*: the beam length and every
position along it (excitations, pickups, a strike's width) are multiplied by one
factor, the section, material and mesh stay. The factor is found by a secant iteration
on ``log L`` against ``log f`` of the pitch partial of the *linear model of the same
discretisation* (:func:`~reissner_audio.model.linear.linear_model`), the exact discrete
frequency a small-amplitude note rings at (bending scales about as ``1/L²``, a string or
an axial mode as ``1/L``: the secant learns the slope).

Velocity maps to the excitation's strength (a strike's impulse, a hammer's speed, a
pluck's displacement, a force's gain) linearly in dB: velocity 127 plays the preset's
strength, velocity 1 plays it ``velocity_range_db`` lower::

    gain_dB(v) = −velocity_range_db · (127 − v) / 126

Examples
--------
>>> from reissner_audio.presets.loader import load_preset
>>> scene = load_preset("glockenspiel-bar", {"beam.elements": 8})
>>> tuned = tune_scene(scene, note_hz(81))
>>> abs(tuned.cents_off) < 0.1
True
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from ..audio.excitation import Force, Hammer, Pluck, Strike
from ..errors import ParameterError
from ..model.beam import rest_configuration
from ..model.lie import quat_to_matrix
from ..model.linear import linear_model
from .scene import Scene

#: Default largest estimated shift (cents, docs/theory.md §12.2) at which a voice leaves
#: the full scheme for the tension-modulated one (measured: docs/instrument.md, "KC").
#: Here, not in ``kc_voice``, so that loading a preset does not import the voices' kernels.
KC_SHIFT_CENTS = 300.0
#: The largest entry shift a preset may ask (``[instrument] kc_shift_cents``): an octave.
MAX_KC_SHIFT_CENTS = 1200.0

#: ``[instrument] mesh``: the preset's mesh for every note, or each note's planned one.
MESHES = ("preset", "planned")

#: A pitch within this many cents of its target is tuned (the issue asks 0.1).
TUNING_CENTS = 0.01
#: The longest secant iteration; a scene that needs more is refused.
MAX_TUNING_STEPS = 24
#: A beam shorter than this many times its largest section dimension is no longer a beam.
MIN_SLENDERNESS = 2.5
#: Relative size below which a mode is not heard by the pickups.
HEARD_REL = 1e-6


def _checked(field: str, value, lo: float, hi: float, what: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) or not lo <= value <= hi:
        raise ParameterError(field, value, what)
    return float(value)


@dataclass(frozen=True)
class InstrumentSettings:
    """The preset table ``[instrument]``: how notes play a scene.

    Parameters
    ----------
    a4_hz : float
        Frequency of note 69 (Hz), 220 … 880; note n sounds ``a4_hz · 2^((n−69)/12)``.
    pitch_partial : int
        Which partial sets the pitch, counted upwards among the elastic modes the pickups
        hear (1 = the lowest), 1 … 16.
    velocity_range_db : float
        Velocity 1 plays this much below velocity 127 (dB, 0 … 120), linear in dB between.
    damper_t60_s : float
        Extra decay a released note gets (s, 0.005 … 60): every mode of the beam loses a
        further 60 dB in this time (added air drag ``Δα = 6 ln 10 / T60``).
    steal_ramp_s : float
        A stolen voice fades out over this time (s, 0.0005 … 0.1), a linear ramp short
        enough not to be heard as a note but long enough not to click.
    kc_shift_cents : float
        A held beam's voice (both ends pinned or clamped) leaves the full scheme for the
        tension-modulated (KC) voice when its estimated pitch shift has stayed below this
        (cents, 0 … 1200; 0: no KC phase, straight to the linear voice at ½·tolerance;
        docs/theory.md §10.6, docs/instrument.md). At the default the pinned strip's voice
        differs from the all-nonlinear one by −69 dB of its peak or less (measured at D3,
        velocities 90 and 127; −60 asked).
    velocity_class_db : float
        Width of a velocity class (dB of excitation strength, 0 … 60; 0: none). A voice on a
        step-filtered scheme takes the step (K) the amplitude pilot (docs/theory.md §15.6)
        plans for the loudest strength of its note-on's class, not for velocity 127
        (docs/instrument.md, "K per velocity"); a louder re-strike than its K allows is
        struck on a voice of the finer step, the ringing voice's state handed to it first
        (``Instrument(common_latency=True)``, engine/restrike.py; else the ringing one rings on).
    mesh : {"preset", "planned"}
        The mesh every note is tuned on: the preset's element count, or each note's
        planned mesh (``Instrument(mesh=...)``; docs/instrument.md, "The mesh").
    """

    a4_hz: float = 440.0
    pitch_partial: int = 1
    velocity_range_db: float = 30.0
    damper_t60_s: float = 0.15
    steal_ramp_s: float = 0.005
    kc_shift_cents: float = KC_SHIFT_CENTS
    velocity_class_db: float = 3.0
    mesh: str = "preset"

    def __post_init__(self) -> None:
        p = "instrument."
        object.__setattr__(self, "a4_hz", _checked(p + "a4_hz", self.a4_hz, 220.0, 880.0, "a frequency from 220 to 880 Hz"))
        k = self.pitch_partial
        if isinstance(k, bool) or not isinstance(k, (int, np.integer)) or not 1 <= k <= 16:
            raise ParameterError(p + "pitch_partial", k, "an integer from 1 (the lowest partial heard) to 16")
        object.__setattr__(self, "pitch_partial", int(k))
        object.__setattr__(self, "velocity_range_db", _checked(p + "velocity_range_db", self.velocity_range_db, 0.0, 120.0, "a range from 0 to 120 dB"))
        object.__setattr__(self, "damper_t60_s", _checked(p + "damper_t60_s", self.damper_t60_s, 0.005, 60.0, "a decay time from 0.005 to 60 s"))
        object.__setattr__(self, "steal_ramp_s", _checked(p + "steal_ramp_s", self.steal_ramp_s, 0.0005, 0.1, "a ramp from 0.0005 to 0.1 s"))
        object.__setattr__(self, "kc_shift_cents", _checked(p + "kc_shift_cents", self.kc_shift_cents, 0.0, MAX_KC_SHIFT_CENTS,
                                                            f"a shift from 0 (no KC phase) to {MAX_KC_SHIFT_CENTS:g} cents"))
        object.__setattr__(self, "velocity_class_db", _checked(p + "velocity_class_db", self.velocity_class_db, 0.0, 60.0,
                                                               "a class width from 0 (K planned at velocity 127) to 60 dB"))
        if not isinstance(self.mesh, str) or self.mesh not in MESHES:
            raise ParameterError(p + "mesh", self.mesh, "'preset' (the preset's element count) or 'planned' (each note's planned mesh)")

    def velocity_class(self, velocity: int) -> int:
        """The class of a velocity: 0 for the loudest ``velocity_class_db`` below 127, 1 for
        the next, ...; every velocity is class 0 when ``velocity_class_db`` is 0."""
        if self.velocity_class_db == 0.0:
            return 0
        drop_db = self.velocity_range_db * (127 - velocity) / 126
        return int(math.floor(drop_db / self.velocity_class_db + 1e-9))

    def class_gain(self, velocity_class: int) -> float:
        """The loudest strength (factor on the preset's) of a velocity class: what its K is planned for."""
        return 10.0 ** (-self.velocity_class_db * velocity_class / 20.0)

    @property
    def damper_drag_per_s(self) -> float:
        """The air drag α (1/s) the damper adds: every mode decays ``α/2`` faster
        (docs/theory.md §7), 60 dB in ``damper_t60_s``."""
        return 6.0 * math.log(10.0) / self.damper_t60_s

    def velocity_gain(self, velocity: int) -> float:
        """Factor on the preset's excitation strength at a MIDI velocity (module doc)."""
        return 10.0 ** (-self.velocity_range_db * (127 - velocity) / (126 * 20.0))


def check_note(note, field: str = "note") -> int:
    """A MIDI note number 0 … 127, else ParameterError."""
    if isinstance(note, bool) or not isinstance(note, (int, np.integer)) or not 0 <= note <= 127:
        raise ParameterError(field, note, "a MIDI note number from 0 to 127")
    return int(note)


def check_velocity(velocity, field: str = "velocity") -> int:
    """A MIDI note-on velocity 1 … 127, else ParameterError (0 is a note-off in MIDI)."""
    if isinstance(velocity, bool) or not isinstance(velocity, (int, np.integer)) or not 1 <= velocity <= 127:
        raise ParameterError(field, velocity, "a velocity from 1 to 127")
    return int(velocity)


def note_hz(note: int, a4_hz: float = 440.0) -> float:
    """Equal-tempered frequency (Hz) of a MIDI note: ``a4_hz · 2^((note − 69)/12)``."""
    return a4_hz * 2.0 ** ((note - 69) / 12.0)


def scaled_scene(scene: Scene, length_m: float) -> Scene:
    """The scene with its beam ``length_m`` long and every position along it scaled
    with it (excitations, their widths, pickups); a pluck's force is recomputed from the
    new beam's compliance, so it still pulls the same displacement."""
    s = length_m / scene.beam.length_m
    beam = dataclasses.replace(scene.beam, length_m=length_m)
    ex = []
    for e in scene.excitations:
        kw = {"position_m": min(e.position_m * s, length_m), "width_m": e.width_m * s}
        if isinstance(e, Pluck):
            kw["force_n"] = 0.0
        ex.append(dataclasses.replace(e, **kw))
    pickups = [dataclasses.replace(p, position_m=min(p.position_m * s, length_m)) for p in scene.pickups]
    return dataclasses.replace(scene, beam=beam, excitations=tuple(ex), pickups=tuple(pickups))


def louder_scene(scene: Scene, gain: float) -> Scene:
    """``scene`` with every excitation's strength times ``gain`` (the same object at 1)."""
    if gain == 1.0:
        return scene
    return dataclasses.replace(scene, excitations=tuple(scaled_excitation(e, gain) for e in scene.excitations))


def scaled_excitation(e, gain: float):
    """The excitation ``e`` with its strength multiplied by ``gain`` (module doc)."""
    if isinstance(e, Strike):
        return dataclasses.replace(e, impulse_ns=e.impulse_ns * gain)
    if isinstance(e, Hammer):
        return dataclasses.replace(e, speed_m_s=e.speed_m_s * gain)
    if isinstance(e, Pluck):
        return dataclasses.replace(e, displacement_m=e.displacement_m * gain, force_n=e.force_n * gain)
    if isinstance(e, Force):
        return dataclasses.replace(e, gain_n=e.gain_n * gain)
    return e


def pickup_mode_weights(beam, pickups, shapes: np.ndarray | None = None) -> np.ndarray:
    """``(P, modes)``: what each pickup reads of each mass-normalised mode's
    displacement, read linearly (rest rotations, docs/theory.md §5.3): the spatial
    direction, or the rest material axis, dotted with the interpolated translation;
    for a strain pickup its linear strain. Displacement units (velocity and acceleration
    pickups read the same weights on ``q̇``, ``q̈``). ``shapes``: ``(6(N+1), modes)``
    (default every mode of the linear model)."""
    phi = (linear_model(beam).mode_shapes if shapes is None else shapes).reshape(beam.nodes, 6, -1)
    q0, _ = rest_configuration(beam)
    W = np.zeros((len(pickups), phi.shape[2]))
    inv_h = 1.0 / beam.spacing_m
    for i, pk in enumerate(pickups):
        j, t = beam.node_index(pk.position_m)
        Ra, Rb = quat_to_matrix(q0[j]), quat_to_matrix(q0[j + 1])
        if pk.quantity == "strain":  # (δu_b − δu_a)_x/h ∓ c (δω_b − δω_a)/h, as the linear pickup kernel
            s = beam.section
            c = {"circle": getattr(s, "radius_m", 0.0), "tube": getattr(s, "outer_radius_m", 0.0)}.get(
                s.shape, 0.5 * (getattr(s, "width_m", 0.0) if pk.direction == "e2" else getattr(s, "thickness_m", 0.0)))
            d = (phi[j + 1] - phi[j]) * inv_h
            W[i] = d[3] - c * d[2] if pk.direction == "e2" else d[3] + c * d[1]
            continue
        axis, direction = pk.axis_vector()
        if axis >= 0:
            qa, qb = q0[j], q0[j + 1]
            qi = (1 - t) * qa + t * (1.0 if qa @ qb >= 0 else -1.0) * qb
            direction = quat_to_matrix(qi / np.linalg.norm(qi))[:, axis]
        W[i] = direction @ ((1 - t) * Ra @ phi[j, 3:] + t * Rb @ phi[j + 1, 3:])
    return W


def heard_partials(scene: Scene) -> np.ndarray:
    """Indices of the elastic modes of the scene's linear model its pickups hear,
    ascending in frequency."""
    lm = linear_model(scene.beam)
    w = lm.angular_frequencies
    W = np.abs(pickup_mode_weights(scene.beam, scene.pickups)).max(axis=0)
    elastic = w > 1e-6 * w.max()
    loud = W > HEARD_REL * W[elastic].max(initial=0.0)
    return np.flatnonzero(elastic & loud)


def pitch_partial_hz(scene: Scene, pitch_partial: int = 1) -> float:
    """Frequency (Hz) of the ``pitch_partial``-th heard partial of the linear model."""
    idx = heard_partials(scene)
    if len(idx) < pitch_partial:
        raise ParameterError("instrument.pitch_partial", pitch_partial, f"at most {len(idx)}: the partials the pickups hear")
    return float(linear_model(scene.beam).frequencies_hz[idx[pitch_partial - 1]])


@dataclass(frozen=True)
class TunedScene:
    """A scene scaled to sound a note.

    Attributes
    ----------
    scene : Scene
    target_hz, pitch_hz : float
        The note's frequency, and the pitch partial's linear frequency (Hz).
    cents_off : float
        ``1200 log2(pitch_hz / target_hz)``.
    scale : float
        Length factor against the preset.
    """

    scene: Scene
    target_hz: float
    pitch_hz: float
    cents_off: float
    scale: float


@lru_cache(maxsize=256)
def tune_scene(scene: Scene, target_hz: float, pitch_partial: int = 1, field: str = "note") -> TunedScene:
    """Scale ``scene`` along its length so that its pitch partial sounds ``target_hz``
    within :data:`TUNING_CENTS` (module doc); cached.

    Raises
    ------
    ParameterError
        ``field`` when the note needs a beam outside the model's limits: a pitch at or
        above the output's passband (0.45 fs), a beam shorter than
        :data:`MIN_SLENDERNESS` times its section, or no convergence.
    """
    fs = scene.render.sample_rate_hz
    if not target_hz < 0.45 * fs:
        raise ParameterError(field, f"{target_hz:.6g} Hz", f"a note below {0.45 * fs:.6g} Hz (0.45 × the sample rate)")
    sec = scene.beam.section
    size = max(getattr(sec, k, 0.0) or 0.0 for k in ("width_m", "thickness_m")) or 2 * max(
        getattr(sec, k, 0.0) or 0.0 for k in ("radius_m", "outer_radius_m"))
    L_min = MIN_SLENDERNESS * size
    L0 = scene.beam.length_m
    logs = []  # (log L, log f)
    L = L0
    for _ in range(MAX_TUNING_STEPS):
        if L < L_min or L > 1e3:
            raise ParameterError(field, f"{target_hz:.6g} Hz",
                                 f"a pitch reachable with a beam from {L_min:.3g} m ({MIN_SLENDERNESS:g}× its section) "
                                 f"to 1000 m (it needs {L:.3g} m)")  # fmt: skip
        try:
            tuned = scaled_scene(scene, L) if L != L0 else scene
        except ParameterError as exc:  # e.g. a step the scheme cannot take
            raise ParameterError(field, f"{target_hz:.6g} Hz", f"a pitch the model can play ({exc})") from None
        f = pitch_partial_hz(tuned, pitch_partial)
        off = 1200.0 * math.log2(f / target_hz)
        if abs(off) < TUNING_CENTS:
            return TunedScene(tuned, target_hz, f, off, L / L0)
        logs.append((math.log(L), math.log(f)))
        if len(logs) == 1:
            slope = -2.0  # bending; the secant corrects it
        else:
            (x0, y0), (x1, y1) = logs[-2], logs[-1]
            slope = (y1 - y0) / (x1 - x0) if x1 != x0 else -2.0
            if not -4.0 < slope < -0.25:
                slope = -2.0
        L = math.exp(logs[-1][0] + (math.log(target_hz) - logs[-1][1]) / slope)
    raise ParameterError(field, f"{target_hz:.6g} Hz", f"a pitch the tuning reaches within {MAX_TUNING_STEPS} steps")
