"""Child processes that never outlive the command that started them.

A job or a decoder running in a child process must end with its parent: on
Ctrl-C and SIGTERM the parent terminates it (:func:`stop`), and if the parent
itself is killed outright (SIGKILL, an abort) the kernel sends the child SIGKILL
(:func:`die_with_parent`, Linux ``prctl(PR_SET_PDEATHSIG)``), so no orphan is left
busy in the background.
"""

from __future__ import annotations

import ctypes
import os
import signal
import sys
from multiprocessing.process import BaseProcess

_PR_SET_PDEATHSIG = 1


def die_with_parent() -> None:
    """In a child process: ask the kernel for SIGKILL when the parent dies (Linux; elsewhere a no-op).

    Call it first thing in the child. If the parent is already gone (a race with
    the fork), the child exits at once.

    Examples
    --------
    >>> die_with_parent()  # in the test process: harmless, the parent is alive
    """
    if not sys.platform.startswith("linux"):
        return
    parent = os.getppid()
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(_PR_SET_PDEATHSIG, signal.SIGKILL, 0, 0, 0)
    except (OSError, AttributeError):  # no libc symbol: best effort
        return
    if os.getppid() != parent:
        os._exit(1)


def stop(processes: list[BaseProcess], *, grace_s: float = 2.0) -> None:
    """Terminate child processes (SIGTERM, then SIGKILL after ``grace_s``) and reap them."""
    for proc in processes:
        if proc.is_alive():
            proc.terminate()
    for proc in processes:
        proc.join(grace_s)
        if proc.is_alive():
            proc.kill()
            proc.join()


def exit_description(exitcode: int | None) -> str:
    """How a child process ended, in words.

    Examples
    --------
    >>> exit_description(-6)
    'killed by SIGABRT'
    >>> exit_description(3)
    'exit status 3'
    """
    if exitcode is None:
        return "still running"
    if exitcode < 0:
        try:
            return f"killed by {signal.Signals(-exitcode).name}"
        except ValueError:
            return f"killed by signal {-exitcode}"
    return f"exit status {exitcode}"


class DeferredSignals:
    """Hold SIGINT and SIGTERM until a safe point, where they raise :class:`~trackkit.errors.Interrupted`.

    An exception raised inside a C callback (pymunk's velocity and collision
    functions) is printed as "Exception ignored" and lost, so a Ctrl-C there
    would let the run go on. Inside this context the signals only record
    themselves; :meth:`check`, called where an exception can propagate (e.g.
    once per controller tick), raises. On leaving the context the previous
    handlers come back, and a signal not yet raised is raised then.

    Examples
    --------
    >>> with DeferredSignals() as signals:
    ...     signals.check()  # nothing pending
    """

    _SIGNALS = (signal.SIGINT, signal.SIGTERM)

    def __init__(self, what: str = "the run was stopped") -> None:
        self.what = what
        self.pending: int | None = None
        self._previous: dict[int, object] = {}

    def _record(self, signum: int, frame: object) -> None:
        self.pending = signum

    def __enter__(self) -> DeferredSignals:
        import threading

        if threading.current_thread() is threading.main_thread():
            for sig in self._SIGNALS:
                self._previous[sig] = signal.signal(sig, self._record)
        return self

    def check(self, detail: str = "") -> None:
        """Raise :class:`~trackkit.errors.Interrupted` if a signal came since the last check."""
        if self.pending is not None:
            from trackkit.errors import Interrupted

            signum, self.pending = self.pending, None
            raise Interrupted(
                f"{self.what}{' ' + detail if detail else ''}; nothing was written", signum=signum
            )

    def __exit__(self, *exc: object) -> None:
        for sig, handler in self._previous.items():
            signal.signal(sig, handler)  # type: ignore[arg-type]
        self._previous.clear()
        if exc[0] is None:
            self.check()
