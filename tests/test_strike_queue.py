"""The Synth's queue of live strikes (engine/strike_queue.py) against a plain sorted list:
the same entries in the same order, the same due strikes and overlap counts, whatever the
order the strikes are queued in (chunks split and emptied on the way)."""
from __future__ import annotations

import bisect
from dataclasses import dataclass

import numpy as np

from reissner_audio.engine import strike_queue
from reissner_audio.engine.strike_queue import StrikeQueue


@dataclass(frozen=True, eq=False)
class _Strike:  # (what the queue reads of a Strike)
    time_s: float
    end_s: float


def _overlapping(items, t0, t1, longest, pad, cap):
    """The count over a sorted list (the queue's definition, spelled plainly)."""
    lo = bisect.bisect_left(items, (t0 - pad - longest,))
    hi = min(bisect.bisect_right(items, (t1 + pad, float("inf"))), lo + cap)
    return sum(1 for i in range(lo, hi) if items[i][2].end_s + pad > t0)


def test_the_chunked_queue_is_a_sorted_list(monkeypatch):
    monkeypatch.setattr(strike_queue, "CHUNK", 4)  # many chunks, many splits
    rng = np.random.default_rng(3)
    q, ref, seq, now = StrikeQueue(), [], 0, 0.0
    for step in range(2000):
        r = rng.uniform()
        if r < 0.6:  # queue one: ahead in time, in any order, often at the same time
            t = now + float(np.round(rng.uniform(0, 2), 1 if step % 3 else 3))
            x = _Strike(t, t + float(rng.uniform(0, 0.3)))
            q.push(x)
            ref.append((t, seq, x))
            ref.sort(key=lambda e: (e[0], e[1]))
            seq += 1
        elif r < 0.8:  # time goes on: the due ones leave
            now += float(rng.uniform(0, 0.3))
            k = bisect.bisect_left(ref, (now,))
            assert q.pop_due(now) == [x for _, _, x in ref[:k]]
            del ref[:k]
        elif r < 0.99:
            t0 = now + float(rng.uniform(-0.5, 2))
            args = (t0, t0 + float(rng.uniform(0, 0.5)), 0.3, float(rng.uniform(0, 0.1)), int(rng.integers(1, 20)))
            assert q.overlapping(*args) == _overlapping(ref, *args)
        else:  # a restored state
            xs = [x for _, _, x in ref][::-1]
            q.fill(xs)
            ref = sorted(((x.time_s, i, x) for i, x in enumerate(xs)), key=lambda e: (e[0], e[1]))
            seq = len(ref)
        assert len(q) == len(ref) and bool(q) == bool(ref)
        assert [x for _, _, x in q] == [x for _, _, x in ref]
        if ref:
            assert q[0][2] is ref[0][2] and q[len(ref) - 1][2] is ref[-1][2]
    assert q.strikes() == [x for _, _, x in ref]
