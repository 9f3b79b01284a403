"""Batch rendering on dask.distributed: identity with serial renders, resume, a failing
job, bad specs refused before any work, CLI exit codes, the refusal without dask.

The cluster is a 2-worker LocalCluster (processes, loopback), shared by the module."""
from __future__ import annotations

import importlib.machinery
import json
import os
import sys
import types

import numpy as np
import pytest
import soundfile as sf

from reissner_audio.batch import expand_jobs, parse_spec, render_batch
from reissner_audio.batch import run as batch_run
from reissner_audio.batch.manifest import COLUMNS
from reissner_audio.cli.main import main
from reissner_audio.engine.renderer import render, render_to_wav
from reissner_audio.errors import ParameterError, ReissnerError

distributed = pytest.importorskip("dask.distributed")
psutil = pytest.importorskip("psutil")

TINY = {"render.duration_s": 0.05, "beam.elements": 8}
GRID = {"excitation[0].position_m": [0.02, 0.1], "excitation[0].impulse_ns": [1e-3, 4e-3]}


def _children() -> set[int]:
    """Child processes, but multiprocessing's resource tracker (it lives as long as this
    process and ends with it)."""
    out = set()
    for p in psutil.Process().children(recursive=True):
        try:
            if "resource_tracker" not in " ".join(p.cmdline()):
                out.add(p.pid)
        except psutil.NoSuchProcess:
            pass
    return out


@pytest.fixture(scope="module")
def client(tmp_path_factory):
    import dask

    render_to_wav("steel-bar", tmp_path_factory.mktemp("warm") / "warm.wav", TINY)  # compile here; workers load the cache
    before = _children()
    c, to_close = batch_run._start(dask, distributed, None, None, 2, 2)
    yield c
    for close in to_close:
        close()
    assert _children() <= before, "the cluster left processes behind"


def spec(**over) -> dict:
    base = {"schema": 1, "preset": "steel-bar", "set": dict(TINY), "grid": dict(GRID),
            "name": "bar_{excitation[0].position_m}_{excitation[0].impulse_ns}"}  # fmt: skip
    base.update(over)
    return base


def toml(data: dict) -> str:
    def value(v):
        if isinstance(v, str):
            return json.dumps(v)
        if isinstance(v, list):
            return "[" + ", ".join(value(x) for x in v) + "]"
        return repr(v).lower() if isinstance(v, bool) else repr(v)

    lines, tables = [], []
    for k, v in data.items():
        if isinstance(v, dict):
            tables.append(f"[{k}]\n" + "".join(f"{json.dumps(kk)} = {value(vv)}\n" for kk, vv in v.items()))
        elif isinstance(v, list) and v and isinstance(v[0], dict):
            tables += [f"[[{k}]]\n" + "".join(f"{json.dumps(kk)} = {value(vv)}\n" for kk, vv in t.items()) for t in v]
        else:
            lines.append(f"{k} = {value(v)}\n")
    return "".join(lines) + "\n".join(tables)


def read(path) -> np.ndarray:
    return sf.read(path, dtype="float64", always_2d=True)[0]


def manifest(out) -> list[dict]:
    return json.loads((out / "manifest.json").read_text())["jobs"]


def test_batch_renders_are_bit_identical_to_serial_renders(client, tmp_path, capsys):
    out = tmp_path / "lib"
    report = render_batch(parse_spec(spec()), out, client=client, progress=False)
    assert report.exit_code == 0 and report.rendered == 4 and report.workers == 2
    jobs = expand_jobs(parse_spec(spec()))
    rows = {r["job"]: r for r in manifest(out)}
    for job in jobs:
        ref = render_to_wav("steel-bar", tmp_path / "ref.wav", job.overrides)  # serial, in this process
        assert np.array_equal(read(out / job.output), read(tmp_path / "ref.wav")), job.output
        assert rows[job.id]["status"] == "ok" and rows[job.id]["peak"] == ref.peak and rows[job.id]["scheme"] == ref.scheme
    # the CLI's render with the same overrides as --set, and a FLAC batch of the same grid
    sets = [a for k, v in jobs[3].overrides for a in ("--set", f"{k}={v!r}")]
    assert main(["render", "steel-bar", "-o", str(tmp_path / "cli.wav"), "-q", *sets]) == 0
    assert np.array_equal(read(out / jobs[3].output), read(tmp_path / "cli.wav"))
    flac = render_batch(parse_spec(spec(format="flac")), tmp_path / "flac", client=client, progress=False)
    assert flac.exit_code == 0
    for job in jobs[:2]:  # FLAC: the serial render's samples as 24-bit FLAC (libsndfile rounds FLAC and WAV apart)
        got = tmp_path / "flac" / job.output.replace(".wav", ".flac")
        sf.write(tmp_path / "ref.flac", render("steel-bar", job.overrides).audio, 48000, subtype="PCM_24", format="FLAC")
        assert sf.info(got).format == "FLAC" and np.array_equal(read(got), read(tmp_path / "ref.flac"))
        assert np.abs(read(got) - read(out / job.output)).max() <= 2.0**-23
    header = (out / "manifest.csv").read_text().splitlines()[0]
    assert header == ",".join(COLUMNS)


