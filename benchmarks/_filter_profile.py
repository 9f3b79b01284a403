"""Phase profile of one ``lgvi-filtered`` step (docs/theory.md §15; used by
``bench_realtime.py --profile``): the time of each sweep of the step, measured by
compiled loops that repeat the sweeps on a live state (best of many short runs: the
machine is shared), the whole step by ``advance``, and the filter solve's flops.

Phases: ``strains`` (strain sweep), ``filter`` (``filter_solve``: the stresses as they
are gathered, substitutions, separators, scatter), ``forces`` (the node right-hand sides from the
filtered stresses), ``rest`` = step − those (loads, ``b``, the node solves, moves,
records).
"""
import dataclasses
import time

import numba
import numpy as np

import reissner_audio as ra
from reissner_audio.model._discrete import EXP
from reissner_audio.schemes import _filtered_kernels as fk
from reissner_audio.schemes import _lgvi_kernels as lk
from reissner_audio.schemes.filtered import FilteredLieGroupScheme

DT = 1.0 / 48000.0


@numba.njit(error_model="numpy")
def _phases(work, upto, n_el, ch, ce, kv, strain_map, f_run, f_rows, f_lb, f_sep, f_x, reps):
    """``reps`` times the step's sweeps up to phase ``upto`` (1 strains, 2 filter, 3 forces)."""
    sn = lk.W_S + 6
    for _ in range(reps):
        if strain_map == EXP:
            lk.strain_sweep(work, sn, n_el, EXP)
        else:
            lk.strain_sweep(work, sn, n_el, 0)
        if upto >= 2:
            fk.filter_solve(work, sn, lk.W_S, ch, ce, kv, lk.W_SIG, f_run, f_rows, f_lb, f_sep, f_x)
        if upto >= 3:
            fk.force_sweep(work, sn, n_el, strain_map, lk.W_SIG, lk.W_E)


def _best(fn, reps=100, runs=200):
    fn(1)
    best = float("inf")
    for _ in range(runs):
        t0 = time.perf_counter()
        fn(reps)
        best = min(best, (time.perf_counter() - t0) / reps)
    return best


def filter_flops(s: FilteredLieGroupScheme) -> dict:
    """Flops of one filter solve: ``useful`` (the 6N unknowns' substitutions, 11 a
    position and sweep, and the separators' products) and ``executed`` (all lanes)."""
    f_run, f_rows, f_lb, f_sep, f_x = s._filter
    kd, n_pos = f_sep.shape[1], 2 * len(f_rows)
    n = 6 * s.beam.elements
    lanes = f_sep.shape[3]  # the occupied lanes (the kernel's loops run over them only)
    sep_lanes = 2 * sum(1 for c in range(lanes // 2) if np.any(f_sep[2, :, :, c]))
    useful = 2 * 11 * n + 3 * 2 * kd * kd * sep_lanes + 2 * n
    executed = 2 * 11 * lanes * n_pos + 3 * 2 * kd * kd * lanes + 2 * n
    return {"useful": useful, "executed": executed, "positions": n_pos, "lanes": lanes}


def step_profile(beam: ra.Beam, filter_floor: float = 0.0) -> dict:
    """Per-phase time (µs) of one step of ``beam`` at 48 kHz, one step per sample
    (``filter_floor``: the floored filter's, docs/theory.md §15.11)."""
    s = FilteredLieGroupScheme(beam, DT, filter_floor=filter_floor)
    v = np.zeros((beam.nodes, 6))
    x = np.linspace(0.0, 1.0, beam.nodes)
    v[:, 0], v[:, 4], v[:, 5] = 2.0 * np.sin(3 * x), 0.3 * np.sin(5 * x), 0.2 * np.cos(4 * x)
    s.set_velocity(v)
    s.advance(480)  # a live state (the kernel leaves it in its scratch rows)
    b = beam
    C, eps0, h = b.stiffness, b.stress_free_strain, b.spacing_m
    ch, ce = tuple(C / h), tuple(C * eps0)
    work = s._work.copy()
    times = []
    for upto in (1, 2, 3):
        times.append(_best(lambda r, u=upto: _phases(work, u, b.elements, ch, ce, s._kv_over_dt, b.strain_map_code, *s._filter, r)))
    step = _best(lambda r: s.advance(r), reps=200, runs=60)
    phases = {"strains": times[0], "filter": times[1] - times[0], "forces": times[2] - times[1], "rest": step - times[2]}
    flops = filter_flops(s)
    return {
        "elements": b.elements, "step_us": step * 1e6, "phases_us": {k: v * 1e6 for k, v in phases.items()},
        "filter_flops": flops, "filter_gflops_useful": flops["useful"] / phases["filter"] * 1e-9,
        "realtime_factor_of_steps": DT / step,
    }  # fmt: skip


def profile() -> dict:
    """The steel bar at N = 32 and 48 and the whirling rod's beam (N = 88)."""
    bar = ra.load_preset("steel-bar").beam
    beams = {"steel-bar-32": bar, "steel-bar-48": dataclasses.replace(bar, elements=48), "whirling-rod": ra.load_preset("whirling-rod").beam}
    out = {}
    for name, beam in beams.items():
        out[name] = p = step_profile(beam)
        ph = "  ".join(f"{k} {v:.2f}" for k, v in p["phases_us"].items())
        print(f"profile {name:14s} N={p['elements']:3d} step {p['step_us']:.2f} µs ({p['realtime_factor_of_steps']:.2f}x at K=1): {ph} µs;"
              f" filter {p['filter_flops']['useful']} useful flops, {p['filter_gflops_useful']:.2f} GFLOP/s", flush=True)  # fmt: skip
    out["asm"] = a = packed_counts()
    print(f"profile compiled sweeps (inspect_asm): {a['vmulpd_ymm']} packed vmulpd ymm, {a['vmulsd']} scalar vmulsd", flush=True)
    return out


def packed_counts() -> dict:
    """Packed (``ymm``) and scalar multiplies in the compiled sweeps of :func:`_phases`
    (strains, filter solve, forces): the substitutions' lane loops must be packed."""
    import re

    asm = _phases.inspect_asm(_phases.signatures[0])
    return {"vmulpd_ymm": len(re.findall(r"vmulpd\s[^\n]*ymm", asm)), "vmulsd": len(re.findall(r"vmulsd\s", asm))}


if __name__ == "__main__":  # bench_realtime.py --compare: the profile of another tree, its JSON last
    import json

    print(json.dumps(profile()))
