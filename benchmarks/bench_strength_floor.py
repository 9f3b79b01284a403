"""Why strikes below ``MIN_STRENGTH`` (1e-100 N·s) are refused (issue 14, item 12).

Times the same render (steel-bar, 16 elements, 0.25 s in 256-frame blocks, best of 3)
with the preset's impulse (2e-3 N·s), the floor (1e-100) and the issue's 1e-300 (built
past the validation, as the package accepted it before), on ``modal-leapfrog`` (linear)
and ``lgvi`` (nonlinear); prints the time ratios against 2e-3 and the count of subnormal
numbers in the output, and writes ``benchmarks/results/strength_floor.json``.

Run from the repository root::

    PYTHONPATH=. python3 benchmarks/bench_strength_floor.py
"""
import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import dataclasses  # noqa: E402
import json  # noqa: E402
import time  # noqa: E402

import numpy as np  # noqa: E402
from _common import RESULTS, environment  # noqa: E402

import reissner_audio as ra  # noqa: E402

IMPULSES = (2e-3, 1e-100, 1e-300)
SCHEMES = (("modal-leapfrog", "linear"), ("lgvi", "nonlinear"))


def _strike(base: ra.Strike, impulse: float) -> ra.Strike:
    """``base`` with ``impulse``, bypassing the floor (the state before the fix)."""
    s = dataclasses.replace(base, impulse_ns=2e-3)
    object.__setattr__(s, "impulse_ns", float(impulse))
    return s


def one(scheme: str, model: str, impulse: float) -> dict:
    scene = ra.load_preset("steel-bar", {"beam.elements": 16, "render.scheme": scheme, "render.model": model,
                                         "render.duration_s": 0.25})  # fmt: skip
    scene = dataclasses.replace(scene, excitations=(_strike(scene.excitations[0], impulse),))
    n = int(0.25 * 48_000)
    best = float("inf")
    out = np.zeros((n, 2))
    for _ in range(3):
        synth = ra.Synth(scene)
        synth.prepare(48_000, 256)
        t0 = time.perf_counter()
        for start in range(0, n, 256):
            m = min(256, n - start)
            synth.process(m, out=out[start:start + m])
        best = min(best, time.perf_counter() - t0)
    a = np.abs(out)
    return {"scheme": scheme, "impulse_ns": impulse, "seconds": best,
            "subnormal_samples": int(np.count_nonzero((a > 0) & (a < np.finfo(np.float64).tiny)))}  # fmt: skip


def main() -> None:
    rows = []
    for scheme, model in SCHEMES:
        one(scheme, model, 2e-3)  # compile
        ref = None
        for imp in IMPULSES:
            r = one(scheme, model, imp)
            ref = r["seconds"] if ref is None else ref
            r["ratio"] = r["seconds"] / ref
            rows.append(r)
            print(f"{scheme:<15} impulse {imp:<8g} {r['seconds'] * 1e3:8.1f} ms  {r['ratio']:6.2f}x  "
                  f"{r['subnormal_samples']} subnormal samples")  # fmt: skip
    RESULTS.mkdir(exist_ok=True)
    path = RESULTS / "strength_floor.json"
    path.write_text(json.dumps({"environment": environment(), "rows": rows}, indent=1))
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
