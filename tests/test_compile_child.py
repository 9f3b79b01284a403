"""The compile child of a cold render (``reissner_audio/_compile_child.py``; issue 10,
docs/performance.md §7 "Session 8"): it runs what it is given with steps skipped and no
memo, a failing or overdue child is reported (not raised) and leaves no process, and a
cold render whose other kernels the child compiled sounds bit for bit as a warm one."""
from __future__ import annotations

import hashlib
import os
import subprocess
import sys
import tempfile
import textwrap
from pathlib import Path

import numpy as np
import pytest

import reissner_audio as ra
from reissner_audio import _compile_child as cc

TREE = str(Path(ra.__file__).parents[1])

CHILD_MODULE = '''
import os, sys, time
from reissner_audio import _compile_child


def report(path):
    with open(path, "w") as f:
        f.write(f"{_compile_child.skip_steps} {os.environ.get('REISSNER_AUDIO_CACHE_DIR')} {os.environ.get('REISSNER_AUDIO_COMPILE_CHILD')}")


def fail():
    raise RuntimeError("a failing child")


def hang():
    time.sleep(120)
'''


@pytest.fixture
def child_module(tmp_path, monkeypatch):
    (tmp_path / "compile_child_mod.py").write_text(CHILD_MODULE)
    monkeypatch.setenv("PYTHONPATH", os.pathsep.join([str(tmp_path), os.environ.get("PYTHONPATH", "")]))
    monkeypatch.setenv(cc.ENV, "1")
    monkeypatch.syspath_prepend(str(tmp_path))
    import compile_child_mod

    yield compile_child_mod
    cc.kill_pending()
    sys.modules.pop("compile_child_mod", None)


@pytest.mark.skipif(not cc.enabled(), reason="one CPU: no child")
def test_a_child_runs_its_function_with_steps_skipped_and_no_memo(child_module, tmp_path):
    out = tmp_path / "report.txt"
    assert cc.start(child_module.report, str(out)) is cc.pending is not None
    assert cc.start(child_module.report, str(out)) is None  # one at a time
    assert cc.join_pending() is True and cc.pending is None
    assert out.read_text() == "True off 0"  # steps skipped, no memo, no grandchild


@pytest.mark.skipif(not cc.enabled(), reason="one CPU: no child")
def test_a_failing_or_overdue_child_is_reported_and_leaves_no_process(child_module):
    cc.start(child_module.fail)
    assert cc.join_pending() is False
    child = cc.start(child_module.hang)
    assert child.wait(timeout_s=0.5) is False  # killed
    assert child._proc.poll() is not None
    cc.pending = None


def test_no_child_when_switched_off(child_module, monkeypatch, tmp_path):
    monkeypatch.setenv(cc.ENV, "0")
    assert not cc.enabled() and cc.start(child_module.report, str(tmp_path / "x")) is None and cc.pending is None
    assert cc.join_pending() is False


def test_a_kernel_is_cold_until_compiled_or_cached(tmp_path, monkeypatch):
    """Cold: no overload in this process and none in its on-disk index; a second
    dispatcher of the same function finds the first one's cache entry."""
    import importlib

    from reissner_audio._numba import kernel

    (tmp_path / "cold_kernel_mod.py").write_text(
        textwrap.dedent("""
            from reissner_audio._numba import kernel


            @kernel
            def one(x):
                return x + 1.0
        """)
    )  # fmt: skip
    monkeypatch.syspath_prepend(str(tmp_path))
    mod = importlib.import_module("cold_kernel_mod")
    try:
        assert cc.is_cold(mod.one)
        assert mod.one(1.0) == 2.0
        assert not cc.is_cold(mod.one)  # compiled here
        assert not cc.is_cold(kernel(mod.one.py_func))  # and in the cache
        assert not cc.is_cold(ra.Beam)  # not a dispatcher: never cold
    finally:
        sys.modules.pop("cold_kernel_mod", None)


def test_a_skipped_advance_does_not_step(monkeypatch):
    from reissner_audio.schemes import get_scheme

    beam = ra.Beam(0.5, ra.Section.circle(0.005), ra.Material.steel(), 4)
    scheme = get_scheme("lgvi-planar")(beam, 1e-6)
    scheme.set_velocity(np.ones((beam.nodes, 6)) * [0, 0, 1.0, 0, 0, 0])
    before = scheme.state()
    monkeypatch.setattr(cc, "skip_steps", True)
    scheme.advance(3)
    after = scheme.state()
    assert scheme.step_count == 0
    assert before.keys() == after.keys() and all(np.array_equal(before[k], after[k]) for k in before)


RENDER = """
import hashlib, sys
from reissner_audio import _compile_child
from reissner_audio.audio._pickup_kernels import pickup_signals
from reissner_audio.cli.main import main
assert main(['render', 'steel-bar', '-q', '-o', sys.argv[1], '--set', 'render.duration_s=0.01', '--set', 'beam.elements=8']) == 0
s = pickup_signals.stats
print(_compile_child.pending is None, sum(s.cache_hits.values()), sum(s.cache_misses.values()))
"""


@pytest.mark.skipif(not cc.enabled(), reason="one CPU: no child")
def test_a_cold_render_takes_its_other_kernels_from_the_child_and_sounds_as_a_warm_one():
    """An empty numba cache: the render's pickup kernel is loaded from the cache the child
    filled (not compiled here), the child is gone when the render returns, and the WAV is
    byte for byte the warm render's (the same cache: no child then)."""
    with tempfile.TemporaryDirectory(prefix="numba-cache-") as cache:
        env = {**os.environ, "PYTHONPATH": TREE, "NUMBA_CACHE_DIR": cache, cc.ENV: "1"}
        runs = []
        for name in ("cold.wav", "warm.wav"):
            wav = str(Path(cache) / name)
            p = subprocess.run([sys.executable, "-c", RENDER, wav], capture_output=True, text=True, env=env, timeout=900)
            assert p.returncode == 0, p.stderr[-3000:]
            runs.append((p.stdout.split(), hashlib.sha256(Path(wav).read_bytes()).hexdigest()))
    (cold, cold_wav), (warm, warm_wav) = runs
    assert cold == ["True", "1", "0"], cold  # loaded from the child's cache entry, no compilation here
    assert warm == ["True", "1", "0"], warm
    assert cold_wav == warm_wav