def test_resume_renders_nothing_and_leaves_the_files_untouched(client, tmp_path):
    out = tmp_path / "lib"
    s = parse_spec(spec())
    assert render_batch(s, out, client=client, progress=False).rendered == 4
    mtimes = {p.name: p.stat().st_mtime_ns for p in out.glob("*.wav")}
    again = render_batch(s, out, client=None, progress=False)  # no cluster is needed, none is started
    assert (again.rendered, again.skipped, again.workers, again.exit_code) == (0, 4, 0, 0)
    assert {p.name: p.stat().st_mtime_ns for p in out.glob("*.wav")} == mtimes
    assert all(r["status"] == "ok" for r in manifest(out))
    # a lost file and an interrupted job (pending) are rendered again, and only they
    jobs = expand_jobs(s)
    (out / jobs[1].output).unlink()
    data = json.loads((out / "manifest.json").read_text())
    data["jobs"][2]["status"] = "pending"
    (out / "manifest.json").write_text(json.dumps(data))
    stale, foreign = out / f".{jobs[1].output}.k1ll3d.wav.part", out / ".notes.txt.part"
    stale.write_text("a worker killed while writing")
    foreign.write_text("not ours")
    third = render_batch(s, out, client=client, progress=False)
    assert not stale.exists() and foreign.exists()
    assert (third.rendered, third.skipped) == (2, 2)
    assert sorted(r["job"] for r in third.results) == sorted([jobs[1].id, jobs[2].id])
    assert (out / jobs[0].output).stat().st_mtime_ns == mtimes[jobs[0].output]


def test_a_failing_job_is_recorded_and_the_others_finish(client, tmp_path):
    grid = {"excitation[0].impulse_ns": [1e-3, 1e3, 4e-3]}  # 1000 N·s blows the scheme up
    s = parse_spec(spec(grid=grid, name="imp_{excitation[0].impulse_ns}"))
    report = render_batch(s, tmp_path, client=client, progress=False)
    assert report.exit_code == 1 and report.rendered == 2 and len(report.failed) == 1
    rows = manifest(tmp_path)
    assert [r["status"] for r in rows] == ["ok", "failed", "ok"]
    assert "InstabilityError" in rows[1]["error"] and rows[1]["peak"] is None
    assert not (tmp_path / "imp_1000.0.wav").exists()  # no file, no half-written file
    assert (tmp_path / "imp_0.001.wav").is_file() and (tmp_path / "imp_0.004.wav").is_file()
    assert not list(tmp_path.glob(".*.part"))


