"""Work–precision chart of the pinned strip: CPU seconds per second of audio against
the pitch error of the partials below 10 kHz (small amplitude) and against the spectral
error of a large-amplitude render, for the explicit Lie-group scheme, its step-filtered
twin, the intrinsic real-time scheme and the linear modal model, over meshes and
oversamplings; and their energy drift (the pinned ends take momentum).

Both errors are against a converged nonlinear reference (``"lgvi"`` on four times the
finest mesh), whose own uncertainty is estimated from a second reference (twice the
finest mesh at twice the step rate).

Run from the repository root (about 4 minutes on one core; ``--quick`` about 1 minute)::

    python examples/work_precision.py [--quick] [--out DIR] [--update-docs]

It prints the table, writes ``work_precision.png`` and ``work_precision.json`` into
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
from reissner_audio.studies.work_precision import work_precision  # noqa: E402

PRESET = "pinned-strip"
LARGE = 0.1   # × the preset's strike: the fundamental starts ~450 cents above the linear one
SCHEMES = ("lgvi", "lgvi-filtered", "intrinsic", "modal")


def table(r) -> str:
    ref = r.reference
    lines = [f"{r.scene}: {r.duration_s:g} s at {r.sample_rate_hz:g} Hz, pickup {r.channel}, {len(ref.partials_hz)} partials "
             f"below {r.band_hz:g} Hz; reference {ref.scheme} N = {ref.elements} K = {ref.oversample} "
             f"(check N = {ref.check_elements} K = {ref.check_oversample}: {ref.uncertainty_max_cents:.3g} cents max, "
             f"{ref.uncertainty_rms_cents:.3g} rms, {ref.uncertainty_spectral_db:.1f} dB at A = {r.large_amplitude:g})",
             f"  {'scheme':<10} {'N':>4} {'K':>5} {'wdt':>7} {'cpu s/s':>8} {'max c':>9} {'rms c':>9} {'spec dB':>8}"]
    for x in r.rows:
        if x.status != "ok":
            lines.append(f"  {x.scheme:<10} {x.elements:>4} {x.oversample:>5} {x.omega_max_dt:>7.3g}  failed: {x.message[:60]}")
            continue
        lines.append(f"  {x.scheme:<10} {x.elements:>4} {x.oversample:>5} {x.omega_max_dt:>7.3g} {x.cpu_s_per_audio_s:>8.3g} "
                     f"{x.max_cents:>9.3g} {x.rms_cents:>9.3g} {x.spectral_error_db:>8.1f}")
    return "\n".join(lines)


def main() -> None:
    ap = parser(__doc__)
    ap.add_argument("--quick", action="store_true", help="a small grid (for a check)")
    args = ap.parse_args()
    out = out_dir(args)
    t0 = time.perf_counter()
    if args.quick:
        r = work_precision(PRESET, elements=(8, 16), oversample=(1,), large_amplitude=LARGE, duration_s=0.2, schemes=SCHEMES)
    else:
        r = work_precision(PRESET, elements=(8, 16, 32, 64), oversample=(1, 2), large_amplitude=LARGE, duration_s=0.3,
                           schemes=SCHEMES)
    print(table(r), flush=True)
    out_json = out / "work_precision.json"
    out_json.write_text(json.dumps({"preset": PRESET, **r.to_dict()}, indent=1))
    fig = plots.plot_work_precision(r, out / "work_precision.png")
    print(f"wrote {out_json}\nwrote {fig}\n({time.perf_counter() - t0:.0f} s)")


if __name__ == "__main__":
    main()
