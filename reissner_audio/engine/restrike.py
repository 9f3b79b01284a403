"""A louder re-strike of a ringing note on a step-filtered scheme: the ringing voice's state
handed to the voice of the step the strike needs, which is then struck (docs/instrument.md,
"K per velocity"; issue 15, item 3).

A note's velocity classes may plan different steps ``K`` (docs/theory.md §15.6), each its own
:class:`~reissner_audio.engine.voice.Voice` of the same tuned beam. When a strike louder than
the ringing voice's step allows comes, :meth:`HandOver.apply` (inside ``process()``, at the
event's frame, allocating nothing):

1. maps a linear or KC ringing voice back onto its nonlinear scheme (the exp map of
   docs/theory.md §10.2, ``Voice._restart_in_place``; the decimator's history from the
   modal model), a nonlinear one as it is;
2. hands the scheme's state to the finer voice's scheme by the variational step change
   (``schemes.substeps.change_step``, docs/theory.md §15.8: spatial momentum unchanged,
   the Kelvin–Voigt rate kept), the two schemes of two equal beams;
3. gives the finer voice's decimator the ringing one's history resampled to its rate
   (:func:`history_weights`: Lagrange interpolation of :data:`STENCIL` points; the images it
   makes of the band below ``fs/2`` lie at ``K_a·fs ± f``, in the new filter's stopband), and
   the high-pass, pickup and rigid-field state;
4. frees the ringing voice; the finer one is struck as a re-struck voice (its clock restarted).

The two voices' outputs line up only if frame ``m`` of each carries the beam at one time:
``(L − 3)/(2K)`` the same for both (``L`` taps; the record is a step after the frame's start,
docs/theory.md §10.4), which ``Instrument(common_latency=True)`` gives every decimated voice
(:func:`aligned`). Otherwise (or a K = 1 voice, a ringing run moved out of its plane, a finer
voice sounding already) the finer voice strikes from rest while the ringing one rings on, as
before; a free finer voice left off its plane by an earlier life goes back on it at the note-on
(:meth:`HandOver.ready`).
"""
from __future__ import annotations

import functools

import numpy as np

from ..schemes.planar_filtered import FILTERED_SCHEMES
from ..schemes.substeps import HandOverScratch, change_step
from ._restrike_kernels import resample_history
from .handoff import FREE, NONLINEAR

#: Points of the Lagrange interpolation of the decimator's history (docs/instrument.md:
#: a tone at 19 kHz comes through within −90 dB at K = 2 → 3, one at 30 kHz −70 dB).
STENCIL = 8


