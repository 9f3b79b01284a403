"""Where ``lgvi-filtered`` needs its substeps on ``whirling-rod``: during the strikes, or
after them too (docs/theory.md §15.8)? One run of each, printed, and written to
``benchmarks/results/filtered_switch.json``:

* K = 1 and K = 2 throughout (the shipped pilot's choice);
* K = 2 from the first strike until ``margin`` after the last one ends, then K = 1
  (the variational step change of ``schemes.substeps.change_step``), margins 0, 2, 5 ms;
* K = 1 with the strikes five times longer (the same impulses, their load smoother):
  is it the load's projection on the stiff modes?
* with ``--betas 0.05,0.2``: K = 1 throughout with those filters (0.1 s): does a filter
  that leaves the stiff modes stiffer (larger β, smaller c) keep it bounded?
* with ``--twist 0.0154,0.5,0.9,1.1``: K = 2 to each of those times, the largest bending
  curvature there, then 40 steps at K = 1: the twist's growth per step (steps 3–13), the
  mechanism of the blow-up;
* with ``--switch-times 0.5,1.0,1.1``: K = 2 until each of those times, then K = 1 (with
  losses, to 2.5 s): from when on is one step per sample safe, and what energy is left
  then (against the peak after the strikes)?

each with the preset's losses and lossless, over ``--duration`` (default the preset's
2.5 s): the hidden ratio ``V/V_Δt`` (max after the switch, and at the end), the largest
shear strain, the energy (peak after the strikes, at the end; lossless: its band after
the strikes), and where a run blows up.

Run from the repository root (about two minutes)::

    PYTHONPATH=. python3 benchmarks/filtered_switch.py [--duration 2.5] [--switch-times 0.5,1.0,1.1,1.2] [--betas 0.05,0.15,0.2] [--twist 0.0154,0.5,0.9,1.1]
"""
import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse  # noqa: E402
import dataclasses  # noqa: E402

import numpy as np  # noqa: E402
from _common import RESULTS, write_result  # noqa: E402

import reissner_audio as ra  # noqa: E402
from reissner_audio.engine.rigid import excitation_load_map  # noqa: E402
from reissner_audio.model._discrete import compute_strains  # noqa: E402
from reissner_audio.schemes.filtered import FilteredLieGroupScheme  # noqa: E402
from reissner_audio.schemes.substeps import change_step  # noqa: E402

READ_S = 5e-3  # a reading every 5 ms


def run(scene, k_high, k_low, switch_s, duration_s, fs=48000.0, beta=None):
    """The scene's loads at ``k_high`` until ``switch_s`` (None: all the way), then at ``k_low``
    (``beta``: the filter's, None the shipped 1/12)."""
    beam = scene.beam
    schemes = {k: FilteredLieGroupScheme(beam, 1.0 / (k * fs), check_stability=False, filter_beta=beta)
               for k in {k_high, k_low}}  # fmt: skip
    lm = excitation_load_map(beam, scene.loads)
    for s in schemes.values():
        s.set_loads(lm)
    s = schemes[k_high]
    k = k_high
    frames_read = int(round(READ_S * fs))
    n_read = int(round(duration_s / READ_S))
    out = {"k_high": k_high, "k_low": k_low, "switch_s": switch_s, "blew_up_s": None, "ratio": [], "shear": [],
           "energy": [], "t": []}
    e = np.zeros((beam.elements, 6))
    frame = 0
    for c in range(n_read):
        while frame < (c + 1) * frames_read:
            if switch_s is not None and k == k_high and frame >= int(round(switch_s * fs)):
                change_step(s, schemes[k_low])
                s, k = schemes[k_low], k_low
            stop = (c + 1) * frames_read
            if switch_s is not None and k == k_high:
                stop = min(stop, max(int(round(switch_s * fs)), frame + 1))
            n = (stop - frame) * k
            sig = np.zeros((max(len(scene.loads), 1), n))
            for i, load in enumerate(scene.loads):
                load.fill(frame * k, s.dt_s, sig[i])  # (on the frame clock: the step changes)
            try:
                s.advance(n, sig)
            except ra.InstabilityError as exc:
                out["blew_up_s"] = exc.time_s
                return out
            frame = stop
        compute_strains(s.q, s.r, beam.strain_map_code, e)
        out["t"].append(frame / fs)
        out["ratio"].append(s.hidden_potential_ratio())
        out["shear"].append(float(np.abs(e[:, 4:] / beam.spacing_m).max()))
        out["energy"].append(s.diagnostics().energy_j)
    return out


def summary(label, r, strikes_end_s):
    t = np.array(r["t"])
    after = t > strikes_end_s + 0.01
    line = f"{label:44s}"
    if r["blew_up_s"] is not None:
        return line + f" BLEW UP at {r['blew_up_s']:.4f} s", {"blew_up_s": r["blew_up_s"]}
    ratio, shear, energy = (np.array(r[key]) for key in ("ratio", "shear", "energy"))
    fig = {"ratio_max_after": float(ratio[after].max()), "ratio_end": float(ratio[-1]),
           "shear_max": float(shear.max()), "shear_end": float(shear[-1]),
           "energy_after_strikes_j": float(energy[after][0]), "energy_end_j": float(energy[-1]),
           "energy_band_after": float((energy[after].max() - energy[after].min()) / energy[after].mean())}
    return (line + f" V/Vdt max {fig['ratio_max_after']:.5f} end {fig['ratio_end']:.5f}  shear max {fig['shear_max']:.2e}"
            f" end {fig['shear_end']:.2e}  E {fig['energy_after_strikes_j']:.4g} -> {fig['energy_end_j']:.4g} J"
            f" (band {100 * fig['energy_band_after']:.2f} %)"), fig


