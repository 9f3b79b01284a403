"""Does a floored filter make ``whirling-rod`` stable at one step per sample
(docs/theory.md §15.11)? ``φ(y) = (1 + a y)/(1 + b y + c y²)`` keeps the stiff modes at
``x φ(x) → floor`` instead of softening them to ``≈ 1/(c x) → 0``, with the shipped
margin ``max x φ = 3.874`` and the same ``β = b − a``
(``FilteredLieGroupScheme(..., filter_floor=F)``). For each floor:

* ``spectrum``: the frozen linearised step about the whirl at ``--at`` (default 15.4 ms,
  the largest curvature §15.8 names, and 26.0 ms, the largest curvature at the clamp, 2.3
  1/m, on the K = 2 run with the shipped filter): the eigenvalues of
  ``Δt² M⁻¹ K_eff`` at K = 1, ``K_eff = −∂rhs/∂δ`` by central differences of the filtered
  node forces in the nodes' body frames (δ the Cayley perturbation of one node); a real
  eigenvalue below 0 or above 4 is a leapfrog instability (growth per step ``|r|``, ``r +
  1/r = 2 − λ``), and at rest the spectrum is ``x φ(x)`` of the modes, in ``[0, 3.874]``;
* ``from_rest_s``: K = 1 from rest with the preset's strikes (and losses): when it blows up
  (None: bounded for ``--duration``);
* ``after_switch_s``: K = 2 (the same floor) to 15.4 ms, then K = 1
  (``schemes.substeps.change_step``): when it blows up.

Printed and written to ``benchmarks/results/filtered_floor.json``. Run from the repository
root (about a minute a floor, most of it the spectra)::

    PYTHONPATH=. python3 benchmarks/filtered_floor.py [--floors 0,1,2,3] [--duration 0.1] [--no-spectrum]
    PYTHONPATH=. python3 benchmarks/filtered_floor.py --costs 2   # the numerator's cost per step
    PYTHONPATH=. python3 benchmarks/filtered_floor.py --cells 2   # the stability map's strip cells
    PYTHONPATH=. python3 benchmarks/filtered_floor.py --floors 2 --switch-times 0.05,0.1,0.3,1.1   # K = 2, then K = 1
"""
import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse  # noqa: E402
import functools  # noqa: E402

import numpy as np  # noqa: E402
from _common import RESULTS, write_result  # noqa: E402
from _filter_profile import step_profile  # noqa: E402

import filtered_switch  # noqa: E402
import reissner_audio as ra  # noqa: E402
from reissner_audio.engine.rigid import excitation_load_map  # noqa: E402
from reissner_audio.model._discrete import compute_strains  # noqa: E402
from reissner_audio.model.lie import cay_s, dcayinvT_pair_s, qmul_s, qrot_s  # noqa: E402
from reissner_audio.schemes.filtered import FilteredLieGroupScheme, _filter_stresses  # noqa: E402

FS = 48000.0
PEAK_S = 0.0154  # the whirl's largest curvature (docs/theory.md §15.8), where the switch is made
CLAMP_PEAK_S = 0.026  # the largest curvature at the clamp (2.3 1/m) on the K = 2 run


def node_rhs(s, q, r):
    """The filtered node forces ``D(hε_j)ᵀσ̃_j − D(−hε_{j−1})ᵀσ̃_{j−1}`` (body frames) of the
    configuration ``(q, r)`` with the filter of scheme ``s`` (its kernel's own solve)."""
    b = s.beam
    he = np.zeros((b.elements, 6))
    compute_strains(q, r, b.strain_map_code, he)
    work = np.zeros((12, b.nodes))
    work[:6, :-1] = he.T
    _filter_stresses(work, b.stiffness / b.spacing_m, b.stiffness * b.stress_free_strain, *s._filter)
    sig = work[6:, :-1].T
    F = np.zeros((b.nodes, 6))
    for j in range(b.elements):
        f, g = dcayinvT_pair_s(*he[j], *sig[j])
        F[j] += np.array(f)
        F[j + 1] -= np.array(g)
    return F