@functools.lru_cache(maxsize=32)
def history_weights(k_src: int, n_src: int, k_dst: int, n_dst: int) -> tuple[np.ndarray, np.ndarray]:
    """``(starts (n_dst,), weights (n_dst, STENCIL))``: row ``k`` of a history of ``n_dst``
    frames at ``k_dst·fs`` (oldest first, the newest at the switch's time ``t0``) as the
    Lagrange interpolation of ``STENCIL`` frames from ``starts[k]`` on of one of ``n_src``
    frames at ``k_src·fs`` (the same newest time); centred where it can be, one-sided at
    the ends; a frame at a time the source holds is copied (weight 1). Cached (made once per
    pair of steps): the arrays returned are read-only, shared."""
    p = STENCIL
    k = np.arange(n_dst, dtype=np.int64)
    base, frac = np.divmod((n_src - 1) * k_dst - (n_dst - 1 - k) * k_src, k_dst)  # the source positions × k_dst (exact)
    starts = np.clip(base - p // 2 + 1, 0, n_src - p)
    s = base + frac / k_dst
    others = np.array([np.delete(np.arange(p), i) for i in range(p)])  # (p, p − 1): the stencil less each node
    nodes = (starts[:, None] + np.arange(p)).astype(np.float64)  # (n_dst, p)
    o = starts[:, None, None] + others[None, :, :]  # (n_dst, p, p − 1)
    weights = np.prod((s[:, None, None] - o) / (nodes[:, :, None] - o), axis=2)
    exact = frac == 0  # a frame at a time the source holds: copied
    weights[exact] = (nodes[exact] == base[exact, None]).astype(np.float64)
    starts.setflags(write=False)
    weights.setflags(write=False)
    return starts, weights


def _planned(synth):
    """The scheme a run starts on: its plane's, where it may leave it (``Synth._reset_run``)."""
    return synth._scheme if synth._planar_scheme is None else synth._planar_scheme


def aligned(src, dst) -> bool:
    """Whether two voices' output frames carry the beam at the same time: both decimated
    (``K ≥ 2``) with ``(L − 3)/(2K)`` equal (``common_latency``)."""
    ka, kb = src.K, dst.K
    la, lb = src.synth._decimator.n_taps, dst.synth._decimator.n_taps
    return ka >= 2 and kb >= 2 and (la - 3) * kb == (lb - 3) * ka


class HandOver:
    """A ringing voice ``src`` handed to ``dst`` (a voice of the same note at another step) at
    a re-strike: made at the note-on (it allocates), applied inside ``process()`` (not)."""

    @staticmethod
    def possible(src, dst) -> bool:
        """Whether ``src`` can be handed to ``dst`` at all (checked at the note-on): two
        voices of one step-filtered scheme of equal beams (``dst`` on its planned one: :meth:`ready`),
        lined up in time, no step switch."""
        a, b = src.synth, dst.synth
        return (src is not dst and a.scheme_name == _planned(b).name and a.scheme_name in FILTERED_SCHEMES
                and a.scene.beam == b.scene.beam and a.n_channels == b.n_channels and aligned(src, dst)
                and a._switch is None and b._switch is None)  # fmt: skip

    def __init__(self, src, dst) -> None:
        self.src, self.dst = src, dst
        self.ready()
        self.scratch = HandOverScratch(dst.synth._scheme.beam)
        n_src, n_dst = src.synth._decimator.n_taps - 1, dst.synth._decimator.n_taps - 1
        self.starts, self.weights = history_weights(src.K, n_src, dst.K, n_dst)
        self.history = np.zeros((n_dst, dst.synth.n_channels))
        d = src.synth._decimator
        resample_history(d._ring, d._istate[0], self.starts, self.weights, self.history)  # (compiled now)
        if dst.mode == FREE and self._same_kind():  # the step change's kernels compiled now (dst's state is free)
            change_step(src.synth._scheme, dst.synth._scheme, self.scratch)

    def ready(self) -> None:
        """At the note-on (it allocates): a free ``dst`` whose run left its plane in an earlier
        life goes back to it now, as its strike from free would (``Synth._reset_run``)."""
        b = self.dst.synth
        if self.dst.mode == FREE and b._scheme is not _planned(b):
            b._reset_run()

    def _same_kind(self) -> bool:
        """Both runs on their planned scheme (a live event may have moved one into 3D)."""
        return type(self.src.synth._scheme) is type(self.dst.synth._scheme)

    def applies(self) -> bool:
        """Whether the hand-over is made now: ``src`` rings (and is not fading), ``dst`` is free."""
        src = self.src
        return (self.dst.mode == FREE and src.gain_target == 1.0 and src.gain == 1.0 and src._restarts_in_place()
                and self._same_kind())  # fmt: skip

    def apply(self) -> None:
        """Hand ``src``'s state to ``dst`` (module doc, steps 1–4); ``dst`` is then nonlinear at
        ``src``'s time, to be struck (``Voice.strike``). Allocates nothing."""
        src, dst = self.src, self.dst
        a, b = src.synth, dst.synth
        if src.mode != NONLINEAR:  # the exp map, at the linear voice's own clock
            src._restart_in_place(src.lin_frames)
        change_step(a._scheme, b._scheme, self.scratch)
        d = a._decimator
        resample_history(d._ring, d._istate[0], self.starts, self.weights, self.history)
        b._decimator.set_history(self.history)
        b._decimator._istate[1] = 0  # (a frame's first input frame next)
        b._hp_state[:] = a._hp_state
        b._prev[:] = a._prev
        P = b.n_channels
        b._rigid_ref[: 2 * P] = a._rigid_ref[: 2 * P]
        b._rigid_ref[2 * P] = round(a._rigid_ref[2 * P] * dst.K / src.K)  # (its step, on the new clock)
        b._frames = a._frames
        dst.mode = NONLINEAR
        dst.peak, dst.energy = src.peak, src.energy
        dst.pred_peak[0] = src.pred_peak[0]
        src.reset_to_free()
