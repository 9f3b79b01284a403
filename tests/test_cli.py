"""The command line: renders, listings, info, and one clear line for every bad input
with no file written."""
from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest
import soundfile as sf

from reissner_audio.cli.main import main

FAST = ["--set", "beam.elements=6", "--set", "render.duration_s=0.02"]


def run(argv, capsys):
    code = main(argv)
    out = capsys.readouterr()
    return code, out.out, out.err


def test_render_writes_a_normalised_wav_and_diagnostics(tmp_path, capsys):
    wav, csv = tmp_path / "bar.wav", tmp_path / "bar.csv"
    code, out, err = run(["render", "steel-bar", "-o", str(wav), "--diagnostics", str(csv), *FAST,
                          "--set", "render.tail=cut"], capsys)  # exactly duration_s (the default tail decays on)
    assert code == 0, err
    x, fs = sf.read(wav)
    assert fs == 48000 and x.shape == (960, 2)
    assert 20 * np.log10(np.abs(x).max()) == pytest.approx(-1.0, abs=1e-3)
    assert "gain" in out
    header = csv.read_text().splitlines()[0].split(",")
    assert header == ["time_s", "energy_j", "angular_momentum_x", "angular_momentum_y", "angular_momentum_z",
                      "linear_momentum_x", "linear_momentum_y", "linear_momentum_z"]  # fmt: skip
    data = np.loadtxt(csv, delimiter=",", skiprows=1)
    assert data[-1, 1] > 0 and np.isclose(data[-1, 0], 0.02, atol=2e-3)


def test_normalize_none_keeps_physical_units_in_a_float_wav(tmp_path, capsys):
    wav = tmp_path / "phys.wav"
    code, out, err = run(["render", "steel-bar", "-o", str(wav), *FAST, "--set", "render.normalize=none"], capsys)
    assert code == 0, err
    info = sf.info(wav)
    assert info.subtype == "FLOAT"
    x, _ = sf.read(wav)
    assert 1e-4 < np.abs(x).max() < 10  # m/s of a struck bar, not full scale


def test_presets_lists_every_shipped_preset(capsys):
    code, out, _ = run(["presets"], capsys)
    assert code == 0
    names = [line.split()[0] for line in out.strip().splitlines()]
    for name in ("steel-bar", "chime-tube", "glockenspiel-bar", "ruler-twang", "pinned-strip", "steel-string", "whirling-rod"):
        assert name in names


def test_info_json_gives_the_derived_figures(capsys):
    code, out, _ = run(["info", "steel-bar", "--json"], capsys)
    assert code == 0
    info = json.loads(out)
    # two steps per sample on the planar step-filtered scheme, free of the explicit limit
    # (docs/theory.md §15.9; K = 2: at one step its stiff modes fold below 20 kHz, §15.12;
    # before: lgvi-planar at ω_max Δt ≤ 1.6)
    assert info["runs_on"] == "lgvi-planar-filtered" and info["oversample"] == 2 and info["stability_limit_s"] is None
    assert abs(info["linear_partials_hz"]["bending (y)"][0] - 179.5) < 1.0
    code, out, _ = run(["info", "steel-bar"], capsys)
    assert code == 0 and "omega_max" in out


@pytest.mark.parametrize(
    "args, field",
    [
        (["--set", "beam.lenght_m=0.5"], "length_m"),  # did-you-mean
        (["--set", "beam.length_m=abc"], "beam.length_m"),
        (["--set", "beam.length_m=-1"], "beam.length_m"),
        (["--set", "excitation[0].position_m=0.9"], "excitation[0].position_m"),
        (["--set", "pickup[0].position_m=2.0"], "pickup[0].position_m"),
        (["--set", "excitation[0].direction=[0,0,0]"], "excitation[0].direction"),
        (["--set", "render.oversample=1"], "render.oversample"),
        (["--set", "render.duration_s=0"], "render.duration_s"),
        (["--set", "beam.material.poisson=0.7"], "beam.material.poisson"),
        (["--set", "render.model=quadratic"], "render.model"),
    ],
)
def test_bad_input_is_one_line_naming_the_field_and_writes_nothing(tmp_path, capsys, args, field):
    wav = tmp_path / "x.wav"
    code, out, err = run(["render", "steel-bar", "-o", str(wav), *FAST, *args], capsys)
    assert code == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1 and field in lines[0] and "Traceback" not in err
    assert not wav.exists() and list(tmp_path.iterdir()) == []


