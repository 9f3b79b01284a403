"""Per-phase profile of ``whirling-rod``'s ``lgvi-filtered`` step on live states (N = 88, 48 kHz):
the pilot's K = 2 step at 0.2 s and the floored K = 1 step (``filter_floor`` 2) at 0.4 s of the
shipped render (docs/theory.md §15.13), this tree against the package of git revision ``REV``
in one run, the two trees alternately ``--rounds`` times (the machine is shared: compare within
a round).

The live states are made once, by this tree's ``Synth`` (``render.step_switch``: down at
0.299 s), and saved; every tree steps the same states. Each figure is the best of ``--runs``
short compiled loops (µs a step):

* ``strains`` the strain sweep; ``filter`` the filter solve without the floored numerator
  (gather, substitutions, separators, scatter); ``numerator`` the floored filter's product
  (K = 1 only); ``forces`` the node right-hand sides from the filtered stresses;
* ``nodes`` ``b``, the node solves, velocities, guard and moves (``node_sweeps``, its input rows
  restored each time: the restore timed alone and subtracted);
* ``step`` the whole step (``advance`` from the saved state), ``rest`` = step − the phases.

The loops are compiled with the step kernel's own numba options (``fastmath`` of the tree's
``lgvi_filtered_advance``, else ``lgvi_advance``), so a phase runs the code the step runs (the filter
solve's phase calls the step's own kernel, ``filter_stresses``).

Run from the repository root:
    PYTHONPATH=. python3 benchmarks/step_phases.py [--compare REV] [--rounds 3] [--runs 200] [--out PATH]
"""
import os

os.environ["NUMBA_NUM_THREADS"] = "1"  # before numba is imported (via reissner_audio)

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from _common import RESULTS, write_result

FS = 48000.0
STATES = {"K2": 0.2, "K1": 0.4}  # the render's time (s) of each live state


def make_states(path: str) -> None:
    """Render ``whirling-rod`` to 0.2 s and 0.4 s; save each scheme's state and filter settings."""
    import reissner_audio as ra

    sc = ra.load_preset("whirling-rod")
    syn = ra.Synth(sc)
    syn.prepare(FS, 1024)
    out, done, saved = np.zeros((1024, syn.n_channels)), 0, {}
    for name, t in STATES.items():
        while done < int(t * FS):
            n = min(1024, int(t * FS) - done)
            syn.process(n, out=out[:n])
            done += n
        s = syn._scheme
        for key, val in s.get_state().items():
            saved[f"{name}_{key}"] = val
        saved[f"{name}_dt"] = s.dt_s
        saved[f"{name}_beta"] = np.nan if s._beta is None else s._beta - s._a  # (the floored filter's b = a + β)
        saved[f"{name}_floor"] = s.filter_floor
    np.savez(path, **saved)


