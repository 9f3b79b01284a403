"""Command line: ``reissner-audio render | presets | info | compare | validate | bench``.

Exit codes: 0 success; 2 bad input (one line naming the field, no traceback);
3 the scheme became unstable (no file written); 130 interrupted (no file written);
143 / 129 SIGTERM / SIGHUP (handled like Ctrl-C: temporaries removed, nothing written);
141 the reader of stdout went away (quietly, like standard Unix tools).
``validate``: 0 every check held, 1 a check failed, 2 bad input.
``compare`` writes a whole folder or nothing.
This is the only module that prints.
"""
from __future__ import annotations

import argparse
import json
import math
import sys
from ..errors import InstabilityError, ReissnerError
from ._common import _overrides, _progress_bar

PROG = "reissner-audio"
#: Node-steps per second of the explicit kernel on one core (benchmarks/bench_lgvi.py:
#: 22–44 M at N = 32 on the machines measured so far), used only to estimate render
#: times in ``info``: a rough figure, machine-dependent by 2×.
NODE_STEPS_PER_S = 2.5e7


def _runs_on(scene, scheme: str) -> tuple[str, int | None]:
    """The scheme a render or a live Synth runs, and its K where it differs from the
    scene's: for a nonlinear scene without a chosen scheme, the cheapest within the
    tolerance (docs/theory.md §12.7; the planar one at the 3D step)."""
    from ..engine.planner import nonlinear_scheme

    if scene.render.model != "nonlinear" or scene.render.scheme is not None:
        return scheme, None
    from ..schemes import FILTERED_SCHEMES

    name, k = nonlinear_scheme(scene)
    return name, (k if name in FILTERED_SCHEMES else None)


def _scene(args) -> "Scene":  # noqa: F821
    from ..presets.loader import load_preset

    return load_preset(args.preset, _overrides(args.set))


def scene_info(scene) -> dict:
    """Derived figures of a scene (what ``info`` prints)."""
    from ..model.linear import linear_model

    beam = scene.beam
    lm = linear_model(beam)
    k, dt = scene.oversampling()
    fs = scene.render.sample_rate_hz
    straight = not any(beam.curvature_per_m)
    families = {}
    if straight:
        for fam, label in (("bend3", "bending (y)"), ("bend2", "bending (z)"), ("torsion", "torsion"), ("axial", "axial")):
            f = lm.modes_of(fam, below_hz=0.5 * fs)
            families[label] = [round(float(x), 3) for x in f[f < 0.5 * fs][:8]]
    else:
        f = lm.modes(math.pi * fs)[0] / (2 * math.pi)
        families["all"] = [round(float(x), 3) for x in f[(f > 1e-3) & (f < 0.5 * fs)][:12]]
    from ..schemes import get_scheme

    cls = get_scheme(scene.render.scheme_name)
    from ..engine.planner import NODE_STEP_COST

    runs_on, k_runs = _runs_on(scene, cls.name)
    if k_runs is not None:
        k, dt = k_runs, 1.0 / (k_runs * fs)
    if cls.nonlinear:
        work = beam.nodes * k * fs * NODE_STEP_COST.get(runs_on, 1.0)  # in lgvi node-steps
    else:
        work = len(lm.modes(2 * math.pi * 0.45 * k * fs)[0]) * k * fs / 3.0  # a mode ~ 1/3 node
    # the step a planar run takes is the 3D scheme's; lgvi-filtered has no explicit limit
    limit = getattr(cls if runs_on == "lgvi-planar" else get_scheme(runs_on), "stability_limit_s", None)
    return {
        "name": scene.name,
        "description": scene.description,
        "beam": {
            "length_m": beam.length_m,
            "elements": beam.elements,
            "mass_kg": beam.mass_kg,
            "section": beam.section.shape,
            "boundary": [beam.boundary.left, beam.boundary.right],
            "tension_n": beam.boundary.tension_n,
            "strain_map": beam.strain_map,
        },
        "linear_partials_hz": families,
        "omega_max_rad_s": lm.omega_max,
        "stability_limit_s": None if limit is None else limit(beam),
        "scheme": cls.name,  # the scene's (its render.scheme, or the model's default)
        "runs_on": runs_on,  # what a render or a Synth runs, at "oversample"
        "scheme_options": dict(scene.render.scheme_options),
        "model": scene.render.model,
        "sample_rate_hz": fs,
        "oversample": k,
        "step_s": dt,
        "omega_max_dt": lm.omega_max * dt,
        "node_steps_per_audio_s": work,
        "estimated_realtime_factor": NODE_STEPS_PER_S / work,
        "excitations": [e.kind for e in scene.excitations],
        "pickups": [f"{p.quantity} at {p.position_m:g} m" for p in scene.pickups],
    }


