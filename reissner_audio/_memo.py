"""An on-disk memo of deterministic results that every process of a fixed preset would
compute again: the planner's pilot runs and mesh partials, a model's highest frequency
(docs/performance.md §7, "Session 7").

A result is stored under a key of *everything it depends on*: its arguments (encoded
exactly: floats by their bits, arrays by dtype, shape and bytes, dataclasses field by
field), the package's source (every module's path, size and modification time, as
numba's own cache trusts them), the versions of Python, NumPy, SciPy, numba and
llvmlite, the CPU (LLVM's host name and NumPy's detected features: the compiled
kernels' and LAPACK's code paths) and the environment variables that change them (a
module file modified after the package's import is not the running code: then nothing
is read or stored). A
result computed again from the same key is bit for bit the one stored, so a hit is
indistinguishable from a computation; an argument it cannot encode exactly (a function,
an open file, an unknown object) is computed every time, never cached.

Where: ``$REISSNER_AUDIO_CACHE_DIR``; else ``$NUMBA_CACHE_DIR/reissner_audio``; else
``__pycache__/memo`` beside the package (as numba keeps its cache beside the source). Set
``REISSNER_AUDIO_CACHE_DIR=off`` to compute everything. An unwritable folder or an
unreadable entry is not an error (the result is computed). At most :data:`MAX_ENTRIES`
entries of at most :data:`MAX_ENTRY_BYTES` each are kept (the oldest are removed).
"""
from __future__ import annotations

import dataclasses
import functools
import hashlib
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

#: Most entries kept on disk (the least recently written are removed beyond).
MAX_ENTRIES = 512
#: Largest stored result (bytes) of a function that does not say (``memoised(max_bytes=)``);
#: a larger one is computed again.
MAX_ENTRY_BYTES = 1 << 16
#: Most bytes on disk (the least recently written entries are removed beyond).
MAX_TOTAL_BYTES = 256 << 20
#: Most results kept in this process, each of at most :data:`MAX_ENTRY_BYTES`.
MAX_MEMORY_ENTRIES = 256
#: Environment variables that change compiled code or LAPACK's code path.
_ENV_KEYS = ("NUMBA_OPT", "NUMBA_CPU_NAME", "NUMBA_CPU_FEATURES", "NUMBA_FASTMATH", "NUMBA_BOUNDSCHECK",
             "OPENBLAS_CORETYPE", "MKL_CBWR", "MKL_ENABLE_INSTRUCTIONS", "NPY_DISABLE_CPU_FEATURES")  # fmt: skip

_memory: dict[str, np.ndarray] = {}
#: When this process imported the package (ns): a module file modified later is not the
#: code that runs, so nothing is read or stored (:func:`environment_digest`).
_IMPORTED_NS = time.time_ns()


class _Uncacheable(Exception):
    """An argument the key cannot encode exactly."""


def _encode(obj, h) -> None:
    """Feed an exact, type-tagged encoding of ``obj`` to the hash ``h``."""
    if obj is None or isinstance(obj, (bool, str)):
        h.update(f"{type(obj).__name__}:{obj!r};".encode())
    elif isinstance(obj, (int, np.integer)):
        h.update(f"{type(obj).__name__}:{int(obj)};".encode())
    elif isinstance(obj, (float, np.floating)):
        h.update(f"{type(obj).__name__}:{float(obj).hex()};".encode())
    elif isinstance(obj, np.ndarray):
        if obj.dtype.hasobject:
            raise _Uncacheable(obj.dtype)
        h.update(f"ndarray:{obj.dtype.str}:{obj.shape};".encode())
        h.update(np.ascontiguousarray(obj).tobytes())
    elif isinstance(obj, (tuple, list)):
        h.update(f"{type(obj).__name__}:{len(obj)}(".encode())
        for x in obj:
            _encode(x, h)
        h.update(b");")
    elif isinstance(obj, dict):
        h.update(f"dict:{len(obj)}(".encode())
        for k in sorted(obj, key=repr):
            _encode(k, h)
            _encode(obj[k], h)
        h.update(b");")
    elif dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        cls = type(obj)
        h.update(f"{cls.__module__}.{cls.__qualname__}(".encode())
        for f in dataclasses.fields(obj):
            h.update(f.name.encode() + b"=")
            _encode(getattr(obj, f.name), h)
        h.update(b");")
    else:
        raise _Uncacheable(type(obj).__name__)


