"""A scene: one beam, its excitations and pickups, and how to render it (validated).

The scene is where the pieces are checked against each other: positions on the beam,
a pluck only on a held beam, an oversampling that the scheme can run stably.

Examples
--------
>>> import reissner_audio as ra
>>> from reissner_audio.engine.scene import Scene, RenderSettings
>>> from reissner_audio.audio.excitation import Strike
>>> from reissner_audio.audio.pickup import Pickup
>>> bar = ra.Beam(0.5, ra.Section.circle(0.005), ra.Material.steel(), elements=16)
>>> scene = Scene(bar, [Strike(position_m=0.02, impulse_ns=1e-3)], [Pickup(0.0)],
...               RenderSettings(duration_s=0.1))
>>> scene.oversampling()[0] >= 1
True
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Literal

from ..model.beam import Beam
from ..errors import ParameterError
from ..audio.excitation import Excitation, Hammer, Pluck
from ..model.linear import linear_model
from ..audio.pickup import Pickup
from ..audio.wav_io import MAX_CHANNELS
from ..schemes import get_scheme
from ..schemes.filtered import FILTER_BETA_RANGE

MODELS = {"nonlinear": "lgvi", "linear": "modal"}
TAILS = ("decay", "fade", "cut")


@dataclass(frozen=True)
class RenderSettings:
    """How a scene becomes audio.

    Parameters
    ----------
    sample_rate_hz : float
        Output sample rate (Hz), 8 kHz … 384 kHz.
    duration_s : float
        Length of the render (s), > 0 and at most 600.
    model : {"nonlinear", "linear", "auto"}
        The geometrically exact beam, or its linearisation (same discretisation), or
        ``"auto"``: the cheapest model that meets a 1-cent tolerance on the partials
        below 5 kHz (:func:`reissner_audio.engine.planner.plan`).
    scheme : str, optional
        A registered scheme; default ``"modal"`` for linear, and for nonlinear ``"lgvi"``
        here (:attr:`scheme_name`), which a ``Synth`` (and so ``render``) replaces by the
        cheapest of ``"lgvi-planar"``, ``"lgvi-planar-filtered"``, ``"lgvi"`` and
        ``"lgvi-filtered"`` within ``tolerance_cents`` on the scene's mesh (§12.7).
    oversample : "auto" or int
        Simulation steps per output sample, ``Δt = 1/(K fs)``. ``"auto"`` picks the
        smallest K that runs at ``ω_max Δt ≤ 1.6`` (docs/theory.md §8).
    normalize : {"peak", "none"}
        ``"peak"`` scales the finished render to −1 dBFS (the gain is reported);
        ``"none"`` keeps physical units (m, m/s, m/s², strain) in a float WAV.
    highpass_hz : float
        Corner (Hz) of a 2nd-order Butterworth high-pass on the output that removes
        the inaudible rigid-body drift of a free beam (a ramp in displacement, an
        offset in velocity); 0 turns it off.
    tail : {"decay", "fade", "cut"}
        How a render ends. ``"decay"``: it goes on past ``duration_s`` until its last
        20 ms are 60 dB below its peak, at most to ``max_duration_s`` (and, if cut
        there, it fades over the last ``fade_s``); ``"fade"``: exactly ``duration_s``,
        faded to zero over the last ``fade_s``; ``"cut"``: exactly ``duration_s``.
    max_duration_s : float, optional
        Longest ``"decay"`` render (s), from ``duration_s`` to 600; default twice
        ``duration_s``.
    fade_s : float
        Length of the raised-cosine fade-out (s), from 0 to 10 (at most the whole render).
    scheme_options : mapping, optional
        Options of the given ``scheme`` (its class's ``scene_options``), e.g.
        ``{"time_map": "pade23", "midpoint_iters": 2}`` for ``"intrinsic"`` (robust
        at large amplitude and large steps, README "Work–precision and stability")
        or ``{"n_iter": 4}`` for the explicit schemes. Kept as sorted
        ``(name, value)`` pairs; only with a given ``scheme``.
    tolerance_cents : float
        Pitch budget (cents, 0.01 … 100) of the partials below 5 kHz: the planner's for
        ``model = "auto"``, and an :class:`~reissner_audio.Instrument` voice's for
        handing a note to the linear model (docs/instrument.md).
    filter_beta : "auto" or float
        The linear coefficient β of the filtered schemes' filter ``φ = 1/(1 + βy + cy²)``
        (``"lgvi-filtered"``, ``"lgvi-planar-filtered"``), 0.05 … 0.2 (docs/theory.md §15.7):
        below 1/12 the step is sharp and offsets a coarse mesh's flat partials. ``"auto"``:
        the one :func:`~reissner_audio.engine.planner.plan` chooses for ``model = "auto"``,
        and the nonlinear default (no ``scheme``) on the scene's mesh; else the shipped
        1/12.
    step_switch : bool
        A ``"lgvi-filtered"`` run whose pilot asks for ``K ≥ 2`` on a beam clamped at an
        end (no hammer): step at one step per sample, with the floored filter, while a
        state-computed bound says the motion allows it, and back at ``K`` for every load
        (docs/theory.md §15.13; ``Synth`` ignores it elsewhere). Default False.
    """

    sample_rate_hz: float = 48_000.0
    duration_s: float = 2.0
    model: Literal["nonlinear", "linear"] = "nonlinear"
    scheme: str | None = None
    oversample: int | Literal["auto"] = "auto"
    normalize: Literal["peak", "none"] = "peak"
    highpass_hz: float = 10.0
    scheme_options: tuple[tuple[str, object], ...] = ()
    tail: Literal["decay", "fade", "cut"] = "decay"
    max_duration_s: float | None = None
    fade_s: float = 0.05
    tolerance_cents: float = 1.0
    filter_beta: float | Literal["auto"] = "auto"
    step_switch: bool = False

    def __post_init__(self) -> None:
        p = "render."
        if not isinstance(self.step_switch, bool):
            raise ParameterError(p + "step_switch", self.step_switch, "true or false")
        b, (lo, hi) = self.filter_beta, FILTER_BETA_RANGE
        if b != "auto" and (isinstance(b, bool) or not isinstance(b, (int, float)) or not lo <= b <= hi):
            raise ParameterError(p + "filter_beta", b, f"'auto' or a number from {lo:g} to {hi:g}")
        tol = self.tolerance_cents
        if isinstance(tol, bool) or not isinstance(tol, (int, float)) or not math.isfinite(tol) or not 0.01 <= tol <= 100:
            raise ParameterError(p + "tolerance_cents", tol, "a pitch tolerance from 0.01 to 100 cents")
        fs = self.sample_rate_hz
        if isinstance(fs, bool) or not isinstance(fs, (int, float)) or not math.isfinite(fs) or not 8000 <= fs <= 384_000:
            raise ParameterError(p + "sample_rate_hz", fs, "a sample rate from 8000 to 384000 Hz")
        d = self.duration_s
        if isinstance(d, bool) or not isinstance(d, (int, float)) or not math.isfinite(d) or not 0 < d <= 600:
            raise ParameterError(p + "duration_s", d, "a duration > 0 and <= 600 s")
        if not isinstance(self.model, str) or self.model not in (*MODELS, "auto"):
            raise ParameterError(p + "model", self.model, f"one of {sorted(MODELS) + ['auto']}")
        if self.model == "auto" and (self.scheme is not None or self.oversample != "auto"):
            raise ParameterError(p + "model", self.model, "'nonlinear' or 'linear' when a scheme or an oversampling is given ('auto' plans both)")
        if self.scheme is not None:
            cls = get_scheme(self.scheme)
            if cls.nonlinear != (self.model == "nonlinear"):
                kind = "nonlinear" if cls.nonlinear else "linear"
                raise ParameterError(p + "scheme", self.scheme, f"a {self.model} scheme ({self.scheme!r} is {kind}; or set render.model = {kind!r})")
        k = self.oversample
        if k != "auto" and (isinstance(k, bool) or not isinstance(k, int) or not 1 <= k <= 4096):
            raise ParameterError(p + "oversample", k, "'auto' or an integer from 1 to 4096")
        if not isinstance(self.normalize, str) or self.normalize not in ("peak", "none"):
            raise ParameterError(p + "normalize", self.normalize, "'peak' or 'none'")
        hp = self.highpass_hz
        if isinstance(hp, bool) or not isinstance(hp, (int, float)) or not math.isfinite(hp) or not 0 <= hp <= 0.1 * fs:
            raise ParameterError(p + "highpass_hz", hp, f"a frequency from 0 (off) to {0.1 * fs:g} Hz")
        if not isinstance(self.tail, str) or self.tail not in TAILS:
            raise ParameterError(p + "tail", self.tail, "one of " + ", ".join(map(repr, TAILS)))
        m = 2.0 * d if self.max_duration_s is None else self.max_duration_s
        if isinstance(m, bool) or not isinstance(m, (int, float)) or not math.isfinite(m) or not d <= m <= max(600, d):
            raise ParameterError(p + "max_duration_s", m, f"a duration from render.duration_s = {d:g} to 600 s")
        object.__setattr__(self, "max_duration_s", float(min(m, 600.0) if self.max_duration_s is None else m))
        f = self.fade_s
        if isinstance(f, bool) or not isinstance(f, (int, float)) or not math.isfinite(f) or not 0 <= f <= 10:
            raise ParameterError(p + "fade_s", f, "a duration from 0 to 10 s (a longer one than the render fades all of it)")
        object.__setattr__(self, "scheme_options", self._checked_options())

    def _checked_options(self) -> tuple[tuple[str, object], ...]:
        f = "render.scheme_options"
        opts = self.scheme_options
        try:
            pairs = sorted(dict(opts).items())
        except (TypeError, ValueError):
            raise ParameterError(f, opts, "a table of option = value") from None
        if not pairs:
            return ()
        if self.scheme is None:
            raise ParameterError(f, dict(pairs), "no options unless render.scheme names the scheme they belong to")
        allowed = get_scheme(self.scheme).scene_options
        for name, value in pairs:
            if name not in allowed:
                choices = ", ".join(sorted(allowed)) or "none"
                raise ParameterError(f"{f}.{name}", value, f"an option of scheme {self.scheme!r}: {choices}")
            ok = allowed[name]
            if isinstance(ok, range):
                good = isinstance(value, int) and not isinstance(value, bool) and value in ok
                what = f"an integer from {ok.start} to {ok.stop - 1}"
            else:
                good = isinstance(value, str) and value in ok
                what = f"one of {sorted(ok)}"
            if not good:
                raise ParameterError(f"{f}.{name}", value, what)
        return tuple(pairs)

    @property
    def filter_beta_value(self) -> float | None:
        """``filter_beta`` as ``FilteredLieGroupScheme`` takes it (None: the shipped 1/12)."""
        return None if self.filter_beta == "auto" else float(self.filter_beta)

    @property
    def tolerance_band_hz(self) -> float:
        """The band whose partials ``tolerance_cents`` holds (Hz): 5 kHz, or 0.45 ×
        ``sample_rate_hz`` below 11.1 kHz (the planner's, and a step switch's K = 1 β)."""
        return min(5000.0, 0.45 * self.sample_rate_hz)

    @property
    def scheme_name(self) -> str:
        """The scheme that renders: the given one, or the model's default."""
        return self.scheme or MODELS.get(self.model, "lgvi")


@dataclass(frozen=True)
class Scene:
    """A beam, what excites it, what listens, and how to render.

    Parameters
    ----------
    beam : Beam
    excitations : sequence of Excitation
        Strikes, hammers, plucks and forces, each at its own ``time_s``.
    pickups : sequence of Pickup
        One output channel each (at least one, at most 1024: libsndfile's channel limit).
    render : RenderSettings
    name, description : str
    """

    beam: Beam
    excitations: tuple[Excitation, ...] = ()
    pickups: tuple[Pickup, ...] = ()
    render: RenderSettings = field(default_factory=RenderSettings)
    name: str = "scene"
    description: str = ""

    def __post_init__(self) -> None:
        object.__setattr__(self, "excitations", tuple(self.excitations))
        object.__setattr__(self, "pickups", tuple(self.pickups))
        if not isinstance(self.beam, Beam):
            raise ParameterError("beam", self.beam, "a Beam")
        if not isinstance(self.render, RenderSettings):
            raise ParameterError("render", self.render, "a RenderSettings")
        L = self.beam.length_m
        held = self.beam.boundary.left != "free" or self.beam.boundary.right != "free"
        ex = []
        for e in self.excitations:
            if not isinstance(e, Excitation):
                raise ParameterError("excitation", e, "a Strike, Hammer, Pluck or Force")
            if e.position_m > L:
                raise ParameterError(e.name + ".position_m", e.position_m, f"a position in [0, {L:g}] m (on the beam)")
            if isinstance(e, Pluck):
                if not held:
                    raise ParameterError(e.name + ".kind", "pluck", "strike, hammer or force on a free–free beam (a pluck needs a held end)")
                if e.force_n == 0.0:
                    c = self.compliance_m_n(e.position_m, e.direction)
                    if not c > 1e-300:
                        raise ParameterError(e.name + ".position_m", e.position_m, "a point the supports do not hold (the beam cannot be pulled there)")
                    e = dataclasses.replace(e, force_n=e.displacement_m / c)
            ex.append(e)
        object.__setattr__(self, "excitations", tuple(ex))
        if not self.pickups:
            raise ParameterError("pickup", [], "at least one [[pickup]]")
        if len(self.pickups) > MAX_CHANNELS:  # one channel each; the sound file's limit
            raise ParameterError("pickup", f"{len(self.pickups)} [[pickup]] tables", f"at most {MAX_CHANNELS} (one output channel each)")
        for pk in self.pickups:
            if not isinstance(pk, Pickup):
                raise ParameterError("pickup", pk, "a Pickup")
            if pk.position_m > L:
                raise ParameterError(pk.name + ".position_m", pk.position_m, f"a position in [0, {L:g}] m (on the beam)")
        if self.render.model != "auto":
            self.oversampling()  # refuses an oversampling below the stable limit

    # ---------------------------------------------------------------- derived
    @property
    def hammers(self) -> list[Hammer]:
        return [e for e in self.excitations if isinstance(e, Hammer)]

    @property
    def loads(self) -> list[Excitation]:
        """Excitations that act as load signals (all but hammers)."""
        return [e for e in self.excitations if not isinstance(e, Hammer)]

    def compliance_m_n(self, position_m: float, direction) -> float:
        """Static compliance (m/N) of the linearised beam at a point along a spatial
        direction: ``Σ_k (φ_k·d)²/ω_k²`` over the elastic modes."""
        import numpy as np

        from ..model.loads import node_weights

        lm = linear_model(self.beam)
        nodes, w = node_weights(self.beam, position_m)
        d = np.asarray(direction, float)
        # straight rest shape: body linear axes = spatial axes up to the rest rotation
        from ..model.beam import rest_configuration
        from ..model.lie import quat_to_matrix

        q0, _ = rest_configuration(self.beam)
        f = np.zeros((self.beam.nodes, 6))  # the unit load on the unknowns
        for j, wi in zip(nodes, w):
            f[j, 3:] += wi * (d @ quat_to_matrix(q0[j]))
        return lm.elastic_compliance(f.ravel())

    def oversampling(self) -> tuple[int, float]:
        """``(K, Δt)``: steps per output sample and the step (s).

        ``"auto"``: the smallest K with ``Δt = 1/(K fs)`` at most the scheme's default
        step (0.8 × its stability limit for the explicit scheme), or the scheme's fixed
        ``auto_oversample`` (2 for the exact modal scheme, which drops the modes above
        the oversampled Nyquist so that nothing folds). A given K whose step
        is beyond the scheme's stability limit is refused.
        """
        fs = float(self.render.sample_rate_hz)
        cls = get_scheme(self.render.scheme_name)
        limit = getattr(cls, "stability_limit_s", None)
        if limit is not None:
            step = limit(self.beam)
            if not (math.isfinite(step) and step * fs * 4096 > 1.0):
                # an extreme material or size: the highest mode is beyond any oversampling
                raise ParameterError(
                    "beam", f"stable step {step:.3g} s",
                    f"a beam whose explicit stable step is above 1/(4096 fs) = {1 / (4096 * fs):.3g} s "
                    "(stiffness, density and size within physical ranges)",
                )  # fmt: skip
        if self.render.oversample == "auto" and cls.auto_oversample is not None:
            k = cls.auto_oversample
        elif self.render.oversample == "auto":
            k = max(1, math.ceil(1.0 / (fs * cls.default_step_s(self.beam)) - 1e-9))
        else:
            k = int(self.render.oversample)
            if limit is not None and not 1.0 / (k * fs) < limit(self.beam):
                k_min = math.floor(1.0 / (fs * limit(self.beam))) + 1
                raise ParameterError("render.oversample", k, f"at least {k_min} for a stable step at {fs:g} Hz (or 'auto')")
        return k, 1.0 / (k * fs)
