"""Side-view leap metrics of any trial (tracked video or simulation).

The trial needs ``t_s``, ``x_mm``, ``z_mm`` (the body reference point; z up) and,
for ``pitch_at_exit_deg``, ``pitch_deg``. Positions and velocities come from the
smoother of :mod:`trackkit.analysis.kinematics` (its settings are in the
``definitions`` block of the result).

Definitions (also returned in ``definitions``):

* The **airborne segment** is the time between an up-crossing of the water line
  by the smoothed reference point height and the next down-crossing (or the end
  of the track); crossing times are interpolated linearly between samples. With
  several segments, the one with the highest apex is the leap. With no water line
  (``waterline_z_mm=None``, e.g. a ball toss) the whole track is the airborne
  segment and its first and last samples stand for the crossings.
* ``leap_height_bl``: apex of the smoothed reference point above the water line
  (above the first sample without a water line), in body lengths.
* ``leap_length_bl``: horizontal distance between the up- and down-crossings.
* ``exit_speed_m_s``, ``exit_angle_deg``: velocity at the up-crossing from a
  Savitzky–Golay fit whose window is set in **time**, ``exit_window_ms``
  (default :data:`EXIT_WINDOW_MS` = 50 ms: the largest odd number of samples
  spanning no more than it, at least 5 for the cubic), not in samples: the burst
  from the end of the pitch-up to full exit lasts 60 ms in the default leap
  simulation (and the 65 mm body crosses the surface in ~45 ms at 1.5 m/s), so
  the old fixed 9 samples (90 ms at the robot's 100 Hz) averaged the thrust
  phase into the exit velocity (−2.4 % against the simulator's true speed at
  the same instant, −1.1 % with 50 ms),
  while at 240 fps 50 ms is 11 samples, enough to average tracking noise. Angle
  above the horizontal, ``atan2(vz, |vx|)``. ``pitch_at_exit_deg`` uses the
  same window. The window used is in ``exit_window_ms`` and the definitions.
* ``flight_time_s``: down-crossing time minus up-crossing time.
* ``flight_g_m_s2``: ``-2 c`` of the least-squares parabola ``z = a + b t + c t²``
  fitted to the raw heights of the **fully airborne** samples of the airborne
  segment (issue 13; 9.81 for free flight, a check of scale and frame rate):

  - with the body's silhouette (``outline_mm``, e.g.
    ``trackkit.geometry.hull_outline_mm(robot.hull.side)``, and a
    ``pitch_deg`` column): the samples whose whole outline, rotated to the
    sample's pitch, is above the water line (its lowest point ``z + min(x_b
    sin θ + z_b cos θ)`` above it); the contiguous stretch around the apex.
    Wet, thrusting samples near the crossings are excluded.
  - otherwise (a blob, or no water line): the **longest ballistic stretch** of
    the segment found by a residual test (:func:`ballistic_stretch`), so frames
    where a hand still holds the object, or a body still thrusting through the
    surface, are excluded.

  ``flight_fit_method``, ``flight_fit_samples``, ``flight_fit_start_s``,
  ``flight_fit_end_s`` and ``flight_fit_rms_mm`` (RMS residual of the fit)
  report what was fitted. Fewer than 4 samples give NaN.
* ``max_speed_bl_s``: largest smoothed speed over the whole track.
* ``pitch_at_exit_deg``: smoothed pitch at the up-crossing (exit window).

Metrics that cannot be measured (no crossing, too few samples) are NaN (``null``
in JSON).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from trackkit.analysis.kinematics import Smoother, kinematics, noise_sigma, sample_rate_hz, smooth_series
from trackkit.errors import InputError
from trackkit.results import Result, not_json, with_definitions
from trackkit.trial import Trial, require_columns

KEYS = (
    "leap_height_bl",
    "leap_length_bl",
    "exit_speed_m_s",
    "exit_angle_deg",
    "flight_time_s",
    "flight_g_m_s2",
    "max_speed_bl_s",
    "pitch_at_exit_deg",
)

FLIGHT_FIT_KEYS = (
    "flight_fit_method",
    "flight_fit_samples",
    "flight_fit_start_s",
    "flight_fit_end_s",
    "flight_fit_rms_mm",
    "exit_window_ms",
)
"""What the flight fit used and the exit smoother's window (in metrics.json, not table rows)."""

