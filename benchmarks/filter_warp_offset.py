"""The lever the mean chart is not (docs/theory.md §15.7): ``lgvi-filtered``'s own step
error set against the mesh's. Arithmetic on the linear model, then one check by
stepping; printed and written to ``benchmarks/results/filter_warp_offset.json``.

The filter is ``φ(y) = 1/(1 + y/12 + c y²)``: its ``y/12`` cancels the leapfrog's sharp
``z²/24`` and leaves a flat ``z⁴/576`` (§15.4), which adds to the flat mesh of a free
bar. With ``φ(y) = 1/(1 + β y + c y²)`` the step's warp gets a ``z²`` term of the sign
of ``1/12 − β``; where the mesh error grows like it (the free–free bar), a ``β`` offsets
it. ``c`` is either kept (``c = 1.1/144``) or raised with ``β`` so that ``max x φ(x) =
1/(2√c + β)``, the margin below the leapfrog's 4 (§15.4), stays at 3.874. For each
preset beam, N and K: the worst bending partial below 5 kHz (mesh, Cayley; exact
Timoshenko references of ``tests/test_preset_tuning.py``) plus the warp at ``β = 1/12``
and at the best ``β``, and the ``β`` window within the planner's 0.8 cent. Then the
check on the scheme itself (``FilteredLieGroupScheme(filter_beta=β)``, the margin
kept): the kicked free bar's partials, fitted, and the change of the linearised
invariant from a random state (``tests/test_filtered.py``), and the lossless bar struck
twice across at 30× (energy band and drift, momentum).

Run from the repository root (about a minute):  PYTHONPATH=. python3 benchmarks/filter_warp_offset.py [--out PATH]
"""
import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse  # noqa: E402
import dataclasses  # noqa: E402
import math  # noqa: E402
import sys  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402
import scipy.optimize  # noqa: E402
from _common import RESULTS  # noqa: E402
from mean_chart_mesh import write_figures  # noqa: E402

from reissner_audio.audio.excitation import Strike  # noqa: E402
from reissner_audio.model.loads import LoadMap  # noqa: E402
from reissner_audio.presets.loader import load_preset  # noqa: E402
from reissner_audio.schemes.filtered import (  # noqa: E402
    FILTER_C, MAX_FILTERED_X, FilteredLieGroupScheme, margin_kept_c, numerical_phase,
)  # fmt: skip

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
from test_filtered import DT, cents, invariant_deviation, ringing_partials  # noqa: E402  (the kicked bar, stepped)
from test_preset_tuning import exact_frequencies_hz, family_frequencies_hz  # noqa: E402  (the exact references)

CASES = (("steel-bar", (16, 24, 32, 48)), ("whirling-rod", (48, 64, 88)))
FS_HZ = 48000.0
TOL_CENTS = 0.8  # the planner's 80 % of 1 cent (docs/theory.md §12.5)
#: the kicked bar stepped with ``FilteredLieGroupScheme(filter_beta=β)``: (N, β)
RUNS = ((24, None), (24, 0.0753), (32, None), (32, 0.0793))


def c_of(beta: float, keep_margin: bool) -> float:
    return margin_kept_c(beta) if keep_margin else FILTER_C


