"""Hostile inputs (issue 14): the CLI, presets, ``--set``, paths, signals and the Python API
used the way a hostile user would, table-driven.

Every CLI case is run in-process (``cli.main([...])``) in a fresh folder and must give its
exit code, with — for a refusal — exactly one line on stderr naming the field, no
traceback, and nothing written (the folder's files and their contents unchanged). Every
API case must raise ``ParameterError`` (or ``PresetError``) naming the field. Signals run
in subprocesses. The counts per category are in README.md, section "Reliability", and
``test_the_readme_counts_are_the_tables`` keeps them honest; the module prints its count
at the end of the session.
"""
from __future__ import annotations

import hashlib
import os
import re
import signal
import stat
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest
import soundfile as sf

import reissner_audio as ra
from reissner_audio.cli import main as cli
from reissner_audio.errors import ParameterError, PresetError
from reissner_audio.presets.loader import scene_from_dict

ROOT = Path(__file__).resolve().parent.parent
ROD = Path(__file__).resolve().parent / "presets" / "pinned-rod.toml"
FAST = ["--set", "render.duration_s=0.02", "--set", "beam.elements=4"]
RAN: dict[str, int] = {}


def _ran(category: str) -> None:
    RAN[category] = RAN.get(category, 0) + 1


@pytest.fixture(scope="module", autouse=True)
def _report(request):
    yield
    rep = request.config.pluginmanager.get_plugin("terminalreporter")
    if rep is not None and RAN:
        rep.write_line(f"test_hostile: {sum(RAN.values())} hostile cases ran (" +
                       ", ".join(f"{k} {v}" for k, v in sorted(RAN.items())) + ")")


def _snapshot(folder: Path) -> dict[str, str]:
    out = {}
    for p in sorted(folder.rglob("*")):
        st = os.lstat(p)
        if stat.S_ISREG(st.st_mode):
            out[str(p.relative_to(folder))] = hashlib.sha256(p.read_bytes()).hexdigest()
        else:
            out[str(p.relative_to(folder))] = stat.filemode(st.st_mode)[0]
    return out


# ---------------------------------------------------------------- scenery for the paths
def _preset_copy(d: Path, name: str = "p.toml") -> Path:
    p = d / name
    p.write_text((ROOT / "presets" / "steel-bar.toml").read_text())
    return p


def _force_preset(d: Path) -> None:
    sf.write(d / "sig.wav", np.zeros(480), 48_000)
    text = (ROOT / "presets" / "steel-bar.toml").read_text()
    text = re.sub(r'kind = "strike".*?duration_s = 2e-4', 'kind = "force"\nposition_m = 0.1\nsignal = "sig.wav"\ngain_n = 1.0', text, flags=re.S)
    (d / "force.toml").write_text(text)


SCENERY = {
    "fifo": lambda d: os.mkfifo(d / "pipe.wav"),
    "dir": lambda d: (d / "folder.wav").mkdir(),
    "link-to-fifo": lambda d: (os.mkfifo(d / "pipe"), os.symlink("pipe", d / "link.wav")),
    "link-to-dir": lambda d: ((d / "sub").mkdir(), os.symlink("sub", d / "sublink.wav")),
    "preset": _preset_copy,
    "preset-as-wav": lambda d: _preset_copy(d, "p.wav"),
    "force": _force_preset,
    "existing": lambda d: (d / "old.wav").write_bytes(b"keep me"),
    "afile": lambda d: (d / "afile").write_text("x"),
}