def twist_growth(times, fs=48000.0):
    """At each time (ascending) of a K = 2 run of the preset: its largest bending curvature
    (1/m), then 40 steps at K = 1 from that state: the twist's growth factor per step."""
    scene = ra.load_preset("whirling-rod")
    beam = scene.beam
    hi = FilteredLieGroupScheme(beam, 1.0 / (2 * fs))
    hi.set_loads(excitation_load_map(beam, scene.loads))
    e = np.zeros((beam.elements, 6))

    def strain(s):
        compute_strains(s.q, s.r, beam.strain_map_code, e)
        return e / beam.spacing_m - beam.stress_free_strain

    out, done = {}, 0
    for t in times:
        n = int(round(t * 2 * fs)) - done
        sig = np.zeros((len(scene.loads), n))
        for i, load in enumerate(scene.loads):
            load.fill(done, hi.dt_s, sig[i])
        hi.advance(n, sig)
        done += n
        curvature = float(np.abs(strain(hi)[:, 1:3]).max())
        lo = FilteredLieGroupScheme(beam, 1.0 / fs)
        change_step(hi, lo)
        twist = []
        try:
            for _ in range(40):
                lo.advance(1)
                twist.append(float(np.abs(strain(lo)[:, 0]).max()))
        except ra.InstabilityError:
            pass
        last = min(len(twist) - 1, 12)
        growth = (twist[last] / twist[2]) ** (1.0 / (last - 2))
        out[f"{t:g} s"] = {"curvature_per_m": curvature, "twist_growth_per_step": growth, "twist_max": max(twist)}
        print(f"t {t:7.4f} s  largest curvature {curvature:.3g} 1/m  at K = 1: twist x{growth:.3f} a step, "
              f"largest {max(twist):.3g} 1/m within 40 steps", flush=True)
    return out


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=2.5)
    ap.add_argument("--switch-times", help="only: K = 2 until each of these times (s, comma-separated), then K = 1")
    ap.add_argument("--betas", help="only: K = 1 throughout with these filter_beta (comma-separated), 0.1 s")
    ap.add_argument("--twist", help="only: the twist's growth at K = 1 from the K = 2 state at these times (s)")
    args = ap.parse_args()
    results = {}
    scene = ra.load_preset("whirling-rod")
    end = max(e.end_s for e in scene.excitations)  # the strikes' end (s)
    if args.twist:
        results = twist_growth([float(x) for x in args.twist.split(",")])
        write_result({"cases": results}, RESULTS / "filtered_switch_twist.json", "filtered_switch.py", None)
        return
    if args.betas:
        for beta in (float(x) for x in args.betas.split(",")):
            text, fig = summary(f"losses: K=1, filter_beta {beta:g}", run(scene, 1, 1, None, 0.1, beta=beta), end)
            print(text, flush=True)
            results[f"K=1 beta {beta:g}"] = fig
        write_result({"cases": results}, RESULTS / "filtered_switch_betas.json", "filtered_switch.py", None)
        return
    if args.switch_times:
        for sw in (float(x) for x in args.switch_times.split(",")):
            r = run(scene, 2, 1, sw, max(args.duration, sw + 0.05))
            text, fig = summary(f"losses: K=2 until {sw:g} s, then K=1", r, end)
            energy, t = np.array(r["energy"]), np.array(r["t"])
            if len(energy) and t[-1] >= sw:
                before = (t > end + 0.01) & (t < sw)  # the peak of the K = 2 part (the K = 1 part may run away)
                fig["energy_at_switch_over_peak"] = float(energy[np.searchsorted(t, sw) - 1] / energy[before].max())
                text += f"  E at the switch / peak {fig['energy_at_switch_over_peak']:.3g}"
            print(text, flush=True)
            results[f"switch at {sw:g} s"] = fig
        write_result({"duration_s": args.duration, "cases": results}, RESULTS / "filtered_switch_times.json",
                     "filtered_switch.py", None)  # fmt: skip
        return
    lossy_scene = scene
    for lossy in (True, False):
        scene = lossy_scene if lossy else dataclasses.replace(lossy_scene, beam=dataclasses.replace(lossy_scene.beam, losses=None))
        tag = "losses" if lossy else "lossless"
        cases = [("K=1", 1, 1, None), ("K=2", 2, 2, None)]
        cases += [(f"K=2 until strikes end + {m * 1e3:g} ms, then K=1", 2, 1, end + m) for m in (0.0, 2e-3, 5e-3)]
        for label, kh, kl, sw in cases:
            r = run(scene, kh, kl, sw, args.duration)
            text, fig = summary(f"{tag}: {label}", r, end)
            print(text, flush=True)
            results[f"{tag}: {label}"] = fig
        slow = dataclasses.replace(scene, excitations=tuple(dataclasses.replace(e, duration_s=5 * e.duration_s) for e in scene.excitations))
        r = run(slow, 1, 1, None, min(args.duration, 0.2))
        text, fig = summary(f"{tag}: K=1, strikes 5x longer (0.2 s)", r, max(e.end_s for e in slow.excitations))
        print(text, flush=True)
        results[f"{tag}: K=1 strikes 5x longer"] = fig
    write_result({"duration_s": args.duration, "cases": results}, RESULTS / "filtered_switch.json", "filtered_switch.py", None)


if __name__ == "__main__":
    main()
