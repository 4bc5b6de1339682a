"""Image scale: a given px/mm, a two-point calibration file (a ruler), or none.

Calibration file (TOML or JSON): two image points and their distance::

    points_px = [[102.5, 410.0], [902.0, 412.5]]
    distance_mm = 500.0

Without either, the tracker measures the body length in pixels from the video
(see :mod:`trackkit.vision.track`).
"""

from __future__ import annotations

import json
import math
from pathlib import Path

from trackkit.errors import InputError
from trackkit.schema import read_toml


def read_calibration(path: str | Path) -> float:
    """Pixels per millimetre from a two-point calibration file.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> p = pathlib.Path(tempfile.mkdtemp()) / "c.toml"
    >>> _ = p.write_text("points_px = [[0, 0], [300, 400]]\\ndistance_mm = 250.0\\n")
    >>> read_calibration(p)
    2.0
    """
    path = Path(path)
    if not path.is_file():
        raise InputError("expected a calibration file, found nothing there", param="calib", where=str(path))
    if path.suffix.lower() == ".json":
        try:
            data = json.loads(path.read_text(encoding="utf-8"))
        except (OSError, ValueError) as exc:
            raise InputError(f"{path}: expected JSON, found {type(exc).__name__}: {exc}") from None
    else:
        data = read_toml(path)
    fields = data if isinstance(data, dict) else {}
    try:
        (xa, ya), (xb, yb) = [(float(p[0]), float(p[1])) for p in fields["points_px"]]
        dist = float(fields["distance_mm"])
    except (KeyError, TypeError, ValueError, IndexError):
        raise InputError(
            f"{path}: expected points_px = [[x, y], [x, y]] and distance_mm = number, found {data!r}"
        ) from None
    length_px = math.hypot(xb - xa, yb - ya)
    if not (dist > 0 and length_px > 0):
        raise InputError(f"{path}: expected two distinct points and distance_mm > 0, found {data!r}")
    return length_px / dist
