"""Does the mean strain chart need fewer elements than Cayley for 1 cent below 5 kHz?
(issue 10, goal 2; docs/theory.md §15.7). One run, printed, and written to
``benchmarks/results/mean_chart_mesh.json``.

For the free–free ``steel-bar`` and the clamped–free ``whirling-rod`` (their beams, N
over a ladder), with ``strain_map`` = cayley, exp and mean: the worst bending partial
below 5 kHz of the linear model (the mesh error, cents) against exact Timoshenko
(``tests/test_preset_tuning.py``'s references, ``tests/reference_solutions.py``), and
that error plus ``lgvi-filtered``'s own step error at K = 1 and 2 (48 kHz; its exact
phase, flat by about ``(ωΔt)⁴/576``, docs/theory.md §15.4); then the smallest N within 1
cent and within the planner's 80 % of it. Also the largest relative difference of the
charts' stiffness matrices (every family): on a straight unstressed beam the three
charts have the same strain Jacobian at rest and no prestress, so the same linear model.
Last, the rod's beam with both ends free: what its clamp costs.

Run from the repository root (about a minute):  PYTHONPATH=. python3 benchmarks/mean_chart_mesh.py [--out PATH]
"""
import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse  # noqa: E402
import dataclasses  # noqa: E402
import datetime  # noqa: E402
import json  # noqa: E402
import math  # noqa: E402
import sys  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402
from _common import RESULTS, environment  # noqa: E402

from reissner_audio.model.linear import linear_model  # noqa: E402
from reissner_audio.presets.loader import load_preset  # noqa: E402
from reissner_audio.schemes.filtered import signed_warp  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
from test_preset_tuning import exact_frequencies_hz, family_frequencies_hz  # noqa: E402  (the exact references)

PRESETS = ("steel-bar", "whirling-rod")
CHARTS = ("cayley", "exp", "mean")
LADDER = (8, 12, 16, 24, 32, 48, 64, 88, 96, 128)
BAND_HZ = 5000.0
FS_HZ = 48000.0


def worst(cents: np.ndarray) -> float:
    return float(cents[np.argmax(np.abs(cents))])


def errors(beam) -> dict:
    """Worst bending partial below 5 kHz (cents): mesh alone, and with the filtered step at K = 1, 2."""
    exact = exact_frequencies_hz(beam, "bend2", 40)
    exact = exact[exact < BAND_HZ]
    f = family_frequencies_hz(beam, "bend2")[: len(exact)]
    mesh = 1200 * np.log2(f / exact)
    out = {"mesh": worst(mesh), "at_hz": float(exact[np.argmax(np.abs(mesh))])}
    for k in (1, 2):
        step = 1200 * np.log2(1.0 + signed_warp(2 * math.pi * f / (FS_HZ * k)))
        out[f"filtered_K{k}"] = worst(mesh + step)
    return out


def write_figures(result: dict, out: str, script: str) -> None:
    """Add the machine, date and command to ``result`` and write it as JSON to ``out``
    (``_common.write_result`` without its real-time-factor note: no timing here)."""
    result["env"] = environment()
    result["date"] = datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds")
    result["command"] = f"cd <repo> && PYTHONPATH=. python3 benchmarks/{script}"
    path = Path(out)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(result, indent=2) + "\n")
    print(f"wrote {path}")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default=str(RESULTS / "mean_chart_mesh.json"))
    args = ap.parse_args(argv)
    result = {"presets": {}}
    for preset in PRESETS:
        base = load_preset(preset).beam
        rows = {}
        print(f"{preset} ({base.boundary.left}-{base.boundary.right}): worst bending partial below 5 kHz, cents")
        print(f"  {'N':>4} {'chart':>7} {'mesh':>9} {'at Hz':>7} {'filt K=1':>9} {'filt K=2':>9}  max|ΔK|/|K| vs cayley")
        for n in LADDER:
            stiff = {}
            for chart in CHARTS:
                beam = dataclasses.replace(base, elements=n, strain_map=chart)
                stiff[chart] = linear_model(beam).stiffness_matrix
                e = errors(beam)
                d = float(np.abs(stiff[chart] - stiff["cayley"]).max() / np.abs(stiff["cayley"]).max())
                e["stiffness_vs_cayley"] = d
                rows.setdefault(chart, {})[n] = e
                print(f"  {n:>4} {chart:>7} {e['mesh']:>+9.3f} {e['at_hz']:>7.0f} {e['filtered_K1']:>+9.3f}"
                      f" {e['filtered_K2']:>+9.3f}  {d:.1e}")  # fmt: skip
        smallest = {}
        for chart in CHARTS:
            for key in ("mesh", "filtered_K1", "filtered_K2"):
                for tol in (1.0, 0.8):
                    fit = [n for n in LADDER if abs(rows[chart][n][key]) <= tol]
                    smallest[f"{chart} {key} <= {tol:g} c"] = fit[0] if fit else None
        print("  smallest N: " + ", ".join(f"{k}: {v}" for k, v in smallest.items() if k.startswith("cayley")))
        same = all(smallest[k] == smallest[k.replace("cayley", c)] for k in smallest if k.startswith("cayley") for c in CHARTS)
        print(f"  the same N for every chart: {same}")
        result["presets"][preset] = {"rows": rows, "smallest_n": smallest, "same_n_for_every_chart": same}
    # what sets the cantilever's mesh: the same rod with both ends free (Cayley)
    rod = load_preset("whirling-rod").beam
    free = {}
    for n in (32, 88):
        beam = dataclasses.replace(rod, elements=n, boundary=dataclasses.replace(rod.boundary, left="free", right="free"))
        free[n] = errors(beam)["mesh"]
    print("whirling-rod's beam free-free, mesh: " + ", ".join(f"N = {n}: {e:+.3f} c" for n, e in free.items()))
    result["whirling_rod_free_free_mesh_cents"] = free
    write_figures(result, args.out, "mean_chart_mesh.py")


if __name__ == "__main__":
    main()
