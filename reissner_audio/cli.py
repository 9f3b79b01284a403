"""Command line: ``reissner-audio render | presets | info``.

Exit codes: 0 success; 2 bad input (one line naming the field, no traceback);
3 the scheme became unstable (no file written); 130 interrupted (no file written).
This is the only module that prints.
"""
from __future__ import annotations

import argparse
import json
import math
import sys
from .errors import InstabilityError, ReissnerError

PROG = "reissner-audio"
#: Node-steps per second of the explicit kernel on one core (benchmarks/bench_lgvi.py),
#: used only to estimate render times in ``info``.
NODE_STEPS_PER_S = 9.0e6


def _overrides(pairs: list[str] | None) -> dict:
    from .presets import parse_override

    out: dict = {}
    for item in pairs or []:
        key, value = parse_override(item)
        out[key] = value
    return out


def _scene(args) -> "Scene":  # noqa: F821
    from .presets import load_preset

    return load_preset(args.preset, _overrides(args.set))


def scene_info(scene) -> dict:
    """Derived figures of a scene (what ``info`` prints)."""
    from .linear import linear_model

    beam = scene.beam
    lm = linear_model(beam)
    k, dt = scene.oversampling()
    fs = scene.render.sample_rate_hz
    straight = not any(beam.curvature_per_m)
    families = {}
    if straight:
        for fam, label in (("bend3", "bending (y)"), ("bend2", "bending (z)"), ("torsion", "torsion"), ("axial", "axial")):
            f = lm.modes_of(fam)
            families[label] = [round(float(x), 3) for x in f[f < 0.5 * fs][:8]]
    else:
        f = lm.frequencies_hz
        families["all"] = [round(float(x), 3) for x in f[(f > 1e-3) & (f < 0.5 * fs)][:12]]
    from .schemes import get_scheme

    cls = get_scheme(scene.render.scheme_name)
    if cls.nonlinear:
        work = beam.nodes * k * fs
    else:
        work = int((lm.frequencies_hz <= 0.45 * k * fs).sum()) * k * fs / 3.0  # a mode ~ 1/3 node
    limit = getattr(cls, "stability_limit_s", None)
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
        "scheme": cls.name,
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
    from .renderer import render_to_wav

    scene = _scene(args)
    est = scene_info(scene)["estimated_realtime_factor"]
    bar = None
    progress = None
    if not args.quiet and scene.render.duration_s / est > 3.0:
        from tqdm import tqdm

        bar = tqdm(total=None, unit="frame", unit_scale=True, desc="render", file=sys.stderr, leave=False,
                   disable=not sys.stderr.isatty(), mininterval=0.25)  # fmt: skip

        def progress(done: int, total: int) -> None:
            bar.total = total
            bar.update(done - bar.n)

    try:
        result = render_to_wav(scene, args.output, progress=progress, diagnostics_path=args.diagnostics)
    finally:
        if bar is not None:
            bar.close()
    w = result.wav
    msg = (
        f"wrote {w.path}: {w.frames} frames, {w.channels} ch, {result.sample_rate_hz:g} Hz, {w.subtype}; "
        f"{result.scheme} at {result.oversample}x ({result.dt_s * 1e6:.3g} us), "
        f"{result.realtime_factor:.2f}x real time; peak {result.peak:.4g}"
    )
    if result.normalize == "peak":
        msg += f", gain {result.gain:.4g} (-1 dBFS)"
    if w.clipped_samples:
        msg += f"; CLIPPED {w.clipped_samples} samples"
    if not args.quiet:
        print(msg)
    return 0


def cmd_presets(args) -> int:
    from .presets import list_presets

    rows = list_presets()
    width = max((len(n) for n, _ in rows), default=0)
    for name, desc in rows:
        print(f"{name:<{width}}  {desc}")
    return 0


def plan_info(scene, tolerance_cents: float, band_hz: float | None) -> dict:
    """The planner's choice for a scene, as printed by ``info --plan``."""
    from .planner import plan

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
    print(f"  scheme    {info['scheme']} ({info['model']}), oversample {info['oversample']} at "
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


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog=PROG, description="Sound from the nonlinear physics of Reissner beams.")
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
    return p


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return args.func(args)
    except InstabilityError as exc:
        print(f"{PROG}: unstable: {exc}", file=sys.stderr)
        return 3
    except ReissnerError as exc:
        print(f"{PROG}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"{PROG}: interrupted, nothing written", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
