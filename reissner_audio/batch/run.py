"""Render a batch spec on dask.distributed: one task per job, files written by the workers.

A task renders one whole job with the code of ``reissner-audio render``
(:func:`~reissner_audio.engine.renderer.render_to_wav` with the job's overrides) and
writes its file atomically into DIR itself; only a small result dict travels back. The
client collects results as they complete, updates the manifest after each, and shows a
tqdm bar over completed jobs.

Examples
--------
>>> from reissner_audio.batch import render_batch
>>> report = render_batch("spec.toml", "out/lib", workers=2)   # doctest: +SKIP
>>> report.failed, report.exit_code                             # doctest: +SKIP
((), 0)
"""
from __future__ import annotations

import logging
import os
import signal
import sys
import threading
import time
import uuid
import warnings
from dataclasses import dataclass, field
from pathlib import Path

from ..errors import ParameterError, ReissnerError
from .jobs import Job, expand_jobs
from .manifest import CSV_NAME, JSON_NAME, finished, new_row, read_manifest, write_manifest
from .spec import BatchSpec, load_spec

__all__ = ["BatchReport", "MissingEngineError", "render_batch", "run_job", "WORKER_ENV"]

_LOADED_AT = time.time()  # when this module was imported in this process (a worker's start-up)
_TASKS_RUN = 0

#: Environment of the LocalCluster's worker processes (set before they start). One
#: single-threaded process per core: a BLAS/OpenMP or numba thread pool in each worker
#: would put n_workers × n_cores threads on n_cores (the kernels are serial ``njit``; LAPACK
#: runs in the linear model's eigen-decomposition), which only slows every render down.
WORKER_ENV = {"OMP_NUM_THREADS": 1, "OPENBLAS_NUM_THREADS": 1, "MKL_NUM_THREADS": 1, "NUMBA_NUM_THREADS": 1}
#: The manifest is rewritten after every completed job unless writing it would take more
#: than 1/MANIFEST_SHARE of the time (huge batches): then it waits a little longer.
MANIFEST_SHARE = 20


class MissingEngineError(ReissnerError, ImportError):
    """dask.distributed, the batch engine, is not installed."""


@dataclass(frozen=True)
class BatchReport:
    """What :func:`render_batch` did.

    Attributes
    ----------
    out_dir : Path
    jobs : int
        Jobs in the spec.
    rendered : int
        Jobs rendered (``ok``) in this run.
    skipped : int
        Jobs already done by an earlier run (manifest row ``ok``, file present).
    failed : tuple of dict
        Manifest rows of the jobs that failed in this run (``error`` says why).
    pending : int
        Jobs neither done nor failed (an interrupted run).
    wall_s : float
        Wall time of the whole call (s), cluster start-up included.
    startup_s : float
        Time to start (or connect to) the cluster (s); 0 when nothing was rendered.
    workers : int
        Workers of the cluster used (0 when nothing was rendered).
    results : tuple of dict
        The workers' result dicts of this run, in completion order (``seconds``, ``cpu_s``,
        ``peak``, ``scheme``, ``worker`` (pid), ``loaded`` (when the worker imported the
        library), ``started``, ``finished`` (epoch s) and ``first``: the worker process's
        first task).
    manifest : Path
        ``DIR/manifest.json`` (``manifest.csv`` beside it).
    """

    out_dir: Path
    jobs: int
    rendered: int
    skipped: int
    failed: tuple[dict, ...]
    pending: int
    wall_s: float
    startup_s: float
    workers: int
    results: tuple[dict, ...] = field(repr=False)
    manifest: Path

    @property
    def exit_code(self) -> int:
        """0 when every job is done, 1 when a job failed or is still pending."""
        return 0 if not self.failed and not self.pending else 1


# --------------------------------------------------------------------------- worker side


def _write_flac(path: Path, audio, sample_rate_hz: int) -> None:
    """A 24-bit FLAC, written atomically (temporary file in the same folder, then rename)."""
    import numpy as np
    import soundfile as sf

    from ..audio._paths import atomic_write

    atomic_write(path, lambda tmp: sf.write(str(tmp), np.clip(audio, -1.0, 1.0), sample_rate_hz, subtype="PCM_24", format="FLAC"),
                 suffix=".flac.part")  # fmt: skip


