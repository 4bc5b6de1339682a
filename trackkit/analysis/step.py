"""Pitch-up step response: rise, reach and settling time and overshoot of the on-board estimate.

Definitions (issue 3, reach time and interpolated settling issue 13):

* **Step instant**: the first sample whose ``pitch_ref`` takes the new target
  (the first sample whose command differs from the first sample's by more than
  ``1e-6`` deg); ``target_deg`` is the command there.
* **Initial level** ``y0``: mean ``pitch_est`` over the 0.3 s before the step
  instant (samples with ``t_step - 0.3 <= t < t_step``).
* **Window**: from the step instant while the command stays at the target.
* ``S = target - y0``. ``rise_time_s``: time from the first crossing of
  ``y0 + 0.1 S`` to the first crossing of ``y0 + 0.9 S`` (crossing instants
  linearly interpolated between samples). ``reach_time_s`` (the paper's
  pitch-up figure, "reaches each commanded angle within 0.75 s"): from the step
  instant to the first entry into the band ``target ± 0.05 |S|``.
  ``settling_time_s``: from the step instant to the last exit from that band
  (the band edge crossing after the last sample outside it). Both band
  crossings are interpolated linearly between the two samples either side
  (the instant ``|y - target|`` equals ``0.05 |S|``), not taken at the next
  sample. ``overshoot_pct = 100 max(0, (peak - target) / S)`` with ``peak`` the
  extreme estimate in the step's direction (0 when the response rises but
  stays below the target). Each is null where not reached: rise time and
  overshoot when 90 % of the step is never reached, reach time when the band
  is never entered, settling time when the estimate is still outside the band
  at the end of the window. Both are 0 when the estimate is inside the band
  at the step instant (and, for settling, stays inside).
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from trackkit.errors import InputError
from trackkit.results import Result
from trackkit.trial import Trial

DEFINITIONS = {
    "target_deg": "pitch_ref at the step instant (first sample with the new command)",
    "y0_deg": "mean pitch_est over the 0.3 s before the step instant",
    "rise_time_s": "10 % -> 90 % of (target - y0), crossings interpolated between samples; null if 90 % "
    "is never reached",
    "reach_time_s": "step instant -> first entry into target ± 5 % of |target - y0| (band edge crossing "
    "interpolated between samples); null if never entered",
    "settling_time_s": "step instant -> last exit from target ± 5 % of |target - y0| (band edge "
    "crossing after the last sample outside, interpolated between samples); null if still outside at "
    "the end of the window",
    "overshoot_pct": "100 max(0, (peak - target) / (target - y0)); 0 if it stays below the target, null "
    "if 90 % of the step is never reached",
    "window": "from the step instant while pitch_ref stays at the target",
}
PRE_S = 0.3
BAND = 0.05
"""Reach and settling band half-width, as a fraction of the step size."""


@dataclass(frozen=True)
class StepMetrics(Result):
    """What :func:`step_metrics` returns (the JSON of ``trackkit step``; definitions :data:`DEFINITIONS`)."""

    definitions = DEFINITIONS

    target_deg: float
    rise_time_s: float | None
    reach_time_s: float | None
    settling_time_s: float | None
    overshoot_pct: float | None
    step_instant_s: float
    y0_deg: float
    window_s: tuple[float, float]
    peak_deg: float | None


def _crossing(t: np.ndarray, y: np.ndarray, level: float, sign: float) -> float | None:
    z = sign * (y - level)
    idx = np.flatnonzero(z >= 0)
    if len(idx) == 0:
        return None
    k = int(idx[0])
    if k == 0 or z[k] == 0:
        return float(t[k])
    frac = -z[k - 1] / (z[k] - z[k - 1])
    return float(t[k - 1] + frac * (t[k] - t[k - 1]))


def _band_edge(t: np.ndarray, dev: np.ndarray, band: float, k: int) -> float:
    """Instant between samples ``k - 1`` and ``k`` where ``dev`` (the |error|) crosses ``band``."""
    if k == 0 or dev[k] == dev[k - 1]:
        return float(t[k])
    frac = (dev[k - 1] - band) / (dev[k - 1] - dev[k])
    return float(t[k - 1] + min(max(frac, 0.0), 1.0) * (t[k] - t[k - 1]))


def band_times(
    t_s: np.ndarray, y: np.ndarray, target: float, band: float
) -> tuple[float | None, float | None]:
    """Reach and settling instants of ``y`` into ``target ± band`` (the module's definitions).

    Returns ``(first entry, last exit)`` as times from ``t_s[0]`` (s), each None
    when not reached (never inside; still outside at the end).

    Examples
    --------
    >>> t = np.arange(0.0, 1.01, 0.1)
    >>> y = np.array([0, 5, 9.7, 10.6, 10.2, 9.9, 10, 10, 10, 10, 10])
    >>> [round(x, 4) for x in band_times(t, y, 10.0, 0.5)]
    [0.1957, 0.325]
    """
    t, dev = np.asarray(t_s, dtype=float), np.abs(np.asarray(y, dtype=float) - target)
    outside = dev > band
    if not outside.any():
        return 0.0, 0.0
    inside = np.flatnonzero(~outside)
    t0 = float(t[0])
    reach = _band_edge(t, dev, band, int(inside[0])) - t0 if len(inside) else None
    last = int(np.flatnonzero(outside)[-1])
    settle = _band_edge(t, dev, band, last + 1) - t0 if last < len(t) - 1 else None
    return reach, settle


def step_metrics(trial: Trial) -> StepMetrics:
    """Pitch-up step metrics of a telemetry trial (issue-3 keys).

    Returns
    -------
    StepMetrics
        ``target_deg``, ``rise_time_s``, ``reach_time_s``, ``settling_time_s``, ``overshoot_pct``
        plus ``step_instant_s``, ``y0_deg``, ``window_s`` and ``peak_deg``; the definitions are
        ``.definitions``.

    Examples
    --------
    >>> import pandas as pd
    >>> from trackkit.trial import make_trial
    >>> t = np.arange(0, 3, 0.01)
    >>> ref = np.where(t >= 1.0, 30.0, 0.0)
    >>> est = np.where(t >= 1.0, 30.0 * (1 - np.exp(-(t - 1.0) / 0.1)), 0.0)
    >>> tr = make_trial(pd.DataFrame({"t_s": t, "pitch_est_deg": est, "pitch_ref_deg": ref}))
    >>> m = step_metrics(tr)
    >>> round(m["rise_time_s"], 3), round(m["reach_time_s"], 3), m["overshoot_pct"]
    (0.22, 0.3, 0.0)
    """
    t = trial.t_s
    est = trial.column("pitch_est_deg")
    ref = trial.column("pitch_ref_deg")
    changed = np.flatnonzero(np.abs(ref - ref[0]) > 1e-6)
    if len(changed) == 0:
        raise InputError(f"{trial.origin}: expected a step in pitch_ref, found a constant {ref[0]:g} deg")
    k0 = int(changed[0])
    target = float(ref[k0])
    t0 = float(t[k0])
    pre = (t >= t0 - PRE_S) & (t < t0)
    if not pre.any():
        raise InputError(
            f"{trial.origin}: expected samples in the {PRE_S} s before the step at {t0:g} s, found none"
        )
    y0 = float(np.mean(est[pre]))
    leave = np.flatnonzero(np.abs(ref[k0:] - target) > 1e-6)
    k1 = k0 + int(leave[0]) if len(leave) else len(t)
    tw, yw = t[k0:k1], est[k0:k1]
    size = target - y0
    result = StepMetrics(
        target_deg=target,
        rise_time_s=None,
        reach_time_s=None,
        settling_time_s=None,
        overshoot_pct=None,
        step_instant_s=t0,
        y0_deg=y0,
        window_s=(t0, float(tw[-1])),
        peak_deg=None,
    )
    if abs(size) <= 1e-9:
        return result
    sign = 1.0 if size > 0 else -1.0
    t10 = _crossing(tw, yw, y0 + 0.1 * size, sign)
    t90 = _crossing(tw, yw, y0 + 0.9 * size, sign)
    reach, settle = band_times(tw, yw, target, BAND * abs(size))
    peak = float(yw.max() if sign > 0 else yw.min())
    return replace(
        result,
        rise_time_s=t90 - t10 if t10 is not None and t90 is not None else None,
        reach_time_s=reach,
        settling_time_s=settle,
        peak_deg=peak,
        overshoot_pct=max(0.0, 100.0 * (peak - target) / size) if t90 is not None else None,
    )


__all__ = ["BAND", "DEFINITIONS", "StepMetrics", "band_times", "step_metrics"]
