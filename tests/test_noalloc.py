"""process() allocates nothing on the paths a user reaches (plugin contract; issues 10, 15).

Measured with tracemalloc: the peak of memory traced *during* one ``process()`` call
above what was traced before it. The bound, :data:`BOUND_BYTES` = 4 KiB per call:
numba's dispatch of a kernel holds ~64 B per array argument while it unboxes them (one
MemInfo each: the intrinsic step's 54 arguments, 3.5 kB), so a plain block peaks at
2.1–2.5 kB on this code; anything that scales with the scene shows above it — one copy
of the decimator's history (> 10 kB), a load map rebuilt (8.6 kB), a free beam's split
of its state (20 kB), one 512-frame mono block (4 kB). CPython 3.11's free list of
20-tuples, which keeps every freed one and never reuses it (cpython#121439: ~200 B a
call of 20 arguments, up to 2000 tuples), is filled first (``_fill_numba_store``), as
``validate/allocation.py`` does (no kernel the package calls from Python takes 20 now).
A prepare()'s 3D warm-up thread is waited for (``_traced.traced_peak``).

The bound is per thread: tracemalloc traces every thread, and two threads' dispatches
may overlap (``test_a_block_on_two_threads_…`` bounds what the second adds).

A path not yet allocation-free is marked ``xfail(strict=True)`` with the figure measured
(none is now): when one is mended, its test passes and must lose its mark
(docs/instrument.md, "What process() allocates").
"""
from __future__ import annotations

import importlib
import inspect
import math
import pkgutil
import tracemalloc

import numpy as np
import pytest

import reissner_audio as ra
from reissner_audio.engine import synth as synth_mod
from reissner_audio.engine._split_kernels import EST_ENERGY, EST_OMEGA_B, spin_shift
from reference_solutions import spin_cents
from _schemes import EXPLICIT
from _traced import traced_peak as _peak

FS = 48_000
BOUND_BYTES = 4096


@pytest.fixture(scope="module", autouse=True)
def traced():
    """Tracing on for the whole module (numba's store, below, is filled once per fixture)."""
    tracemalloc.start()
    try:
        yield
    finally:
        tracemalloc.stop()


def _fill_numba_store(obj, out) -> None:
    """Saturate the store (the 20-tuple free list, module doc): 30 times a strike and 512
    frames, the first cut into single-frame pieces as a hammer's contact cuts them; then
    a reset."""
    for _ in range(30):
        obj.reset()
        if isinstance(obj, ra.Instrument):
            obj.note_on(next(iter(obj._voices))[0], 127)
        else:
            obj.strike(0.1, 1e-3)
        for m in (1,) * 64 + (64, 128, 128, 128):
            obj.process(min(m, out.shape[0]), out=out[:m])
    obj.reset()


def _rested(obj, block: int) -> np.ndarray:
    """Reset ``obj``; an output buffer of ``block`` frames."""
    obj.reset()
    return np.zeros((block, obj.n_channels))


def _filled(obj):
    """``obj`` (prepared) with numba's store filled."""
    _fill_numba_store(obj, np.zeros((obj.max_block, obj.n_channels)))
    return obj


def _worst(obj, sizes, out, events=None) -> tuple[int, int]:
    """The largest peak (bytes) over blocks of these sizes, and at which block;
    ``events[i](obj)`` runs (outside the measurement) before block ``i``."""
    worst = (0, -1)
    for i, m in enumerate(sizes):
        if events and i in events:
            events[i](obj)
        worst = max(worst, (_peak(lambda: obj.process(m, out=out[:m])), i))
    return worst


def test_no_kernel_called_from_python_takes_20_arguments():
    """CPython 3.11 keeps every freed 20-tuple and never reuses one (cpython#121439), so
    a kernel of 20 arguments adds ~200 B to every ``process()`` call that calls it, up to
    2000 tuples (module doc; ``pickup_signals`` did). Helpers, inlined into kernels, make
    no tuple."""
    twenty = []
    for info in pkgutil.walk_packages(ra.__path__, "reissner_audio."):
        if info.name.rsplit(".", 1)[-1].endswith("_kernels"):  # (where the kernels live)
            for name, obj in vars(importlib.import_module(info.name)).items():
                if hasattr(obj, "py_func") and obj.targetoptions.get("inline") != "always":
                    if len(inspect.signature(obj.py_func).parameters) == 20:
                        twenty.append(f"{info.name}.{name}")
    assert len(twenty) == 0, twenty


