"""Stability map of the pinned strip: step (ω_max Δt) against excitation strength for
the explicit Lie-group scheme, the intrinsic real-time scheme and the linear modal model.

Each cell is stable, inaccurate (a partial below the band more than the tolerance off
the nonlinear reference of the same mesh at that strength) or failed (refused at the
front door, blew up, or non-finite). A refused explicit step is also forced
(``check_stability=False``) to show what the refusal protects against.

Run from the repository root (about 3 minutes on one core; ``--quick`` about 40 s)::

    python examples/stability_map.py [--quick] [--out DIR] [--update-docs]

It prints a table per scheme, writes ``stability_map.png`` and ``stability_map.json`` into
``--out DIR`` (default ``out/``; the shipped figure in ``docs/figures/`` with
``--update-docs``) and prints their paths.
"""
from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # idle BLAS threads steal a core on a 2-core machine

import json  # noqa: E402
import time  # noqa: E402

from _out import out_dir, parser  # noqa: E402
from reissner_audio.studies import plots  # noqa: E402
from reissner_audio.studies.stability import stability_map  # noqa: E402

PRESET = "pinned-strip"
OVERRIDES = {"beam.elements": 8}   # the map is about the step and the strength, not the mesh
STRENGTHS = (1e-3, 0.01, 0.03, 0.1, 0.3)
#: The intrinsic scheme's robust options: the L-stable (2,3) Padé map damps the stiff
#: modes that (2,2) Padé aliases into the band, and a second midpoint iteration keeps the
#: quadratic part accurate where amplitude × step is large (README, "Work–precision").
ROBUST = {"time_map": "pade23", "midpoint_iters": 2}
GRIDS = (  # (scheme, options, ω_max Δt grid); "limit"s: 0.99× and 1.01× the explicit limit with losses
    ("lgvi", {}, (0.5, 1.0, 1.8, "0.99 limit", "1.01 limit", 2.2, 8.0, 32.0)),
    ("intrinsic", {}, (1.0, 2.2, 8.0, 16.0, 32.0)),
    ("intrinsic", ROBUST, (1.0, 2.2, 8.0, 16.0, 32.0)),
    ("modal", {}, (1.0, 2.2, 8.0, 16.0, 32.0)),
    ("lgvi-filtered", {}, (1.0, 2.2, 8.0, 16.0, 32.0)),
)
QUICK_GRIDS = (("lgvi", {}, (1.0, "0.99 limit", 2.2, 8.0)), ("intrinsic", {}, (2.2, 32.0)),
               ("intrinsic", ROBUST, (2.2, 32.0)), ("modal", {}, (2.2, 32.0)),
               ("lgvi-filtered", {}, (2.2, 32.0)))


def explicit_limit_omega_dt() -> float:
    """ω_max Δt at the explicit scheme's stability limit with the preset's losses (Jury)."""
    import reissner_audio as ra
    from reissner_audio.schemes.lgvi import LieGroupScheme

    beam = ra.load_preset(PRESET, overrides=OVERRIDES).beam
    return LieGroupScheme.stability_limit_s(beam) * ra.linear_model(beam).omega_max


def resolved(grid) -> tuple[float, ...]:
    lim = explicit_limit_omega_dt()
    return tuple(float(x.split()[0]) * lim if isinstance(x, str) else float(x) for x in grid)


def table(m) -> str:
    lines = [f"{m.label}: N = {m.elements}, omega_max = {m.omega_max:.6g} rad/s, limit "
             + ("none" if m.limit_omega_dt is None else f"omega_max*dt < {m.limit_omega_dt:.4f}")
             + f", reference {m.reference_scheme} at {m.reference_omega_dt:g}, tolerance {m.tolerance_cents:g} cents"]
    lines.append(f"  {'strength':>9} | " + " ".join(f"{x:>12g}" for x in m.omega_dt))
    for a, row in zip(m.strengths, m.cells):
        cells = []
        for c in row:
            if c.status == "failed":
                tag = "refused" if c.message.startswith("refused") else "FAILED"
                if c.forced:
                    tag += "/B" if c.forced.startswith("unstable") else "/F"
                cells.append(f"{tag:>12}")
            else:
                cells.append(f"{c.status[:5]} {c.error_cents:6.2g}")
        lines.append(f"  {a:>9g} | " + " ".join(f"{s:>12}" for s in cells))
    return "\n".join(lines)


def main() -> None:
    ap = parser(__doc__)
    ap.add_argument("--quick", action="store_true", help="a small grid (for a check)")
    args = ap.parse_args()
    out = out_dir(args)
    grids = QUICK_GRIDS if args.quick else GRIDS
    strengths = (1e-3, 0.3) if args.quick else STRENGTHS
    t0 = time.perf_counter()
    maps = []
    for scheme, options, grid in grids:
        m = stability_map(PRESET, scheme, omega_dt=resolved(grid), strengths=strengths, overrides=OVERRIDES,
                          duration_s=0.1 if args.quick else 0.2, scheme_options=options)
        print(table(m), flush=True)
        maps.append(m)
    out_json = out / "stability_map.json"
    out_json.write_text(json.dumps({"preset": PRESET, "overrides": OVERRIDES, "maps": [m.to_dict() for m in maps]}, indent=1))
    fig = plots.plot_stability_map(maps, out / "stability_map.png")
    print(f"wrote {out_json}\nwrote {fig}\n({time.perf_counter() - t0:.0f} s)")


if __name__ == "__main__":
    main()
