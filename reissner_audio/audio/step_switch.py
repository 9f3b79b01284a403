"""The decimator of a run whose step changes between ``K_high`` and one step per sample
(docs/theory.md §15.8): two paths with the same latency, no lookahead.

Output frame ``m`` of a decimated run carries the beam at ``m/fs − D/fs + Δt`` (``D`` the
FIR's latency in output frames, ``Δt`` one step: the record after the step; §10.4). A
run at one step per sample is aligned with one at ``K`` if it is delayed by exactly
``D_low = D + 1 − 1/K`` frames; the FIR is padded with zero taps (pairs, its response
unchanged) until that is a whole number. Both paths read the same instants:

* the **low path** is a delay line of ``D_low`` frames of the record at the end of each
  frame, of whichever step ran it (at ``K``: the frame's last substep);
* the **high path** is the anti-alias FIR (:mod:`.decimate`) on the substeps.

At ``K`` the output is the high path once its FIR holds ``⌈(L − 1)/K⌉`` frames of substeps
since the step last went up (before: the low path); at one step per sample, the low path.
So a switch down takes effect at once and a switch up after ``⌈(L − 1)/K⌉`` frames
(1.6 ms at ``K = 2``, 48 kHz), the paths differ by the FIR's passband ripple and by the
substeps' content above ``fs/2`` that the low path folds, and the output does not depend
on the block partition (switches at frame boundaries).
"""
from __future__ import annotations

import math

import numpy as np

from ..errors import ParameterError
from ._decimate_kernels import decimate_block
from ._step_switch_kernels import frame_end_delay, take_from
from .decimate import design_antialias_fir


