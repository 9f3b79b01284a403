"""``reissner-audio midi``: a Standard MIDI File to a WAV (docs/instrument.md)."""
from __future__ import annotations

import sys

import mido
import numpy as np
import pytest
import soundfile as sf

from reissner_audio.cli.main import main
from reissner_audio.cli.midi import read_midi

FAST = ["--set", "beam.elements=8", "--voices", "2", "--threads", "1", "--tail", "0.1", "-q"]


def _song(path, tempo_changes=True):
    mid = mido.MidiFile(ticks_per_beat=480)
    tr = mido.MidiTrack()
    mid.tracks.append(tr)
    tr.append(mido.MetaMessage("set_tempo", tempo=500_000, time=0))  # 120 bpm: a beat is 0.5 s
    tr.append(mido.Message("note_on", note=81, velocity=100, time=0))
    tr.append(mido.Message("control_change", control=64, value=127, time=240))  # 0.25 s
    tr.append(mido.Message("note_on", note=81, velocity=0, time=0))  # a note-off, held by the pedal
    if tempo_changes:
        tr.append(mido.MetaMessage("set_tempo", tempo=250_000, time=0))  # 240 bpm from here
    tr.append(mido.Message("note_on", note=84, velocity=40, channel=1, time=240))  # 0.125 s later
    tr.append(mido.Message("control_change", control=64, value=0, time=240))
    tr.append(mido.Message("note_off", note=84, channel=1, time=0))
    mid.save(str(path))
    return path


def test_events_follow_the_tempo_map_and_the_pedal(tmp_path):
    ev = read_midi(_song(tmp_path / "s.mid"))
    kinds = [(round(e.time_s, 9), e.kind, e.args) for e in ev]
    assert kinds == [(0.0, "on", (81, 100)), (0.25, "sustain", (True,)), (0.25, "off", (81,)), (0.375, "on", (84, 40)),
                     (0.5, "sustain", (False,)), (0.5, "off", (84,))]
    assert [e.args for e in read_midi(tmp_path / "s.mid", channel=2) if e.kind == "on"] == [(84, 40)]


def test_a_song_renders_to_a_normalised_wav(tmp_path):
    out = tmp_path / "o.wav"
    assert main(["midi", "glockenspiel-bar", str(_song(tmp_path / "s.mid")), "-o", str(out), *FAST]) == 0
    y, fs = sf.read(out)
    assert fs == 48_000 and y.shape[1] == 2 and 0.5 * 48_000 < len(y) < 0.7 * 48_000
    assert np.isfinite(y).all() and 0.85 < np.abs(y).max() <= 0.9


@pytest.mark.parametrize("case", ["missing", "corrupt", "voices", "channel", "high-note"])
def test_bad_input_exits_2_with_one_line_and_writes_nothing(tmp_path, capsys, case):
    song = _song(tmp_path / "s.mid")
    args = ["midi", "glockenspiel-bar", str(song), "-o", str(tmp_path / "o.wav"), *FAST]
    if case == "missing":
        args[2] = str(tmp_path / "none.mid")
    elif case == "corrupt":
        song.write_bytes(b"MThd\x00\x00\x00\x06garbage")
    elif case == "voices":
        args += ["--voices", "0"]
    elif case == "channel":
        args += ["--channel", "17"]
    else:
        mid = mido.MidiFile()
        mid.tracks.append(mido.MidiTrack([mido.Message("note_on", note=127, velocity=64), mido.Message("note_off", note=127, time=10)]))
        mid.save(str(song))
    assert main(args) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "error" in err
    assert not (tmp_path / "o.wav").exists()


def test_without_mido_the_command_is_refused_in_one_line(tmp_path, capsys, monkeypatch):
    monkeypatch.setitem(sys.modules, "mido", None)
    assert main(["midi", "glockenspiel-bar", str(tmp_path / "s.mid"), "-o", str(tmp_path / "o.wav"), "-q"]) == 2
    assert "pip install" in capsys.readouterr().err
    assert not (tmp_path / "o.wav").exists()
