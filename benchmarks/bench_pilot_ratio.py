"""The pilot's ``hidden_potential_ratio`` of ``"lgvi-planar-filtered"`` (docs/theory.md
§15.6; the pilot calls it ~10 times per step it tries): the banded in-plane solve the
scheme uses against the dense solve over all 6N stresses it replaced, on one state of
the steel bar, in one run. Prints µs per call and the ratio; writes
``benchmarks/results/pilot_ratio.json``.

    PYTHONPATH=. python3 benchmarks/bench_pilot_ratio.py [--elements 32 64] [--calls 40]
"""
from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np
import scipy.linalg

import reissner_audio as ra
from reissner_audio.model._rows import element_strains
from reissner_audio.schemes.planar_filtered import PlanarFilteredScheme


def dense_ratio(s: PlanarFilteredScheme) -> float:
    """The replaced code: a dense solve with the 3D filter operator."""
    b = s.beam
    e = element_strains(s.q, s.r, b.strain_map_code) / b.spacing_m - b.stress_free_strain[None, :]
    sigma = (b.stiffness[None, :] * e).ravel()
    filtered = s._s * scipy.linalg.solve(s._A, sigma / s._s, assume_a="pos")
    return float(e.ravel() @ sigma) / float(e.ravel() @ filtered)


def per_call_us(f, calls: int) -> float:
    f()  # compiled / warmed outside the timing
    best = np.inf
    for _ in range(3):
        t0 = time.perf_counter()
        for _ in range(calls):
            f()
        best = min(best, (time.perf_counter() - t0) / calls)
    return best * 1e6


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--elements", type=int, nargs="+", default=[32, 64])
    ap.add_argument("--calls", type=int, default=40)
    args = ap.parse_args()
    rows = []
    for n in args.elements:
        beam = ra.load_preset("steel-bar", {"beam.elements": n}).beam
        s = PlanarFilteredScheme(beam, 1.0 / 48_000)
        v = np.zeros((beam.nodes, 6))
        v[: beam.nodes // 4, 4] = 5.0
        s.set_velocity(v)
        s.advance(5)
        banded, dense = per_call_us(s.hidden_potential_ratio, args.calls), per_call_us(lambda: dense_ratio(s), args.calls)
        rel = abs(s.hidden_potential_ratio() / dense_ratio(s) - 1.0)
        rows.append({"elements": n, "banded_us": banded, "dense_us": dense, "speedup": dense / banded, "rel_diff": rel})
        print(f"N = {n:3d}: banded {banded:8.1f} µs, dense {dense:8.1f} µs per call: {dense / banded:5.1f}x (ratios differ by {rel:.1e})")
    out = Path(__file__).resolve().parent / "results" / "pilot_ratio.json"
    out.write_text(json.dumps(rows, indent=1) + "\n")


if __name__ == "__main__":
    main()
