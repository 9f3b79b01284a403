"""A pluginval-style validation suite: every check on any preset, built-in or a user file.

``reissner-audio validate PRESET [--seed N] [--strictness 1..10] [--set KEY=VALUE ...]``
runs the checks below and prints one line each (:mod:`reissner_audio.cli.main`; this module
never prints). Each check is a function ``check_xxx(ctx) -> CheckResult``; a higher
strictness tries more cases and renders longer excerpts. Every check renders SHORT
excerpts (strictness 1: 0.02 s for the structural checks).

Which scene each check runs
---------------------------
*As-is* (the preset with the user's ``--set``, nothing reduced): ``block-sizes``,
``lifecycle``, ``guard``, ``wav``.

*Cost-capped* (``beam.elements`` lowered, only if the preset's cost ``nodes × K × fs``
is above the check's budget; the figure says ``elements N→n``): ``sample-rates``,
``automation``, ``values``, ``allocation``, ``long-runs``, ``instrument``. The oversampling ``K`` of this
package is set by the cross-section, not the mesh, so fewer elements only shorten the
node loop; the code paths are the same. ``fuzz`` caps ``beam.elements`` at 6 in every
generated scene and skips (counted as "skipped (cost)") the render of scenes with
``K > 32`` or ``nodes × K > 2000``, after validating them.

Checks (one module each)
------------------------
``block-sizes``
    :mod:`.block_sizes`
``lifecycle``
    :mod:`.lifecycle`
``sample-rates``
    :mod:`.sample_rates`
``automation``
    :mod:`.automation`
``values``
    :mod:`.values`
``guard``
    :mod:`.guard`
``allocation``
    :mod:`.allocation`
``fuzz``
    :mod:`.fuzz`
``wav``
    :mod:`.wav`
``long-runs``
    :mod:`.long_runs`
``instrument``
    :mod:`.instrument` (the preset played by notes: blocks, threads, reset, stealing)
"""
from __future__ import annotations

import dataclasses
import re
import time
from collections.abc import Callable, Iterable, Iterator, Mapping

from ..errors import ParameterError
from ._context import BLOCK_SIZES, DEFAULT_STRICTNESS, RATES_HZ, CheckResult, Context, Hooks
from .block_sizes import check_block_sizes
from .lifecycle import check_lifecycle
from .sample_rates import check_sample_rates
from .automation import check_automation
from .values import check_values
from .guard import check_guard
from .allocation import check_allocation
from .fuzz import check_fuzz
from .wav import check_wav
from .long_runs import check_long_runs
from .instrument import check_instrument

__all__ = [
    "CheckResult", "Hooks", "Context", "CHECKS", "DEFAULT_STRICTNESS", "BLOCK_SIZES", "RATES_HZ",
    "check_block_sizes", "check_lifecycle", "check_sample_rates", "check_automation", "check_values", "check_guard", "check_allocation", "check_fuzz", "check_wav", "check_long_runs", "check_instrument",
    "check_names", "iter_validation", "run_validation",
]  # fmt: skip

CHECKS: dict[str, Callable[[Context], CheckResult]] = {
    "block-sizes": check_block_sizes,
    "lifecycle": check_lifecycle,
    "sample-rates": check_sample_rates,
    "automation": check_automation,
    "values": check_values,
    "guard": check_guard,
    "allocation": check_allocation,
    "fuzz": check_fuzz,
    "wav": check_wav,
    "long-runs": check_long_runs,
    "instrument": check_instrument,
}


def check_names(only: Iterable[str] | None = None) -> list[str]:
    """The checks to run: all, or ``only`` (each a key of :data:`CHECKS`)."""
    names = list(CHECKS) if only is None else list(only)
    for name in names:
        if name not in CHECKS:
            import difflib

            close = difflib.get_close_matches(name, CHECKS, n=1, cutoff=0.5)
            raise ParameterError("check", name, f"one of {', '.join(CHECKS)}" + (f" (did you mean {close[0]!r}?)" if close else ""))
    return names


def iter_validation(ctx: Context, only: Iterable[str] | None = None) -> Iterator[CheckResult]:
    """Run the checks (all, or those named in ``only``) one by one, yielding each result.

    A check that raises is reported as failed (its exception in ``detail``); nothing
    escapes but ``KeyboardInterrupt``.
    """
    names = check_names(only)
    for name in names:
        t0 = time.perf_counter()
        try:
            res = CHECKS[name](ctx)
        except Exception as exc:  # a check that cannot run is a failed check
            why = f"{type(exc).__name__}: {_one_line(str(exc))}"
            res = CheckResult(name, 1, 1, f"could not run: {why}", False, why, notes=(f"could not run: {why}",))
        yield dataclasses.replace(res, seconds=time.perf_counter() - t0)


def _one_line(text: str, limit: int = 300) -> str:
    """An exception's message on one line (numba's run over many, with terminal colours)."""
    text = " ".join(re.sub(r"\x1b\[[0-9;]*[A-Za-z]", "", text).split())
    return text if len(text) <= limit else text[: limit - 1] + "…"


def run_validation(preset, overrides: Mapping | None = None, *, seed: int = 0, strictness: int = DEFAULT_STRICTNESS,
                   only: Iterable[str] | None = None, hooks: Hooks | None = None, jobs: int | None = None) -> list[CheckResult]:  # fmt: skip
    """Every check (or ``only`` those) on a preset; see the module docstring."""
    ctx = Context(preset, overrides, seed=seed, strictness=strictness, hooks=hooks, jobs=jobs)
    return list(iter_validation(ctx, only))
