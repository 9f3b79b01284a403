"""Building a voice: the wall time of ``Instrument.from_preset("pinned-strip").preload([50, 62],
[60, 90, 119])`` (six velocity classes, each its own K) and of 12 more velocities of the same
notes (classes whose K one of those has, or new ones), in a fresh process per measurement,
with the kernels compiled (numba's cache warm) and the planner's on-disk memo (``_memo``) warm
or empty (the first time a note is ever played on this machine). Each tree given is measured in
turn, ``--repeats`` times, interleaved (the machine is shared: compare within one run).

Run: ``cd <repo> && PYTHONPATH=. python3 benchmarks/bench_voice_build.py [--before /path/to/other/tree]``
(writes ``benchmarks/results/voice_build.json``; docs/instrument.md, "Building a voice").
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import RESULTS, write_result  # noqa: E402

CHILD = r"""
import json, time
import reissner_audio as ra
from reissner_audio.engine import synth as synth_mod
prepares = []
real = synth_mod.Synth.prepare
synth_mod.Synth.prepare = lambda self, *a, **kw: prepares.append(1) or real(self, *a, **kw)
inst = ra.Instrument.from_preset("pinned-strip", threads=1)
inst.prepare(48000, 256)
n0 = len(prepares)
t = time.perf_counter(); inst.preload([50, 62], [60, 90, 119]); first = time.perf_counter() - t
n1 = len(prepares)
t = time.perf_counter(); inst.preload([50, 62], [127, 110, 100, 80, 40, 1]); more = time.perf_counter() - t
print(json.dumps({"six_classes_s": first, "twelve_more_s": more, "prepares_six": n1 - n0, "prepares_more": len(prepares) - n1,
                  "voices": len(inst._voices), "ks": sorted(v.K for v in inst._voices.values())}))
"""


def measure(tree: str, memo: str) -> dict:
    env = {**os.environ, "PYTHONPATH": tree, "REISSNER_AUDIO_CACHE_DIR": memo}
    out = subprocess.run([sys.executable, "-c", CHILD], env=env, capture_output=True, text=True, check=True, cwd=tree)
    return json.loads(out.stdout.strip().splitlines()[-1])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--before", default=None, help="another tree of the repository to measure in the same run")
    ap.add_argument("--repeats", type=int, default=2)
    ap.add_argument("-o", "--output", default=str(RESULTS / "voice_build.json"))
    args = ap.parse_args()
    trees = {"after": str(Path(__file__).resolve().parents[1])}
    if args.before:
        trees = {"before": str(Path(args.before).resolve()), **trees}
    scratch = tempfile.TemporaryDirectory()  # every memo here: nothing written into a tree but numba's cache
    memos = {name: str(Path(scratch.name) / name) for name in trees}
    for name, tree in trees.items():
        measure(tree, memos[name])  # compile (numba's cache) and fill this tree's memo
    rows: dict[str, dict[str, list]] = {name: {"memo warm": [], "memo empty": []} for name in trees}
    for _ in range(args.repeats):
        for name, tree in trees.items():
            rows[name]["memo warm"].append(measure(tree, memos[name]))
            with tempfile.TemporaryDirectory() as empty:
                rows[name]["memo empty"].append(measure(tree, empty))
    load = os.getloadavg()
    for name, by in rows.items():
        for memo, runs in by.items():
            six = [r["six_classes_s"] for r in runs]
            more = [r["twelve_more_s"] for r in runs]
            r = runs[0]
            print(f"{name:6s} {memo:10s}: six classes {min(six):6.2f} s ({min(six) / 6:.2f} s a voice), 12 more {min(more):6.2f} s; "
                  f"synths prepared {r['prepares_six']} + {r['prepares_more']}, voices {r['voices']}, K {r['ks']}")
    print(f"load average {load[0]:.1f} {load[1]:.1f} {load[2]:.1f} (best of {args.repeats})")
    write_result({"trees": trees, "runs": rows, "load_average": load}, args.output, "bench_voice_build.py", None)
    scratch.cleanup()


if __name__ == "__main__":
    main()