class StepSwitchDecimator:
    """Decimate a pickup stream whose oversampling is ``k_high`` or 1, frame by frame.

    Parameters
    ----------
    k_high : int
        The higher oversampling (≥ 2).
    n_channels : int
    sample_rate_hz : float
        Output rate (Hz).
    max_frames : int
        Most frames of one :meth:`process` call (its scratch).

    Attributes
    ----------
    latency_frames : int
        ``D_low``: the delay (output frames) of both paths, so that output frame ``m``
        carries the beam at ``(m + 1 − latency_frames)/fs``.
    fill_frames : int
        Frames at ``k_high`` after a switch up before the output is the FIR's.

    Examples
    --------
    >>> d = StepSwitchDecimator(2, 1, 48000.0, 64)
    >>> y = np.zeros((64, 1))
    >>> d.process(np.ones((128, 1)), 2, y)
    >>> d.process(np.ones((64, 1)), 1, y)
    """

    def __init__(self, k_high: int, n_channels: int, sample_rate_hz: float, max_frames: int) -> None:
        if isinstance(k_high, bool) or not isinstance(k_high, (int, np.integer)) or k_high < 2:
            raise ParameterError("k_high", k_high, "an integer ≥ 2")
        if isinstance(max_frames, bool) or not isinstance(max_frames, (int, np.integer)) or max_frames < 1:
            raise ParameterError("max_frames", max_frames, "an integer ≥ 1")
        taps = design_antialias_fir(int(k_high), sample_rate_hz)
        # D_low = (L − 1)/(2K) + 1 − 1/K = (L − 3)/(2K) + 1: pad zero pairs until it is whole
        pad = 0
        while (taps.shape[0] + 2 * pad - 3) % (2 * k_high):
            pad += 1
        self.taps = np.pad(taps, pad)
        self.taps.setflags(write=False)
        self.k_high, self.n_channels = int(k_high), int(n_channels)
        L = self.taps.shape[0]
        self.latency_frames = (L - 3) // (2 * self.k_high) + 1
        self.fill_frames = math.ceil((L - 1) / self.k_high)
        self._ring = np.zeros((self.n_channels, 2 * L))
        self._istate = np.array([0, 0, self.k_high], np.int64)
        self._line = np.zeros((self.latency_frames, self.n_channels))
        self._pos = np.zeros(1, np.int64)
        self._high = np.zeros((int(max_frames), self.n_channels))
        self._since_up = 0  # frames at k_high since the step went up (at most fill_frames)
        self._k = self.k_high
        self.reset()

    def reset(self) -> None:
        """Zero history, the step at ``k_high`` (its FIR counted full, as from rest)."""
        self._ring[:] = 0.0
        self._istate[:2] = 0
        self._line[:] = 0.0
        self._pos[0] = 0
        self._since_up = self.fill_frames
        self._k = self.k_high

    def process(self, x: np.ndarray, k: int, out: np.ndarray) -> None:
        """``x.shape[0] / k`` frames of pickup samples at oversampling ``k`` (``k_high`` or
        1) into ``out[:frames]``; a change of ``k`` is a switch at this block's first frame."""
        if k not in (1, self.k_high) or x.shape[0] % k:
            raise ParameterError("k", k, f"1 or {self.k_high}, with a whole number of frames of samples")
        frames = x.shape[0] // k
        if frames > self._high.shape[0]:
            raise ParameterError("x", x.shape, f"at most {self._high.shape[0]} frames")
        frame_end_delay(x, k, frames, self._line, self._pos, out)
        if k == self.k_high:
            if self._k != k:  # up: the FIR starts afresh on the new substeps
                self._ring[:] = 0.0
                self._istate[:2] = 0
                self._since_up = 0
            if frames:
                decimate_block(x, self.taps, self._ring, self._istate, self._high)
            take_from(self._high, self.fill_frames - self._since_up, frames, out)
            self._since_up = min(self._since_up + frames, self.fill_frames)
        self._k = k

    # ------------------------------------------------------------------ state
    def get_state(self) -> dict:
        """A copy of the streaming state (both paths, the step now, the frames since up)."""
        return {"ring": self._ring.copy(), "istate": self._istate.copy(), "line": self._line.copy(),
                "pos": self._pos.copy(), "since_up": np.array(self._since_up, np.int64), "k": np.array(self._k, np.int64)}  # fmt: skip

    def check_state(self, state, field: str = "state") -> None:
        """:class:`ParameterError` naming ``field`` unless :meth:`set_state` can restore
        ``state`` (a :meth:`get_state` of a decimator of this design); changes nothing."""
        want = {"ring": self._ring, "istate": self._istate, "line": self._line, "pos": self._pos,
                "since_up": np.zeros((), np.int64), "k": np.zeros((), np.int64)}  # fmt: skip
        try:
            arrays = {key: np.asarray(state[key]) for key in want}
        except (KeyError, TypeError, IndexError):
            raise ParameterError(field, type(state).__name__, f"a dict with {sorted(want)} (StepSwitchDecimator.get_state)") from None
        for key, ref in want.items():
            a = arrays[key]
            if a.shape != ref.shape or a.dtype.kind != ref.dtype.kind or (a.dtype.kind == "f" and not np.all(np.isfinite(a))):
                raise ParameterError(f"{field}.{key}", a.shape, f"finite {ref.dtype} of shape {ref.shape}")
        if int(arrays["k"]) not in (1, self.k_high) or not 0 <= int(arrays["pos"][0]) < self._line.shape[0]:
            raise ParameterError(field, "k or pos", f"k in (1, {self.k_high}), pos below {self._line.shape[0]}")
        if not 0 <= int(arrays["since_up"]) <= self.fill_frames or not 0 <= int(arrays["istate"][0]) < self.taps.shape[0]:
            raise ParameterError(field, "since_up or istate", "a state from get_state")

    def set_state(self, state) -> None:
        """Restore a :meth:`get_state` snapshot (checked first)."""
        self.check_state(state)
        self._ring[:] = state["ring"]
        self._istate[:] = state["istate"]
        self._line[:] = state["line"]
        self._pos[:] = state["pos"]
        self._since_up = int(state["since_up"])
        self._k = int(state["k"])
