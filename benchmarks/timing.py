"""The timing helpers the benchmark scripts share: median wall times of repeated calls."""

from __future__ import annotations

import statistics
import time
from collections.abc import Callable
from typing import Any


def median_time(func: Callable[[], Any], repeats: int) -> float:
    """Median wall time in seconds of ``repeats`` calls of ``func()``.

    Examples
    --------
    >>> median_time(lambda: None, 3) >= 0.0
    True
    """
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        func()
        times.append(time.perf_counter() - start)
    return statistics.median(times)


def median_times_interleaved(funcs: dict[str, Callable[[], Any]], repeats: int) -> dict[str, float]:
    """Median wall time in seconds of each function, called round-robin ``repeats`` times.

    Interleaving makes a load change on a shared machine hit every function alike, so their
    ratios hold even when the absolute times do not.

    Examples
    --------
    >>> sorted(median_times_interleaved({"a": lambda: None, "b": lambda: None}, 3))
    ['a', 'b']
    """
    times: dict[str, list[float]] = {name: [] for name in funcs}
    for _ in range(repeats):
        for name, func in funcs.items():
            start = time.perf_counter()
            func()
            times[name].append(time.perf_counter() - start)
    return {name: statistics.median(t) for name, t in times.items()}