def _moved(q, r, j, d):
    q, r = q.copy(), r.copy()
    t = cay_s(*d)
    r[j] = r[j] + np.array(qrot_s(*q[j], *t[4:]))
    q[j] = np.array(qmul_s(*q[j], *t[:4]))
    return q, r


def frozen_spectrum(s, q, r, eps=1e-7):
    """Eigenvalues of ``Δt² M⁻¹ K_eff`` of scheme ``s`` about ``(q, r)`` (node 0 clamped)."""
    b = s.beam
    n = b.nodes
    K = np.zeros((6 * n, 6 * n))
    for j in range(1, n):
        for k in range(6):
            d = np.zeros(6)
            d[k] = eps
            K[:, 6 * j + k] = -(node_rhs(s, *_moved(q, r, j, d)) - node_rhs(s, *_moved(q, r, j, -d))).ravel() / (2 * eps)
    M = np.zeros((6 * n, 6 * n))
    for j, Mj in enumerate(b.node_mass_matrices()):
        M[6 * j : 6 * j + 6, 6 * j : 6 * j + 6] = Mj
    free = np.arange(6, 6 * n)
    return np.linalg.eigvals(np.linalg.solve(M[np.ix_(free, free)], K[np.ix_(free, free)])) * s.dt_s**2


def whirl_at(scene, t_s, check_stability=False):
    """``whirling-rod`` on the shipped filter at K = 2, run from rest to ``t_s`` (the scheme)."""
    beam = scene.beam
    s = FilteredLieGroupScheme(beam, 1.0 / (2 * FS), check_stability=check_stability)
    s.set_loads(excitation_load_map(beam, scene.loads))
    n = int(round(t_s * 2 * FS))
    sig = np.zeros((len(scene.loads), n))
    for i, load in enumerate(scene.loads):
        load.fill(0, s.dt_s, sig[i])
    s.advance(n, sig)
    return s


def blow_up_s(scene, floor, k_high, switch_s, duration_s):
    """``filtered_switch.run`` with the floored filter in both schemes."""
    real = filtered_switch.FilteredLieGroupScheme
    filtered_switch.FilteredLieGroupScheme = functools.partial(FilteredLieGroupScheme, filter_floor=floor)
    try:
        return filtered_switch.run(scene, k_high, 1, switch_s, duration_s)["blew_up_s"]
    finally:
        filtered_switch.FilteredLieGroupScheme = real


def step_costs(floor, meshes=(88, 64), steps=4000, repeats=5):
    """Processor µs per bare step (``advance``, no loads) of the shipped filter and of the
    floored one on ``whirling-rod``'s beam at each mesh, at K = 1, the two alternating,
    best of ``repeats``: the numerator sweep's cost."""
    import dataclasses
    import time

    beam0 = ra.load_preset("whirling-rod").beam
    out = {}
    for n in meshes:
        beam = dataclasses.replace(beam0, elements=n)
        schemes = {f: FilteredLieGroupScheme(beam, 1.0 / FS, check_stability=False, filter_floor=f) for f in (0.0, floor)}
        best = {f: np.inf for f in schemes}
        for s in schemes.values():
            s.set_velocity(1e-3 * np.random.default_rng(0).normal(size=(beam.nodes, 6)))
            s.advance(10)  # compiled
        for _ in range(repeats):
            for f, s in schemes.items():
                t = time.process_time()
                s.advance(steps)
                best[f] = min(best[f], (time.process_time() - t) / steps * 1e6)
        out[n] = best
        print(f"N = {n}: step {best[0.0]:.2f} µs shipped, {best[floor]:.2f} µs floored ({floor:g})", flush=True)
        for f in (0.0, floor):  # the filter phase alone (the states differ, so the node solves' iterations may)
            ph = step_profile(beam, f)["phases_us"]
            out[f"{n}-phases-{f:g}"] = ph
            print(f"   phases, floor {f:g}: " + "  ".join(f"{k} {v:.2f}" for k, v in ph.items()) + " µs", flush=True)
    return out


