"""Impulsive-disturbance (tap) rejection: detect taps from gyro spikes, excursion and recovery per tap.

Definitions (issue 3):

* **Tap detection** (:func:`detect_taps`): a tap is a sudden jump in pitch rate,
  far steeper than the body's own oscillation. The sharpness
  (:func:`sharpness`: change of the angular acceleration between consecutive
  intervals times the median interval, small for any smooth oscillation however
  large, and for dropped packets) is compared with
  ``max(min_jump_deg_s, median + k_sigma · s)``, ``s`` a robust scale (1.4826 ·
  median absolute deviation). Samples above it within ``refractory_s`` of each
  other are one tap. Its onset is the first sample ``k`` above the threshold;
  the tap time is the time of the **last sample before the larger rate jump**
  ``|ω_j - ω_{j-1}|`` of ``j ∈ {k, k+1}`` (within one sample of the impact
  whichever side of it the sensor sampled, and not moved by the controller's
  reaction later in the spike). Rate changes out of a saturated gyro sample
  (the int16 rail) are not measured motion and are ignored.
* **Schedule check**: with a protocol, the planned instants are the start of
  the tap phase (its first sample) plus ``Phase.tap_times_s``; each detected tap
  is matched to the nearest planned one (``schedule.offsets_s``); detections
  more than ``match_s`` (0.1 s) from any planned tap are listed as
  ``unscheduled_s``, planned taps without a detection as ``missed_s``.
* **Counted taps** (issue 13): with a protocol only the scheduled (matched)
  taps are counted in ``tap_times_s``, ``max_excursion_deg``, ``recovery_s``
  and ``reduction_factor``; the unscheduled ones are measured the same way and
  listed apart under ``unscheduled`` (same keys). None on the schedule is an
  input error. Without a protocol every detected tap counts.
* **Per tap** (issue 13), over the interval from the tap to the next detected
  tap (scheduled or not: an extra knock ends the response to the previous
  one), the end of the tap's phase, or the end of the log, whichever is first:

  - ``rest_deg``: the **pre-tap resting value**, the median ``pitch_est``
    over the ``rest_s`` (0.1 s) up to and including the tap sample (after the
    previous tap). Never ``pitch_ref``: a body resting away from its
    reference (the uncontrolled pivot at its 22.4° static tilt) swings about
    where it rests. 0.1 s is ten samples at the robot's 100 Hz log (robust to
    one bad sample) and short against the pivot's swing period, so a response
    still ringing from an earlier tap is not averaged away.
    ``rest_spread_deg`` is the range of ``pitch_est`` over that window: more
    than ``band_deg`` means the body was not at rest, and the tap gets a
    ``warnings`` entry (its figures are relative to a moving start).
  - ``max_excursion_deg`` = max ``|pitch_est - rest_deg|`` over the interval.
  - ``recovery_s``: time from the tap to the last entry into ``rest_deg ±
    band_deg`` (the band edge crossing after the last sample outside,
    interpolated between samples as in :func:`trackkit.analysis.step.band_times`),
    counted only if the response then stays inside for at least ``hold_s``
    (0.3 s) before the interval ends; 0 when it never leaves the band; null
    otherwise (a response still ringing at the next tap, whose passages
    through the band are shorter than the hold, has no recovery time).
* ``reduction_factor`` (with a baseline) = the baseline's largest counted
  per-tap excursion / this log's largest.

``sim paper`` measures its tap rows with :func:`tap_metrics` too
(:func:`sim2d.paper.tap_excursions_deg`), so the two share this definition.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from trackkit.analysis.step import band_times
from trackkit.config import Protocol
from trackkit.errors import InputError
from trackkit.results import Result, omit_none
from trackkit.trial import Trial

REST_S = 0.1
"""Pre-tap window (s) whose median pitch is the resting value."""
HOLD_S = 0.3
"""Time (s) the response must stay inside the band for a recovery to count."""

DEFINITIONS = {
    "tap_times_s": "last sample before the rate jump at the onset of each gyro spike (t_s of the log); "
    "with a protocol only the scheduled (matched) taps, the others under 'unscheduled'",
    "interval": "from the tap to the next detected tap, the end of the tap's phase or the end of the log, "
    "whichever is first",
    "rest_deg": "per tap, median pitch_est over the rest_s up to and including the tap sample (the pre-tap "
    "resting value; never pitch_ref)",
    "rest_spread_deg": "per tap, max - min pitch_est over the rest window; above band_deg the tap is "
    "warned about (not at rest before it)",
    "max_excursion_deg": "per tap, max |pitch_est - rest_deg| over the interval",
    "recovery_s": "per tap, time from the tap to the last entry into rest_deg ± band_deg (crossing "
    "interpolated), if it then stays inside for at least hold_s before the interval ends; 0 if never "
    "outside, null otherwise",
    "reduction_factor": "baseline's largest counted max_excursion_deg / this log's largest",
}


@dataclass(frozen=True)
class TapSet(Result):
    """Per-tap figures, one list entry per tap (the module docstring's definitions)."""

    tap_times_s: tuple[float, ...]
    rest_deg: tuple[float, ...]
    rest_spread_deg: tuple[float, ...]
    max_excursion_deg: tuple[float, ...]
    recovery_s: tuple[float | None, ...]

    def select(self, keep: list[bool]) -> TapSet:
        """The taps where ``keep`` is True."""
        return TapSet(*(tuple(v for v, k in zip(vals, keep, strict=True) if k) for vals in self.values()))


@dataclass(frozen=True)
class TapSchedule(Result):
    """The detected taps against the protocol's plan (``schedule`` in the JSON)."""

    planned_s: tuple[float, ...]
    offsets_s: tuple[float | None, ...]
    unscheduled_s: tuple[float, ...]
    missed_s: tuple[float, ...]
    all_matched: bool


@dataclass(frozen=True)
class TapDetection(Result):
    """Largest rate jump of every detected tap and the detection threshold (``detection``)."""

    jump_deg_s: tuple[float, ...]
    threshold_deg_s: float


@dataclass(frozen=True, kw_only=True)
class TapMetrics(Result):
    """What :func:`tap_metrics` returns (the JSON of ``trackkit taps``; definitions :data:`DEFINITIONS`).

    The counted taps' per-tap lists come first (as :class:`TapSet`); ``schedule``
    and ``unscheduled`` are there with a protocol, ``baseline`` (the uncontrolled
    run's own metrics) and ``reduction_factor`` with a baseline.
    """

    definitions = DEFINITIONS

    tap_times_s: tuple[float, ...]
    rest_deg: tuple[float, ...]
    rest_spread_deg: tuple[float, ...]
    max_excursion_deg: tuple[float, ...]
    recovery_s: tuple[float | None, ...]
    band_deg: float
    hold_s: float
    rest_s: float
    schedule: TapSchedule | None = omit_none()
    detection: TapDetection
    unscheduled: TapSet | None = omit_none()
    baseline: TapMetrics | None = omit_none()
    reduction_factor: float | None = omit_none()
    warnings: tuple[str, ...] = ()


def rate_jumps(trial: Trial) -> np.ndarray:
    """``|ω_k - ω_{k-1}|`` of the pitch rate (°/s), 0 for the first sample."""
    rate = trial.column("pitch_rate_deg_s")
    jumps = np.zeros_like(rate)
    jumps[1:] = np.abs(np.diff(rate))
    return jumps


def sharpness(trial: Trial) -> np.ndarray:
    """How abruptly the rate jumps: ``|a_k - a_{k-1}| · median(dt)`` (°/s), 0 for the first two samples.

    ``a_k = (ω_k - ω_{k-1}) / (t_k - t_{k-1})`` is the angular acceleration over
    each interval. A smooth oscillation, however large, changes it only slowly
    (and a dropped packet merely averages it over the gap), so this stays small;
    a tap (a jump in rate within one or two samples) makes it as large as the
    jump itself.
    """
    rate = trial.column("pitch_rate_deg_s")
    t = trial.t_s
    out = np.zeros_like(rate)
    if len(rate) > 2:
        dt = np.diff(t)
        accel = np.diff(rate) / dt  # angular acceleration over each interval, gap-proof
        out[2:] = np.abs(np.diff(accel)) * float(np.median(dt))
    return out


def gyro_saturated(trial: Trial) -> np.ndarray:
    """Samples where a raw gyro count sits on an int16 rail (all False without ``g*_counts``)."""
    sat = np.zeros(len(trial.data), dtype=bool)
    for name in ("gx_counts", "gy_counts", "gz_counts"):
        if name in trial.data.columns:
            c = trial.column(name)
            sat |= (c >= 32767) | (c <= -32768)
    return sat


def detect_taps(
    trial: Trial,
    *,
    min_jump_deg_s: float = 20.0,
    k_sigma: float = 12.0,
    refractory_s: float = 0.3,
) -> dict[str, Any]:
    """Find taps as isolated steep jumps of the pitch rate (see the module docstring).

    Returns
    -------
    dict
        ``tap_times_s``, ``tap_index`` (sample of each tap time), ``jump_deg_s``
        (largest jump of each), ``threshold_deg_s``.
    """
    t = trial.t_s
    jumps = rate_jumps(trial)
    sharp = sharpness(trial)
    sat = gyro_saturated(trial)
    if sat.any():  # ignore rate changes out of a railed sample; a jump into the rail still counts
        prior = np.zeros_like(sat)
        prior[1:] |= sat[:-1]
        prior[2:] |= sat[:-2]
        sharp = np.where(prior, 0.0, sharp)
        jumps = np.where(np.r_[False, sat[:-1]], 0.0, jumps)
    med = float(np.median(sharp[2:])) if len(sharp) > 2 else 0.0
    scale = 1.4826 * float(np.median(np.abs(sharp[2:] - med))) if len(sharp) > 2 else 0.0
    threshold = max(min_jump_deg_s, med + k_sigma * scale)
    above = np.flatnonzero(sharp > threshold)
    clusters: list[list[int]] = []
    for k in above.tolist():
        if clusters and t[k] - t[clusters[-1][-1]] <= refractory_s:
            clusters[-1].append(k)
        else:
            clusters.append([k])
    index, peak = [], []
    for cl in clusters:
        onset = cl[0]
        best = max(range(onset, min(onset + 2, len(jumps))), key=lambda k: jumps[k])
        index.append(max(best - 1, 0))
        peak.append(float(jumps[best]))
    return {
        "tap_times_s": [float(t[k]) for k in index],
        "tap_index": index,
        "jump_deg_s": peak,
        "threshold_deg_s": threshold,
    }


def scheduled_taps_s(trial: Trial, protocol: Protocol) -> list[float]:
    """Planned tap instants in the log's time: first sample of each tap phase + its tap times."""
    phase = trial.data["phase"].astype(str).to_numpy()
    t = trial.t_s
    out: list[float] = []
    for ph in protocol.phases:
        if not ph.taps:
            continue
        idx = np.flatnonzero(phase == ph.name)
        if len(idx):
            out.extend(float(t[idx[0]] + x) for x in ph.tap_times_s)
    return out


def tap_intervals(trial: Trial, tap_index: list[int]) -> list[tuple[int, int]]:
    """Sample ranges ``[k0, k1)`` of each tap's response: to the next tap, the end of its phase or the log."""
    n = len(trial.t_s)
    phase = trial.data["phase"].astype(str).to_numpy() if "phase" in trial.data.columns else None
    out = []
    for i, k0 in enumerate(tap_index):
        k1 = tap_index[i + 1] if i + 1 < len(tap_index) else n
        if phase is not None:
            other = np.flatnonzero(phase[k0:k1] != phase[k0])
            if len(other):
                k1 = k0 + int(other[0])
        out.append((k0, max(k1, k0 + 1)))
    return out


def tap_response(
    trial: Trial,
    tap_index: list[int],
    *,
    band_deg: float = 1.0,
    hold_s: float = HOLD_S,
    rest_s: float = REST_S,
) -> dict[str, list]:
    """Per-tap ``rest_deg``, ``rest_spread_deg``, ``max_excursion_deg`` and ``recovery_s`` (module docstring).

    Examples
    --------
    >>> import pandas as pd
    >>> from trackkit.trial import make_trial
    >>> t = np.round(np.arange(0, 4, 0.01), 6)
    >>> after = np.clip(t - 1.0, 0, None)                 # rests at 22.4 deg, tapped at 1.0 s
    >>> est = 22.4 + 12.0 * np.exp(-after / 0.2) * np.sin(2 * np.pi * after)
    >>> r = tap_response(make_trial(pd.DataFrame({"t_s": t, "pitch_est_deg": est})), [100])
    >>> r["rest_deg"], round(r["max_excursion_deg"][0], 1), r["recovery_s"][0] is not None
    ([22.4], 4.6, True)
    """
    t = trial.t_s
    est = trial.column("pitch_est_deg")
    rest: list[float] = []
    spread: list[float] = []
    exc: list[float] = []
    rec: list[float | None] = []
    for j, (k0, k1) in enumerate(tap_intervals(trial, tap_index)):
        lo = int(np.searchsorted(t, t[k0] - rest_s - 1e-9))
        if j:
            lo = max(lo, tap_index[j - 1] + 1)
        level = float(np.median(est[lo : k0 + 1]))
        seg_t, seg = t[k0:k1], est[k0:k1]
        rest.append(level)
        spread.append(float(np.ptp(est[lo : k0 + 1])))
        exc.append(float(np.abs(seg - level).max()))
        _, back = band_times(seg_t, seg, level, band_deg)
        held = back is not None and seg_t[-1] - (seg_t[0] + back) >= hold_s - 1e-9
        rec.append(float(back) if held and back is not None else None)
    return {"rest_deg": rest, "rest_spread_deg": spread, "max_excursion_deg": exc, "recovery_s": rec}


def tap_metrics(
    trial: Trial,
    *,
    baseline: Trial | None = None,
    band_deg: float = 1.0,
    protocol: Protocol | None = None,
    min_jump_deg_s: float = 20.0,
    match_s: float = 0.1,
    hold_s: float = HOLD_S,
    rest_s: float = REST_S,
) -> TapMetrics:
    """Tap-rejection metrics of a telemetry trial (issue-3 keys, issue-13 definitions).

    Parameters
    ----------
    trial : Trial
        Needs ``t_s``, ``pitch_rate_deg_s``, ``pitch_est_deg`` (``phase`` to end
        an interval at the end of the tap's phase, and for ``protocol``).
    baseline : Trial, optional
        The uncontrolled run: adds ``reduction_factor`` and ``baseline``.
    band_deg : float
        Recovery band half-width, deg, about the pre-tap resting value.
    protocol : Protocol, optional
        Planned schedule: only the scheduled taps are counted.
    hold_s : float
        Time the response must stay inside the band for a recovery to count.
    rest_s : float
        Pre-tap window whose median pitch is the resting value.

    Returns
    -------
    TapMetrics
        ``tap_times_s``, ``rest_deg``, ``max_excursion_deg``, ``recovery_s``
        (lists, one per counted tap), ``band_deg``, ``hold_s``, ``rest_s``,
        ``rest_spread_deg``, ``detection`` details, ``schedule`` and
        ``unscheduled`` (with a protocol), ``reduction_factor`` and ``baseline``
        (with a baseline), ``warnings`` (taps not at rest before); the
        definitions are ``.definitions``.
    """
    if band_deg <= 0:
        raise InputError(f"expected a positive band in degrees, found {band_deg}", param="band_deg")
    if hold_s < 0:
        raise InputError(f"expected a hold time >= 0 s, found {hold_s}", param="hold_s")
    det = detect_taps(trial, min_jump_deg_s=min_jump_deg_s)
    if not det["tap_times_s"]:
        raise InputError(
            f"{trial.origin}: expected taps (pitch-rate jumps above {det['threshold_deg_s']:.1f} deg/s), "
            "found none"
        )
    resp = tap_response(trial, det["tap_index"], band_deg=band_deg, hold_s=hold_s, rest_s=rest_s)
    found = det["tap_times_s"]
    every = TapSet(tuple(found), *(tuple(resp[k]) for k in TapSet.__dataclass_fields__ if k != "tap_times_s"))
    counted = [True] * len(found)
    schedule = None
    if protocol is not None:
        planned = scheduled_taps_s(trial, protocol)
        offsets = [min((d - p for p in planned), key=abs) if planned else None for d in found]
        counted = [o is not None and abs(o) <= match_s for o in offsets]
        if not any(counted):
            shown = ", ".join(f"{x:.3f}" for x in found[:6]) + (" ..." if len(found) > 6 else "")
            plan = ", ".join(f"{x:.3f}" for x in planned) or "no tap phase"
            raise InputError(
                f"{trial.origin}: expected taps within {match_s:g} s of the protocol's schedule "
                f"({plan} s), found taps only at {shown} s"
            )
        unscheduled = tuple(d for d, c in zip(found, counted, strict=True) if not c)
        missed = tuple(p for p in planned if not any(abs(d - p) <= match_s for d in found))
        schedule = TapSchedule(
            planned_s=tuple(planned),
            offsets_s=tuple(offsets),
            unscheduled_s=unscheduled,
            missed_s=missed,
            all_matched=bool(planned) and not unscheduled and not missed and len(planned) == len(found),
        )
    pick = every.select(counted)
    base, reduction = None, None
    if baseline is not None:
        base = tap_metrics(
            baseline, band_deg=band_deg, protocol=protocol, min_jump_deg_s=min_jump_deg_s,
            match_s=match_s, hold_s=hold_s, rest_s=rest_s,
        )  # fmt: skip
        ours = max(pick.max_excursion_deg, default=float("nan"))
        theirs = max(base.max_excursion_deg, default=float("nan"))
        reduction = theirs / ours if ours > 0 else float("nan")
    moving = tuple(
        f"tap at {t:.3f} s: pitch moved {d:.2f} deg over the {rest_s:g} s before it (more than the "
        f"{band_deg:g} deg band): not at rest, its excursion and recovery are relative to a moving start"
        for t, d in zip(pick.tap_times_s, pick.rest_spread_deg, strict=True)
        if d > band_deg
    )
    return TapMetrics(
        tap_times_s=pick.tap_times_s,
        rest_deg=pick.rest_deg,
        rest_spread_deg=pick.rest_spread_deg,
        max_excursion_deg=pick.max_excursion_deg,
        recovery_s=pick.recovery_s,
        band_deg=band_deg,
        hold_s=hold_s,
        rest_s=rest_s,
        schedule=schedule,
        detection=TapDetection(tuple(det["jump_deg_s"]), det["threshold_deg_s"]),
        unscheduled=every.select([not c for c in counted]) if protocol is not None else None,
        baseline=base,
        reduction_factor=reduction,
        warnings=moving,
    )


__all__ = [
    "DEFINITIONS",
    "TapDetection",
    "TapMetrics",
    "TapSchedule",
    "TapSet",
    "detect_taps",
    "rate_jumps",
    "scheduled_taps_s",
    "gyro_saturated",
    "sharpness",
    "tap_intervals",
    "tap_metrics",
    "tap_response",
    "HOLD_S",
    "REST_S",
]
