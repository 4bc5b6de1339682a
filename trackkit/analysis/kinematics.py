"""Smoothed positions and derivatives of a trial (Savitzky–Golay).

One smoother for every source (tracked video, telemetry, simulation), so a metric
means the same thing whatever made the trial:

* A local polynomial of degree ``polyorder`` (default 3) is fitted by least squares
  to ``window`` consecutive samples (default 9, odd) centred on each sample; the
  smoothed value and the derivative are those of the fitted polynomial at the
  sample. This is the Savitzky–Golay filter for uniformly spaced samples
  (what ``scipy.signal.savgol_filter`` computes with ``mode="interp"`` at the
  ends, to 1e-9, 2e-14 for the default 9-sample cubic; done here with numpy:
  importing ``scipy.signal`` costs a fresh ``trackkit track`` process about
  0.8 s, more than decoding a 300-frame clip);
  for non-uniform sample times the same local fit is made on the actual times.
* A polynomial of degree ``polyorder`` is reproduced exactly, so a parabola (free
  flight) has exact velocities with any window.
* Samples with NaN positions are interpolated linearly before smoothing (the
  tracker flags them); the derivatives there are then approximate.

The window and order used are returned by :func:`smoother_info` and written into
the trial metadata (``extra["smoother"]``) by :func:`add_kinematics`.
:meth:`Smoother.from_ms` sets the window in time instead (the largest odd number
of samples spanning no more than it, never fewer than the fit needs), so a metric
means the same thing at 30 fps, 100 Hz or 240 fps; the leap's exit speed uses it.
:func:`auto_smoother` chooses the window from the data instead (what ``trackkit track``
does unless ``--smooth`` is given): the shortest window whose speed noise, propagated
from the white position noise measured on the track (:func:`noise_sigma`), is at most
:data:`AUTO_SPEED_NOISE_FRACTION` of the track's median speed, between
:data:`AUTO_MIN_WINDOW` samples and :data:`AUTO_MAX_WINDOW_MS`. A fixed number of
samples lets the noise of a speed grow with the frame rate (its maximum then comes out
high: 2–9 % at 500–800 fps with 9 samples); a fixed time lets it grow with the position
noise; this window holds the speed noise itself, and is shortened (never below 9) where
a longer one would not follow the motion (Lepski's rule, :data:`AUTO_BIAS_K`).
:func:`speed_uncertainty` gives a speed's error from the residuals, white or not.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from typing import Any

import numpy as np
import pandas as pd

from trackkit.errors import FieldError, InputError
from trackkit.trial import Trial, TrialMeta

DEFAULT_WINDOW = 9
DEFAULT_POLYORDER = 3

AUTO_SPEED_NOISE_FRACTION = 0.005
"""Speed noise (1 sigma, the worst sample: the ends) the automatic window allows, as a fraction
of the median speed: a quarter of the #5 tolerance on a maximum speed (2 %), so that the maximum
of a noisy speed series (about 2-3 sigma above the truth) stays inside it."""

AUTO_MIN_WINDOW = DEFAULT_WINDOW
"""Fewest samples of the automatic window: the fixed default's 9, which it only ever lengthens (at low
frame rates the 100 ms cap would otherwise leave 7 or 5 samples, more noise than the fixed window; and
where Lepski's rule went below 9 on the scorecard's pitch-ups and leaps, the shorter window's noise cost
more maximum speeds than the motion it followed)."""

AUTO_BIAS_K = 8.0
"""Lepski's rule of the automatic window: a longer window's derivative may differ from a shorter one's by
at most this many times the sum of their white-noise stds. White noise stays below about 3; the
tracker's slow wander of the reference point (2-8 times its white noise on the scorecard's scenes)
mostly stays below 8 (at 3 and 5 it shortened the windows of tracked scenes enough to cost more max
speeds than it saved); a real event that a longer window flattens goes far beyond it (a larval
zebrafish's C-start: 24,400 deg/s with 9 samples, 5,600 with the 97 the noise alone asks for)."""

AUTO_MAX_WINDOW_MS = 100.0
"""Longest automatic window, ms: the robot's fastest speed changes (the exit burst lasts about
60 ms, a turn's rate pulse 80-200 ms) are still followed by a cubic over 100 ms."""


@dataclass(frozen=True)
class Smoother:
    """Savitzky–Golay smoother settings.

    Attributes
    ----------
    window : int
        Odd number of samples in each local fit (shrunk to the series length).
    polyorder : int
        Degree of the local polynomial (< window).

    Examples
    --------
    >>> Smoother(window=7).info(100.0)["window_s"]
    0.07
    """

    window: int = DEFAULT_WINDOW
    polyorder: int = DEFAULT_POLYORDER

    def __post_init__(self) -> None:
        if self.window < 3 or self.window % 2 == 0:
            raise FieldError(
                "Smoother", "window", f"expected an odd window >= 3 samples, found {self.window}"
            )
        if not 1 <= self.polyorder < self.window:
            raise FieldError(
                "Smoother",
                "polyorder",
                f"expected 1 <= polyorder < window ({self.window}), found {self.polyorder}",
            )

    @classmethod
    def from_ms(cls, window_ms: float, rate_hz: float, polyorder: int = DEFAULT_POLYORDER) -> Smoother:
        """The smoother whose window is set in time: the largest odd sample count spanning no more.

        ``window_samples / rate_hz <= window_ms``, but at least ``polyorder + 2``
        (rounded up to odd) samples, the fewest a local fit of that degree can smooth.

        Examples
        --------
        >>> Smoother.from_ms(50.0, 100.0).window, Smoother.from_ms(50.0, 240.0).window
        (5, 11)
        """
        if not window_ms > 0 or not rate_hz > 0:
            raise InputError(
                f"smoother: expected a positive window (ms) and sample rate, found {window_ms}, {rate_hz}"
            )
        n = int(np.floor(window_ms * 1e-3 * rate_hz + 1e-9))
        n = n if n % 2 else n - 1
        least = polyorder + 2 + (polyorder % 2 == 0)
        return cls(window=max(n, least), polyorder=polyorder)

    def info(self, rate_hz: float | None = None) -> dict:
        """The settings as a dict for metadata and metric definitions."""
        out = {"method": "savitzky-golay", "window_samples": self.window, "polyorder": self.polyorder}
        if rate_hz:
            out["window_s"] = round(self.window / rate_hz, 9)
        return out


def noise_sigma(y: np.ndarray, order: int = 3) -> float:
    """Robust sigma of the white noise on a smooth series, from its ``order``-th differences.

    The ``k``-th difference of white noise of sigma ``s`` has the spread ``s sqrt(C(2k, k))``
    (sqrt(6) for the second, sqrt(20) for the third), while that of a smooth signal is small
    and nearly constant over a few samples: ``1.4826 MAD(d_k) / sqrt(C(2k, k))``, the median
    removed. NaNs are dropped; fewer than ``order + 3`` finite values give 0.

    Examples
    --------
    >>> y = 0.5 * np.arange(400.0) ** 2 + np.random.default_rng(0).normal(0.0, 0.1, 400)
    >>> round(noise_sigma(y), 1)
    0.1
    """
    z = np.asarray(y, dtype=float)
    z = z[np.isfinite(z)]
    if len(z) < order + 3:
        return 0.0
    d = np.diff(z, order)
    return float(1.4826 * np.median(np.abs(d - np.median(d))) / math.sqrt(math.comb(2 * order, order)))


def _derivative_rows(window: int, polyorder: int) -> np.ndarray:
    """(window, window) weights of the smoothed first derivative at each offset of one window, unit spacing.

    Row ``k`` gives the derivative at offset ``k - window // 2`` of the polynomial fitted to the
    window: the centre row is the interior filter, the others the end rows of :func:`_savgol_uniform`.
    """
    x, coef_of = _window_fit(window, polyorder)
    js = np.arange(polyorder + 1)
    return np.asarray((js * x[:, None] ** np.clip(js - 1, 0, None)) @ coef_of / (window // 2))


@functools.lru_cache(maxsize=256)
def derivative_noise_gain(window: int, polyorder: int = DEFAULT_POLYORDER) -> float:
    """Largest standard deviation of the smoothed first derivative per unit white noise, unit spacing.

    Over every row of the uniform Savitzky–Golay operator (the centre and the ends, where the
    polynomial of the first or last window is evaluated off-centre and the noise is about three
    times the centre's): multiply by ``sigma * rate_hz`` for the speed noise.

    Examples
    --------
    >>> round(derivative_noise_gain(9), 3), round(derivative_noise_gain(41), 3)
    (1.069, 0.125)
    """
    rows = _derivative_rows(window, polyorder)
    return float(np.sqrt((rows**2).sum(axis=1)).max())


def speed_uncertainty(
    t_s: np.ndarray,
    positions: list[np.ndarray],
    smoother: Smoother,
    *,
    reference_ms: float = AUTO_MAX_WINDOW_MS,
) -> float:
    """1-sigma uncertainty of a smoothed speed from the residuals of the positions, white or not.

    The residuals of each coordinate about its fit with a ``reference_ms`` window (at least the
    smoother's) are taken as the error: their autocovariance, up to the window's length, is
    propagated through the smoother's derivative rows (the worst one, as in
    :func:`derivative_noise_gain`). A slow wander of a tracked point, which white-noise estimates
    miss, is in it; so is any motion the reference cubic does not follow (an upper bound there).
    The largest over the coordinates, per second in the positions' unit; NaN with too few samples.

    Examples
    --------
    >>> t = np.arange(400) / 400.0
    >>> rng = np.random.default_rng(2)            # 0.09 mm of wander, correlated over 21 samples
    >>> wander = np.convolve(rng.normal(0.0, 0.1, 420), np.ones(21) / np.sqrt(21), "valid")[:400]
    >>> sm, why = auto_smoother(t, [300.0 * t + wander])
    >>> round(why["speed_noise"], 1), round(speed_uncertainty(t, [300.0 * t + wander], sm), 1)
    (1.4, 4.5)
    """
    t = np.asarray(t_s, dtype=float)
    n, window = len(t), smoother.window
    if n < 2 * window or not t[-1] > t[0]:
        return math.nan
    rate = (n - 1) / (t[-1] - t[0])
    reference = Smoother.from_ms(reference_ms, rate, polyorder=smoother.polyorder)
    if reference.window < window:
        reference = smoother
    rows = _derivative_rows(window, smoother.polyorder)
    lags = np.abs(np.subtract.outer(np.arange(window), np.arange(window)))
    worst = 0.0
    for y in positions:
        yf = _fill_nan(t, np.asarray(y, dtype=float))
        res = yf - smooth_series(t, yf, smoother=reference)
        res = res - res.mean()
        acov = np.array([np.dot(res[: n - k], res[k:]) / n for k in range(window)])
        worst = max(worst, float(np.max(((rows @ acov[lags]) * rows).sum(axis=1))))
    return float(math.sqrt(max(worst, 0.0)) * rate)


def _row_noise(window: int, polyorder: int, n: int) -> np.ndarray:
    """Per-sample std of the smoothed first derivative of ``n`` samples of unit white noise, unit spacing."""
    norms = np.sqrt((_derivative_rows(window, polyorder) ** 2).sum(axis=1))
    half = window // 2
    out = np.full(n, norms[half])
    out[:half], out[n - half :] = norms[:half], norms[half + 1 :]
    return out


def _longest_followed(
    t: np.ndarray, series: list[np.ndarray], *, least: int, longest: int, polyorder: int, k_sigma: float
) -> int:
    """The longest window (``least`` to ``longest`` samples) whose derivatives agree with every shorter one's.

    A ladder of odd windows (about 25 % apart, ``longest`` the last): a window is kept while, for every
    series and every sample, its derivative differs from each shorter window's by at most ``k_sigma``
    times the sum of the two noise stds (white noise of :func:`noise_sigma`; exact data, sigma 0,
    keeps ``least``). The first window that disagrees, and every longer one, is refused.
    """
    n = len(t)
    if longest <= least or n < least:
        return min(longest, least)
    ladder = [least]
    while ladder[-1] < longest:
        nxt = max(ladder[-1] + 2, int(round(ladder[-1] * 1.25)) // 2 * 2 + 1)
        ladder.append(min(nxt, longest))
    dt = (t[-1] - t[0]) / (n - 1)
    sigmas = [max(noise_sigma(y), 1e-9 * max(float(np.ptp(y)), 1.0)) for y in series]  # rounding
    kept: list[tuple[list[np.ndarray], np.ndarray]] = []  # (derivatives per series, noise per unit sigma)
    chosen = least
    for window in ladder:
        if window > (n if n % 2 else n - 1):
            break
        sm = Smoother(window=window, polyorder=polyorder)
        ders = [smooth_series(t, y, smoother=sm, deriv=1) for y in series]
        unit = _row_noise(window, polyorder, n) / dt
        for prev_ders, prev_unit in kept:
            for d, p, s in zip(ders, prev_ders, sigmas, strict=True):
                if np.any(np.abs(d - p) > k_sigma * s * (unit + prev_unit)):
                    return chosen
        kept.append((ders, unit))
        chosen = window
    return chosen


def auto_smoother(
    t_s: np.ndarray,
    positions: list[np.ndarray],
    *,
    polyorder: int = DEFAULT_POLYORDER,
    speed_noise_fraction: float = AUTO_SPEED_NOISE_FRACTION,
    min_window: int = AUTO_MIN_WINDOW,
    max_window_ms: float = AUTO_MAX_WINDOW_MS,
    rates: list[np.ndarray] | tuple = (),
) -> tuple[Smoother, dict]:
    """The smoother whose window holds the speed noise of this track; and what it was chosen from.

    The white noise of each position coordinate is measured on the track (:func:`noise_sigma`,
    the largest over the coordinates); the speed noise of a window is that sigma times
    :func:`derivative_noise_gain` times the sample rate. The window is the shortest odd one,
    from ``min_window`` samples, whose speed noise is at most ``speed_noise_fraction`` of the
    median speed (smoothed with the default 9 samples), and at most ``max_window_ms`` long
    (never fewer than ``min_window`` samples) and no longer than the track. Uniform sample times
    are assumed for the rate (the mean spacing is used otherwise).

    The window must also follow the motion (:func:`_longest_followed`, Lepski's rule): going up a
    ladder of windows to the one above, each window's derivative of every position and of each
    series in ``rates`` (e.g. the heading, whose rate is a metric too) must agree, at every
    sample, with that of every shorter window within :data:`AUTO_BIAS_K` times the sum of their
    noise; the longest that does is taken. A fast event (a fish's C-start turning at 20,000 °/s
    over 20 ms) so keeps a short window, where noise alone would have chosen a long one and
    flattened it.

    With 0.1 mm of noise the 100 ms cap (49 samples at 500 fps) is reached, and the speed noise
    is then larger than asked (it is reported).

    Returns the :class:`Smoother` and a dict for metadata: ``window_from``, ``position_noise``
    (in the positions' unit), ``speed_noise`` (per second, the chosen window's worst sample, from
    the white noise), ``speed_uncertainty`` (the same from the residuals, white or not:
    :func:`speed_uncertainty`, at least ``speed_noise``), ``median_speed``,
    ``speed_noise_fraction``, ``max_window_ms``.

    Examples
    --------
    >>> t = np.arange(300) / 500.0                       # 500 fps, 300 mm/s, 0.02 mm of noise
    >>> x = 300.0 * t + np.random.default_rng(1).normal(0.0, 0.02, 300)
    >>> sm, why = auto_smoother(t, [x, 0.0 * t])
    >>> sm.window, round(why["speed_noise"] / why["median_speed"], 4)
    (35, 0.0049)
    >>> auto_smoother(t, [300.0 * t + np.random.default_rng(1).normal(0.0, 0.1, 300), 0.0 * t])[0].window
    49
    """
    t = np.asarray(t_s, dtype=float)
    n = len(t)
    info: dict[str, Any] = {
        "window_from": "position noise",
        "speed_noise_fraction": speed_noise_fraction,
        "max_window_ms": max_window_ms,
    }
    if n < 3 or not t[-1] > t[0] or any(np.isfinite(np.asarray(y, dtype=float)).sum() < 3 for y in positions):
        info.update(window_from="too few samples: the default window", position_noise=math.nan)
        return Smoother(polyorder=polyorder), info
    rate = (n - 1) / (t[-1] - t[0])
    ys = [_fill_nan(t, np.asarray(y, dtype=float)) for y in positions]
    sigma = max(noise_sigma(y) for y in ys)
    speed = np.sqrt(sum(smooth_series(t, y, deriv=1) ** 2 for y in ys))
    v_ref = float(np.median(speed))
    least = polyorder + 2 + (polyorder % 2 == 0)  # the fewest samples a local fit of that degree smooths
    window = max(min_window if min_window % 2 else min_window + 1, least)
    span = int(max_window_ms * 1e-3 * rate + 1e-9)
    top = max(window, min(n if n % 2 else n - 1, span if span % 2 else span - 1))
    gain = derivative_noise_gain
    while window + 2 <= top and sigma * gain(window, polyorder) * rate > speed_noise_fraction * v_ref:
        window += 2
    followed = _longest_followed(t, ys + [_fill_nan(t, np.asarray(a, dtype=float)) for a in rates],
                                 least=max(min_window if min_window % 2 else min_window + 1, least),
                                 longest=window, polyorder=polyorder, k_sigma=AUTO_BIAS_K)  # fmt: skip
    if followed < window:
        info["window_from"] = "position noise, shortened where a longer window would not follow the motion"
        window = followed
    chosen = Smoother(window=window, polyorder=polyorder)
    info.update(
        position_noise=sigma,
        window_ms=1e3 * window / rate,
        speed_noise=float(sigma * gain(window, polyorder) * rate),
        speed_uncertainty=max(  # at least the white noise's (residuals about a fit are a little smaller)
            float(sigma * gain(window, polyorder) * rate),
            speed_uncertainty(t, ys, chosen, reference_ms=max_window_ms),
        ),
        median_speed=v_ref,
    )
    return chosen, info


SPEED_NOISE_WARN_FRACTION = 0.02
"""Speed noise (1 sigma) above which :func:`speed_noise_warning` warns (the #5 tolerance on a max speed)."""


def speed_noise_warning(why: dict, limit: float = SPEED_NOISE_WARN_FRACTION) -> str | None:
    """A warning when the speed noise :func:`auto_smoother` left is above ``limit`` of the median speed.

    The noise is that of the white part of the position error only, so the speeds are uncertain by
    at least that much; None when it is below (or unknown).

    Examples
    --------
    >>> speed_noise_warning({"speed_noise": 9.0, "median_speed": 300.0, "window_ms": 98.0})[:36]
    'speeds uncertain: their noise is 3.0'
    >>> speed_noise_warning({"speed_noise": 1.0, "median_speed": 300.0}) is None
    True
    """
    noise, speed = why.get("speed_noise", math.nan), why.get("median_speed", math.nan)
    if not (np.isfinite(noise) and np.isfinite(speed) and speed > 0 and noise > limit * speed):
        return None
    return (
        f"speeds uncertain: their noise is {100.0 * noise / speed:.1f} % of the median speed with the "
        f"longest smoothing window the motion allows ({why.get('window_ms', math.nan):.3g} ms, at most "
        f"{why.get('max_window_ms', math.nan):g}); max_speed_bl_s and the rates may be off by at least "
        "that much"
    )


def smoother_info(smoother: Smoother | None = None, rate_hz: float | None = None) -> dict:
    """Describe a smoother (default when None) for metadata."""
    return (smoother or Smoother()).info(rate_hz)


def _fill_nan(t: np.ndarray, y: np.ndarray) -> np.ndarray:
    good = np.isfinite(y)
    if good.all():
        return y
    if good.sum() < 2:
        raise InputError(f"kinematics: expected at least 2 finite samples, found {int(good.sum())}")
    return np.interp(t, t[good], y[good])


def _uniform(t: np.ndarray) -> bool:
    dt = np.diff(t)
    return bool(np.all(np.abs(dt - dt.mean()) <= 1e-6 * max(abs(dt.mean()), 1e-12)))


def smooth_series(
    t_s: np.ndarray, y: np.ndarray, *, smoother: Smoother | None = None, deriv: int = 0
) -> np.ndarray:
    """Smoothed value (``deriv=0``) or ``deriv``-th time derivative of ``y(t)``.

    Parameters
    ----------
    t_s : array
        Sample times, s, strictly increasing.
    y : array
        Values (NaN gaps are interpolated linearly first).
    smoother : Smoother, optional
        Window and order (default 9 samples, cubic).
    deriv : int
        0 (value), 1 (per second) or 2 (per second squared).

    Returns
    -------
    numpy.ndarray
        Same length as ``y``.

    Examples
    --------
    >>> t = np.arange(20) / 10.0
    >>> v = smooth_series(t, 3.0 * t**2 + 1.0, deriv=1)
    >>> bool(np.allclose(v, 6.0 * t))
    True
    """
    sm = smoother or Smoother()
    t = np.asarray(t_s, dtype=float)
    y = _fill_nan(t, np.asarray(y, dtype=float))
    n = len(y)
    window = min(sm.window, n if n % 2 else n - 1)
    order = min(sm.polyorder, window - 1)
    if window < 3 or order < deriv:
        if n < 2:
            raise InputError(f"kinematics: expected at least 2 samples, found {n}")
        return np.gradient(y, t) if deriv == 1 else (y if deriv == 0 else np.gradient(np.gradient(y, t), t))
    if _uniform(t):
        dt = (t[-1] - t[0]) / (n - 1)
        return _savgol_uniform(y, window, order, deriv, dt)
    return _local_fit(t, y, window, order, deriv)


@functools.lru_cache(maxsize=256)
def _window_fit(window: int, order: int) -> tuple[np.ndarray, np.ndarray]:
    """Offsets of a window scaled to -1..1 (conditioning) and the matrix from its values to the
    coefficients of the least-squares polynomial of degree ``order`` (read-only, cached)."""
    half = window // 2
    x = np.arange(-half, half + 1, dtype=float) / max(half, 1)
    coef_of = np.linalg.pinv(np.vander(x, order + 1, increasing=True))
    x.flags.writeable = coef_of.flags.writeable = False
    return x, coef_of


def _savgol_uniform(y: np.ndarray, window: int, order: int, deriv: int, dt: float) -> np.ndarray:
    """Savitzky–Golay on uniform samples: the least-squares polynomial of each centred window
    (``scipy.signal.savgol_filter(y, window, order, deriv, delta=dt, mode="interp")``).

    Interior samples: the ``deriv``-th derivative of the polynomial fitted to the centred window, as
    one correlation; the first and last ``window // 2`` samples: that of the polynomial fitted to
    the first (last) full window, at their offsets.

    Examples
    --------
    >>> y = np.arange(7.0) ** 2
    >>> [round(float(v), 9) for v in _savgol_uniform(y, 5, 2, 1, 0.5)]
    [0.0, 4.0, 8.0, 12.0, 16.0, 20.0, 24.0]
    """
    n, half = len(y), window // 2
    x, coef_of = _window_fit(window, order)
    # the deriv-th derivative at offset x of sum_j a_j x^j, per coefficient j
    js = np.arange(order + 1)
    falling = np.array([math.perm(int(j), deriv) for j in js], dtype=float)
    powers = np.clip(js - deriv, 0, None)
    scale = 1.0 / (dt * max(half, 1)) ** deriv

    def at(offsets: np.ndarray) -> np.ndarray:  # (len(offsets), order + 1)
        return falling * offsets[:, None] ** powers

    out = np.empty(n)
    centre = (at(np.zeros(1)) @ coef_of)[0] * scale
    out[half : n - half] = np.correlate(y, centre, mode="valid")
    if half:
        first, last = coef_of @ y[:window], coef_of @ y[n - window :]
        out[:half] = at(x[:half]) @ first * scale
        out[n - half :] = at(x[half + 1 :]) @ last * scale
    return out


def _local_fit(t: np.ndarray, y: np.ndarray, window: int, order: int, deriv: int) -> np.ndarray:
    n, half = len(y), window // 2
    out = np.empty(n)
    for i in range(n):
        lo = min(max(i - half, 0), n - window)
        tt = t[lo : lo + window] - t[i]
        coef = np.polynomial.polynomial.polyfit(tt, y[lo : lo + window], order)
        out[i] = coef[deriv] * (1.0 if deriv < 2 else 2.0)
    return out


def sample_rate_hz(trial: Trial) -> float | None:
    """The trial's frame rate (``meta.fps``), else samples per second over its span; None if unknown."""
    if trial.meta.fps:
        return float(trial.meta.fps)
    t = trial.t_s
    return float((len(t) - 1) / (t[-1] - t[0])) if len(t) > 1 and t[-1] > t[0] else None


def plane_axes(trial: Trial) -> tuple[str, str, str]:
    """The position columns and the angle column of a trial: side (x, z, pitch) or top (x, y, heading).

    Examples
    --------
    >>> import pandas as pd
    >>> from trackkit.trial import make_trial
    >>> plane_axes(make_trial(pd.DataFrame({"t_s": [0, 1], "x_mm": [0, 1], "y_mm": [0, 0]})))
    ('x_mm', 'y_mm', 'heading_deg')
    """
    cols = trial.data.columns
    view = trial.meta.view
    if view == "top" or (view is None and "y_mm" in cols and "z_mm" not in cols):
        return "x_mm", "y_mm", "heading_deg"
    return "x_mm", "z_mm", "pitch_deg"


def kinematics(
    trial: Trial, *, body_length_mm: float | None = None, smoother: Smoother | None = None
) -> pd.DataFrame:
    """Smoothed velocities, speed and angular rate of a side- or top-view trial.

    Returns a DataFrame with ``t_s``, smoothed positions ``<x>_s_mm``/``<z or y>_s_mm``,
    ``vx_m_s``, ``vz_m_s`` (side) or ``vy_m_s`` (top), ``speed_m_s``, ``speed_bl_s``
    (when a body length is known), ``ax_m_s2`` and the acceleration along the second
    axis, and ``pitch_rate_deg_s`` or ``turn_rate_deg_s`` when the angle column exists.

    Examples
    --------
    >>> import pandas as pd
    >>> from trackkit.trial import make_trial
    >>> t = np.arange(30) / 100.0
    >>> tr = make_trial(pd.DataFrame({"t_s": t, "x_mm": 500.0 * t, "z_mm": 0.0 * t}), view="side")
    >>> round(float(kinematics(tr, body_length_mm=50.0)["speed_bl_s"].max()), 6)
    10.0
    """
    sm = smoother or Smoother()
    t = trial.t_s
    cx, cz, ca = plane_axes(trial)
    axis2 = cz[0]
    x = trial.column(cx)
    z = trial.column(cz)
    out = pd.DataFrame({"t_s": t})
    out["x_s_mm"] = smooth_series(t, x, smoother=sm)
    out[f"{axis2}_s_mm"] = smooth_series(t, z, smoother=sm)
    vx = smooth_series(t, x, smoother=sm, deriv=1) / 1000.0
    vz = smooth_series(t, z, smoother=sm, deriv=1) / 1000.0
    out["vx_m_s"] = vx
    out[f"v{axis2}_m_s"] = vz
    out["speed_m_s"] = np.hypot(vx, vz)
    bl = body_length_mm or trial.meta.body_length_mm
    if bl:
        out["speed_bl_s"] = out["speed_m_s"] * 1000.0 / bl
    out["ax_m_s2"] = smooth_series(t, x, smoother=sm, deriv=2) / 1000.0
    out[f"a{axis2}_m_s2"] = smooth_series(t, z, smoother=sm, deriv=2) / 1000.0
    if ca in trial.data.columns:
        rate_name = "pitch_rate_deg_s" if ca == "pitch_deg" else "turn_rate_deg_s"
        angle = trial.column(ca)
        out[ca.replace("_deg", "_s_deg")] = smooth_series(t, angle, smoother=sm)
        out[rate_name] = smooth_series(t, angle, smoother=sm, deriv=1)
    return out


def add_kinematics(
    trial: Trial, *, body_length_mm: float | None = None, smoother: Smoother | None = None
) -> Trial:
    """A new trial with the smoothed velocity, speed and rate columns added (or replaced).

    The smoother settings go into ``meta.extra["smoother"]``.

    Examples
    --------
    >>> import pandas as pd
    >>> from trackkit.trial import make_trial
    >>> t = np.arange(10) / 10.0
    >>> tr = add_kinematics(make_trial(pd.DataFrame({"t_s": t, "x_mm": t, "z_mm": t}), view="side"))
    >>> tr.meta.extra["smoother"]["window_samples"], "vz_m_s" in tr.data
    (9, True)
    """
    sm = smoother or Smoother()
    kin = kinematics(trial, body_length_mm=body_length_mm, smoother=sm)
    data = trial.data.copy()
    keep = [c for c in kin.columns if c.endswith(("_m_s", "_bl_s", "_deg_s"))]
    for c in keep:
        data[c] = kin[c].to_numpy()
    extra = dict(trial.meta.extra)
    extra["smoother"] = sm.info(sample_rate_hz(trial))
    meta = TrialMeta(**{**trial.meta.to_dict(), "extra": extra})
    if body_length_mm and not meta.body_length_mm:
        meta.body_length_mm = body_length_mm
    return Trial(data, meta)
