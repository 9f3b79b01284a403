"""Tests of reissner_audio.audio.wav_io: normalisation and safe WAV writing."""
from __future__ import annotations

import math
import os
import stat
import sys

import numpy as np
import pytest
import soundfile as sf

from reissner_audio.audio import _paths as audio_paths
from reissner_audio.audio import wav_io as audio_io
from reissner_audio.audio.wav_io import (
    AudioIOError, ClippingWarning, NormalizedAudio, WavReport, normalize, read_wav,
    write_wav,
)
from reissner_audio.errors import ParameterError, ReissnerError

RATE = 48_000
LSB = {"PCM_16": 2.0**-15, "PCM_24": 2.0**-23, "PCM_32": 2.0**-31}


def _signal(frames: int, channels: int, amplitude: float = 0.9, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    x = rng.uniform(-amplitude, amplitude, size=(frames, channels))
    x[0, 0] = amplitude  # known peak
    return x


def _leftovers(directory) -> list[str]:
    return sorted(p.name for p in directory.iterdir() if ".part" in p.name)


# ----------------------------------------------------------------------- round trip
@pytest.mark.parametrize("channels", [1, 2, 5])
@pytest.mark.parametrize("subtype", ["PCM_16", "PCM_24", "PCM_32", "FLOAT", "DOUBLE"])
def test_round_trip(tmp_path, subtype, channels):
    x = _signal(1000, channels, seed=channels)
    target = tmp_path / "out.wav"
    report = write_wav(target, x, RATE, subtype=subtype)
    assert isinstance(report, WavReport)
    assert report.path == target
    assert (report.frames, report.channels, report.subtype) == (1000, channels, subtype)
    assert report.clipped_samples == 0
    assert report.peak == pytest.approx(0.9, abs=0)
    assert report.sample_rate_hz == RATE

    y, rate = read_wav(target)
    assert rate == RATE
    assert y.dtype == np.float64 and y.shape == (1000, channels)
    if subtype in LSB:
        assert np.max(np.abs(y - x)) <= LSB[subtype]
    elif subtype == "FLOAT":
        np.testing.assert_array_equal(y, x.astype(np.float32).astype(np.float64))
    else:
        np.testing.assert_array_equal(y, x)
    assert sf.info(str(target)).subtype == subtype
    assert _leftovers(tmp_path) == []


def test_mono_1d_input(tmp_path):
    x = np.linspace(-0.5, 0.5, 101)
    report = write_wav(tmp_path / "m.wav", x, 8000, subtype="DOUBLE")
    assert report.channels == 1 and report.frames == 101
    y, _ = read_wav(tmp_path / "m.wav")
    np.testing.assert_array_equal(y[:, 0], x)


def test_lowercase_subtype_and_numpy_rate(tmp_path):
    report = write_wav(tmp_path / "a.wav", _signal(10, 1), np.int64(44_100), subtype="pcm_16")
    assert report.subtype == "PCM_16"
    assert read_wav(tmp_path / "a.wav")[1] == 44_100


def test_zero_frames(tmp_path):
    report = write_wav(tmp_path / "empty.wav", np.zeros((0, 2)), RATE)
    assert (report.frames, report.channels, report.peak) == (0, 2, 0.0)
    y, _ = read_wav(tmp_path / "empty.wav")
    assert y.shape == (0, 2)


# ------------------------------------------------------------------ default subtype
def test_default_subtype_pcm24_within_full_scale(tmp_path):
    x = _signal(100, 2, amplitude=1.0)
    assert write_wav(tmp_path / "a.wav", x, RATE).subtype == "PCM_24"


def test_default_subtype_float_beyond_full_scale(tmp_path):
    x = _signal(100, 2, amplitude=3.0)
    report = write_wav(tmp_path / "a.wav", x, RATE)
    assert report.subtype == "FLOAT" and report.clipped_samples == 0
    y, _ = read_wav(tmp_path / "a.wav")
    np.testing.assert_array_equal(y, x.astype(np.float32))


def test_default_subtype_double_beyond_float32(tmp_path):
    x = np.array([[1e40], [-2.0]])
    report = write_wav(tmp_path / "a.wav", x, RATE)
    assert report.subtype == "DOUBLE"
    np.testing.assert_array_equal(read_wav(tmp_path / "a.wav")[0], x)


def test_float_refuses_values_beyond_float32(tmp_path):
    with pytest.raises(ParameterError) as info:
        write_wav(tmp_path / "a.wav", np.array([1e40]), RATE, subtype="FLOAT")
    assert info.value.field == "audio" and "DOUBLE" in str(info.value)
    assert list(tmp_path.iterdir()) == []


# ------------------------------------------------------------------------- clipping
def test_pcm16_clips_to_full_scale_and_counts(tmp_path):
    x = np.array([0.5, 1.5, -2.0, 1.0, -1.0, 0.0])
    target = tmp_path / "clip.wav"
    with pytest.warns(ClippingWarning, match="CLIPPED 2 samples"):
        report = write_wav(target, x, RATE, subtype="PCM_16")
    assert report.clipped_samples == 2 and report.clipped
    assert report.peak == 2.0
    assert "CLIPPED 2 samples" in report.summary and "CLIPPED" in str(report)

    ints, _ = sf.read(str(target), dtype="int16")
    assert ints[1] == ints[3] == np.iinfo(np.int16).max       # +1.5 -> +max, not wrapped
    assert ints[2] == ints[4] and ints[2] <= -np.iinfo(np.int16).max  # -2.0 -> -max
    y, _ = read_wav(target)
    assert y[1, 0] > 0.999 and y[2, 0] == -1.0


@pytest.mark.parametrize("subtype", ["PCM_24", "PCM_32", "PCM_U8"])
def test_other_fixed_point_subtypes_never_wrap(tmp_path, subtype):
    x = np.array([1.5, -2.0, 1e6, -1e6])
    with pytest.warns(ClippingWarning):
        report = write_wav(tmp_path / "c.wav", x, RATE, subtype=subtype)
    assert report.clipped_samples == 4
    y, _ = read_wav(tmp_path / "c.wav")
    assert np.all(y[[0, 2], 0] > 0.99) and np.all(y[[1, 3], 0] <= -0.99)


@pytest.mark.parametrize("subtype", ["FLOAT", "DOUBLE"])
def test_float_subtypes_keep_values_beyond_full_scale(tmp_path, subtype, recwarn):
    x = np.array([1.5, -2.0, 0.25])
    report = write_wav(tmp_path / "f.wav", x, RATE, subtype=subtype)
    assert report.clipped_samples == 0 and not report.clipped
    assert "CLIPPED" not in report.summary
    assert not [w for w in recwarn if issubclass(w.category, ClippingWarning)]
    y, _ = read_wav(tmp_path / "f.wav")
    np.testing.assert_array_equal(y[:, 0], x)  # all exactly representable in float32


def test_clipping_does_not_modify_the_callers_array(tmp_path):
    x = np.array([[1.5], [-2.0]])
    with pytest.warns(ClippingWarning):
        write_wav(tmp_path / "a.wav", x, RATE, subtype="PCM_16")
    np.testing.assert_array_equal(x, [[1.5], [-2.0]])


# ----------------------------------------------------------------- non-finite input
@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_non_finite_refused_before_opening(tmp_path, bad, monkeypatch):
    x = np.zeros((10, 2))
    x[3, 1] = bad
    x[7, 0] = np.nan
    opened = []
    monkeypatch.setattr(audio_paths.tempfile, "mkstemp",
                        lambda *a, **k: opened.append(1) or pytest.fail("opened"))
    with pytest.raises(ParameterError) as info:
        write_wav(tmp_path / "x.wav", x, RATE)
    err = info.value
    assert err.field == "audio"
    msg = str(err)
    assert "2 non-finite samples" in msg
    assert "frame 3, channel 1" in msg
    assert opened == [] and list(tmp_path.iterdir()) == []


def test_non_finite_refused_by_normalize():
    x = np.ones((4, 1))
    x[2, 0] = np.inf
    with pytest.raises(ParameterError) as info:
        normalize(x, "peak")
    assert info.value.field == "audio"
    assert "1 non-finite sample" in str(info.value) and "frame 2, channel 0" in str(info.value)
    with pytest.raises(ParameterError):
        normalize(x, "none")


# -------------------------------------------------------------- atomicity, failures
class _Boom(Exception):
    pass


_ORIGINAL_WRITE = sf.SoundFile.write


def _interrupting_write(exc_type):
    def write(self, data):
        _ORIGINAL_WRITE(self, data[: len(data) // 2])  # half of the data reaches the disk
        raise exc_type("interrupted midway")

    return write


def test_keyboard_interrupt_leaves_no_file(tmp_path, monkeypatch):
    monkeypatch.setattr(sf.SoundFile, "write", _interrupting_write(KeyboardInterrupt))
    target = tmp_path / "out.wav"
    with pytest.raises(KeyboardInterrupt):
        write_wav(target, _signal(1000, 2), RATE)
    assert not target.exists()
    assert list(tmp_path.iterdir()) == []


def test_failed_write_keeps_existing_target(tmp_path, monkeypatch):
    target = tmp_path / "out.wav"
    original = _signal(500, 1, seed=1)
    write_wav(target, original, RATE, subtype="DOUBLE")
    before = target.read_bytes()

    monkeypatch.setattr(sf.SoundFile, "write", _interrupting_write(KeyboardInterrupt))
    with pytest.raises(KeyboardInterrupt):
        write_wav(target, _signal(2000, 2, seed=2), RATE)
    assert target.read_bytes() == before
    assert _leftovers(tmp_path) == []

    monkeypatch.setattr(sf.SoundFile, "write", _interrupting_write(_Boom))
    with pytest.raises(AudioIOError) as info:
        write_wav(target, _signal(2000, 2, seed=2), RATE)
    assert isinstance(info.value, ReissnerError)
    assert isinstance(info.value.__cause__, _Boom)
    assert target.read_bytes() == before
    assert _leftovers(tmp_path) == []
    np.testing.assert_array_equal(read_wav(target)[0], original)


def test_failed_replace_cleans_up(tmp_path, monkeypatch):
    def bad_replace(src, dst):
        raise OSError(18, "Invalid cross-device link")

    monkeypatch.setattr(audio_paths.os, "replace", bad_replace)
    with pytest.raises(AudioIOError, match="cross-device"):
        write_wav(tmp_path / "out.wav", _signal(10, 1), RATE)
    assert list(tmp_path.iterdir()) == []


def test_write_replaces_existing_target(tmp_path):
    target = tmp_path / "out.wav"
    write_wav(target, _signal(10, 1), RATE)
    write_wav(target, _signal(20, 3), RATE)
    assert read_wav(target)[0].shape == (20, 3)
    assert _leftovers(tmp_path) == []


def test_file_mode_follows_umask(tmp_path):
    target = tmp_path / "out.wav"
    old = os.umask(0o027)
    try:
        write_wav(target, _signal(10, 1), RATE)
    finally:
        os.umask(old)
    assert stat.S_IMODE(target.stat().st_mode) == 0o640


def test_missing_directory(tmp_path):
    with pytest.raises(ParameterError) as info:
        write_wav(tmp_path / "nope" / "out.wav", _signal(10, 1), RATE)
    assert info.value.field == "output" and "does not exist" in str(info.value)


def test_parent_is_a_file(tmp_path):
    (tmp_path / "file").write_text("x")
    with pytest.raises(ParameterError) as info:
        write_wav(tmp_path / "file" / "out.wav", _signal(10, 1), RATE)
    assert info.value.field == "output" and "not a directory" in str(info.value)


def test_target_is_a_directory(tmp_path):
    (tmp_path / "d.wav").mkdir()
    with pytest.raises(ParameterError) as info:
        write_wav(tmp_path / "d.wav", _signal(10, 1), RATE)
    assert info.value.field == "output"
    assert _leftovers(tmp_path) == []


@pytest.mark.skipif(sys.platform == "win32" or os.geteuid() == 0,
                    reason="permission bits are not enforced (Windows or root)")
def test_unwritable_directory(tmp_path):
    locked = tmp_path / "locked"
    locked.mkdir()
    locked.chmod(0o500)
    try:
        with pytest.raises(ParameterError) as info:
            write_wav(locked / "out.wav", _signal(10, 1), RATE)
        assert info.value.field == "output" and "not writable" in str(info.value)
    finally:
        locked.chmod(0o700)
    assert list(locked.iterdir()) == []


def test_unwritable_directory_reported_even_as_root(tmp_path, monkeypatch):
    # Root ignores permission bits, so simulate what os.access reports for a user.
    real_access = os.access
    monkeypatch.setattr(audio_paths.os, "access",
                        lambda p, mode, **kw: False if mode & os.W_OK else real_access(p, mode))
    with pytest.raises(ParameterError) as info:
        write_wav(tmp_path / "out.wav", _signal(10, 1), RATE)
    assert info.value.field == "output" and "not writable" in str(info.value)
    assert list(tmp_path.iterdir()) == []


def test_permission_denied_on_create_is_output_error(tmp_path, monkeypatch):
    def denied(*args, **kwargs):
        raise PermissionError(13, "Permission denied")

    monkeypatch.setattr(audio_paths.tempfile, "mkstemp", denied)
    with pytest.raises(ParameterError) as info:
        write_wav(tmp_path / "out.wav", _signal(10, 1), RATE)
    assert info.value.field == "output" and "Permission denied" in str(info.value)


def test_mkstemp_failure_is_output_error(tmp_path, monkeypatch):
    def no_space(*args, **kwargs):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(audio_paths.tempfile, "mkstemp", no_space)
    with pytest.raises(ParameterError) as info:
        write_wav(tmp_path / "out.wav", _signal(10, 1), RATE)
    assert info.value.field == "output" and "No space left" in str(info.value)


# ---------------------------------------------------------------- parameter errors
@pytest.mark.parametrize("rate", [0, -1, 44_100.0, 48_000.5, "48000", None, True,
                                  2**40])
def test_bad_sample_rate(tmp_path, rate):
    with pytest.raises(ParameterError) as info:
        write_wav(tmp_path / "a.wav", _signal(10, 1), rate)
    assert info.value.field == "render.sample_rate_hz"
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("subtype", ["VORBIS", "PCM_12", "", 16, "OPUS"])
def test_bad_subtype_names_allowed(tmp_path, subtype):
    with pytest.raises(ParameterError) as info:
        write_wav(tmp_path / "a.wav", _signal(10, 1), RATE, subtype=subtype)
    err = info.value
    assert err.field == "subtype"
    for name in sf.available_subtypes("WAV"):
        assert name in str(err)
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("audio", [
    np.zeros((10, 0)),              # zero channels
    np.zeros((2, 3, 4)),            # 3-D
    np.float64(0.5),                # 0-D
    np.zeros((4, 2), dtype=complex),
    np.array(["a", "b"]),
    np.zeros((4, 2), dtype=bool),
    np.zeros((2, 48_000)),          # transposed layout: too many channels
    [[1.0, 2.0], [3.0]],            # ragged
])
def test_bad_audio_shape_or_dtype(tmp_path, audio):
    with pytest.raises(ParameterError) as info:
        write_wav(tmp_path / "a.wav", audio, RATE)
    assert info.value.field == "audio"
    assert list(tmp_path.iterdir()) == []


def test_transposed_hint(tmp_path):
    with pytest.raises(ParameterError, match="Transpose"):
        write_wav(tmp_path / "a.wav", np.zeros((2, 48_000)), RATE)


def test_integer_audio_is_physical_units(tmp_path):
    report = write_wav(tmp_path / "a.wav", np.array([[0], [1], [-3]], dtype=np.int16), RATE)
    assert report.subtype == "FLOAT" and report.peak == 3.0
    np.testing.assert_array_equal(read_wav(tmp_path / "a.wav")[0][:, 0], [0, 1, -3])


def test_read_wav_errors(tmp_path):
    with pytest.raises(ParameterError) as info:
        read_wav(tmp_path / "missing.wav")
    assert info.value.field == "path"
    junk = tmp_path / "junk.wav"
    junk.write_bytes(b"this is not a wav file at all")
    with pytest.raises(AudioIOError):
        read_wav(junk)
    with pytest.raises(ReissnerError):
        read_wav(None)


# ------------------------------------------------------------------------ normalize
@pytest.mark.parametrize("headroom", [1.0, 0.0, 3.0, 0.1])
@pytest.mark.parametrize("scale", [1e-7, 0.3, 1.0, 250.0])
def test_normalize_peak(scale, headroom):
    x = _signal(997, 2, amplitude=1.0, seed=3) * scale
    x[5, 1] = -1.3 * scale  # negative peak
    result = normalize(x, "peak", headroom_db=headroom)
    assert isinstance(result, NormalizedAudio)
    assert result.audio.shape == x.shape and result.audio is not x
    peak_out = np.max(np.abs(result.audio))
    assert abs(20 * math.log10(peak_out) + headroom) <= 1e-12
    assert abs(result.peak_dbfs + headroom) <= 1e-12
    assert result.peak == 1.3 * scale
    assert result.gain == pytest.approx(peak_out / result.peak, rel=1e-15)
    np.testing.assert_allclose(result.audio, x * result.gain, rtol=0, atol=0)
    assert not result.silent


def test_normalize_default_headroom_is_one_db():
    result = normalize(np.array([[0.2], [-0.5]]), "peak")
    assert abs(20 * math.log10(np.max(np.abs(result.audio))) + 1.0) <= 1e-12


def test_normalize_does_not_modify_input():
    x = np.array([[0.2, -0.4]])
    normalize(x, "peak")
    np.testing.assert_array_equal(x, [[0.2, -0.4]])


@pytest.mark.parametrize("mode", ["peak", "none"])
def test_normalize_silent(mode):
    x = np.zeros((100, 2))
    with np.errstate(all="raise"):
        result = normalize(x, mode)
    assert result.silent and result.gain == 1.0 and result.peak == 0.0
    assert result.peak_dbfs == -math.inf
    np.testing.assert_array_equal(result.audio, x)
    assert result.audio is not x


def test_normalize_empty_is_silent():
    result = normalize(np.zeros((0, 1)), "peak")
    assert result.silent and result.gain == 1.0 and result.audio.shape == (0, 1)


def test_normalize_none_leaves_values():
    x = np.array([[2.0, -0.5], [0.1, 0.0]])
    result = normalize(x, "none")
    assert result.gain == 1.0 and result.peak == 2.0 and not result.silent
    assert result.peak_dbfs == pytest.approx(20 * math.log10(2.0), abs=1e-12)
    np.testing.assert_array_equal(result.audio, x)
    result.audio[0, 0] = 99.0
    assert x[0, 0] == 2.0  # a copy


def test_normalize_1d_keeps_shape():
    result = normalize(np.array([0.1, -0.2, 0.05]), "peak")
    assert result.audio.shape == (3,)


@pytest.mark.parametrize("kwargs, field", [
    ({"mode": "rms"}, "mode"),
    ({"mode": None}, "mode"),
    ({"mode": "peak", "headroom_db": -1.0}, "headroom_db"),
    ({"mode": "peak", "headroom_db": float("nan")}, "headroom_db"),
    ({"mode": "peak", "headroom_db": "1"}, "headroom_db"),
    ({"mode": "peak", "headroom_db": True}, "headroom_db"),
])
def test_normalize_bad_parameters(kwargs, field):
    with pytest.raises(ParameterError) as info:
        normalize(np.ones((3, 1)), **kwargs)
    assert info.value.field == field


def test_normalize_then_write_pcm_no_clipping(tmp_path, recwarn):
    x = _signal(1000, 2, amplitude=40.0)
    result = normalize(x, "peak", headroom_db=1.0)
    report = write_wav(tmp_path / "n.wav", result.audio, RATE)
    assert report.subtype == "PCM_24" and report.clipped_samples == 0
    assert not [w for w in recwarn if issubclass(w.category, ClippingWarning)]
