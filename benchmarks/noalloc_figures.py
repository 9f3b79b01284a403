"""The peaks (bytes traced during one ``process()`` call) of the event paths
tests/test_noalloc.py bounds at 4 KiB, as it measures them (numba's per-call store
filled first): the figures of docs/instrument.md, "What process() allocates". Writes
benchmarks/results/noalloc_figures.json.

Run: ``cd <repo> && PYTHONPATH=. python3 benchmarks/noalloc_figures.py [--step-switch]``
(``--step-switch``: a ``render.step_switch`` run's switch blocks alone, into
benchmarks/results/noalloc_step_switch.json).
"""
import json
import sys
import tracemalloc
from pathlib import Path


ROOT = Path(__file__).resolve().parent
sys.path.insert(0, str(ROOT.parent / "tests"))
import test_noalloc as T  # noqa: E402

import reissner_audio as ra  # noqa: E402


def _re_strike(overrides: dict, until: str, explicit: bool = False) -> int:
    """The peak of the block a re-strike of the pinned strip's note 50 comes due in, its
    voice first run until ``until`` (``explicit``: on the explicit schemes, as the KC test)."""
    from reissner_audio.engine import instrument as instrument_mod

    saved = instrument_mod.LEAPFROG_SCHEMES
    if explicit:
        instrument_mod.LEAPFROG_SCHEMES = ("lgvi", "lgvi-planar", "modal-leapfrog")
    try:
        st = ra.Instrument.from_preset("pinned-strip", overrides, voices=1, threads=1)
        st.prepare(T.FS, 128)
        st.preload([50])
    finally:
        instrument_mod.LEAPFROG_SCHEMES = saved
    return T._re_strike_peak(T._filled(st), 50, 30, until, 5000)[0]


def _synth_figures(res: dict, overrides: dict, label: str) -> None:
    """A plain block's peak and a queued strike's coming due, of the steel bar with ``overrides``."""
    s = ra.Synth.from_preset("steel-bar", overrides)
    s.prepare(T.FS, 64)
    T._filled(s)
    out = T._rested(s, 64)
    res[f"plain {label}block"] = max(T._peak(lambda: s.process(64, out=out)) for _ in range(5))
    s.strike(0.1, 1e-3, offset_frames=300)
    res[f"{label}queued strike coming due"] = T._worst(s, [64] * 10, out)[0]


def main() -> None:
    tracemalloc.start()
    res = {}
    for k, peak in sorted(T.step_switch_peaks().items()):  # (render.step_switch: the hand-over's blocks)
        res[f"step switch {'down to K = 1' if k == 1 else 'back up (a queued strike)'}"] = peak
    if "--step-switch" in sys.argv:  # those alone
        return _report(res, "noalloc_step_switch.json")
    _synth_figures(res, {"beam.elements": 12}, "")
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
    res["re-strike of a KC voice"] = _re_strike(T.KC_STRIP, "kc", explicit=True)
    res["re-strike of a modal linear voice"] = _re_strike(T.MODAL_STRIP, "linear")
    peak, carried = T._re_strike_peak(g, 83, 100, "linear", 60)
    assert carried
    res["re-strike of a carried linear voice"] = peak
    _synth_figures(res, {"beam.elements": 12, "render.scheme": "intrinsic"}, "intrinsic: ")
    for threads in (1, 2):  # the same three voices' blocks (tests/test_noalloc.py bounds the difference by a dispatch)
        g2 = ra.Instrument.from_preset("glockenspiel-bar", {"beam.elements": 10}, voices=3, threads=threads)
        g2.prepare(T.FS, 128)
        g2.preload([81, 83, 85])
        T._filled(g2)
        out = T._rested(g2, 128)
        for n in (81, 83, 85):
            g2.note_on(n, 127)
        g2.process(1, out=out)
        res[f"3 voices, {threads} thread{'s' if threads > 1 else ''}"] = max(
            T._peak(lambda: g2.process(127 if g2.frames_done % 128 else 128, out=out)) for _ in range(12))  # fmt: skip
        g2.close()
    _report(res, "noalloc_figures.json")


def _report(res: dict, name: str) -> None:
    for k, x in res.items():
        print(f"{k:38s} {x:6d} B")
    (ROOT / "results").mkdir(exist_ok=True)
    (ROOT / "results" / name).write_text(json.dumps(res, indent=1))


if __name__ == "__main__":
    main()
