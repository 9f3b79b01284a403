"""The worker threads an :class:`~reissner_audio.Instrument` advances its nonlinear voices
on: persistent threads woken by a lock each, so a block hands them work without
allocating (a ``ThreadPoolExecutor.submit`` makes a future and a work item per voice
and segment; docs/instrument.md, "What process() allocates").

Of ``T`` threads, the caller's is one: voice ``k`` of a segment runs on thread ``k mod T``
(the caller's for ``k mod T = 0``), a static partition, so every voice is advanced by
the same code whatever ``T``; the caller sums the voices afterwards in a fixed order, so
the output is bit-identical on any thread count (the kernels release the GIL).
"""
from __future__ import annotations

import threading


class _Worker:
    """One persistent thread: waits on ``go``, advances its share, releases ``done``."""

    def __init__(self, index: int, count: int) -> None:
        self.index, self.count = index, count  # it takes the voices k with k % count == index
        self.go, self.done = threading.Lock(), threading.Lock()
        self.go.acquire()
        self.done.acquire()
        self.voices = ()
        self.m = self.f0 = 0
        self.error: BaseException | None = None
        self.stop = False
        self.thread = threading.Thread(target=self._run, name=f"reissner-voice-{index}", daemon=True)
        self.thread.start()

    def _run(self) -> None:
        while True:
            self.go.acquire()
            if self.stop:
                return
            try:
                voices, m, f0 = self.voices, self.m, self.f0
                for k in range(self.index, len(voices), self.count):
                    voices[k].process(m, f0)
            except BaseException as e:  # (raised again in the caller's thread)
                self.error = e
            self.done.release()


class VoiceWorkers:
    """``threads − 1`` persistent worker threads (plus the caller's).

    Parameters
    ----------
    threads : int
        Threads in all (≥ 2), the caller's included.
    """

    def __init__(self, threads: int) -> None:
        self.threads = int(threads)
        self._workers = [_Worker(i, self.threads) for i in range(1, self.threads)]

    def start(self, voices: list, m: int, f0: int) -> None:
        """Wake the workers on their share of ``voices`` (``m`` frames from frame ``f0``);
        the caller advances voices ``0, T, 2T, …`` itself (:meth:`mine`), then :meth:`join`."""
        for w in self._workers:
            w.voices, w.m, w.f0 = voices, m, f0
            w.go.release()

    def mine(self, voices: list) -> range:
        """The indices of the voices the caller's thread advances."""
        return range(0, len(voices), self.threads)

    def join(self) -> None:
        """Wait for every worker; raise the first error one met."""
        error = None
        for w in self._workers:
            w.done.acquire()
            w.voices = ()  # (drop the references: a voice freed is not kept alive here)
            if w.error is not None and error is None:
                error, w.error = w.error, None
        if error is not None:
            raise error

    def close(self) -> None:
        """Stop and join the threads."""
        for w in self._workers:
            w.stop = True
            w.go.release()
        for w in self._workers:
            w.thread.join()
        self._workers = []