# (id, category, argv with {d} for the folder, scenery, exit code, text stderr must contain)
LONG = "n" * 252 + ".wav"  # 256 bytes
CLI_CASES = [
    # --- output paths (items 2, 3, 12)
    ("diagnostics-is-a-directory", "paths", ["render", "steel-bar", "-o", "{d}/o.wav", "--diagnostics", "{d}"], None, 2, "diagnostics"),
    ("diagnostics-same-as-output", "paths", ["render", "steel-bar", "-o", "{d}/o.wav", "--diagnostics", "{d}/o.wav"], None, 2, "diagnostics"),
    ("diagnostics-in-missing-folder", "paths", ["render", "steel-bar", "-o", "{d}/o.wav", "--diagnostics", "{d}/no/d.csv"], None, 2, "diagnostics"),
    ("diagnostics-is-the-preset", "paths", ["render", "{d}/p.toml", "-o", "{d}/o.wav", "--diagnostics", "{d}/p.toml"], "preset", 2, "diagnostics"),
    ("output-is-a-fifo", "paths", ["render", "steel-bar", "-o", "{d}/pipe.wav"], "fifo", 2, "FIFO"),
    ("output-is-a-directory", "paths", ["render", "steel-bar", "-o", "{d}/folder.wav"], "dir", 2, "directory"),
    ("output-links-to-a-fifo", "paths", ["render", "steel-bar", "-o", "{d}/link.wav"], "link-to-fifo", 2, "FIFO"),
    ("output-links-to-a-directory", "paths", ["render", "steel-bar", "-o", "{d}/sublink.wav"], "link-to-dir", 2, "directory"),
    ("output-is-the-preset", "paths", ["render", "{d}/p.toml", "-o", "{d}/p.toml"], "preset", 2, "output"),
    ("output-is-the-preset-named-wav", "paths", ["render", "{d}/p.wav", "-o", "{d}/p.wav"], "preset-as-wav", 2, "input"),
    ("output-is-the-force-signal", "paths", ["render", "{d}/force.toml", "-o", "{d}/sig.wav"], "force", 2, "input"),
    ("output-ends-with-a-slash", "paths", ["render", "steel-bar", "-o", "{d}/"], None, 2, "output"),
    ("output-in-missing-folder", "paths", ["render", "steel-bar", "-o", "{d}/no/o.wav"], None, 2, "does not exist"),
    ("output-under-a-file", "paths", ["render", "steel-bar", "-o", "{d}/afile/o.wav"], "afile", 2, "not a directory"),
    ("output-name-too-long", "paths", ["render", "steel-bar", "-o", "{d}/" + LONG], None, 2, "at most 255 bytes"),
    ("output-mp3", "paths", ["render", "steel-bar", "-o", "{d}/o.mp3"], None, 2, ".wav, .flac, .ogg"),
    ("output-no-ending", "paths", ["render", "steel-bar", "-o", "{d}/o"], None, 2, "output"),
    ("output-aiff", "paths", ["render", "steel-bar", "-o", "{d}/o.aiff"], None, 2, "output"),
    ("compare-into-a-file", "paths", ["compare", "steel-bar", "-o", "{d}/afile/x"], "afile", 2, "-o"),
    ("bench-study-into-missing", "paths", ["bench", "steel-bar", "--work-precision", "-o", "{d}/no/such"], None, 2, "-o"),
    ("missing-preset-file", "paths", ["render", "{d}/none.toml", "-o", "{d}/o.wav"], None, 2, "not found"),
    ("preset-is-a-directory", "paths", ["render", "{d}/folder.wav", "-o", "{d}/o.wav"], "dir", 2, "preset"),
    # --- presets: wrong types, units, ranges (via --set, the same validation as a file)
    ("length-1e300", "presets", ["render", "steel-bar", "-o", "{d}/o.wav", "--set", "beam.length_m=1e300"], None, 2, "beam.length_m"),
    ("length-negative", "presets", ["render", "steel-bar", "-o", "{d}/o.wav", "--set", "beam.length_m=-0.5"], None, 2, "beam.length_m"),
    ("length-nan", "presets", ["render", "steel-bar", "-o", "{d}/o.wav", "--set", "beam.length_m=nan"], None, 2, "beam.length_m"),
    ("length-string", "presets", ["render", "steel-bar", "-o", "{d}/o.wav", "--set", 'beam.length_m="0.5 m"'], None, 2, "beam.length_m"),
    ("length-unit-suffix", "presets", ["render", "steel-bar", "-o", "{d}/o.wav", "--set", "beam.length_mm=500"], None, 2, "beam.length_mm"),
    ("elements-float", "presets", ["render", "steel-bar", "-o", "{d}/o.wav", "--set", "beam.elements=4.5"], None, 2, "beam.elements"),
    ("elements-bool", "presets", ["render", "steel-bar", "-o", "{d}/o.wav", "--set", "beam.elements=true"], None, 2, "beam.elements"),
    ("elements-one", "presets", ["render", "steel-bar", "-o", "{d}/o.wav", "--set", "beam.elements=1"], None, 2, "beam.elements"),
    ("radius-zero", "presets", ["render", "steel-bar", "-o", "{d}/o.wav", "--set", "beam.section.radius_m=0"], None, 2, "radius_m"),
    ("shape-unknown", "presets", ["render", "steel-bar", "-o", "{d}/o.wav", "--set", "beam.section.shape=square"], None, 2, "shape"),
    ("young-gpa", "presets", ["render", "steel-bar", "-o", "{d}/o.wav", "--set", "beam.material.young_gpa=200"], None, 2, "young_gpa"),
    ("poisson-half", "presets", ["render", "steel-bar", "-o", "{d}/o.wav", "--set", "beam.material.poisson=0.5"], None, 2, "poisson"),
    ("boundary-unknown", "presets", ["render", "steel-bar", "-o", "{d}/o.wav", "--set", "boundary.left=glued"], None, 2, "boundary.left"),
    ("tension-free-ends", "presets", ["render", "steel-bar", "-o", "{d}/o.wav", "--set", "boundary.tension_n=10"], None, 2, "tension_n"),
    ("impulse-1e-300", "presets", ["render", "steel-bar", "-o", "{d}/o.wav", "--set", "excitation[0].impulse_ns=1e-300"], None, 2, "impulse_ns"),
    ("impulse-negative", "presets", ["render", "steel-bar", "-o", "{d}/o.wav", "--set", "excitation[0].impulse_ns=-1"], None, 2, "impulse_ns"),
    ("strike-off-the-beam", "presets", ["render", "steel-bar", "-o", "{d}/o.wav", "--set", "excitation[0].position_m=2"], None, 2, "position_m"),
    ("kind-unknown", "presets", ["render", "steel-bar", "-o", "{d}/o.wav", "--set", "excitation[0].kind=bow"], None, 2, "kind"),
    ("direction-zero", "presets", ["render", "steel-bar", "-o", "{d}/o.wav", "--set", "excitation[0].direction=[0,0,0]"], None, 2, "direction"),
    ("pickup-quantity", "presets", ["render", "steel-bar", "-o", "{d}/o.wav", "--set", "pickup[0].quantity=loudness"], None, 2, "quantity"),
    ("pickups-none", "presets", ["render", "steel-bar", "-o", "{d}/o.wav", "--set", "pickup=[]"], None, 2, "pickup"),
    ("pickups-1025", "presets", ["render", "steel-bar", "-o", "{d}/o.wav", "--set",
                                 "pickup=[" + ",".join(["{position_m=0.1}"] * 1025) + "]"], None, 2, "at most 1024"),
    ("rate-zero", "presets", ["render", "steel-bar", "-o", "{d}/o.wav", "--set", "render.sample_rate_hz=0"], None, 2, "sample_rate_hz"),
    ("duration-inf", "presets", ["render", "steel-bar", "-o", "{d}/o.wav", "--set", "render.duration_s=inf"], None, 2, "duration_s"),
    ("normalize-unknown", "presets", ["render", "steel-bar", "-o", "{d}/o.wav", "--set", "render.normalize=loud"], None, 2, "normalize"),
    ("scheme-unknown", "presets", ["render", "steel-bar", "-o", "{d}/o.wav", "--set", "render.scheme=euler"], None, 2, "scheme"),
    ("schema-2", "presets", ["render", "steel-bar", "-o", "{d}/o.wav", "--set", "schema=2"], None, 2, "schema"),
    # --- --set syntax (item 10)
    ("set-no-equals", "set", ["render", "steel-bar", "-o", "{d}/o.wav", "--set", "beam.elements"], None, 2, "--set"),
    ("set-empty-value", "set", ["render", "steel-bar", "-o", "{d}/o.wav", "--set", "beam.elements="], None, 2, "--set"),
    ("set-bad-key", "set", ["render", "steel-bar", "-o", "{d}/o.wav", "--set", "beam..elements=4"], None, 2, "--set"),
    ("set-unknown-key", "set", ["render", "steel-bar", "-o", "{d}/o.wav", "--set", "beam.colour=red"], None, 2, "beam.colour"),
    ("set-index-out-of-range", "set", ["render", "steel-bar", "-o", "{d}/o.wav", "--set", "excitation[7].impulse_ns=1"], None, 2, "excitation[7]"),
    ("set-bad-toml", "set", ["render", "steel-bar", "-o", "{d}/o.wav", "--set", "pickup[0].direction=[0,1"], None, 2, "--set"),
    ("set-two-lines", "set", ["render", "steel-bar", "-o", "{d}/o.wav", "--set", "name=a\nb"], None, 2, "--set"),
    ("set-400-deep-tables", "set", ["render", "steel-bar", "-o", "{d}/o.wav", "--set", "beam.section=" + "{a=" * 400 + "1" + "}" * 400], None, 2, "beam.section"),
    ("set-400-deep-arrays", "set", ["render", "steel-bar", "-o", "{d}/o.wav", "--set", "beam.section=" + "[" * 400 + "]" * 400], None, 2, "beam.section"),
    ("set-33-deep-arrays", "set", ["render", "steel-bar", "-o", "{d}/o.wav", "--set", "render.scheme_options=" + "[" * 33 + "]" * 33], None, 2, "nesting at most 32"),
    # --- other arguments (item 10)
    ("bench-seconds-nan", "arguments", ["bench", "steel-bar", "--seconds", "nan"], None, 2, "--seconds"),
    ("bench-seconds-inf", "arguments", ["bench", "steel-bar", "--seconds", "inf"], None, 2, "--seconds"),
    ("bench-seconds-1e12", "arguments", ["bench", "steel-bar", "--seconds", "1e12"], None, 2, "--seconds"),
    ("bench-seconds-negative", "arguments", ["bench", "steel-bar", "--seconds", "-1"], None, 2, "--seconds"),
    ("bench-block-zero", "arguments", ["bench", "steel-bar", "--block", "0"], None, 2, "--block"),
    ("bench-study-seconds-nan", "arguments", ["bench", "steel-bar", "--work-precision", "--study-seconds", "nan"], None, 2, "--study-seconds"),
    ("compare-duration-nan", "arguments", ["compare", "steel-bar", "-o", "{d}/c", "--duration", "nan"], None, 2, "--duration"),
    ("compare-amplitude-word", "arguments", ["compare", "steel-bar", "-o", "{d}/c", "--amplitudes", "loud"], None, 2, "--amplitudes"),
    ("validate-unknown-check", "arguments", ["validate", "steel-bar", "--only", "speed"], None, 2, "check"),
    ("unknown-preset-name", "arguments", ["render", "steel-barr", "-o", "{d}/o.wav"], None, 2, "steel-bar"),
]