E = {"render.duration_s": 0.05}  # [set] without beam.elements
BAD_SPECS = [  # (what is changed, the field the error must name)
    ({"schema": 2}, "schema"),
    ({"gird": {}}, "gird"),
    ({"preset": "no-such-preset"}, "preset"),
    ({"format": "mp3"}, "format"),
    ({"grid": {"beam.elements": 8}, "set": E}, 'grid."beam.elements"'),
    ({"grid": {"beam.elements": []}, "set": E}, 'grid."beam.elements"'),
    ({"grid": {"beam.elements": [8, 16, 0]}, "set": E}, 'grid."beam.elements"[2]'),
    ({"grid": {"beam.elements": [8, "x"]}, "set": E}, 'grid."beam.elements"[1]'),
    ({"grid": {"beam.lenght_m": [0.3]}}, 'grid."beam.lenght_m"[0]'),
    ({"grid": {"render.duration_s": [0.1]}}, 'grid."render.duration_s"'),
    ({"set": {"render.duration_s": -1.0, "beam.elements": 8}}, 'set."render.duration_s"'),
    ({"set": {"render.duration_s": float("nan")}}, 'set."render.duration_s"'),
    ({"set": {"beam..x": 1}}, 'set."beam..x"'),
    ({"job": [{"excitation[5].impulse_ns": 1.0}]}, 'job[0]."excitation[5].impulse_ns"'),
    ({"job": [{"excitation[0].position_m": 0.02, "excitation[0].impulse_ns": 1e-3}]}, "job[0]"),
    ({"name": "{no.such.key}"}, "name"),
    ({"name": "../up"}, "name"),
    ({"notes": [60, 128], "velocities": [100]}, "notes[1]"),
    ({"format": "flac", "set": {**TINY, "render.normalize": "none"}}, "format"),
    ({"grid": {f"excitation[0].{k}": [float(x) for x in np.linspace(1e-3, 2e-3, 50)] for k in ("impulse_ns", "position_m", "duration_s")}}, "grid"),
]  # fmt: skip


@pytest.mark.parametrize("change, field", BAD_SPECS, ids=[f for _, f in BAD_SPECS])
def test_bad_specs_are_refused_naming_the_field_before_any_work(change, field, tmp_path, monkeypatch):
    monkeypatch.setattr(batch_run, "_start", lambda *a: pytest.fail("a cluster was started"))
    path = tmp_path / "spec.toml"
    path.write_text(toml(spec(**change)))
    with pytest.raises(ParameterError) as info:
        render_batch(path, tmp_path / "out", progress=False)
    message = str(info.value)
    assert info.value.field == field or message.startswith(field + " "), message
    assert "\n" not in message
    if "notes" in change:
        assert "from 0 to 127" in message
    assert not (tmp_path / "out").exists()


def test_bad_input_outside_the_spec_is_refused(tmp_path):
    (tmp_path / "file").write_text("")
    with pytest.raises(ParameterError, match="out_dir"):
        render_batch(parse_spec(spec()), tmp_path / "file", progress=False)
    with pytest.raises(ParameterError, match="out_dir"):
        render_batch(parse_spec(spec()), tmp_path / "file" / "below", progress=False)
    with pytest.raises(ParameterError, match="workers"):
        render_batch(parse_spec(spec()), tmp_path / "o", workers=0, progress=False)
    (tmp_path / "bad.toml").write_text("schema = 1\npreset = ")
    with pytest.raises(ParameterError, match="^spec .*valid TOML"):
        render_batch(tmp_path / "bad.toml", tmp_path / "o", progress=False)