EXIT_WINDOW_MS = 50.0
"""Default time window of the exit speed and angle smoother (see the module docstring)."""

BALLISTIC_K = 4.0
"""Residual test: a sample is ballistic while the fit's residuals stay within this many noise sigmas."""


@dataclass(frozen=True)
class Leap:
    """The airborne segment of a side-view track (times in s, positions in mm).

    ``t_up_s``/``t_down_s`` are NaN when the segment starts or ends outside the
    track; ``i0``..``i1`` are the sample indices inside the segment.
    """

    t_up_s: float
    t_down_s: float
    t_apex_s: float
    x_up_mm: float
    x_down_mm: float
    z_apex_mm: float
    i0: int
    i1: int


@dataclass(frozen=True)
class SideMetrics(Result):
    """What :func:`leap_metrics` returns: the keys :data:`KEYS` and :data:`FLIGHT_FIT_KEYS`.

    ``definitions`` (:func:`definitions`) is worded from the settings the run
    used (smoothers, water line, sample rate, flight-fit method), which are kept
    as attributes outside the JSON.
    """

    leap_height_bl: float = math.nan
    leap_length_bl: float = math.nan
    exit_speed_m_s: float = math.nan
    exit_angle_deg: float = math.nan
    flight_time_s: float = math.nan
    flight_g_m_s2: float = math.nan
    max_speed_bl_s: float = math.nan
    pitch_at_exit_deg: float = math.nan
    flight_fit_method: str | None = None
    flight_fit_samples: float = math.nan
    flight_fit_start_s: float = math.nan
    flight_fit_end_s: float = math.nan
    flight_fit_rms_mm: float = math.nan
    exit_window_ms: float = math.nan
    smoother: Smoother = not_json(default_factory=Smoother)
    exit_smoother: Smoother | None = not_json(default=None)
    waterline_z_mm: float | None = not_json(default=0.0)
    rate_hz: float | None = not_json(default=None)

    @property
    def definitions(self) -> dict[str, str]:  # type: ignore[override]
        """How each metric was measured in this run (:func:`definitions`)."""
        return definitions(
            self.smoother, self.waterline_z_mm, exit_smoother=self.exit_smoother, rate_hz=self.rate_hz,
            flight_method=self.flight_fit_method,
        )  # fmt: skip


def _cross(t: np.ndarray, z: np.ndarray, i: int, level: float) -> float:
    """Time where z crosses ``level`` between samples i and i + 1 (linear)."""
    dz = z[i + 1] - z[i]
    f = 0.0 if dz == 0 else (level - z[i]) / dz
    return float(t[i] + f * (t[i + 1] - t[i]))


def find_leap(
    t_s: np.ndarray, x_mm: np.ndarray, z_mm: np.ndarray, waterline_z_mm: float | None
) -> Leap | None:
    """The airborne segment with the highest apex, or None when the track never rises above the line.

    Examples
    --------
    >>> t = np.linspace(0.0, 1.0, 101)
    >>> z = -10.0 + 100.0 * t - 100.0 * t**2          # above 0 between ~0.113 and ~0.887 s
    >>> lp = find_leap(t, 200.0 * t, z, 0.0)
    >>> round(lp.t_up_s, 3), round(lp.t_down_s, 3), round(lp.z_apex_mm, 3)
    (0.113, 0.887, 15.0)
    """
    t, x, z = (np.asarray(a, dtype=float) for a in (t_s, x_mm, z_mm))
    n = len(t)
    if waterline_z_mm is None:
        i_up, i_down = 0, n - 1
        above = np.ones(n, dtype=bool)
        segments = [(0, n - 1)]
    else:
        above = z > waterline_z_mm
        if not above.any():
            return None
        edges = np.flatnonzero(np.diff(above.astype(int)))
        starts = [0] if above[0] else []
        starts += [int(e + 1) for e in edges if not above[e]]
        segments = []
        for s in starts:
            later = np.flatnonzero(~above[s:])
            segments.append((s, s + int(later[0]) - 1 if len(later) else n - 1))
    best = max(segments, key=lambda seg: z[seg[0] : seg[1] + 1].max())
    i_up, i_down = best
    k = i_up + int(np.argmax(z[i_up : i_down + 1]))
    t_apex, z_apex = float(t[k]), float(z[k])
    if 0 < k < n - 1 and (waterline_z_mm is None or above[k - 1 : k + 2].all()):
        # parabola through the three samples around the maximum
        z0, z1, z2 = z[k - 1], z[k], z[k + 1]
        den = z0 - 2 * z1 + z2
        if den < 0:
            off = 0.5 * (z0 - z2) / den
            z_apex = float(z1 - 0.25 * (z0 - z2) * off)
            t_apex = float(t[k] + off * 0.5 * (t[k + 1] - t[k - 1]))
    if waterline_z_mm is None:
        t_up, t_down = float(t[0]), float(t[-1])
    else:
        t_up = _cross(t, z, i_up - 1, waterline_z_mm) if i_up > 0 else math.nan
        t_down = _cross(t, z, i_down, waterline_z_mm) if i_down < n - 1 else math.nan
    x_up = float(np.interp(t_up, t, x)) if math.isfinite(t_up) else math.nan
    x_down = float(np.interp(t_down, t, x)) if math.isfinite(t_down) else math.nan
    return Leap(t_up, t_down, t_apex, x_up, x_down, z_apex, i_up, i_down)