@pytest.mark.parametrize("case", CLI_CASES, ids=[c[0] for c in CLI_CASES])
def test_cli_refuses(case, tmp_path, capsys):
    name, category, argv, scenery, code, text = case
    d = tmp_path / "run"
    d.mkdir()
    if scenery:
        SCENERY[scenery](d)
    before = _snapshot(d)
    argv = [a.replace("{d}", str(d)) for a in argv]
    if argv[0] == "render":  # short and coarse, should a case be accepted; its own --set come later and win
        argv = argv[:2] + FAST + argv[2:]
    rc = cli.main(argv)
    out, err = capsys.readouterr()
    _ran(category)
    assert rc == code, (out, err)
    assert "Traceback" not in out + err
    assert len(err.strip().splitlines()) == 1, err
    assert text in err, err
    assert _snapshot(d) == before  # nothing written, nothing replaced


# ---------------------------------------------------------------- accepted, and honest
def _ok(argv, capsys):
    rc = cli.main(argv)
    out, err = capsys.readouterr()
    assert rc == 0 and "Traceback" not in out + err, (out, err)
    return out


@pytest.mark.parametrize("ext,fmt,subtype", [("flac", "FLAC", "PCM_24"), ("ogg", "OGG", "VORBIS"), ("wav", "WAV", "PCM_24")])
def test_the_container_follows_the_ending(ext, fmt, subtype, tmp_path, capsys):
    _ok(["render", "steel-bar", "-o", str(tmp_path / f"o.{ext}"), *FAST], capsys)
    _ran("formats")
    info = sf.info(str(tmp_path / f"o.{ext}"))
    assert (info.format, info.subtype) == (fmt, subtype)