def floored_cells(floor, strengths=(0.03, 0.1, 0.3), grid=(16.0, 32.0), duration_s=0.1):
    """The stability map's pinned-strip cells (N = 8) on ``lgvi-filtered`` with the shipped
    filter and with ``floor`` (registered under the scheme's name for the map's own Synths
    and pilot; the memo off, so that nothing floored is stored): status, cents off the
    ``lgvi`` reference, the K that ran."""
    from reissner_audio.schemes.base import SCHEMES
    from reissner_audio.studies.stability import stability_map

    shipped = SCHEMES["lgvi-filtered"]

    class Floored(shipped):
        def __init__(self, *args, **kw):
            super().__init__(*args, filter_floor=floor, **kw)

    out = {}
    for label, cls in (("shipped", shipped), (f"floor {floor:g}", Floored)):
        SCHEMES["lgvi-filtered"] = cls
        try:
            m = stability_map("pinned-strip", "lgvi-filtered", omega_dt=grid, strengths=strengths,
                              overrides={"beam.elements": 8}, duration_s=duration_s)  # fmt: skip
        finally:
            SCHEMES["lgvi-filtered"] = shipped
        out[label] = [{"omega_dt": c.omega_dt, "strength": c.strength, "status": c.status, "error_cents": c.error_cents,
                       "oversample": c.oversample} for row in m.cells for c in row]  # fmt: skip
        for c in out[label]:
            print(f"{label:10s} strip {c['strength']:<5g} w_max dt {c['omega_dt']:4g}: {c['status']:10s} "
                  f"{c['error_cents']:8.3f} cents at K = {c['oversample']}", flush=True)
    return out


def crossing_300x(floor, duration_s=1.2):
    """The lossless steel bar struck twice across at 300× (docs/theory.md §15.5), K = 1, with
    the shipped filter and with ``floor`` (``filtered_stiff_modes.run``): blow-up, hidden
    ratio after the pilot window and at the end, largest shear strain."""
    import filtered_stiff_modes as fsm

    out = {}
    for fl in (0.0, floor):
        real = fsm.FilteredLieGroupScheme
        fsm.FilteredLieGroupScheme = functools.partial(FilteredLieGroupScheme, filter_floor=fl)
        try:
            r = fsm.run(fsm.crossing_strikes(300), 1, duration_s, FS)
        finally:
            fsm.FilteredLieGroupScheme = real
        out[str(fl)] = r
        print(f"crossing strikes 300x, K = 1, floor {fl:g}: blew up at {r['blew_up_s']}, V/V_dt {r['ratio_after_pilot']:.4g} "
              f"after the pilot window, {r['ratio_at_end']} at the end, shear {r['max_shear_strain']:.2e}", flush=True)  # fmt: skip
    return out


