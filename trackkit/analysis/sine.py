"""Sinusoidal pitch tracking: IEEE 1057 sine fits of the estimate against the command.

Definitions (issue 3):

* **Window**: from the first ``SINE`` sample plus one commanded period, to the
  end of the SINE phase (the last ``SINE`` sample).
* **Frequency** ``f``: given (``--freq``), else the protocol's SINE phase, else
  estimated from ``pitch_ref`` itself by a four-parameter IEEE 1057 fit
  (:func:`fit_sine_4p`) over the SINE phase.
* ``y = a sin(2πft) + b cos(2πft) + c`` is fitted by linear least squares
  (IEEE 1057 three-parameter fit, :func:`fit_sine_3p`; uneven sampling is fine)
  to ``pitch_est`` and to ``pitch_ref`` over the window.
* ``amplitude_deg``: fitted amplitude ``sqrt(a² + b²)`` of the command;
  ``amplitude_ratio`` = fitted estimate amplitude / commanded amplitude;
  ``phase_deg`` = estimate phase minus command phase, wrapped to (-180, 180]
  (negative = lag); ``rmse_deg = sqrt(mean((pitch_est - pitch_ref)²))`` over the
  window, ``rmse_pct`` = 100·rmse / amplitude.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.optimize import minimize_scalar

from trackkit.config import Protocol
from trackkit.errors import InputError
from trackkit.results import Result
from trackkit.trial import Trial

DEFINITIONS = {
    "freq_hz": "sine frequency: --freq, else the protocol's SINE phase, else a 4-parameter IEEE 1057 fit "
    "to pitch_ref over the SINE phase",
    "amplitude_deg": "fitted amplitude of pitch_ref (the command) over the window",
    "amplitude_ratio": "fitted pitch_est amplitude / fitted pitch_ref amplitude",
    "phase_deg": "fitted phase of pitch_est minus that of pitch_ref, in (-180, 180]; negative = lag",
    "rmse_deg": "sqrt(mean((pitch_est - pitch_ref)^2)) over the window",
    "rmse_pct": "rmse_deg as a percentage of amplitude_deg",
    "window": "first SINE sample + one commanded period, to the last SINE sample",
}


@dataclass(frozen=True)
class SineMetrics(Result):
    """What :func:`sine_metrics` returns (the JSON of ``trackkit sine``; definitions :data:`DEFINITIONS`)."""

    definitions = DEFINITIONS

    freq_hz: float
    amplitude_deg: float
    amplitude_ratio: float
    phase_deg: float
    rmse_deg: float
    rmse_pct: float
    freq_source: str
    window_s: tuple[float, float]
    samples: int
    offset_deg: float


@dataclass(frozen=True)
class SineFit:
    """``y = a sin(2πft) + b cos(2πft) + c`` = ``amplitude sin(2πft + phase) + c``."""

    freq_hz: float
    a: float
    b: float
    c: float
    rms_residual: float

    @property
    def amplitude(self) -> float:
        return math.hypot(self.a, self.b)

    @property
    def phase_rad(self) -> float:
        return math.atan2(self.b, self.a)


def fit_sine_3p(t_s: np.ndarray, y: np.ndarray, freq_hz: float) -> SineFit:
    """IEEE 1057 three-parameter sine fit at a known frequency (linear least squares).

    Examples
    --------
    >>> t = np.sort(np.random.default_rng(0).uniform(0, 5, 300))
    >>> fit = fit_sine_3p(t, 2.0 * np.sin(2 * np.pi * 0.5 * t + 0.3) + 1.0, 0.5)
    >>> round(fit.amplitude, 6), round(fit.phase_rad, 6), round(fit.c, 6)
    (2.0, 0.3, 1.0)
    """
    t = np.asarray(t_s, dtype=float)
    y = np.asarray(y, dtype=float)
    w = 2.0 * math.pi * freq_hz
    design = np.column_stack([np.sin(w * t), np.cos(w * t), np.ones_like(t)])
    coef, *_ = np.linalg.lstsq(design, y, rcond=None)
    resid = y - design @ coef
    return SineFit(
        float(freq_hz), float(coef[0]), float(coef[1]), float(coef[2]), float(np.sqrt(np.mean(resid**2)))
    )


def fit_sine_4p(t_s: np.ndarray, y: np.ndarray, freq_guess_hz: float | None = None) -> SineFit:
    """IEEE 1057 four-parameter fit: the frequency minimising the three-parameter residual.

    The initial frequency comes from the mean-level crossings of ``y`` (or
    ``freq_guess_hz``); the residual is then minimised over ±30 % of it.

    Examples
    --------
    >>> t = np.arange(0, 9, 0.014)
    >>> round(fit_sine_4p(t, 10 * np.sin(2 * np.pi * 0.33 * t)).freq_hz, 6)
    0.33
    """
    t = np.asarray(t_s, dtype=float)
    y = np.asarray(y, dtype=float)
    if len(t) < 8:
        raise InputError(f"sine fit: expected at least 8 samples, found {len(t)}")
    guess = freq_guess_hz
    if guess is None:
        d = y - np.mean(y)
        cross = np.flatnonzero(np.signbit(d[1:]) != np.signbit(d[:-1]))
        span = t[-1] - t[0]
        if len(cross) < 2 or span <= 0:
            raise InputError("sine fit: expected at least one commanded period in pitch_ref, found none")
        guess = (len(cross) - 1) / 2.0 / (t[cross[-1]] - t[cross[0]])
    res = minimize_scalar(
        lambda f: fit_sine_3p(t, y, f).rms_residual,
        bounds=(0.7 * guess, 1.3 * guess),
        method="bounded",
        options={"xatol": 1e-9 * guess},
    )
    return fit_sine_3p(t, y, float(res.x))


def sine_window(trial: Trial, freq_hz: float) -> np.ndarray:
    """Boolean mask of the analysis window (see the module docstring)."""
    phase = trial.data["phase"].astype(str).to_numpy()
    insine = np.flatnonzero(phase == "SINE")
    if len(insine) == 0:
        raise InputError(f"{trial.origin}: expected a SINE phase, found phases {sorted(set(phase))}")
    t = trial.t_s
    start = t[insine[0]] + 1.0 / freq_hz
    end = t[insine[-1]]
    return (t >= start) & (t <= end) & (phase == "SINE")


def protocol_freq_hz(protocol: Protocol | None) -> float | None:
    """The SINE phase's frequency of a protocol, if it has one."""
    if protocol is None:
        return None
    ph = protocol.find_phase("SINE")
    return ph.sine_freq_hz if ph is not None and ph.sine_freq_hz > 0 else None


