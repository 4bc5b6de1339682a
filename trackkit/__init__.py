"""trackkit: experiment data and video tracking for a palm-scale swim-and-breach robot.

The package turns every source of a trial (a tracked video, a telemetry log, a
simulation) into one :class:`trackkit.trial.Trial`, and analyses trials with
source-agnostic functions. See ``docs/conventions.md`` for units, frames and
sign conventions.

The Python API (:mod:`trackkit.api`) is available at the top level and is
imported on first use, so ``import trackkit`` (and the CLI's start-up) stays
light:

>>> import trackkit as tk
>>> tk.load_protocol("leap").name
'leap'
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

from trackkit.quiet import silence_opencv

__version__ = "0.1.0"

silence_opencv()  # before any trackkit module imports cv2


__all__ = [
    "SimResult",
    "TrackResult",
    "Trial",
    "__version__",
    "analyse_dyno",
    "bseries",
    "compare",
    "fit",
    "load_protocol",
    "load_robot",
    "read_telemetry",
    "read_trial",
    "simulate",
    "sine_metrics",
    "step_metrics",
    "tap_metrics",
    "track",
]
_API = frozenset(__all__) - {"__version__"}

if TYPE_CHECKING:  # pragma: no cover - for type checkers and editors only
    from trackkit.api import (
        SimResult,
        TrackResult,
        Trial,
        analyse_dyno,
        bseries,
        compare,
        fit,
        load_protocol,
        load_robot,
        read_telemetry,
        read_trial,
        simulate,
        sine_metrics,
        step_metrics,
        tap_metrics,
        track,
    )


def __getattr__(name: str) -> Any:
    """Import :mod:`trackkit.api` on first use of one of its names (PEP 562)."""
    if name in _API:
        value = getattr(importlib.import_module("trackkit.api"), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'trackkit' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_API))
