"""The linear voices of an instrument, packed: one kernel call advances all of them
(docs/instrument.md, "Speed").

Every voice the :class:`~reissner_audio.engine.instrument.Instrument` builds gets a
*slot*: its linear state (``qm``, ``vm``, the high-pass state, its levels) and its
output buffer become views into the bank's arrays, and its constants (transitions,
pickup weights, high-pass) are copied in. A voice *enters* the bank when it is handed
to its linear model (its Python-side scalars — damper countdown, gain ramp — are copied
in) and *leaves* it when it is struck again or falls free (they are copied back). In
between no Python runs per voice: :func:`~._voice_kernels.linear_bank_advance` steps
every linear voice of a segment, :func:`~._voice_kernels.mix_in_order` sums every
sounding voice in note order. The arithmetic is that of the voice stepped alone
(:meth:`Voice.process <reissner_audio.engine.voice.Voice.process>`), bit for bit.
"""
from __future__ import annotations

import numpy as np

from ._voice_kernels import linear_bank_advance, mix_in_order
from .voice import LINEAR, Voice


def _rows(A: np.ndarray) -> np.ndarray:
    """``(M, 2, 2)`` transitions as ``(4, M)`` rows a00, a01, a10, a11."""
    return A.reshape(len(A), 4).T


class LinearBank:
    """Packed linear state of the voices of one prepared instrument.

    Parameters
    ----------
    n_channels : int
        Pickups (output channels).
    max_block : int
        Largest segment (frames).
    """

    def __init__(self, n_channels: int, max_block: int) -> None:
        self.P, self.max_block = int(n_channels), int(max_block)
        self._voices: dict[int, Voice] = {}  # slot -> voice
        self._free_slots: list[int] = []
        self.S = self.Mx = 0
        self._allocate(4, 8)
        self.n_linear = 0
        self.n_order = 0

    # -------------------------------------------------------------- storage
    def _allocate(self, S: int, Mx: int) -> None:
        """(Re)allocate for ``S`` slots of ``Mx`` modes, keeping every slot's content and
        re-pointing the voices' views (at voice build, never in ``process``)."""
        old = self.__dict__.copy() if self.S else None
        P, B = self.P, self.max_block
        self.n_modes, self.n_active, self.active = np.zeros(S, np.int64), np.zeros(S, np.int64), np.zeros((S, Mx), np.int64)
        self.q, self.v, self.omega2 = np.zeros((S, Mx)), np.zeros((S, Mx)), np.zeros((S, Mx))
        self.A = np.zeros((S, 3, 4, Mx))
        self.wq, self.wv = np.zeros((S, P, Mx)), np.zeros((S, P, Mx))
        self.hp, self.has_hp = np.zeros((S, 5)), np.zeros(S, np.bool_)
        self.hp_state, self.level = np.zeros((S, P, 2)), np.zeros((S, 4))
        self.damper_wait, self.released = np.full(S, -1, np.int64), np.zeros(S, np.bool_)
        self.gain = np.tile([1.0, 0.0, 1.0], (S, 1))
        self.lin_frames, self.freed = np.zeros(S, np.int64), np.zeros(S, np.int8)
        self.bufs = np.zeros((S, B, P))
        self.Q, self.V, self.Y = np.zeros((Mx, B)), np.zeros((Mx, B)), np.zeros(B)
        self.slots, self.order = np.zeros(S, np.int64), np.zeros(S, np.int64)
        if old is not None:
            s0, m0 = old["S"], old["Mx"]
            for name in ("n_modes", "n_active", "has_hp", "released", "damper_wait", "lin_frames", "freed", "hp", "hp_state",
                         "level", "gain", "bufs", "slots", "order"):  # fmt: skip
                getattr(self, name)[:s0] = old[name]
            for name in ("q", "v", "omega2", "wq", "wv", "A", "active"):
                getattr(self, name)[:s0, ..., :m0] = old[name]
        self._free_slots += list(range(self.S, S))
        self.S, self.Mx = S, Mx
        for s, voice in self._voices.items():
            self._point(s, voice)

    def _point(self, s: int, voice: Voice) -> None:
        M = len(voice.omega)
        voice.qm, voice.vm = self.q[s, :M], self.v[s, :M]
        voice.hp_state, voice.level, voice.buf = self.hp_state[s], self.level[s], self.bufs[s]

    def attach(self, voice: Voice) -> None:
        """Give ``voice`` a slot: its state arrays become views into the bank."""
        M = len(voice.omega)
        if voice.buf.shape != (self.max_block, self.P):
            raise ValueError("a voice of another block size or channel count")
        if not self._free_slots or M > self.Mx:
            self._allocate(max(self.S, 2 * self.S if not self._free_slots else self.S), max(self.Mx, M))
        s = self._free_slots.pop(0)
        self.n_modes[s] = M
        self.q[s], self.v[s], self.omega2[s] = 0.0, 0.0, 0.0
        self.q[s, :M], self.v[s, :M], self.omega2[s, :M] = voice.qm, voice.vm, voice.omega2
        self.A[s] = 0.0
        self.A[s, 0, :, :M], self.A[s, 1, :, :M] = _rows(voice.A), _rows(voice.A_damped)
        self.wq[s], self.wv[s] = 0.0, 0.0
        self.wq[s, :, :M], self.wv[s, :, :M] = voice.wq, voice.wv
        self.hp[s], self.has_hp[s] = voice.hp, voice.has_hp
        self.hp_state[s], self.level[s], self.bufs[s] = voice.hp_state, voice.level, voice.buf
        self.lin_frames[s] = 0
        voice.bank_slot = s
        self._voices[s] = voice
        self._point(s, voice)

    def detach(self, voice: Voice) -> None:
        """Give the slot back (the voice keeps copies of its state)."""
        s = voice.bank_slot
        M = len(voice.omega)
        voice.qm, voice.vm = self.q[s, :M].copy(), self.v[s, :M].copy()
        voice.hp_state, voice.level, voice.buf = self.hp_state[s].copy(), self.level[s].copy(), self.bufs[s].copy()
        del self._voices[s]
        self._free_slots.append(s)
        voice.bank_slot = None

    # ----------------------------------------------------------- membership
    def enter(self, voice: Voice) -> None:
        """Copy the voice's Python-side state of its linear phase in (it is linear now)."""
        s = voice.bank_slot
        self.damper_wait[s] = -1 if voice.damper_frames is None else voice.damper_frames
        self.released[s] = voice.released
        if voice.damper_frames is not None:
            self.A[s, 2, :, : self.n_modes[s]] = _rows(voice.A_mixed)
        self.gain[s] = voice.gain, voice.gain_step, voice.gain_target
        self.freed[s] = 0
        M = self.n_modes[s]
        self.active[s, :M], self.n_active[s] = np.arange(M), M  # every mode until the next check

    def leave(self, voice: Voice) -> None:
        """Copy the bank's running state back into the voice (it leaves its linear phase)."""
        s = voice.bank_slot
        w = int(self.damper_wait[s])
        voice.damper_frames = None if w < 0 else w
        voice.gain = float(self.gain[s, 0])
        voice.energy = float(self.level[s, 2])
        voice.frames_alive[LINEAR] += int(self.lin_frames[s])
        self.lin_frames[s] = 0
        self.freed[s] = 0

    def energy(self, voice: Voice) -> float:
        """The voice's modal energy: the bank's (at its last check) while linear."""
        return float(self.level[voice.bank_slot, 2]) if voice.mode == LINEAR and not voice.carried else voice.energy

    def linear_frames(self, voice: Voice) -> int:
        """Linear frames counted in the bank and not yet handed back to the voice."""
        return int(self.lin_frames[voice.bank_slot])

    def set_members(self, linear: list[Voice], sounding: list[Voice]) -> None:
        """The voices the bank steps and the voices mixed, in that order (note order)."""
        for a, voice in enumerate(linear):
            self.slots[a] = voice.bank_slot
        for a, voice in enumerate(sounding):
            self.order[a] = voice.bank_slot
        self.n_linear, self.n_order = len(linear), len(sounding)

    def reset(self) -> None:
        self.lin_frames[:] = 0
        self.freed[:] = 0
        self.n_linear = self.n_order = 0

    # ------------------------------------------------------------- process
    def advance(self, n: int, frame0: int, check_every: int) -> int:
        """Step the linear members ``n`` frames into their buffers; how many fell free."""
        if n and self.n_linear == 0:  # (a carried or nonlinear voice alone: no call; n = 0 compiles it)
            return 0
        return linear_bank_advance(self.slots, self.n_linear, n, frame0, check_every, self.n_modes, self.active,
                                   self.n_active, self.q, self.v,
                                   self.A, self.wq, self.wv, self.omega2, self.hp, self.has_hp, self.hp_state,
                                   self.level, self.damper_wait, self.released, self.gain, self.lin_frames,
                                   self.freed, self.bufs, self.Q, self.V, self.Y)  # fmt: skip

    def mix(self, n: int, out: np.ndarray) -> None:
        """``out[:n]``: every sounding voice's buffer summed in note order."""
        mix_in_order(self.bufs, self.order, self.n_order, n, out)

    def freed_voices(self) -> list[Voice]:
        """The members the last :meth:`advance` freed (their flags cleared)."""
        gone = [self._voices[int(s)] for s in self.slots[: self.n_linear] if self.freed[s]]
        for voice in gone:
            self.freed[voice.bank_slot] = 0
        return gone
