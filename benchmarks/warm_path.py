"""Where a warm ``render`` spends its CPU time, in one process: the imports (NumPy and
numba, then the package; numba's typing and lowering registries, which numba installs
before a cached kernel loads and which import ``scipy.linalg``, are skipped by the package's
loader since session 11: the script says whether they or SciPy were imported),
the preset and the planning (``info``'s figures, the linear models' eigen-solves or the
memo's results), ``Synth.prepare`` (the kernel loads), the synthesis and the WAV. Also every kernel loaded from numba's cache, with its CPU
time. Run it twice: the first run fills the caches (numba's and Python's bytecode).

    PYTHONPATH=. python3 benchmarks/warm_path.py steel-bar

Prints a table (CPU s: a shared machine inflates wall time more) and writes
``benchmarks/results/warm_path.json``.
"""
from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("preset", nargs="?", default="steel-bar")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    ap.add_argument("--info", action="store_true",
                    help="also compute info's figures (the CLI's progress-bar estimate on a terminal; imports scipy.sparse)")
    a = ap.parse_args()
    cpu = time.process_time
    phases: dict[str, float] = {}
    t = cpu()
    import numba
    import numpy  # noqa: F401

    from numba.core import caching

    phases["import numpy, numba"] = cpu() - t
    loads: list[tuple[str, float]] = []
    load_overload = caching.Cache._load_overload  # (the package's loader calls it without numba's refresh)

    def timed_load(self, sig, target_context):
        t0 = cpu()
        cres = load_overload(self, sig, target_context)
        f = self._py_func
        loads.append((f"{f.__module__}.{f.__qualname__}", cpu() - t0))
        return cres

    caching.Cache._load_overload = timed_load
    t = cpu()
    from reissner_audio.cli._common import _overrides
    from reissner_audio.cli.main import build_parser, scene_info
    from reissner_audio.engine.renderer import BLOCK_FRAMES, Synth, render_to_wav
    from reissner_audio.presets.loader import load_preset

    build_parser()
    phases["import the package"] = cpu() - t
    t = cpu()
    scene = load_preset(a.preset, _overrides(a.set))
    if a.info:
        scene_info(scene)
    phases["preset" + (", info and planning" if a.info else "")] = cpu() - t
    t = cpu()
    Synth(scene).prepare(scene.render.sample_rate_hz, BLOCK_FRAMES, warm_3d=False)
    phases["Synth.prepare (planning, kernel loads)"] = cpu() - t
    out = HERE / "results" / "warm_path.wav"
    out.parent.mkdir(exist_ok=True)
    t = cpu()
    result = render_to_wav(scene, out)
    phases["render (prepare again, synthesis, WAV)"] = cpu() - t
    out.unlink()
    print(f"{'CPU s':>7}  phase")
    for k, v in phases.items():
        print(f"{v:7.3f}  {k}")
    print(f"{sum(phases.values()):7.3f}  in all; synthesis {result.wall_time_s:.3f} s wall "
          f"({result.audio.shape[0] / result.sample_rate_hz:.2f} s of audio)")
    heavy = sorted(m for m in sys.modules if m in ("numba.np.arraymath", "scipy.linalg", "scipy.sparse", "scipy.optimize"))
    print(f"imported by the render: {', '.join(heavy) or 'none of numba.np.arraymath, scipy.linalg, scipy.sparse, scipy.optimize'}")
    print(f"{len(loads)} kernels loaded from numba's cache:")
    for name, v in loads:
        print(f"{v:7.3f}  {name}")
    record = {"command": " ".join(sys.argv), "load_average": os.getloadavg(), "numba": numba.__version__,
              "phases_cpu_s": phases, "synthesis_wall_s": result.wall_time_s,
              "kernel_loads_cpu_s": [[n, v] for n, v in loads], "heavy_imports": heavy}  # fmt: skip
    (HERE / "results" / "warm_path.json").write_text(json.dumps(record, indent=2))
    print(f"load average {os.getloadavg()}; wrote benchmarks/results/warm_path.json")


if __name__ == "__main__":
    main()
