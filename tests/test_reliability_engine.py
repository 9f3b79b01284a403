"""Reliability of the engine (issue 14, items 1, 4, 5, 6, 11): bounded cost for every
accepted mesh, refused calls that change nothing, one Synth per thread, live events and
input files whose cost does not grow with what is queued or stored."""
from __future__ import annotations

import math
import threading
import tracemalloc

import numpy as np
import pytest
import scipy.linalg
import soundfile as sf

import reissner_audio as ra
import reissner_audio.model.linear as linear
from reissner_audio.engine import synth as synth_mod
from reissner_audio.engine.synth import ConcurrentUseError
from reissner_audio.model.beam import MAX_ELEMENTS, rest_configuration
from reissner_audio.model.lie import cay_s, qmul_s, qrot_s
from reissner_audio.model._discrete import element_forces
from reissner_audio.schemes.planar import IN_PLANE

STEEL = ra.Material.steel()
SOFT = ra.Material(1200.0, 5e6, 0.45)

# ------------------------------------------------------------------ 1. the linear model
BEAMS = {
    "circle free-free": dict(section=ra.Section.circle(0.005)),
    "rectangle clamped-free exp": dict(section=ra.Section.rectangle(0.02, 0.003), boundary=ra.Boundary("clamped", "free"),
                                       strain_map="exp"),
    "tube pinned-pinned curved": dict(section=ra.Section.tube(0.01, 0.008), boundary=ra.Boundary("pinned", "pinned"),
                                      curvature_per_m=(0.3, 0.2, 1.0)),
    "soft pinned-clamped in-plane curve": dict(section=ra.Section.circle(0.004), material=SOFT,
                                               boundary=ra.Boundary("pinned", "clamped"), curvature_per_m=(0.0, 0.0, 2.0)),
    "string under tension": dict(section=ra.Section.circle(0.0005), boundary=ra.Boundary("pinned", "pinned", tension_n=600.0)),
}


def beam_of(case: str, n: int) -> ra.Beam:
    kw = dict(BEAMS[case])
    return ra.Beam(0.5, kw.pop("section"), kw.pop("material", STEEL), elements=n, **kw)


def stiffness_by_definition(beam: ra.Beam) -> np.ndarray:
    """K = −∂F/∂δ, one node and one direction at a time (central differences with a
    Richardson step), symmetrised: the definition of docs/theory.md §5, written here."""
    q0, r0 = rest_configuration(beam)
    n, h = beam.nodes, beam.spacing_m
    hw = h * beam.node_weights
    out = np.empty((n, 6))
    K = np.zeros((6 * n, 6 * n))
    scale = np.array([1.0, 1.0, 1.0, h, h, h])

    def forces(node, x):
        q, r = q0.copy(), r0.copy()
        t = cay_s(*x)
        q[node] = qmul_s(*q0[node], *t[:4])
        r[node] = r0[node] + np.array(qrot_s(*q0[node], *t[4:]))
        element_forces(q, r, h, 1.0 / hw, beam.stiffness, beam.stress_free_strain, beam.strain_map_code, out)
        return (out * hw[:, None]).ravel()

    for node in range(n):
        rows = slice(6 * max(node - 1, 0), 6 * min(node + 1, n - 1) + 6)
        for k in range(6):
            d = np.zeros(6)
            d[k] = 1e-4 * scale[k]
            c1 = (forces(node, d) - forces(node, -d)) / (2 * d[k])
            c2 = (forces(node, d / 2) - forces(node, -d / 2)) / d[k]
            K[rows, 6 * node + k] = -((4 * c2 - c1) / 3)[rows]
    return 0.5 * (K + K.T)


@pytest.mark.parametrize("case", list(BEAMS))
def test_banded_stiffness_is_the_definition_bit_for_bit(case):
    """Perturbing every third node at once gives the very numbers of one node at a time."""
    beam = beam_of(case, 7)
    K = ra.LinearModel(beam).stiffness_matrix
    ref = stiffness_by_definition(beam)
    assert K.tobytes() == ref.tobytes()  # −0.0 included: LAPACK's sign choices see it


