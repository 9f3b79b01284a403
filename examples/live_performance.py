"""A live performance on the steel bar through the block API: strikes along z, then one
along y that takes the motion out of the plane, rendered in 64-sample blocks as a
plugin host would, with the time each block took against its budget.

The bar is struck and heard along z, so the synth runs it on the planar scheme
(``lgvi-planar``, the scene turned into x–y) at the 3D scheme's step; the strike along
y moves its state into ``lgvi`` and the performance goes on in 3D. The print shows the
scheme, the real-time factor and the 99th-percentile block time of each part.

Run from the repository root (a few seconds)::

    python examples/live_performance.py [--out DIR]   (writes DIR/live.wav, default out/)
"""
from __future__ import annotations

import argparse
from pathlib import Path
import time

import numpy as np

import reissner_audio as ra
from reissner_audio.audio.wav_io import write_wav

FS = 48_000
BLOCK = 64
#: (time s, position m, impulse N·s, direction): the last one leaves the x–z plane
STRIKES = ((0.0, 0.02, 2e-3, (0, 0, 1)), (0.5, 0.31, 1e-3, (0, 0, 1)), (1.0, 0.13, 1.5e-3, (0, 0, 1)),
           (1.5, 0.41, 2e-3, (0, 1, 0)))  # fmt: skip
DURATION_S = 2.5


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="out", metavar="DIR", help="folder of live.wav (normalised to -1 dBFS; default out/)")
    args = ap.parse_args()
    wav = Path(args.out).expanduser() / "live.wav"
    wav.parent.mkdir(parents=True, exist_ok=True)
    scene = ra.load_preset("steel-bar", {"excitation": []})  # every strike is live here
    synth = ra.Synth(scene)
    synth.prepare(FS, BLOCK)
    n_blocks = int(DURATION_S * FS) // BLOCK
    out = np.zeros((n_blocks * BLOCK, synth.n_channels))
    times = np.zeros(n_blocks)
    schemes = []
    pending = list(STRIKES)
    for b in range(n_blocks):
        start = b * BLOCK
        while pending and pending[0][0] * FS < start + BLOCK:  # due in this block
            t, pos, imp, d = pending.pop(0)
            synth.strike(pos, imp, direction=d, offset_frames=max(0, int(round(t * FS)) - start))
        t0 = time.perf_counter()
        synth.process(BLOCK, out=out[start : start + BLOCK])
        times[b] = time.perf_counter() - t0
        schemes.append(synth.scheme_name)
    budget_ms = 1e3 * BLOCK / FS
    for name in dict.fromkeys(schemes):
        sel = np.array([s == name for s in schemes])
        ms = 1e3 * times[sel]
        print(f"{name:<12} {sel.sum() * BLOCK / FS:5.2f} s of audio: real-time factor {BLOCK / FS / ms.mean() * 1e3:5.2f}, "
              f"p99 block {np.percentile(ms, 99):.3f} ms (budget {budget_ms:.3f})")
    peak = np.abs(out).max()
    write_wav(wav, out * (10 ** (-1 / 20) / peak), FS)
    print(f"wrote {wav}")


if __name__ == "__main__":
    main()
