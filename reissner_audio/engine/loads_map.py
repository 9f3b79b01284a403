"""A :class:`~reissner_audio.Synth`'s load map: which excitations load the beam (the
scene's, then the live strikes), one signal row each, and the sparse map the scheme
reads (a mixin of :class:`~reissner_audio.engine.synth.Synth`).

A map is rebuilt inside ``process()`` when a queued strike comes due; it allocates
nothing there: every excitation's rows (nodes, wrenches) are made at its event
(:meth:`LoadMapping._reserve_loads`, from ``strike()``) and the map is written into
buffers reserved then, the scheme's derived arrays too (``Scheme.reserve_loads``).
"""
from __future__ import annotations

import dataclasses

import numpy as np

from ..audio.excitation import Force, Hammer
from ..model.loads import LoadMap
from .rigid import load_rows
from .scene import Scene


#: The Scene's fields besides its excitations (a planned scene is taken if they are the running scene's).
_BUT_EXCITATIONS = tuple(f.name for f in dataclasses.fields(Scene) if f.name != "excitations")


class LoadMapping:
    """The load map of a Synth's scene and live strikes (mixed into the Synth)."""

    def _new_load_map(self) -> None:
        """Forget the rows and buffers of an earlier :meth:`prepare` (its beam, its chunk)."""
        self._signals = None
        self._rows: dict[int, tuple] = {}  # id(excitation) -> (excitation, nodes, wrenches)
        self._map = LoadMap.empty()  # its arrays: views of the buffers below
        self._map_node, self._map_vec, self._map_chan = np.zeros(0, np.int64), np.zeros((0, 6)), np.zeros(0, np.int64)
        self._strike_rows = 0  # the most rows a live strike has had
        self._scene_rows_of: tuple | None = None  # (scene, rows of its loads): summed once per scene

    def _rows_of(self, e) -> tuple:
        """``(e, nodes, wrenches)`` of ``e``'s load, made once (at its event)."""
        entry = self._rows.get(id(e))
        if entry is None or entry[0] is not e:
            entry = (e, *load_rows(self.scene.beam, e))
            self._rows[id(e)] = entry
        return entry

    def _reserve_loads(self, strikes, n_live: int) -> None:
        """At an event (a live strike, a restored state): the rows of these ``strikes``, the
        load signals for ``n_live`` live strikes (:meth:`_reserve_signals`) and room for the
        largest load map they can make."""
        for e in strikes:
            self._strike_rows = max(self._strike_rows, len(self._rows_of(e)[1]))
        self._reserve_signals(n_live)
        self._reserve_map(self._scene_rows() + (self._signals.shape[0] - len(self.scene.loads)) * self._strike_rows)

    def _scene_rows(self) -> int:
        """The rows of the running scene's loads, summed once per scene (not at every strike)."""
        if self._scene_rows_of is None or self._scene_rows_of[0] is not self.scene:
            self._scene_rows_of = (self.scene, sum(len(self._rows_of(x)[1]) for x in self.scene.loads))
        return self._scene_rows_of[1]

    def _reserve_map(self, rows: int) -> None:
        """Room for a load map of ``rows`` rows, here and in every scheme the run may use."""
        if self._map_node.shape[0] < rows:
            self._map_node, self._map_vec, self._map_chan = np.zeros(rows, np.int64), np.zeros((rows, 6)), np.zeros(rows, np.int64)
        for scheme in (self._scheme, self._planar_scheme, self._scheme_3d):
            if scheme is not None:
                scheme.reserve_loads(rows)

    def _build_loads(self) -> None:
        """One signal channel per load excitation (scene first, then live events), the map
        written into the reserved buffers (grown here only if an event did not reserve)."""
        self._load_list = list(self.scene.loads) + self._live
        if self._scheme is self._planar_scheme and not all(
            self._scheme.directed_in_plane(e.direction) for e in self._live
        ):  # fmt: skip
            self._leave_plane()
        rows = [self._rows_of(e) for e in self._load_list]
        m = sum(len(nodes) for _, nodes, _ in rows)
        if self._map_node.shape[0] < m:
            self._reserve_map(m)
        m = 0
        for i, (_, nodes, vec) in enumerate(rows):
            k = len(nodes)
            self._map_node[m : m + k] = nodes
            self._map_vec[m : m + k] = vec
            self._map_chan[m : m + k] = i
            m += k
        lm = self._map
        lm.node, lm.vec, lm.chan = self._map_node[:m], self._map_vec[:m], self._map_chan[:m]
        self._scheme.set_loads(lm)
        n_steps = self._chunk_frames * self.oversample
        if self._signals is None or self._signals.shape[0] < max(len(self._load_list), 1):
            self._signals = np.zeros((max(len(self._load_list), 1), n_steps))
        self._live_force_chan = [i for i, e in enumerate(self._load_list) if isinstance(e, Force) and e.live]

    def _start_due(self, t1: float) -> None:
        """Move the waiting strikes that start before ``t1`` into the load map, the strikes
        over out of it (inside ``process()``; their rows made at their events)."""
        now = self._frames / self.sample_rate_hz
        for x in self._live:
            if x.end_s <= now:  # over: its rows are no longer needed
                self._rows.pop(id(x), None)
        self._live = [x for x in self._live if x.end_s > now]
        self._join_due(t1)

    def _take_soon(self) -> None:
        """The queued strikes due within a block of now join the load map: what
        ``_set_run_state`` does with a state's live events (a run mapped back in place)."""
        now = self._frames / self.sample_rate_hz
        self._join_due(now + self.max_block / self.sample_rate_hz)  # (_set_run_state's "soon")

    def _join_due(self, t1: float) -> None:
        """The queued strikes that start before ``t1`` join the live ones; the map rebuilt."""
        due = self._pending.pop_due(t1)
        if due:
            self._live = self._live + due
        self._build_loads()

    def _forget_strikes(self) -> None:
        """Drop the queued strikes, and the rows of every strike (the scene's kept)."""
        self._pending.clear()
        scene = [self._rows_of(x) for x in self.scene.loads]
        self._rows.clear()
        for entry in scene:
            self._rows[id(entry[0])] = entry

    def plan_excitations(self, excitations) -> tuple:
        """At an event (an instrument's note-on): the load rows of these excitations, room
        for their load map and signals, and the running scene with them (validated now,
        with the scene it was made from), so that :meth:`set_excitations` given them
        (``planned``) inside ``process()`` makes nothing of their size (the scene's
        validation held 3.7 kB)."""
        self._require_prepared()
        planned = [(e, *load_rows(self.scene.beam, e)) for e in excitations if not isinstance(e, Hammer)]
        if self._signals.shape[0] < len(planned):
            self._signals = np.zeros((len(planned), self._signals.shape[1]))
        self._reserve_map(sum(len(nodes) for _, nodes, _ in planned))
        return planned, (self.scene, dataclasses.replace(self.scene, excitations=tuple(excitations)))

    def set_excitations(self, excitations, planned: tuple | None = None) -> None:
        """Replace the running scene's excitations (in its frame, :attr:`scene`; times on
        this synth's clock) and drop the live events: an instrument's note-on
        (:class:`~reissner_audio.Instrument`). Hammers start afresh. ``planned``: their
        :meth:`plan_excitations`, made at the event (its scene taken if the running scene
        is still the one it was made from)."""
        self._require_prepared()
        rows, (base, made) = planned if planned is not None else ((), (None, None))
        if base is not None and all(getattr(base, f) is getattr(self.scene, f) for f in _BUT_EXCITATIONS):
            scene = made  # (the running scene but its excitations, as when planned)
        else:
            scene = dataclasses.replace(self.scene, excitations=tuple(excitations))  # validates them
        self._to_nonlinear()
        self.scene = scene
        self._live = []
        for entry in rows:
            self._rows[id(entry[0])] = entry
        self._forget_strikes()
        self._scheme.set_hammers(self.scene.hammers)
        self._build_loads()