def test_a_250_character_name_is_written(tmp_path, capsys):
    """Its temporary (".<name>.<random>.wav.part") must not be what goes over the limit."""
    _ok(["render", "steel-bar", "-o", str(tmp_path / ("n" * 246 + ".wav")), *FAST], capsys)
    _ran("paths")
    assert os.listdir(tmp_path) == ["n" * 246 + ".wav"]


def test_an_existing_regular_file_is_replaced(tmp_path, capsys):
    (tmp_path / "old.wav").write_bytes(b"keep me")
    _ok(["render", "steel-bar", "-o", str(tmp_path / "old.wav"), *FAST, "--set", "render.tail=cut"], capsys)
    _ran("paths")
    assert sf.info(str(tmp_path / "old.wav")).frames == 960


def test_a_silent_render_says_so(tmp_path, capsys):
    # struck along y, heard along z: the planar render is exactly 0
    out = _ok(["render", "steel-bar", "-o", str(tmp_path / "s.wav"), *FAST, "--set", "excitation[0].direction=[0,1,0]"], capsys)
    _ran("formats")
    assert np.all(sf.read(tmp_path / "s.wav")[0] == 0)
    assert "SILENT" in out and "-1 dBFS" not in out


def test_the_summary_peak_is_the_written_peak(tmp_path, capsys):
    """A tiny strike in physical units: a FLOAT file would hold zeros; the peak the
    summary reports is the one in the file (DOUBLE)."""
    out = _ok(["render", "steel-bar", "-o", str(tmp_path / "t.wav"), *FAST, "--set", "render.normalize=none",
               "--set", "excitation[0].impulse_ns=1e-60", "--set", "render.model=linear", "--set", "render.scheme=modal-leapfrog"], capsys)  # fmt: skip
    _ran("formats")
    peak = float(re.search(r"peak ([0-9.e+-]+)", out).group(1))
    y, _ = sf.read(tmp_path / "t.wav")
    assert peak > 0 and np.abs(y).max() == pytest.approx(peak, rel=1e-3)


