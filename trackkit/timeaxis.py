"""The time axis of a recording: finite and strictly increasing, checked once for every reader.

Its own module so that a reader can check times without importing pandas
(:mod:`trackkit.trial` re-exports it).
"""

from __future__ import annotations

import numpy as np

from trackkit.errors import InputError


def check_time(t: np.ndarray, origin: str, *, column: str = "t_s") -> None:
    """Raise :class:`InputError` unless ``t`` is finite and strictly increasing.

    Examples
    --------
    >>> check_time(np.array([0.0, 1.0, 0.5]), "log.csv")
    Traceback (most recent call last):
    ...
    trackkit.errors.InputError: log.csv: expected strictly increasing 't_s', found 1 then 0.5 at row 3
    """
    bad = ~np.isfinite(t)
    if bad.any():
        row = int(np.argmax(bad))
        raise InputError(f"{origin}: expected finite {column!r}, found {t[row]} at row {row + 1}")
    steps = np.diff(t)
    if (steps <= 0).any():
        i = int(np.argmax(steps <= 0))
        raise InputError(
            f"{origin}: expected strictly increasing {column!r}, "
            f"found {t[i]:g} then {t[i + 1]:g} at row {i + 2}"
        )


__all__ = ["check_time"]
