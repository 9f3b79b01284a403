"""A :class:`~reissner_audio.Synth`'s load map: which excitations load the beam (the
scene's, then the live strikes), one signal row each, and the sparse map the scheme
reads (a mixin of :class:`~reissner_audio.engine.synth.Synth`).
"""
from __future__ import annotations

import dataclasses

import numpy as np

from ..audio.excitation import Force
from .rigid import excitation_load_map


class LoadMapping:
    """The load map of a Synth's scene and live strikes (mixed into the Synth)."""

    def _build_loads(self) -> None:
        """One signal channel per load excitation (scene first, then live events)."""
        beam = self.scene.beam
        self._load_list = list(self.scene.loads) + self._live
        if self._scheme is self._planar_scheme and not all(
            self._scheme.directed_in_plane(e.direction) for e in self._live
        ):  # fmt: skip
            self._leave_plane()
        self._scheme.set_loads(excitation_load_map(beam, self._load_list))
        n_steps = self._chunk_frames * self.oversample
        if getattr(self, "_signals", None) is None or self._signals.shape[0] < max(len(self._load_list), 1):
            self._signals = np.zeros((max(len(self._load_list), 1), n_steps))
        self._live_force_chan = [i for i, e in enumerate(self._load_list) if isinstance(e, Force) and e.live]

    def _start_due(self, t1: float) -> None:
        """Move the waiting strikes that start before ``t1`` into the load map."""
        due = self._pending.pop_due(t1)
        now = self._frames / self.sample_rate_hz
        self._live = [x for x in self._live if x.end_s > now] + due
        self._build_loads()

    def set_excitations(self, excitations) -> None:
        """Replace the running scene's excitations (in its frame, :attr:`scene`; times on
        this synth's clock) and drop the live events: an instrument's note-on
        (:class:`~reissner_audio.Instrument`). Hammers start afresh."""
        self._require_prepared()
        scene = dataclasses.replace(self.scene, excitations=tuple(excitations))  # validates them
        self._to_nonlinear()
        self.scene = scene
        self._live = []
        self._pending.clear()
        self._scheme.set_hammers(self.scene.hammers)
        self._build_loads()
