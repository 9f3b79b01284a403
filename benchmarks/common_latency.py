"""Each K's own latency, one latency ``D`` for all, or ``D + 1/K`` (``Instrument(common_latency=True)``
since session 11): what each reads (docs/instrument.md, "One time for every K").

* ``aligned``: strip note 62 (16 elements) at velocity 70 on its class's K = 2 against the note kept
  nonlinear on velocity 127's K = 3, the waveform difference (dB of the peak; the test of
  ``tests/test_voice_build.py``);
* ``reading``: the worst partial below 5 kHz (cents) of the strip's switching voice (12 elements,
  no KC phase, the fold-free K off: K = 2) against the all-nonlinear one, and their tail difference
  after the hand-off — ``tests/test_instrument.py::test_a_held_strip_on_the_filtered_scheme_hands_off_straight_to_the_linear_model_inaudibly``
  (its 1-cent bound read 1.04 with ``D`` once).

``D`` alone is :data:`D_ONLY`: the decimator's delay made ``D`` again (one step early for every K).

Run: ``cd <repo> && PYTHONPATH=. python3 benchmarks/common_latency.py`` (writes
``benchmarks/results/common_latency.json``).
"""
from __future__ import annotations

import argparse
import contextlib
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import RESULTS, write_result  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
from _spectra import partial_errors_cents  # noqa: E402  (the voice tests' partial measurement)

import reissner_audio as ra  # noqa: E402
import reissner_audio.schemes.filtered as filtered  # noqa: E402
from reissner_audio.audio import decimate  # noqa: E402
from reissner_audio.validate.instrument import play  # noqa: E402

FS = 48_000
LOSSES = {"beam.loss.t60_low_s": 0.4, "beam.loss.t60_high_s": 0.3}
D_ONLY = "D"


@contextlib.contextmanager
def latency(kind: str):
    """``own`` (each K's filter), ``D`` (padded to D) or ``D+1/K`` (the shipped common latency)."""
    real = decimate.Decimator.__init__

    def one_step_early(self, factor, n, fs, *a, latency_frames=None, **k):
        if latency_frames is not None and factor >= 2:
            latency_frames -= 1.0 / factor
        real(self, factor, n, fs, *a, latency_frames=latency_frames, **k)

    if kind == D_ONLY:
        decimate.Decimator.__init__ = one_step_early
    try:
        yield kind != "own"
    finally:
        decimate.Decimator.__init__ = real


def _note(over, common, velocity, switching=True):
    inst = ra.Instrument.from_preset("pinned-strip", over, voices=2, threads=1, switching=switching, common_latency=common)
    inst.prepare(FS, 256)
    return inst, play(inst, FS * 2 // 5, [(0, "note_on", (62, velocity))], 256)


def measure(kind: str) -> dict:
    with latency(kind) as common:
        over = {"beam.elements": 16, **LOSSES}
        _, a = _note(over, common, 70)
        _, b = _note({**over, "instrument.velocity_class_db": 0.0}, common, 70, switching=False)
        aligned = 20 * np.log10(np.abs(a - b).max() / np.abs(b).max())
        saved, filtered.FOLD_FLOOR_HZ = filtered.FOLD_FLOOR_HZ, 0.0
        try:
            over = {"beam.elements": 12, **LOSSES, "instrument.kc_shift_cents": 0.0}
            inst, a = _note(over, common, 70)
            _, b = _note(over, common, 70, switching=False)
        finally:
            filtered.FOLD_FLOOR_HZ = saved
        sw = int(round(inst.voice_time_s()["nonlinear"] * FS))
        worst = max(abs(e) for e in partial_errors_cents(a[:, 0], b[:, 0], FS))
        tail = 20 * np.log10(np.abs(a - b)[sw:].max() / np.abs(b).max())
        return {"latency": kind, "K": inst.voice(62).K, "latency_frames": inst.voice(62).synth.latency_frames,
                "aligned_db": float(aligned), "worst_partial_cents": float(worst), "tail_db": float(tail)}  # fmt: skip


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("-o", "--output", default=str(RESULTS / "common_latency.json"))
    args = ap.parse_args(argv)
    rows = []
    for kind in ("own", D_ONLY, "D+1/K"):
        r = measure(kind)
        rows.append(r)
        write_result({"benchmark": "common-latency", "rows": rows}, args.output, "common_latency.py", argv)
        print(f"{kind:<6} K = {r['K']} latency {r['latency_frames']:.3f} frames: K = 2 against K = 3 {r['aligned_db']:.1f} dB; "
              f"hand-off worst partial {r['worst_partial_cents']:.3f} cent, tail {r['tail_db']:.1f} dB", flush=True)


if __name__ == "__main__":
    main()