def definitions(
    smoother: Smoother,
    waterline_z_mm: float | None,
    *,
    exit_smoother: Smoother | None = None,
    rate_hz: float | None = None,
    flight_method: str | None = None,
) -> dict[str, str]:
    """How each side-view metric is measured (for reports and ``metrics.json``)."""
    sm = f"Savitzky-Golay window {smoother.window} samples, degree {smoother.polyorder}"
    ex = exit_smoother or smoother
    exit_sm = f"Savitzky-Golay window {ex.window} samples, degree {ex.polyorder}"
    if rate_hz:
        exit_sm += f", {1000.0 * ex.window / rate_hz:.4g} ms at {rate_hz:.4g} Hz"
    line = (
        f"water line z = {waterline_z_mm:g} mm"
        if waterline_z_mm is not None
        else "no water line: the whole track is the airborne segment"
    )
    fit = {
        "silhouette": "the samples whose whole hull outline, at the sample's pitch, is above the water line "
        "(the contiguous stretch around the apex)",
        "ballistic": f"the longest stretch around the apex whose parabola fit keeps every residual within "
        f"{BALLISTIC_K:g} noise sigmas (noise from the second differences of the heights)",
    }.get(flight_method or "", "the fully airborne samples (silhouette above the water line, or the longest "
          "ballistic stretch by a residual test)")  # fmt: skip
    return {
        "airborne_segment": f"between the up- and down-crossing of the smoothed reference point ({line}); "
        "the highest-apex segment when there are several",
        "leap_height_bl": "apex of the smoothed reference point above the water line (above the first "
        "sample when there is none), body lengths",
        "leap_length_bl": "horizontal distance between the up- and down-crossings, body lengths",
        "exit_speed_m_s": f"smoothed speed at the up-crossing ({exit_sm}; the window is set in time, "
        f"exit_window_ms)",
        "exit_angle_deg": "smoothed velocity direction at the up-crossing (exit window), degrees above "
        "horizontal",
        "flight_time_s": "down-crossing time minus up-crossing time",
        "flight_g_m_s2": "-2c of the least-squares parabola z = a + b t + c t^2 fitted to the raw heights of "
        f"{fit}; flight_fit_* report the method, samples, time span and RMS residual",
        "max_speed_bl_s": f"largest smoothed speed over the whole track ({sm}), body lengths per second",
        "pitch_at_exit_deg": "smoothed pitch (nose-up positive) at the up-crossing (exit window)",
        "reference_point": "body reference point = hull outline centroid (side view)",
    }


def flight_g(t_s: np.ndarray, z_mm: np.ndarray) -> float:
    """Downward acceleration (m/s²) of the least-squares parabola through (t, z); NaN with < 4 samples.

    Examples
    --------
    >>> t = np.linspace(0, 0.3, 10)
    >>> round(flight_g(t, 1000.0 * (1.2 * t - 0.5 * 9.81 * t**2)), 6)
    9.81
    """
    return parabola_fit(t_s, z_mm)[0]


