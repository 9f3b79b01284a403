"""Output files: checked before any work is done, written through a private temporary.

Every file the package writes goes through :func:`check_output_path` (before the render,
so that a bad path costs nothing) and :func:`atomic_write` (a temporary made by
:func:`tempfile.mkstemp` in the target's folder — ``O_CREAT | O_EXCL``, an unpredictable
name, so a symlink planted beside the target is never written through — then one
:func:`os.replace`). Only a new name or an existing *regular* file is ever replaced: a
device, a folder, a FIFO, a socket or a symlink to one of them is refused, and so is
any of the run's input files.
"""
from __future__ import annotations

import os
import stat
import tempfile
from collections.abc import Callable, Iterable
from pathlib import Path

from ..errors import ParameterError

__all__ = ["AUDIO_FORMATS", "audio_format", "check_output_path", "refuse_special", "atomic_write"]

#: File-name endings of the audio files the package writes, and their libsndfile format.
AUDIO_FORMATS = {".wav": "WAV", ".flac": "FLAC", ".ogg": "OGG"}

_KINDS = ((stat.S_ISDIR, "a directory"), (stat.S_ISCHR, "a character device"), (stat.S_ISBLK, "a block device"),
          (stat.S_ISFIFO, "a FIFO"), (stat.S_ISSOCK, "a socket"))  # fmt: skip
_TEMP_PREFIX_CHARS = 64  # the temporary's name: "." + at most 64 characters of the target's + random + suffix


def audio_format(path: str | os.PathLike, field: str = "output") -> str:
    """The libsndfile format of an output name by its ending (``.wav``, ``.flac``, ``.ogg``).

    Raises
    ------
    ParameterError
        Any other ending (``.mp3`` included), naming ``field`` and the allowed endings.
    """
    suffix = Path(os.fspath(path)).suffix.lower()
    if suffix not in AUDIO_FORMATS:
        raise ParameterError(field, os.fspath(path), "a file name ending in " + ", ".join(AUDIO_FORMATS))
    return AUDIO_FORMATS[suffix]


def refuse_special(target: Path, field: str = "output") -> None:
    """Refuse a target that exists and is not a regular file (following symlinks)."""
    try:
        st = os.stat(target)
    except FileNotFoundError:
        return  # a new name (or a dangling symlink, which the rename replaces)
    except OSError as exc:
        raise ParameterError(field, str(target), f"a path that can be examined ({exc.strerror or exc})") from None
    for test, kind in _KINDS:
        if test(st.st_mode):
            raise ParameterError(field, str(target), f"a new file or an existing regular file; it is {kind}")
    if not stat.S_ISREG(st.st_mode):
        raise ParameterError(field, str(target), "a new file or an existing regular file")


def _name_max(directory: Path) -> int:
    try:
        return int(os.pathconf(directory, "PC_NAME_MAX"))
    except (OSError, ValueError, AttributeError):
        return 255


def check_output_path(path: object, field: str = "output", *, inputs: Iterable[str | os.PathLike] = (),
                      others: Iterable[tuple[str, Path]] = ()) -> Path:  # fmt: skip
    """Check an output path before any work: a file name (not too long for its file
    system) in an existing, writable folder; new or a regular file; none of ``inputs``
    (the files the run reads) and none of ``others`` (``(field, path)`` of the run's
    other outputs).

    Returns
    -------
    Path
        The target, ``~`` expanded.

    Raises
    ------
    ParameterError
        Naming ``field`` and what is allowed.
    """
    try:
        target = Path(os.fspath(path)).expanduser()
    except TypeError:
        raise ParameterError(field, path, "a file path (str or os.PathLike)") from None
    if target.name in ("", ".", "..") or os.fspath(path).endswith(os.sep):
        raise ParameterError(field, str(target), "a file path (not a directory)")
    directory = target.parent
    if not directory.exists():
        raise ParameterError(field, str(target), f"a path in an existing directory; {directory} does not exist")
    if not directory.is_dir():
        raise ParameterError(field, str(target), f"a path in a directory; {directory} is not a directory")
    if not os.access(directory, os.W_OK | os.X_OK):
        raise ParameterError(field, str(target), f"a path in a writable directory; {directory} is not writable")
    limit = _name_max(directory)
    if len(os.fsencode(target.name)) > limit:
        raise ParameterError(field, f"{target.name[:40]}… ({len(os.fsencode(target.name))} bytes)",
                             f"a file name of at most {limit} bytes (this file system's limit)")  # fmt: skip
    refuse_special(target, field)
    for item in inputs:
        if item is not None and _same_file(target, Path(item)):
            raise ParameterError(field, str(target), f"a file other than the input {item}")
    for other_field, other in others:
        if other is not None and _same_file(target, Path(other)):
            raise ParameterError(field, str(target), f"a file other than {other_field} ({other})")
    return target


def _same_file(a: Path, b: Path) -> bool:
    try:
        if os.path.samefile(a, b):
            return True
    except OSError:
        pass
    try:
        return a.expanduser().resolve() == b.expanduser().resolve()
    except (OSError, RuntimeError):
        return False


def _new_file_mode(target: Path) -> int:
    """Permissions for the new file: the existing target's, else 0o666 & ~umask."""
    try:
        return stat.S_IMODE(target.stat().st_mode)
    except OSError:
        pass
    umask = None
    try:  # Linux: read the umask without changing it (thread-safe)
        with open("/proc/self/status", encoding="ascii") as fh:
            for line in fh:
                if line.startswith("Umask:"):
                    umask = int(line.split()[1], 8)
                    break
    except (OSError, ValueError):
        pass
    if umask is None:
        umask = os.umask(0o022)
        os.umask(umask)
    return 0o666 & ~umask


def _fsync_dir(directory: Path) -> None:
    """Make the rename durable (best effort; not available on every platform)."""
    try:
        fd = os.open(directory, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def atomic_write(target: Path, write: Callable[[Path], None], *, suffix: str, field: str = "output") -> None:
    """Write ``target`` through a private temporary beside it: ``write(tmp)`` fills the
    temporary, which is fsynced and renamed onto the target (a regular file or a new
    name, checked again just before the rename). On any failure, ``KeyboardInterrupt``
    included, the temporary is removed and the target is untouched; the exception
    propagates."""
    directory = target.parent
    mode = _new_file_mode(target)
    try:
        fd, tmp_name = tempfile.mkstemp(dir=directory, prefix=f".{target.name[:_TEMP_PREFIX_CHARS]}.", suffix=suffix)
    except OSError as exc:
        raise ParameterError(field, str(target), f"a path in a writable directory ({exc.strerror or exc})") from None
    tmp = Path(tmp_name)
    try:
        os.close(fd)
        write(tmp)
        fd = os.open(tmp, os.O_RDWR)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)
        os.chmod(tmp, mode)
        refuse_special(target, field)  # the target may have changed while we wrote
        os.replace(tmp, target)
    except BaseException:
        try:
            tmp.unlink()
        except OSError:
            pass  # nothing more we can do; the original exception matters
        raise
    _fsync_dir(directory)
