"""Output fingerprints: sha256 (first 16 hex) of the raw float64 output of paths a change
must keep bit-identical — the voices bench melody on glockenspiel-bar (a free beam) and
pinned-strip (held, 24 elements), 3.5 s; steel-bar as a Synth with queued and live strikes
in blocks of mixed sizes; steel-bar on ``render.model = "auto"`` with a queued strike;
steel-bar as an Instrument with re-strikes and a note-off. Run it on two commits and
compare the lines (with ``sha256sum`` of ``reissner-audio render steel-bar``'s WAV).

Run: ``cd <repo> && PYTHONPATH=. python3 benchmarks/output_hashes.py``
"""
import hashlib
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_voices import BASE, FS, melody  # noqa: E402

import reissner_audio as ra  # noqa: E402
from reissner_audio.validate.instrument import play  # noqa: E402


def h(a):
    return hashlib.sha256(np.ascontiguousarray(a).tobytes()).hexdigest()[:16]


def main() -> None:
    res = {}
    for preset, over in (("glockenspiel-bar", {}), ("pinned-strip", {"beam.elements": 24})):
        inst = ra.Instrument.from_preset(preset, over, voices=8, threads=1)
        inst.prepare(FS, 256)
        res["melody " + preset] = h(play(inst, int(3.5 * FS), melody(BASE[preset]), 256))
    s = ra.Synth.from_preset("steel-bar")  # queued strikes, a live one, blocks of mixed sizes
    s.prepare(48_000, 256)
    s.strike(0.1, 2e-3, offset_frames=5000)
    s.strike(0.2, 1e-3, offset_frames=9000)
    out, done = np.zeros((24_000, s.n_channels)), 0
    for i, m in enumerate([256] * 40 + [100, 7, 0, 256] * 30):
        if i == 20:
            s.strike(0.3, 1e-3, offset_frames=3)
        m = min(m, 24_000 - done)
        s.process(m, out=out[done : done + m])
        done += m
    s.process(24_000 - done, out=out[done:])
    res["steel-bar synth queued"] = h(out)
    s = ra.Synth.from_preset("steel-bar", {"render.model": "auto"})
    s.prepare(48_000, 256)
    s.strike(0.1, 2e-3, offset_frames=20_000)
    res["steel-bar auto queued"] = h(s.process(40_000, out=np.zeros((40_000, s.n_channels))))
    inst = ra.Instrument.from_preset("steel-bar", {}, voices=2, threads=1)
    inst.prepare(48_000, 128)
    ev = [(128 * i + 5, "note_on", (60 + i // 100, 100)) for i in (0, 100, 200)] + [(128 * 150, "note_off", (60,))]
    res["steel-bar instrument"] = h(play(inst, 48_000, ev, 128))
    for k, v in res.items():
        print(f"{k:28s} {v}")


if __name__ == "__main__":
    main()