def cmd_render(args) -> int:
    from ..engine.renderer import check_outputs, render_to_wav
    from ..presets.loader import find_preset

    scene = _scene(args)
    check_outputs(scene, args.output, args.diagnostics, find_preset(args.preset))  # before any work
    # a bar for a long render on a terminal (the estimate plans the scene: not for a pipe)
    long = not args.quiet and sys.stderr.isatty() and scene.render.duration_s / scene_info(scene)["estimated_realtime_factor"] > 3.0
    bar, progress = _progress_bar("render", long)

    try:
        result = render_to_wav(scene, args.output, progress=progress, diagnostics_path=args.diagnostics)
    finally:
        if bar is not None:
            bar.close()
    w = result.wav
    msg = (
        f"wrote {w.path}: {w.frames} frames, {w.channels} ch, {result.sample_rate_hz:g} Hz, {w.subtype}; "
        f"{result.scheme} at {result.step_text(k_suffix='x')}, "
        f"{result.realtime_factor:.2f}x real time; peak {result.peak:.4g}"
    )
    if result.peak == 0.0:
        msg += "; SILENT: every sample is zero (no excitation reached the pickups)"
    elif result.normalize == "peak":
        msg += f", gain {result.gain:.4g} (-1 dBFS)"
    if w.clipped_samples:
        msg += f"; CLIPPED {w.clipped_samples} samples"
    if not args.quiet:
        print(msg)
    return 0


def cmd_presets(args) -> int:
    from ..presets.loader import list_presets

    rows = list_presets()
    width = max((len(n) for n, _ in rows), default=0)
    for name, desc in rows:
        print(f"{name:<{width}}  {desc}")
    return 0


def plan_info(scene, tolerance_cents: float, band_hz: float | None) -> dict:
    """The planner's choice for a scene, as printed by ``info --plan``."""
    from ..engine.planner import plan

    p = plan(scene, tolerance_cents, band_hz)
    return {
        "model": p.model, "scheme": p.scheme, "elements": p.elements, "oversample": p.oversample,
        "planar": p.planar, "errors_cents": p.errors_cents, "node_steps_per_audio_s": p.node_steps_per_s,
        "estimated_realtime_factor": NODE_STEPS_PER_S / p.node_steps_per_s, "reasons": p.reasons,
    }  # fmt: skip


def cmd_info(args) -> int:
    scene = _scene(args)
    want_plan = args.plan or scene.render.model == "auto"
    if scene.render.model == "auto":
        import dataclasses

        scene = dataclasses.replace(scene, render=dataclasses.replace(scene.render, model="nonlinear"))
    info = scene_info(scene)
    if want_plan:
        info["plan"] = plan_info(scene, args.tolerance_cents, args.band_hz)
    if args.json:
        print(json.dumps(info, indent=2))
        return 0
    b = info["beam"]
    print(f"{info['name']}: {info['description']}")
    print(f"  beam      {b['length_m']:g} m {b['section']}, {b['elements']} elements, {b['mass_kg']:.4g} kg, "
          f"ends {b['boundary'][0]}/{b['boundary'][1]}" + (f", tension {b['tension_n']:g} N" if b["tension_n"] else ""))  # fmt: skip
    for fam, f in info["linear_partials_hz"].items():
        print(f"  {fam:<12}" + ", ".join(f"{x:.1f}" for x in f) + " Hz")
    print(f"  omega_max {info['omega_max_rad_s']:.6g} rad/s ({info['omega_max_rad_s'] / (2 * math.pi):.6g} Hz)")
    if info["stability_limit_s"] is not None:
        print(f"  limit     dt < {info['stability_limit_s'] * 1e6:.4g} us")
    opts = "".join(f", {k} = {v}" for k, v in info["scheme_options"].items())
    runs = info["runs_on"]
    if runs == "lgvi-planar":
        opts += f"; {runs} while the motion stays in its plane"
        runs = info["scheme"]
    elif runs != info["scheme"]:
        opts += "; none chosen: the cheapest within the tolerance, at the K its pilot asks for"
    print(f"  scheme    {runs} ({info['model']}{opts}), oversample {info['oversample']} at "
          f"{info['sample_rate_hz']:g} Hz: dt = {info['step_s'] * 1e6:.4g} us, omega_max*dt = {info['omega_max_dt']:.3f}")  # fmt: skip
    print(f"  cost      {info['node_steps_per_audio_s']:.3g} node-steps per audio second, "
          f"about {info['estimated_realtime_factor']:.2f}x real time on one core")  # fmt: skip
    if "plan" in info:
        p = info["plan"]
        print(f"  plan      {p['model']} with {p['scheme']!r}, {p['elements']} elements, oversample {p['oversample']}: "
              f"about {p['estimated_realtime_factor']:.2f}x real time; errors (cents) "
              + ", ".join(f"{k} {v:.3g}" for k, v in p["errors_cents"].items()))  # fmt: skip
        for r in p["reasons"]:
            print(f"            - {r}")
    return 0


