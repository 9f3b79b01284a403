"""Tests of the streaming anti-alias decimator (docs/theory.md §8).

References are independent of the code under test: ``scipy.signal.lfilter`` and
``scipy.signal.freqz`` on the published taps, analytic tones, and the convention
``y[m] = Σ_j h[j] x[m·K - j]`` (first output at input frame 0).
"""
from __future__ import annotations

import math
import time
import tracemalloc

import numba
import numpy as np
import pytest
import scipy.signal

from reissner_audio.audio._decimate_kernels import decimate_block
from reissner_audio.audio.decimate import Decimator, design_antialias_fir
from reissner_audio.errors import ParameterError

FS = 48_000.0


def run_blocks(dec: Decimator, x: np.ndarray, sizes) -> np.ndarray:
    """Feed ``x`` to ``dec`` in blocks of the given sizes (the last block takes the rest)."""
    chunks, start = [], 0
    for n in sizes:
        if start >= len(x):
            break
        blk = x[start:start + n]
        out = np.full((dec.max_output_frames(len(blk)), dec.n_channels), np.nan)
        k = dec.process(blk, out)
        assert np.all(np.isnan(out[k:]))  # nothing written past the reported count
        chunks.append(out[:k].copy())
        start += len(blk)
    if start < len(x):
        blk = x[start:]
        out = np.empty((dec.max_output_frames(len(blk)), dec.n_channels))
        chunks.append(out[:dec.process(blk, out)].copy())
    return np.concatenate(chunks, axis=0) if chunks else np.zeros((0, dec.n_channels))


def tone(freq_hz: float, n: int, rate_hz: float) -> np.ndarray:
    return np.sin(2 * math.pi * freq_hz * np.arange(n) / rate_hz)[:, None]


def fit_amplitude(y: np.ndarray, freq_hz: float, rate_hz: float) -> float:
    """Least-squares amplitude of a sinusoid of known frequency in ``y``."""
    t = np.arange(len(y)) / rate_hz
    A = np.stack([np.cos(2 * math.pi * freq_hz * t), np.sin(2 * math.pi * freq_hz * t)], axis=1)
    c, *_ = np.linalg.lstsq(A, y, rcond=None)
    return float(np.hypot(*c))


# --------------------------------------------------------------------------- design


@pytest.mark.parametrize("K", [2, 3, 8, 32])
def test_design_meets_spec_on_dense_grid(K):
    taps = Decimator(K, 1, FS).taps
    fs_in = K * FS
    assert len(taps) % 2 == 1
    assert np.array_equal(taps, taps[::-1])  # linear phase
    f_stop = np.linspace(FS / 2, fs_in / 2, 200_001)
    _, H = scipy.signal.freqz(taps, 1, worN=f_stop, fs=fs_in)
    assert 20 * np.log10(np.abs(H).max()) <= -100.0
    f_pass = np.linspace(0.0, 20_000.0, 20_001)
    _, Hp = scipy.signal.freqz(taps, 1, worN=f_pass, fs=fs_in)
    assert np.abs(20 * np.log10(np.abs(Hp))).max() <= 0.05 / 2


def test_design_follows_parameters():
    d = Decimator(8, 1, 44_100.0, passband_hz=15_000.0, stopband_attenuation_db=60.0, passband_ripple_db=0.1)
    assert d.passband_hz == 15_000.0 and d.stopband_hz == 22_050.0
    _, H = scipy.signal.freqz(d.taps, 1, worN=np.linspace(22_050.0, 4 * 44_100.0, 50_001), fs=8 * 44_100.0)
    assert 20 * np.log10(np.abs(H).max()) <= -60.0
    # a weaker spec needs a shorter filter
    assert d.n_taps < Decimator(8, 1, 44_100.0).n_taps
    # default passband edge: min(0.45 fs, 20 kHz)
    assert Decimator(4, 1, 44_100.0).passband_hz == pytest.approx(0.45 * 44_100.0)
    assert Decimator(4, 1, 96_000.0).passband_hz == 20_000.0


def test_delay_attribute():
    for K in (1, 2, 8):
        d = Decimator(K, 1, FS)
        assert d.delay_samples_out == pytest.approx((d.n_taps - 1) / (2 * K))


# --------------------------------------------------------------------------- streaming


