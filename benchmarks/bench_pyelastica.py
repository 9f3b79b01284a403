"""reissner_audio against PyElastica on the reference bar: speed at equal accuracy.

Both codes simulate, in one run of this script, the lossless free–free steel bar of the
``steel-bar`` preset (numbers read from the loaded scene), started by the same small
transverse velocity field (a Gaussian at one end, rigid motion removed; µm amplitudes)
for the same simulated time. From the y displacement of the end node, one estimator
(FFT peaks refined by a least-squares sinusoid fit) measures the first four bending
partials of each; their errors are in cents against exact free–free Timoshenko
frequencies (``tests/reference_solutions.py``) computed with each code's own shear
coefficient (Cowper's for ours, the one PyElastica's rod carries).

* PyElastica (``CosseratRod.straight_rod`` + ``PositionVerlet``): for each n_elem the
  largest stable step is found by bisection and the run uses 0.9 × that step; the
  stepping loop alone is timed (set-up and JIT warm-up excluded).
* reissner_audio: ``solve`` with ``"lgvi"`` and ``"lgvi-planar"`` at their default step
  for several N, and the scheme/N/step that ``planner.plan(scene, tolerance_cents=1)``
  picks (for the 5 kHz default band and for a band holding the four partials); the
  whole ``solve`` call is timed (set-up included), best of ``--repeats``.

For each code, the cheapest configuration whose worst error over the four partials is
within a tolerance (1 cent, 5 cents, and the tightest both reach) is chosen, and the
ratio of CPU seconds per simulated second is reported, for three sets of our
configurations: the 3D ``"lgvi"`` alone (the like-for-like comparison: a nonlinear 3D
rod, as PyElastica's), the nonlinear schemes with the planar one allowed, and any
scheme (the planner's linear modal pick included). Results: a table on stdout and
``benchmarks/results/pyelastica.json``.

Run from the repository root:
    PYTHONPATH=. python3 benchmarks/bench_pyelastica.py [--quick] [--out PATH]
Needs PyElastica (``pip install -e '.[bench]'``); without it, it says so and exits 0.
The full run takes about 4.5 minutes of CPU (9 minutes of wall-clock time on a shared,
busy 2-core machine), almost all of it PyElastica's; ``--quick`` (0.1 s simulated,
n_elem ≤ 64 for PyElastica, so it cannot reach 1 cent) about 20 s of CPU.
"""
import os

os.environ["NUMBA_NUM_THREADS"] = "1"  # before numba is imported
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # idle BLAS threads steal a core

import argparse
import dataclasses
import datetime
import json
import platform
import sys
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

TOLERANCES_CENTS = (1.0, 5.0)
N_PARTIALS = 4
PE_DT_MARGIN = 0.9


def _row(code, label, n_elem, dt_s, duration_s, t, y, cpu, wall, ref, pm, **extra):
    f = pm.measure_partials(t, y, ref)
    err = pm.cents(f, ref)
    return {"code": code, "config": label, "n_elem": n_elem, "dt_s": dt_s,
            "freqs_hz": f.tolist(), "ref_hz": list(map(float, ref)), "err_cents": err.tolist(),
            "max_abs_err_cents": float(np.max(np.abs(err))),
            "cpu_s_per_sim_s": cpu / duration_s, "wall_s_per_sim_s": wall / duration_s, **extra}


#: Which of our rows compete: (label, predicate on a row).
OUR_CLASSES = (
    ("3D lgvi, like PyElastica", lambda r: r.get("scheme") == "lgvi"),
    ("nonlinear, planar allowed", lambda r: r["code"] == "ours"),
    ("any scheme, the planner's linear pick included", lambda r: r["code"].startswith("ours")),
)


