"""Output fingerprints of the 3D step kernel (``_lgvi_kernels.lgvi_advance``) on every path
a change to it must keep bit-identical: the forced-3D steel bar (``bench_realtime``) on
``lgvi-filtered`` (Cayley and exp charts) and ``lgvi`` on every chart (cayley, exp, mean,
mean4; mean6 pinned at both ends), with Kelvin–Voigt losses and drag as shipped and with a pinned and a
clamped end; the 3D presets as planned (``whirling-rod``, ``spinning-rod``,
``glockenspiel-bar``, ``chime-tube``); plus energy and momenta (``diagnostics_every_s``).
sha256 (first 16 hex) of the float64 audio and diagnostics of short renders. Run it on
two trees and compare the lines (``benchmarks/output_hashes.py`` covers the voices,
Synth and Instrument paths).

Run: ``cd <repo> && PYTHONPATH=. python3 benchmarks/output_hashes_3d.py [--quick]``
(``--quick``: the Cayley and exp charts only, the presets skipped).
"""
import dataclasses
import hashlib
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_realtime import forced_3d_steel_bar  # noqa: E402

import reissner_audio as ra  # noqa: E402

DURATION_S = 0.02


def h(*arrays) -> str:
    d = hashlib.sha256()
    for a in arrays:
        if a is not None:
            d.update(np.ascontiguousarray(a, dtype=np.float64).tobytes())
    return d.hexdigest()[:16]


def bar(chart: str, scheme: str, boundary: tuple[str, str] | None = None) -> ra.Scene:
    sc = forced_3d_steel_bar(16)
    beam = sc.beam
    if boundary is not None:
        held = "free" not in boundary
        beam = dataclasses.replace(beam, boundary=ra.Boundary(*boundary, tension_n=20.0 if held else 0.0))
    beam = dataclasses.replace(beam, strain_map=chart)
    over = {"scheme": scheme, "duration_s": DURATION_S, "tail": "cut"}
    return dataclasses.replace(sc, beam=beam, render=dataclasses.replace(sc.render, **over))


def main() -> None:
    quick = "--quick" in sys.argv
    cases = {}
    for chart in ("cayley", "exp"):
        cases[f"bar lgvi-filtered {chart}"] = bar(chart, "lgvi-filtered")
    for chart in ("cayley", "exp") if quick else ("cayley", "exp", "mean", "mean4"):
        cases[f"bar lgvi {chart}"] = bar(chart, "lgvi")
    if not quick:  # (mean6 needs both ends pinned)
        cases["bar lgvi mean6 pinned-pinned"] = bar("mean6", "lgvi", ("pinned", "pinned"))
    cases["bar lgvi pinned-clamped"] = bar("cayley", "lgvi", ("pinned", "clamped"))
    cases["bar lgvi-filtered pinned-free"] = bar("cayley", "lgvi-filtered", ("pinned", "free"))
    for name in () if quick else ("whirling-rod", "spinning-rod", "glockenspiel-bar", "chime-tube"):
        cases[name] = name
    for label, scene in cases.items():
        over = {"render.duration_s": DURATION_S} if isinstance(scene, str) else None
        res = ra.render(scene, over, diagnostics_every_s=1e-3)
        print(f"{label:32s} {res.scheme:14s} x{res.oversample:<3d} {h(res.audio)} {h(res.diagnostics)}", flush=True)


if __name__ == "__main__":
    main()
