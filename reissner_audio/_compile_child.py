"""A second process that compiles, into numba's on-disk cache, the kernels a cold first
render needs besides its step kernel, while this process compiles the step
(docs/performance.md §7, "Session 8").

numba compiles under one process-wide lock, so a second *thread* cannot overlap two
compilations; a second *process* can. A cold render spends most of its compile time in
one chain, the step kernel and the sweeps it calls, which the first step needs (the
planner's pilot, or the first block); the rest (pickups, decimator, diagnostics, high-pass,
rigid-body subtraction) are independent kernels that come after it. So the render starts
a child (:func:`start`) that runs the same preparation with every step skipped
(:data:`skip_steps`: it compiles everything but the step, and its results are thrown
away) while this process goes on; the first step this process has taken waits for the
child (:func:`join_pending`, called by ``Scheme.advance``), and the kernels after it then
load from the cache.

A child is started only where it can help and cannot be wrong: a cold cache (the kernel
the caller names has no cached overload for the source this process imported), at least
two usable CPUs, ``REISSNER_AUDIO_COMPILE_CHILD`` not ``0``. The child keeps no memo
(``REISSNER_AUDIO_CACHE_DIR=off``: its skipped steps give wrong pilot results) and stores
only numba's cache, whose entries are keyed by source, signature and CPU as in any other
process. A child that fails, is killed or outlives :data:`TIMEOUT_S` is not an error: this
process then compiles what it finds missing, as without a child. The child dies with its
parent (``PR_SET_PDEATHSIG`` on Linux), and one still running when it is joined, at exit or
on an interrupt is killed: none is left behind.
"""
from __future__ import annotations

import atexit
import os
import pickle
import subprocess
import sys
from pathlib import Path

from ._numba import _LazyFunctionCache

#: Longest wait for a child (s); then it is killed and this process compiles instead.
TIMEOUT_S = 600.0
#: Turns the child off ("0", "off", "no", "false").
ENV = "REISSNER_AUDIO_COMPILE_CHILD"
#: True in the child: ``Scheme.advance`` returns without stepping (module doc).
skip_steps = False
#: The running child, joined by :func:`join_pending`.
pending: Child | None = None
_PACKAGE_ROOT = str(Path(__file__).resolve().parents[1])


class Child:
    """A child process running one function (from :func:`start`)."""

    def __init__(self, proc: subprocess.Popen) -> None:
        self._proc = proc

    def wait(self, timeout_s: float = TIMEOUT_S) -> bool:
        """Wait for the child (killed after ``timeout_s``, or if the wait is interrupted);
        True if it exited cleanly."""
        try:
            return self._proc.wait(timeout=timeout_s) == 0
        except subprocess.TimeoutExpired:
            self.kill()
            return False
        except BaseException:
            self.kill()
            raise

    def kill(self) -> None:
        if self._proc.poll() is None:
            self._proc.kill()
        self._proc.wait()


def enabled() -> bool:
    """Whether a child may be started: two usable CPUs and the switch not off."""
    if os.environ.get(ENV, "1").strip().lower() in ("0", "off", "no", "false"):
        return False
    try:
        return len(os.sched_getaffinity(0)) >= 2
    except AttributeError:  # not Linux
        return (os.cpu_count() or 1) >= 2


def is_cold(dispatcher) -> bool:
    """True if ``dispatcher`` has no overload in this process and none in its on-disk
    cache for the source this process imported (numba's ``FunctionCache``); False for a
    warm or an uncached one, or where numba's internals are not the ones expected."""
    from numba.core.caching import FunctionCache

    if dispatcher.overloads:
        return False
    try:
        cache = dispatcher._cache
        if isinstance(cache, _LazyFunctionCache):
            cache.load_overload  # (resolves it: FunctionCache, or NullCache if the source changed)
            cache = cache._cache
        return isinstance(cache, FunctionCache) and not cache._cache_file._load_index()
    except Exception:
        return False


def start(func, *args) -> Child | None:
    """Run ``func(*args)`` (a module-level function, picklable arguments) in a child
    process with :data:`skip_steps` set and no memo, as :data:`pending`; None where none
    is started (not :func:`enabled`, one already running, an argument that does not
    pickle, no interpreter to start)."""
    global pending
    if pending is not None or not enabled():
        return None
    try:
        job = pickle.dumps((func.__module__, func.__qualname__, args, os.getpid()))
    except Exception:
        return None
    path = os.pathsep.join(p for p in (_PACKAGE_ROOT, os.environ.get("PYTHONPATH")) if p)
    env = {**os.environ, "PYTHONPATH": path, ENV: "0", "REISSNER_AUDIO_CACHE_DIR": "off"}
    try:
        proc = subprocess.Popen(
            [sys.executable, "-c", f"from {__name__} import _child_main; _child_main()"],
            stdin=subprocess.PIPE, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=env, close_fds=True,
        )  # fmt: skip
    except OSError:
        return None
    try:
        proc.stdin.write(job)
        proc.stdin.close()
    except OSError:  # it died at once: nothing to wait for
        proc.kill()
        proc.wait()
        return None
    pending = Child(proc)
    return pending


def join_pending() -> bool:
    """Wait for the running child, if any (module doc); True if one ran and exited cleanly."""
    global pending
    child, pending = pending, None
    return child.wait() if child is not None else False


def kill_pending() -> None:
    """Kill the running child, if any (this process compiles what it finds missing)."""
    global pending
    child, pending = pending, None
    if child is not None:
        child.kill()


atexit.register(kill_pending)


def _die_with_parent(parent_pid: int) -> None:
    """Linux: SIGKILL this process when its parent exits (and exit if it already has)."""
    try:
        import ctypes
        import signal

        ctypes.CDLL(None, use_errno=True).prctl(1, int(signal.SIGKILL))  # PR_SET_PDEATHSIG
    except Exception:
        return
    if os.getppid() != parent_pid:
        os._exit(3)


def _child_main() -> None:
    """The child: read ``(module, name, args, parent pid)``, run it with steps skipped."""
    global skip_steps
    import importlib

    module, name, args, parent = pickle.loads(sys.stdin.buffer.read())
    _die_with_parent(parent)
    skip_steps = True
    func = importlib.import_module(module)
    for part in name.split("."):
        func = getattr(func, part)
    func(*args)