def _number_list(field: str, items: list[str], allowed: str) -> list[float]:
    from ..errors import ParameterError

    out = []
    for item in items:
        try:
            out.append(float(item))
        except ValueError:
            raise ParameterError(field, items, allowed) from None
    return out


def cmd_compare(args) -> int:
    from ..studies.compare import check_amplitudes, compare, default_amplitudes
    from ..errors import ParameterError

    if args.amplitudes is None:
        amplitudes = default_amplitudes(args.preset)
    else:
        amplitudes = check_amplitudes(_number_list("--amplitudes", args.amplitudes, "one or more numbers > 0"))
    duration = None
    if args.duration is not None:
        try:
            duration = float(args.duration)
        except ValueError:
            raise ParameterError("--duration", args.duration, "a duration > 0 s") from None
        if not (math.isfinite(duration) and duration > 0):
            raise ParameterError("--duration", args.duration, "a duration > 0 s")
    bar, progress = _progress_bar("compare", not args.quiet)

    try:
        result = compare(args.preset, amplitudes, args.output, _overrides(args.set), duration, progress)
    finally:
        if bar is not None:
            bar.close()
    if args.quiet:
        return 0
    print(f"compared {result.preset}: {result.scheme_nonlinear} against {result.scheme_linear}, both at "
          f"{result.oversample}x ({result.dt_s * 1e6:.3g} us), {result.duration_s:g} s at {result.sample_rate_hz:g} Hz; "
          f"fundamental {result.fundamental_model_hz:.2f} Hz (linear model), pickup {result.channel} ({result.unit})")  # fmt: skip
    for r in result.rows:
        extra = "none" if not math.isfinite(r.extra_level_db) else f"{r.extra_level_db:.1f} dB ({len(r.extra_partials_hz)})"
        print(f"  A = {r.amplitude:<8g} shift {r.shift_cents:+9.2f} cents ({r.f_nonlinear_hz:.3f} vs {r.f_linear_hz:.3f} Hz), "
              f"glide {r.glide_start_cents:+.1f} -> {r.glide_end_cents:+.1f} cents, difference {r.difference_db:7.1f} dB, "
              f"extra partials {extra}")  # fmt: skip
    for nl, lin in result.wav_paths:
        print(f"wrote {nl}")
        print(f"wrote {lin}")
    for path in result.figures.values():
        print(f"wrote {path}")
    print(f"wrote {result.summary}")
    print(f"wrote {result.page}")
    return 0


def _strictness(text: str) -> int:
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not an integer from 1 to 10") from None
    if not 1 <= v <= 10:
        raise argparse.ArgumentTypeError(f"{v} is not an integer from 1 to 10")
    return v


def _seed(text: str) -> int:
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not an integer >= 0") from None
    if not 0 <= v < 2**32:
        raise argparse.ArgumentTypeError(f"{v} is not an integer from 0 to 4294967295")
    return v


