"""The whole-suite warm-up (tests/_warmup.py, tests/conftest.py) hides nothing: a failing
workload is reported, the others still run and the exit code says so; the switch obeys
REISSNER_TEST_WARMUP."""
from __future__ import annotations

import pytest

import _warmup
import conftest


def test_a_failing_workload_is_reported_and_the_others_still_run(monkeypatch, capsys):
    ran = []

    def first():
        ran.append("first")

    def broken():
        raise RuntimeError("no compiler today")

    def last():
        ran.append("last")

    monkeypatch.setattr(_warmup, "GROUPS", ((first, broken, last),))
    assert _warmup.run(0) == 1
    out = capsys.readouterr()
    assert ran == ["first", "last"]
    assert "failed: broken" in out.out and "no compiler today" in out.err


def test_a_clean_group_exits_0(monkeypatch, capsys):
    monkeypatch.setattr(_warmup, "GROUPS", ((lambda: None,),))
    assert _warmup.run(0) == 0
    assert "failed" not in capsys.readouterr().out


@pytest.mark.parametrize("flag, wanted", [("0", False), ("1", True)])
def test_the_environment_switch_wins(monkeypatch, pytestconfig, flag, wanted):
    monkeypatch.setenv("REISSNER_TEST_WARMUP", flag)
    assert conftest._speedup_wanted(pytestconfig) is wanted


def test_a_selection_of_files_gets_no_warm_up(monkeypatch, pytestconfig):
    monkeypatch.delenv("REISSNER_TEST_WARMUP", raising=False)
    if pytestconfig.args_source == pytest.Config.ArgsSource.TESTPATHS:
        pytest.skip("run as part of the whole suite")
    assert conftest._speedup_wanted(pytestconfig) is False