# ------------------------------------------------------------------------ Synth
@pytest.fixture(scope="module")
def steel():
    """The steel bar (free–free: its rigid field is refreshed in process), planar until
    a live strike leaves the plane."""
    s = ra.Synth.from_preset("steel-bar", {"beam.elements": 12})
    s.prepare(FS, 64)
    return _filled(s)


def test_a_synth_block_of_every_size_allocates_nothing(steel):
    s, out = steel, _rested(steel, 64)
    s.strike(0.1, 1e-3)  # in flight while measured: a load under way, the rigid field tracked frame by frame
    peak, at = _worst(s, list(range(0, 65)) + [64] * 20, out)
    assert peak < BOUND_BYTES, (peak, at)
    assert np.abs(out).max() > 0


def test_the_first_3d_block_after_a_live_strike_leaves_the_plane_allocates_nothing(steel):
    """Its kernels (the step and the momenta of the rigid-field refresh) are compiled in
    prepare: the first 3D block used to load the momenta kernel inside process (11 MB)."""
    s, out = steel, _rested(steel, 64)
    s.strike(0.1, 1e-3, direction=(0.0, 0.6, 0.8))  # an event: it may allocate (and moves the run into 3D)
    assert s.scheme_name == "lgvi"
    peak, at = _worst(s, [64] * 20 + [0, 1, 7], out)
    assert peak < BOUND_BYTES, (peak, at)


def step_switch_peaks(free: bool = False) -> dict[int, int]:
    """``{k: peak}``: the peak (bytes) of the block in which a ``render.step_switch`` run (the
    whirling rod at small amplitude, K = 2; ``free``: the forced-3D steel bar, planned K = 2,
    its energy read and rigid field) drops to one step per sample (k = 1), and of the
    one in which a queued strike takes it back up (k = 2); prepare untraced (10 s traced, 2 s
    not), numba's store not filled (the hand-over's 20-argument node solve makes one 20-tuple
    per node, measured not to show)."""
    from test_free_step_switch import bar
    from test_planner_filtered import quiet

    scene = bar(duration_s=0.15) if free else quiet(ra.load_preset("whirling-rod", {
        "render.duration_s": 0.15, "render.scheme": "lgvi-filtered", "render.oversample": 2}))  # fmt: skip
    s = ra.Synth(scene)
    tracemalloc.stop()
    s.prepare(FS, 256)
    tracemalloc.start()
    sw, out = s._switch, np.zeros((256, s.n_channels))
    peaks = {}
    for _ in range(60):  # (down at about 0.09 s, 17 blocks)
        n = sw.n_switches
        p = _peak(lambda: s.process(256, out=out))
        if sw.n_switches > n:
            peaks[sw.k] = p
            if sw.k == 1:  # an event (it may allocate): due in 600 frames, the run goes up in a block before
                s.strike(0.4, 1e-6, direction=(0.0, 1.0, 0.0), offset_frames=600)
            else:
                break
    return peaks


@pytest.mark.parametrize("free", [False, True])
def test_a_step_switch_down_and_back_up_allocates_nothing(free):
    """A run on ``render.step_switch`` (docs/theory.md §15.13): the block in which it drops to
    one step per sample (the hand-over ``change_step``) and the one in which a queued strike
    takes it back to its K allocate nothing (the hand-over's arrays made at prepare; a switch
    allocated 36 kB, the first one 416 kB); so on a free beam (§15.13, "A free beam")."""
    peaks = step_switch_peaks(free)
    assert sorted(peaks) == [1, 2] and max(peaks.values()) < BOUND_BYTES, peaks


