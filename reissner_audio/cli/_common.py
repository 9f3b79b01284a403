"""Helpers every subcommand shares: ``--set`` pairs and the progress bar."""
from __future__ import annotations

import sys


def _overrides(pairs: list[str] | None) -> dict:
    from ..presets.loader import parse_override

    out: dict = {}
    for item in pairs or []:
        key, value = parse_override(item)
        out[key] = value
    return out


def _progress_bar(desc: str, enabled: bool):
    """A tqdm bar on stderr and its ``(frames_done, frames_total)`` callback, or
    ``(None, None)``: not ``enabled``, or stderr is not a TTY (a bar that would not be
    shown; tqdm is then not imported)."""
    if not enabled or not sys.stderr.isatty():
        return None, None
    from tqdm import tqdm

    bar = tqdm(total=None, unit="frame", unit_scale=True, desc=desc, file=sys.stderr, leave=False,
               mininterval=0.25)  # fmt: skip

    def progress(done: int, total: int) -> None:
        bar.total = total
        bar.update(done - bar.n)

    return bar, progress
