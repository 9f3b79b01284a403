"""The live strikes a :class:`~reissner_audio.Synth` holds back until they start.

A time-sorted sequence kept in chunks of at most ``2·CHUNK`` entries (each sorted, in
order, with their last entries in a list to bisect): queuing is two binary searches and
an insert into one chunk (O(CHUNK), whatever the order the strikes come in; a list
insert moved up to the whole queue, before, in reverse time order), the strikes that come
due leave from the head (whole chunks at once), and the latest end of the queue is kept
as strikes are queued, so a block's cost does not grow with the queue
(docs/engine-reliability.md, benchmarks/bench_queue.py).
"""
from __future__ import annotations

import bisect

#: Entries per chunk, up to twice this before it is split in two.
CHUNK = 256


class StrikeQueue:
    """``(time_s, seq, Strike)`` entries, sorted (``seq``: the order they were queued in)."""

    def __init__(self) -> None:
        self.clear()

    def clear(self) -> None:
        self._chunks: list[list] = []  # sorted, non-empty, in order
        self._lasts: list = []  # the last entry of each chunk
        self._n = 0
        self._seq = 0
        self._end_s = 0.0

    def __len__(self) -> int:
        return self._n

    def __bool__(self) -> bool:
        return self._n > 0

    def __getitem__(self, k: int):
        """The ``k``-th entry from the head (``0 ≤ k < len``)."""
        if not 0 <= k < self._n:
            raise IndexError(k)
        for chunk in self._chunks:
            if k < len(chunk):
                return chunk[k]
            k -= len(chunk)

    def __iter__(self):
        """The entries from the head, in time order (not copied)."""
        for chunk in self._chunks:
            yield from chunk

    @property
    def end_s(self) -> float:
        """The latest end (s) of the strikes queued since the queue was empty (0: empty);
        one of them may have started since (it is then in the load map, or over)."""
        return self._end_s if self else 0.0

    def push(self, strike) -> None:
        self._end_s = max(self._end_s, strike.end_s) if self else strike.end_s
        entry = (strike.time_s, self._seq, strike)
        self._seq += 1
        self._n += 1
        if not self._chunks:
            self._chunks.append([entry])
            self._lasts.append(entry)
            return
        i = min(bisect.bisect_left(self._lasts, entry), len(self._chunks) - 1)
        chunk = self._chunks[i]
        bisect.insort(chunk, entry)
        if len(chunk) > 2 * CHUNK:  # split in two
            self._chunks.insert(i + 1, chunk[CHUNK:])
            self._lasts.insert(i + 1, chunk[-1])
            del chunk[CHUNK:]
        self._lasts[i] = chunk[-1]

    def fill(self, strikes) -> None:
        """Replace the content by these strikes (a restored state), queued in their order."""
        self.clear()
        items = sorted((x.time_s, i, x) for i, x in enumerate(strikes))
        self._chunks = [items[k : k + CHUNK] for k in range(0, len(items), CHUNK)]
        self._lasts = [c[-1] for c in self._chunks]
        self._n = self._seq = len(items)
        self._end_s = max((x.end_s for x in strikes), default=0.0)

    def pop_due(self, t1_s: float) -> list:
        """The strikes that start before ``t1_s`` (s), taken off the queue, in time order."""
        due = []
        key = (t1_s,)
        while self._chunks and self._lasts[0] < key:  # whole chunks
            due.extend(x for _, _, x in self._chunks[0])
            del self._chunks[0], self._lasts[0]
        if self._chunks:
            chunk = self._chunks[0]
            k = bisect.bisect_left(chunk, key)
            due.extend(x for _, _, x in chunk[:k])
            del chunk[:k]
        self._n -= len(due)
        return due

    def overlapping(self, t0_s: float, t1_s: float, longest_s: float, pad_s: float, cap: int) -> int:
        """How many queued strikes, each widened by ``pad_s`` on both sides, overlap
        ``(t0_s, t1_s)`` (``longest_s``: the longest strike queued), counted up to ``cap``
        entries from the first that may."""
        lo = (t0_s - pad_s - longest_s,)
        i = bisect.bisect_left(self._lasts, lo)
        count = seen = 0
        for j in range(i, len(self._chunks)):
            chunk = self._chunks[j]
            for k in range(bisect.bisect_left(chunk, lo) if j == i else 0, len(chunk)):
                t, _, x = chunk[k]
                if t > t1_s + pad_s or seen >= cap:
                    return count
                seen += 1
                count += x.end_s + pad_s > t0_s
        return count

    def strikes(self) -> list:
        """The queued strikes in time order (a new list)."""
        return [x for _, _, x in self]