def test_a_queued_strike_that_comes_due_allocates_nothing(steel):
    """Its rows are made at its event and the map written into buffers reserved then
    (engine/loads_map.py; excitation_load_map and the planar scheme's set_loads: 8.6 kB before)."""
    s, out = steel, _rested(steel, 64)
    s.strike(0.1, 1e-3, offset_frames=300)
    peak, at = _worst(s, [64] * 10, out)
    assert peak < BOUND_BYTES, (peak, at)


def test_a_queued_strike_restored_by_set_state_comes_due_allocating_nothing(steel):
    """set_state makes the rows of the strikes it queues (an event), not the block they
    come due in."""
    s, out = steel, _rested(steel, 64)
    s.strike(0.2, 1e-3, width_m=0.05, offset_frames=200)  # (a distributed strike: more rows than a point's)
    state = s.get_state()
    s.reset()
    s.set_state(state)
    peak, at = _worst(s, [64] * 8, out)
    assert peak < BOUND_BYTES, (peak, at)


def test_an_intrinsic_runs_queued_strike_that_comes_due_allocates_nothing():
    """The intrinsic scheme tracks the nodes its loads reach: the union is made into
    buffers by a kernel (``_load_kernels.tracked_union``; ``np.unique``, ``np.setdiff1d``
    and fancy indexing, 4475 B, before). Its plain block peaks at ~3.5 kB (a kernel of
    ~50 arguments: numba's dispatch), so the strike's own share is what is bounded."""
    s = ra.Synth.from_preset("steel-bar", {"beam.elements": 12, "render.scheme": "intrinsic"})
    s.prepare(FS, 64)
    out = _rested(_filled(s), 64)
    plain = max(_peak(lambda: s.process(64, out=out)) for _ in range(3))
    s.strike(0.1, 1e-3, offset_frames=300)
    peak, at = _worst(s, [64] * 10, out)
    assert peak < BOUND_BYTES, (peak, at)
    assert peak - plain < 1024, (peak, plain, at)  # the tracking's share: views and a dict, no array of the scene's size
    assert s._scheme.tracked_nodes.size > 1  # (the strike's nodes joined the tracked ones)


def test_signals_for_queued_strikes_are_reserved_at_the_event():
    """The load signals a queued strike needs are grown when it is queued, never in
    process; however many wait, at most MAX_SOUNDING_EVENTS rows (the sounding cap
    counts strikes within max_block frames of each other as overlapping)."""
    s = ra.Synth.from_preset("steel-bar", {"beam.elements": 6})
    s.prepare(FS, 64)
    rows0 = s._signals.shape[0]
    for i in range(5):
        s.strike(0.1, 1e-4, offset_frames=1000 + 100 * i)
    rows = s._signals.shape[0]
    assert rows >= len(s.scene.loads) + 5 > rows0
    s.process(2000)
    assert s._signals.shape[0] == rows  # nothing grown inside process


def test_the_sounding_cap_bounds_every_load_map(monkeypatch):
    """Strikes that never overlap but fall within one block of each other all join one
    load map: the cap counts them together, so a map never exceeds it."""
    monkeypatch.setattr(synth_mod, "MAX_SOUNDING_EVENTS", 3)
    s = ra.Synth.from_preset("steel-bar", {"beam.elements": 6})
    s.prepare(FS, 256)
    dur = 5e-5  # 2.4 frames: strikes 10 frames apart never overlap
    for k in range(3):
        s.strike(0.1, 1e-4, duration_s=dur, offset_frames=1000 + 10 * k)
    with pytest.raises(ra.ParameterError) as info:
        s.strike(0.1, 1e-4, duration_s=dur, offset_frames=1030)
    assert info.value.field == "strike"
    s.strike(0.1, 1e-4, duration_s=dur, offset_frames=1000 + 30 + 2 * 257)  # a block and more later: fine
    for _ in range(12):
        s.process(256)
        assert len(s._load_list) - len(s.scene.loads) <= 3