def phase_times(path: str, runs: int) -> dict:
    """µs of each phase of both states' steps with this process's package."""
    import numba

    import reissner_audio as ra
    from reissner_audio.schemes import _filtered_kernels as fk
    from reissner_audio.schemes import _lgvi_kernels as lk
    from reissner_audio.schemes.filtered import FilteredLieGroupScheme

    step_kernel = getattr(lk, "lgvi_filtered_advance", lk.lgvi_advance)  # (the filtered step's own, session 11 on)
    opts = {k: v for k, v in step_kernel.targetoptions.items() if k in ("fastmath", "error_model")}
    jit = numba.njit(**opts)
    W_E, W_Q = lk.W_E, lk.W_Q

    @jit
    def phases(work, upto, n_el, ch, ce, kv, f_run, f_rows, f_lb, f_sep, f_x, reps):
        sn = np.int64(lk.W_S + 6)
        for _ in range(reps):
            if upto == 0:
                lk.strain_sweep(work, sn, n_el, 0)
            elif upto == 1:
                lk.filter_stresses(work, sn, np.int64(lk.W_S), ch, ce, kv, np.int64(lk.W_SIG), f_run, f_rows, f_lb, f_sep, f_x)
            else:
                fk.force_sweep(work, sn, n_el, 0, lk.W_SIG, W_E)

    @jit
    def nodes(work, saved, with_sweeps, n_el, dt, h, inv_hw, J, end_c, drag, bc_l, bc_r, n_iter, reps):
        for _ in range(reps):
            for r in range(13):  # the rhs (b is made in place) and the configuration
                row = W_E + r if r < 6 else W_Q + r - 6
                for j in range(n_el + 1):
                    work[row, j] = saved[r, j]
            if with_sweeps:
                lk.node_sweeps(work, lk.W_X, lk.W_X + 6, n_el, dt, h, inv_hw, J, end_c, drag, bc_l, bc_r, n_iter)

    def best(fn, reps):
        fn(1)
        b = np.inf
        for _ in range(runs):
            t0 = time.perf_counter()
            fn(reps)
            b = min(b, (time.perf_counter() - t0) / reps)
        return b * 1e6

    data = np.load(path)
    beam = ra.load_preset("whirling-rod").beam
    out = {}
    for name in STATES:
        beta = float(data[f"{name}_beta"])
        s = FilteredLieGroupScheme(beam, float(data[f"{name}_dt"]), filter_beta=None if np.isnan(beta) else beta,
                                   filter_floor=float(data[f"{name}_floor"]))  # fmt: skip
        state = {k[len(name) + 1:]: data[k] for k in data.files if k.startswith(name + "_") and k[len(name) + 1:] in
                 ("q", "r", "xi", "strain_prev", "step_count")}  # fmt: skip
        s.set_state(state)
        s.advance(1)  # the scratch rows hold this live state's strains, stresses, rhs
        work = s._work.copy()
        n_el, h = beam.elements, beam.spacing_m
        ch, ce = tuple(s._C / h), tuple(s._C * s._eps0)
        f_run, f_rows, f_lb, f_sep, f_x = s._filter
        tail = 2 * (2 * len(f_rows)) * (f_sep.shape[1] + 1) * fk.LANES + 2 * f_run.shape[0]
        bare = f_lb[:tail].copy()  # the filter without its numerator

        def ph(upto, lb):
            return lambda r: phases(work, upto, n_el, ch, ce, s._kv_over_dt, f_run, f_rows, lb, f_sep, f_x, r)

        row = {"strains": best(ph(0, f_lb), 200), "filter": best(ph(1, bare), 200)}
        row["numerator"] = best(ph(1, f_lb), 200) - row["filter"] if f_lb.shape[0] > tail else 0.0
        row["forces"] = best(ph(2, f_lb), 200)
        # the node sweeps' input: the rhs of fresh element sweeps (after a step W_E holds b, made in place)
        phases(work, 0, n_el, ch, ce, s._kv_over_dt, f_run, f_rows, f_lb, f_sep, f_x, 1)
        phases(work, 1, n_el, ch, ce, s._kv_over_dt, f_run, f_rows, f_lb, f_sep, f_x, 1)
        phases(work, 2, n_el, ch, ce, s._kv_over_dt, f_run, f_rows, f_lb, f_sep, f_x, 1)
        saved = np.vstack([work[W_E:W_E + 6], work[W_Q:W_Q + 7]]).copy()

        def nd(sweeps):
            return lambda r: nodes(work, saved, sweeps, n_el, s.dt_s, h, s._inv_hw, s._J, s._end_c, s._drag, s._bc[0], s._bc[1], s.n_iter, r)

        row["nodes"] = best(nd(True), 200) - best(nd(False), 200)

        def step(r):
            s.set_state(state)
            s.advance(r)

        row["step"] = best(step, 200)
        row["rest"] = row["step"] - sum(row[k] for k in ("strains", "filter", "numerator", "forces", "nodes"))
        out[name] = row
    return out


def times_at(tree: str, path: str, runs: int) -> dict:
    here = Path(__file__).resolve().parent
    env = {**os.environ, "PYTHONPATH": f"{tree}{os.pathsep}{here}"}
    cmd = [sys.executable, __file__, "--times-only", path, str(runs)]
    res = subprocess.run(cmd, env=env, cwd=tree, capture_output=True, text=True, check=True)
    return json.loads(res.stdout.strip().splitlines()[-1])


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--compare", metavar="REV", help="also profile the package of this git revision")
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--runs", type=int, default=200, help="timed loops per figure (the best kept)")
    ap.add_argument("--times-only", nargs=2, help=argparse.SUPPRESS)
    ap.add_argument("--out", default=str(RESULTS / "step_phases.json"))
    args = ap.parse_args(argv)
    if args.times_only:
        print(json.dumps(phase_times(args.times_only[0], int(args.times_only[1]))))
        return
    from bench_realtime import export_revision

    here = str(Path(__file__).resolve().parent.parent)
    rounds = []
    with tempfile.TemporaryDirectory() as tmp:
        path = os.path.join(tmp, "states.npz")
        make_states(path)
        before = export_revision(args.compare, os.path.join(tmp, "before")) if args.compare else None
        for r in range(args.rounds):
            row = {"before": times_at(before, path, args.runs)} if before else {}
            row["after"] = times_at(here, path, args.runs)
            rounds.append(row)
            for name in STATES:
                for tree in ("before", "after") if before else ("after",):
                    p = row[tree][name]
                    figs = "  ".join(f"{k} {v:.2f}" for k, v in p.items())
                    print(f"round {r} {name} {tree:6s} {figs} µs", flush=True)
    write_result({"compare": args.compare, "rounds": rounds, "load": os.getloadavg()}, args.out, "step_phases.py", argv)


if __name__ == "__main__":
    main()