def _render_note(task: dict):
    """One note of the Instrument (its documented API: from_preset, prepare, note_on, process)."""
    import numpy as np

    from ..audio.wav_io import normalize
    from ..engine.instrument import Instrument  # only when the Instrument exists (spec.py checks)
    from ..engine.renderer import BLOCK_FRAMES
    from ..presets.loader import load_preset

    scene = load_preset(task["preset"], task["overrides"])
    fs = scene.render.sample_rate_hz
    inst = Instrument.from_preset(task["preset"], dict(task["overrides"]), voices=1)
    inst.prepare(fs, BLOCK_FRAMES)
    inst.note_on(task["note"], task["velocity"])
    n = int(round(scene.render.duration_s * fs))
    audio = np.zeros((n, inst.n_channels))
    for i in range(0, n, BLOCK_FRAMES):  # into the render's own buffer (process() without out= is a view)
        m = min(BLOCK_FRAMES, n - i)
        inst.process(m, out=audio[i : i + m])
    norm = normalize(audio, scene.render.normalize)
    return norm.audio, fs, norm.peak, "instrument", scene.render.normalize


def _render_task(task: dict) -> tuple[float, str]:
    from ..audio.wav_io import write_wav
    from ..engine.renderer import render, render_to_wav

    out = Path(task["output"])
    if task["kind"] == "render" and task["format"] == "wav":  # exactly `reissner-audio render`
        r = render_to_wav(task["preset"], out, task["overrides"])
        return r.peak, r.scheme
    if task["kind"] == "render":
        r = render(task["preset"], task["overrides"])
        audio, fs, peak, scheme, mode = r.audio, r.sample_rate_hz, r.peak, r.scheme, r.normalize
    else:
        audio, fs, peak, scheme, mode = _render_note(task)
    if task["format"] == "flac":
        _write_flac(out, audio, int(round(fs)))
    else:
        write_wav(out, audio, int(round(fs)), "FLOAT" if mode == "none" else None)
    return peak, scheme


def run_job(task: dict) -> dict:
    """Render one job on a worker and write its file; return a small result dict.

    Never raises for a failing render: the error is returned (``status = "failed"``), so
    one bad job does not stop the others.
    """
    global _TASKS_RUN
    _TASKS_RUN += 1
    started = time.time()
    t0, cpu0 = time.perf_counter(), time.thread_time()
    res = {"job": task["job"], "status": "ok", "peak": None, "scheme": "", "error": "", "worker": os.getpid(),
           "first": _TASKS_RUN == 1, "loaded": _LOADED_AT, "started": started}  # fmt: skip
    try:
        res["peak"], res["scheme"] = _render_task(task)
    except Exception as exc:  # noqa: BLE001 - recorded in the manifest, the batch goes on
        res["status"], res["error"] = "failed", f"{type(exc).__name__}: {exc}".replace("\n", " ")
    res["seconds"] = time.perf_counter() - t0
    res["cpu_s"] = time.thread_time() - cpu0  # the kernels run in this thread
    res["finished"] = time.time()
    return res


# --------------------------------------------------------------------------- client side


def _distributed():
    try:
        import dask
        import dask.distributed as distributed
    except ImportError:
        raise MissingEngineError(
            "batch rendering needs dask.distributed, which is not installed: pip install 'reissner_audio[batch]'"
        ) from None
    return dask, distributed


def _out_dir(out_dir) -> Path:
    """The output folder: an existing one, or a new one (with its parents, like ``mkdir -p``)
    below an existing writable folder; created only when the batch starts."""
    field = "out_dir (-o)"
    try:
        out = Path(os.fspath(out_dir)).expanduser().resolve()
    except TypeError:
        raise ParameterError(field, out_dir, "a folder path") from None
    if out.exists() and not out.is_dir():
        raise ParameterError(field, str(out_dir), "a folder (it is a file)")
    base = out
    while not base.exists():
        base = base.parent
    if not base.is_dir() or not os.access(base, os.W_OK | os.X_OK):
        raise ParameterError(field, str(out_dir), f"a folder that can be created or written ({base} is not a writable folder)")
    return out


def _lock(out: Path):
    """An exclusive lock on DIR for this run (two batches must not share a manifest)."""
    try:
        import fcntl
    except ImportError:  # not on POSIX: no lock
        return None
    f = open(out / ".batch.lock", "w")
    try:
        fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        f.close()
        raise ParameterError("out_dir", str(out), "a folder that no other batch is writing to") from None
    return f


