"""Video tracking: silhouette, rendering of synthetic videos, background, segmentation, association.

``from trackkit.vision import Tracker`` (the staged tracker of :mod:`trackkit.vision.track`) is
imported lazily, so that importing a light submodule does not load OpenCV and pandas.
"""

from typing import Any

__all__ = ["Tracker"]


def __getattr__(name: str) -> Any:
    if name == "Tracker":
        from trackkit.vision.track import Tracker

        return Tracker
    raise AttributeError(f"module 'trackkit.vision' has no attribute {name!r}")
