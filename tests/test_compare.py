"""The nonlinear-against-linear workflow (``reissner_audio.studies.compare`` and the ``compare``
command) on a small scene: what it writes, the numbers it returns, and that bad input
or a failure writes nothing."""
from __future__ import annotations

import json
import math
import os

import numpy as np
import pytest

from reissner_audio.cli import main as cli
from reissner_audio.studies.analysis import difference_db
from reissner_audio.audio.wav_io import read_wav
from reissner_audio.studies.compare import check_amplitudes, compare, render_pair, strength_overrides
from reissner_audio.errors import InstabilityError, ParameterError
from reissner_audio.presets.loader import load_preset

SMALL = {"beam.elements": 8}
DURATION = 0.1
AMPLITUDES = (1e-3, 1.0, 30.0)  # × 2 mN·s: linear, slightly, clearly nonlinear


def leftovers(folder) -> list[str]:
    """Staging folders or part files left next to an output."""
    return [p.name for p in folder.iterdir() if p.name.endswith(".partial") or p.name.endswith(".part")]


@pytest.fixture(scope="module")
def result(tmp_path_factory):
    """One comparison into an existing folder that already holds a file of its own."""
    out = tmp_path_factory.mktemp("compare")
    (out / "keep.txt").write_text("not ours")
    calls = []
    res = compare("steel-bar", AMPLITUDES, out, SMALL, duration_s=DURATION, progress=lambda d, t: calls.append((d, t)))
    return res, out, calls


def test_compare_writes_the_wav_pairs_figures_and_summary(result):
    res, out, _ = result
    assert (out / "keep.txt").read_text() == "not ours"  # moved in beside it
    names = sorted(p.name for p in out.iterdir())
    for a in ("0.001", "1", "30"):
        assert f"steel-bar_A{a}_nonlinear.wav" in names and f"steel-bar_A{a}_linear.wav" in names
    for fig in ("spectrograms", "glide", "extra_partials", "backbone", "energy"):
        assert res.figures[fig] == out / f"steel-bar_{fig}.png"
        assert res.figures[fig].read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "index.html" in names and res.page == out / "index.html"
    assert len(names) == 6 + 5 + 1 + 1 + 1  # WAVs, figures, summary, index.html, keep.txt
    assert not leftovers(out) and not leftovers(out.parent)
    summary = json.loads(res.summary.read_text())
    assert [r["amplitude"] for r in summary["rows"]] == list(AMPLITUDES)
    assert summary["oversample"] == res.oversample == load_preset("steel-bar", SMALL).oversampling()[0]
    # the bar moves in a plane: the 3D scheme restricted to it, the same signal (Synth docstring)
    assert summary["scheme_linear"] == "modal-leapfrog" and summary["scheme_nonlinear"] == "lgvi-planar"


def test_each_wav_pair_shares_one_gain(result):
    res, _, _ = result
    for r in res.rows:
        nl, fs = read_wav(r.wav_nonlinear)
        lin, fs2 = read_wav(r.wav_linear)
        assert fs == fs2 == 48000 and nl.shape == lin.shape == (int(DURATION * 48000), 2)
        louder = max(np.abs(nl).max(), np.abs(lin).max())
        assert louder == pytest.approx(10 ** (-1 / 20), abs=1e-5)  # the louder one at −1 dBFS
        assert np.abs(lin).max() / np.abs(nl).max() == pytest.approx(r.peak_linear / r.peak_nonlinear, rel=1e-4)
        assert r.gain == pytest.approx(10 ** (-1 / 20) / max(r.peak_linear, r.peak_nonlinear))


