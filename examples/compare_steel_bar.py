"""The comparison workflow on the reference scene: ``compare()`` on the steel bar.

The same free–free steel bar is rendered by the geometrically exact model and by its
linearisation (same discretisation, same step) at three strike strengths, 1×, 100× and
300× the preset's 2 mN·s (the strongest throws the 0.31 kg bar at 2 m/s and spins it at
3 turns per second); the WAV pairs (one common gain per strength) go to a folder, the
five figures to ``docs/figures/compare_steel-bar_*.png``.

The pickups listen along the section's own axis ``e3`` (they turn with the bar) rather
than along the fixed z of the preset: a free bar struck this hard spins, and a fixed
direction would mostly hear the spin turning the plane of vibration away (run the
command below without the two ``--set`` to hear that).

Run from the repository root (about a minute on one core)::

    python examples/compare_steel_bar.py [WAV_FOLDER]

With a folder, the WAVs, figures and ``steel-bar_summary.json`` stay there too (it must
not be a file; it is created if missing); without one they are written to a temporary
folder that is removed. It prints the paths of what it keeps, one per line. The same
comparison from the command line::

    reissner-audio compare steel-bar -o steel-bar-compare --amplitudes 1 100 300 --duration 1 \
        --set 'pickup[0].direction=e3' --set 'pickup[1].direction=e3'
"""
from __future__ import annotations

import shutil
import sys
import tempfile
from pathlib import Path

from reissner_audio.studies.compare import compare

AMPLITUDES = (1.0, 100.0, 300.0)
OVERRIDES = {"pickup[0].direction": "e3", "pickup[1].direction": "e3"}
DURATION_S = 1.0
FIGURES = Path(__file__).resolve().parent.parent / "docs" / "figures"


def main(argv: list[str]) -> None:
    keep = Path(argv[0]) if argv else None
    tmp = None
    if keep is None:
        tmp = tempfile.mkdtemp(prefix="compare-steel-bar-")
        out = Path(tmp) / "out"
    else:
        out = keep
    try:
        result = compare("steel-bar", AMPLITUDES, out, OVERRIDES, duration_s=DURATION_S)
        for name, png in result.figures.items():
            target = FIGURES / f"compare_{png.name}"
            shutil.copyfile(png, target)
            print(target)
        if keep is not None:
            for nl, lin in result.wav_paths:
                print(nl)
                print(lin)
            print(result.summary)
    finally:
        if tmp is not None:
            shutil.rmtree(tmp, ignore_errors=True)


if __name__ == "__main__":
    main(sys.argv[1:])
