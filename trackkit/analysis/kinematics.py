"""Smoothed positions and derivatives of a trial (Savitzky–Golay).

One smoother for every source (tracked video, telemetry, simulation), so a metric
means the same thing whatever made the trial:

* A local polynomial of degree ``polyorder`` (default 3) is fitted by least squares
  to ``window`` consecutive samples (default 9, odd) centred on each sample; the
  smoothed value and the derivative are those of the fitted polynomial at the
  sample. This is the Savitzky–Golay filter for uniformly spaced samples
  (``scipy.signal.savgol_filter``, ``mode="interp"`` at the ends); for
  non-uniform sample times the same local fit is made on the actual times.
* A polynomial of degree ``polyorder`` is reproduced exactly, so a parabola (free
  flight) has exact velocities with any window.
* Samples with NaN positions are interpolated linearly before smoothing (the
  tracker flags them); the derivatives there are then approximate.

The window and order used are returned by :func:`smoother_info` and written into
the trial metadata (``extra["smoother"]``) by :func:`add_kinematics`.
:meth:`Smoother.from_ms` sets the window in time instead (the largest odd number
of samples spanning no more than it, never fewer than the fit needs), so a metric
means the same thing at 30 fps, 100 Hz or 240 fps; the leap's exit speed uses it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd
from scipy.signal import savgol_filter

from trackkit.errors import FieldError, InputError
from trackkit.trial import Trial, TrialMeta

DEFAULT_WINDOW = 9
DEFAULT_POLYORDER = 3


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
        return savgol_filter(y, window, order, deriv=deriv, delta=dt, mode="interp")
    return _local_fit(t, y, window, order, deriv)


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