# ---------------------------------------------------------------- the Python API
def _scene_1025_pickups():
    sc = ra.load_preset("steel-bar", {"beam.elements": 4})
    ra.Scene(sc.beam, sc.excitations, [sc.pickups[0]] * 1025, sc.render)


def _deep(n):
    v: object = 1
    for _ in range(n):
        v = {"a": v}
    return v


def _synth():
    s = ra.Synth.from_preset("steel-bar", {"beam.elements": 4, "render.duration_s": 0.02})
    s.prepare(48_000, 64)
    return s


def _write(tmp, name, audio=None, setup=None):
    from reissner_audio.audio.wav_io import write_wav

    def run():
        if setup:
            setup(tmp)
        write_wav(tmp / name, np.zeros((8, 1)) if audio is None else audio, 48_000)

    return run


def _outputs(tmp, out, diag=None):
    from reissner_audio.engine.renderer import check_outputs

    return lambda: check_outputs(ra.load_preset("steel-bar", {"beam.elements": 4}), tmp / out, None if diag is None else tmp / diag)


# (id, category, a function of the tmp folder returning the call, field named)
API_CASES = [
    ("load-length-1e300", "presets", lambda t: lambda: ra.load_preset("steel-bar", {"beam.length_m": 1e300}), "beam.length_m"),
    ("load-length-1e200", "presets", lambda t: lambda: ra.load_preset("steel-bar", {"beam.length_m": 1e200}), "beam.length_m"),
    ("load-deep-override", "presets", lambda t: lambda: ra.load_preset("steel-bar", {"beam.section": _deep(400)}), "beam.section"),
    ("scene-from-deep-dict", "presets", lambda t: lambda: scene_from_dict({"schema": 1, "beam": _deep(2000)}), "beam"),
    ("scene-1025-pickups", "presets", lambda t: _scene_1025_pickups, "pickup"),
    ("strike-impulse-floor", "presets", lambda t: lambda: ra.Strike(impulse_ns=1e-101), "impulse_ns"),
    ("pluck-displacement-floor", "presets", lambda t: lambda: ra.Pluck(displacement_m=1e-200), "displacement_m"),
    ("hammer-speed-floor", "presets", lambda t: lambda: ra.Hammer(speed_m_s=5e-324), "speed_m_s"),
    ("write-mp3", "paths", lambda t: _write(t, "x.mp3"), "output"),
    ("write-no-ending", "paths", lambda t: _write(t, "x"), "output"),
    ("write-fifo", "paths", lambda t: _write(t, "p.wav", setup=lambda d: os.mkfifo(d / "p.wav")), "output"),
    ("write-long-name", "paths", lambda t: _write(t, "w" * 300 + ".wav"), "output"),
    ("write-nan", "paths", lambda t: _write(t, "x.wav", audio=np.array([0.0, np.nan])), "audio"),
    ("outputs-same-file", "paths", lambda t: _outputs(t, "o.wav", "o.wav"), "diagnostics"),
    ("outputs-diagnostics-dir", "paths", lambda t: _outputs(t, "o.wav", "."), "diagnostics"),
    ("outputs-flac-ok-mp3-not", "paths", lambda t: _outputs(t, "o.mp3"), "output"),
    ("synth-prepare-rate-zero", "block-api", lambda t: lambda: ra.Synth.from_preset("steel-bar", {"beam.elements": 4}).prepare(0, 64), "sample_rate_hz"),
    ("synth-prepare-rate-nan", "block-api", lambda t: lambda: ra.Synth.from_preset("steel-bar", {"beam.elements": 4}).prepare(float("nan"), 64), "sample_rate_hz"),
    ("synth-prepare-block-zero", "block-api", lambda t: lambda: ra.Synth.from_preset("steel-bar", {"beam.elements": 4}).prepare(48_000, 0), "max_block"),
    ("synth-prepare-block-huge", "block-api", lambda t: lambda: ra.Synth.from_preset("steel-bar", {"beam.elements": 4}).prepare(48_000, 2**40), "max_block"),
    ("synth-process-negative", "block-api", lambda t: lambda: _synth().process(-5), "n_frames"),
    ("synth-process-wrong-out", "block-api", lambda t: lambda: _synth().process(16, out=np.zeros((16, 5))), "out"),
    ("synth-strike-off-beam", "block-api", lambda t: lambda: _synth().strike(position_m=-1, impulse_ns=1e-3), "position_m"),
    ("synth-strike-nan", "block-api", lambda t: lambda: _synth().strike(position_m=0.1, impulse_ns=float("nan")), "impulse_ns"),
    ("synth-strike-1e-300", "block-api", lambda t: lambda: _synth().strike(position_m=0.1, impulse_ns=1e-300), "impulse_ns"),
    ("synth-strike-offset-negative", "block-api", lambda t: lambda: _synth().strike(position_m=0.1, impulse_ns=1e-3, offset_frames=-1), "offset_frames"),
    ("synth-strike-direction-zero", "block-api", lambda t: lambda: _synth().strike(position_m=0.1, impulse_ns=1e-3, direction=(0, 0, 0)), "direction"),
    ("synth-strike-duration-zero", "block-api", lambda t: lambda: _synth().strike(position_m=0.1, impulse_ns=1e-3, duration_s=0), "duration_s"),
]