def cmd_validate(args) -> int:
    """Run the validation suite; one line per check with its figure."""
    from ..validate import Context, check_names, iter_validation

    only = None
    if args.only:
        only = [c.strip() for item in args.only for c in item.split(",") if c.strip()]
    names = check_names(only)
    ctx = Context(args.preset, _overrides(args.set), seed=args.seed, strictness=args.strictness)
    width = max(len(n) for n in names)
    scheme, k = _runs_on(ctx.scene, ctx.scene.render.scheme_name)
    k = ctx.scene.oversampling()[0] if k is None else k
    print(f"validate {ctx.name} ({ctx.path}), strictness {ctx.strictness}, seed {ctx.seed}: "
          f"{ctx.scene.beam.elements} elements, {scheme} at K = {k}, {ctx.scene.render.sample_rate_hz:g} Hz")  # fmt: skip
    failed = []
    total = 0.0
    for r in iter_validation(ctx, only):
        total += r.seconds
        mark = "PASS" if r.passed else "FAIL"
        skipped = f", {r.skipped} skipped" if r.skipped else ""
        print(f"{mark} {r.name:<{width}}  {r.cases:5d} cases, {r.failures:3d} failures{skipped}  {r.figure}  [{r.seconds:.1f} s]", flush=True)
        if r.detail and (args.verbose or not r.passed):
            print(f"     {'':<{width}}  {r.detail}", flush=True)
        if not r.passed:
            failed.append(r.name)
    n = len(names)
    if failed:
        print(f"{len(failed)} of {n} checks failed ({', '.join(failed)}) in {total:.1f} s")
        return 1
    print(f"all {n} checks passed in {total:.1f} s")
    return 0


def _add_validate_parser(sub) -> None:
    v = sub.add_parser("validate", help="run the validation suite (block sizes, lifecycle, rates, automation, values, "
                                         "guards, allocation, fuzzing, WAV, long runs) on a preset")  # fmt: skip
    v.add_argument("preset", help="a preset name (see 'presets') or a .toml path")
    v.add_argument("--seed", type=_seed, default=0, help="seed of every random choice (default 0)")
    v.add_argument("--strictness", type=_strictness, default=5, metavar="1..10",
                   help="more cases and longer excerpts as it grows (default 5)")  # fmt: skip
    v.add_argument("--set", action="append", metavar="KEY=VALUE", help="override a preset value before every check")
    v.add_argument("--only", action="append", metavar="CHECK[,CHECK]", help="run only these checks")
    v.add_argument("-v", "--verbose", action="store_true", help="print every check's detail line")
    v.set_defaults(func=cmd_validate)


def _study_out(args) -> "Path | None":  # noqa: F821
    from pathlib import Path

    from ..errors import ParameterError

    if args.output is None:
        return None
    out = Path(args.output).expanduser()
    if not out.is_dir() and not out.parent.is_dir():
        raise ParameterError("-o", args.output, "an existing folder, or a new one in an existing folder")
    return out


def _write_study(out, stem: str, data: dict, plot, result) -> list:
    """Write ``stem``.json and ``stem``.png into ``out`` (created if needed)."""
    from ..audio._paths import atomic_write, check_output_path

    out.mkdir(exist_ok=True)
    path = check_output_path(out / f"{stem}.json", "-o")
    check_output_path(out / f"{stem}.png", "-o")
    atomic_write(path, lambda tmp: tmp.write_text(json.dumps(data, indent=1), encoding="utf-8"), suffix=".json.part", field="-o")
    return [path, plot(result, out / f"{stem}.png")]


