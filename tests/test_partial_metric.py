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


#: A struck note's two windows (0.5 s each): a loud one from the strike, and a late one whose
#: partials have decayed 30 dB (after a note-off's damper): its largest is 30 dB below the note's.
T2 = np.arange(int(0.5 * FS)) / FS


def _late(shift_k=None, cents=1.5, quiet_db=-30.0, quiet_k=3, late=True, late_db=30.0):
    """Four partials of 196 Hz's stiff string at 0 / −6 / −12 dB and one (``quiet_k``) at
    ``quiet_db`` of the note's peak, the others ``late_db`` lower in the late window; ``shift_k`` shifted."""
    levels_db = [0.0, -6.0, -12.0, quiet_db]
    x = np.zeros_like(T2)
    for k, lev in enumerate(levels_db):
        f = PARTIALS_HZ[k] * (2 ** (cents / 1200) if k == shift_k else 1.0)
        lev = lev if k == quiet_k else lev - (late_db if late else 0.0)
        x += 10 ** (lev / 20) * np.exp(-2.0 * T2) * np.sin(2 * np.pi * f * T2 + 0.3 * k)
    return x


def test_a_partial_30_db_below_the_note_shifted_1_5_cents_in_a_late_window_is_caught():
    peak_db = bv.peak_partial_db([_late(late=False), _late()])
    r = bv.partial_cents(_late(shift_k=3), _late(), note_peak_db=peak_db)
    assert r["missing"] == [] and r["extra"] == [] and r["partials"] == 4
    assert abs(r["worst_cents"] - 1.5) < 0.05 and abs(r["worst_hz"] - PARTIALS_HZ[3]) < 1.0


def test_a_partial_80_db_below_the_note_is_not_counted_though_30_db_below_its_window():
    quiet = {"quiet_db": -80.0, "late_db": 45.0}  # the late window's largest at −45 dB of the note
    peak_db = bv.peak_partial_db([_late(late=False, **quiet), _late(**quiet)])
    a, b = _late(shift_k=3, cents=20.0, **quiet), _late(**quiet)
    r = bv.partial_cents(a, b, note_peak_db=peak_db)
    assert r["partials"] == 3 and r["worst_cents"] < 0.01
    # the window's own floor (40 dB below its largest: −85 dB of the note) counts it, 20 cents off
    assert abs(bv.partial_cents(a, b)["worst_cents"] - 20.0) < 0.5


def test_a_decaying_partial_at_the_same_frequency_reads_0_cents_whatever_its_decay():
    f = PARTIALS_HZ[2]
    a = np.exp(-40.0 * T2) * np.sin(2 * np.pi * f * T2) + 0.5 * np.exp(-2.0 * T2) * np.sin(2 * np.pi * PARTIALS_HZ[0] * T2)
    b = np.exp(-25.0 * T2) * np.sin(2 * np.pi * f * T2) + 0.5 * np.exp(-2.0 * T2) * np.sin(2 * np.pi * PARTIALS_HZ[0] * T2)
    r = bv.partial_cents(a, b, note_peak_db=0.0)
    assert r["partials"] == 2 and r["missing"] == [] and r["worst_cents"] < 0.05


def test_two_close_equal_peaks_whose_larger_flips_read_0_cents_not_their_spacing():
    # the strip's "10.035 cents" (docs/instrument.md): a flat −35 dB band of a gliding note's
    # spectrum whose two local maxima 3.3 Hz apart swap by 0.01 dB between renders agreeing to −74 dB;
    # here 5 Hz apart (resolved, within ±3/T of each other: the smaller is dropped as the larger's skirt)
    loud = np.sin(2 * np.pi * 615.0 * T2)
    pair = [0.0178 * np.sin(2 * np.pi * f * T2 + p) for f, p in ((562.0, 0.2), (567.0, 1.1))]
    b = loud + pair[0] + 1.0012 * pair[1]
    a = loud + 1.0012 * pair[0] + pair[1]
    r = bv.partial_cents(a, b, note_peak_db=0.0)
    off = [(round(f), c) for f, c, _ in r["unresolved"] if abs(c) > 1.0]  # readings the difference cannot hold
    assert len(off) == 1 and off[0][0] == 567 and abs(off[0][1]) > 10  # 562 → 567 Hz: 15 cents
    assert r["worst_cents"] < 0.05


@pytest.mark.parametrize("step_at", [0.5, 0.8])
def test_a_3_cent_step_inside_the_window_keeps_its_whole_reading(step_at, monkeypatch):
    # a hand-off inside the window: the partial shifts 3 cents from ``step_at`` of the window on (phase
    # continuous); its peak reads the window's average shift, which the difference's bound must not cut
    f, T = PARTIALS_HZ[3], len(T2) / FS
    fr = np.where(T2 < step_at * T, f, f * 2 ** (3 / 1200))
    b = np.exp(-2.0 * T2) * np.sin(2 * np.pi * f * T2)
    a = np.exp(-2.0 * T2) * np.sin(2 * np.pi * (np.cumsum(fr) / FS - f / FS))
    r = bv.partial_cents(a, b, note_peak_db=0.0)
    w = np.hanning(len(T2)) * np.exp(-2.0 * T2)
    share = w[T2 >= step_at * T].sum() / w.sum()  # of the window's weight, after the step
    assert r["unresolved"] == [] and 0.3 < r["worst_cents"] / (3.0 * share) < 1.2  # about that share of 3 cents
    monkeypatch.setattr(bv, "LINEAR_RHO", 0.0)  # no bound at all: the same reading
    assert bv.partial_cents(a, b, note_peak_db=0.0)["worst_cents"] == r["worst_cents"]


def test_a_sway_below_the_audible_band_is_no_partial():
    """A free bar's rigid sway (the glockenspiel's 6 Hz, read 5.8 cents across a 0.5 s window
    it does not resolve) is not compared; an audible partial beside it still is."""
    sway = 0.3 * np.sin(2 * np.pi * 6.0 * T)
    moved = 0.3 * np.sin(2 * np.pi * 6.0 * 2 ** (40 / 1200) * T)
    r = bv.partial_cents(_note() + moved, _note() + sway)
    assert r["partials"] == len(PARTIALS_HZ) and r["worst_cents"] < 0.01 and r["missing"] == [] and r["extra"] == []
    r = bv.partial_cents(_note(shift=0) + moved, _note() + sway)
    assert abs(r["worst_cents"] - 1.5) < 0.05
