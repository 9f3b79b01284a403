"""Why the amplitude pilot gives the forced-3D steel bar K = 2, and whether one step per sample
is safe once its strikes are over (docs/theory.md §15.13, "A free beam").

The scene is ``bench_realtime.planned_forced_3d_steel_bar`` (the shipped bar plus a strike
across, on the planner's mesh and filter β). Printed:

* the pilot's figures at each K (``planner._pilot_keeps``' run, its readings kept): the mean
  ``V/V_Δt`` over its last 5 ms, ``θ``, ``(V/V_Δt − 1) θ²`` against the bound, blow-up;
* the hidden ratio's history at K = 1 from rest: when it jumps (during a strike, or after);
* runs at K = 1 for ``--after`` seconds, with the shipped filter (``F = 0``) and the floored one
  (``--floor``), from rest and handed over (``change_step``) from the K = 2 run at each
  ``--switch-times`` (default: the end of the second strike): blow-up, the largest
  ``V/V_Δt``, the largest ``G = x₁ max_j |h κ_j|`` over **every** element (a free beam has
  no held end), the energy band and drift, the linear momentum against the impulse (lossless:
  ``--lossless``).

Run from the repository root::

    PYTHONPATH=. python3 benchmarks/free_switch_criterion.py [--after 2.0] [--lossless] [--switch-times 0.0033,0.01]
"""
import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse  # noqa: E402
import copy  # noqa: E402
import dataclasses  # noqa: E402

import numpy as np  # noqa: E402
from _common import RESULTS, write_result  # noqa: E402
from bench_realtime import planned_forced_3d_steel_bar  # noqa: E402
from whirl_switch_criterion import bending_strain_max as bending_max  # noqa: E402  (every element)

import reissner_audio as ra  # noqa: E402
from reissner_audio.engine import planner  # noqa: E402
from reissner_audio.engine.rigid import excitation_load_map  # noqa: E402
from reissner_audio.schemes.filtered import FilteredLieGroupScheme  # noqa: E402
from reissner_audio.schemes.substeps import change_step  # noqa: E402

FS = 48000.0


def signals_for(scene, step0, n, dt):
    sig = np.zeros((max(len(scene.loads), 1), n))
    for i, load in enumerate(scene.loads):
        load.fill(step0, dt, sig[i])
    return sig


def pilot_figures(scene, k, beta, floor=0.0):
    """The pilot of ``planner._pilot_keeps`` at ``k`` (optionally floored), its readings kept."""
    theta = planner.excitation_rotation_rad(scene)
    end = min(max(e.end_s for e in scene.excitations), planner.FILTERED_PILOT_MAX_S - planner.FILTERED_PILOT_AFTER_S)
    dt = 1.0 / (k * FS)
    s = FilteredLieGroupScheme(scene.beam, dt, check_stability=False, filter_beta=beta, filter_floor=floor)
    s.set_loads(excitation_load_map(scene.beam, scene.loads))
    n_s = planner.FILTERED_PILOT_SAMPLES
    marks = np.round((end + planner.FILTERED_PILOT_AFTER_S * np.arange(n_s + 1) / n_s) / dt).astype(int)
    done, ratios = 0, []
    try:
        for m in marks[1:]:
            s.advance(m - done, signals_for(scene, done, m - done, dt))
            done = m
            ratios.append(s.hidden_potential_ratio())
    except ra.InstabilityError as exc:
        return {"k": k, "floor": floor, "blew_up_s": exc.time_s}
    mean = float(np.mean(ratios))
    return {"k": k, "floor": floor, "theta": theta, "ratio_mean": mean, "bound_value": (mean - 1.0) * theta**2,
            "kept": (mean - 1.0) * theta**2 <= planner.FILTERED_STIFF_BOUND}  # fmt: skip


def ratio_history(scene, k, beta, floor, t_end, read_s):
    """``(t, V/V_Δt, G)`` every ``read_s`` from rest at ``k``, the scene's loads on."""
    dt = 1.0 / (k * FS)
    s = FilteredLieGroupScheme(scene.beam, dt, filter_beta=beta, filter_floor=floor)
    s.set_loads(excitation_load_map(scene.beam, scene.loads))
    x1 = (FilteredLieGroupScheme.highest_omega(scene.beam) / FS) ** 2
    n = int(round(read_s / dt))
    rows, step = [], 0
    while step * dt < t_end:
        s.advance(n, signals_for(scene, step, n, dt))
        step += n
        rows.append((step * dt, s.hidden_potential_ratio(), x1 * bending_max(s)))
    return rows


