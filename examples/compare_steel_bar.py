"""The comparison workflow on the reference scene: ``compare()`` on the steel bar.

The same free–free steel bar is rendered by the geometrically exact model and by its
linearisation (same discretisation, same step) at three strike strengths, 1×, 100× and
300× the preset's 2 mN·s (the strongest throws the 0.31 kg bar at 2 m/s and spins it at
3 turns per second). Everything ``compare()`` writes — the WAV pairs (one common gain
per strength), the five figures, ``steel-bar_summary.json`` and ``index.html`` to listen
— goes to ``--out DIR/steel-bar-compare`` (default ``out/``); with ``--update-docs`` the
five figures are also copied to ``docs/figures/compare_steel-bar_*.png``.

The pickups listen along the section's own axis ``e3`` (they turn with the bar) rather
than along the fixed z of the preset: a free bar struck this hard spins, and a fixed
direction would mostly hear the spin turning the plane of vibration away (run the
command below without the two ``--set`` to hear that).

Run from the repository root (about a minute on one core)::

    python examples/compare_steel_bar.py [--out DIR] [--update-docs]

It prints the paths of what it writes, one per line. The same comparison from the
command line::

    reissner-audio compare steel-bar -o steel-bar-compare --amplitudes 1 100 300 --duration 1 \
        --set 'pickup[0].direction=e3' --set 'pickup[1].direction=e3'
"""
from __future__ import annotations

import shutil
from pathlib import Path

from reissner_audio.studies.compare import compare
from _out import DOCS_FIGURES, parser

AMPLITUDES = (1.0, 100.0, 300.0)
OVERRIDES = {"pickup[0].direction": "e3", "pickup[1].direction": "e3"}
DURATION_S = 1.0


def main() -> None:
    args = parser(__doc__).parse_args()
    out = Path(args.out).expanduser()
    out.mkdir(parents=True, exist_ok=True)
    result = compare("steel-bar", AMPLITUDES, out / "steel-bar-compare", OVERRIDES, duration_s=DURATION_S)
    for nl, lin in result.wav_paths:
        print(nl)
        print(lin)
    for png in result.figures.values():
        print(png)
        if args.update_docs:
            target = DOCS_FIGURES / f"compare_{png.name}"
            shutil.copyfile(png, target)
            print(target)
    print(result.summary)


if __name__ == "__main__":
    main()