@pytest.mark.parametrize("components", [None, tuple(IN_PLANE)])
@pytest.mark.parametrize("case", list(BEAMS))
@pytest.mark.parametrize("n", [3, 24])
def test_certified_omega_max_is_never_below_the_dense_one(case, n, components):
    """The stable step's ω_max by banded-Cholesky bisection: at or above the largest
    eigenvalue of the dense generalised problem, and within 1e-10 of it."""
    lm = ra.LinearModel(beam_of(case, n))
    dofs, K, M = lm._restricted(components)
    lam_dense = scipy.linalg.eigh(K.toarray(), M.toarray(), eigvals_only=True)[-1]
    lam = linear.certified_lambda_max(K, M)
    assert lam >= lam_dense
    assert lam <= lam_dense * (1 + 1e-10)


@pytest.mark.parametrize("case", ["rectangle clamped-free exp", "tube pinned-pinned curved", "circle free-free"])
def test_sparse_band_modes_agree_with_the_dense_ones(case, monkeypatch):
    """The sparse path (inertia count + shift-invert Lanczos) against the full dense
    decomposition: the same modes below the band, their ω² within 1e-12 ω_max² (the
    dense solve's own backward error is ~1e-16 ω_max², so its lowest modes carry
    ~ε ω_max²/ω² relative: up to 2e-9 here), the same (M-normalised) subspace; ω_max
    certified; the static compliance to 1e-10."""
    beam = beam_of(case, 40)
    dense = ra.LinearModel(beam)
    w_all = dense.angular_frequencies
    i = 25 + int(np.argmax(np.diff(w_all[25:36])))  # a clear gap (not inside a degenerate pair)
    band = 0.5 * (w_all[i] + w_all[i + 1])
    w_d, V_d = dense.modes(band)
    load = np.random.default_rng(3).normal(size=6 * beam.nodes)
    el = w_all > 1e-6 * w_all[-1]
    proj = dense.mode_shapes.T @ load
    compliance_dense = float(np.sum(proj[el] ** 2 / w_all[el] ** 2))
    monkeypatch.setattr(linear, "DENSE_MAX_ELEMENTS", 8)
    sparse = ra.LinearModel(beam)
    assert not sparse.dense
    w_s, V_s = sparse.modes(band)
    assert len(w_s) == len(w_d) == i + 1
    el = w_d > 1e-6 * w_all[-1]
    assert np.abs(w_s**2 - w_d**2).max() < 1e-12 * w_all[-1] ** 2
    top = w_d > 0.1 * band
    assert np.all(np.abs(w_s[top] / w_d[top] - 1) < 1e-10)
    assert np.all(w_s[~el] < 1e-6 * w_all[-1])
    # same subspace: the M-projection of the sparse shapes onto the dense ones keeps them
    M = dense.mass_sparse
    P = V_d.T @ (M @ V_s)
    assert np.abs(np.linalg.svd(P, compute_uv=False) - 1).max() < 1e-8
    assert w_all[-1] <= sparse.omega_max <= w_all[-1] * (1 + 1e-10)
    with pytest.raises(ra.ParameterError) as info:
        sparse.frequencies_hz  # all 6(N+1) modes: the dense path only
    assert info.value.field == "beam.elements"
    if case != "circle free-free":  # (held: a compliance)
        assert sparse.elastic_compliance(load) == pytest.approx(compliance_dense, rel=1e-10)


def test_a_large_mesh_prepares_without_a_dense_matrix(monkeypatch):
    """N = 2000 (9 GB and 2 minutes before): ``info``'s figures and a scene's step come
    from banded and sparse solves; no dense eigen-solve runs and the peak memory stays a
    small fraction of one dense (6N)² matrix (1.15 GB)."""
    from reissner_audio.cli.main import scene_info

    f_n32 = ra.linear_model(ra.load_preset("steel-bar").beam).modes_of("bend3")[:3]

    def no_dense(*a, **k):
        raise AssertionError("a dense eigen-solve at N = 2000")

    monkeypatch.setattr(scipy.linalg, "eigh", no_dense)
    tracemalloc.start()
    try:
        scene = ra.load_preset("steel-bar", {"beam.elements": 2000, "render.duration_s": 0.01})
        info = scene_info(scene)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    n = 6 * 2001
    assert peak < 0.1 * n * n * 8, peak
    bend = info["linear_partials_hz"]["bending (y)"]
    assert np.allclose(bend[:3], f_n32, rtol=2e-3)  # the same bar, a finer mesh
    assert info["omega_max_rad_s"] > 0 and info["oversample"] > 1