def parabola_fit(t_s: np.ndarray, z_mm: np.ndarray) -> tuple[float, float, int]:
    """``(g_m_s2, rms_residual_mm, samples)`` of the least-squares parabola through the finite (t, z).

    NaNs with fewer than 4 samples.
    """
    t, z = np.asarray(t_s, dtype=float), np.asarray(z_mm, dtype=float)
    good = np.isfinite(z)
    n = int(good.sum())
    if n < 4:
        return math.nan, math.nan, n
    tt = t[good] - t[good].mean()
    coef = np.polynomial.polynomial.polyfit(tt, z[good], 2)
    resid = z[good] - np.polynomial.polynomial.polyval(tt, coef)
    return float(-2.0 * coef[2] / 1000.0), float(np.sqrt(np.mean(resid**2))), n


def lowest_point_mm(z_mm: np.ndarray, pitch_deg: np.ndarray, outline_mm: np.ndarray) -> np.ndarray:
    """Height of the lowest point of the body outline at each sample (mm, same frame as ``z_mm``).

    ``outline_mm`` is (N, 2) in the body frame about the reference point (x forward, z up); at pitch
    θ (nose-up positive) a point's height is ``z + x_b sin θ + z_b cos θ``.

    Examples
    --------
    >>> sq = np.array([[10.0, 5.0], [-10.0, 5.0], [-10.0, -5.0], [10.0, -5.0]])
    >>> lowest_point_mm(np.array([100.0, 100.0]), np.array([0.0, 90.0]), sq).round(6).tolist()
    [95.0, 90.0]
    """
    th = np.radians(np.asarray(pitch_deg, dtype=float))[:, None]
    xb, zb = np.asarray(outline_mm, dtype=float).T
    return np.asarray(z_mm, dtype=float) + (xb[None, :] * np.sin(th) + zb[None, :] * np.cos(th)).min(axis=1)


def _run_around(mask: np.ndarray, k: int) -> tuple[int, int] | None:
    """The contiguous True run containing ``k`` (else the longest one), inclusive; None if none."""
    idx = np.flatnonzero(mask)
    if not len(idx):
        return None
    breaks = np.flatnonzero(np.diff(idx) > 1)
    starts = np.r_[idx[0], idx[breaks + 1]]
    ends = np.r_[idx[breaks], idx[-1]]
    for a, b in zip(starts, ends, strict=True):
        if a <= k <= b:
            return int(a), int(b)
    best = int(np.argmax(ends - starts))
    return int(starts[best]), int(ends[best])


def noise_sigma_mm(z_mm: np.ndarray) -> float:
    """Robust white-noise sigma of a height series from its second differences (mm).

    A parabola has constant second differences; white noise of sigma s gives them a
    spread of ``sqrt(6) s``: ``1.4826 MAD(d2) / sqrt(6)`` (:func:`~trackkit.analysis.kinematics.noise_sigma`
    of order 2).
    """
    return noise_sigma(z_mm, order=2)


def ballistic_stretch(
    t_s: np.ndarray, z_mm: np.ndarray, *, k_sigma: float = BALLISTIC_K, seed: int | None = None
) -> tuple[int, int, float]:
    """The longest ballistic stretch around the apex: ``(first, last, noise_sigma_mm)``, inclusive.

    Starting from the 7 finite samples around ``seed`` (default: the highest
    sample), the stretch grows one sample at a time, first on the side whose next
    sample fits better, while the residual of the new sample from the parabola
    refitted with it stays within ``k_sigma`` noise sigmas (:func:`noise_sigma_mm`,
    at least 1e-6 of the height range, for exact data). One sample outside is
    taken as an outlier if the sample after it is inside again; two in a row end
    that side. Where something else than gravity acts (a hand holding a ball,
    thrust through the surface) the residuals grow and stop it. NaN heights are
    skipped.

    Examples
    --------
    >>> t = np.arange(0, 1.0, 0.02)
    >>> z = np.where(t < 0.3, 300.0 * t, 90.0 + 2000.0 * (t - 0.3) - 4905.0 * (t - 0.3) ** 2)
    >>> a, b, _ = ballistic_stretch(t, z)        # carried up at 0.3 m/s, then thrown at 2 m/s
    >>> round(float(t[a]), 2), round(float(t[b]), 2)
    (0.3, 0.98)
    """
    t, z = np.asarray(t_s, dtype=float), np.asarray(z_mm, dtype=float)
    idx = np.flatnonzero(np.isfinite(z))
    if len(idx) < 4:
        return 0, len(z) - 1, math.nan
    tc, zc = t[idx], z[idx]
    n = len(idx)
    sigma = max(noise_sigma_mm(zc), 1e-6 * max(float(np.ptp(zc)), 1.0))
    limit = k_sigma * sigma
    k = int(np.argmax(zc)) if seed is None else int(np.clip(np.searchsorted(idx, seed), 0, n - 1))
    a, b = max(k - 3, 0), min(k + 3, n - 1)

    def residual(lo: int, hi: int, at: int) -> float:
        tt = tc[lo : hi + 1] - tc[lo : hi + 1].mean()
        coef = np.polynomial.polynomial.polyfit(tt, zc[lo : hi + 1], 2)
        return float(abs(zc[at] - np.polynomial.polynomial.polyval(tt[at - lo], coef)))

    def grow(lo: int, hi: int, side: int) -> tuple[float, int, int] | None:
        """(residual, lo, hi) after adding one sample (or an outlier and the next) on ``side``, or None."""
        for step in (1, 2):
            nlo, nhi = (lo - step, hi) if side < 0 else (lo, hi + step)
            if nlo < 0 or nhi > n - 1:
                return None
            r = residual(nlo, nhi, nlo if side < 0 else nhi)
            if r <= limit:
                return r, nlo, nhi
        return None

    while True:
        options = [g for g in (grow(a, b, -1), grow(a, b, +1)) if g is not None]
        if not options:
            return int(idx[a]), int(idx[b]), sigma
        _, a, b = min(options)


