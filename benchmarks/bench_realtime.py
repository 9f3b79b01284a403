"""Real-time factor and conservation errors of every nonlinear 3D scheme, in one run, on
the two 3D scenes: the steel bar forced into 3D (the shipped ``steel-bar`` plus a second
strike across the first, so that it cannot stay in a plane; at its N = 32 and at N = 48,
the mesh that keeps its partials below 5 kHz within 1 cent, docs/theory.md §15.4) and
``whirling-rod``.

For each scene and scheme (``lgvi`` at its own K, ``intrinsic`` at its default K = 2,
``lgvi-filtered`` at K = 1 and 2, and as the scene plans it, ``@planned``, and with
``render.step_switch``, ``@switched``: K down to one step per sample, docs/theory.md §15.13):

* ``realtime_factor``: seconds of audio per wall second of ``render()`` of the scene as
  shipped (losses on), best of ``--repeats`` (the machine is shared; compile untimed);
  a render that blows up is recorded as ``failed``; ``realtime_factor_cpu`` the same
  synthesis over its processor time (:func:`synthesis_cpu_s`, best of ``--repeats``:
  steadier on a shared machine);
* conservation, on the same scene with the losses off, sampled every 5 ms after the
  strikes: ``linear_momentum_error`` = max |P − total impulse| / |impulse| and
  ``angular_momentum_drift`` = max |L − L(first sample)| / (|impulse| L) (free bar
  only: a clamped end takes momentum), ``energy_band`` = (max − min)/mean of the energy
  and ``energy_drift`` = (mean of the last fifth − mean of the first fifth)/mean.

``--compare REV`` times ``lgvi-filtered`` also on the package of git revision ``REV``
(exported with ``git archive`` and run in a subprocess, case by case, interleaved with
this tree's timings): ``realtime_factor_before``. ``--profile`` adds the phase profile
of one ``lgvi-filtered`` step (``benchmarks/_filter_profile.py``; with ``--compare``
also at ``REV``, ``profile_before``); ``--costs`` the bare
step of ``lgvi`` and ``lgvi-filtered`` per scene (:func:`step_costs`: the planner's
``NODE_STEP_COST``); ``--engine-share`` the engine's share of a render
(:func:`engine_share`). ``--scenes`` and ``--schemes`` keep only some rows.

Run from the repository root:
    PYTHONPATH=. python3 benchmarks/bench_realtime.py [--duration 1.0] [--repeats 2] [--compare REV] [--profile] [--costs]
        [--scenes steel-bar-3d-48,whirling-rod] [--schemes lgvi-filtered@1,lgvi-filtered@2] [--out PATH]
"""
import os

os.environ["NUMBA_NUM_THREADS"] = "1"  # before numba is imported (via reissner_audio)
os.environ.setdefault("OMP_NUM_THREADS", "1")

import argparse
import dataclasses
import json
import subprocess
import sys
import tarfile
import tempfile
import time
from pathlib import Path

import numpy as np
from _common import RESULTS, write_result

import reissner_audio as ra
from reissner_audio.engine.renderer import BLOCK_FRAMES, render
from reissner_audio.schemes import get_scheme

SCHEMES = (("lgvi", "auto"), ("intrinsic", "auto"), ("lgvi-filtered", 1), ("lgvi-filtered", 2), ("lgvi-filtered", "planned"),
           ("lgvi-filtered", "switched"))
#: Rows of the scene's own plan (no scheme, K or β given): as planned, and with ``render.step_switch`` (docs/theory.md §15.13).
PLANNED = ("planned", "switched")


def forced_3d_steel_bar(elements: int = 32) -> ra.Scene:
    """The shipped steel bar plus a strike across the first (along y, 3.1 ms later)."""
    sc = ra.load_preset("steel-bar")
    first = sc.excitations[0]
    across = dataclasses.replace(first, time_s=0.0031, position_m=0.31, direction=(0.0, 1.0, 0.0), name="across")
    return dataclasses.replace(sc, beam=dataclasses.replace(sc.beam, elements=elements), excitations=[*sc.excitations, across])


