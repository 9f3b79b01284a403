"""The peaks (bytes traced during one ``process()`` call) of the event paths
tests/test_noalloc.py bounds at 4 KiB, as it measures them (numba's per-call store
filled first): the figures of docs/instrument.md, "What process() allocates". Writes
benchmarks/results/noalloc_figures.json.

Run: ``cd <repo> && PYTHONPATH=. python3 benchmarks/noalloc_figures.py``
"""
import json
import sys
import tracemalloc
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent
sys.path.insert(0, str(ROOT.parent / "tests"))
import test_noalloc as T  # noqa: E402

import reissner_audio as ra  # noqa: E402


def main() -> None:
    tracemalloc.start()
    res = {}
    s = ra.Synth.from_preset("steel-bar", {"beam.elements": 12})
    s.prepare(T.FS, 64)
    T._filled(s)
    out = T._rested(s, 64)
    res["plain Synth block"] = max(T._peak(lambda: s.process(64, out=out)) for _ in range(5))
    s.strike(0.1, 1e-3, offset_frames=300)
    res["queued strike coming due"] = T._worst(s, [64] * 10, out)[0]
    g = ra.Instrument.from_preset("glockenspiel-bar", {"beam.elements": 10}, voices=2, threads=1)
    g.prepare(T.FS, 128)
    g.preload([81, 83, 85])
    T._filled(g)
    out = T._rested(g, 128)
    g.note_on(85, 100)
    res["note-on"] = T._peak(lambda: g.process(128, out=out))
    out = T._rested(g, 128)
    g.note_on(83, 100)
    g.process(1, out=out)
    res["free beam's hand-off"] = max(T._peak(lambda: g.process(128, out=out)) for _ in range(40))
    st = ra.Instrument.from_preset("pinned-strip", {"beam.elements": 16}, voices=1, threads=1)
    st.prepare(T.FS, 128)
    st.preload([50])
    T._filled(st)
    out = T._rested(st, 128)
    st.note_on(50, 30)
    st.process(128, out=out)
    st.note_on(50, 30)
    res["re-strike of a nonlinear voice"] = T._peak(lambda: st.process(128, out=out))
    v = st.voice(50)
    while v.mode != "linear":
        st.process(128, out=out)
    st.note_on(50, 30)
    res["re-strike of a linear voice"] = T._peak(lambda: st.process(128, out=out))
    g2 = ra.Instrument.from_preset("glockenspiel-bar", {"beam.elements": 10}, voices=3, threads=2)
    g2.prepare(T.FS, 128)
    g2.preload([81, 83, 85])
    T._filled(g2)
    out = T._rested(g2, 128)
    for n in (81, 83, 85):
        g2.note_on(n, 127)
    g2.process(1, out=out)
    res["3 nonlinear voices, 2 threads"] = max(T._peak(lambda: g2.process(127 if g2.frames_done % 128 else 128, out=out))
                                              for _ in range(12))  # fmt: skip
    g2.close()
    for k, x in res.items():
        print(f"{k:34s} {x:6d} B")
    (ROOT / "results").mkdir(exist_ok=True)
    (ROOT / "results" / "noalloc_figures.json").write_text(json.dumps(res, indent=1))


if __name__ == "__main__":
    main()
