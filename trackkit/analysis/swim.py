"""Top-view swimming metrics of any trial (tracked video or simulation).

The trial needs ``t_s``, ``x_mm``, ``y_mm`` (the body reference point in the
horizontal plane) and, for the turn rate, ``heading_deg`` (unwrapped; without it
the direction of travel is used). Velocities and rates come from the smoother of
:mod:`trackkit.analysis.kinematics`.

Definitions (also returned in ``definitions``):

* ``max_speed_bl_s``: largest smoothed speed of the reference point.
* ``mean_speed_bl_s``: time average of the smoothed speed (trapezoidal) over the track.
* ``max_turn_rate_deg_s``: largest magnitude of the smoothed rate of the body heading.
* ``min_turn_radius_bl``: smallest radius of curvature of the smoothed path,
  ``|v|³ / |vx ay − vy ax|``, over the samples moving at least 20 % of the maximum
  speed (a body at rest has no meaningful radius).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from trackkit.analysis.kinematics import Smoother, kinematics, smooth_series
from trackkit.errors import InputError
from trackkit.results import Result, not_json, with_definitions
from trackkit.trial import Trial, require_columns

KEYS = ("max_speed_bl_s", "mean_speed_bl_s", "max_turn_rate_deg_s", "min_turn_radius_bl")

#: Samples slower than this fraction of the maximum speed are left out of the turn radius.
RADIUS_MIN_SPEED_FRACTION = 0.2


def definitions(smoother: Smoother, heading_from: str) -> dict[str, str]:
    """How each top-view metric is measured."""
    sm = f"Savitzky-Golay window {smoother.window} samples, degree {smoother.polyorder}"
    return {
        "max_speed_bl_s": f"largest smoothed speed of the reference point ({sm}), body lengths per second",
        "mean_speed_bl_s": "time average of the smoothed speed over the track, body lengths per second",
        "max_turn_rate_deg_s": f"largest |d heading/dt| of the smoothed {heading_from}, degrees per second",
        "min_turn_radius_bl": "smallest radius of curvature |v|^3/|vx ay - vy ax| of the smoothed path "
        f"where the speed is at least {RADIUS_MIN_SPEED_FRACTION:.0%} of its maximum, body lengths",
        "reference_point": "body reference point = hull outline centroid (top view)",
    }


@dataclass(frozen=True)
class TopMetrics(Result):
    """What :func:`swim_metrics` returns: the keys :data:`KEYS`.

    ``definitions`` (:func:`definitions`) is worded from the smoother and the
    heading source the run used, kept as attributes outside the JSON.
    """

    max_speed_bl_s: float = math.nan
    mean_speed_bl_s: float = math.nan
    max_turn_rate_deg_s: float = math.nan
    min_turn_radius_bl: float = math.nan
    smoother: Smoother = not_json(default_factory=Smoother)
    heading_from: str = not_json(default="body heading (heading_deg)")

    @property
    def definitions(self) -> dict[str, str]:  # type: ignore[override]
        """How each metric was measured in this run (:func:`definitions`)."""
        return definitions(self.smoother, self.heading_from)


def swim_metrics(trial: Trial, *, body_length_mm: float, smoother: Smoother | None = None) -> TopMetrics:
    """Swimming metrics of a top-view trial: :class:`TopMetrics` (keys :data:`KEYS`).

    Examples
    --------
    >>> import pandas as pd
    >>> from trackkit.trial import make_trial
    >>> t = np.arange(0, 1.0, 0.01)
    >>> w = np.radians(90.0)                 # 90 deg/s on a 100 mm circle
    >>> df = pd.DataFrame({"t_s": t, "x_mm": 100 * np.cos(w * t), "y_mm": 100 * np.sin(w * t),
    ...                    "heading_deg": 90.0 + 90.0 * t})
    >>> m = swim_metrics(make_trial(df, view="top"), body_length_mm=50.0)
    >>> round(m["max_turn_rate_deg_s"], 6), round(m["min_turn_radius_bl"], 2), round(m["max_speed_bl_s"], 4)
    (90.0, 2.0, 3.1416)
    """
    if body_length_mm is None or not body_length_mm > 0:
        raise InputError(f"{trial.origin}: expected a positive body length in mm, found {body_length_mm}")
    require_columns(trial.data, ["t_s", "x_mm", "y_mm"], trial.origin)
    sm = smoother or Smoother()
    bl = float(body_length_mm)
    data = trial.data.drop(columns=[c for c in ("z_mm",) if c in trial.data])
    kin = kinematics(type(trial)(data, trial.meta), body_length_mm=bl, smoother=sm)
    t = trial.t_s
    speed = kin["speed_m_s"].to_numpy()
    vx, vy = kin["vx_m_s"].to_numpy(), kin["vy_m_s"].to_numpy()
    ax, ay = kin["ax_m_s2"].to_numpy(), kin["ay_m_s2"].to_numpy()
    if "turn_rate_deg_s" in kin:
        rate = kin["turn_rate_deg_s"].to_numpy()
        heading_from = "body heading (heading_deg)"
    else:
        course = np.degrees(np.unwrap(np.arctan2(vy, vx)))
        rate = smooth_series(t, course, smoother=sm, deriv=1)
        heading_from = "direction of travel (no heading_deg column)"
    out: dict[str, Any] = {}
    vmax = float(np.nanmax(speed))
    out["max_speed_bl_s"] = vmax * 1000.0 / bl
    if len(t) > 1 and t[-1] > t[0]:
        out["mean_speed_bl_s"] = float(np.trapezoid(speed, t) / (t[-1] - t[0])) * 1000.0 / bl
    out["max_turn_rate_deg_s"] = float(np.nanmax(np.abs(rate)))
    moving = speed >= RADIUS_MIN_SPEED_FRACTION * vmax
    cross = np.abs(vx * ay - vy * ax)
    with np.errstate(divide="ignore", invalid="ignore"):
        radius_m = np.where(moving & (cross > 0), speed**3 / cross, np.inf)
    if np.isfinite(radius_m).any():
        out["min_turn_radius_bl"] = float(np.min(radius_m)) * 1000.0 / bl
    return TopMetrics(**out, smoother=sm, heading_from=heading_from)


def top_metrics(trial: Trial, **options: Any) -> dict[str, Any]:
    """:func:`swim_metrics` as its JSON, with ``definitions``, in a dict the caller may edit.

    The form the video tracker builds its ``metrics`` from; new code uses
    :func:`swim_metrics` (options are the same).
    """
    return with_definitions(swim_metrics(trial, **options))