@pytest.mark.parametrize("how", ["beam", "preset"])
def test_elements_beyond_the_limit_are_refused_naming_the_field(how):
    with pytest.raises(ra.ParameterError) as info:
        if how == "beam":
            ra.Beam(0.5, ra.Section.circle(0.005), STEEL, elements=MAX_ELEMENTS + 1)
        else:
            ra.load_preset("steel-bar", {"beam.elements": MAX_ELEMENTS + 1})
    assert info.value.field == "beam.elements"
    assert str(MAX_ELEMENTS) in str(info.value)
    ra.Beam(0.5, ra.Section.circle(0.005), STEEL, elements=MAX_ELEMENTS)  # the limit itself is accepted


# ------------------------------------------------------- 4. refused calls change nothing
@pytest.fixture(scope="module")
def synth():
    s = ra.Synth.from_preset("steel-bar", {"beam.elements": 8, "render.duration_s": 0.2})
    s.prepare(48_000, 128)
    s.process(300)
    return s


def same(a, b) -> bool:
    """Bit-for-bit equality of nested states (arrays by bytes and dtype)."""
    if isinstance(a, dict):
        return isinstance(b, dict) and a.keys() == b.keys() and all(same(a[k], b[k]) for k in a)
    if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        a, b = np.asarray(a), np.asarray(b)
        return a.dtype == b.dtype and a.shape == b.shape and a.tobytes() == b.tobytes()
    return a == b


def mutated(state: dict, path: str, value) -> dict:
    """A deep-enough copy of a Synth state with one entry replaced (``"del"``: removed)."""
    out = {k: (dict(v) if isinstance(v, dict) else v) for k, v in state.items()}
    keys = path.split(".")
    target = out
    for k in keys[:-1]:
        target = target[k]
    if isinstance(value, str) and value == "del":
        del target[keys[-1]]
    else:
        target[keys[-1]] = value(target[keys[-1]]) if callable(value) else value
    return out


