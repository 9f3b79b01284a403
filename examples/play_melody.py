"""A short melody, written as a Standard MIDI File with mido and played on the
glockenspiel bar by ``reissner-audio midi`` (docs/instrument.md).

Run: ``python examples/play_melody.py`` → out/melody.mid, out/melody.wav
"""
from pathlib import Path

import mido

from reissner_audio.cli.main import main

MELODY = [(76, 0.25), (79, 0.25), (84, 0.5), (83, 0.25), (79, 0.25), (81, 0.5), (84, 0.25), (88, 0.75)]


def write_melody(path: Path, tempo_bpm: float = 120.0) -> None:
    mid = mido.MidiFile(ticks_per_beat=480)
    track = mido.MidiTrack()
    mid.tracks.append(track)
    track.append(mido.MetaMessage("set_tempo", tempo=mido.bpm2tempo(tempo_bpm)))
    for i, (note, beats) in enumerate(MELODY):
        track.append(mido.Message("note_on", note=note, velocity=70 + 7 * (i % 4), time=0))
        track.append(mido.Message("note_off", note=note, velocity=0, time=int(beats * 480)))
    mid.save(str(path))


if __name__ == "__main__":
    out = Path("out")
    out.mkdir(exist_ok=True)
    write_melody(out / "melody.mid")
    raise SystemExit(main(["midi", "glockenspiel-bar", str(out / "melody.mid"), "-o", str(out / "melody.wav"),
                           "--voices", "4", "--tail", "1.5"]))
