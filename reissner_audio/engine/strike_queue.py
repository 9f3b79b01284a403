"""The live strikes a :class:`~reissner_audio.Synth` holds back until they start.

A time-sorted list read from a head index: queuing is a binary search and a list insert,
the strikes that come due leave from the head in O(1) each (the list is compacted once
half of it is gone: amortised O(1)), and the latest end of the queue is kept as strikes
are queued, so a block's cost does not grow with the queue (docs/engine-reliability.md,
benchmarks/bench_queue.py).
"""
from __future__ import annotations

import bisect

#: Strikes gone from the head before the list is compacted (and at least half of it).
COMPACT_AFTER = 1024


class StrikeQueue:
    """``(time_s, seq, Strike)`` entries, sorted (``seq``: the order they were queued in)."""

    def __init__(self) -> None:
        self.clear()

    def clear(self) -> None:
        self._items: list = []
        self._head = 0
        self._seq = 0
        self._end_s = 0.0

    def __len__(self) -> int:
        return len(self._items) - self._head

    def __bool__(self) -> bool:
        return len(self._items) > self._head

    def __getitem__(self, k: int):
        """The ``k``-th entry from the head (``k ≥ 0``)."""
        return self._items[self._head + k]

    def __iter__(self):
        """The entries from the head, in time order (not copied)."""
        items = self._items
        for i in range(self._head, len(items)):
            yield items[i]

    @property
    def end_s(self) -> float:
        """The latest end (s) of the strikes queued since the queue was empty (0: empty);
        one of them may have started since (it is then in the load map, or over)."""
        return self._end_s if self else 0.0

    def push(self, strike) -> None:
        self._end_s = max(self._end_s, strike.end_s) if self else strike.end_s
        bisect.insort(self._items, (strike.time_s, self._seq, strike), lo=self._head)
        self._seq += 1

    def fill(self, strikes) -> None:
        """Replace the content by these strikes (a restored state), queued in their order."""
        self.clear()
        self._items = sorted((x.time_s, i, x) for i, x in enumerate(strikes))
        self._seq = len(self._items)
        self._end_s = max((x.end_s for x in strikes), default=0.0)

    def pop_due(self, t1_s: float) -> list:
        """The strikes that start before ``t1_s`` (s), taken off the queue, in time order."""
        items, head = self._items, self._head
        k = bisect.bisect_left(items, (t1_s,), lo=head)
        due = [items[i][2] for i in range(head, k)]
        self._head = k
        if k >= COMPACT_AFTER and 2 * k >= len(items):
            del items[:k]
            self._head = 0
        return due

    def overlapping(self, t0_s: float, t1_s: float, longest_s: float, pad_s: float, cap: int) -> int:
        """How many queued strikes, each widened by ``pad_s`` on both sides, overlap
        ``(t0_s, t1_s)`` (``longest_s``: the longest strike queued), counted up to ``cap``
        entries from the first that may."""
        items = self._items
        lo = bisect.bisect_left(items, (t0_s - pad_s - longest_s,), lo=self._head)
        hi = min(bisect.bisect_right(items, (t1_s + pad_s, float("inf")), lo=lo), lo + cap)
        return sum(1 for i in range(lo, hi) if items[i][2].end_s + pad_s > t0_s)

    def strikes(self) -> list:
        """The queued strikes in time order (a new list)."""
        return [x for _, _, x in self]