def test_missing_preset_and_missing_output_folder(tmp_path, capsys):
    code, _, err = run(["render", "steel-barr", "-o", str(tmp_path / "x.wav")], capsys)
    assert code == 2 and "steel-bar" in err  # did you mean
    code, _, err = run(["render", "steel-bar", "-o", str(tmp_path / "no" / "x.wav"), *FAST], capsys)
    assert code == 2 and "output" in err


def test_blow_up_during_a_render_exits_3_and_writes_no_file(tmp_path, capsys, monkeypatch):
    """A scheme driven past its stability limit (the check disabled) blows up: the
    InstabilityError reaches the user as one line, and no WAV is left."""
    from reissner_audio.schemes.lgvi import LieGroupScheme

    real = LieGroupScheme.__init__

    def unchecked(self, beam, dt_s, n_iter=8, check_stability=True):
        real(self, beam, 3.0 * dt_s, n_iter, check_stability=False)  # 3× the auto step: unstable

    monkeypatch.setattr(LieGroupScheme, "__init__", unchecked)
    wav = tmp_path / "x.wav"
    # the 3D scheme pinned: a planar scene would otherwise render with lgvi-planar
    code, _, err = run(["render", "steel-bar", "-o", str(wav), *FAST, "--set", "render.scheme=lgvi"], capsys)
    assert code == 3 and "unstable" in err and "step" in err and "node" in err
    assert not wav.exists() and list(tmp_path.iterdir()) == []


def test_entry_point_runs(tmp_path):
    r = subprocess.run([sys.executable, "-m", "reissner_audio.cli.main", "presets"], capture_output=True, text=True)
    assert r.returncode == 0 and "steel-bar" in r.stdout
    r = subprocess.run([sys.executable, "-m", "reissner_audio.cli.main", "render", "nope", "-o", str(tmp_path / "a.wav")],
                       capture_output=True, text=True)  # fmt: skip
    assert r.returncode == 2 and "Traceback" not in r.stderr


def test_bench_prints_realtime_factor_and_block_percentiles(capsys):
    code, out, err = run(["bench", "steel-bar", "--seconds", "0.01", "--set", "beam.elements=6"], capsys)
    assert code == 0, err
    row = [line for line in out.splitlines() if line.startswith("steel-bar")][0].split()
    rtf, p50, p99, budget = map(float, row[3:7])
    assert rtf > 0 and 0 < p50 <= p99 and budget == pytest.approx(64 / 48, rel=1e-3)


def test_version_is_single_sourced_and_printed(capsys):
    import tomllib
    from pathlib import Path

    import reissner_audio

    root = Path(__file__).resolve().parent.parent
    project = tomllib.loads((root / "pyproject.toml").read_text())
    assert "version" not in project["project"] and "version" in project["project"]["dynamic"]
    assert project["tool"]["setuptools"]["dynamic"]["version"] == {"attr": "reissner_audio._version.__version__"}
    with pytest.raises(SystemExit) as exit_:
        main(["--version"])
    assert exit_.value.code == 0
    assert capsys.readouterr().out.strip() == f"reissner-audio {reissner_audio.__version__}"
    out = subprocess.run([sys.executable, "-m", "reissner_audio", "--version"], capture_output=True, text=True,
                         cwd=root, check=True).stdout  # fmt: skip
    assert out.strip() == f"reissner-audio {reissner_audio.__version__}"
    assert reissner_audio.__version__.count(".") >= 2


def test_bench_studies_take_the_grid_they_are_asked_for(capsys):
    from reissner_audio.cli.main import build_parser

    args = build_parser().parse_args(["bench", "pinned-strip", "--work-precision", "--elements", "8", "16", "64",
                                      "--oversample", "1", "2", "--omega-dt", "1", "3", "--strengths", "0.1"])  # fmt: skip
    assert (args.elements, args.oversample, args.omega_dt, args.strengths) == ([8, 16, 64], [1.0, 2.0], [1.0, 3.0], [0.1])
    assert main(["bench", "pinned-strip", "--work-precision", "--elements", "1"]) == 2
    err = capsys.readouterr().err
    assert "elements" in err and "Traceback" not in err