def _remove_stale_parts(out: Path, todo: list[Job]) -> None:
    """Temporary files (``.NAME.<random>[.wav|.flac].part``) of jobs whose worker was
    killed mid-write, and of a manifest whose writer was; we hold DIR's lock."""
    names = {job.output for job in todo} | {CSV_NAME, JSON_NAME}
    for p in out.iterdir():
        n = p.name
        if not (n.startswith(".") and n.endswith(".part")):
            continue
        stem = n[1 : -len(".part")].removesuffix(".wav").removesuffix(".flac")
        if stem.rsplit(".", 1)[0] in names:
            try:
                p.unlink()
            except OSError:
                pass


def _start(dask, distributed, client, scheduler, workers: int | None, n_todo: int):
    """(client, what to call to close it): the given client (left open), a connection, or
    a LocalCluster of our own (shut down through its client: 1.4 s against 4 s for
    ``LocalCluster.close`` waiting on its nannies, measured here)."""
    if client is not None:
        return client, []
    if scheduler is not None:
        try:
            c = distributed.Client(scheduler, timeout="10s")
        except (OSError, ValueError, TypeError) as exc:
            raise ParameterError("scheduler", scheduler, f"the address of a running dask scheduler, e.g. tcp://host:8786 ({exc})") from None
        return c, [c.close]
    n = max(1, min(workers or os.cpu_count() or 1, n_todo))
    environ = {**dask.config.get("distributed.nanny.pre-spawn-environ", {}), **WORKER_ENV}
    # The worker processes inherit an ignored SIGINT: Ctrl-C in a terminal (sent to the whole
    # process group) reaches only this process, which shuts them down, instead of printing
    # a traceback in each worker. A Ctrl-C while the workers start takes effect after it.
    main = threading.current_thread() is threading.main_thread()
    old = signal.signal(signal.SIGINT, signal.SIG_IGN) if main else None
    try:
        # no statistical profiler: it samples the task thread every 10 ms, CPU taken from the renders
        with dask.config.set({"distributed.nanny.pre-spawn-environ": environ, "distributed.worker.profile.enabled": False}), \
                warnings.catch_warnings():  # fmt: skip
            # the scheduler's HTTP server (health, metrics; no dashboard) moves to a free loopback port
            warnings.filterwarnings("ignore", message="Port .* is already in use")
            cluster = distributed.LocalCluster(n_workers=n, threads_per_worker=1, processes=True, dashboard_address=None,
                                               host="127.0.0.1", silence_logs=logging.ERROR)  # fmt: skip
    finally:
        if main:
            signal.signal(signal.SIGINT, old)
    try:
        c = distributed.Client(cluster)
    except BaseException:
        cluster.close()
        raise
    return c, [c.shutdown, cluster.close]


def _check_workers(workers) -> None:
    if workers is not None and (isinstance(workers, bool) or not isinstance(workers, int) or not 1 <= workers <= 1024):
        raise ParameterError("workers", workers, "an integer from 1 to 1024 (worker processes of the local cluster)")


class _Terminate:
    """SIGTERM raises KeyboardInterrupt in the main thread while a batch runs, so that the
    cluster is closed and the manifest kept, as on Ctrl-C."""

    def __enter__(self):
        self.old = None
        if threading.current_thread() is threading.main_thread():
            def handler(signum, frame):
                raise KeyboardInterrupt

            self.old = signal.signal(signal.SIGTERM, handler)
        return self

    def __exit__(self, *exc):
        if self.old is not None:
            signal.signal(signal.SIGTERM, self.old)
        return False


