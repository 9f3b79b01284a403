"""How many fixed-point iterations the node solve of docs/theory.md §3.6 makes on
``whirling-rod``, with the stopping rule before session 10 (stop once the correction just
applied is at round-off, ``|δω| ≤ 10⁻¹⁵|ω|``) and with the kernel's
(``_lgvi_solve_kernels.converged_s``: also stop once the *next* correction, predicted from
the linear rate ``|δω|/|δω_prev|``, would be, at a rate ≤ 10⁻²), replayed in numpy on the right-hand sides
``b`` of live steps (the kernel leaves them in its rows ``W_E``).

Per state: the mean iterations a node, the share of nodes that need more than three, the
node-iterations a step of the kernel's sweeps (full sweeps over the free nodes while more
than 1/``FEW_RUNNING`` still run, then the rest one by one) and the largest distance of the
stopped ``ω`` from the converged fixed point (20 iterations), relative to ``|ω|``.

States: the preset with its strikes and losses at K = 2 (the shipped filter) at 20 ms and
0.2 s, and K = 1 with the floored filter (F = 2, docs/theory.md §15.13) handed over at 0.3 s
by ``change_step``, 0.1 s later; at N = 88 and N = 72. Run from the repository root (about a
minute)::

    PYTHONPATH=. python3 benchmarks/node_solve_iterations.py [--steps 60]
"""
import argparse

import numpy as np
from _common import RESULTS, write_result

import reissner_audio as ra
from reissner_audio.engine.rigid import excitation_load_map
from reissner_audio.schemes import _lgvi_kernels as lk
from reissner_audio.schemes.filtered import FilteredLieGroupScheme
from reissner_audio.schemes.substeps import change_step

FS = 48000.0


def _run(scene, k, t_s, floor=0.0):
    s = FilteredLieGroupScheme(scene.beam, 1.0 / (k * FS), check_stability=False, filter_floor=floor)
    s.set_loads(excitation_load_map(scene.beam, scene.loads))
    n = int(round(t_s * FS)) * k
    sig = np.zeros((len(scene.loads), n))
    for i, load in enumerate(scene.loads):
        load.fill(0, s.dt_s, sig[i])
    s.advance(n, sig)
    return s


def live_states(scene, steps):
    """``(label, scheme, [b of each step])`` of the states above (free nodes without the tip,
    whose offset centre of mass has a solve of its own)."""
    cases = [("K=2 at 0.02 s", _run(scene, 2, 0.02)), ("K=2 at 0.2 s", _run(scene, 2, 0.2))]
    s1 = FilteredLieGroupScheme(scene.beam, 1.0 / FS, check_stability=False, filter_floor=2.0)
    change_step(_run(scene, 2, 0.3), s1)
    s1.advance(int(0.1 * FS))
    cases.append(("K=1 (F=2) at 0.4 s", s1))
    out = []
    for label, s in cases:
        bs = []
        for _ in range(steps):
            s.advance(1)
            bs.append(s._work[lk.W_E : lk.W_E + 6, 1:-1].T.copy())
        out.append((label, s, bs))
    return out


def _correction(a, w, b, Jw, rhoA):
    """``node_correction_s`` of every node at once (rows: nodes)."""
    u = b[:, 3:] / rhoA
    cu = np.cross(w, u)
    den = 1.0 + a * a * np.sum(w * w, axis=1, keepdims=True)
    v = (u - a * cu + a * a * w * np.sum(w * u, axis=1, keepdims=True)) / den
    m = Jw * w
    wm = a * a * np.sum(w * m, axis=1, keepdims=True)
    return (m + a * np.cross(w, m) + wm * w + a * np.cross(v, b[:, 3:]) - b[:, :3]) / Jw


def iterate(a, b, Jw, rhoA, predict, n_iter=8):
    """Iterations of every node and the stopped ``ω`` (the kernel's fixed point from ``b_m/J``)."""
    w = b[:, :3] / Jw
    count = np.zeros(len(b), int)
    running = np.ones(len(b), bool)
    dd_prev = np.zeros(len(b))
    for _ in range(n_iter):
        d = _correction(a, w, b, Jw, rhoA)
        w = np.where(running[:, None], w - d, w)
        count += running
        dd, ww = np.sum(d * d, axis=1), np.sum(w * w, axis=1)
        stop = dd <= 1e-30 * ww
        if predict:
            stop |= (dd * dd <= 1e-30 * ww * dd_prev) & (dd <= 1e-4 * dd_prev)
        running &= ~stop
        dd_prev = dd
        if not running.any():
            break
    return count, w


def sweep_work(counts, few=lk.FEW_RUNNING):
    """Node-iterations of the kernel's sweeps for these per-node counts."""
    n, sweeps = len(counts), 1
    while np.sum(counts > sweeps) * few > n:
        sweeps += 1
    return sweeps * n + int(np.sum(np.maximum(counts - sweeps, 0)))


def measure(scene, steps):
    rows = {}
    for label, s, bs in live_states(scene, steps):
        a, Jw, rhoA = 0.5 * s.dt_s, s._J[:3], s._J[3]
        row = {}
        for rule, predict in (("before", False), ("after", True)):
            counts, work, err = [], [], 0.0
            for b in bs:
                c, w = iterate(a, b, Jw, rhoA, predict)
                _, ref = iterate(a, b, Jw, rhoA, False, n_iter=20)
                counts.append(c)
                work.append(sweep_work(c))
                err = max(err, float(np.max(np.linalg.norm(w - ref, axis=1) / np.linalg.norm(ref, axis=1))))
            c = np.concatenate(counts)
            row[rule] = {"mean_iterations": float(c.mean()), "share_above_3": float(np.mean(c > 3)),
                         "node_iterations_per_step": float(np.mean(work)), "max_rel_distance_from_fixed_point": err}  # fmt: skip
        rows[label] = row
    return rows


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--steps", type=int, default=60, help="live steps replayed per state")
    ap.add_argument("--meshes", default="88,72")
    ap.add_argument("--out", default=str(RESULTS / "node_solve_iterations.json"))
    args = ap.parse_args()
    result = {}
    for n in (int(x) for x in args.meshes.split(",")):
        scene = ra.load_preset("whirling-rod", {"beam.elements": n})
        result[f"N={n}"] = rows = measure(scene, args.steps)
        for label, row in rows.items():
            b, f = row["before"], row["after"]
            print(f"N={n:3d} {label:20s} mean iterations {b['mean_iterations']:.2f} -> {f['mean_iterations']:.2f}"
                  f"  (> 3: {100 * b['share_above_3']:.0f} % -> {100 * f['share_above_3']:.0f} %)"
                  f"  node-iterations a step {b['node_iterations_per_step']:.0f} -> {f['node_iterations_per_step']:.0f}"
                  f"  |ω − ω*|/|ω| ≤ {b['max_rel_distance_from_fixed_point']:.1e} -> {f['max_rel_distance_from_fixed_point']:.1e}",
                  flush=True)  # fmt: skip
    write_result(result, args.out, "node_solve_iterations.py", None)


if __name__ == "__main__":
    main()