ro = np.zeros((64, 2))
ro.setflags(write=False)
BAD_CALLS = {
    # process(): the output buffer and the frame count
    "out float32": (lambda s, st: s.process(64, out=np.zeros((64, 2), np.float32)), "out"),
    "out int": (lambda s, st: s.process(64, out=np.zeros((64, 2), np.int64)), "out"),
    "out read-only": (lambda s, st: s.process(64, out=ro), "out"),
    "out object": (lambda s, st: s.process(64, out=np.zeros((64, 2), object)), "out"),
    "out list": (lambda s, st: s.process(64, out=[[0.0, 0.0]] * 64), "out"),
    "out Fortran order": (lambda s, st: s.process(64, out=np.zeros((64, 2), order="F")), "out"),
    "out three channels": (lambda s, st: s.process(64, out=np.zeros((64, 3))), "out"),
    "out too short": (lambda s, st: s.process(64, out=np.zeros((63, 2))), "out"),
    "frames -5": (lambda s, st: s.process(-5), "n_frames"),
    "frames 2.5": (lambda s, st: s.process(2.5), "n_frames"),
    "frames True": (lambda s, st: s.process(True), "n_frames"),
    "force without a force input": (lambda s, st: s.process(4, force=np.ones(4)), "force"),
    # strike()
    "strike off the beam": (lambda s, st: s.strike(0.7, 1e-3), "strike.position_m"),
    "strike offset -1": (lambda s, st: s.strike(0.1, 1e-3, offset_frames=-1), "offset_frames"),
    "strike impulse nan": (lambda s, st: s.strike(0.1, math.nan), "strike.impulse_ns"),
    # set_state(): every key checked before anything is restored
    "state not a dict": (lambda s, st: s.set_state([1, 2]), "state"),
    "state key missing": (lambda s, st: s.set_state(mutated(st, "frames", "del")), "state.frames"),
    "state unknown key": (lambda s, st: s.set_state({**st, "extra": 1}), "state"),
    "highpass shape": (lambda s, st: s.set_state(mutated(st, "highpass", np.zeros(3))), "state.highpass"),
    "highpass nan": (lambda s, st: s.set_state(mutated(st, "highpass", lambda a: a + np.nan)), "state.highpass"),
    "pickup_prev shape": (lambda s, st: s.set_state(mutated(st, "pickup_prev", np.zeros(5))), "state.pickup_prev"),
    "pickup_prev strings": (lambda s, st: s.set_state(mutated(st, "pickup_prev", ["a", "b"])), "state.pickup_prev"),
    "frames -5 in state": (lambda s, st: s.set_state(mutated(st, "frames", -5)), "state.frames"),
    "frames not the step count": (lambda s, st: s.set_state(mutated(st, "frames", lambda f: f + 1)), "state.frames"),
    "frames a string": (lambda s, st: s.set_state(mutated(st, "frames", "300")), "state.frames"),
    "live [42]": (lambda s, st: s.set_state(mutated(st, "live", [42])), "state.live"),
    "live a string": (lambda s, st: s.set_state(mutated(st, "live", "strike")), "state.live"),
    "scheme not a dict": (lambda s, st: s.set_state(mutated(st, "scheme", 7)), "state.scheme"),
    "scheme q shape": (lambda s, st: s.set_state(mutated(st, "scheme.q", np.zeros((3, 4)))), "state.scheme.q"),
    "scheme xi missing": (lambda s, st: s.set_state(mutated(st, "scheme.xi", "del")), "state.scheme.xi"),
    "scheme r inf": (lambda s, st: s.set_state(mutated(st, "scheme.r", lambda a: a + np.inf)), "state.scheme.r"),
    "scheme step -1": (lambda s, st: s.set_state(mutated(st, "scheme.step_count", np.array(-1))), "state.scheme.step_count"),
    "scheme step 1.5": (lambda s, st: s.set_state(mutated(st, "scheme.step_count", 1.5)), "state.scheme.step_count"),
    "decimator phase": (lambda s, st: s.set_state(mutated(st, "decimator.phase", np.array(10**6))), "state.decimator"),
    "decimator history nan": (lambda s, st: s.set_state(mutated(st, "decimator.history", lambda a: a * np.nan)),
                              "state.decimator"),
    "decimator not a dict": (lambda s, st: s.set_state(mutated(st, "decimator", None)), "state.decimator"),
}


@pytest.mark.parametrize("case", list(BAD_CALLS))
def test_a_refused_call_leaves_the_synth_bit_for_bit_as_it_was(synth, case):
    call, field = BAD_CALLS[case]
    before = synth.get_state()
    expected = synth.process(96)  # what comes next ...
    synth.set_state(before)
    with pytest.raises(ra.ParameterError) as info:  # ... and only a ParameterError naming the key
        call(synth, synth.get_state())
    assert info.value.field == field
    assert same(synth.get_state(), before)
    assert synth.process(96).tobytes() == expected.tobytes()
    synth.set_state(before)


def test_a_good_state_still_round_trips(synth):
    before = synth.get_state()
    a = synth.process(200)
    synth.set_state(before)
    assert synth.process(200).tobytes() == a.tobytes()


# ---------------------------------------------------- 5. process() returns what it says
def test_process_without_out_returns_a_read_only_view_valid_until_the_next_call(synth):
    """No allocation either way: without ``out`` a read-only view of the internal block
    (writing into it, which corrupted the next blocks, is refused); with ``out``,
    ``out[:n]``; a block above ``max_block`` is a new, writeable array."""
    st = synth.get_state()
    blocks = [synth.process(64).copy() for _ in range(4)]
    view = synth.process(64)
    with pytest.raises(ValueError):
        view[:] = 1e9
    assert not view.flags.writeable
    synth.set_state(st)
    whole = np.zeros((256, synth.n_channels))
    for i in range(4):
        got = synth.process(64, out=whole[64 * i : 64 * (i + 1)])
        assert np.shares_memory(got, whole) and got.flags.writeable  # out itself
    assert np.concatenate(blocks).tobytes() == whole.tobytes()
    synth.set_state(st)
    long = synth.process(synth.max_block + 1)
    assert long.flags.writeable and long.tobytes() == np.concatenate(blocks)[: synth.max_block + 1].tobytes()