def sine_metrics(
    trial: Trial, *, freq_hz: float | None = None, protocol: Protocol | None = None
) -> SineMetrics:
    """Sinusoidal-tracking metrics of a telemetry trial (issue-3 keys).

    Parameters
    ----------
    trial : Trial
        Needs ``t_s``, ``phase``, ``pitch_est_deg``, ``pitch_ref_deg``.
    freq_hz : float, optional
        The commanded frequency; else the protocol's, else fitted.
    protocol : Protocol, optional
        Supplies the SINE frequency when ``freq_hz`` is not given.

    Returns
    -------
    SineMetrics
        ``freq_hz``, ``amplitude_deg``, ``amplitude_ratio``, ``phase_deg``,
        ``rmse_deg``, ``rmse_pct``, plus ``freq_source``, ``window_s``
        ([start, end]), ``samples``, ``offset_deg`` (estimate minus command
        mean level); the definitions are ``.definitions``.
    """
    t = trial.t_s
    est = trial.column("pitch_est_deg")
    ref = trial.column("pitch_ref_deg")
    source = "option"
    if freq_hz is None:
        freq_hz, source = protocol_freq_hz(protocol), "protocol"
    if freq_hz is None:
        insine = trial.data["phase"].astype(str).to_numpy() == "SINE"
        if not insine.any():
            raise InputError(f"{trial.origin}: expected a SINE phase, found none")
        try:
            freq_hz, source = fit_sine_4p(t[insine], ref[insine]).freq_hz, "fitted"
        except InputError as exc:
            raise InputError(f"{exc} (in the SINE phase)", param="freq_hz", where=trial.origin) from None
    if not freq_hz > 0:
        raise InputError(f"{trial.origin}: expected a positive sine frequency, found {freq_hz}")
    win = sine_window(trial, freq_hz)
    if win.sum() < 8:
        raise InputError(
            f"{trial.origin}: expected at least 8 samples in the sine window (first SINE sample + one "
            f"period to the end of SINE), found {int(win.sum())}"
        )
    tw = t[win]
    fe = fit_sine_3p(tw, est[win], freq_hz)
    fr = fit_sine_3p(tw, ref[win], freq_hz)
    dphi = math.degrees(fe.phase_rad - fr.phase_rad)
    dphi = (dphi + 180.0) % 360.0 - 180.0
    if dphi == -180.0:
        dphi = 180.0
    rmse = float(np.sqrt(np.mean((est[win] - ref[win]) ** 2)))
    amp = fr.amplitude
    return SineMetrics(
        freq_hz=float(freq_hz),
        amplitude_deg=amp,
        amplitude_ratio=fe.amplitude / amp if amp > 0 else float("nan"),
        phase_deg=dphi,
        rmse_deg=rmse,
        rmse_pct=100.0 * rmse / amp if amp > 0 else float("nan"),
        freq_source=source,
        window_s=(float(tw[0]), float(tw[-1])),
        samples=int(win.sum()),
        offset_deg=fe.c - fr.c,
    )


__all__ = [
    "DEFINITIONS",
    "SineFit",
    "SineMetrics",
    "fit_sine_3p",
    "fit_sine_4p",
    "protocol_freq_hz",
    "sine_metrics",
    "sine_window",
]
