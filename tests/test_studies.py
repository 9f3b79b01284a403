"""The studies: the stability map marks what the theory and the nonlinear physics say,
the work–precision errors converge at second order, bad arguments name their field."""
from __future__ import annotations

import json
import math

import pytest

from reissner_audio.cli.main import main
from reissner_audio.errors import ParameterError
from reissner_audio.presets.loader import load_preset
from reissner_audio.studies import stability_map, work_precision

PRESET = "pinned-strip"
TINY = {"beam.elements": 4}


def jury_limit(preset: str, overrides: dict) -> float:
    """ω_max Δt at the explicit limit with losses, from the Jury condition
    ω²Δt² + 2cΔt < 4, c = α + η ω² (written here, not taken from linear.py)."""
    from reissner_audio import linear_model

    beam = load_preset(preset, overrides).beam
    w = linear_model(beam).omega_max
    alpha, eta = beam.loss_coefficients
    c = alpha + eta * w * w
    dt = (-2 * c + math.sqrt(4 * c * c + 16 * w * w)) / (2 * w * w)  # root of w²x² + 2cx − 4
    return w * dt


def test_explicit_cell_fails_just_above_its_damped_limit_and_not_just_below():
    lim = jury_limit(PRESET, TINY)
    assert 1.0 < lim < 2.0  # losses lower the lossless limit 2
    m = stability_map(PRESET, "lgvi", omega_dt=(0.98 * lim, 1.02 * lim, 1.1 * 2.0), strengths=(1e-3,),
                      overrides=TINY, duration_s=0.03)  # fmt: skip
    below, above, beyond = m.cells[0]
    assert below.status == "stable", below
    assert above.status == "failed" and above.message.startswith("refused")
    assert beyond.status == "failed" and beyond.forced.startswith("unstable")  # forced: it really blows up
    assert m.limit_omega_dt == pytest.approx(lim, rel=1e-9)


def test_modal_is_inaccurate_where_the_nonlinear_pitch_shift_exceeds_the_tolerance():
    from reissner_audio import linear_model

    tol = 10.0
    m = stability_map(PRESET, "modal", omega_dt=(4.0,), strengths=(1e-3, 0.3), tolerance_cents=tol,
                      overrides=TINY, duration_s=0.1, n_partials=1)  # fmt: skip
    f_lin = linear_model(load_preset(PRESET, TINY).beam).modes_of("bend2")[0]
    shift_small = 1200 * math.log2(m.reference_partials_hz[0][0] / f_lin)
    shift_large = 1200 * math.log2(m.reference_partials_hz[1][0] / f_lin)
    assert abs(shift_small) < tol < shift_large  # the nonlinear reference hardens (pinned ends hold it axially)
    assert m.cells[0][0].status == "stable"
    assert m.cells[1][0].status == "inaccurate"
    assert m.cells[1][0].error_cents > tol  # (the nearest peak may be a pickup-rotation harmonic of the linear render)
    # the intrinsic scheme takes the same long step and stays stable
    mi = stability_map(PRESET, "intrinsic", omega_dt=(4.0,), strengths=(1e-3,), overrides=TINY, duration_s=0.1)
    assert mi.cells[0][0].status == "stable"


def test_the_intrinsic_schemes_large_step_large_amplitude_failure_and_its_cure():
    """At ω_max Δt = 16 and 0.3× the preset's strike the default intrinsic scheme
    ((2,2) Padé, one midpoint iteration) drifts far off its step-converged reference;
    the L-stable (2,3) map with two midpoint iterations stays within tolerance (and at
    small amplitude both are fine: it is the nonlinear coupling, not the linear map)."""
    over = {"beam.elements": 8}
    args = dict(omega_dt=(16.0,), strengths=(1e-3, 0.3), overrides=over, duration_s=0.2)
    default = stability_map(PRESET, "intrinsic", **args)
    robust = stability_map(PRESET, "intrinsic", scheme_options={"time_map": "pade23", "midpoint_iters": 2}, **args)
    assert [c.status for c in default.cells[0]] == ["stable"] == [c.status for c in robust.cells[0]]
    assert default.cells[1][0].status == "inaccurate" and default.cells[1][0].error_cents > 3 * default.tolerance_cents
    assert robust.cells[1][0].status == "stable", robust.cells[1][0]
    assert robust.scheme_options == (("midpoint_iters", 2), ("time_map", "pade23"))
    assert robust.label == "intrinsic (midpoint_iters=2, time_map=pade23)"