# --------------------------------------------------------- 6. one Synth, one thread
@pytest.mark.parametrize("call", ["process", "strike", "set_state", "reset", "get_state"])
def test_a_second_thread_is_refused_while_a_call_runs(synth, call, monkeypatch):
    st = synth.get_state()
    inside, release = threading.Event(), threading.Event()
    real = synth._process_chunk

    def slow_chunk(*args):
        inside.set()
        assert release.wait(20)
        real(*args)

    monkeypatch.setattr(synth, "_process_chunk", slow_chunk)
    worker = threading.Thread(target=synth.process, args=(32,))
    worker.start()
    try:
        assert inside.wait(20)
        calls = {"process": lambda: synth.process(8), "strike": lambda: synth.strike(0.1, 1e-3),
                 "set_state": lambda: synth.set_state(st), "reset": synth.reset, "get_state": synth.get_state}
        with pytest.raises(ConcurrentUseError, match="one Synth per thread"):
            calls[call]()
        assert isinstance(ConcurrentUseError("x"), ra.ReissnerError)
    finally:
        release.set()
        worker.join(20)
    monkeypatch.undo()
    synth.process(8)  # free again once the first call is done
    synth.set_state(st)


# ------------------------------------------------- 11. cost that does not grow unbounded
def test_strikes_scheduled_far_ahead_sound_exactly_as_strikes_given_in_time():
    """3000 strikes queued at once (O(log n) each, not O(n)): the load map holds only
    those sounding, and the output equals that of the same strikes struck just in time."""
    kw = {"beam.elements": 6, "render.duration_s": 0.1}
    ahead, in_time = ra.Synth.from_preset("steel-bar", kw), ra.Synth.from_preset("steel-bar", kw)
    block = 64
    for s in (ahead, in_time):
        s.prepare(48_000, block)
    times = [block * (2 + 3 * i) + (i % 5) for i in range(3000)]  # frames from now
    for i, t in enumerate(times):
        ahead.strike(0.01 + 1e-4 * (i % 7), 1e-4, offset_frames=t)
    assert len(ahead._live) == 0  # all waiting: nothing built yet
    out_a, out_b = [], []
    for b in range(40):
        for i, t in enumerate(times):
            if b * block <= t < (b + 1) * block:
                in_time.strike(0.01 + 1e-4 * (i % 7), 1e-4, offset_frames=t - b * block)
        out_a.append(ahead.process(block).copy())  # a read-only view until the next call
        out_b.append(in_time.process(block).copy())
        assert len(ahead._live) <= 3
    assert np.concatenate(out_a).tobytes() == np.concatenate(out_b).tobytes()
    assert np.abs(np.concatenate(out_a)).max() > 0


def test_the_live_queue_caps_are_refused_naming_the_field(monkeypatch):
    s = ra.Synth.from_preset("steel-bar", {"beam.elements": 6, "render.duration_s": 0.1})
    s.prepare(48_000, 64)
    monkeypatch.setattr(synth_mod, "MAX_PENDING_EVENTS", 5)
    for i in range(5):
        s.strike(0.1, 1e-4, offset_frames=1000 + 100 * i)
    before = s.get_state()
    with pytest.raises(ra.ParameterError) as info:
        s.strike(0.1, 1e-4, offset_frames=5000)
    assert info.value.field == "strike.offset_frames" and "5" in str(info.value)
    assert same(s.get_state(), before)
    monkeypatch.setattr(synth_mod, "MAX_SOUNDING_EVENTS", 3)
    s.reset()
    for _ in range(3):
        s.strike(0.1, 1e-4, offset_frames=0)
    with pytest.raises(ra.ParameterError) as info:
        s.strike(0.2, 1e-4, offset_frames=0)  # a fourth at the same time
    assert info.value.field == "strike"
    s.strike(0.2, 1e-4, offset_frames=2000)  # later, when those are over: fine


