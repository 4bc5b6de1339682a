"""Child processes that never outlive the command that started them.

A job or a decoder running in a child process must end with its parent: on
Ctrl-C and SIGTERM the parent terminates it (:func:`stop`), and if the parent
itself is killed outright (SIGKILL, an abort) the kernel sends the child SIGKILL
(:func:`die_with_parent`, Linux ``prctl(PR_SET_PDEATHSIG)``), so no orphan is left
busy in the background. :func:`run_isolated` runs many calls that way, each in a
process of its own, so one that crashes its process fails alone.
"""

from __future__ import annotations

import ctypes
import functools
import multiprocessing
import os
import signal
import sys
import threading
from collections.abc import Callable, Iterator, Sequence
from multiprocessing.connection import Connection
from multiprocessing.connection import wait as wait_ready
from multiprocessing.process import BaseProcess
from typing import Any, cast

from trackkit.errors import Interrupted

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
        if threading.current_thread() is threading.main_thread():
            for sig in self._SIGNALS:
                self._previous[sig] = signal.signal(sig, self._record)
        return self

    def check(self, detail: str = "") -> None:
        """Raise :class:`~trackkit.errors.Interrupted` if a signal came since the last check."""
        if self.pending is not None:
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


def _isolated_child(func: Callable[[Any], Any], arg: Any, conn: Any) -> None:
    die_with_parent()
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the parent decides; it stops us with SIGTERM
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    try:
        conn.send((True, func(arg)))
    except Exception as exc:  # sent back as the call's failure
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else ""
        conn.send((False, (type(exc).__name__, first)))
    conn.close()


def run_isolated(
    func: Callable[[Any], Any], args: Sequence[Any], workers: int
) -> Iterator[tuple[int, bool, Any]]:
    """Call ``func(arg)`` for each arg, each in a child process of its own, ``workers`` at a time.

    Yields ``(index, ok, value)`` as calls end, in the order they end: ``value`` is
    the return value when ``ok``, else ``(exception type name, first line)`` for a
    call that raised, or ``("died", how)`` for one whose process ended without an
    answer (an abort, a segfault, ``os._exit``). ``func`` and its results must
    pickle; ``func`` must be importable (a module-level function). On any
    exception in the caller (Ctrl-C, SIGTERM) the running children are
    terminated before it propagates.

    Examples
    --------
    >>> sorted(run_isolated(abs, [-2, 3], workers=2))
    [(0, True, 2), (1, True, 3)]
    """
    methods = multiprocessing.get_all_start_methods()
    ctx = multiprocessing.get_context("fork") if "fork" in methods else multiprocessing.get_context("spawn")
    queue = list(enumerate(args))
    running: dict[Any, tuple[int, BaseProcess]] = {}  # parent end of the pipe -> (index, process)
    try:
        while queue or running:
            while queue and len(running) < max(1, workers):
                index, arg = queue.pop(0)
                receiver, sender = ctx.Pipe(duplex=False)
                proc = ctx.Process(target=_isolated_child, args=(func, arg, sender))  # may start children
                proc.start()
                sender.close()  # the child holds the only write end: EOF when it dies
                running[receiver] = (index, proc)
            for ready in wait_ready(list(running)):
                receiver = cast(Connection, ready)  # wait() returns some of the Connections it was given
                index, done = running.pop(receiver)
                try:
                    ok, value = receiver.recv()
                except (EOFError, OSError):
                    ok, value = False, ("died", exit_description(None))
                receiver.close()
                done.join()
                if not ok and value[0] == "died":
                    value = ("died", exit_description(done.exitcode))
                yield index, ok, value
    finally:
        stop([proc for _, proc in running.values()])
        for receiver in running:
            receiver.close()


_ACTIVE: list[DeferredSignals] = []


def deferring_signals(what: str) -> Callable[[Callable[..., Any]], Callable[..., Any]]:
    """Decorator: run the function inside :class:`DeferredSignals`; it calls :func:`check_signals`.

    For loops that call into C code with Python callbacks (pymunk): the loop calls
    :func:`check_signals` at a safe point, and a Ctrl-C or SIGTERM that came
    meanwhile stops the run there with :class:`~trackkit.errors.Interrupted`.
    """
    def wrap(func: Callable[..., Any]) -> Callable[..., Any]:
        @functools.wraps(func)
        def inner(*args: Any, **kwargs: Any) -> Any:
            with DeferredSignals(what) as signals:
                _ACTIVE.append(signals)
                try:
                    return func(*args, **kwargs)
                finally:
                    _ACTIVE.pop()

        return inner

    return wrap


def check_signals(detail: str = "") -> None:
    """Raise :class:`~trackkit.errors.Interrupted` if a signal came since the last check (see above).

    Examples
    --------
    >>> check_signals()  # outside any deferring function: nothing to do
    """
    if _ACTIVE:
        _ACTIVE[-1].check(detail)