@pytest.mark.parametrize("K", [1, 3, 8])
def test_block_partition_invariance_bit_identical(K):
    rng = np.random.default_rng(K)
    x = rng.standard_normal((3001, 3))
    whole = run_blocks(Decimator(K, 3, FS), x, [len(x)])
    assert len(whole) == math.ceil(len(x) / K)
    partitions = [[1] * len(x), [7] * 500, [64] * 60, [1000] * 4]
    for _ in range(4):
        partitions.append(list(rng.choice([0, 0, 1, 2, K - 1, K, K + 1, 13, 200], size=2000)))
    partitions.append(list(rng.integers(0, 3 * K + 2, size=2000)))
    for sizes in partitions:
        got = run_blocks(Decimator(K, 3, FS), x, sizes)
        assert np.array_equal(got, whole)


@pytest.mark.parametrize("K", [1, 2, 3, 8, 32])
def test_equals_lfilter_then_downsample(K):
    rng = np.random.default_rng(100 + K)
    n = 40 * K + 5  # not a multiple of K
    x = rng.standard_normal((n, 2))
    d = Decimator(K, 2, FS)
    y = run_blocks(d, x, rng.integers(0, 2 * K + 3, size=10 * n))
    ref = scipy.signal.lfilter(d.taps, 1.0, x, axis=0)[::K]
    assert y.shape == ref.shape == (math.ceil(n / K), 2)
    np.testing.assert_allclose(y, ref, rtol=0, atol=1e-12)


def test_impulse_response_is_the_sampled_taps():
    """An impulse at input frame n0 gives y[m] = h[m·K - n0] exactly (first output at frame 0)."""
    K = 8
    d = Decimator(K, 1, FS)
    h, L = d.taps, d.n_taps
    for n0 in (0, 1, 5, 7, 8, 13):
        d.reset()
        x = np.zeros((n0 + L + 3 * K, 1))
        x[n0, 0] = 1.0
        y = run_blocks(d, x, [len(x)])[:, 0]
        m = np.arange(len(y))
        j = m * K - n0
        expect = np.where((j >= 0) & (j < L), h[np.clip(j, 0, L - 1)], 0.0)
        assert np.array_equal(y, expect)


def test_max_and_exact_output_frames():
    K = 5
    d = Decimator(K, 1, FS)
    out = np.empty((10, 1))
    for phase in range(K):
        for n_in in range(0, 3 * K + 2):
            d.reset()
            d.process(np.zeros((phase, 1)), out)  # move the phase
            exact = d.output_frames(n_in)
            got = d.process(np.zeros((n_in, 1)), np.empty((exact, 1)))
            assert got == exact <= d.max_output_frames(n_in) == math.ceil(n_in / K)
            # the count is the number of input frames t ≡ 0 (mod K) in the block
            assert got == sum((phase + i) % K == 0 for i in range(n_in))
    d.reset()
    assert d.process(np.zeros((10 * K, 1)), np.empty((10, 1))) == 10


# --------------------------------------------------------------------------- frequency behaviour