def planned_forced_3d_steel_bar() -> ra.Scene:
    """The forced-3D steel bar on the mesh and filter β the planner picks for 1 cent
    (nonlinear schemes; docs/theory.md §12.5)."""
    from reissner_audio.engine.planner import plan

    p = plan(forced_3d_steel_bar(), tolerance_cents=1.0, allow_linear=False)
    sc = forced_3d_steel_bar(p.elements)
    return dataclasses.replace(sc, render=dataclasses.replace(sc.render, filter_beta=p.filter_beta or "auto"))


def whirling_rod_64() -> ra.Scene:
    """``whirling-rod`` at N = 64 with the filter's β the planner picks there at K = 2
    (``planner.best_filter_beta``; docs/theory.md §15.8: 0.80 cent worst predicted)."""
    from reissner_audio.engine.planner import best_filter_beta, space_errors_cents

    sc = ra.load_preset("whirling-rod", {"beam.elements": 64})
    f_band, space = space_errors_cents(sc.beam, 5000.0)
    beta, _ = best_filter_beta(2 * np.pi * np.asarray(f_band) / (2 * sc.render.sample_rate_hz), space)
    return dataclasses.replace(sc, render=dataclasses.replace(sc.render, filter_beta=beta))


SCENES = {
    "steel-bar-3d": forced_3d_steel_bar,
    "steel-bar-3d-planned": planned_forced_3d_steel_bar,
    "steel-bar-3d-48": lambda: forced_3d_steel_bar(48),
    "whirling-rod": lambda: ra.load_preset("whirling-rod"),
    "whirling-rod-64": whirling_rod_64,
}


def _variant(scene, scheme, k, duration, lossless):
    if k in PLANNED:  # (the plan is lgvi-filtered's on the 3D scenes)
        r = dataclasses.replace(scene.render, scheme=None, oversample="auto", filter_beta="auto", step_switch=k == "switched",
                                duration_s=duration, normalize="none")  # fmt: skip
    else:
        r = dataclasses.replace(scene.render, scheme=scheme, oversample=k, duration_s=duration, normalize="none", step_switch=False)
    beam = dataclasses.replace(scene.beam, losses=None) if lossless else scene.beam
    return dataclasses.replace(scene, beam=beam, render=r)


def timing(scene_name: str, scheme: str, k, duration: float, repeats: int) -> dict:
    """Best real-time factor of ``repeats`` renders (compile untimed), or the failure."""
    base = SCENES[scene_name]()
    k = k if k == "auto" or k in PLANNED else int(k)
    try:
        render(_variant(base, scheme, k, 0.01, lossless=False))  # compile, untimed
        runs = [render(_variant(base, scheme, k, duration, lossless=False)) for _ in range(repeats)]
    except ra.InstabilityError as exc:
        return {"failed": str(exc)}
    best = max(runs, key=lambda r: r.realtime_factor)
    cpu = min(synthesis_cpu_s(_variant(base, scheme, k, duration, lossless=False)) for _ in range(repeats))
    return {"oversample": best.oversample, "dt_s": best.dt_s, "elements": base.beam.elements,
            "realtime_factor": best.realtime_factor, "realtime_factor_cpu": duration / cpu if cpu > 0 else None,
            "steps_per_sample": best.steps_per_sample, "step_changes": [list(c) for c in best.step_changes],
            "wall_s": [r.wall_time_s for r in runs]}  # fmt: skip


def synthesis_cpu_s(scene) -> float:
    """Processor time (s) of the synthesis of ``scene`` by ``Synth.process`` in the blocks
    of ``render()`` (prepare untimed): on a shared machine steadier than the wall time,
    which counts the time the process waits for a core."""
    synth = ra.Synth(scene)
    synth.prepare(scene.render.sample_rate_hz, BLOCK_FRAMES, warm_3d=False)
    total = int(round(scene.render.duration_s * scene.render.sample_rate_hz))
    out = np.zeros((BLOCK_FRAMES, synth.n_channels))
    t0 = time.process_time()
    for done in range(0, total, BLOCK_FRAMES):
        synth.process(min(BLOCK_FRAMES, total - done), out=out)
    return time.process_time() - t0