@pytest.mark.parametrize("case", API_CASES, ids=[c[0] for c in API_CASES])
def test_api_refuses_naming_the_field(case, tmp_path):
    name, category, make, field = case
    call = make(tmp_path)
    before = _snapshot(tmp_path)
    with pytest.raises((ParameterError, PresetError)) as info:
        call()
    _ran(category)
    assert field in (getattr(info.value, "field", "") or "") + str(info.value)
    after = _snapshot(tmp_path)
    assert {k for k in after if k not in before and not k.endswith("p.wav")} == set()  # no temporary left


def test_the_rename_refuses_a_target_that_became_special(tmp_path, monkeypatch):
    """Checked again just before the rename: a FIFO planted during the write stays."""
    import reissner_audio.audio.wav_io as wav_io

    orig = sf.SoundFile.write

    def plant(self, data):
        orig(self, data)
        os.mkfifo(tmp_path / "o.wav")

    monkeypatch.setattr(sf.SoundFile, "write", plant)
    with pytest.raises(ParameterError, match="FIFO"):
        wav_io.write_wav(tmp_path / "o.wav", np.zeros(8), 48_000)
    _ran("paths")
    assert stat.S_ISFIFO(os.lstat(tmp_path / "o.wav").st_mode) and sorted(os.listdir(tmp_path)) == ["o.wav"]


def test_compare_does_not_replace_a_fifo_in_its_folder(tmp_path, capsys):
    out = tmp_path / "cmp"
    out.mkdir()
    os.mkfifo(out / "steel-bar_A1_nonlinear.wav")
    rc = cli.main(["compare", "steel-bar", "-o", str(out), "--amplitudes", "1", "--duration", "0.05", "-q", "--set", "beam.elements=4"])
    err = capsys.readouterr().err
    _ran("paths")
    assert rc == 2 and "FIFO" in err and len(err.strip().splitlines()) == 1
    assert os.listdir(out) == ["steel-bar_A1_nonlinear.wav"] and os.listdir(tmp_path) == ["cmp"]  # no staging folder left


@pytest.mark.skipif(os.geteuid() != 0, reason="creating a device node needs root")
def test_a_character_device_is_not_replaced(tmp_path, capsys):
    dev = tmp_path / "null.wav"
    os.mknod(dev, 0o600 | stat.S_IFCHR, os.makedev(1, 3))  # a /dev/null of our own
    rc = cli.main(["render", "steel-bar", "-o", str(dev), *FAST])
    err = capsys.readouterr().err
    _ran("paths")
    assert rc == 2 and "character device" in err and stat.S_ISCHR(os.lstat(dev).st_mode)


def test_an_unwritable_diagnostics_folder_is_refused_first(tmp_path, capsys, monkeypatch):
    import reissner_audio.audio._paths as paths

    locked = tmp_path / "locked"
    locked.mkdir()
    real = os.access
    monkeypatch.setattr(paths.os, "access", lambda p, m, **k: False if Path(p) == locked else real(p, m, **k))
    rc = cli.main(["render", "steel-bar", "-o", str(tmp_path / "o.wav"), "--diagnostics", str(locked / "d.csv"), *FAST])
    err = capsys.readouterr().err
    _ran("paths")
    assert rc == 2 and "diagnostics" in err and "not writable" in err and len(err.strip().splitlines()) == 1
    assert sorted(os.listdir(tmp_path)) == ["locked"]


