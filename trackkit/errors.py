"""The one exception type for bad input.

Every reader and validator raises :class:`InputError` with a one-line message
that says what was expected, what was found and where. The CLI turns it into
that line on stderr and exit status 2, with no traceback.
"""

from __future__ import annotations

from pathlib import Path


class InputError(ValueError):
    """Bad input from the user: a file, a field, an option value.

    Parameters
    ----------
    message : str
        One line: what was expected, what was found, where.

    Examples
    --------
    >>> raise InputError("robot.toml: field 'motor.stall_torque_mNm': expected a number, found 'x'")
    Traceback (most recent call last):
    ...
    trackkit.errors.InputError: robot.toml: field 'motor.stall_torque_mNm': expected a number, found 'x'
    """

    def __init__(self, message: str):
        super().__init__(" ".join(str(message).split()))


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
