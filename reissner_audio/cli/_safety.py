"""What the command line does when it is stopped: SIGTERM and SIGHUP like Ctrl-C, a closed
pipe like standard Unix tools (docs/hostile-inputs.md).

SIGINT raises ``KeyboardInterrupt`` in Python; :func:`signals_as_interrupts` makes SIGTERM
and SIGHUP raise :class:`Terminated`, a ``KeyboardInterrupt``, so that every clean-up
already written for Ctrl-C (``write_wav``'s and the CSV's temporaries, ``compare``'s
staging folder, ``validate``'s temporary folders) runs for them too. The process then
exits ``128 + signal number`` (130, 143, 129), as a shell reports a process the signal
killed.
"""
from __future__ import annotations

import contextlib
import os
import signal
import sys
import threading
from collections.abc import Iterator

__all__ = ["Terminated", "signals_as_interrupts", "silence_stdout", "exit_code"]

#: Signals handled like SIGINT (those that exist on this platform).
SIGNALS = tuple(getattr(signal, n) for n in ("SIGTERM", "SIGHUP") if hasattr(signal, n))


class Terminated(KeyboardInterrupt):
    """SIGTERM or SIGHUP arrived; ``signum`` says which."""

    def __init__(self, signum: int) -> None:
        super().__init__(signum)
        self.signum = int(signum)

    @property
    def signal_name(self) -> str:
        return signal.Signals(self.signum).name


def _raise(signum: int, frame) -> None:  # noqa: ARG001 - the handler's signature
    raise Terminated(signum)


@contextlib.contextmanager
def signals_as_interrupts() -> Iterator[None]:
    """Within the block, SIGTERM and SIGHUP raise :class:`Terminated` (main thread only;
    elsewhere, e.g. ``main()`` called from a worker thread, nothing changes). The previous
    handlers come back afterwards."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = {}
    try:
        for s in SIGNALS:
            previous[s] = signal.signal(s, _raise)
        yield
    finally:
        for s, h in previous.items():
            signal.signal(s, h)


def exit_code(exc: KeyboardInterrupt) -> int:
    """128 + the signal number: 143 for SIGTERM, 129 for SIGHUP, 130 for SIGINT."""
    return 128 + (exc.signum if isinstance(exc, Terminated) else int(signal.SIGINT))


def silence_stdout() -> None:
    """After a ``BrokenPipeError`` (``reissner-audio info --json | head``): point stdout at
    /dev/null so that the interpreter's final flush does not complain again."""
    try:
        fd = os.open(os.devnull, os.O_WRONLY)
        os.dup2(fd, sys.stdout.fileno())
        os.close(fd)
    except (OSError, ValueError, AttributeError):  # stdout is no file (captured by a test)
        pass