def cheapest(rows, tol, keep):
    """The row passing ``keep`` with the least CPU per simulated second within ``tol`` cents."""
    ok = [r for r in rows if keep(r) and r["max_abs_err_cents"] <= tol]
    return min(ok, key=lambda r: r["cpu_s_per_sim_s"]) if ok else None


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="shorter run, fewer meshes (~1–2 min)")
    ap.add_argument("--out", default=str(HERE / "results" / "pyelastica.json"))
    ap.add_argument("--repeats", type=int, default=None, help="timings of each reissner_audio case (best kept)")
    args = ap.parse_args(argv)
    try:
        import elastica
    except ImportError:
        print("PyElastica not installed: pip install -e '.[bench]'  (skipping the comparison)")
        return 0

    import _pyelastica_model as pm

    import reissner_audio as ra
    from reissner_audio.engine.planner import plan

    duration = 0.1 if args.quick else 0.3
    pe_elems = (16, 32, 64) if args.quick else (16, 32, 64, 96, 128, 192, 224, 256)
    our_elems = (16, 32, 48, 64, 96) if args.quick else (16, 24, 32, 40, 48, 64, 80, 96, 128)
    repeats = args.repeats or (1 if args.quick else 3)

    scene = pm.reference_scene()
    beam = scene.beam
    k_ours = beam.section.shear_coefficient(float(beam.material.poisson))
    k_pe = pm.pyelastica_shear_coefficient(beam)
    ref_ours = pm.exact_partials_hz(beam, k_ours, N_PARTIALS)
    ref_pe = pm.exact_partials_hz(beam, k_pe, N_PARTIALS)
    print(f"bar: L = {beam.length_m} m, r = {beam.section.radius_m} m, rho = {beam.material.density_kg_m3}, "
          f"E = {beam.material.young_pa:.4g} Pa, G = {beam.material.shear_modulus_pa:.4g} Pa; "
          f"{duration} s simulated, lossless")
    print(f"shear coefficient: ours (Cowper) {k_ours:.4f}, PyElastica {k_pe:.4f}")
    print("exact Timoshenko partials (Hz): ours " + ", ".join(f"{f:.3f}" for f in ref_ours)
          + " | PyElastica " + ", ".join(f"{f:.3f}" for f in ref_pe), flush=True)

    rows = []
    # ---- PyElastica: stable step by bisection, then the timed run
    for n in pe_elems:
        dt_lim = pm.pyelastica_stable_dt(beam, n, n_steps=10_000 if args.quick else 20_000)
        dt = PE_DT_MARGIN * dt_lim
        t, y, cpu, wall = pm.run_pyelastica(beam, n, dt, duration)
        if not np.all(np.isfinite(y)):
            dt *= 0.8
            t, y, cpu, wall = pm.run_pyelastica(beam, n, dt, duration)
        r = _row("pyelastica", "PositionVerlet", n, dt, duration, t, y, cpu, wall, ref_pe, pm,
                 stable_dt_found_s=dt_lim)
        rows.append(r)
        print(f"  pyelastica n={n:4d} dt={dt * 1e6:.3f} us (stable up to {dt_lim * 1e6:.3f}): max err {r['max_abs_err_cents']:.2f} c, "
              f"{r['cpu_s_per_sim_s']:.1f} cpu-s/s", flush=True)

    # ---- reissner_audio: the planner's picks, then a sweep of the explicit schemes
    cases = []
    for band, tag in ((None, "planner (1 c, 5 kHz band)"), (1.1 * ref_ours[-1], "planner (1 c, 4-partial band)")):
        p = plan(scene, tolerance_cents=1.0, band_hz=band)
        dt = 1.0 / (p.oversample * scene.render.sample_rate_hz)
        cases.append((f"{tag}: {p.scheme}, K={p.oversample}", p.scheme, p.scene.beam, dt))
    for scheme in ("lgvi", "lgvi-planar"):
        for n in our_elems:
            b = dataclasses.replace(beam, elements=n)
            cases.append((scheme, scheme, b, ra.SCHEMES[scheme].default_step_s(b)))
    for label, scheme, b, dt in cases:
        t, y, cpu, wall = pm.run_ours(b, scheme, dt, duration, repeats)
        code = "ours" if ra.SCHEMES[scheme].nonlinear else "ours-linear"
        r = _row(code, label, b.elements, dt, duration, t, y, cpu, wall, ref_ours, pm, scheme=scheme)
        rows.append(r)
        print(f"  {label:42s} N={b.elements:4d} dt={dt * 1e6:.3f} us: max err {r['max_abs_err_cents']:.2f} c, "
              f"{r['cpu_s_per_sim_s']:.2f} cpu-s/s", flush=True)

    # ---- the table
    print()
    head = f"{'code':12s} {'config':44s} {'n_elem':>6s} {'dt (us)':>8s} " + " ".join(
        f"{'err' + str(k + 1) + ' (c)':>10s}" for k in range(N_PARTIALS)) + f" {'cpu s/sim s':>12s}"
    print(head)
    print("-" * len(head))
    for r in rows:
        print(f"{r['code']:12s} {r['config']:44s} {r['n_elem']:6d} {r['dt_s'] * 1e6:8.3f} "
              + " ".join(f"{e:10.3f}" for e in r["err_cents"]) + f" {r['cpu_s_per_sim_s']:12.2f}")

    # ---- equal accuracy
    summary = []
    pe_best = min(r["max_abs_err_cents"] for r in rows if r["code"] == "pyelastica")
    our_best = min(r["max_abs_err_cents"] for r in rows if r["code"] == "ours")
    common = max(pe_best, our_best) * 1.0001
    print()
    for tol, kind in [(t, "fixed") for t in TOLERANCES_CENTS] + [(common, "tightest common")]:
        pe = cheapest(rows, tol, lambda r: r["code"] == "pyelastica")
        for what, keep in OUR_CLASSES:
            us = cheapest(rows, tol, keep)
            ratio = pe["cpu_s_per_sim_s"] / us["cpu_s_per_sim_s"] if pe and us else None
            summary.append({"tolerance_cents": tol, "kind": kind, "ours_schemes": what,
                            "pyelastica": pe and {k: pe[k] for k in ("n_elem", "dt_s", "max_abs_err_cents", "cpu_s_per_sim_s")},
                            "ours": us and {k: us[k] for k in ("config", "n_elem", "dt_s", "max_abs_err_cents", "cpu_s_per_sim_s")},
                            "speed_ratio": ratio})
            def desc(r, code):
                if r is None:
                    return f"{code}: not reached"
                return (f"{code} {r['config']} n={r['n_elem']} dt={r['dt_s'] * 1e6:.3f} us "
                        f"({r['max_abs_err_cents']:.2f} c, {r['cpu_s_per_sim_s']:.2f} cpu-s/s)")
            print(f"within {tol:.3g} cents [{what}]: {desc(pe, 'PyElastica')} vs {desc(us, 'ours')}"
                  + (f" -> ours x{ratio:.1f} faster" if ratio else ""))

    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    import reissner_audio

    meta = {"date": datetime.datetime.now().isoformat(timespec="seconds"), "quick": args.quick,
            "duration_s": duration, "machine": platform.platform(), "python": platform.python_version(),
            "pyelastica": getattr(elastica, "__version__", None) or _version("pyelastica"),
            "reissner_audio": reissner_audio.__version__, "reissner_audio_path": str(Path(reissner_audio.__file__).parent),
            "shear_coefficient": {"ours": k_ours, "pyelastica": k_pe},
            "exact_hz": {"ours": ref_ours.tolist(), "pyelastica": ref_pe.tolist()},
            "pe_dt_margin": PE_DT_MARGIN, "repeats_ours": repeats,
            "timing": "CPU time (time.process_time); PyElastica: stepping loop only; ours: whole solve() call"}
    out.write_text(json.dumps({"meta": meta, "rows": rows, "equal_accuracy": summary}, indent=2))
    print(f"\nwrote {out}")
    return 0


def _version(dist):
    try:
        from importlib.metadata import version

        return version(dist)
    except Exception:  # noqa: BLE001 - metadata is informative only
        return None


if __name__ == "__main__":
    sys.exit(main())