def test_cli_exit_codes(client, tmp_path, capsys):
    good, failing, bad = tmp_path / "good.toml", tmp_path / "failing.toml", tmp_path / "bad.toml"
    good.write_text(toml(spec(grid={"excitation[0].impulse_ns": [1e-3, 2e-3]})))
    failing.write_text(toml(spec(grid={"excitation[0].impulse_ns": [1e-3, 1e3]})))
    bad.write_text(toml(spec(grid={"beam.elements": [8, 0]}, set={"render.duration_s": 0.05})))
    address = ["--scheduler", client.scheduler.address, "--no-progress"]
    assert main(["batch", str(failing), "-o", str(tmp_path / "f"), *address]) == 1
    err = capsys.readouterr().err
    assert "failed bar_0.02_1000.0.wav: InstabilityError" in err
    assert main(["batch", str(bad), "-o", str(tmp_path / "b"), *address]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith('reissner-audio: error: grid."beam.elements"[1] = 0') and "\n" not in err
    assert not (tmp_path / "b").exists()
    assert main(["batch", str(good), "-o", str(tmp_path / "g"), "--workers", "0"]) == 2
    assert main(["batch", str(good), "-o", str(tmp_path / "g"), "--scheduler", "nonsense"]) == 2
    assert "scheduler = 'nonsense'" in capsys.readouterr().err and not (tmp_path / "g").exists()
    assert main(["batch", str(good), "-o", str(tmp_path / "g"), "--workers", "2", *address]) == 2
    capsys.readouterr()
    assert main(["batch", str(good), "-o", str(tmp_path / "g"), *address]) == 0
    assert "2 jobs, 2 rendered" in capsys.readouterr().out
    # resumed: nothing to do, and no cluster is started (the default would be a LocalCluster)
    assert main(["batch", str(good), "-o", str(tmp_path / "g"), "--no-progress"]) == 0
    assert "0 rendered, 2 already done" in capsys.readouterr().out


def test_without_dask_the_batch_is_refused_in_one_line(tmp_path, monkeypatch, capsys):
    for name in ("dask", "dask.distributed", "distributed"):
        monkeypatch.setitem(sys.modules, name, None)  # import fails
    with pytest.raises(ReissnerError, match=r"needs dask.distributed.*pip install 'reissner_audio\[batch\]'"):
        render_batch(parse_spec(spec()), tmp_path / "out", progress=False)
    (tmp_path / "s.toml").write_text(toml(spec()))
    assert main(["batch", str(tmp_path / "s.toml"), "-o", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err.strip()
    assert "dask.distributed" in err and "\n" not in err
    assert not (tmp_path / "out").exists()


def test_jobs_are_ordered_and_their_ids_and_names_stable():
    jobs = expand_jobs(parse_spec(spec()))
    assert [j.output for j in jobs] == ["bar_0.02_0.001.wav", "bar_0.02_0.004.wav", "bar_0.1_0.001.wav", "bar_0.1_0.004.wav"]
    swapped = expand_jobs(parse_spec(spec(grid=dict(reversed(list(GRID.items()))))))
    assert {j.id for j in swapped} == {j.id for j in jobs}  # an id is what is rendered, not where
    assert [j.id for j in expand_jobs(parse_spec(spec()))] == [j.id for j in jobs]
    other = expand_jobs(parse_spec(spec(set={**TINY, "render.highpass_hz": 20.0})))
    assert not {j.id for j in other} & {j.id for j in jobs}
    # names: unsafe characters replaced, never hidden, unique also without case
    names = expand_jobs(parse_spec(spec(grid={"description": ["Bar A/../x", "bar a/../x", ".hidden"]}, name="{description}")))
    assert [j.output for j in names] == ["Bar_A_.._x.wav", f"bar_a_.._x_{names[1].id}.wav", "hidden.wav"]
    # a placeholder that a job does not override reads the preset's value
    explicit = expand_jobs(parse_spec(spec(grid={}, job=[{"beam.elements": 6}], name="{beam.elements}_{beam.length_m}")))
    assert [j.output for j in explicit] == ["6_0.5.wav"]


def test_note_jobs_are_jobs_of_another_kind_with_the_instrument(tmp_path, monkeypatch):
    """With an Instrument (a stand-in with the API of the Instrument issue), notes ×
    velocities × grid expand to note jobs, and a worker renders one into its file."""

    class Instrument:
        @classmethod
        def from_preset(cls, preset, overrides=None, voices=8, threads=None):
            return cls()

        def prepare(self, fs, max_block):
            self.fs, self.t = fs, 0

        def note_on(self, note, velocity, offset_frames=0):
            self.f, self.a = 440.0 * 2 ** ((note - 69) / 12), velocity / 127

        n_channels = 1

        def process(self, n, out=None):
            t = (self.t + np.arange(n)) / self.fs
            self.t += n
            y = self.a * np.sin(2 * np.pi * self.f * t)[:, None]
            if out is not None:
                out[:n] = y
            return y

    fake = types.ModuleType("reissner_audio.engine.instrument")
    fake.Instrument = Instrument
    fake.__spec__ = importlib.machinery.ModuleSpec(fake.__name__, None)
    monkeypatch.setitem(sys.modules, fake.__name__, fake)
    s = parse_spec(spec(notes=[60, 69], velocities=[40, 100], grid={"excitation[0].position_m": [0.02, 0.1]},
                        name="n{note}_v{velocity}_{excitation[0].position_m}"))  # fmt: skip
    jobs = expand_jobs(s)
    assert len(jobs) == 8 and {j.kind for j in jobs} == {"note"}
    assert jobs[1].output == "n60_v100_0.02.wav" and jobs[2].output == "n69_v40_0.02.wav"
    res = batch_run.run_job(jobs[3].task(s.preset, tmp_path, "wav"))
    assert res["status"] == "ok", res["error"]
    x = read(tmp_path / jobs[3].output)[:, 0]
    assert x.shape == (2400,) and np.abs(x).max() == pytest.approx(10 ** (-1 / 20), abs=1e-6)  # −1 dBFS
    zero_crossings = np.count_nonzero(np.diff(np.signbit(x)))
    assert zero_crossings == pytest.approx(2 * 440 * 0.05, abs=2)  # note 69 = A4


def test_command_line_set_overrides_every_job_and_is_checked():
    from reissner_audio.batch import with_set

    s = parse_spec(spec(job=[{"render.duration_s": 0.3, "beam.elements": 6}]))
    jobs = expand_jobs(with_set(s, {"render.duration_s": 0.02}))
    assert [j.overrides_dict()["render.duration_s"] for j in jobs] == [0.02] * 5  # over [set] and [[job]]
    assert jobs[4].overrides_dict()["beam.elements"] == 6
    with pytest.raises(ParameterError, match=r'^--set = .*not a \[grid\] axis'):
        with_set(s, {"excitation[0].impulse_ns": 1e-3})
    with pytest.raises(ParameterError, match=r"^--set render.duration_s = -1"):
        expand_jobs(with_set(s, {"render.duration_s": -1.0}))


def test_the_readme_sample_library_is_the_shipped_example():
    import re
    import tomllib
    from pathlib import Path

    from reissner_audio.batch import load_spec

    root = Path(__file__).resolve().parents[1]
    section = (root / "README.md").read_text().split("## Many renders: batch", 1)[1].split("\n## ", 1)[0]
    block = re.search(r"```toml\n(.*?)```", section, re.S).group(1)
    example = root / "examples" / "glockenspiel_library.toml"
    assert tomllib.loads(block) == tomllib.loads(example.read_text())
    jobs = expand_jobs(load_spec(example))
    assert len(jobs) == 12 and jobs[0].output == "glock_x0.045_v0.3.flac"


def test_sigterm_shuts_our_own_cluster_down_and_keeps_the_manifest(tmp_path, monkeypatch):
    """SIGTERM (as Ctrl-C) while the jobs run: KeyboardInterrupt, the LocalCluster that
    render_batch started is shut down, no process is left, the manifest is there."""
    import signal
    import time

    def collect(*args):
        os.kill(os.getpid(), signal.SIGTERM)
        time.sleep(30)  # interrupted by the handler at once
        pytest.fail("SIGTERM did not interrupt the batch")

    monkeypatch.setattr(batch_run, "_collect", collect)
    before = _children()
    handlers = signal.getsignal(signal.SIGTERM), signal.getsignal(signal.SIGINT)
    with pytest.raises(KeyboardInterrupt):
        render_batch(parse_spec(spec()), tmp_path / "out", workers=1, progress=False)
    assert _children() <= before
    assert [r["status"] for r in manifest(tmp_path / "out")] == ["pending"] * 4
    assert (signal.getsignal(signal.SIGTERM), signal.getsignal(signal.SIGINT)) == handlers  # both restored


def test_a_note_job_is_the_real_instruments_note_block_by_block():
    """A note job with the real Instrument: its audio is the note rendered in one call
    (not the last block repeated: process() without out= is a view of one buffer)."""
    from reissner_audio.batch.run import _render_note
    from reissner_audio.engine.instrument import Instrument

    over = {"beam.elements": 8, "render.duration_s": 0.05}
    audio, fs, _, scheme, _ = _render_note({"preset": "glockenspiel-bar", "overrides": over, "note": 81, "velocity": 100})
    inst = Instrument.from_preset("glockenspiel-bar", dict(over), voices=1)
    inst.prepare(fs, 1024)
    inst.note_on(81, 100)
    whole = inst.process(audio.shape[0]).copy()
    assert scheme == "instrument" and np.abs(whole).max() > 0
    # the same samples up to the peak normalisation's rounding (each side scaled once more here)
    np.testing.assert_allclose(audio / np.abs(audio).max(), whole / np.abs(whole).max(), rtol=0, atol=1e-12)