def force_preset(tmp_path, wav) -> str:
    from reissner_audio.presets import loader

    text = (loader.find_preset("steel-bar").read_text().split("[[excitation]]")[0]
            + f'[[excitation]]\nkind = "force"\nposition_m = 0.1\nsignal = "{wav.name}"\n\n'
            + "[[pickup]]\nposition_m = 0.0\n\n[render]\nduration_s = 0.01\n")
    p = tmp_path / "driven.toml"
    p.write_text(text)
    return str(p)


def test_a_long_force_wav_is_read_only_as_far_as_the_render_needs(tmp_path):
    """A 60 s stereo WAV drives a 0.01 s render: only its first channel's first
    ~0.01 s are decoded (memory follows the render, not the file)."""
    rate = 8000
    t = np.arange(60 * rate) / rate
    stereo = np.stack([0.5 * np.sin(2 * np.pi * 440 * t), 0.25 * np.cos(2 * np.pi * 220 * t)], axis=1)
    wav = tmp_path / "drive.wav"
    sf.write(wav, stereo, rate, subtype="PCM_16")
    scene = ra.load_preset(force_preset(tmp_path, wav))
    force = scene.excitations[0]
    assert force.samples.size <= 0.01 * rate + 2
    ref = sf.read(wav, frames=force.samples.size, dtype="float64", always_2d=True)[0][:, 0]
    assert np.array_equal(force.samples, ref * force.gain_n)
    long = ra.load_preset(force_preset(tmp_path, wav), {"render.duration_s": 1.0}).excitations[0]
    assert 1.0 * rate <= long.samples.size <= 1.0 * rate + 2


def test_a_huge_preset_is_refused_by_its_size_before_it_is_read(tmp_path, monkeypatch):
    from reissner_audio.presets import loader

    p = tmp_path / "huge.toml"
    p.write_text(loader.find_preset("steel-bar").read_text() + "#" + "x" * (2 << 20) + "\n")
    opened = []
    real_open = open
    monkeypatch.setattr("builtins.open", lambda f, *a, **k: opened.append(str(f)) or real_open(f, *a, **k))
    with pytest.raises(ra.PresetError) as info:
        ra.load_preset(str(p))
    assert str(p) in str(info.value) and str(loader.MAX_PRESET_BYTES) in str(info.value)
    assert str(p) not in opened  # refused on its size, never opened


# ------------------------------------------ start-up: the filter designs without scipy.signal
@pytest.mark.parametrize("fs", [22_050.0, 48_000.0, 192_000.0])
@pytest.mark.parametrize("k", [2, 9, 35])
def test_the_filter_designs_are_scipys_bit_for_bit(fs, k):
    """The decimator's Kaiser FIR and the output high-pass, designed in numpy alone,
    equal scipy.signal's kaiserord / firwin / butter to the last bit."""
    import scipy.signal

    from reissner_audio.audio import _filter_design as fd

    for a_db, width in ((100.0, 0.05 / k), (60.0, 0.2 / k), (30.0, 0.1)):
        assert fd.kaiserord(a_db, width) == scipy.signal.kaiserord(a_db, width)
        n, beta = fd.kaiserord(a_db, width)
        n = min(n + 1 - n % 2, 3001)
        ref = scipy.signal.firwin(n, 0.23 * fs, window=("kaiser", beta), fs=k * fs)
        assert fd.kaiser_lowpass(n, 0.23 * fs, beta, k * fs).tobytes() == ref.tobytes()
    for fc in (1.0, 10.0, 0.3 * fs):
        b, a = fd.butter2_highpass(fc, fs)
        b_ref, a_ref = scipy.signal.butter(2, fc, btype="highpass", fs=fs)
        assert b.tobytes() == b_ref.tobytes() and a.tobytes() == a_ref.tobytes()


def test_a_render_imports_neither_scipy_signal_nor_the_3d_kernel():
    """The start-up path of a planar render (issue 10): no scipy.signal import, and the
    3D scheme's kernel not compiled (its twin is only built)."""
    from _child import run_child

    code = ("import sys, reissner_audio as ra; ra.render('steel-bar', {'render.duration_s': 0.01, 'beam.elements': 8}); "
            "from reissner_audio.schemes import _lgvi_kernels as k; "
            "print('scipy.signal' in sys.modules, len(k.lgvi_advance.signatures))")
    assert run_child(code, timeout_s=300).split() == ["False", "0"]
