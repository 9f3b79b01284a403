"""The Instrument's persistent worker threads (engine/voice_workers.py) against the
ThreadPoolExecutor they replaced (a submit per nonlinear voice and segment), in one run:
wall time of the voices bench melody on 2 threads, alternating the two, and the output
compared bit for bit; writes benchmarks/results/voice_workers_PRESET.json.

Run: ``cd <repo> && PYTHONPATH=. python3 benchmarks/bench_voice_workers.py [--seconds 4]``
"""
import argparse
import json
import sys
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_voices import BASE, FS, melody  # noqa: E402

import reissner_audio as ra  # noqa: E402
from reissner_audio.engine import instrument as inst_mod  # noqa: E402
from reissner_audio.validate.instrument import play  # noqa: E402


def _executor_segment(self, m, out):
    """``Instrument._segment`` as it was: a future per nonlinear voice but the first."""
    f0, heavy, bank = self._frames, self._heavy, self._bank
    if not heavy:
        return _workers_segment(self, m, out)
    futures = [self._executor.submit(v.process, m, f0) for v in heavy[1:]]
    n_freed = bank.advance(m, f0, inst_mod.HOP_FRAMES)
    heavy[0].process(m, f0)
    for f in futures:
        f.result()
    self._mix(m, out)
    self._frames += m
    if n_freed:
        self._free(bank.freed_voices())
    for v in heavy:
        if inst_mod._banked(v):
            bank.enter(v)
    self._changed()


_workers_segment = inst_mod.Instrument._segment


def run(preset: str, seconds: float, executor: bool) -> tuple[float, np.ndarray]:
    inst = ra.Instrument.from_preset(preset, {}, voices=8, threads=2)
    inst.prepare(FS, 256)
    ev = melody(BASE[preset])
    inst.preload(sorted({e[2][0] for e in ev if e[1] == "note_on"}))
    if executor:
        inst._executor = ThreadPoolExecutor(2)
        inst._segment = _executor_segment.__get__(inst)
    t = time.perf_counter()
    y = play(inst, int(seconds * FS), ev, 256)
    dt = time.perf_counter() - t
    inst.close()
    if executor:
        inst._executor.shutdown()
    return dt, y


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seconds", type=float, default=4.0)
    ap.add_argument("--preset", default="glockenspiel-bar")
    args = ap.parse_args()
    times = {"workers": [], "executor": []}
    outs = {}
    for _ in range(2):
        for kind in ("workers", "executor"):
            dt, y = run(args.preset, args.seconds, kind == "executor")
            times[kind].append(dt)
            outs[kind] = y
    same = bool(np.array_equal(outs["workers"], outs["executor"]))
    best = {k: min(v) for k, v in times.items()}
    res = {"preset": args.preset, "seconds": args.seconds, "threads": 2, "wall_s": times,
           "rtf_workers": args.seconds / best["workers"], "rtf_executor": args.seconds / best["executor"],
           "ratio_executor_over_workers": best["executor"] / best["workers"], "bit_identical": same}  # fmt: skip
    for k, v in res.items():
        print(f"{k:28s} {v}")
    out = Path(__file__).resolve().parent / "results" / f"voice_workers_{args.preset}.json"
    out.write_text(json.dumps(res, indent=1))


if __name__ == "__main__":
    main()