def test_many_queued_strikes_cost_nothing_per_block():
    """2000 strikes queued ahead (the cap is 10^5): a block neither walks nor copies the
    queue (a copy of it would be > 16 kB), on a planned run whose hop check asks when the
    loads end (an O(n) list of the queue per hop, before)."""
    s = ra.Synth.from_preset("steel-bar", {"beam.elements": 6, "render.model": "auto"})
    s.prepare(FS, 64)
    out = _rested(_filled(s), 64)
    for i in range(2_000):
        s.strike(0.1, 1e-5, offset_frames=48_000 + 20 * i)
    peak, at = _worst(s, [64] * 40, out)
    assert len(s._pending) == 2_000
    assert peak < BOUND_BYTES, (peak, at)


# ------------------------------------------------------------------- Instrument
@pytest.fixture(scope="module")
def glock():
    """A free beam (its voices split the rigid motion off at every hop check)."""
    inst = ra.Instrument.from_preset("glockenspiel-bar", {"beam.elements": 10}, voices=2, threads=1)
    inst.prepare(FS, 128)
    inst.preload([81, 83, 85])
    return _filled(inst)


def test_a_free_beams_hop_check_allocates_nothing(glock):
    """While a glockenspiel note is nonlinear, every 128 frames its voice estimates its
    shift from the state split in place (_split_kernels; 21 kB and an einsum before)."""
    inst, out = glock, _rested(glock, 128)
    inst.note_on(81, 127)
    inst.process(1, out=out)  # the note-on itself (applied inside process: see below)
    v = inst.voice(81)
    assert v.mode == "nonlinear"
    worst = 0
    for _ in range(3):  # hop checks while it stays nonlinear (still loud)
        worst = max(worst, _peak(lambda: inst.process(127 if inst.frames_done % 128 else 128, out=out)))
        assert v.mode == "nonlinear"
    assert worst < BOUND_BYTES, worst


def test_the_in_place_split_is_the_split(glock):
    """The hop check's estimate equals RigidFrame.split (the hand-off's) to round-off:
    modal state, rigid energy, body angular velocity and the spin shift."""
    inst = glock
    inst.reset()
    inst.note_on(81, 127)
    inst.process(40)
    v = inst.voice(81)
    sp = v.frame.split(*v._scheme_now())
    qm, vm = v._split_now()
    q_ref, v_ref = v.m_phi.T @ sp.delta.ravel(), v.m_phi.T @ sp.ddelta.ravel()
    q_ref[~v.elastic] = v_ref[~v.elastic] = 0.0
    assert np.abs(qm - q_ref).max() <= 1e-12 * np.abs(q_ref).max()
    assert np.abs(vm - v_ref).max() <= 1e-12 * np.abs(v_ref).max()
    assert v._est[EST_ENERGY] == pytest.approx(sp.energy_j, rel=1e-12)
    w_b = sp.R.T @ sp.omega
    assert np.linalg.norm(w_b) > 0  # the preset's strike turns it
    assert np.allclose(v._est[EST_OMEGA_B:], w_b, rtol=1e-12, atol=1e-12 * np.linalg.norm(w_b))
    rel = spin_shift(v._est[EST_OMEGA_B:], v._coriolis_el, v._w2_el, v._G_el)
    assert 1200 * math.log2(1 + rel) == pytest.approx(spin_cents(sp, v.omega[v.elastic], v._coriolis_el), rel=1e-10)


def test_linear_voices_and_their_events_allocate_nothing(glock):
    """Linear (banked) voices, note-off (the damper), the pedal, all-notes-off and blocks
    of every size, events applied inside process."""
    inst, out = glock, _rested(glock, 128)
    for n in (81, 83):
        inst.note_on(n, 90)
    for _ in range(60):
        inst.process(128, out=out)
    assert all(inst.voice(n).mode == "linear" for n in (81, 83))
    events = {
        2: lambda i: i.note_off(81, offset_frames=5),
        4: lambda i: i.sustain(True, offset_frames=1),
        5: lambda i: i.note_off(83, offset_frames=9),
        7: lambda i: i.sustain(False, offset_frames=100),
        9: lambda i: i.all_notes_off(offset_frames=3),
    }
    peak, at = _worst(inst, [128] * 12 + list(range(0, 129, 3)), out, events)
    assert peak < BOUND_BYTES, (peak, at)