def cmd_bench_studies(args) -> int:
    """``bench --work-precision`` / ``--stability-map``: the studies on one preset."""
    from ..errors import ParameterError
    from ..studies import stability_map, work_precision

    if len(args.presets) != 1:
        raise ParameterError("presets", args.presets, "exactly one preset with --work-precision or --stability-map")
    preset = args.presets[0]
    out = _study_out(args)
    over = _overrides(args.set)
    written = []
    if args.work_precision:
        r = work_precision(preset, elements=args.elements, oversample=args.oversample, duration_s=args.study_seconds, overrides=over,
                           band_hz=min(10_000.0, 0.45 * load_fs(preset, over)))  # fmt: skip
        ref = r.reference
        print(f"work-precision {r.scene}: {len(ref.partials_hz)} partials below {r.band_hz:g} Hz, reference {ref.scheme} "
              f"N = {ref.elements} (uncertainty {ref.uncertainty_max_cents:.3g} cents, {ref.uncertainty_spectral_db:.1f} dB)")  # fmt: skip
        print(f"  {'scheme':<10} {'N':>4} {'K':>5} {'cpu s/s':>8} {'max cents':>10} {'rms cents':>10} {'spectral dB':>11}")
        for x in r.rows:
            if x.status != "ok":
                print(f"  {x.scheme:<10} {x.elements:>4} {x.oversample:>5}  failed: {x.message}")
            else:
                print(f"  {x.scheme:<10} {x.elements:>4} {x.oversample:>5} {x.cpu_s_per_audio_s:>8.3g} {x.max_cents:>10.3g} "
                      f"{x.rms_cents:>10.3g} {x.spectral_error_db:>11.1f}")  # fmt: skip
        if out is not None:
            from ..studies.plots import plot_work_precision

            written += _write_study(out, "work_precision", r.to_dict(), plot_work_precision, r)
    if args.stability_map:
        maps = []
        for scheme in ("lgvi", "intrinsic", "modal"):
            m = stability_map(preset, scheme, omega_dt=args.omega_dt, strengths=args.strengths,
                              duration_s=args.study_seconds, overrides=over)  # fmt: skip
            maps.append(m)
            lim = "none" if m.limit_omega_dt is None else f"{m.limit_omega_dt:.4f}"
            print(f"stability-map {m.scene} {m.scheme}: N = {m.elements}, limit omega_max*dt {lim}, "
                  f"tolerance {m.tolerance_cents:g} cents")  # fmt: skip
            print(f"  {'strength':>9} | " + " ".join(f"{x:>11g}" for x in m.omega_dt))
            for a, row in zip(m.strengths, m.cells):
                print(f"  {a:>9g} | " + " ".join(f"{c.status:>11}" for c in row))
        if out is not None:
            from ..studies.plots import plot_stability_map

            written += _write_study(out, "stability_map", {"maps": [m.to_dict() for m in maps]},
                                    lambda ms, p: plot_stability_map(ms, p), maps)  # fmt: skip
    for p in written:
        print(f"wrote {p}")
    return 0


def load_fs(preset, over) -> float:
    from ..presets.loader import load_preset

    return load_preset(preset, over).render.sample_rate_hz


#: Longest audio ``bench`` renders per preset or study cell (s).
BENCH_MAX_S = 600.0


def _in_range(field: str, value: float, lo: float, hi: float, unit: str) -> None:
    from ..errors import ParameterError

    if not (math.isfinite(value) and lo <= value <= hi):
        raise ParameterError(field, value, f"a number from {lo:g} to {hi:g} {unit}")


def cmd_bench(args) -> int:
    from ..presets.loader import list_presets
    from ..engine.timing import block_timing

    _in_range("--seconds", args.seconds, 1e-3, BENCH_MAX_S, "s")
    _in_range("--study-seconds", args.study_seconds, 1e-3, BENCH_MAX_S, "s")
    _in_range("--block", args.block, 1, 65536, "frames")
    if args.work_precision or args.stability_map:
        return cmd_bench_studies(args)
    if args.output is not None:
        from ..errors import ParameterError

        raise ParameterError("-o", args.output, "given only with --work-precision or --stability-map")
    names = args.presets or [n for n, _ in list_presets()]
    print(f"{'preset':<18} {'scheme':<14} {'K':>4} {'RTF':>7} {'p50 ms':>8} {'p99 ms':>8} {'budget':>7}  (blocks of {args.block})")
    for name in names:
        from ..presets.loader import load_preset

        scene = load_preset(name, _overrides(args.set))
        t = block_timing(scene, args.seconds, args.block)
        print(f"{name:<18} {t.scheme:<14} {t.oversample:>4} {t.realtime_factor:>7.2f} {t.p50_ms:>8.3f} {t.p99_ms:>8.3f} {t.budget_ms:>7.3f}")
    return 0


