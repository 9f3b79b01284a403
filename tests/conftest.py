"""Shared test set-up, and the cold-cache speed-up of a whole-suite run.

``python3 -m pytest -q`` with no test paths (the whole suite, as ``.ci/run``) on a
machine with two or more cores:

1. compiles the package's kernels into numba's on-disk cache (``cache=True``) before
   any test runs, in two processes at once (``tests/_warmup.py``: two groups of
   workloads that share no signature, their cache saves serialised), so the cold
   compilation uses both cores;
2. then runs the tests on two pytest-xdist workers (``-n 2 --dist loadfile``), which
   load the kernels from that cache.

A failing warm-up is reported in the header and changes nothing else: the kernels then
compile lazily in the tests, as without it. ``REISSNER_TEST_WARMUP=0`` turns both off,
``=1`` turns both on for any selection; ``-n``/``-p no:xdist`` given by hand win.
docs/performance.md §7 ("The test suite from a fresh clone") has the figures.
"""
from __future__ import annotations

import os
import subprocess
import sys
import time
from pathlib import Path

import pytest

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

# One BLAS thread per process (before NumPy loads; the warm-up and the xdist workers
# inherit it): two workers each with a BLAS pool oversubscribe the cores; at load 10 the
# least-squares fits of test_bench_study_options ran over 18 min with two spinning threads.
for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

#: processes of the warm-up and pytest-xdist workers of a whole-suite run
PARALLEL = 2
#: a warm-up group still running after this (s, wall; est. ~3.5 min idle, over 15 at load 10) is
#: stopped, and the tests then compile lazily
WARMUP_TIMEOUT_S = 1800


def _cores() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        return os.cpu_count() or 1


def _speedup_wanted(config: pytest.Config) -> bool:
    """The whole suite (no paths given) on ≥ 2 cores, or forced by REISSNER_TEST_WARMUP."""
    flag = os.environ.get("REISSNER_TEST_WARMUP", "")
    if flag in ("0", "1"):
        return flag == "1"
    whole = config.args_source == pytest.Config.ArgsSource.TESTPATHS
    return whole and _cores() >= 2 and not config.getoption("collectonly")


@pytest.hookimpl(tryfirst=True)
def pytest_cmdline_main(config: pytest.Config) -> None:
    wanted = _speedup_wanted(config)
    config._reissner_warmup = wanted and not hasattr(config, "workerinput")
    if not wanted or not config.pluginmanager.hasplugin("xdist") or hasattr(config, "workerinput"):
        return
    opt = config.option
    if opt.numprocesses is None and opt.dist == "no" and not opt.tx:
        opt.numprocesses, opt.dist = PARALLEL, "loadfile"
        opt.tx = ["popen"] * PARALLEL


def pytest_sessionstart(session: pytest.Session) -> None:
    config = session.config
    if not getattr(config, "_reissner_warmup", False):
        return
    report = warm_up()
    tr = config.pluginmanager.getplugin("terminalreporter")
    for line in report:
        if tr is not None:
            tr.write_line(line)
        else:
            print(line)


def warm_up() -> list[str]:
    """Run the warm-up groups in parallel processes; one line of report per group."""
    import reissner_audio

    import _warmup

    # the tests' reissner_audio (this tree, whatever PYTHONPATH or install found it)
    src = str(Path(reissner_audio.__file__).resolve().parent.parent)
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([src, *filter(None, [os.environ.get("PYTHONPATH")])]))
    t0 = time.perf_counter()
    procs = []
    for g in range(len(_warmup.GROUPS)):
        cmd = [sys.executable, str(HERE / "_warmup.py"), str(g)]
        procs.append(subprocess.Popen(cmd, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True))
    lines = []
    for g, p in enumerate(procs):
        try:
            out, _ = p.communicate(timeout=max(1.0, WARMUP_TIMEOUT_S - (time.perf_counter() - t0)))
        except subprocess.TimeoutExpired:
            p.kill()
            out, _ = p.communicate()
            out += f"\nstopped after {WARMUP_TIMEOUT_S} s"
        text = out.strip().splitlines()
        if p.returncode == 0 and text:
            lines.append(f"numba warm-up {text[-1]}")
        else:
            lines.append(f"numba warm-up group {g} FAILED (exit {p.returncode}; its kernels compile in the tests):")
            lines += ["    " + t for t in text[-15:]]
    lines.append(f"numba warm-up: {time.perf_counter() - t0:.1f} s wall, {len(procs)} processes")
    return lines