def leap_metrics(
    trial: Trial,
    *,
    body_length_mm: float,
    waterline_z_mm: float | None = 0.0,
    smoother: Smoother | None = None,
    outline_mm: np.ndarray | None = None,
    exit_window_ms: float = EXIT_WINDOW_MS,
) -> SideMetrics:
    """Leap metrics of a side-view trial: :class:`SideMetrics` (keys :data:`KEYS`, :data:`FLIGHT_FIT_KEYS`).

    Parameters
    ----------
    trial : Trial
        Columns ``t_s``, ``x_mm``, ``z_mm`` and optionally ``pitch_deg``.
    body_length_mm : float
        Length of one body length (BL), mm.
    waterline_z_mm : float or None
        Height of the water line in the trial's z (0 in the lab frame); None for a
        track in air without one.
    smoother : Smoother, optional
        Smoother of the positions and of ``max_speed_bl_s`` (default 9 samples, cubic).
    outline_mm : array (N, 2), optional
        The body's silhouette about the reference point (x forward, z up), e.g.
        ``trackkit.geometry.hull_outline_mm(robot.hull.side)``: with a water
        line and ``pitch_deg``, ``flight_g_m_s2`` is fitted where the whole body
        is above it; without, over the longest ballistic stretch.
    exit_window_ms : float
        Time window of the exit speed, angle and pitch smoother (default 50 ms).

    Examples
    --------
    >>> import pandas as pd
    >>> from trackkit.trial import make_trial
    >>> t = np.arange(0, 0.4, 0.002)
    >>> vx, vz, g = 0.8, 1.2, 9.81          # m/s; crosses z = 0 upward at t = 0.1 s
    >>> tt = t - 0.1
    >>> z = 1000 * (vz * tt - 0.5 * g * tt**2)
    >>> tr = make_trial(pd.DataFrame({"t_s": t, "x_mm": 1000 * vx * t, "z_mm": z, "pitch_deg": 40.0 + 0 * t}))
    >>> m = leap_metrics(tr, body_length_mm=65.0)
    >>> round(m["exit_speed_m_s"], 4), round(m["exit_angle_deg"], 2), round(m["flight_g_m_s2"], 3)
    (1.4422, 56.31, 9.81)
    >>> m["flight_fit_method"], m["exit_window_ms"]
    ('ballistic', 50.0)
    """
    if body_length_mm is None or not body_length_mm > 0:
        raise InputError(f"{trial.origin}: expected a positive body length in mm, found {body_length_mm}")
    require_columns(trial.data, ["t_s", "x_mm", "z_mm"], trial.origin)
    sm = smoother or Smoother()
    bl = float(body_length_mm)
    kin = kinematics(trial, body_length_mm=bl, smoother=sm)
    t = trial.t_s
    rate = sample_rate_hz(trial)
    exit_sm = Smoother.from_ms(exit_window_ms, rate, polyorder=sm.polyorder) if rate else sm
    xs, zs = kin["x_s_mm"].to_numpy(), kin["z_s_mm"].to_numpy()
    out: dict[str, Any] = {}
    out["exit_window_ms"] = 1000.0 * exit_sm.window / rate if rate else math.nan
    out["max_speed_bl_s"] = float(np.nanmax(kin["speed_m_s"].to_numpy())) * 1000.0 / bl
    leap = find_leap(t, xs, zs, waterline_z_mm)
    if leap is not None:
        base = waterline_z_mm if waterline_z_mm is not None else float(zs[0])
        out["leap_height_bl"] = (leap.z_apex_mm - base) / bl
        out["leap_length_bl"] = abs(leap.x_down_mm - leap.x_up_mm) / bl
        out["flight_time_s"] = leap.t_down_s - leap.t_up_s
        if math.isfinite(leap.t_up_s):
            x_raw, z_raw = trial.column("x_mm"), trial.column("z_mm")
            vx = float(np.interp(leap.t_up_s, t, smooth_series(t, x_raw, smoother=exit_sm, deriv=1))) / 1e3
            vz = float(np.interp(leap.t_up_s, t, smooth_series(t, z_raw, smoother=exit_sm, deriv=1))) / 1e3
            out["exit_speed_m_s"] = math.hypot(vx, vz)
            out["exit_angle_deg"] = math.degrees(math.atan2(vz, abs(vx)))
            if "pitch_deg" in trial.data.columns:
                pitch_s = smooth_series(t, trial.column("pitch_deg"), smoother=exit_sm)
                out["pitch_at_exit_deg"] = float(np.interp(leap.t_up_s, t, pitch_s))
        span, method = _flight_samples(trial, leap, waterline_z_mm, outline_mm)
        if span is not None:
            a, b = span
            g, rms, n = parabola_fit(t[a : b + 1], _measured_z(trial)[a : b + 1])
            out.update(
                flight_g_m_s2=g, flight_fit_method=method, flight_fit_samples=n,
                flight_fit_start_s=float(t[a]), flight_fit_end_s=float(t[b]), flight_fit_rms_mm=rms,
            )  # fmt: skip
        else:
            out.update(flight_fit_method=method, flight_fit_samples=0)
    return SideMetrics(**out, smoother=sm, exit_smoother=exit_sm, waterline_z_mm=waterline_z_mm, rate_hz=rate)


