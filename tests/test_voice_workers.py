"""The Instrument's worker threads (engine/voice_workers.py): every voice advanced once
per segment, on the thread of its index modulo the thread count, an error raised in the
caller, and no allocation to hand the work out (a ThreadPoolExecutor's submit made a
future and a work item per voice and segment: 7.8 kB a block on 2 threads, 4.3 kB with
the workers, two threads' kernel dispatch)."""
from __future__ import annotations

import threading
import tracemalloc

import pytest

from reissner_audio.engine.voice_workers import VoiceWorkers
from _traced import traced_peak


class _Stub:
    """A voice that records on which thread, and how often, it was advanced."""

    def __init__(self, fail: bool = False) -> None:
        self.thread, self.calls, self.fail = 0, 0, fail

    def process(self, m: int, f0: int) -> None:
        if self.fail:
            raise ValueError("a voice failed")
        self.thread = threading.get_ident()
        self.calls += 1


def _segment(pool: VoiceWorkers, voices: list) -> None:
    pool.start(voices, 64, 0)
    try:
        for k in pool.mine(voices):
            voices[k].process(64, 0)
    finally:
        pool.join()


@pytest.mark.parametrize("threads", [2, 3])
def test_every_voice_is_advanced_once_on_the_thread_of_its_index(threads):
    pool = VoiceWorkers(threads)
    try:
        voices = [_Stub() for _ in range(7)]
        for _ in range(5):
            _segment(pool, voices)
        assert [v.calls for v in voices] == [5] * 7
        me = threading.get_ident()
        assert all((v.thread == me) == (k % threads == 0) for k, v in enumerate(voices))
        assert len({v.thread for v in voices}) == threads
    finally:
        pool.close()


def test_a_workers_error_is_raised_in_the_caller_and_the_pool_goes_on():
    pool = VoiceWorkers(2)
    try:
        voices = [_Stub(), _Stub(fail=True)]  # voice 1 runs on the worker
        with pytest.raises(ValueError, match="a voice failed"):
            _segment(pool, voices)
        voices[1].fail = False
        _segment(pool, voices)
        assert [v.calls for v in voices] == [2, 1]
    finally:
        pool.close()


def test_handing_out_a_segment_allocates_nothing():
    pool = VoiceWorkers(3)
    voices = [_Stub() for _ in range(8)]
    tracemalloc.start()
    try:
        for _ in range(20):
            _segment(pool, voices)
        worst = 0
        for _ in range(50):
            worst = max(worst, traced_peak(lambda: _segment(pool, voices)))
    finally:
        tracemalloc.stop()
        pool.close()
    assert worst < 512, worst  # (a submit per voice: > 1 kB each)
