"""Bollard dynamometer analysis: calibration, glitch rejection, pulses, baselines, sustained means.

The bench (the paper's): a 200 g load cell through an HX711, current and bus
voltage from an INA260, a relay switching the motor supply in pulses (the
``dyno_bollard`` protocol: five pulses, 5 s on, 20 s rest). A *session* TOML
names the logs (:func:`load_session`); :func:`analyse_session` returns one
:class:`RunResult` per log.

Definitions (the contract; ``docs/conventions.md`` has the columns)

Calibration
    ``counts_per_gram`` (signed) is given, or fitted from ``[calibration]``
    readings of known masses by :func:`fit_calibration`: each mass's reading
    is the median of its raw counts; a Theil–Sen line gives robust residuals
    (grams); a point is *flagged* (reported, not trusted) when its residual
    exceeds ``3.5 ×`` the robust scale (1.4826 × median |residual|, floored at
    the per-reading repeatability and at 0.1 % of the mass span), or when two masses read the same counts
    within their repeatability although their labels differ by more than it
    (one label must be wrong: the one farther from the line is flagged). At
    least three distinct masses are needed, and the counts must change over the
    mass span by more than ten times their noise (else the fit is refused). The
    slope is then the least-squares fit of the trusted points; the plain fit
    of every point is reported beside it (``counts_per_gram_all``).
Glitches
    HX711 samples at the 24-bit rails (8388607, −8388608) and isolated spikes
    are set to NaN, never averaged in. A spike departs from both its
    neighbours in the same direction by more than ``spike_threshold`` noise
    standard deviations; the noise is estimated from the running median
    (``2 spike_window + 1`` samples, trailing or leading, whichever is larger)
    of the second difference, which steep but smooth transients do not inflate.
Pulses
    Runs of ``relay == 1`` (shorter than ``min_pulse_s`` dropped). Without a
    relay column (or when it holds no pulse): the current crossing ``lo + 0.5 (hi − lo)`` upwards and
    ``lo + 0.25 (hi − lo)`` downwards (hysteresis; lo, hi = 5th, 95th
    percentiles), gaps under 0.3 s merged.
Baseline
    The load-cell zero drifts, so per pulse the zero is the robust mean of the
    rest window before the pulse (``rest_window_s`` long, ending
    ``rest_guard_s`` before the pulse starts) and of the rest window after it
    (starting ``spin_down_s`` after the pulse ends), linearly interpolated in
    time between the two windows' centres (one window only: constant). Rest
    windows never reach into a neighbouring pulse.
Sustained values
    Over the settled part of the on-window, ``[t_on + settle_s, t_off − tail_s]``
    (skipping the spin-up transient and the inrush current): the robust mean
    (:func:`robust_mean`: 3-sigma clipping around the median, iterated) of the
    baseline-subtracted thrust, and of current, bus voltage and electrical
    power ``V·I`` (not baseline-subtracted: they are zero-referenced sensors).
Per run
    Mean over pulses and the sample standard deviation over pulses (ddof 1) of
    the per-pulse values; ``thrust_gf_per_a = thrust_gf / current_a`` and
    ``thrust_gf_per_w = thrust_gf / power_w``.
Model (side by side)
    The electrical model (:func:`trackkit.motor.bollard`) at the run's own
    measured voltage: the robot's fitted motor (``[motor]`` ``kt_mNm_per_a``,
    ``winding_resistance_ohm``, ``no_load_current_a``) torque-matched to the
    run's B-series propeller at J = 0, giving ``model_thrust_gf``,
    ``model_current_a``, ``model_power_w`` (= V I), ``model_thrust_gf_per_a``
    and ``model_thrust_gf_per_w``; and, for reference, the paper's nominal line
    (``model_nominal_thrust_gf``: 1.8 mN·m / 45 krpm, whatever the voltage).
    ``model_warnings`` names every run whose measured thrust or current is
    more than :data:`MODEL_TOLERANCE` off the model's.

Examples
--------
>>> cal = fit_calibration([0, 50, 100, 150, 200], [[10.0], [-20990.0], [-42010.0], [-63000.0], [-84005.0]])
>>> round(cal.counts_per_gram, 1), [p.flagged for p in cal.points]
(-420.1, [False, False, False, False, False])
>>> robust_mean(np.array([1.0, 1.1, 0.9, 1.0, 50.0]))[0]
1.0
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from trackkit.config import Propeller, load_protocol, load_robot
from trackkit.errors import FieldError, InputError
from trackkit.io.dyno import (
    HX711_MAX,
    HX711_MIN,
    read_bench_log,
    read_calibration_readings,
)
from trackkit.motor import DCMotor, bollard, fit_motor
from trackkit.propeller import bollard_point
from trackkit.ranges import check_fields
from trackkit.schema import build, read_toml
from trackkit.trial import Trial, make_trial

# ----------------------------------------------------------------------------- settings


@dataclass(frozen=True)
class DynoSettings:
    """Analysis windows and thresholds (a session's optional ``[analysis]`` table)."""

    settle_s: float = 1.0
    tail_s: float = 0.2
    rest_window_s: float = 4.0
    rest_guard_s: float = 0.5
    spin_down_s: float = 2.5
    min_pulse_s: float = 0.5
    spike_window: int = 9
    spike_threshold: float = 6.0
    clip_sigma: float = 3.0

    def __post_init__(self) -> None:
        check_fields(self, "Session", "analysis")  # the windows (*_s) >= 0: the range table
        if not self.rest_window_s > 0:
            raise FieldError(
                "DynoSettings", "rest_window_s", f"expected a time > 0 s, found {self.rest_window_s}"
            )
        if self.spike_window < 3 or self.spike_window % 2 == 0:
            raise FieldError(
                "DynoSettings",
                "spike_window",
                f"expected an odd spike_window >= 3, found {self.spike_window}",
            )
        for name in ("spike_threshold", "clip_sigma"):
            if not getattr(self, name) > 0:
                raise FieldError(
                    "DynoSettings", name, f"expected a positive number, found {getattr(self, name)}"
                )


# ----------------------------------------------------------------------------- robust stats


def robust_mean(
    values: np.ndarray, *, clip_sigma: float = 3.0, iterations: int = 5
) -> tuple[float, float, int]:
    """Sigma-clipped mean: ``(mean, sd, n_kept)`` of the finite values.

    Starts from the median and 1.4826 × MAD, then iterates mean/std of the kept
    samples, keeping ``|x − centre| <= clip_sigma · scale``.

    Examples
    --------
    >>> m, sd, n = robust_mean(np.r_[np.zeros(99), 1000.0])
    >>> m, n
    (0.0, 99)
    """
    x = np.asarray(values, dtype=float)
    x = x[np.isfinite(x)]
    if len(x) == 0:
        return math.nan, math.nan, 0
    centre = float(np.median(x))
    scale = 1.4826 * float(np.median(np.abs(x - centre)))
    if scale == 0:
        scale = float(np.std(x))
    keep = np.ones(len(x), dtype=bool)
    for _ in range(iterations):
        if scale == 0:
            break
        new = np.abs(x - centre) <= clip_sigma * scale
        if not new.any():
            break
        kept = x[new]
        centre, scale = float(kept.mean()), float(kept.std())
        if np.array_equal(new, keep):
            break
        keep = new
    kept = x[keep]
    sd = float(kept.std(ddof=1)) if len(kept) > 1 else 0.0
    return float(kept.mean()), sd, int(len(kept))


# ----------------------------------------------------------------------------- calibration


@dataclass(frozen=True)
class CalibrationPoint:
    """One known mass: its reading, residual from the fitted line and flag."""

    mass_g: float
    raw_counts: float
    n_readings: int
    spread_counts: float
    residual_g: float
    flagged: bool
    reason: str = ""


@dataclass(frozen=True)
class Calibration:
    """A load-cell calibration: ``grams = (raw − offset_counts) / counts_per_gram``."""

    counts_per_gram: float
    offset_counts: float
    points: tuple[CalibrationPoint, ...] = ()
    counts_per_gram_all: float | None = None
    rms_residual_g: float | None = None
    source: str = "given"

    @property
    def flagged(self) -> list[CalibrationPoint]:
        """The points not trusted by the fit."""
        return [p for p in self.points if p.flagged]

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready summary: slope, offset, residuals, flagged masses."""
        return {
            "counts_per_gram": self.counts_per_gram,
            "offset_counts": self.offset_counts,
            "counts_per_gram_all": self.counts_per_gram_all,
            "rms_residual_g": self.rms_residual_g,
            "source": self.source,
            "flagged_mass_g": [p.mass_g for p in self.flagged],
            "points": [
                {
                    "mass_g": p.mass_g,
                    "raw_counts": p.raw_counts,
                    "n_readings": p.n_readings,
                    "residual_g": p.residual_g,
                    "flagged": p.flagged,
                    "reason": p.reason,
                }
                for p in self.points
            ],
        }


#: Fewest distinct known masses a calibration accepts.
MIN_CALIBRATION_MASSES = 3

#: The counts change over the mass span must exceed the noise by this factor.
MIN_CALIBRATION_SNR = 10.0


def _check_slope_significant(
    slope: float, masses: np.ndarray, raw: np.ndarray, spread: np.ndarray, origin: str
):
    """Refuse a slope whose counts change over the mass span is lost in the noise (a flat, dead cell)."""
    span_counts = abs(slope) * float(np.ptp(masses))
    resid = raw - np.polyval(np.polyfit(masses, raw, 1), masses)
    known = spread[np.isfinite(spread)]
    noise = max(float(np.median(known)) if known.size else 0.0, float(np.sqrt(np.mean(resid**2))), 1.0)
    if not span_counts > MIN_CALIBRATION_SNR * noise:
        raise InputError(
            f"{origin}: expected readings that change with mass by more than {MIN_CALIBRATION_SNR:g}x their "
            f"noise, found {span_counts:.3g} counts over {np.ptp(masses):g} g against {noise:.3g} counts of "
            "noise (a flat or disconnected cell?)"
        )


def fit_calibration(
    mass_g: Any,
    readings: Any,
    *,
    origin: str = "<calibration>",
    flag_sigma: float = 3.5,
) -> Calibration:
    """Fit counts per gram from known masses, robustly (see the module docstring).

    Parameters
    ----------
    mass_g : sequence of float
        The known masses.
    readings : sequence of (float or sequence of float)
        Raw counts for each mass: one reading or several.
    origin : str
        Where the data came from, for errors.
    flag_sigma : float
        Residual threshold in robust standard deviations.

    Examples
    --------
    >>> cal = fit_calibration([0, 50, 100, 150], [0.0, 21000.0, 42000.0, 52000.0])
    >>> [p.mass_g for p in cal.flagged], round(cal.counts_per_gram)
    ([150.0], 420)
    """
    masses = np.asarray(mass_g, dtype=float)
    if masses.ndim != 1 or len(masses) != len(readings):
        raise InputError(
            f"{origin}: expected one reading (or list of readings) per mass, "
            f"found {len(masses)} masses and {len(readings)} readings"
        )
    columns = [np.atleast_1d(np.asarray(r, dtype=float)) for r in readings]
    if any(len(c) == 0 or not np.all(np.isfinite(c)) for c in columns) or not np.all(np.isfinite(masses)):
        raise InputError(f"{origin}: expected finite masses and readings, found empty or non-finite values")
    if len(np.unique(masses)) < MIN_CALIBRATION_MASSES:
        raise InputError(
            f"{origin}: expected at least {MIN_CALIBRATION_MASSES} different masses (two cannot show a bad "
            f"point or a curved cell), found {masses.tolist()}"
        )
    raw = np.array([float(np.median(c)) for c in columns])
    spread = np.array([float(np.std(c, ddof=1)) if len(c) > 2 else math.nan for c in columns])
    n = len(masses)
    flags = np.zeros(n, dtype=bool)
    reasons = [""] * n
    if n >= 3:
        from scipy.stats import theilslopes

        slope = float(theilslopes(raw, masses)[0])
        if slope == 0:
            raise InputError(f"{origin}: expected readings that change with mass, found a flat response")
        intercept = float(np.median(raw - slope * masses))
        resid_g = (raw - intercept - slope * masses) / slope
        known = np.isfinite(spread)
        repeat_g = float(np.median(spread[known])) / abs(slope) if known.any() else 0.0
        span_g = float(masses.max() - masses.min())
        scale_g = max(1.4826 * float(np.median(np.abs(resid_g))), repeat_g, 1e-3 * span_g)
        for i in np.flatnonzero(np.abs(resid_g) > flag_sigma * scale_g).tolist():
            flags[i] = True
            reasons[i] = f"residual {resid_g[i]:+.3g} g > {flag_sigma:g} x robust scale {scale_g:.3g} g"
        noise = np.where(known, spread, scale_g * abs(slope))
        for i in range(n):
            for j in range(i + 1, n):
                tol = 3.0 * math.hypot(noise[i], noise[j])
                same_reading = abs(raw[i] - raw[j]) <= tol
                different_label = abs(masses[i] - masses[j]) * abs(slope) > tol
                if same_reading and different_label:
                    k = i if abs(resid_g[i]) >= abs(resid_g[j]) else j
                    other = j if k == i else i
                    if not flags[k]:
                        flags[k] = True
                        reasons[k] = (
                            f"reads the same counts as {masses[other]:g} g (within repeatability) "
                            f"though labelled {masses[k]:g} g: label probably wrong"
                        )
    trusted = ~flags
    if len(np.unique(masses[trusted])) < 2:
        raise InputError(f"{origin}: expected at least two trusted calibration masses, found fewer")
    slope, offset = np.polyfit(masses[trusted], raw[trusted], 1)
    _check_slope_significant(slope, masses[trusted], raw[trusted], spread[trusted], origin)
    slope_all = float(np.polyfit(masses, raw, 1)[0])
    resid_final = (raw - offset - slope * masses) / slope
    points = tuple(
        CalibrationPoint(
            mass_g=float(masses[i]),
            raw_counts=float(raw[i]),
            n_readings=len(columns[i]),
            spread_counts=float(spread[i]) if np.isfinite(spread[i]) else math.nan,
            residual_g=float(resid_final[i]),
            flagged=bool(flags[i]),
            reason=reasons[i],
        )
        for i in range(n)
    )
    rms = float(np.sqrt(np.mean(resid_final[trusted] ** 2)))
    return Calibration(float(slope), float(offset), points, slope_all, rms, source=origin)


def calibration_from_file(path: str | Path) -> Calibration:
    """Fit the calibration of an HX711 readings CSV (header = masses in grams)."""
    masses, readings = read_calibration_readings(path)
    return fit_calibration(masses, readings, origin=str(path))


# ----------------------------------------------------------------------------- glitches


def reject_glitches(
    raw_counts: np.ndarray, settings: DynoSettings = DynoSettings()
) -> tuple[np.ndarray, dict]:
    """Return the counts with rail values and isolated spikes set to NaN, and the counts of each.

    Examples
    --------
    >>> x = np.r_[np.zeros(20), 8388607, np.zeros(10), 5000.0, np.zeros(10)]
    >>> clean, info = reject_glitches(x + np.arange(42) % 3)
    >>> info, int(np.isnan(clean).sum())
    ({'rail': 1, 'spike': 1}, 2)
    """
    x = np.asarray(raw_counts, dtype=float).copy()
    rail = (x >= HX711_MAX) | (x <= HX711_MIN)
    x[rail] = np.nan
    series = pd.Series(x)
    prev = series.shift(1).ffill().to_numpy()
    nxt = series.shift(-1).bfill().to_numpy()
    d_prev, d_next = x - prev, x - nxt
    # Noise scale from the second difference x - (prev + next) / 2, which a
    # ramp (spin-up, spin-down) does not inflate: sigma = 1.4826 MAD / sqrt(1.5),
    # the larger of the trailing and the leading running median, so a quiet
    # stretch next to a noisy one does not make the noisy samples look like spikes.
    second = pd.Series(np.abs(0.5 * (d_prev + d_next)))
    span = 2 * settings.spike_window + 1
    trailing = second.rolling(span, min_periods=span).median().to_numpy()
    leading = second[::-1].rolling(span, min_periods=span).median().to_numpy()[::-1]
    typical = float(np.nanmedian(second)) if np.isfinite(second).any() else 0.0
    both = np.fmax(trailing, leading)  # one side only at the ends of the log
    sigma = 1.4826 / math.sqrt(1.5) * np.where(np.isfinite(both), both, typical)
    limit = settings.spike_threshold * np.fmax(sigma, 1.0)
    # A spike departs from both neighbours, in the same direction, by more than the limit.
    with np.errstate(invalid="ignore"):
        spike = (np.sign(d_prev) == np.sign(d_next)) & (np.fmin(np.abs(d_prev), np.abs(d_next)) > limit)
    spike &= ~rail
    x[spike] = np.nan
    return x, {"rail": int(rail.sum()), "spike": int(spike.sum())}


# ----------------------------------------------------------------------------- pulses


def find_pulses(
    t_s: np.ndarray,
    *,
    relay: np.ndarray | None = None,
    current_a: np.ndarray | None = None,
    min_pulse_s: float = 0.5,
) -> tuple[list[tuple[float, float]], str]:
    """Pulses as ``(t_on_s, t_off_s)`` and the source used (``relay`` or ``current``).

    ``t_on`` is the first on-sample, ``t_off`` the first off-sample after it
    (the last sample when the log ends during a pulse).

    Examples
    --------
    >>> t = np.arange(0, 10, 0.1)
    >>> find_pulses(t, relay=((t >= 2) & (t < 4)).astype(float))
    ([(2.0, 4.0)], 'relay')
    """
    t = np.asarray(t_s, dtype=float)
    if relay is not None:
        on = np.asarray(relay) > 0.5
        source = "relay"
    elif current_a is not None:
        on = _current_on(np.asarray(current_a, dtype=float), t)
        source = "current"
    else:
        raise InputError("find_pulses: expected a relay or a current column, found neither")
    if not on.any():
        return [], source
    edges = np.diff(on.astype(np.int8))
    starts = (np.flatnonzero(edges == 1) + 1).tolist()
    ends = (np.flatnonzero(edges == -1) + 1).tolist()
    if on[0]:
        starts.insert(0, 0)
    if on[-1]:
        ends.append(len(t) - 1)
    pulses = [(float(t[a]), float(t[b])) for a, b in zip(starts, ends, strict=True)]
    return [p for p in pulses if p[1] - p[0] >= min_pulse_s], source


def _current_on(current: np.ndarray, t: np.ndarray) -> np.ndarray:
    finite = current[np.isfinite(current)]
    if len(finite) == 0:
        return np.zeros(len(current), dtype=bool)
    lo, hi = np.percentile(finite, [5, 95])
    if hi - lo < 0.05:
        return np.zeros(len(current), dtype=bool)
    up, down = lo + 0.5 * (hi - lo), lo + 0.25 * (hi - lo)
    # Hysteresis, vectorised: mark the samples above `up` (on) and below `down`
    # (off), then carry the last mark forward through the band between them.
    marks = np.full(len(current), np.nan)
    marks[current > up] = 1.0
    marks[current < down] = 0.0
    on = pd.Series(marks).ffill().fillna(0.0).to_numpy() > 0.5
    # Merge gaps shorter than 0.3 s.
    edges = np.diff(on.astype(np.int8))
    offs = np.flatnonzero(edges == -1) + 1
    ons = np.flatnonzero(edges == 1) + 1
    for off in offs:
        later = ons[ons > off]
        if len(later) and t[later[0]] - t[off] < 0.3:
            on[off : later[0]] = True
    return on


# ----------------------------------------------------------------------------- one log


@dataclass(frozen=True)
class Window:
    """A time window and the robust value found in it."""

    t0_s: float
    t1_s: float
    value: float = math.nan
    n: int = 0
    centre_s: float = math.nan


@dataclass(frozen=True)
class PulseResult:
    """One pulse: its windows and its sustained values."""

    index: int
    t_on_s: float
    t_off_s: float
    settled: Window
    before: Window | None
    after: Window | None
    thrust_gf: float
    thrust_gf_sd: float
    current_a: float
    voltage_v: float
    power_w: float
    n_samples: int

    def to_dict(self) -> dict[str, Any]:
        return {
            "index": self.index,
            "t_on_s": self.t_on_s,
            "t_off_s": self.t_off_s,
            "settled_s": [self.settled.t0_s, self.settled.t1_s],
            "baseline_before_gf": self.before.value if self.before else None,
            "baseline_after_gf": self.after.value if self.after else None,
            "thrust_gf": self.thrust_gf,
            "thrust_gf_sd_within": self.thrust_gf_sd,
            "current_a": self.current_a,
            "voltage_v": self.voltage_v,
            "power_w": self.power_w,
            "n_samples": self.n_samples,
        }


@dataclass
class LogAnalysis:
    """A log's pulses, the cleaned load trace and what was rejected."""

    trial: Trial
    load_gf: np.ndarray
    pulses: list[PulseResult]
    pulse_source: str
    rejected: dict[str, int]
    warnings: list[str] = field(default_factory=list)


def _window_mean(
    t: np.ndarray, y: np.ndarray, t0: float, t1: float, clip: float
) -> tuple[float, float, int, float]:
    a, b = np.searchsorted(t, [t0, t1], side="left")
    seg_t, seg_y = t[a:b], y[a:b]
    ok = np.isfinite(seg_y)
    mean, sd, n = robust_mean(seg_y, clip_sigma=clip)
    centre = float(np.median(seg_t[ok])) if ok.any() else 0.5 * (t0 + t1)
    return mean, sd, n, centre


def analyse_log(
    trial: Trial,
    *,
    counts_per_gram: float,
    settings: DynoSettings = DynoSettings(),
) -> LogAnalysis:
    """Reject glitches, find pulses, subtract baselines and take the sustained means of one log.

    Parameters
    ----------
    trial : Trial
        From :func:`trackkit.io.dyno.read_bench_log` (``hx711_raw``,
        ``current_a``, ``voltage_v``, ``power_w``, optional ``relay``).
    counts_per_gram : float
        Signed load-cell scale.
    settings : DynoSettings
        Windows and thresholds.
    """
    if not (math.isfinite(counts_per_gram) and counts_per_gram != 0):
        raise InputError(
            f"{trial.origin}: expected a finite, non-zero counts_per_gram, found {counts_per_gram}"
        )
    t = trial.t_s
    clean, rejected = reject_glitches(trial.column("hx711_raw"), settings)
    load_gf = clean / counts_per_gram
    relay = trial.column("relay") if "relay" in trial.data.columns else None
    current = trial.column("current_a")
    voltage = trial.column("voltage_v")
    power = trial.column("power_w")
    spans, source = find_pulses(t, relay=relay, current_a=current, min_pulse_s=settings.min_pulse_s)
    warnings: list[str] = []
    if not spans and relay is not None:
        spans, source = find_pulses(t, current_a=current, min_pulse_s=settings.min_pulse_s)
        warnings.append("the relay column holds no pulse: pulses found from the current")
    results: list[PulseResult] = []
    clip = settings.clip_sigma
    for i, (t_on, t_off) in enumerate(spans):
        prev_off = spans[i - 1][1] if i > 0 else -math.inf
        next_on = spans[i + 1][0] if i + 1 < len(spans) else math.inf
        s0, s1 = t_on + settings.settle_s, t_off - settings.tail_s
        if s1 <= s0:
            warnings.append(f"pulse {i + 1} at {t_on:.2f} s: shorter than settle_s + tail_s, skipped")
            continue
        windows: list[Window | None] = []
        b1 = t_on - settings.rest_guard_s
        b0 = max(b1 - settings.rest_window_s, prev_off + settings.spin_down_s, t[0])
        a0 = t_off + settings.spin_down_s
        a1 = min(a0 + settings.rest_window_s, next_on - settings.rest_guard_s, t[-1] + 1e-9)
        for w0, w1 in ((b0, b1), (a0, a1)):
            if w1 - w0 < 0.25:
                windows.append(None)
                continue
            value, _, n, centre = _window_mean(t, load_gf, w0, w1, clip)
            windows.append(Window(w0, w1, value, n, centre) if n >= 5 else None)
        before, after = windows
        if before is None and after is None:
            warnings.append(f"pulse {i + 1} at {t_on:.2f} s: no rest window for the baseline, skipped")
            continue
        a, b = np.searchsorted(t, [s0, s1], side="left")
        seg_t = t[a:b]
        if before is not None and after is not None:
            slope = (after.value - before.value) / (after.centre_s - before.centre_s)
            baseline = before.value + slope * (seg_t - before.centre_s)
        else:
            only = before if before is not None else after
            assert only is not None  # a pulse with neither window was skipped above
            baseline = np.full(len(seg_t), only.value)
            warnings.append(f"pulse {i + 1} at {t_on:.2f} s: one rest window only, constant baseline")
        thrust, thrust_sd, n_thrust = robust_mean(load_gf[a:b] - baseline, clip_sigma=clip)
        if n_thrust < 5:
            warnings.append(f"pulse {i + 1} at {t_on:.2f} s: fewer than 5 valid load samples, skipped")
            continue
        results.append(
            PulseResult(
                index=i + 1,
                t_on_s=t_on,
                t_off_s=t_off,
                settled=Window(s0, s1, thrust, n_thrust),
                before=before,
                after=after,
                thrust_gf=thrust,
                thrust_gf_sd=thrust_sd,
                current_a=robust_mean(current[a:b], clip_sigma=clip)[0],
                voltage_v=robust_mean(voltage[a:b], clip_sigma=clip)[0],
                power_w=robust_mean(power[a:b], clip_sigma=clip)[0],
                n_samples=n_thrust,
            )
        )
    if not spans:
        warnings.append(f"no pulses found (from the {source})")
    return LogAnalysis(trial, load_gf, results, source, rejected, warnings)


def thrust_trace(analysis: LogAnalysis) -> Trial:
    """The log as a drift-corrected bench trial.

    Columns ``t_s, thrust_gf, current_a, voltage_v, power_w[, relay], flag``.

    The zero is interpolated linearly in time through every rest window's
    robust value (held constant before the first and after the last), so
    ``thrust_gf`` is the load above the drifting zero; rejected glitches are
    NaN with ``flag = "glitch"`` (else ``"ok"``).
    """
    knots = {}
    for p in analysis.pulses:
        for w in (p.before, p.after):
            if w is not None:
                knots[w.centre_s] = w.value
    t = analysis.trial.t_s
    if knots:
        times = np.array(sorted(knots))
        zero = np.interp(t, times, [knots[x] for x in times])
    else:
        zero = np.full(len(t), float(np.nanmedian(analysis.load_gf)))
    data = {"t_s": t, "thrust_gf": analysis.load_gf - zero}
    for name in ("current_a", "voltage_v", "power_w", "relay"):
        if name in analysis.trial.data.columns:
            data[name] = analysis.trial.column(name)
    data["flag"] = np.where(np.isnan(analysis.load_gf), "glitch", "ok")
    meta = analysis.trial.meta
    return make_trial(
        pd.DataFrame(data),
        origin=analysis.trial.origin,
        source="dyno",
        fps=meta.fps,
        provenance=[*meta.provenance, {"tool": "trackkit.dyno.thrust_trace"}],
        extra={"pulse_source": analysis.pulse_source, "rejected": dict(analysis.rejected)},
    )


# ----------------------------------------------------------------------------- sessions


@dataclass(frozen=True)
class RunSpec:
    """One ``[[run]]`` of a session: a log and its propeller."""

    file: str
    blades: int
    diameter_mm: float
    pitch_ratio: float = 0.6
    area_ratio: float = 0.40
    label: str = ""

    def __post_init__(self) -> None:
        check_fields(self, "Session", "run[]")  # diameter_mm > 0, blades 2-7: the range table


#: Accepted spellings in ``[calibration]`` (alias -> key).
CALIBRATION_ALIASES = {
    "masses_g": "mass_g",
    "mass": "mass_g",
    "raw_counts": "raw",
    "readings": "raw",
    "counts": "raw",
}


@dataclass(frozen=True)
class CalibrationSpec:
    """``[calibration]``: known masses and their raw readings, or a readings CSV ``file``."""

    mass_g: list[float] | None = None
    raw: list[float | list[float]] | None = None
    file: str | None = None

    def __post_init__(self) -> None:
        check_fields(self, "Session", "calibration")
        if (self.file is None) == (self.mass_g is None or self.raw is None):
            raise FieldError("CalibrationSpec", None, "expected either mass_g and raw, or file")


@dataclass(frozen=True)
class Session:
    """A dynamometer session file, validated."""

    run: list[RunSpec]
    name: str = ""
    description: str = ""
    counts_per_gram: float | None = None
    calibration: CalibrationSpec | None = None
    protocol: str | None = None
    analysis: DynoSettings = field(default_factory=DynoSettings)
    source: str = ""

    def __post_init__(self) -> None:
        check_fields(self, "Session")  # counts_per_gram finite: the range table
        if not self.run:
            raise FieldError("Session", "run", "expected at least one [[run]], found none")
        if (self.counts_per_gram is None) == (self.calibration is None):
            raise FieldError("Session", None, "expected exactly one of counts_per_gram and [calibration]")
        if self.counts_per_gram == 0:
            raise FieldError("Session", "counts_per_gram", "expected a non-zero counts_per_gram, found 0")

    @property
    def folder(self) -> Path:
        """Paths in the session are relative to this folder."""
        return Path(self.source).parent


def load_session(path: str | Path) -> Session:
    """Read and validate a session TOML (paths in it are relative to the file).

    Examples
    --------
    >>> from trackkit.bundled import bundled_path
    >>> s = load_session(bundled_path("datasets", "dyno", "session.toml"))
    >>> len(s.run), s.protocol
    (6, 'dyno_bollard')
    """
    path = Path(path)
    data = read_toml(path)
    data.setdefault("source", str(path))
    cal = data.get("calibration")
    if isinstance(cal, dict):
        for alias, key in CALIBRATION_ALIASES.items():
            if alias in cal and key not in cal:
                cal[key] = cal.pop(alias)
    session = build(Session, data, origin=str(path))
    if session.protocol:
        try:
            load_protocol(session.protocol)
        except InputError as exc:
            raise InputError(f"{path}: protocol {session.protocol!r}: {exc}") from None
    for spec in session.run:
        if not (session.folder / spec.file).is_file():
            raise InputError(f"{path}: run file {spec.file!r}: expected a log, found nothing there")
    return session


def session_calibration(session: Session) -> Calibration:
    """The session's counts per gram: given, or fitted from ``[calibration]``."""
    if session.counts_per_gram is not None:
        return Calibration(float(session.counts_per_gram), math.nan, source="counts_per_gram")
    spec = session.calibration
    assert spec is not None
    if spec.file is not None:
        return calibration_from_file(session.folder / spec.file)
    return fit_calibration(spec.mass_g, spec.raw, origin=f"{session.source}: [calibration]")


#: Relative difference between measured and model thrust or current above which a run is flagged.
MODEL_TOLERANCE = 0.15


@dataclass
class RunResult:
    """One run of a session: per-pulse values, run statistics and the model side by side.

    ``model`` is the electrical model's point at the run's voltage
    (:class:`trackkit.motor.ElectricalPoint`), ``nominal`` the paper's nominal
    line's (:class:`trackkit.propeller.OperatingPoint`).
    """

    spec: RunSpec
    analysis: LogAnalysis
    model: Any
    expected_pulses: int | None = None
    expected_on_s: tuple[float, ...] = ()
    nominal: Any = None

    @property
    def model_warnings(self) -> list[str]:
        """Measured thrust or current more than :data:`MODEL_TOLERANCE` off the model's."""
        out = []
        for name, unit in (("thrust_gf", "gf"), ("current_a", "A")):
            measured, _ = self._stat(name)
            predicted = getattr(self.model, name)
            if math.isfinite(measured) and predicted and abs(measured / predicted - 1) > MODEL_TOLERANCE:
                pct = 100 * (measured / predicted - 1)
                out.append(
                    f"measured {name.split('_')[0]} {measured:.3g} {unit} is {pct:+.0f} % "
                    f"off the model's {predicted:.3g} {unit} at {self.model.voltage_v:.3g} V "
                    f"(tolerance {100 * MODEL_TOLERANCE:.0f} %)"
                )
        return out

    @property
    def pulses(self) -> list[PulseResult]:
        return self.analysis.pulses

    def _stat(self, name: str) -> tuple[float, float]:
        values = np.array([getattr(p, name) for p in self.pulses], dtype=float)
        if len(values) == 0:
            return math.nan, math.nan
        sd = float(values.std(ddof=1)) if len(values) > 1 else math.nan
        return float(values.mean()), sd

    @property
    def warnings(self) -> list[str]:
        out = list(self.analysis.warnings)
        if self.expected_pulses is not None and len(self.pulses) != self.expected_pulses:
            out.append(f"expected {self.expected_pulses} pulses (protocol), found {len(self.pulses)}")
        if self.expected_on_s and len(set(self.expected_on_s)) == 1:
            on_s = self.expected_on_s[0]
            for p in self.pulses:
                if abs((p.t_off_s - p.t_on_s) - on_s) > 0.25:
                    out.append(
                        f"pulse {p.index} lasts {p.t_off_s - p.t_on_s:.2f} s, the protocol says {on_s:g} s"
                    )
        return out

    def to_dict(self) -> dict[str, Any]:
        """The documented keys first, then the extras (per-A, per-W, per-pulse values)."""
        thrust, thrust_sd = self._stat("thrust_gf")
        current, current_sd = self._stat("current_a")
        voltage, _ = self._stat("voltage_v")
        power, power_sd = self._stat("power_w")
        return {
            "file": self.spec.file,
            "blades": self.spec.blades,
            "diameter_mm": self.spec.diameter_mm,
            "pulses": len(self.pulses),
            "thrust_gf": thrust,
            "thrust_gf_sd": thrust_sd,
            "current_a": current,
            "power_w": power,
            "model_thrust_gf": self.model.thrust_gf,
            "current_a_sd": current_sd,
            "power_w_sd": power_sd,
            "voltage_v": voltage,
            "thrust_gf_per_a": thrust / current if current else math.nan,
            "thrust_gf_per_w": thrust / power if power else math.nan,
            "pitch_ratio": self.spec.pitch_ratio,
            "area_ratio": self.spec.area_ratio,
            "model_voltage_v": self.model.voltage_v,
            "model_current_a": self.model.current_a,
            "model_power_w": self.model.power_w,
            "model_thrust_gf_per_a": self.model.thrust_gf_per_a,
            "model_thrust_gf_per_w": self.model.thrust_gf_per_w,
            "model_rpm": self.model.rpm,
            "model_reynolds": self.model.reynolds,
            "model_nominal_thrust_gf": self.nominal.thrust_gf if self.nominal is not None else math.nan,
            "model_warnings": self.model_warnings,
            "pulse_source": self.analysis.pulse_source,
            "rejected_samples": dict(self.analysis.rejected),
            "per_pulse": [p.to_dict() for p in self.pulses],
            "warnings": self.warnings,
        }


@dataclass
class SessionResult:
    """Every run of a session, with the calibration used.

    ``motor_fit`` is this session's own fit of the motor constants
    (:func:`trackkit.motor.fit_motor`: Kt and I0 over every run, R over the
    runs with the robot's propeller, or all of them), or None with fewer than
    two propellers; ``robot_motor`` holds the constants the model used.
    """

    session: Session
    calibration: Calibration
    runs: list[RunResult]
    motor_fit: Any = None
    robot_motor: Any = None

    @property
    def motor_fit_warnings(self) -> list[str]:
        """The robot's constants more than 2 % off this session's fit (refit robot.toml from it)."""
        if self.motor_fit is None or self.robot_motor is None:
            return []
        fit, used = self.motor_fit, self.robot_motor
        pairs = (
            ("kt_mNm_per_a", fit.kt_nm_per_a * 1e3, used.kt_mNm_per_a),
            ("winding_resistance_ohm", fit.resistance_ohm, used.winding_resistance_ohm),
            ("no_load_current_a", fit.no_load_current_a, used.no_load_current_a),
        )
        return [
            f"robot [motor] {name} = {value:.4g}, this session fits {fitted:.4g}"
            for name, fitted, value in pairs
            if value is not None and abs(fitted - value) > 0.02 * max(abs(value), 0.05)
        ]

    def to_dict(self) -> dict[str, Any]:
        """``{"runs": [...], "calibration": {...}, "session", "model", "motor_fit"}``."""
        fit = self.motor_fit
        motor_fit = None
        if fit is not None:
            motor_fit = {
                "kt_mNm_per_a": fit.kt_nm_per_a * 1e3,
                "winding_resistance_ohm": fit.resistance_ohm,
                "no_load_current_a": fit.no_load_current_a,
                "runs_kt_i0": list(fit.runs_kt),
                "runs_r": list(fit.runs_r),
                "warnings": self.motor_fit_warnings,
            }
        return {
            "runs": [r.to_dict() for r in self.runs],
            "calibration": self.calibration.to_dict(),
            "session": self.session.source,
            "model": (
                "B-series torque match at J = 0 on the robot's fitted DC motor (trackkit.motor) at each "
                "run's measured voltage; model_nominal_thrust_gf: on the paper's nominal line"
            ),
            "motor_fit": motor_fit,
        }


def expected_pulses(protocol_name: str | None) -> int | None:
    """Number of relay-on phases of a protocol (None without one)."""
    return None if not protocol_name else len(expected_on_s(protocol_name))


def expected_on_s(protocol_name: str | None) -> tuple[float, ...]:
    """Planned durations of a protocol's relay-on phases (empty without one)."""
    if not protocol_name:
        return ()

    phases = load_protocol(protocol_name).phases
    return tuple(float(ph.planned_duration_s) for ph in phases if ph.relay and ph.planned_duration_s)


def analyse_session(path: str | Path, *, robot: Any = None) -> SessionResult:
    """Analyse every run of a session file.

    Parameters
    ----------
    path : path-like
        The session TOML.
    robot : Robot, optional
        For the motor line of the model (default: the bundled robot).
    """
    return analyse(load_session(path), robot=robot)


def analyse(session: Session, *, robot: Any = None) -> SessionResult:
    """Analyse a validated :class:`Session` (see :func:`analyse_session`)."""
    robot = robot if robot is not None else load_robot()
    motor = DCMotor.from_config(robot.motor)
    calibration = session_calibration(session)
    expected = expected_pulses(session.protocol)
    on_s = expected_on_s(session.protocol)
    runs = []
    for spec in session.run:
        trial = read_bench_log(session.folder / spec.file)
        analysis = analyse_log(trial, counts_per_gram=calibration.counts_per_gram, settings=session.analysis)
        prop = Propeller(spec.blades, spec.diameter_mm, spec.pitch_ratio, spec.area_ratio)
        volts = [p.voltage_v for p in analysis.pulses if math.isfinite(p.voltage_v)]
        if not volts:
            raise InputError(
                f"{session.folder / spec.file}: expected bus voltages in the settled pulses (for the "
                "model at the run's voltage), found none"
            )
        model = bollard(prop, motor, float(np.mean(volts)))
        runs.append(
            RunResult(spec, analysis, model, expected, on_s, nominal=bollard_point(prop, robot.motor))
        )
    return SessionResult(session, calibration, runs, _session_motor_fit(runs, robot), robot.motor)


def _session_motor_fit(runs: list[RunResult], robot: Any) -> Any:
    """This session's motor constants (:func:`trackkit.motor.fit_motor`), or None."""
    rows = [r.to_dict() for r in runs]
    rows = [d for d in rows if all(math.isfinite(d[k]) for k in ("thrust_gf", "current_a", "voltage_v"))]
    if len({(d["blades"], d["diameter_mm"]) for d in rows}) < 2:
        return None
    p = robot.propeller
    own = (p.blades, p.diameter_mm, p.pitch_ratio, p.area_ratio)
    mine = [
        d["file"] for d in rows if (d["blades"], d["diameter_mm"], d["pitch_ratio"], d["area_ratio"]) == own
    ]
    try:
        return fit_motor(rows, resistance_from=mine or None)
    except InputError:
        return None


def analyse_file(
    path: str | Path,
    *,
    counts_per_gram: float,
    blades: int,
    diameter_mm: float,
    pitch_ratio: float = 0.6,
    area_ratio: float = 0.40,
    protocol: str | None = None,
    robot: Any = None,
    settings: DynoSettings = DynoSettings(),
) -> SessionResult:
    """Analyse one HX711 log as a one-run session (no session file needed)."""
    path = Path(path)
    if not path.is_file():
        raise InputError(f"{path}: expected an HX711 bench log, found nothing there")
    spec = build(
        RunSpec,
        {
            "file": path.name,
            "blades": blades,
            "diameter_mm": diameter_mm,
            "pitch_ratio": pitch_ratio,
            "area_ratio": area_ratio,
        },
        origin=str(path),
    )
    try:
        session = Session(
            run=[spec],
            name=path.stem,
            counts_per_gram=counts_per_gram,
            protocol=protocol,
            analysis=settings,
            source=str(path),
        )
    except FieldError as exc:
        raise InputError(f"{path}: {exc.problem}") from None
    return analyse(session, robot=robot)


# ----------------------------------------------------------------------------- thrust stands


def thrust_stand_summary(trial: Trial) -> dict[str, Any]:
    """Summarise an RCbenchmark/Tyto trial (:func:`trackkit.io.dyno.read_rcbenchmark`).

    ``step_averaged`` is true when rows are steps (median row interval over
    0.5 s). A *sweep* starts wherever the ESC signal drops by more than 50 µs.
    ``steps`` has one row per (sweep, ESC value), robust means over its rows.
    ``repeat_spread_pct`` is, over ESC values present in more than one sweep
    with thrust above 5 gf, the largest (max − min) / mean thrust. ``tare`` is
    the reader's motor-off tare report (:func:`trackkit.io.dyno.tare_motor_off`).

    Examples
    --------
    >>> import pandas as pd
    >>> from trackkit.trial import make_trial
    >>> tr = make_trial(pd.DataFrame({"t_s": [0.0, 4.0, 8.0], "esc_us": [1100, 1200, 1300],
    ...     "thrust_gf": [5.0, 10.0, 20.0], "current_a": [0.5, 1.0, 2.0], "voltage_v": 7.8,
    ...     "power_w": [3.9, 7.8, 15.6]}), source="dyno")
    >>> s = thrust_stand_summary(tr)
    >>> s["thrust_gf_max"], s["sweeps"], s["step_averaged"], round(s["thrust_gf_per_w_at_max"], 3)
    (20.0, 1, True, 1.282)
    """
    d = trial.data
    t = trial.t_s
    dt = np.diff(d["t_recorded_s"].to_numpy(float) if "t_recorded_s" in d else t)
    positive = dt[dt > 0]
    step_averaged = bool(len(positive) and np.median(positive) > 0.5)
    esc = d["esc_us"].to_numpy(float) if "esc_us" in d else np.zeros(len(d))
    sweep = np.r_[0, np.cumsum(np.diff(esc) < -50)] if len(esc) else np.zeros(0, int)

    def col(name: str) -> np.ndarray:
        return d[name].to_numpy(float) if name in d else np.full(len(d), np.nan)

    thrust, current, voltage, power = col("thrust_gf"), col("current_a"), col("voltage_v"), col("power_w")
    frame = pd.DataFrame(
        {"sweep": sweep + 1, "esc_us": esc, "thrust_gf": thrust, "current_a": current}
        | {"voltage_v": voltage, "power_w": power}
    )
    steps = []
    for (sw, e), group in frame.groupby(["sweep", "esc_us"], sort=False):
        row: dict[str, Any] = {"sweep": int(sw), "esc_us": float(e), "rows": len(group)}
        for name in ("thrust_gf", "current_a", "voltage_v", "power_w"):
            row[name] = robust_mean(group[name].to_numpy())[0]
        row["thrust_gf_per_w"] = row["thrust_gf"] / row["power_w"] if row["power_w"] else math.nan
        steps.append(row)
    spread = math.nan
    table = pd.DataFrame(steps)
    if len(table) and table["sweep"].nunique() > 1:
        worst = []
        for _, group in table.groupby("esc_us"):
            if group["sweep"].nunique() > 1 and group["thrust_gf"].mean() > 5:
                worst.append(
                    (group["thrust_gf"].max() - group["thrust_gf"].min()) / group["thrust_gf"].mean()
                )
        spread = 100 * max(worst) if worst else math.nan
    i_max = int(np.nanargmax(thrust)) if np.isfinite(thrust).any() else 0
    return {
        "file": trial.origin,
        "format": "rcbenchmark",
        "rows": len(d),
        "duration_s": float(t[-1] - t[0]),
        "step_averaged": step_averaged,
        "sweeps": int(sweep.max() + 1) if len(sweep) else 0,
        "time_repaired_rows": list(trial.meta.extra.get("time_repaired_rows", [])),
        "tare": trial.meta.extra.get("tare", {"applied": False, "warning": "not read by read_rcbenchmark"}),
        "thrust_gf_max": float(np.nanmax(thrust)),
        "current_a_max": float(np.nanmax(current)),
        "voltage_v_min": float(np.nanmin(voltage)),
        "voltage_v_max": float(np.nanmax(voltage)),
        "power_w_max": float(np.nanmax(power)),
        "thrust_gf_per_w_at_max": float(thrust[i_max] / power[i_max]) if power[i_max] else math.nan,
        "esc_us_at_max": float(esc[i_max]),
        "repeat_spread_pct": spread,
        "steps": steps,
    }


__all__ = [
    "Calibration",
    "CalibrationPoint",
    "DynoSettings",
    "MODEL_TOLERANCE",
    "LogAnalysis",
    "PulseResult",
    "RunResult",
    "RunSpec",
    "Session",
    "SessionResult",
    "analyse",
    "analyse_file",
    "analyse_log",
    "analyse_session",
    "calibration_from_file",
    "expected_on_s",
    "expected_pulses",
    "find_pulses",
    "fit_calibration",
    "load_session",
    "reject_glitches",
    "robust_mean",
    "session_calibration",
    "thrust_stand_summary",
    "thrust_trace",
]