@pytest.mark.parametrize("lumping", ["point", "segment"])
def test_work_precision_converges_at_second_order(lumping):
    """Point lumping (docs/theory.md §3): about 4 per doubling; segment lumping converges
    faster (its leading h² term cancelled), at least 4 per doubling."""
    r = work_precision(PRESET, schemes=("modal",), elements=(4, 8, 16), oversample=(1,), band_hz=300.0,
                       reference={"elements": 64, "check_elements": 32}, duration_s=0.2, n_partials=2,
                       overrides={"beam.inertia_lumping": lumping})  # fmt: skip
    rows = r.rows_of("modal")
    err = [x.max_cents for x in rows]
    assert err[0] > err[1] > err[2]
    for a, b in zip(err, err[1:]):
        if lumping == "point":
            assert 2.5 < a / b < 6.0, err  # about 4 per doubling
        else:
            assert a / b > 4.0, err
    assert all(x.cpu_s_per_audio_s > 0 for x in rows)  # measured (its size is for benchmarks, not tests)
    assert r.reference.uncertainty_max_cents < err[-1]


@pytest.mark.parametrize("call, field", [
    (lambda: stability_map(PRESET, "lgvj"), "scheme"),
    (lambda: stability_map(PRESET, "lgvi", omega_dt=()), "omega_dt"),
    (lambda: stability_map(PRESET, "lgvi", omega_dt=(1.0, -2.0)), "omega_dt"),
    (lambda: stability_map(PRESET, "lgvi", strengths=(float("nan"),)), "strengths"),
    (lambda: stability_map(PRESET, "lgvi", tolerance_cents=0), "tolerance_cents"),
    (lambda: stability_map(PRESET, "lgvi", omega_dt=(1e5,)), "omega_dt"),
    (lambda: stability_map(PRESET, "intrinsic", scheme_options=[("time_map", "pade23")]), "scheme_options"),
    (lambda: stability_map(PRESET, "intrinsic", scheme_options={"time_map": "x"}), "render.scheme_options.time_map"),
    (lambda: work_precision(PRESET, schemes=("nope",)), "schemes"),
    (lambda: work_precision(PRESET, elements=(8, 2.5)), "elements"),
    (lambda: work_precision(PRESET, band_hz=30000), "band_hz"),
    (lambda: work_precision(PRESET, large_amplitude=-1), "large_amplitude"),
    (lambda: work_precision(PRESET, reference={"scheme": "modal"}), "reference.scheme"),
    (lambda: work_precision(PRESET, reference={"elemnts": 8}), "reference"),
    (lambda: work_precision(load_preset(PRESET)), "scene"),
])  # fmt: skip
def test_bad_arguments_name_their_field(call, field):
    with pytest.raises(ParameterError) as exc:
        call()
    assert exc.value.field == field


def test_bench_study_options(tmp_path, capsys):
    # one cell each side of the explicit limit (lgvi: stable at 1.0, refused at 8.0) at the
    # strength where 0.02 s resolves the pitch: what is checked below, without the
    # default 4 × 2 grid's other six cells
    code = main(["bench", PRESET, "--stability-map", "--study-seconds", "0.02", "--set", "beam.elements=2",
                 "--omega-dt", "1.0", "8.0", "--strengths", "0.3", "-o", str(tmp_path / "out")])  # fmt: skip
    out = capsys.readouterr()
    assert code == 0, out.err
    assert "stability-map" in out.out and "failed" in out.out and "stable" in out.out
    assert (tmp_path / "out" / "stability_map.png").stat().st_size > 1000
    maps = {m["scheme"]: m for m in json.loads((tmp_path / "out" / "stability_map.json").read_text())["maps"]}
    assert [c["status"] for c in maps["lgvi"]["cells"][0]] == ["stable", "failed"]
    assert maps["lgvi"]["cells"][0][1]["message"].startswith("refused")  # by the stability limit
    assert set(maps) == {"lgvi", "intrinsic", "modal"}
    code = main(["bench", PRESET, "--work-precision", "--study-seconds", "0.02", "--elements", "4"])  # one mesh, the shortest render
    out = capsys.readouterr()
    assert code == 0, out.err
    assert "work-precision" in out.out and "intrinsic" in out.out
    assert main(["bench", PRESET, "steel-bar", "--stability-map"]) == 2
    assert "presets" in capsys.readouterr().err
    assert main(["bench", PRESET, "-o", str(tmp_path)]) == 2  # -o without a study