def test_a_note_on_allocates_nothing(glock):
    """Applied inside process: its excitations and load rows are made at note_on(), the
    scheme's rest state at build (its reset recomputed the rest configuration: 7.9 kB)."""
    inst, out = glock, _rested(glock, 128)
    inst.note_on(85, 100)
    assert _peak(lambda: inst.process(128, out=out)) < BOUND_BYTES


def test_a_block_on_two_threads_allocates_no_more_than_the_workers_own_share(glock, monkeypatch):
    """Two voices advanced on two threads at once (the caller's and a worker,
    engine/voice_workers.py): tracemalloc traces both threads, so a block's peak may add
    the worker's own transient peak — numba's dispatch of its kernel (typing and boxing
    ~30 arguments, 1.3–2 kB) and a few views — to the caller's: 4.3–5.3 kB in all for
    three glockenspiel voices (benchmarks/noalloc_figures.py). Bounded by what the same
    blocks peak at on one thread plus the largest peak of one of the worker's calls,
    measured alone; anything of the scene's size (a state copy, > 10 kB) would show above."""
    from reissner_audio.engine.voice import Voice
    from reissner_audio.engine.voice_workers import VoiceWorkers

    inst = glock

    def blocks(measure: bool) -> int:
        out = _rested(inst, 128)
        for n in (81, 83):
            inst.note_on(n, 127)
        inst.process(1, out=out)
        peak = 0
        for _ in range(12):  # (83 hands off to a linear voice carrying its turn: it steps itself, as a nonlinear one)
            assert len(inst._heavy) == 2  # both stepped in parallel
            m = 127 if inst.frames_done % 128 else 128
            if measure:
                peak = max(peak, _peak(lambda: inst.process(m, out=out)))
            else:
                inst.process(m, out=out)
        return peak

    one = blocks(True)
    worker = inst.voice(83)  # (voice 1 of 2: the worker's, engine/voice_workers.py)
    share, process = [0], Voice.process

    def measured(v, n, f0):
        if v is not worker:
            return process(v, n, f0)
        got = [None]

        def call():
            got[0] = process(v, n, f0)

        share[0] = max(share[0], _peak(call))
        return got[0]

    with monkeypatch.context() as mp:
        mp.setattr(Voice, "process", measured)
        blocks(False)
    inst._pool, inst.threads = VoiceWorkers(2), 2
    try:
        out = np.zeros((128, inst.n_channels))
        for _ in range(10):  # numba's store filled by the worker's calls too (_fill_numba_store, two voices)
            inst.reset()
            for n in (81, 83):
                inst.note_on(n, 127)
            for m in (1,) * 32 + (64, 128, 128):
                inst.process(m, out=out[:m])
        two = blocks(True)
    finally:
        inst.close()
        inst.threads = 1
    assert one < BOUND_BYTES, one
    assert 0 < share[0] < BOUND_BYTES, share
    assert two <= one + share[0], (two, one, share)


@pytest.fixture(scope="module")
def strip():
    """A held beam: its voices glide (KC) on their way to the linear model (on the explicit
    schemes: a voice on lgvi-planar-filtered has no KC phase, docs/theory.md §15.10)."""
    from reissner_audio.engine import instrument as instrument_mod

    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(instrument_mod, "LEAPFROG_SCHEMES", EXPLICIT)
        inst = ra.Instrument.from_preset("pinned-strip", {"beam.elements": 16}, voices=1, threads=1)
        inst.prepare(FS, 128)
        inst.preload([50])
    return _filled(inst)


def test_a_held_beams_hand_offs_allocate_nothing(strip):
    """Nonlinear → KC → linear → free, the damper acting on the way: the hand-off reads
    the scheme in place and steps the modal state by transitions made at build (it
    copied the synth's state twice and made them anew: 40 kB)."""
    inst, out = strip, _rested(strip, 128)
    inst.note_on(50, 30)
    inst.process(1, out=out)  # the note-on
    v, seen, worst = inst.voice(50), [], (0, "")
    for i in range(3000):
        if i == 100:
            inst.note_off(50)
        mode = v.mode
        worst = max(worst, (_peak(lambda: inst.process(128, out=out)), f"{mode} -> {v.mode}"))
        if v.mode != mode:
            seen.append(v.mode)
        if v.mode == "free":
            break
    assert seen == ["kc", "linear", "free"], seen
    assert worst[0] < BOUND_BYTES, worst