def switch_runs(floor, switch_times, duration_s=2.5):
    """``whirling-rod`` (losses as shipped) at K = 2 until each switch time, then K = 1
    (``change_step``), shipped and floored, to ``duration_s``; and K = 2 throughout (the
    reference): blow-up, the largest hidden ratio after the switch, the energy at the end."""
    scene = ra.load_preset("whirling-rod")
    out = []
    for fl in (0.0, floor):
        real = filtered_switch.FilteredLieGroupScheme
        filtered_switch.FilteredLieGroupScheme = functools.partial(FilteredLieGroupScheme, filter_floor=fl)
        try:
            for sw in (None, *switch_times) if fl == 0.0 else switch_times:
                r = filtered_switch.run(scene, 2, 2 if sw is None else 1, sw, duration_s)
                after = r["ratio"][int(round((sw or 0.0) / filtered_switch.READ_S)):]
                row = {"floor": fl, "switch_s": sw, "blew_up_s": r["blew_up_s"], "ratio_max_after": max(after, default=None),
                       "energy_end_j": r["energy"][-1] if r["blew_up_s"] is None else None}  # fmt: skip
                out.append(row)
                print(f"floor {fl:g}, " + ("K = 2 throughout" if sw is None else f"K = 2 to {sw:g} s, then K = 1") +
                      f": blew up at {row['blew_up_s']}, V/V_dt <= {row['ratio_max_after']}, energy at {duration_s:g} s "
                      f"{row['energy_end_j']}", flush=True)  # fmt: skip
        finally:
            filtered_switch.FilteredLieGroupScheme = real
    return out


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--floors", default="0,1,1.5,2,2.5,3")
    ap.add_argument("--duration", type=float, default=0.1, help="seconds of each K = 1 run")
    ap.add_argument("--no-spectrum", action="store_true")
    ap.add_argument("--at", default=f"{PEAK_S},{CLAMP_PEAK_S}", help="times (s) of the K = 2 run to linearise about")
    ap.add_argument("--costs", type=float, metavar="FLOOR", help="only the bare step costs with this floor")
    ap.add_argument("--cells", type=float, metavar="FLOOR", help="only the stability map's strip cells, shipped and floored")
    ap.add_argument("--switch-times", metavar="T1,T2", help="only K = 2 to each time, then K = 1, shipped and floored (--floors' last)")
    ap.add_argument("--out", default=str(RESULTS / "filtered_floor.json"))
    args = ap.parse_args()
    if args.switch_times:
        rows = switch_runs(float(args.floors.split(",")[-1]), [float(t) for t in args.switch_times.split(",")])
        write_result({"rows": rows}, str(RESULTS / "filtered_floor_switch.json"), "filtered_floor.py", None)
        return
    if args.cells is not None:
        os.environ["REISSNER_AUDIO_CACHE_DIR"] = "off"  # (read per call) no floored pilot in the memo
        cells = floored_cells(args.cells)
        crossing = crossing_300x(args.cells)
        write_result({"floor": args.cells, "cells": cells, "crossing_300x": crossing}, str(RESULTS / "filtered_floor_cells.json"), "filtered_floor.py", None)
        return
    if args.costs is not None:
        costs = step_costs(args.costs)
        write_result({"floor": args.costs, "step_us": {str(k): {str(f): v for f, v in d.items()} for k, d in costs.items()}},
                     str(RESULTS / "filtered_floor_costs.json"), "filtered_floor.py", None)
        return
    scene = ra.load_preset("whirling-rod")
    floors = [float(f) for f in args.floors.split(",")]
    times = [] if args.no_spectrum else [float(t) for t in args.at.split(",")]
    states = [whirl_at(scene, t) for t in times]
    rows = []
    for k2, st in zip(times, states):  # the K = 2 step itself, shipped filter, for comparison
        lam = frozen_spectrum(FilteredLieGroupScheme(scene.beam, 0.5 / FS, check_stability=False), st.q, st.r)
        print(f"K = 2, shipped filter, about {k2 * 1e3:.1f} ms: [{lam.real.min():.3f}, {lam.real.max():.3f}]", flush=True)
        rows.append({"floor": 0.0, "K": 2, "spectra": [{"t_s": k2, "re_min": float(lam.real.min()), "re_max": float(lam.real.max())}]})
    for fl in floors:
        row = {"floor": fl, "K": 1, "spectra": []}
        for t, st in zip(times, states):
            lam = frozen_spectrum(FilteredLieGroupScheme(scene.beam, 1.0 / FS, check_stability=False, filter_floor=fl), st.q, st.r)
            row["spectra"].append({"t_s": t, "re_min": float(lam.real.min()), "re_max": float(lam.real.max()),
                                   "im_max": float(np.abs(lam.imag).max())})  # fmt: skip
        row["from_rest_s"] = blow_up_s(scene, fl, 1, None, args.duration)
        row["after_switch_s"] = blow_up_s(scene, fl, 2, PEAK_S, PEAK_S + args.duration)
        rows.append(row)
        spec = "".join(f"spectrum about {d['t_s'] * 1e3:.1f} ms [{d['re_min']:.3f}, {d['re_max']:.3f}]  " for d in row["spectra"])
        print(f"floor {fl:4.2f}: {spec}K = 1 from rest blows up at {row['from_rest_s']}, "
              f"switched at {PEAK_S * 1e3:.1f} ms at {row['after_switch_s']}", flush=True)  # fmt: skip
    write_result({"scene": "whirling-rod", "switch_s": PEAK_S, "duration_s": args.duration, "rows": rows}, args.out,
                 "filtered_floor.py", None)


if __name__ == "__main__":
    main()