def k1_run(s1, scene, after_s, read_s, x1, impulse):
    """Run the K = 1 scheme ``s1`` (its loads on) for ``after_s``: the figures."""
    dt = s1.dt_s
    n = int(round(read_s / dt))
    ratio, g, energy, pmax = 1.0, 0.0, [], 0.0
    size = float(np.linalg.norm(impulse))
    step0 = s1.step_count
    loads_end = max(e.end_s for e in scene.excitations)
    try:
        while (s1.step_count - step0) * dt < after_s - 1e-12:
            s1.advance(n, signals_for(scene, s1.step_count, n, dt))
            if s1.step_count * dt < loads_end + 2e-3:
                continue  # the figures after the strikes (as bench_realtime's conservation)
            ratio = max(ratio, s1.hidden_potential_ratio())
            g = max(g, x1 * bending_max(s1))
            d = s1.diagnostics()
            energy.append(d.energy_j)
            pmax = max(pmax, float(np.abs(np.asarray(d.linear_momentum) - impulse).max()) / size)
    except ra.InstabilityError as exc:
        return {"blew_up_s": exc.time_s, "ratio_max": ratio, "G_max": g}
    E = np.array(energy)
    n5 = max(1, len(E) // 5)
    return {"blew_up_s": None, "ratio_max": ratio, "G_max": g, "energy_band": float(np.ptp(E) / E.mean()),
            "energy_drift": float((E[-n5:].mean() - E[:n5].mean()) / E.mean()), "momentum_error": pmax}  # fmt: skip


def _bh_db(x, fs, f_hz):
    """The Blackman–Harris spectrum of ``x`` (dB re its largest peak) at the nearest bins of ``f_hz``
    (the largest within ±3 bins of each)."""
    n = len(x)
    u = np.arange(n) / n
    w = 0.35875 - 0.48829 * np.cos(2 * np.pi * u) + 0.14128 * np.cos(4 * np.pi * u) - 0.01168 * np.cos(6 * np.pi * u)
    spec = np.abs(np.fft.rfft(x * w))
    spec /= spec.max()
    bins = np.round(np.asarray(f_hz) * n / fs).astype(int)
    return np.array([20 * np.log10(spec[max(b - 3, 0) : b + 4].max() + 1e-300) for b in bins])


def fold_measurement(scene, window_s=0.3):
    """Renders of ``scene`` (1 s, its losses) at its plan (K = 2), with ``render.step_switch``
    and at K = 1 throughout (the K = 1 plan's β): the level of the spectrum over ``window_s``
    from the switch at the folds ``fold_level.predicted_folds`` puts loudest at K = 1, per pickup."""
    from reissner_audio.engine import fold_level

    runs = {}
    for name, over in (("K = 2", {"step_switch": False}), ("switched", {"step_switch": True})):
        r = dataclasses.replace(scene.render, filter_beta="auto", duration_s=1.0, normalize="none", tail="cut", **over)
        runs[name] = ra.render(dataclasses.replace(scene, render=r))
    sw = runs["switched"]
    t_s = sw.step_changes[0][0] if sw.step_changes else None
    beta1 = ra.Synth(dataclasses.replace(scene, render=dataclasses.replace(scene.render, filter_beta="auto", step_switch=True)))
    beta1.prepare(FS, 1024, warm_3d=False)
    b1 = beta1._switch.low._beta
    r1 = dataclasses.replace(scene.render, scheme="lgvi-filtered", oversample=1, filter_beta=b1, duration_s=1.0, normalize="none",
                             tail="cut")  # fmt: skip
    runs["K = 1"] = ra.render(dataclasses.replace(scene, render=r1))
    pred = fold_level.predicted_folds(scene, 1, FS, b1, window_s=window_s)
    loud = np.argsort(pred.levels_db.max(axis=0))[::-1][:5]
    f_fold = pred.sounds_hz[loud]
    after = fold_level.switched_folds(scene, 2, t_s, FS, beta1.scene.render.filter_beta_value, b1, window_s)
    out = {"switch_s": t_s, "beta_k1": b1, "folds_hz": f_fold.tolist(), "predicted_k1_db": pred.levels_db[:, loud].tolist(),
           "predicted_switched_db": after.levels_db[:, loud].tolist()}  # fmt: skip
    a = int(round(t_s * FS))
    for name, res in runs.items():
        out[name] = [_bh_db(res.audio[a : a + int(window_s * FS), ch], FS, f_fold).tolist() for ch in range(res.audio.shape[1])]
    return out


def spectra(scene, beta_low, scales, times):
    """The ``K = 1`` step (plain filter, ``beta_low``) linearised about the ``K = 2`` path's states
    at ``times`` with the strikes × ``scales`` (``filtered_floor.frozen_spectrum``: node 0 held,
    which removes the rigid modes): the real eigenvalues' range, the largest shift of one (sorted)
    from its value at rest, and ``G`` there over every element."""
    from filtered_floor import frozen_spectrum

    from reissner_audio.model.beam import rest_configuration

    lo = FilteredLieGroupScheme(scene.beam, 1.0 / FS, filter_beta=beta_low)
    rest = np.sort(np.real(frozen_spectrum(lo, *rest_configuration(scene.beam))))
    print("spectrum at rest", float(rest.min()), float(rest.max()), flush=True)
    rows = []
    for scale in scales:
        ex = [dataclasses.replace(e, impulse_ns=e.impulse_ns * scale) for e in scene.excitations]
        sc = dataclasses.replace(scene, excitations=ex)
        hi = FilteredLieGroupScheme(sc.beam, 1.0 / (2 * FS), filter_beta=sc.render.filter_beta_value)
        hi.set_loads(excitation_load_map(sc.beam, sc.loads))
        lo = FilteredLieGroupScheme(sc.beam, 1.0 / FS, filter_beta=beta_low)
        x1 = (FilteredLieGroupScheme.highest_omega(sc.beam) / FS) ** 2
        for t in times:
            n = int(round(t * 2 * FS)) - hi.step_count
            hi.advance(n, signals_for(sc, hi.step_count, n, hi.dt_s))
            lam = np.sort(np.real(frozen_spectrum(lo, hi.q.copy(), hi.r.copy())))
            rows.append({"scale": scale, "t_s": t, "G": x1 * bending_max(hi), "lambda_min": float(lam.min()),
                         "lambda_max": float(lam.max()), "largest_shift": float(np.abs(lam - rest).max())})  # fmt: skip
            print("spectrum", {k: float(f"{v:.4g}") for k, v in rows[-1].items()}, flush=True)
    return rows


def planar_figures():
    """The planar twin's case, not built (docs/theory.md §15.13): the shipped steel bar on
    ``lgvi-planar-filtered`` — its plan, the in-plane margin at K = 1, the folds a switch after its
    strike would leave (``fold_level.switched_folds`` on its in-plane modes) and the CPU real-time
    factor of 1 s at its K and at one step per sample (``bench_realtime.synthesis_cpu_s``, twice)."""
    from bench_realtime import synthesis_cpu_s

    from reissner_audio.engine import fold_level
    from reissner_audio.engine.step_switching import _low_beta, free_margin

    syn = ra.Synth(ra.load_preset("steel-bar", {"render.duration_s": 1.0, "render.normalize": "none"}))
    syn.prepare(FS, 1024, warm_3d=False)
    sc, k, bh, b1 = syn.scene, syn.oversample, syn.scene.render.filter_beta_value, _low_beta(syn)
    drive = fold_level._modal_drive(sc, "lgvi-planar-filtered")
    end = max(e.end_s for e in sc.excitations)
    out = {"scheme": syn.scheme_name, "k": k, "beta": bh, "beta_k1": b1, "margin_k1": free_margin(sc.beam, FS, b1),
           "fold_k1_db": fold_level.predicted_folds(sc, 1, FS, b1, "lgvi-planar-filtered", 0.3, drive).loudest_db,
           "fold_switched_db": {t: fold_level.switched_folds(sc, k, end + t, FS, bh, b1, drive=drive).loudest_db
                                for t in (0.0, 0.005, 0.02)}, "cpu_rtf": []}  # fmt: skip
    for _ in range(2):
        for kk, beta in ((k, bh), (1, b1)):
            r = dataclasses.replace(sc.render, scheme="lgvi-planar-filtered", oversample=kk, filter_beta=beta)
            out["cpu_rtf"].append((kk, 1.0 / synthesis_cpu_s(dataclasses.replace(sc, render=r))))
    return out


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--after", type=float, default=2.0, help="seconds at K = 1")
    ap.add_argument("--switch-times", default="0.0033", help="hand-overs from K = 2 (s)")
    ap.add_argument("--floor", type=float, default=2.0)
    ap.add_argument("--read", type=float, default=2.5e-3)
    ap.add_argument("--lossless", action="store_true")
    ap.add_argument("--folds", action="store_true", help="only the folds after a switched render (spectra)")
    ap.add_argument("--planar", action="store_true", help="only the planar twin's figures (not built)")
    ap.add_argument("--spectra", help="only the K = 1 step's frozen spectra at these strike scales, e.g. 1,30,300")
    ap.add_argument("--out", default=str(RESULTS / "free_switch_criterion.json"))
    args = ap.parse_args()
    scene = planned_forced_3d_steel_bar()
    beta = scene.render.filter_beta if scene.render.filter_beta != "auto" else None
    if args.lossless:
        scene = dataclasses.replace(scene, beam=dataclasses.replace(scene.beam, losses=None))
    if args.planar:
        r = planar_figures()
        print(r, flush=True)
        write_result(r, args.out, "free_switch_criterion.py", None)
        return
    if args.spectra:
        b1 = 0.07497985870349862  # (printed by --folds: the K = 1 plan's β on this mesh)
        r = spectra(scene, b1, [float(x) for x in args.spectra.split(",")], [0.0033, 0.006, 0.02])
        write_result({"spectra": r}, args.out, "free_switch_criterion.py", None)
        return
    if args.folds:
        r = fold_measurement(scene)
        for key, val in r.items():
            print(key, np.round(val, 1).tolist() if isinstance(val, list) else val, flush=True)
        write_result(r, args.out, "free_switch_criterion.py", None)
        return
    beam = scene.beam
    impulse = sum(e.impulse_ns * np.asarray(e.direction) for e in scene.excitations)
    x1 = (FilteredLieGroupScheme.highest_omega(beam) / FS) ** 2
    print(f"N = {beam.elements}, beta = {beta}, x1 = (w_max dt1)^2 = {x1:.4g}, lossless = {args.lossless}", flush=True)
    result = {"elements": beam.elements, "beta": beta, "x1": x1, "lossless": args.lossless, "pilots": [], "runs": []}
    for k in (1, 2):
        for floor in (0.0, args.floor):
            p = pilot_figures(scene, k, beta, floor)
            result["pilots"].append(p)
            print("pilot", {key: (float(f"{v:.4g}") if isinstance(v, float) else v) for key, v in p.items()}, flush=True)
    for floor in (0.0, args.floor):
        rows = ratio_history(scene, 1, beta, floor, 0.012, 2.5e-4)
        result[f"history_k1_floor{floor:g}"] = rows
        print(f"K = 1, F = {floor:g} from rest: t (ms), V/Vdt, G:",
              "  ".join(f"{t * 1e3:.2f} {r:.4f} {g:.3f}" for t, r, g in rows[::4]), flush=True)
    # the K = 2 path, kept at the switch times
    times = [float(t) for t in args.switch_times.split(",")]
    dt2 = 1.0 / (2 * FS)
    hi = FilteredLieGroupScheme(beam, dt2, filter_beta=beta)
    hi.set_loads(excitation_load_map(beam, scene.loads))
    kept = {}
    for t in sorted(times):
        n = int(round(t * FS)) * 2 - hi.step_count
        hi.advance(n, signals_for(scene, hi.step_count, n, dt2))
        kept[t] = copy.deepcopy(hi)
    for floor in (0.0, args.floor):
        lo = FilteredLieGroupScheme(beam, 1.0 / FS, filter_beta=beta, filter_floor=floor)
        lo.set_loads(excitation_load_map(beam, scene.loads))
        r = {"from": "rest", "floor": floor, **k1_run(lo, scene, args.after, args.read, x1, impulse)}
        result["runs"].append(r)
        print("K = 1", r, flush=True)
        for t, s2 in kept.items():
            s2 = copy.deepcopy(s2)  # (a fresh copy per floor: its own beam object)
            lo = FilteredLieGroupScheme(s2.beam, 1.0 / FS, filter_beta=beta, filter_floor=floor)
            lo.set_loads(excitation_load_map(s2.beam, scene.loads))
            change_step(s2, lo)
            r = {"from": t, "floor": floor, **k1_run(lo, scene, args.after, args.read, x1, impulse)}
            result["runs"].append(r)
            print("K = 2 -> 1", r, flush=True)
    write_result(result, args.out, "free_switch_criterion.py", None)


if __name__ == "__main__":
    main()