def test_a_free_beams_hand_off_allocates_nothing(glock):
    """Its exact split made in scratch from build (RigidFrame.split(into=), its rows by
    kernels of NumPy's operations; 11.2 kB before), the linear voice's state bit for bit."""
    inst, out = glock, _rested(glock, 128)
    inst.note_on(83, 100)
    inst.process(1, out=out)  # the note-on
    v, worst = inst.voice(83), 0
    assert v.mode == "nonlinear"
    for _ in range(40):
        worst = max(worst, _peak(lambda: inst.process(128, out=out)))
    assert v.mode == "linear"
    assert worst < BOUND_BYTES, worst


def test_a_re_strike_of_a_nonlinear_voice_allocates_nothing(strip):
    """Its own state goes on, its clock restarted (it was copied and restored)."""
    inst, out = strip, _rested(strip, 128)
    inst.note_on(50, 30)
    inst.process(128, out=out)
    assert inst.voice(50).mode == "nonlinear"
    inst.note_on(50, 30)
    assert _peak(lambda: inst.process(128, out=out)) < BOUND_BYTES


def test_a_re_strike_of_a_linear_voice_allocates_nothing(strip):
    """Its state mapped back into the synth's arrays (Voice._restart_in_place; it copied
    the synth's state twice and made the exp map with NumPy temporaries: 37 kB)."""
    inst, out = strip, _rested(strip, 128)
    inst.note_on(50, 30)
    v = inst.voice(50)
    while v.mode != "linear":
        inst.process(128, out=out)
    inst.note_on(50, 30)
    assert _peak(lambda: inst.process(128, out=out)) < BOUND_BYTES


def _re_strike_peak(inst, note: int, velocity: int, until: str, blocks: int, again: int | None = None) -> tuple[int, bool]:
    """The peak of the block a re-strike of ``note`` (at ``again``, default ``velocity``) comes
    due in, its voice first run (at most ``blocks`` blocks of 128 frames) until it is ``until``
    (and whether it then carried a rigid motion); it goes on nonlinear."""
    out = _rested(inst, 128)
    inst.note_on(note, velocity)
    v = inst.voice(note)
    for _ in range(blocks):
        if v.mode == until:
            break
        inst.process(128, out=out)
    assert v.mode == until
    carried = v.carried
    inst.note_on(note, velocity if again is None else again)
    peak = _peak(lambda: inst.process(128, out=out))
    assert inst.voice(note).mode == "nonlinear"
    return peak, carried


def test_a_re_strike_of_a_kc_voice_allocates_nothing(strip):
    """A held beam's voice gliding on its tension modulation (KC), struck again: its
    state mapped back onto the nonlinear scheme in place (37.8 kB before: the general path)."""
    peak, _ = _re_strike_peak(strip, 50, 30, "kc", 200)
    assert peak < BOUND_BYTES, peak


def test_a_re_strike_of_a_carried_linear_voice_allocates_nothing(glock):
    """A free beam's linear voice carrying its turn (docs/theory.md §10.5), struck again
    (20.8 kB before)."""
    peak, carried = _re_strike_peak(glock, 83, 100, "linear", 60)
    assert carried
    assert peak < BOUND_BYTES, peak


def test_a_louder_re_strike_handed_to_the_finer_step_allocates_nothing():
    """A KC voice of the strip (K = 2) re-struck louder (K = 3, ``common_latency``): mapped back,
    its state handed over (``schemes.substeps.change_step`` with its scratch), the decimator's
    history resampled, the finer voice struck, inside ``process()`` (engine/restrike.py)."""
    inst = ra.Instrument.from_preset("pinned-strip", {"beam.elements": 16, "beam.loss.t60_low_s": 0.4,
                                                      "beam.loss.t60_high_s": 0.3}, voices=2, threads=1, common_latency=True)  # fmt: skip
    inst.prepare(FS, 128)
    inst.preload([62], [1, 127])
    _filled(inst)
    worst = 0
    for _ in range(3):
        peak, _ = _re_strike_peak(inst, 62, 1, "kc", 40, again=127)
        assert not inst.voice(62, 1).sounding and inst.voice(62, 127).mode == "nonlinear"
        worst = max(worst, peak)
    assert worst < BOUND_BYTES, worst


