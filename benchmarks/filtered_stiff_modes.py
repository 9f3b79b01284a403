"""Why ``lgvi-filtered`` fails at large amplitude × step, and what its pilot decides
(docs/theory.md §15.5–§15.6), recomputed (one run, printed, and written to
``benchmarks/results/filtered_stiff_modes.json``):

* the steel bar, lossless, struck twice across at 30×, 100×, 300× the preset, run on the
  scheme itself at K = 1 and 2 for 1.2 s: the hidden stiff strain ``V/V_Δt`` (one reading
  at the first 5 ms mark after the pilot window; the pilot itself averages ten) and at the end, the shear strain, the largest rotation increment,
  where it blows up, and the K the pilot (``planner.filtered_oversample``) asks for;
* ``whirling-rod`` as shipped, the same at K = 1, 2, 4 over 0.1 s;
* the stability map's pinned strip (N = 8) at ω_max Δt = 16 and 32, strengths 0.03–0.3:
  the same over 0.1 s.

Run from the repository root (about a minute)::

    PYTHONPATH=. python3 benchmarks/filtered_stiff_modes.py
"""
import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import dataclasses  # noqa: E402

import numpy as np  # noqa: E402
from _common import RESULTS, write_result  # noqa: E402

import reissner_audio as ra  # noqa: E402
from reissner_audio.engine.planner import FILTERED_PILOT_AFTER_S, excitation_rotation_rad, filtered_oversample  # noqa: E402
from reissner_audio.engine.rigid import excitation_load_map  # noqa: E402
from reissner_audio.model._discrete import compute_strains  # noqa: E402
from reissner_audio.schemes.filtered import FilteredLieGroupScheme  # noqa: E402
from reissner_audio.studies.compare import strength_overrides  # noqa: E402


def crossing_strikes(strength):
    sc = ra.load_preset("steel-bar")
    imp = 2e-3 * strength
    ex = [ra.Strike(time_s=0.0, position_m=0.02, direction=(0, 0, 1), impulse_ns=imp, duration_s=2e-4, name="a"),
          ra.Strike(time_s=0.0031, position_m=0.31, direction=(0, 1, 0), impulse_ns=imp, duration_s=2e-4, name="b")]
    return dataclasses.replace(sc, beam=dataclasses.replace(sc.beam, losses=None), excitations=ex)


def run(scene, oversample, duration_s, fs):
    """The scene's excitations on the scheme itself (no substeps), in 5 ms chunks."""
    beam = scene.beam
    dt = 1.0 / (oversample * fs)
    s = FilteredLieGroupScheme(beam, dt, check_stability=False)
    s.set_loads(excitation_load_map(beam, scene.loads))
    s.set_hammers(scene.hammers)
    pilot_s = max(e.end_s for e in scene.excitations) + FILTERED_PILOT_AFTER_S
    chunk = max(1, int(round(5e-3 / dt)))
    out = {"K": oversample, "omega_max_dt": float(ra.linear_model(beam).omega_max * dt), "blew_up_s": None,
           "ratio_after_pilot": None, "max_shear_strain": 0.0, "max_rotation_increment": 0.0}
    sig = np.zeros((max(len(scene.loads), 1), chunk))
    e = np.zeros((beam.elements, 6))
    for c in range(int(round(duration_s / (chunk * dt)))):
        for i, load in enumerate(scene.loads):
            load.fill(c * chunk, dt, sig[i])
        try:
            s.advance(chunk, sig)
        except ra.InstabilityError as exc:
            out["blew_up_s"] = exc.time_s
            break
        if out["ratio_after_pilot"] is None and (c + 1) * chunk * dt >= pilot_s:
            out["ratio_after_pilot"] = s.hidden_potential_ratio()
        compute_strains(s.q, s.r, beam.strain_map_code, e)
        out["max_shear_strain"] = max(out["max_shear_strain"], float(np.abs(e[:, 4:] / beam.spacing_m).max()))
        out["max_rotation_increment"] = max(out["max_rotation_increment"], float(dt * np.abs(s.xi[:, :3]).max()))
    out["ratio_at_end"] = None if out["blew_up_s"] is not None else s.hidden_potential_ratio()
    return out


def case(label, scene, ks, duration_s, fs=None):
    fs = scene.render.sample_rate_hz if fs is None else fs
    theta = excitation_rotation_rad(scene)
    rows = [run(scene, k, duration_s, fs) for k in ks]
    pilot_k = filtered_oversample(scene, ks[0], fs)
    for r in rows:
        q = None if r["ratio_after_pilot"] is None else (r["ratio_after_pilot"] - 1.0) * theta**2
        r["pilot_measure"] = q
        print(f"{label:22s} K={r['K']:<3d} wdt={r['omega_max_dt']:6.1f}  V/Vdt (one reading after the pilot window) "
              f"{r['ratio_after_pilot'] or float('nan'):9.4g} (x theta^2: {q if q is not None else float('nan'):8.3g})  "
              f"shear {r['max_shear_strain']:8.2e}  dt|w| {r['max_rotation_increment']:7.3f}  "
              + (f"BLEW UP at {r['blew_up_s']:.4f} s" if r["blew_up_s"] is not None else f"finite, V/Vdt {r['ratio_at_end']:.4g} at end"))
    print(f"{label:22s} pilot asks K = {pilot_k} (theta = {theta:.4g} rad)")
    return {"theta_rad": theta, "pilot_k": pilot_k, "runs": rows}


def main():
    results = {}
    for strength in (30, 100, 300):
        results[f"crossing-{strength}x"] = case(f"crossing strikes {strength}x", crossing_strikes(strength), (1, 2), 1.2)
    results["whirling-rod"] = case("whirling-rod", ra.load_preset("whirling-rod"), (1, 2, 4), 0.1)
    over = {"beam.elements": 8}
    base = ra.load_preset("pinned-strip", over)
    w = ra.linear_model(base.beam).omega_max
    for a in (0.03, 0.1, 0.3):
        scene = ra.load_preset("pinned-strip", {**over, **strength_overrides(base, a)})
        fs = w / 32.0  # K = 1 at omega_max dt = 32; K = 2 is the cell at 16
        results[f"strip-{a}"] = case(f"pinned strip {a} (wdt 32)", scene, (1, 2), 0.1, fs)
    write_result({"cases": results}, RESULTS / "filtered_stiff_modes.json", "filtered_stiff_modes.py", None)


if __name__ == "__main__":
    main()