# ---------------------------------------------------------------- fixed temporary names (item 9)
def test_a_symlink_at_the_old_temporary_names_is_never_written_through(tmp_path, capsys):
    victim = tmp_path / "victim.txt"
    victim.write_text("precious")
    shared = tmp_path / "shared"
    shared.mkdir()
    for old in (".work_precision.json.part", ".stability_map.json.part", ".o.wav.part", ".o.wav.wav.part"):
        os.symlink("../victim.txt", shared / old)
    cli._write_study(shared, "work_precision", {"x": 1}, lambda r, p: p.write_bytes(b"png") or p, None)
    _ok(["render", "steel-bar", "-o", str(shared / "o.wav"), *FAST], capsys)
    _ran("paths")
    assert victim.read_text() == "precious"
    assert (shared / "work_precision.json").read_text().strip().startswith("{")


def test_no_fixed_temporary_name_in_the_package():
    """Every ``.part``/``.partial`` temporary is a mkstemp/mkdtemp suffix, never a name."""
    bad = []
    for p in (ROOT / "reissner_audio").rglob("*.py"):
        for i, line in enumerate(p.read_text(encoding="utf-8").splitlines(), 1):
            if re.search(r"\.part(ial)?\b[\"']", line) and "suffix" not in line and "endswith(" not in line:  # a read, not a name
                bad.append(f"{p.relative_to(ROOT)}:{i}: {line.strip()}")
    _ran("paths")
    assert bad == []


# ---------------------------------------------------------------- signals and pipes (items 7, 10)
def _child(code: str, tmp: Path, **env) -> subprocess.CompletedProcess:
    e = {**os.environ, "PYTHONPATH": str(ROOT), "TMPDIR": str(tmp), **env}
    return subprocess.run([sys.executable, "-c", textwrap.dedent(code)], cwd=tmp, env=e, capture_output=True, text=True, timeout=120)


_SIGNAL_RUNS = {  # folder: (signal sent in the middle of the first sound-file write, argv, exit code)
    "render-term": ("SIGTERM", ["render", "steel-bar", "-o", "out.wav", *FAST], 143),
    "render-hup": ("SIGHUP", ["render", "steel-bar", "-o", "out.wav", *FAST], 129),
    "compare-term": ("SIGTERM", ["compare", "steel-bar", "-o", "cmp", "--amplitudes", "1", "--duration", "0.05", "-q",
                                 "--set", "beam.elements=4"], 143),  # fmt: skip
    "validate-term": ("SIGTERM", ["validate", "steel-bar", "--only", "wav", "--strictness", "1", "--set", "beam.elements=4"], 143),
}
_KILL_IN_WRITE = """
    import os, signal, sys, time
    import soundfile as sf
    from reissner_audio.cli import main as cli
    runs = {runs!r}
    orig = sf.SoundFile.write
    def write(self, data):
        orig(self, data[:10])
        os.kill(os.getpid(), getattr(signal, SIG))
        time.sleep(30)  # the handler raises first
    sf.SoundFile.write = write
    for folder, (SIG, argv, _) in runs.items():
        os.chdir(folder)
        os.environ["TMPDIR"] = os.getcwd()
        import tempfile
        tempfile.tempdir = None
        print(folder, cli.main(argv), flush=True)
        os.chdir("..")
"""


def test_sigterm_and_sighup_leave_no_temporaries(tmp_path):
    """One child runs render (SIGTERM, SIGHUP), compare and validate, each signalled in the
    middle of a sound-file write: main() returns 128 + signum and leaves nothing — no WAV,
    no ``.out.wav.*.part``, no ``.cmp.*.partial``, no ``reissner-validate-*``."""
    for folder in _SIGNAL_RUNS:
        (tmp_path / folder).mkdir()
    r = _child(_KILL_IN_WRITE.format(runs=_SIGNAL_RUNS), tmp_path)
    codes = {w[0]: w[1] for w in (line.split() for line in r.stdout.splitlines()) if len(w) == 2 and w[0] in _SIGNAL_RUNS}
    assert "Traceback" not in r.stderr, r.stderr
    for folder, (sig, _, code) in _SIGNAL_RUNS.items():
        _ran("signals")
        assert codes.get(folder) == str(code), (folder, r.stdout, r.stderr)
        assert os.listdir(tmp_path / folder) == [], folder
    assert r.stderr.count("SIGTERM, nothing written") == 3 and r.stderr.count("SIGHUP, nothing written") == 1