@pytest.fixture(scope="module")
def modal_strip():
    """A held beam on the ``modal`` scheme (its nonlinear run is modal already)."""
    inst = ra.Instrument.from_preset("pinned-strip", MODAL_STRIP, voices=1, threads=1)
    inst.prepare(FS, 128)
    inst.preload([50])
    return _filled(inst)


#: The pinned strip on the modal scheme.
MODAL_STRIP = {"beam.elements": 16, "render.model": "linear", "render.scheme": "modal"}


def test_a_re_strike_of_a_linear_voice_on_the_modal_scheme_allocates_nothing(modal_strip):
    """Its modal state written back into the scheme's (``Voice._restart_in_place``; it
    copied the synth's state twice, ``_nonlinear_state`` and ``_set_run_state``, and the
    modal scheme recomputed its transitions at ``set_extra_drag(0)``: 14.6 kB)."""
    peak, _ = _re_strike_peak(modal_strip, 50, 30, "linear", 2000)  # (~500 blocks)
    assert modal_strip.voice(50).synth.scheme_name == "modal"
    assert peak < BOUND_BYTES, peak


def test_the_in_place_re_strike_is_the_general_one_bit_for_bit(monkeypatch):
    """The allocation-free re-strike renders exactly what the general map back
    (``_run_state`` or ``_nonlinear_state``, then ``_set_run_state``) renders: of a linear
    voice on two held beams, on the modal scheme, on a free beam carrying its turn
    (docs/theory.md §10.5), of a KC voice (§10.6; on lgvi-planar: a voice on the filtered
    scheme has no KC phase), of a nonlinear one on a held and a free beam."""
    from reissner_audio.engine import instrument as instrument_mod
    from reissner_audio.engine.voice import Voice

    taken = []
    in_place = Voice._restart_in_place
    monkeypatch.setattr(Voice, "_restart_in_place", lambda v: (taken.append(v), in_place(v)))
    for preset, over, note, until, hold in (("pinned-strip", {"beam.elements": 12}, 50, "linear", 3000),
                                            ("steel-string", {"beam.elements": 12}, 45, "linear", 3000),
                                            ("pinned-strip", MODAL_STRIP, 50, "linear", 3000),
                                            ("glockenspiel-bar", {"beam.elements": 8}, 81, "linear", 3000),
                                            ("pinned-strip", {"beam.elements": 12}, 50, "kc", 3000),
                                            ("pinned-strip", {"beam.elements": 12}, 50, "nonlinear", 3),
                                            ("glockenspiel-bar", {"beam.elements": 8}, 81, "nonlinear", 3)):  # fmt: skip
        runs = []
        for general in (False, True):
            with pytest.MonkeyPatch.context() as mp:
                if until == "kc":
                    mp.setattr(instrument_mod, "LEAPFROG_SCHEMES", EXPLICIT)
                # one voice per note (no velocity classes): the re-strike at 90 goes to the voice struck at 40
                inst = ra.Instrument.from_preset(preset, {**over, "instrument.velocity_class_db": 0.0}, voices=1, threads=1)
                inst.prepare(FS, 128)
            v = inst.voice(note)
            if general:
                monkeypatch.setattr(v, "_restarts_in_place", lambda: False)
            inst.note_on(note, 40)
            out = [inst.process(128).copy()]
            while len(out) < hold and (v.mode != until or until == "nonlinear"):  # (a nonlinear voice: `hold` blocks)
                out.append(inst.process(128).copy())
            assert v.mode == until, (preset, until)
            assert v.carried == (preset == "glockenspiel-bar" and until == "linear")
            inst.note_on(note, 90, offset_frames=17)
            out += [inst.process(128).copy() for _ in range(20)]
            runs.append(np.concatenate(out))
        assert len(taken) == 1, (preset, until)
        taken.clear()
        assert np.abs(runs[0]).max() > 0
        assert np.array_equal(runs[0], runs[1]), (preset, until)