@pytest.mark.parametrize("f_hz", [30_000.0, 47_000.0, 60_000.0, 100_000.0, 150_000.0, 24_000.0, 28_000.0])
def test_ultrasonic_tones_do_not_alias(f_hz):
    K = 8
    d = Decimator(K, 1, FS)
    x = tone(f_hz, 8 * 4000, K * FS)
    y = run_blocks(d, x, [1000] * 40)
    steady = y[d.n_taps // K + 2:]
    assert np.abs(steady).max() <= 10 ** (-100 / 20)


@pytest.mark.parametrize("f_hz", [100.0, 5_000.0, 20_000.0])
def test_passband_tones_pass_with_the_right_delay(f_hz):
    K = 8
    d = Decimator(K, 1, FS)
    n_out = 9600
    y = run_blocks(d, tone(f_hz, K * n_out, K * FS), [777] * 200)[:, 0]
    skip = d.n_taps // K + 2
    gain_db = 20 * math.log10(fit_amplitude(y[skip:], f_hz, FS))
    assert abs(gain_db) <= 0.05
    # output frame m carries the input at time (m - delay_samples_out) / fs
    m = np.arange(skip, n_out)
    expect = np.sin(2 * math.pi * f_hz * (m - d.delay_samples_out) / FS)
    assert np.abs(y[skip:] - expect).max() <= 10 ** (0.05 / 20) - 1


def test_dc_gain_is_one():
    for K in (2, 3, 8, 32):
        d = Decimator(K, 2, FS)
        assert abs(math.fsum(d.taps) - 1.0) <= 2.0**-52
        c = np.array([0.73, -1234.5])
        x = np.broadcast_to(c, (K * 400, 2)).copy()
        y = run_blocks(d, x, [333] * 100)
        steady = y[d.n_taps // K + 1:]
        np.testing.assert_allclose(steady, np.broadcast_to(c, steady.shape), rtol=1e-12, atol=1e-12)


def test_factor_one_is_identity():
    rng = np.random.default_rng(1)
    x = rng.standard_normal((997, 2))
    x[3, 0], x[4, 1], x[5, 0] = -0.0, 5e-324, 1e308
    d = Decimator(1, 2, FS)
    assert np.array_equal(d.taps, [1.0]) and d.delay_samples_out == 0.0
    assert d.max_output_frames(997) == 997
    y = run_blocks(d, x, rng.integers(0, 20, size=1000))
    assert np.array_equal(y, x) and np.signbit(y[3, 0])
    assert d.get_state()["history"].shape == (0, 2)


# --------------------------------------------------------------------------- state


def test_state_round_trip_and_reset():
    K = 8
    rng = np.random.default_rng(7)
    x = rng.standard_normal((5003, 2))
    a, b = x[:2221], x[2221:]  # cut mid-phase (2221 mod 8 = 5)
    ref = run_blocks(Decimator(K, 2, FS), x, [len(x)])

    d = Decimator(K, 2, FS)
    ya = run_blocks(d, a, [100] * 30)
    state = d.get_state()
    assert int(state["phase"]) == len(a) % K and state["history"].shape == (d.n_taps - 1, 2)
    np.testing.assert_array_equal(state["history"], a[-(d.n_taps - 1):])  # last L-1 frames, oldest first
    yb = run_blocks(d, b, [333] * 20)
    assert np.array_equal(np.concatenate([ya, yb]), ref)
    assert int(state["phase"]) == len(a) % K  # a copy, not a view of the live state

    # restore into the same and into a fresh decimator
    for target in (d, Decimator(K, 2, FS)):
        target.set_state(state)
        assert np.array_equal(run_blocks(target, b, [61] * 100), yb)

    # reset = fresh
    d.reset()
    assert np.array_equal(run_blocks(d, x, [4096] * 2), ref)

    with pytest.raises(ParameterError) as e:
        d.set_state({"history": np.zeros((3, 2)), "phase": np.array(0)})
    assert e.value.field == "state"
    with pytest.raises(ParameterError):
        d.set_state({"history": state["history"], "phase": np.array(K)})
    with pytest.raises(ParameterError):
        d.set_state({"phase": 0})


# --------------------------------------------------------------------------- allocation and cost


def test_kernel_allocates_nothing():
    """NRT allocation counts of a driver that calls the kernel 1 or 50 times are equal.

    (Crossing the Python boundary wraps each argument array once; that cost is the
    driver's, the same for both runs. A kernel allocating even a scratch array shows.)
    """
    from numba.core.runtime import _nrt_python, rtsys

    @numba.njit
    def drive(n, x, h, ring, istate, out):
        total = 0
        for _ in range(n):
            total += decimate_block(x, h, ring, istate, out)
        return total

    @numba.njit
    def drive_allocating(n, x):  # control: the probe must see an allocation
        s = 0.0
        for _ in range(n):
            s += np.empty(3).shape[0] + x[0, 0] * 0.0
        return s

    d = Decimator(4, 2, FS)
    x = np.random.default_rng(0).standard_normal((64, 2))
    out = np.empty((d.max_output_frames(64), 2))
    args = (x, d.taps, d._ring, d._istate, out)
    drive(1, *args), drive_allocating(1, x)  # compile

    def allocs(f, *a):
        before = rtsys.get_allocation_stats().alloc
        f(*a)
        return rtsys.get_allocation_stats().alloc - before

    was_enabled = _nrt_python.memsys_stats_enabled()
    _nrt_python.memsys_enable_stats()
    try:
        assert allocs(drive, 1, *args) == allocs(drive, 50, *args)
        assert allocs(drive_allocating, 50, x) > allocs(drive_allocating, 1, x)
    finally:
        if not was_enabled:
            _nrt_python.memsys_disable_stats()


def test_process_allocates_nothing_at_python_level():
    d = Decimator(8, 2, FS)
    x = np.random.default_rng(0).standard_normal((20_000, 2))
    out = np.empty((d.max_output_frames(len(x)), 2))
    for _ in range(5):
        d.process(x, out)
    tracemalloc.start()
    try:
        c0, _ = tracemalloc.get_traced_memory()
        tracemalloc.reset_peak()
        for _ in range(1000):
            d.process(x[:1003], out)
        c1, peak = tracemalloc.get_traced_memory()
        tracemalloc.reset_peak()
        d.process(x, out)  # one big block: an output-sized temporary would be 20 kB
        _, peak_big = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert (c1 - c0) / 1000 < 1024
    assert peak - c0 < 4096 and peak_big - c1 < 4096


def test_only_kept_outputs_are_computed():
    """The same kernel and taps run ~K times faster when it keeps one sample in K.

    A decimator that filtered at the full rate and then discarded samples would cost
    the same for both runs.
    """
    K = 16
    d = Decimator(K, 1, FS)
    n_in = K * 1500
    x = np.random.default_rng(3).standard_normal((n_in, 1))
    out = np.empty((n_in, 1))
    ring = np.zeros_like(d._ring)

    def best_time(factor):
        istate = np.array([0, 0, factor], dtype=np.int64)
        n = decimate_block(x, d.taps, ring, istate, out)
        assert n == -(-n_in // factor)
        best = math.inf
        for _ in range(5):
            t0 = time.perf_counter()
            decimate_block(x, d.taps, ring, istate, out)
            best = min(best, time.perf_counter() - t0)
        return best

    assert best_time(1) > 5.0 * best_time(K)
    d.reset()
    assert d.process(x[:10 * K], out) == 10


# --------------------------------------------------------------------------- validation


@pytest.mark.parametrize("bad", [0, -1, 2.5, 8.0, True, "8", None])
def test_factor_validation(bad):
    with pytest.raises(ParameterError) as e:
        Decimator(bad, 1, FS)
    assert e.value.field == "render.oversample"


def test_other_parameter_validation():
    for kwargs in (
        dict(n_channels=0), dict(n_channels=1.5), dict(sample_rate_hz=0.0), dict(sample_rate_hz=math.nan),
        dict(passband_hz=24_000.0), dict(passband_hz=-1.0), dict(stopband_attenuation_db=0.0),
        dict(passband_ripple_db=-0.1),
    ):
        args = dict(factor=4, n_channels=1, sample_rate_hz=FS) | kwargs
        with pytest.raises(ParameterError):
            Decimator(**args)
    with pytest.raises(ParameterError):
        design_antialias_fir(4, FS, passband_hz="x")


def test_a_latency_the_padding_cannot_honour_is_refused(monkeypatch):
    import reissner_audio.audio.decimate as dec

    own = (len(design_antialias_fir(4, FS)) - 1) / 8  # K = 4: the filter's own delay (frames)
    d = Decimator(4, 1, FS, latency_frames=math.ceil(own))
    assert d.delay_samples_out == math.ceil(own) and d.n_taps == 8 * math.ceil(own) + 1
    for bad in (math.floor(own) - 1.0, 0.0, -3.0, math.nan, "x"):
        with pytest.raises(ParameterError) as e:
            Decimator(4, 1, FS, latency_frames=bad)
        assert e.value.field == "decimator.latency_frames"
    # not a whole multiple of 1/K frames: refused before any filter is designed
    monkeypatch.setattr(dec, "design_antialias_fir", lambda *a, **k: pytest.fail("designed before validating"))
    for bad in (math.ceil(own) + 0.1, math.ceil(own) + 1 / 3):
        with pytest.raises(ParameterError, match="1/4 frames") as e:
            dec.antialias_taps(4, FS, bad)
        assert e.value.field == "decimator.latency_frames"


def test_block_validation():
    d = Decimator(4, 2, FS)
    out = np.empty((10, 2))
    for bad in (np.zeros((8, 3)), np.zeros(8), np.zeros((8, 2), dtype=np.float32), [[0.0, 0.0]]):
        with pytest.raises(ParameterError) as e:
            d.process(bad, out)
        assert e.value.field == "block"
    for bad_out in (np.empty((1, 2)), np.empty((10, 1)), np.empty((10, 2), dtype=np.float32)):
        with pytest.raises(ParameterError) as e:
            d.process(np.zeros((8, 2)), bad_out)
        assert e.value.field == "out"
    assert d.process(np.zeros((0, 2)), np.empty((0, 2))) == 0
