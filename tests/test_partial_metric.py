"""The partial measure of ``benchmarks/bench_voices.py`` (``partial_cents``), on synthetic signals.

The voices' benchmark compares each note's partials with the all-nonlinear note's; its former
measure, the local maxima of the whole melody's spectrum, read ripple as partials and counted a
peak it could not find as "5 Hz off" (17.1 cents at 386 Hz: docs/instrument.md, "Measured").
Here signals of known partials: a real 1.5-cent shift must be caught on a low and a high
partial, a missing partial reported as missing (not as cents), an added one as extra, and a
strong partial's window sidelobes must not count as partials.
"""
import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
import bench_voices as bv  # noqa: E402

FS = 48_000
T = np.arange(int(0.25 * FS)) / FS
#: A stiff string's partials (196 Hz, inharmonicity 1e-4 k²) below 5 kHz, falling as 1/k.
PARTIALS_HZ = [196.0 * k * np.sqrt(1 + 1e-4 * k * k) for k in range(1, 21) if 196.0 * k * np.sqrt(1 + 1e-4 * k * k) < 4900]


def _note(shift=None, cents=1.5, drop=None, add_hz=None):
    x = np.zeros_like(T)
    for k, f in enumerate(PARTIALS_HZ):
        if k == drop:
            continue
        f = f * 2 ** (cents / 1200) if k == shift else f
        x += np.exp(-3.0 * T) * np.sin(2 * np.pi * f * T + 0.7 * k) / (k + 1)
    if add_hz is not None:
        x += 0.05 * np.exp(-3.0 * T) * np.sin(2 * np.pi * add_hz * T)
    return x


def test_identical_notes_agree_on_every_partial():
    r = bv.partial_cents(_note(), _note())
    assert r["partials"] == len(PARTIALS_HZ)
    assert r["worst_cents"] == 0.0 and r["missing"] == [] and r["extra"] == []


@pytest.mark.parametrize("k", [0, len(PARTIALS_HZ) - 1])
def test_a_1_5_cent_shift_of_one_partial_is_caught(k):
    r = bv.partial_cents(_note(shift=k), _note())
    assert r["missing"] == [] and r["extra"] == []
    assert abs(r["worst_cents"] - 1.5) < 0.02
    assert abs(r["worst_hz"] - PARTIALS_HZ[k]) < 1.0


def test_a_missing_partial_is_reported_missing_not_as_cents():
    k = 7
    r = bv.partial_cents(_note(drop=k), _note())
    assert [round(f) for f, _ in r["missing"]] == [round(PARTIALS_HZ[k])]
    assert -40.0 < r["missing"][0][1] < 0.0  # its level in the reference (dB of the largest)
    assert r["worst_cents"] < 0.01 and r["partials"] == len(PARTIALS_HZ)


def test_an_added_partial_is_reported_extra():
    between = 0.5 * (PARTIALS_HZ[4] + PARTIALS_HZ[5])
    r = bv.partial_cents(_note(add_hz=between), _note())
    assert r["missing"] == [] and [round(f) for f, _ in r["extra"]] == [round(between)]
    assert r["worst_cents"] < 0.01


def test_one_loud_partial_s_sidelobes_are_not_partials():
    x = np.sin(2 * np.pi * 1000.0 * T)  # a Hann window's sidelobes at ±2.5/T, ±3.5/T ... (−31 dB and below)
    r = bv.partial_cents(x, x, rel_db=60.0)
    assert r["partials"] == 1


def test_the_windows_run_from_each_event_of_the_note_to_its_next():
    ev = [(0, "note_on", (60, 90)), (6000, "note_on", (62, 90)), (12000, "note_on", (60, 90)), (60000, "note_off", (60,))]
    assert bv.note_windows(ev, 60, 96000) == [(0, 12000), (12000, 36000), (60000, 84000)]
    assert bv.note_windows(ev, 62, 9000) == []  # shorter than 0.1 s