def test_the_compose_kernel_is_numpys_compose_bit_for_bit():
    """``cay_compose_rows`` (the in-place re-strike's exp map) against ``carried.compose``
    on random rest frames and perturbations of every scale, and the kernels a free beam's
    hand-off splits its state with against their NumPy spellings: the same bits."""
    from reissner_audio.engine._voice_kernels import cay_compose_rows
    from reissner_audio.engine.carried import compose, cross, qmul, quat_matrices

    rng = np.random.default_rng(7)
    n = 9
    for trial in range(200):
        q0 = rng.normal(size=(n, 4))
        q0 /= np.linalg.norm(q0, axis=1, keepdims=True)
        r0, R0 = rng.normal(size=(n, 3)), rng.normal(size=(n, 3, 3))
        delta = rng.normal(size=(n, 6)) * 10.0 ** rng.uniform(-8, 0)
        qe, re, _ = compose(q0, r0, R0, delta, np.zeros((n, 6)))
        planar = trial % 2 == 1
        if planar:  # as Voice._configuration makes a planar state exactly planar
            qe[:, 1:3] = 0.0
            qe /= np.linalg.norm(qe, axis=1, keepdims=True)
            re[:, 2] = 0.0
        q, r = np.empty((n, 4)), np.empty((n, 3))
        cay_compose_rows(q0, r0, R0, delta, planar, q, r)
        assert np.array_equal(q, qe) and np.array_equal(r, re), trial
        # the free beam's split in place (RigidFrame.split into its scratch): its rows' kernels
        a = q0[:1] if planar else q0[::-1].copy()
        assert np.array_equal(qmul(a, q, np.empty((n, 4))), qmul(a, q)), trial
        assert np.array_equal(quat_matrices(q, np.empty((n, 3, 3))), quat_matrices(q)), trial
        assert np.array_equal(cross(r0[0], r, np.empty((n, 3))), cross(r0[0], r)), trial
        assert np.array_equal(cross(r0, r, np.empty((n, 3))), cross(r0, r)), trial


#: A dead glockenspiel bar struck hard (tests/test_synth_auto.py): planned nonlinear, handed to its linear model early.
LOUD_DEAD_BAR = {"render.model": "auto", "render.normalize": "none", "excitation[0].speed_m_s": 100.0,
                 "excitation[0].position_m": 0.1, "beam.loss.t60_low_s": 0.05, "beam.loss.t60_high_s": 0.03}  # fmt: skip


def test_an_auto_synths_queued_strike_maps_its_linear_run_back_allocating_nothing(monkeypatch):
    """A queued strike coming due on an auto run handed to its linear model maps it back
    in place (``Voice._restart_in_place`` at the run's own frame, ``Synth._take_soon``):
    no allocation, and the same bits as the general map back (``_nonlinear_state``,
    ``_set_run_state``)."""
    runs = []
    for general in (False, True):
        s = ra.Synth(ra.load_preset("glockenspiel-bar", LOUD_DEAD_BAR))
        s.prepare(FS, 256)
        if general:
            monkeypatch.setattr(s._voice, "_restarts_in_place", lambda: False)
        out = np.zeros((12_000, s.n_channels))
        for k in range(0, 6_000, 250):
            s.process(250, out=out[k : k + 250])
        assert s.model_now == "linear"
        s.strike(0.15, 0.01, offset_frames=3_000)
        worst = 0
        for k in range(6_000, 12_000, 250):
            worst = max(worst, _peak(lambda: s.process(250, out=out[k : k + 250])))
        assert s.voice_time_s()["nonlinear"] * FS > 1_000  # it went back
        runs.append((out, worst))
    assert np.array_equal(runs[0][0], runs[1][0])
    assert runs[0][1] < BOUND_BYTES < runs[1][1], (runs[0][1], runs[1][1])