def test_the_models_agree_at_tiny_amplitude_and_part_as_it_grows(result):
    res, _, _ = result
    d = [r.difference_db for r in res.rows]
    assert d[0] < -60.0  # 2 µN·s: the same sound to round-off (about −180 dB)
    assert d[0] < d[1] < d[2]  # difference ∝ A²: about 60 dB per factor 30 in A
    assert d[2] - d[1] == pytest.approx(20 * math.log10(30.0) * 2, abs=6.0)
    for r in res.rows:
        assert math.isfinite(r.shift_cents) and abs(r.shift_cents) < 5.0  # a stiff steel bar: cents
        assert r.f_linear_hz == pytest.approx(res.fundamental_model_hz, rel=2e-3)
        assert r.energy_final_linear_j > 0 and r.energy_final_nonlinear_j > 0
        assert r.wall_time_nonlinear_s > 0 and r.wall_time_linear_s > 0
    assert res.rows[0].extra_level_db == -math.inf and not res.rows[0].extra_partials_hz
    assert res.rows[-1].extra_level_db > -90.0 and res.rows[-1].extra_partials_hz  # combination tones
    assert res.shift_cents == {r.amplitude: r.shift_cents for r in res.rows}
    assert res.difference_db[1.0] == res.rows[1].difference_db


def test_progress_runs_once_over_all_renders(result):
    _, _, calls = result
    total = calls[-1][1]
    assert total == 2 * len(AMPLITUDES) * int(DURATION * 48000)
    done = [d for d, _ in calls]
    assert done == sorted(done) and done[-1] == total


def test_render_pair_is_the_same_beam_at_the_same_step():
    pair = render_pair("steel-bar", 1e-3, SMALL, duration_s=0.02)
    assert pair.scene_linear.render.scheme == "modal-leapfrog" and pair.scene_linear.render.model == "linear"
    assert pair.linear.oversample == pair.nonlinear.oversample and pair.linear.dt_s == pair.nonlinear.dt_s
    assert pair.nonlinear.normalize == pair.linear.normalize == "none"
    assert pair.scene_nonlinear.excitations[0].impulse_ns == pytest.approx(2e-6)
    assert difference_db(pair.nonlinear.audio, pair.linear.audio) < -100.0


def test_a_nonlinear_schemes_options_stay_with_it_and_not_with_the_linear_model():
    over = {**SMALL, "render.scheme": "intrinsic", "render.scheme_options.midpoint_iters": 2}
    pair = render_pair("steel-bar", 1e-3, over, duration_s=0.01)
    assert pair.scene_nonlinear.render.scheme_options == (("midpoint_iters", 2),)
    assert pair.scene_linear.render.scheme_options == () and pair.scene_linear.render.scheme == "modal-leapfrog"


def test_strength_overrides_scale_every_kind():
    scene = load_preset("whirling-rod")  # two strikes
    assert strength_overrides(scene, 2.0) == {"excitation[0].impulse_ns": 0.3, "excitation[1].impulse_ns": 0.16}
    assert strength_overrides(load_preset("chime-tube"), 0.5) == {"excitation[0].speed_m_s": 1.0}
    assert strength_overrides(load_preset("ruler-twang"), 3.0) == {"excitation[0].displacement_m": pytest.approx(0.03)}


@pytest.mark.parametrize("bad", [[], [-1.0], [0.0], [math.nan], [1.0, math.inf], [1.0, 1.0], "1 2", [True], None])
def test_bad_amplitudes_are_refused_before_anything_is_written(tmp_path, bad):
    out = tmp_path / "out"
    if bad is None:  # None means the defaults: fine; check the validator instead
        with pytest.raises(ParameterError) as err:
            check_amplitudes(bad)
    else:
        with pytest.raises(ParameterError) as err:
            compare("steel-bar", bad, out, SMALL, duration_s=DURATION)
    assert err.value.field == "--amplitudes"
    assert not out.exists() and list(tmp_path.iterdir()) == []


def test_an_unwritable_output_is_refused(tmp_path):
    afile = tmp_path / "a-file"
    afile.write_text("x")
    for out in (afile, afile / "inside", tmp_path / "missing" / "out"):
        with pytest.raises(ParameterError) as err:
            compare("steel-bar", [1.0], out, SMALL, duration_s=DURATION)
        assert err.value.field == "output"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a-file"]


