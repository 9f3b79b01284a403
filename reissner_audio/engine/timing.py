"""Real-time figures of a scene: the real-time factor and the time per audio block.

Measured, not asserted: these are what ``reissner-audio bench`` prints (the machine is
shared, so compare figures measured in one run).
"""
from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from .scene import Scene
from .synth import Synth


@dataclass(frozen=True)
class BlockTiming:
    """Wall-clock figures of rendering a scene block by block.

    Attributes
    ----------
    realtime_factor : float
        Audio seconds per wall second (> 1 is faster than real time).
    block_frames : int
    p50_ms, p99_ms, max_ms : float
        Median, 99th percentile and worst wall time per block (ms).
    budget_ms : float
        The block's duration (ms): a real-time host needs p99 well below it.
    scheme : str
    oversample : int
    """

    realtime_factor: float
    block_frames: int
    p50_ms: float
    p99_ms: float
    max_ms: float
    budget_ms: float
    scheme: str
    oversample: int


def block_timing(scene: Scene, seconds: float = 0.5, block_frames: int = 64) -> BlockTiming:
    """Render ``seconds`` of ``scene`` in blocks of ``block_frames`` and time each block."""
    synth = Synth(scene)
    fs = scene.render.sample_rate_hz
    synth.prepare(fs, block_frames)
    n_blocks = max(1, int(round(seconds * fs / block_frames)))
    out = np.zeros((block_frames, synth.n_channels))
    times = np.zeros(n_blocks)
    for i in range(n_blocks):
        t0 = time.perf_counter()
        synth.process(block_frames, out=out)
        times[i] = time.perf_counter() - t0
    total = times.sum()
    return BlockTiming(
        realtime_factor=n_blocks * block_frames / fs / total,
        block_frames=block_frames,
        p50_ms=1e3 * float(np.percentile(times, 50)),
        p99_ms=1e3 * float(np.percentile(times, 99)),
        max_ms=1e3 * float(times.max()),
        budget_ms=1e3 * block_frames / fs,
        scheme=synth.scene.render.scheme_name,
        oversample=synth.oversample,
    )