def engine_share(scene_name: str, runs: int = 5) -> dict:
    """Processor time (µs per output frame) of 0.5 s of the scene (losses on, its own
    scheme and K) through ``Synth.process`` in 1024-frame blocks, the same with the rigid
    field off (a free beam: no refresh pieces), and of the bare steps (``advance`` of
    the same scheme from the same live state, no load), alternately, best of ``runs``."""
    synth = ra.Synth(SCENES[scene_name]())
    synth.prepare(48000.0, BLOCK_FRAMES, warm_3d=False)
    total, k = 24000, synth.oversample
    out = np.zeros((BLOCK_FRAMES, synth.n_channels))
    rigid, scheme = synth._rigid, synth._scheme
    signals, rec = np.zeros_like(synth._signals), np.zeros_like(synth._rec)

    def process(field):
        synth._rigid = field
        synth.reset()
        t0 = time.process_time()
        for done in range(0, total, BLOCK_FRAMES):
            synth.process(min(BLOCK_FRAMES, total - done), out=out)
        return time.process_time() - t0

    def bare():
        synth.reset()
        synth.process(2400)  # vibrating
        t0 = time.process_time()
        for done in range(0, total, BLOCK_FRAMES):
            scheme.advance(min(BLOCK_FRAMES, total - done) * k, signals, rec)
        return time.process_time() - t0

    best = {"process": np.inf, "no_rigid": np.inf, "bare_steps": np.inf}
    for _ in range(runs):
        best["process"] = min(best["process"], process(rigid))
        best["no_rigid"] = min(best["no_rigid"], process(None))
        best["bare_steps"] = min(best["bare_steps"], bare())
    synth._rigid = rigid
    return {key: t / total * 1e6 for key, t in best.items()}


def _live_scheme(name: str, beam, dt_s: float):
    """Scheme ``name`` on ``beam`` at step ``dt_s``, set vibrating (a smooth velocity
    field, then 200 steps)."""
    s = get_scheme(name)(beam, dt_s)
    x = np.linspace(0.0, 1.0, beam.nodes)
    v = np.zeros((beam.nodes, 6))
    if name.startswith("lgvi-planar"):  # in its plane: Ω_z, V_x, V_y
        v[:, 2], v[:, 3], v[:, 4] = 2.0 * np.sin(3 * x), 0.3 * np.sin(5 * x), 0.2 * np.cos(4 * x)
    else:
        v[:, 0], v[:, 4], v[:, 5] = 2.0 * np.sin(3 * x), 0.3 * np.sin(5 * x), 0.2 * np.cos(4 * x)
    s.set_velocity(v)
    s.advance(200)
    return s


def step_costs(scene_name: str, steps: int = 2000, runs: int = 7) -> dict:
    """Processor time of one bare step (``advance``, no load) of ``lgvi`` at its own K, of
    ``lgvi-planar`` at that K and of ``lgvi-filtered`` and ``lgvi-planar-filtered`` at one
    step per sample on the scene's beam, interleaved,
    best of ``runs``; the ratios to ``lgvi`` are the planner's ``NODE_STEP_COST`` (they
    step the same nodes)."""
    beam = SCENES[scene_name]().beam
    fs = 48000.0
    k = max(1, int(np.ceil(1.0 / (fs * get_scheme("lgvi").default_step_s(beam)) - 1e-9)))
    schemes = {"lgvi": _live_scheme("lgvi", beam, 1.0 / (k * fs)), "lgvi-planar": _live_scheme("lgvi-planar", beam, 1.0 / (k * fs)),
               "lgvi-filtered": _live_scheme("lgvi-filtered", beam, 1.0 / fs),
               "lgvi-planar-filtered": _live_scheme("lgvi-planar-filtered", beam, 1.0 / fs)}  # fmt: skip
    best = dict.fromkeys(schemes, np.inf)
    for _ in range(runs):
        for name, s in schemes.items():
            t0 = time.process_time()
            s.advance(steps)
            best[name] = min(best[name], (time.process_time() - t0) / steps)
    return {"elements": beam.elements, "lgvi_k": k, "lgvi_step_us": best["lgvi"] * 1e6,
            "planar_step_us": best["lgvi-planar"] * 1e6, "planar_cost_ratio": best["lgvi-planar"] / best["lgvi"],
            "filtered_step_us": best["lgvi-filtered"] * 1e6, "cost_ratio": best["lgvi-filtered"] / best["lgvi"],
            "planar_filtered_step_us": best["lgvi-planar-filtered"] * 1e6,
            "planar_filtered_cost_ratio": best["lgvi-planar-filtered"] / best["lgvi"]}  # fmt: skip