def side_metrics(trial: Trial, **options: Any) -> dict[str, Any]:
    """:func:`leap_metrics` as its JSON, with ``definitions``, in a dict the caller may edit.

    The form the video tracker builds its ``metrics`` from; new code uses
    :func:`leap_metrics` (options are the same).
    """
    return with_definitions(leap_metrics(trial, **options))


def _measured_z(trial: Trial) -> np.ndarray:
    """Raw heights, NaN where a ``flag`` column says the position was not measured (not ``ok``)."""
    z = trial.column("z_mm").copy()
    if "flag" in trial.data.columns:  # interpolated or edge-clipped positions are not measured heights
        z[trial.data["flag"].astype(str).to_numpy() != "ok"] = np.nan
    return z


def _flight_samples(
    trial: Trial, leap: Leap, waterline_z_mm: float | None, outline_mm: np.ndarray | None
) -> tuple[tuple[int, int] | None, str]:
    """Inclusive sample span of the fully airborne samples and the method that found it."""
    z = _measured_z(trial)
    lo, hi = leap.i0, leap.i1
    if not np.isfinite(z[lo : hi + 1]).any():
        return None, "none"
    apex = lo + int(np.nanargmax(z[lo : hi + 1]))
    if outline_mm is not None and waterline_z_mm is not None and "pitch_deg" in trial.data.columns:
        low = lowest_point_mm(z[lo : hi + 1], trial.column("pitch_deg")[lo : hi + 1], outline_mm)
        run = _run_around(low > waterline_z_mm, apex - lo)
        return (None if run is None else (lo + run[0], lo + run[1])), "silhouette"
    a, b, _ = ballistic_stretch(trial.t_s[lo : hi + 1], z[lo : hi + 1], seed=apex - lo)
    return (lo + a, lo + b), "ballistic"