def build_parser() -> argparse.ArgumentParser:
    from .._version import __version__

    p = argparse.ArgumentParser(prog=PROG, description="Sound from the nonlinear physics of Reissner beams.")
    p.add_argument("--version", action="version", version=f"{PROG} {__version__}")
    sub = p.add_subparsers(dest="command", required=True)
    r = sub.add_parser("render", help="render a preset to a WAV file")
    r.add_argument("preset", help="a preset name (see 'presets') or a .toml path")
    r.add_argument("-o", "--output", required=True, help="output WAV path")
    r.add_argument("--set", action="append", metavar="KEY=VALUE", help="override a preset value, e.g. render.duration_s=1")
    r.add_argument("--diagnostics", metavar="CSV", help="also write energy and momenta against time")
    r.add_argument("-q", "--quiet", action="store_true", help="no progress bar, no summary")
    r.set_defaults(func=cmd_render)
    ls = sub.add_parser("presets", help="list the shipped presets")
    ls.set_defaults(func=cmd_presets)
    i = sub.add_parser("info", help="derived figures of a preset: partials, stable step, cost")
    i.add_argument("preset")
    i.add_argument("--set", action="append", metavar="KEY=VALUE")
    i.add_argument("--json", action="store_true", help="machine-readable output")
    i.add_argument("--plan", action="store_true", help="also run the scene planner (always when render.model = auto)")
    i.add_argument("--tolerance-cents", type=float, default=1.0, help="planner pitch tolerance (cents)")
    i.add_argument("--band-hz", type=float, default=None, help="planner band: highest partial that matters (Hz)")
    i.set_defaults(func=cmd_info)
    c = sub.add_parser("compare", help="the nonlinear model against its linearisation: WAV pairs, figures, numbers")
    c.add_argument("preset", help="a preset name (see 'presets') or a .toml path")
    c.add_argument("-o", "--output", required=True, metavar="DIR",
                   help="output folder (an existing one, or a new one in an existing folder)")
    c.add_argument("--amplitudes", nargs="*", metavar="A",
                   help="factors on every excitation's strength (default: a set that shows the effect for the preset)")
    c.add_argument("--set", action="append", metavar="KEY=VALUE", help="override a preset value, e.g. beam.elements=16")
    c.add_argument("--duration", metavar="S", help="length of every render (s); default the preset's")
    c.add_argument("-q", "--quiet", action="store_true", help="no progress bar, no summary")
    c.set_defaults(func=cmd_compare)
    _add_validate_parser(sub)
    from .midi import register as register_midi

    register_midi(sub)
    b = sub.add_parser("bench", help="real-time factor and 99th-percentile block time of presets")
    b.add_argument("presets", nargs="*", help="preset names (default: all shipped presets)")
    b.add_argument("--seconds", type=float, default=0.5, help="audio rendered per preset (s)")
    b.add_argument("--block", type=int, default=64, help="block size (frames)")
    b.add_argument("--set", action="append", metavar="KEY=VALUE", help="override applied to every preset")
    b.add_argument("--work-precision", action="store_true",
                   help="CPU cost against pitch and spectral error per scheme, on a small grid (one preset)")
    b.add_argument("--stability-map", action="store_true",
                   help="stable / inaccurate / failed over omega_max*dt and strength per scheme (one preset)")
    b.add_argument("--study-seconds", type=float, default=0.1, help="length of each study render (s)")
    b.add_argument("--elements", type=int, nargs="+", default=[4, 8], metavar="N",
                   help="work-precision: the meshes (default 4 8, a quick look; the reference is 4x the finest)")  # fmt: skip
    b.add_argument("--oversample", type=float, nargs="+", default=[1.0], metavar="F",
                   help="work-precision: factors on each scheme's automatic oversampling (default 1)")  # fmt: skip
    b.add_argument("--omega-dt", type=float, nargs="+", default=[1.0, 1.8, 2.2, 8.0], metavar="X",
                   help="stability map: the steps as omega_max*dt (default 1 1.8 2.2 8)")  # fmt: skip
    b.add_argument("--strengths", type=float, nargs="+", default=[1e-3, 0.3], metavar="A",
                   help="stability map: factors on the excitation strength (default 0.001 0.3)")  # fmt: skip
    b.add_argument("-o", "--output", metavar="DIR", help="with a study: write its PNG and JSON into this folder")
    b.set_defaults(func=cmd_bench)
    from . import batch

    batch.register(sub)
    return p


def main(argv: list[str] | None = None) -> int:
    from ._safety import exit_code, signals_as_interrupts, silence_stdout

    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        with signals_as_interrupts():
            return args.func(args)
    except BrokenPipeError:  # the reader went away (`info --json | head`): stop quietly
        silence_stdout()
        return 141
    except InstabilityError as exc:
        print(f"{PROG}: unstable: {exc}", file=sys.stderr)
        return 3
    except ReissnerError as exc:
        print(f"{PROG}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt as exc:  # SIGINT, and SIGTERM / SIGHUP (._safety.Terminated)
        print(f"{PROG}: {getattr(exc, 'signal_name', 'interrupted')}, nothing written", file=sys.stderr)
        return exit_code(exc)


if __name__ == "__main__":
    sys.exit(main())
