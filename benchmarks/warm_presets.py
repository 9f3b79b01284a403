"""The warm ``reissner-audio render`` of every shipped preset (short: ``--duration``), each
in a fresh subprocess, for this tree and optionally a reference tree (``--before``), in
one run: its wall and CPU time (user + system), best of ``--repeats`` interleaved runs,
and the SHA-256 of the WAV (the trees must agree). What a preset adds to numba's floor
(``numba_floor.py``) beyond its synthesis: the planner (the filtered scheme's pilot,
the mesh partials), the linear models, the kernels it loads.

The caches (numba's and the package's, and Python's bytecode in ``<cache>-pyc``) are
``--cache`` (default a fresh folder per tree; a first, uncounted run of each preset fills
it, which compiles the 3D kernels: minutes).

    python3 benchmarks/warm_presets.py --before /tmp/base_tree --repeats 3

Prints a table and writes ``benchmarks/results/warm_presets.json``.
"""
from __future__ import annotations

import argparse
import hashlib
import sys
import tempfile
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
from bench_startup import TREE, run, write_record  # noqa: E402

PRESETS = ("steel-bar", "chime-tube", "glockenspiel-bar", "hammered-string", "pinned-strip", "ruler-twang",
           "spinning-rod", "steel-string", "whirling-rod")  # fmt: skip


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--before", type=Path, help="a reference source tree (measured first in each round)")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--duration", type=float, default=0.05, help="render.duration_s of every render (s)")
    ap.add_argument("--presets", nargs="+", default=list(PRESETS))
    ap.add_argument("--cache", nargs="+", metavar="DIR", help="numba cache folder per tree (before first)")
    a = ap.parse_args()
    trees = ([("before", a.before)] if a.before else []) + [("after", TREE)]
    res = {p: {} for p in a.presets}
    with tempfile.TemporaryDirectory(prefix="bench-warm-") as tmp:
        caches = a.cache or [str(Path(tmp) / f"cache-{name}") for name, _ in trees]
        if len(caches) != len(trees):
            ap.error("--cache: one folder per tree")
        wav = Path(tmp) / "x.wav"
        for rnd in range(a.repeats + 1):  # round 0 fills the caches
            for p in a.presets:
                for (name, tree), cache in zip(trees, caches):
                    args = ["-m", "reissner_audio", "render", p, "-q", "-o", str(wav), "--set", f"render.duration_s={a.duration}"]
                    wall, _, cpu = run(tree, args, cache)
                    r = res[p].setdefault(name, {})
                    r["sha"] = hashlib.sha256(wav.read_bytes()).hexdigest()[:16]
                    if rnd:
                        r["wall_s"] = min(r.get("wall_s", float("inf")), wall)
                        r["cpu_s"] = min(r.get("cpu_s", float("inf")), cpu)
    names = [n for n, _ in trees]
    print(f"{'preset':18s}" + "".join(f"{n + ' wall':>13s}{n + ' CPU':>12s}" for n in names) + "  WAV")
    for p, r in res.items():
        same = "same" if len({r[n]["sha"] for n in names}) == 1 else "DIFFERENT"
        print(f"{p:18s}" + "".join(f"{r[n]['wall_s']:13.3f}{r[n]['cpu_s']:12.3f}" for n in names) + f"  {same}")
    write_record("warm_presets.json", res)


if __name__ == "__main__":
    main()