def render_batch(spec: BatchSpec | str | os.PathLike, out_dir: str | os.PathLike, client=None,
                 workers: int | None = None, progress: bool = True, scheduler: str | None = None) -> BatchReport:  # fmt: skip
    """Render every job of a batch spec into ``out_dir``, on dask.distributed.

    Parameters
    ----------
    spec : BatchSpec or path
        A parsed spec or the path of a spec TOML file.
    out_dir : path
        Output folder (created, with its parents, when the batch starts); holds the renders
        and the manifest.
    client : dask.distributed.Client, optional
        Use this client's cluster (not closed afterwards).
    workers : int, optional
        Worker processes of the LocalCluster started when neither ``client`` nor
        ``scheduler`` is given (default: one per core, at most one per job).
    progress : bool
        A tqdm bar over completed jobs (on stderr, when it is a terminal).
    scheduler : str, optional
        Address of a running scheduler (``tcp://host:8786``) to connect to.

    Returns
    -------
    BatchReport

    Raises
    ------
    ParameterError
        A bad spec, value or folder, named; raised before any work starts.
    MissingEngineError
        dask.distributed is not installed.
    KeyboardInterrupt
        Ctrl-C or SIGTERM: the cluster started here is closed and the manifest keeps every
        finished job (re-run to resume).
    """
    t_start = time.perf_counter()
    _check_workers(workers)
    if not isinstance(spec, BatchSpec):
        spec = load_spec(spec)
    out = _out_dir(out_dir)
    jobs = expand_jobs(spec)  # every job's scene is checked here, before any work
    dask, distributed = _distributed()
    locks = [_lock(out)] if out.is_dir() else []
    try:
        return _run(spec, jobs, out, dask, distributed, client, scheduler, workers, progress, t_start, locks)
    finally:
        for lock in locks:
            if lock is not None:
                lock.close()


def _run(spec, jobs, out, dask, distributed, client, scheduler, workers, progress, t_start, locks) -> BatchReport:
    old = read_manifest(out) if locks else {}
    rows, todo = [], []
    for job in jobs:
        if finished(old.get(job.id), out, job):
            rows.append(dict(old[job.id], overrides=job.overrides_dict()))
        else:
            rows.append(new_row(job))
            todo.append(job)
    meta = {"spec": spec.source, "preset": spec.preset, "format": spec.format}
    results: list[dict] = []
    startup_s, n_workers = 0.0, 0
    with _Terminate():
        to_close = []
        try:
            if todo:  # connect first: a bad scheduler address writes nothing
                t0 = time.perf_counter()
                c, to_close = _start(dask, distributed, client, scheduler, workers, len(todo))
                startup_s = time.perf_counter() - t0
                n_workers = len(c.scheduler_info().get("workers", {}))
            if not locks:
                out.mkdir(parents=True, exist_ok=True)
                locks.append(_lock(out))
            write_manifest(out, rows, meta)
            if todo:
                _remove_stale_parts(out, todo)
                _collect(spec, c, distributed, todo, rows, out, meta, results, progress)
        finally:
            for close in to_close:
                close()
    ok_now = sum(r["status"] == "ok" for r in results)
    failed = tuple(r for r, job in zip(rows, jobs) if r["status"] == "failed")
    return BatchReport(out_dir=out, jobs=len(jobs), rendered=ok_now, skipped=len(jobs) - len(todo), failed=failed,
                       pending=sum(r["status"] == "pending" for r in rows), wall_s=time.perf_counter() - t_start,
                       startup_s=startup_s, workers=n_workers, results=tuple(results), manifest=out / JSON_NAME)  # fmt: skip


def _collect(spec, c, distributed, todo, rows, out, meta, results, progress) -> None:
    """Submit the jobs, then record each result as it completes."""
    from tqdm import tqdm

    token = uuid.uuid4().hex[:8]
    futures = {c.submit(run_job, job.task(spec.preset, out, spec.format), key=f"reissner-{job.id}-{token}",
                        pure=False): job for job in todo}  # fmt: skip
    bar = tqdm(total=len(todo), unit="job", desc="batch", file=sys.stderr, leave=False,
               disable=not progress or not sys.stderr.isatty())  # fmt: skip
    last_write, cost, dirty = time.perf_counter(), 0.0, False
    try:
        for fut in distributed.as_completed(futures):
            job = futures[fut]
            try:
                res = fut.result()
            except Exception as exc:  # noqa: BLE001 - a lost worker, a cancelled task
                res = {"job": job.id, "status": "failed", "seconds": None, "peak": None, "scheme": "",
                       "error": f"{type(exc).__name__}: {exc}".replace("\n", " ")}  # fmt: skip
            fut.release()
            results.append(res)
            rows[job.index].update({k: res[k] for k in ("status", "seconds", "peak", "scheme", "error")})
            dirty = True
            bar.update(1)
            now = time.perf_counter()
            if now - last_write >= MANIFEST_SHARE * cost:
                write_manifest(out, rows, meta)
                last_write, dirty = time.perf_counter(), False
                cost = last_write - now
    finally:
        bar.close()
        c.cancel([f for f in futures if not f.done()])
        if dirty:
            write_manifest(out, rows, meta)
