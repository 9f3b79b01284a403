"""Can a state-computed bound tell when ``whirling-rod`` may drop from K = 2 to one step
per sample (docs/theory.md §15.11, §15.8)? One K = 2 run of the preset (shipped filter,
its losses), read every ``--read`` seconds:

* ``G`` = ``x₁ · max_j |h κ_j|``, ``x₁ = (ω_max Δt₁)²`` of the K = 1 step, ``κ`` the
  bending curvature of element ``j``: the size of the geometric shift of the stiff
  cluster that the rest-state filter does not see (§15.11: about ±2.2 at 26 ms, where
  ``G`` ≈ 20); and ``G_env``, its running maximum over the last ``--window`` seconds
  (one whirl period is 37 ms: a snapshot of an orbit misses the clamp's peaks);
* the hidden ratio ``V/V_Δt`` and the energy.

Then at each ``--switch-times`` the K = 2 state is handed (``change_step``) to a K = 1
scheme with the floored filter (``--floor``, default 2; 0 the shipped one) and run for
``--after`` seconds: does it blow up, and what did ``G_env`` read at the switch? A
threshold on ``G_env`` is a usable criterion only if it separates the safe switches from
the unsafe ones with margin. Printed and written to
``benchmarks/results/whirl_switch_criterion.json``. Run from the repository root::

    PYTHONPATH=. python3 benchmarks/whirl_switch_criterion.py [--switch-times 0.03,0.05,0.07,0.1,0.15,0.2,0.3] [--after 0.5]
"""
import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse  # noqa: E402
import copy  # noqa: E402

import numpy as np  # noqa: E402
from _common import RESULTS, write_result  # noqa: E402

import reissner_audio as ra  # noqa: E402
from reissner_audio.engine.rigid import excitation_load_map  # noqa: E402
from reissner_audio.model._discrete import compute_strains  # noqa: E402
from reissner_audio.model.linear import linear_model  # noqa: E402
from reissner_audio.schemes.filtered import FilteredLieGroupScheme  # noqa: E402
from reissner_audio.schemes.substeps import change_step  # noqa: E402

FS = 48000.0


def bending_strain_max(s) -> float:
    """``max_j |h κ_j|`` of the scheme's configuration (κ: bending curvature, 1/m)."""
    b = s.beam
    he = np.zeros((b.elements, 6))
    compute_strains(s.q, s.r, b.strain_map_code, he)
    e = he - b.spacing_m * b.stress_free_strain[None, :]
    return float(np.hypot(e[:, 1], e[:, 2]).max())


def k2_run(scene, t_end, read_s, window_s, keep_at):
    """The preset at K = 2 to ``t_end``: readings, and copies of the scheme at ``keep_at``."""
    beam = scene.beam
    s = FilteredLieGroupScheme(beam, 1.0 / (2 * FS))
    s.set_loads(excitation_load_map(beam, scene.loads))
    x1 = (float(linear_model(beam).angular_frequencies.max()) / FS) ** 2
    frames = int(round(read_s * FS))
    marks = sorted(int(round(t * FS)) for t in keep_at)
    rows, kept, frame, hist = [], {}, 0, []
    n_win = max(1, int(round(window_s / read_s)))
    while frame < int(round(t_end * FS)):
        stop = frame + frames
        nxt = [m for m in marks if frame < m <= stop]
        stop = nxt[0] if nxt else stop
        n = 2 * (stop - frame)
        sig = np.zeros((max(len(scene.loads), 1), n))
        for i, load in enumerate(scene.loads):
            load.fill(2 * frame, s.dt_s, sig[i])
        s.advance(n, sig)
        frame = stop
        g = x1 * bending_strain_max(s)
        hist.append(g)
        row = {"t_s": frame / FS, "G": g, "G_env": max(hist[-n_win:]), "ratio": s.hidden_potential_ratio(),
               "energy_j": s.diagnostics().energy_j}  # fmt: skip
        rows.append(row)
        if frame in marks:
            kept[frame] = (copy.deepcopy(s), row)
    return rows, kept, x1


def after_switch(s_hi, floor, after_s, x1, read_s):
    """Hand ``s_hi`` to K = 1 with ``floor``; run ``after_s``: (blew up at, max V/V_Δt,
    max G on the K = 1 path)."""
    lo = FilteredLieGroupScheme(s_hi.beam, 1.0 / FS, filter_floor=floor)
    change_step(s_hi, lo)
    ratio, g = 1.0, 0.0
    for _ in range(int(round(after_s / read_s))):
        try:
            lo.advance(int(round(read_s * FS)))
        except ra.InstabilityError as exc:
            return exc.time_s, ratio, g
        ratio = max(ratio, lo.hidden_potential_ratio())
        g = max(g, x1 * bending_strain_max(lo))
    return None, ratio, g


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--switch-times", default="0.03,0.05,0.07,0.1,0.15,0.2,0.3")
    ap.add_argument("--after", type=float, default=0.5, help="seconds of K = 1 after each switch")
    ap.add_argument("--floor", type=float, default=2.0)
    ap.add_argument("--read", type=float, default=2.5e-3)
    ap.add_argument("--window", type=float, default=0.04)
    ap.add_argument("--out", default=str(RESULTS / "whirl_switch_criterion.json"))
    args = ap.parse_args()
    scene = ra.load_preset("whirling-rod")
    times = [float(t) for t in args.switch_times.split(",")]
    rows, kept, x1 = k2_run(scene, max(times), args.read, args.window, times)
    print(f"x1 = (w_max dt1)^2 = {x1:.4g}", flush=True)
    for r in rows[:: max(1, int(round(0.01 / args.read)))]:
        print(f"t {r['t_s']:.4f} s  G {r['G']:7.3f}  G_env {r['G_env']:7.3f}  V/Vdt {r['ratio']:.5f}  E {r['energy_j']:.4e} J")
    switches = []
    for frame, (s_hi, row) in sorted(kept.items()):
        blew, ratio, g_lo = after_switch(s_hi, args.floor, args.after, x1, args.read)
        switches.append({"switch_s": frame / FS, "G": row["G"], "G_env": row["G_env"], "blew_up_s": blew, "ratio_max": ratio,
                         "G_max_at_k1": g_lo})  # fmt: skip
        print(f"switch to K = 1 (floor {args.floor:g}) at {frame / FS:.4f} s: G {row['G']:.3f}  G_env {row['G_env']:.3f}  "
              f"-> {'BLEW UP at %.4f s' % blew if blew is not None else 'bounded for %g s' % args.after}, V/Vdt <= {ratio:.5f}, "
              f"G <= {g_lo:.3f} at K = 1",
              flush=True)  # fmt: skip
    write_result({"floor": args.floor, "x1": x1, "window_s": args.window, "readings": rows, "switches": switches},
                 args.out, "whirl_switch_criterion.py", None)  # fmt: skip


if __name__ == "__main__":
    main()
