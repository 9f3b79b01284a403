"""``reissner-audio batch SPEC.toml -o DIR``: many renders on dask.distributed (docs/batch.md).

Exit codes: 0 every job done; 1 a job failed (the manifest says why; the others are
done); 2 bad spec or input (one line naming the field; nothing started); 130
interrupted (finished jobs kept in the manifest; run again to resume).
"""
from __future__ import annotations

import sys

PROG = "reissner-audio"


def _workers(text: str | None) -> int | None:
    from ..errors import ParameterError

    if text is None:
        return None
    try:
        n = int(text)
    except ValueError:
        raise ParameterError("--workers", text, "an integer from 1 to 1024") from None
    if not 1 <= n <= 1024:
        raise ParameterError("--workers", text, "an integer from 1 to 1024")
    return n


def cmd_batch(args) -> int:
    from ..batch import load_spec, render_batch, with_set
    from ..errors import ParameterError
    from ._common import _overrides

    workers = _workers(args.workers)
    if workers is not None and args.scheduler is not None:
        raise ParameterError("--workers", args.workers, "left out with --scheduler (the cluster has its own workers)")
    spec = load_spec(args.spec)
    if args.set:
        spec = with_set(spec, _overrides(args.set))
    try:
        report = render_batch(spec, args.output, workers=workers, progress=not args.no_progress,
                              scheduler=args.scheduler)  # fmt: skip
    except KeyboardInterrupt:
        print(f"{PROG}: interrupted; finished jobs are kept in {args.output}/manifest.json (run again to resume)",
              file=sys.stderr)  # fmt: skip
        return 130
    for row in report.failed:
        print(f"{PROG}: failed {row['output']}: {row['error']}", file=sys.stderr)
    on = f" on {report.workers} worker{'s' if report.workers != 1 else ''}" if report.workers else ""
    print(f"batch {args.spec}: {report.jobs} jobs, {report.rendered} rendered, {report.skipped} already done, "
          f"{len(report.failed)} failed in {report.wall_s:.1f} s{on}; manifest {report.manifest}")  # fmt: skip
    return report.exit_code


def register(subparsers) -> None:
    """Add the ``batch`` subcommand."""
    b = subparsers.add_parser("batch", help="render a spec of presets x overrides x grid into a folder, on dask")
    b.add_argument("spec", metavar="SPEC.toml", help="the batch spec (docs/batch.md)")
    b.add_argument("-o", "--output", required=True, metavar="DIR", help="output folder: the renders and manifest.csv/json")
    b.add_argument("--set", action="append", metavar="KEY=VALUE",
                   help="override a preset value in every job, over the spec (e.g. render.duration_s=0.2 for a draft)")
    b.add_argument("--scheduler", metavar="ADDRESS", help="a running dask scheduler, e.g. tcp://host:8786 (default: a local cluster)")
    b.add_argument("--workers", metavar="N", help="worker processes of the local cluster (default: one per core)")
    b.add_argument("--no-progress", action="store_true", help="no progress bar")
    b.set_defaults(func=cmd_batch)
