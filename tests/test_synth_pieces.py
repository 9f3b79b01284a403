"""The Synth's pieces on a free beam (the rigid-field refresh grid, the silent-load call
path of the Lie-group kernels): block-partition independent, and the same steps as
with the loads in every call."""
from __future__ import annotations

import numpy as np
import pytest

import reissner_audio as ra
from reissner_audio.engine import rigid
from reissner_audio.schemes import lgvi


def free_bar(scheme):
    """A free–free bar, two strikes long enough to cross several TRACK_FRAMES points."""
    beam = ra.Beam(0.5, ra.Section.circle(0.005), ra.Material.steel(), elements=12, losses=ra.Losses(4.0, 1.0))
    ex = [
        ra.Strike(time_s=0.0, position_m=0.05, impulse_ns=2e-3, duration_s=2e-3, name="a"),
        ra.Strike(time_s=0.011, position_m=0.31, direction=(0.0, 1.0, 0.0), impulse_ns=1e-3, duration_s=1e-3, name="b"),
    ]
    pk = [ra.Pickup(0.0, "velocity", (0, 0, 1)), ra.Pickup(0.37, "displacement", (0, 1, 0))]
    render = ra.RenderSettings(sample_rate_hz=48_000.0, duration_s=0.05, model="nonlinear", scheme=scheme,
                               oversample=1 if scheme == "lgvi-filtered" else "auto")
    return ra.Scene(beam, ex, pk, render)


def blocks(synth, sizes, live_at=None):
    out = []
    for m in sizes:
        if live_at is not None and synth.frames_done <= live_at < synth.frames_done + max(m, 1):
            synth.strike(0.2, 5e-4, (0.0, 0.6, 0.8), duration_s=1.5e-3, offset_frames=live_at - synth.frames_done)
        out.append(synth.process(int(m)).copy())
    return np.concatenate(out, axis=0)


@pytest.mark.parametrize("scheme", ["lgvi-filtered", "lgvi"])
def test_free_beam_pieces_are_block_partition_independent(scheme):
    scene = free_bar(scheme)
    synth = ra.Synth(scene)
    assert rigid.RigidBodyField.applies(scene)
    synth.prepare(48_000, 700)
    total = 2000
    ref = blocks(synth, [total], live_at=1500)
    rng = np.random.default_rng(1)
    for sizes in ([1] * total, [13] * (total // 13) + [total % 13], [700, 700, 600]):
        synth.reset()
        assert np.array_equal(blocks(synth, sizes, live_at=1500), ref)
    sizes = []
    while sum(sizes) < total:
        sizes.append(min(int(rng.choice([0, 1, 5, 16, 17, 300])), total - sum(sizes)))
    synth.reset()
    assert np.array_equal(blocks(synth, sizes, live_at=1500), ref)
    assert np.all(np.isfinite(ref)) and np.abs(ref).max() > 0


def test_silent_load_signals_take_the_same_steps(monkeypatch):
    """A call whose load signals are all zero runs without the load sweeps: the output
    and the state are the same bit for bit as with the loads passed in every call."""
    scene = free_bar("lgvi-filtered")
    runs = []
    for skip in (True, False):
        if not skip:
            monkeypatch.setattr(lgvi.LieGroupScheme, "_call_loads", lambda self, n, signals: self.loads)
        synth = ra.Synth(scene)
        synth.prepare(48_000, 512)
        assert synth._scheme._call_loads(1, np.zeros((2, 1))) is (lgvi._NO_LOADS if skip else synth._scheme.loads)
        audio = blocks(synth, [512, 512, 512])
        runs.append((audio, synth._scheme.state()))
    (a, sa), (b, sb) = runs
    assert np.array_equal(a, b)
    for key in ("q", "r", "xi", "strain_prev"):
        assert np.array_equal(sa[key], sb[key]), key