@functools.lru_cache(maxsize=1)
def environment_digest() -> str | None:
    """The source, library versions, CPU and settings every stored result depends on;
    None if a module file changed since the package was imported (then nothing is kept)."""
    import llvmlite
    import llvmlite.binding as ll
    import numba
    import scipy

    h = hashlib.sha256()
    root = Path(__file__).resolve().parent
    stamps = []
    for path in sorted(root.rglob("*.py")):
        st = path.stat()
        if st.st_mtime_ns > _IMPORTED_NS:
            return None
        stamps.append((path.relative_to(root).as_posix(), st.st_size, st.st_mtime_ns))
    umath = (getattr(np, "_core", None) or np.core)._multiarray_umath  # (np.core before NumPy 2)
    features = sorted(k for k, on in umath.__cpu_features__.items() if on)
    _encode((stamps, sys.version, np.__version__, scipy.__version__, numba.__version__, llvmlite.__version__,
             ll.get_host_cpu_name(), features, [os.environ.get(k) for k in _ENV_KEYS]), h)  # fmt: skip
    return h.hexdigest()


def cache_dir() -> Path | None:
    """The folder of the stored results (module doc), or None (off)."""
    given = os.environ.get("REISSNER_AUDIO_CACHE_DIR")
    if given is not None:
        return None if given.strip().lower() in ("", "0", "off", "no", "false") else Path(given)
    numba_dir = os.environ.get("NUMBA_CACHE_DIR")
    if numba_dir:
        return Path(numba_dir) / "reissner_audio"
    return Path(__file__).resolve().parent / "__pycache__" / "memo"


def _read(path: Path) -> np.ndarray | None:
    try:
        with open(path, "rb") as f:
            return np.load(f, allow_pickle=False)
    except Exception:  # absent, truncated or foreign: compute it
        return None


def _write(folder: Path, path: Path, value: np.ndarray) -> None:
    try:
        folder.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=folder, prefix=".tmp-", suffix=".npy")
        try:
            with os.fdopen(fd, "wb") as f:
                np.save(f, value, allow_pickle=False)
            os.replace(tmp, path)
        except BaseException:
            os.unlink(tmp)
            raise
        entries = [(e.stat(), e.path) for e in os.scandir(folder) if e.name.endswith(".npy") and not e.name.startswith(".")]
        total = sum(st.st_size for st, _ in entries)
        if len(entries) > MAX_ENTRIES or total > MAX_TOTAL_BYTES:
            entries.sort(key=lambda e: e[0].st_mtime_ns)  # oldest first, down to 3/4 of both bounds
            while entries and (len(entries) > MAX_ENTRIES * 3 // 4 or total > MAX_TOTAL_BYTES * 3 // 4):
                st, gone = entries.pop(0)
                total -= st.st_size
                os.unlink(gone)
    except OSError:  # a read-only or full disk: the result is just not kept
        pass


def memoised(kind: str, key=None, max_bytes: int | None = None, as_tuple: bool = False):
    """Decorator: keep the result of a deterministic function (module doc).

    ``kind`` names the function in the key and the file name; ``key(*args, **kwargs)``
    returns what the result depends on (default: all the arguments); ``max_bytes``: the
    largest result stored (default :data:`MAX_ENTRY_BYTES`). The result must be a float,
    an int or a NumPy array of numbers; it is returned as that type (an array as one
    the caller owns). ``as_tuple``: the result is a tuple of floats, kept as an array and
    returned as a tuple of Python floats.
    """
    limit = MAX_ENTRY_BYTES if max_bytes is None else int(max_bytes)

    def decorate(func):
        @functools.wraps(func)
        def wrapper(*args, **kwargs):
            folder = cache_dir()
            if folder is None:  # "off" (or no folder): compute everything, as the module doc says
                return func(*args, **kwargs)
            h = hashlib.sha256(f"{kind};".encode())
            env = environment_digest()
            try:
                if env is None:
                    raise _Uncacheable("a module changed since the import")
                _encode(key(*args, **kwargs) if key is not None else (args, kwargs), h)
                h.update(env.encode())
            except _Uncacheable:
                return func(*args, **kwargs)
            name = f"{kind}-{h.hexdigest()[:40]}.npy"
            stored = _memory.get(name)
            if stored is None:
                stored = _read(folder / name)
            if stored is None:
                value = func(*args, **kwargs)
                stored = np.array(value)
                if stored.dtype.kind not in "biuf":
                    return value  # not a number: not kept
                if stored.nbytes <= limit:
                    _write(folder, folder / name, stored)
            if stored.ndim == 0:
                kept = stored
                stored = {"b": bool, "i": int, "u": int}.get(stored.dtype.kind, float)(stored)
            else:
                kept = stored.copy() if stored.nbytes <= MAX_ENTRY_BYTES else None  # a large one: the caller's
            if kept is not None:
                if name not in _memory and len(_memory) >= MAX_MEMORY_ENTRIES:
                    _memory.pop(next(iter(_memory)))
                _memory[name] = kept
            return tuple(float(x) for x in stored) if as_tuple else stored

        return wrapper

    return decorate
