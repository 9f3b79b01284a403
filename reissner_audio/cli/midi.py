"""``reissner-audio midi PRESET SONG.mid -o OUT.wav``: a Standard MIDI File played by an
:class:`~reissner_audio.Instrument` of the preset (docs/instrument.md).

Note on/off (a note-on at velocity 0 is a note-off), velocity, the sustain pedal (CC64,
down at ≥ 64) and tempo changes (mido turns ticks into seconds with the file's tempo
map) are read; every event lands on its exact output frame. The render goes on after the
last event until every voice is free (at most ``--tail`` seconds). The WAV is peak
normalised to −1 dBFS like ``render`` and written atomically. Needs the optional extra
``[midi]`` (mido).
"""
from __future__ import annotations

import collections
import math
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import ParameterError, ReissnerError

BLOCK_FRAMES = 512


@dataclass(frozen=True)
class MidiEvent:
    """One instrument event: ``time_s``, ``kind`` (``"on"``, ``"off"``, ``"sustain"``), args."""

    time_s: float
    kind: str
    args: tuple


def read_midi(path, channel: int | None = None) -> list[MidiEvent]:
    """The note and pedal events of a Standard MIDI File, in time order (s).

    Parameters
    ----------
    path : path
    channel : int, optional
        Only this MIDI channel (1–16); default all.

    Raises
    ------
    ReissnerError
        mido is not installed.
    ParameterError
        ``midi``: missing, unreadable or corrupt file; ``channel`` out of range.
    """
    try:
        import mido
    except ImportError:
        raise ReissnerError("the midi command needs mido: pip install 'reissner_audio[midi]'") from None
    if channel is not None and (isinstance(channel, bool) or not isinstance(channel, int) or not 1 <= channel <= 16):
        raise ParameterError("channel", channel, "a MIDI channel from 1 to 16")
    p = Path(path)
    if not p.is_file():
        raise ParameterError("midi", str(path), "an existing Standard MIDI File")
    try:
        messages = list(mido.MidiFile(str(p)))
    except Exception as exc:  # mido raises OSError, EOFError, ValueError, KeyError … on a bad file
        raise ParameterError("midi", str(path), f"a valid Standard MIDI File ({type(exc).__name__}: {exc})") from None
    events, t = [], 0.0
    for msg in messages:
        t += msg.time
        if not hasattr(msg, "channel") or (channel is not None and msg.channel != channel - 1):
            continue
        if msg.type == "note_on" and msg.velocity > 0:
            events.append(MidiEvent(t, "on", (msg.note, msg.velocity)))
        elif msg.type in ("note_on", "note_off"):
            events.append(MidiEvent(t, "off", (msg.note,)))
        elif msg.type == "control_change" and msg.control == 64:
            events.append(MidiEvent(t, "sustain", (msg.value >= 64,)))
    if not any(e.kind == "on" for e in events):
        raise ParameterError("midi", str(path), "a file with at least one note" + (f" on channel {channel}" if channel else ""))
    return events


def render_midi(preset, events: list[MidiEvent], overrides=None, voices: int = 8, threads: int | None = None,
                tail_s: float = 8.0, progress=None):  # fmt: skip
    """Play ``events`` on an instrument of ``preset``: ``(audio (n, channels) in pickup
    units, sample rate, instrument, wall time s)``. Every note is tuned before the
    first sample (a note the preset cannot play is refused before any work)."""
    from ..engine.instrument import Instrument

    if isinstance(tail_s, bool) or not isinstance(tail_s, (int, float)) or not 0 <= tail_s <= 60:
        raise ParameterError("tail_s", tail_s, "a time from 0 to 60 s")
    inst = Instrument.from_preset(preset, overrides, voices=voices, threads=threads)
    fs = inst.scene.render.sample_rate_hz
    inst.prepare(fs, BLOCK_FRAMES)
    inst.preload(sorted({e.args[0] for e in events if e.kind == "on"}))
    lead = int(round(inst.latency_frames))
    last = max(int(round(e.time_s * fs)) for e in events)
    limit = last + int(round(tail_s * fs)) + lead
    chunks, pending = [], collections.deque(sorted(events, key=lambda e: e.time_s))  # popleft: O(1) per event
    t0 = time.perf_counter()
    done = 0
    while done < limit:
        m = min(BLOCK_FRAMES, limit - done)
        while pending and int(round(pending[0].time_s * fs)) < done + m:
            e = pending.popleft()
            off = max(int(round(e.time_s * fs)) - done, 0)
            {"on": inst.note_on, "off": inst.note_off, "sustain": inst.sustain}[e.kind](*e.args, offset_frames=off)
        chunks.append(inst.process(m).copy())
        done += m
        if progress is not None:
            progress(done, limit)
        if done > last + lead and not pending and not any(v.sounding for v in inst._voices.values()):
            break
    wall = time.perf_counter() - t0
    inst.close()
    return np.concatenate(chunks)[lead:], fs, inst, wall


def cmd_midi(args) -> int:
    from ..audio.wav_io import normalize, write_wav
    from ..audio._paths import check_output_path
    from ._common import _overrides, _progress_bar

    if args.voices < 1:
        raise ParameterError("voices", args.voices, "an integer >= 1")
    if args.threads is not None and args.threads < 1:
        raise ParameterError("threads", args.threads, "an integer >= 1")
    out = check_output_path(args.output, "output", inputs=[args.song])
    events = read_midi(args.song, args.channel)
    bar, progress = _progress_bar("midi", not args.quiet)
    try:
        audio, fs, inst, wall = render_midi(args.preset, events, _overrides(args.set), args.voices, args.threads, args.tail,
                                            progress)  # fmt: skip
    finally:
        if bar is not None:
            bar.close()
    if not np.all(np.isfinite(audio)):
        raise ReissnerError("the render is not finite: nothing written")
    norm = normalize(audio, "peak")
    w = write_wav(out, norm.audio, int(round(fs)))
    share = inst.voice_time_s()
    if not args.quiet:
        dur = w.frames / fs
        print(f"wrote {w.path}: {w.frames} frames, {w.channels} ch, {fs:g} Hz, {w.subtype}; "
              f"{sum(e.kind == 'on' for e in events)} notes, {dur / wall if wall > 0 else math.inf:.2f}x real time; "
              f"voice-time nonlinear {share['nonlinear']:.3g} s, linear {share['linear']:.3g} s; gain {norm.gain:.4g} (-1 dBFS)")  # fmt: skip
    return 0


def register(subparsers) -> None:
    """Add the ``midi`` subcommand."""
    m = subparsers.add_parser("midi", help="play a Standard MIDI File on a preset (needs mido: the [midi] extra)")
    m.add_argument("preset", help="a preset name (see 'presets') or a .toml path")
    m.add_argument("song", help="a Standard MIDI File (.mid)")
    m.add_argument("-o", "--output", required=True, help="output WAV path")
    m.add_argument("--voices", type=int, default=8, help="most notes sounding at once (default 8)")
    m.add_argument("--threads", type=int, default=None, help="worker threads (default: one per core)")
    m.add_argument("--channel", type=int, default=None, help="only this MIDI channel, 1-16 (default: all)")
    m.add_argument("--tail", type=float, default=8.0, help="most seconds rendered after the last event (default 8)")
    m.add_argument("--set", action="append", metavar="KEY=VALUE", help="override a preset value, e.g. instrument.damper_t60_s=0.3")
    m.add_argument("-q", "--quiet", action="store_true", help="no progress bar, no summary")
    m.set_defaults(func=cmd_midi)