def warp_cents(z: np.ndarray, beta: float, c: float) -> np.ndarray:
    """Pitch error (cents) of an undamped mode at ``z = ωΔt``: ``cos θ = 1 − x φ(x)/2``."""
    return 1200.0 * np.log2(numerical_phase(z, beta, c) / z)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default=str(RESULTS / "filter_warp_offset.json"))
    args = ap.parse_args(argv)
    result = {"cases": []}
    print(f"shipped filter: beta = 1/12, c = {FILTER_C:.6f}, max x phi = {MAX_FILTERED_X:.3f}")
    print(f"{'beam':>13} {'N':>3} {'K':>2} {'mesh':>7} {'|1/12|':>7} | {'c kept: best β':>14} {'worst':>6} {'max xφ':>6}"
          f" {'β within 0.8 c':>16} | {'margin kept: best β':>19} {'worst':>6} {'β within 0.8 c':>16}")  # fmt: skip
    for preset, ladder in CASES:
        base = load_preset(preset).beam
        for n in ladder:
            beam = dataclasses.replace(base, elements=n)
            exact = exact_frequencies_hz(beam, "bend2", 40)
            exact = exact[exact < 5000.0]
            f = family_frequencies_hz(beam, "bend2")[: len(exact)]
            mesh = 1200.0 * np.log2(f / exact)
            for k in (1, 2):
                z = 2.0 * math.pi * f / (FS_HZ * k)
                row = {"preset": preset, "N": n, "K": k, "mesh_cents": float(mesh[np.argmax(np.abs(mesh))])}
                worst = lambda b, keep: float(np.abs(mesh + warp_cents(z, b, c_of(b, keep))).max())  # noqa: E731
                row["shipped_cents"] = worst(1.0 / 12.0, False)
                text = []
                for keep in (False, True):
                    best = scipy.optimize.minimize_scalar(lambda b: worst(b, keep), bounds=(0.04, 0.2), method="bounded")
                    grid = np.linspace(0.04, 0.2, 1601)
                    ok = grid[[worst(b, keep) <= TOL_CENTS for b in grid]]
                    window = (float(ok.min()), float(ok.max())) if ok.size else None
                    max_xphi = 1.0 / (2.0 * math.sqrt(c_of(best.x, keep)) + best.x)
                    key = "margin_kept" if keep else "c_kept"
                    row[key] = {"best_beta": float(best.x), "worst_cents": float(best.fun), "max_x_phi": max_xphi, "window_0.8c": window}
                    w = f"{window[0]:.4f}–{window[1]:.4f}" if window else "none"
                    text.append(f"{best.x:>14.4f} {best.fun:>6.2f} " + (f"{max_xphi:>6.3f} " if not keep else "") + f"{w:>16}")
                print(f"{preset:>13} {n:>3} {k:>2} {row['mesh_cents']:>+7.2f} {row['shipped_cents']:>7.2f} | "
                      + f" | {'':>5}".join(text))  # fmt: skip
                result["cases"].append(row)
    print("the kicked free bar (small amplitude, K = 1, tests/test_filtered.py) stepped by lgvi-filtered:"
          " its seven partials below 5 kHz against exact Timoshenko, cents")  # fmt: skip
    result["runs"] = []
    for n, beta in RUNS:
        f, f_lin, pred, exact = ringing_partials(n, filter_beta=beta)
        assert DT == 1.0 / FS_HZ
        c = cents(f, exact)
        print(f"  N = {n}, beta = {'1/12' if beta is None else beta}: " + " ".join(f"{x:+.3f}" for x in c)
              + f"   (off its own phase by at most {np.abs(cents(f, pred)).max():.3f})")  # fmt: skip
        result["runs"].append({"N": n, "beta": beta, "cents_vs_exact": c.tolist()})
    print("the linearised invariant (filtered_energy) of the lossless bar, N = 16, K = 1/4 (ω_max Δt ≈ 27), every"
          " node kicked at random: largest relative change over 4800 steps")  # fmt: skip
    result["invariant_deviation"] = {}
    for beta in (None, 0.0753):
        devs = {amp: invariant_deviation(amp, beta) for amp in (1e-4, 1e-5)}
        print(f"  beta = {'1/12' if beta is None else beta}: " + ", ".join(f"{d:.2g} at {a:g}" for a, d in devs.items()))
        result["invariant_deviation"][str(beta)] = devs
    print("the lossless steel bar struck twice across at 30x the preset's strike (z at 0.02 m, y at 0.31 m 3.1 ms"
          " later), K = 1, 0.3 s sampled every 5 ms after 5 ms: energy band and drift, momentum off the impulse")  # fmt: skip
    result["crossing_strikes"] = {}
    for n, beta in RUNS:
        row = crossing_strikes(n, beta)
        result["crossing_strikes"][f"N={n} beta={beta}"] = row
        print(f"  N = {n}, beta = {'1/12' if beta is None else beta}: band {row['energy_band']:.3%}, drift"
              f" {row['energy_drift']:+.2%}, linear {row['linear_momentum_error']:.1e}, angular"
              f" {row['angular_momentum_drift']:.1e} of the impulse; V/V_dt at the end {row['hidden_ratio']:.4f}")  # fmt: skip
    write_figures(result, args.out, "filter_warp_offset.py")


def crossing_strikes(n: int, beta, strength: float = 30.0, duration_s: float = 0.3) -> dict:
    """``tests/test_filtered.py``'s crossing strikes on the scheme itself (no ``Synth``,
    which builds the shipped filter): two raised-cosine strikes of 0.2 ms across the bar."""
    beam = dataclasses.replace(load_preset("steel-bar").beam, elements=n, losses=None)
    s = FilteredLieGroupScheme(beam, DT, filter_beta=beta)
    imp = 2e-3 * strength
    loads = LoadMap.empty()
    strikes = (Strike(time_s=0.0, position_m=0.02, direction=(0, 0, 1), impulse_ns=imp, duration_s=2e-4),
               Strike(time_s=0.0031, position_m=0.31, direction=(0, 1, 0), impulse_ns=imp, duration_s=2e-4))  # fmt: skip
    for ch, st in enumerate(strikes):
        loads.add(beam, st.position_m, st.direction, ch)
    s.set_loads(loads)
    block = 240  # 5 ms
    sig = np.zeros((2, block))
    rows = []
    for b in range(int(round(duration_s * FS_HZ / block))):
        for ch, st in enumerate(strikes):
            st.fill(b * block, DT, sig[ch])
        s.advance(block, sig)
        d = s.diagnostics()
        rows.append([d.energy_j, *d.angular_momentum, *d.linear_momentum])
    rows = np.array(rows)[1:]  # both strikes are over by 5 ms
    E, L, P = rows[:, 0], rows[:, 1:4], rows[:, 4:]
    fifth = max(1, len(E) // 5)
    return {"energy_band": float(np.ptp(E) / E.mean()), "energy_drift": float((E[-fifth:].mean() - E[:fifth].mean()) / E.mean()),
            "linear_momentum_error": float(np.abs(P - [0.0, imp, imp]).max() / imp),
            "angular_momentum_drift": float(np.abs(L - L[0]).max() / (imp * beam.length_m)),
            "hidden_ratio": s.hidden_potential_ratio()}  # fmt: skip


if __name__ == "__main__":
    main()
