"""The one exception type for bad input.

Every reader and validator raises :class:`InputError` with a one-line message
that says what was expected, what was found and where. The CLI turns it into
that line on stderr and exit status 2, with no traceback.
"""

from __future__ import annotations

import functools
from pathlib import Path
from typing import Any


class InputError(ValueError):
    """Bad input from the user: a file, a field, an option value.

    The message speaks in the library's terms: a parameter by the name a Python
    caller gives it. The command line shows the option that set it instead
    (``--fps`` for ``fps``; :func:`trackkit.cli.common.cli_message`).

    Parameters
    ----------
    message : str
        One line: what was expected, what was found.
    param : str, optional
        The parameter the bad value came from (``"fps"``, ``"overrides"``): it
        leads the message, after ``where``.
    where : str, optional
        Where the value was read (a file, a trial's origin): first in the message.

    Examples
    --------
    >>> raise InputError("robot.toml: field 'motor.stall_torque_mNm': expected a number, found 'x'")
    Traceback (most recent call last):
    ...
    trackkit.errors.InputError: robot.toml: field 'motor.stall_torque_mNm': expected a number, found 'x'
    >>> exc = InputError("expected a positive frame rate, found -1", param="fps", where="clip.mp4")
    >>> str(exc), exc.param
    ('clip.mp4: fps: expected a positive frame rate, found -1', 'fps')
    """

    def __init__(self, message: str, *, param: str | None = None, where: str | None = None):
        self.detail = " ".join(str(message).split())
        self.param = param
        self.where = where
        super().__init__(": ".join(part for part in (where, param, self.detail) if part))

    def naming(self, param: str) -> str:
        """The message with ``param`` (e.g. a command-line option) in place of :attr:`param`.

        Examples
        --------
        >>> InputError("expected one of ['start', 'auto'], found 'x'", param="event").naming("--align")
        "--align: expected one of ['start', 'auto'], found 'x'"
        """
        if self.param is None:
            return str(self)
        return ": ".join(part for part in (self.where, param, self.detail) if part)

    def __reduce__(self) -> tuple[Any, ...]:
        """Pickle with ``param`` and ``where`` (errors cross process pools)."""
        return (functools.partial(type(self), param=self.param, where=self.where), (self.detail,))


class FieldError(InputError):
    """A config or options object refused at construction: which field, and why.

    Raised by the ``__post_init__`` of every config and options class, so an
    object built directly in Python is checked like one read from a file.
    ``field`` is the name inside the object (``None``: the object as a whole,
    for a rule between fields); :func:`trackkit.schema.build` adds the file and
    the field's full dotted path.

    Parameters
    ----------
    owner : str
        The class (``"Motor"``).
    field : str or None
        The field (``"stall_torque_mNm"``, ``"cd[2]"``), None for the whole object.
    problem : str
        What was expected and what was found.

    Examples
    --------
    >>> raise FieldError("Motor", "stall_torque_mNm", "expected a positive torque, found -5")
    Traceback (most recent call last):
    ...
    trackkit.errors.FieldError: Motor: field 'stall_torque_mNm': expected a positive torque, found -5
    """

    def __init__(self, owner: str, field: str | None, problem: str):
        super().__init__(f"{owner}: field '{field}': {problem}" if field else f"{owner}: {problem}")
        self.owner, self.field, self.problem = owner, field, problem

    def __reduce__(self):  # picklable across the batch's worker processes
        return (type(self), (self.owner, self.field, self.problem))


def where(path: str | Path | None, detail: str | None = None) -> str:
    """Format a location for an error message: ``file`` or ``file: detail``.

    Examples
    --------
    >>> where("log.csv", "row 12")
    'log.csv: row 12'
    """
    text = str(path) if path is not None else "<input>"
    return f"{text}: {detail}" if detail else text


class Interrupted(KeyboardInterrupt):
    """A run stopped by a signal (SIGINT or SIGTERM), with what was finished and kept.

    The CLI prints ``interrupted by SIGNAL: <message>`` as one line on stderr and
    exits with status 128 + the signal number (130 for SIGINT, 143 for SIGTERM).

    Parameters
    ----------
    message : str
        What was finished and what was kept (one line).
    signum : int
        The signal (``signal.SIGINT`` by default).

    Examples
    --------
    >>> exc = Interrupted("3 of 10 jobs finished", signum=15)
    >>> exc.signum, str(exc)
    (15, '3 of 10 jobs finished')
    """

    def __init__(self, message: str = "", *, signum: int = 2):
        super().__init__(" ".join(str(message).split()))
        self.signum = signum