def conservation(scene) -> dict:
    res = render(scene, diagnostics_every_s=0.005)
    d = res.diagnostics
    end = max(e.time_s + getattr(e, "duration_s", 0.0) for e in scene.excitations)
    after = d[d[:, 0] > end + 0.002]
    E, L, P = after[:, 1], after[:, 2:5], after[:, 5:8]
    impulse = sum(e.impulse_ns * np.asarray(e.direction) for e in scene.excitations)
    n5 = max(1, len(E) // 5)
    out = {"energy_band": float(np.ptp(E) / E.mean()), "energy_drift": float((E[-n5:].mean() - E[:n5].mean()) / E.mean())}
    if all(c == 0 for c in scene.beam.boundary.codes):  # free: the momentum is the impulse's
        size = float(np.linalg.norm(impulse))
        out["linear_momentum_error"] = float(np.abs(P - impulse).max() / size)
        out["angular_momentum_drift"] = float(np.abs(L - L[0]).max() / (size * scene.beam.length_m))
    return out


def export_revision(rev: str, into: str) -> str:
    """The package ``reissner_audio`` of git revision ``rev``, unpacked under ``into``."""
    with tempfile.TemporaryFile() as tar:
        subprocess.run(["git", "archive", rev, "reissner_audio", "presets"], stdout=tar, check=True)
        tar.seek(0)
        with tarfile.open(fileobj=tar) as t:
            t.extractall(into, filter="data")
    return into


def timing_at(tree: str, scene_name: str, scheme: str, k, duration: float, repeats: int) -> dict:
    """:func:`timing` with the package of ``tree`` (a subprocess of this script)."""
    env = {**os.environ, "PYTHONPATH": f"{tree}{os.pathsep}{Path(__file__).resolve().parent}"}
    cmd = [sys.executable, __file__, "--timing-only", scene_name, scheme, str(k), str(duration), str(repeats)]
    out = subprocess.run(cmd, env=env, cwd=tree, capture_output=True, text=True, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def profile_at(tree: str) -> dict:
    """``_filter_profile.profile()`` with the package of ``tree`` (a subprocess), its lines
    printed prefixed ``before``."""
    here = Path(__file__).resolve().parent
    env = {**os.environ, "PYTHONPATH": f"{tree}{os.pathsep}{here}"}
    out = subprocess.run([sys.executable, str(here / "_filter_profile.py")], env=env, cwd=tree, capture_output=True, text=True, check=True)
    lines = out.stdout.strip().splitlines()
    for line in lines[:-1]:
        print("before", line, flush=True)
    return json.loads(lines[-1])


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=1.0, help="audio seconds per render (default 1)")
    ap.add_argument("--repeats", type=int, default=2, help="timed renders per case (best kept)")
    ap.add_argument("--compare", metavar="REV", help="also time lgvi-filtered at this git revision")
    ap.add_argument("--profile", action="store_true", help="add the phase profile of an lgvi-filtered step")
    ap.add_argument("--schemes", help="only these rows, comma-separated labels: lgvi, intrinsic, lgvi-filtered@1, lgvi-filtered@2, "
                    "lgvi-filtered@planned, lgvi-filtered@switched")
    ap.add_argument("--scenes", help=f"only these scenes, comma-separated (of {', '.join(SCENES)})")
    ap.add_argument("--engine-share", action="store_true", help="add the engine's share of a render (processor time per frame)")
    ap.add_argument("--costs", action="store_true", help="add the bare step costs of lgvi and lgvi-filtered (NODE_STEP_COST)")
    ap.add_argument("--timing-only", nargs=5, metavar=("SCENE", "SCHEME", "K", "DURATION", "REPEATS"), help=argparse.SUPPRESS)
    ap.add_argument("--out", default=str(RESULTS / "realtime.json"))
    args = ap.parse_args(argv)
    if args.timing_only:
        scene, scheme, k, duration, repeats = args.timing_only
        print(json.dumps(timing(scene, scheme, k, float(duration), int(repeats))))
        return
    results = {}
    with tempfile.TemporaryDirectory() as tmp:
        before = export_revision(args.compare, tmp) if args.compare else None
        scenes = args.scenes.split(",") if args.scenes else list(SCENES)
        wanted = args.schemes.split(",") if args.schemes else None
        for scene_name in scenes:
            base = SCENES[scene_name]()
            rows = {}
            for scheme, k in SCHEMES:
                if wanted is not None and (scheme if k == "auto" else f"{scheme}@{k}") not in wanted:
                    continue
                row = timing(scene_name, scheme, k, args.duration, args.repeats)
                if before and scheme == "lgvi-filtered":
                    old = timing_at(before, scene_name, scheme, k, args.duration, args.repeats)
                    row["realtime_factor_before"] = old.get("realtime_factor", old.get("failed"))
                    if "realtime_factor_cpu" in old:
                        row["realtime_factor_cpu_before"] = old["realtime_factor_cpu"]
                try:
                    row.update(conservation(_variant(base, scheme, k, args.duration, lossless=True)))
                except ra.InstabilityError as exc:
                    row["lossless_failed"] = str(exc)
                label = f"{scheme}@{k}" if k in PLANNED else f"{scheme}@K={row.get('oversample', k)}"
                if scheme == "lgvi-filtered":
                    row["filter_beta"] = base.render.filter_beta
                rows[label] = row
                figures = "  ".join(f"{key} {val:.3g}" for key, val in row.items() if isinstance(val, float) and key != "dt_s")
                fails = "  ".join(row[key][:50] for key in ("failed", "lossless_failed") if key in row)
                print(f"{scene_name:16s} {label:18s} {figures}  {fails}", flush=True)
            if args.engine_share:
                rows["engine_share_us_per_frame"] = e = engine_share(scene_name)
                print(f"{scene_name:16s} per frame (CPU): process {e['process']:.3f} us, without the rigid field "
                      f"{e['no_rigid']:.3f} us, bare steps {e['bare_steps']:.3f} us", flush=True)  # fmt: skip
            if args.costs:
                rows["step_costs"] = c = step_costs(scene_name)
                print(f"{scene_name:16s} bare step (CPU): lgvi {c['lgvi_step_us']:.3f} us (K = {c['lgvi_k']}), lgvi-planar "
                      f"{c['planar_step_us']:.3f} us: {c['planar_cost_ratio']:.2f}, lgvi-filtered {c['filtered_step_us']:.3f} us: "
                      f"{c['cost_ratio']:.2f}, lgvi-planar-filtered {c['planar_filtered_step_us']:.3f} us: "
                      f"{c['planar_filtered_cost_ratio']:.2f} lgvi node-steps", flush=True)  # fmt: skip
            results[scene_name] = rows
    result = {"duration_s": args.duration, "repeats": args.repeats, "compare": args.compare, "scenes": results}
    if args.profile:
        from _filter_profile import profile

        if args.compare:  # the same profile with the package of REV first (a subprocess)
            with tempfile.TemporaryDirectory() as tmp:
                result["profile_before"] = profile_at(export_revision(args.compare, tmp))
        result["profile"] = profile()
    write_result(result, args.out, "bench_realtime.py", argv)


if __name__ == "__main__":
    main()