def test_info_into_a_closed_pipe_exits_quietly(tmp_path):
    e = {**os.environ, "PYTHONPATH": str(ROOT)}
    p = subprocess.Popen([sys.executable, "-m", "reissner_audio", "info", "steel-bar", "--json", "--set", "beam.elements=4"],
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, env=e, cwd=tmp_path)  # fmt: skip
    p.stdout.close()  # `| head -c 0`: the reader is gone before the first line
    err = p.stderr.read().decode()
    p.wait(timeout=120)
    _ran("signals")
    assert err == "" and p.returncode == 141


def test_a_broken_pipe_in_process_is_quiet(monkeypatch, capsys):
    class Gone:
        def write(self, s):
            raise BrokenPipeError(32, "Broken pipe")

        def flush(self):
            pass

    monkeypatch.setattr(sys, "stdout", Gone())
    rc = cli.main(["presets"])
    _ran("signals")
    assert rc == 141 and capsys.readouterr().err == ""


# ---------------------------------------------------------------- validate (items 8, 13)
def test_validate_needs_no_hypothesis_and_its_cases_are_seeded(monkeypatch):
    import reissner_audio.validate as V
    from reissner_audio.validate.fuzz import _FuzzCases

    monkeypatch.setitem(sys.modules, "hypothesis", None)  # `import hypothesis` fails, as on a plain install
    ctx = V.Context("steel-bar", {"beam.elements": 4}, strictness=1)
    r = V.CHECKS["fuzz"](ctx)
    _ran("validate")
    assert r.passed and r.cases == 200, r.detail

    def ops(seed):
        return repr([_FuzzCases(ctx.data, np.random.default_rng([seed, 1])).ops() for _ in range(1)] +
                    [c.ops() for c in [_FuzzCases(ctx.data, np.random.default_rng([seed, 1]))] for _ in range(30)])

    assert ops(0) == ops(0) and ops(0) != ops(1)


def test_validate_on_the_users_pinned_rod():
    """Issue 14 item 13: the FLOAT file is compared with float32-rounded data, and long
    runs the pickups cannot hear are said to be not judged — a pass, not nan."""
    import reissner_audio.validate as V

    wav = V.CHECKS["wav"](V.Context(ROD, strictness=1))
    deaf = V.CHECKS["long-runs"](V.Context(ROD, {"pickup[0].direction": [0, 1, 0]}, strictness=1))
    _ran("validate")
    _ran("validate")
    assert wav.passed, wav.detail
    assert deaf.passed and deaf.skipped == 1 and "not judged" in deaf.detail and "nan" not in deaf.figure


# ---------------------------------------------------------------- the README snippet (item 14)
def _readme_block(heading: str) -> str:
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    part = text[text.index(heading):]
    return part[part.index("```python") + len("```python"): part.index("```", part.index("```python") + 9)]


def test_the_readme_block_api_snippet_runs_and_its_strike_fires():
    code = _readme_block("Drive the beam from a script")
    live = {}
    exec(compile(code, "README block API", "exec"), live)
    silent = {}
    exec(compile(code.replace("synth.strike(", "(lambda **k: None)("), "README block API", "exec"), silent)
    _ran("block-api")
    hit = live["hit"]
    assert np.array_equal(live["out"][:hit], silent["out"][:hit])
    assert not np.array_equal(live["out"][hit:], silent["out"][hit:])
    assert np.all(np.isfinite(live["out"])) and live["out"].shape[0] == 48_000


# ---------------------------------------------------------------- the counts
def test_the_readme_counts_are_the_tables():
    """README "Reliability" states the table sizes by category; they cannot change unnoticed."""
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    sec = text[text.index("## Reliability"):]
    sec = sec[: sec.index("\n## ", 3)]
    by_cat: dict[str, int] = {}
    for c in CLI_CASES + API_CASES:
        by_cat[c[1]] = by_cat.get(c[1], 0) + 1
    stated = dict(re.findall(r"^\| `([\w-]+)` \| (\d+) \|", sec, flags=re.M))
    assert {k: int(v) for k, v in stated.items()} == by_cat
    total = re.search(r"^\| all table rows \| (\d+) \|", sec, flags=re.M)
    assert total and int(total.group(1)) == len(CLI_CASES) + len(API_CASES)