@pytest.mark.skipif(os.geteuid() == 0, reason="root may write anywhere")
def test_a_read_only_folder_is_refused(tmp_path):
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o555)
    try:
        with pytest.raises(ParameterError) as err:
            compare("steel-bar", [1.0], ro / "out", SMALL, duration_s=DURATION)
        assert err.value.field == "output"
    finally:
        ro.chmod(0o755)


def test_a_failed_render_leaves_nothing(tmp_path, monkeypatch):
    """The third render blows up: no WAV, no figure, no staging folder is left, and an
    existing output folder keeps exactly what it had."""
    import reissner_audio.studies.compare as cmp

    real = cmp.render
    count = {"n": 0}

    def flaky(*args, **kwargs):
        count["n"] += 1
        if count["n"] == 3:
            raise InstabilityError(10, 1e-5, 3, "lgvi")
        return real(*args, **kwargs)

    monkeypatch.setattr(cmp, "render", flaky)
    new = tmp_path / "new"
    with pytest.raises(InstabilityError):
        compare("steel-bar", [1.0, 2.0], new, SMALL, duration_s=0.02)
    assert not new.exists() and list(tmp_path.iterdir()) == []
    old = tmp_path / "old"
    old.mkdir()
    (old / "steel-bar_A1_nonlinear.wav").write_bytes(b"previous")
    count["n"] = 0
    with pytest.raises(InstabilityError):
        compare("steel-bar", [1.0, 2.0], old, SMALL, duration_s=0.02)
    assert [p.name for p in tmp_path.iterdir()] == ["old"]
    assert [p.name for p in old.iterdir()] == ["steel-bar_A1_nonlinear.wav"]
    assert (old / "steel-bar_A1_nonlinear.wav").read_bytes() == b"previous"


def test_bad_preset_input_is_refused_before_rendering(tmp_path):
    with pytest.raises(ParameterError) as err:  # a hammer thrown at 100 × 2 m/s is over the limit
        compare("chime-tube", [1.0, 600.0], tmp_path / "out", duration_s=0.01)
    assert err.value.field == "excitation[0].speed_m_s"
    with pytest.raises(ParameterError):
        compare("steel-bar", [1.0], tmp_path / "out", SMALL, duration_s=-1.0)
    assert list(tmp_path.iterdir()) == []


# ----------------------------------------------------------------------------- CLI
@pytest.mark.parametrize(
    "extra",
    [["--amplitudes"], ["--amplitudes", "1", "-2"], ["--amplitudes", "nan"], ["--amplitudes", "one"],
     ["--duration", "soon"], ["--duration", "0"], ["--set", "beam.lenght_m=1"]],
)
def test_cli_compare_bad_input_exits_2_with_one_line(tmp_path, capsys, extra):
    out = tmp_path / "out"
    code = cli.main(["compare", "steel-bar", "-o", str(out), *extra])
    err = capsys.readouterr().err
    assert code == 2
    assert err.startswith("reissner-audio: error: ") and err.count("\n") == 1
    assert not out.exists()


def test_cli_compare_unwritable_output_exits_2(tmp_path, capsys):
    afile = tmp_path / "f"
    afile.write_text("x")
    code = cli.main(["compare", "steel-bar", "-o", str(afile / "out"), "--amplitudes", "1"])
    err = capsys.readouterr().err
    assert code == 2 and "output" in err and err.count("\n") == 1


def test_cli_compare_writes_and_reports(tmp_path, capsys):
    out = tmp_path / "cmp"
    code = cli.main(["compare", "steel-bar", "-o", str(out), "--amplitudes", "1", "--set", "beam.elements=8",
                     "--duration", "0.05", "-q"])
    assert code == 0 and capsys.readouterr().out == ""
    assert len(list(out.glob("*.wav"))) == 2 and len(list(out.glob("*.png"))) == 5
