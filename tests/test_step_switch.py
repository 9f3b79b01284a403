"""The decimator of a run whose step changes (audio/step_switch.py, docs/theory.md §15.8):
both paths carry the same instant of a band-limited signal (the latency the FIR's linear
phase and the record times give, worked out by hand), through switches down and up, and
the output does not depend on the block partition."""
import numpy as np
import pytest

from reissner_audio.audio.step_switch import StepSwitchDecimator
from reissner_audio.errors import ParameterError

FS = 48000.0
TONES = ((440.0, 1.0, 0.3), (5000.0, 0.5, 1.1), (15000.0, 0.25, 2.0))  # (Hz, amplitude, phase): all in the passband
#: (frames, K): at K = 2, then one step per sample, up again, down again
SCHEDULE = ((300, 2), (200, 1), (300, 2), (100, 1))


def signal(t):
    return sum(a * np.sin(2 * np.pi * f * t + p) for f, a, p in TONES)


def stream(k_high=2):
    """The records of the schedule: at K, frame m's substeps at ``(m K + j + 1)/(K fs)``."""
    frame, parts = 0, []
    for frames, k in SCHEDULE:
        steps = frame * k + np.arange(frames * k) + 1
        parts.append((k, signal(steps / (k * FS))[:, None]))
        frame += frames
    return parts


def run(d, parts, block):
    out = []
    for k, x in parts:
        for lo in range(0, x.shape[0] // k, block):
            n = min(block, x.shape[0] // k - lo)
            y = np.zeros((n, 1))
            d.process(np.ascontiguousarray(x[lo * k : (lo + n) * k]), k, y)
            out.append(y)
    return np.concatenate(out)[:, 0]


def test_both_paths_carry_the_same_instant_through_the_switches():
    d = StepSwitchDecimator(2, 1, FS, 64)
    assert d.latency_frames == 39  # L = 155 at K = 2: (155 − 1)/4 + 1 − 1/2
    y = run(d, stream(), 64)
    m = np.arange(len(y))
    ref = signal((m + 1 - d.latency_frames) / FS)
    ok = m >= d.latency_frames + d.fill_frames  # after the start from zero history
    # the FIR's passband ripple (0.05 dB peak to peak) of the 1.75 summed amplitude
    assert np.abs(y - ref)[ok].max() < 0.011, np.abs(y - ref)[ok].max()


def test_the_output_does_not_depend_on_the_block_partition_across_switches():
    parts = stream()
    a = run(StepSwitchDecimator(2, 1, FS, 64), parts, 64)
    b = run(StepSwitchDecimator(2, 1, FS, 64), parts, 7)
    assert np.array_equal(a, b)


def test_a_step_it_does_not_decimate_is_refused():
    d = StepSwitchDecimator(2, 1, FS, 8)
    with pytest.raises(ParameterError, match="k"):
        d.process(np.zeros((12, 1)), 3, np.zeros((8, 1)))
