"""Two trials side by side: align by a physical event, compare metrics and trajectories.

A *side* of a comparison is one trial as the lab knows it: a tracked video, a
telemetry log, a simulation — or several files of one trial that share a clock
(a ``trackkit sim`` or ``trackkit track`` output folder holds ``track.csv``,
``telemetry.csv`` and ``metrics.json``). :func:`load_side` reads any of these;
:func:`compare` aligns side B onto side A's clock and returns the documented
JSON keys:

``metrics``
    per metric ``{"a", "b", "diff", "pct"}`` with ``diff = b - a`` and
    ``pct = 100 * (b - a) / |a|`` (null when ``a`` is 0 or either side lacks it):
    the side-view leap metrics (top-view swim metrics for a top track), plus the
    sine-tracking or pitch-up step metrics of the telemetry for those experiments
    (see :func:`side_metric_values`).
``rmse``
    trajectory root-mean-square differences after alignment, over the time both
    sides cover: ``z_of_x_mm`` (B's height interpolated at A's horizontal
    position, both measured from their position at the aligned event; null unless
    x increases monotonically on both sides), ``pitch_deg`` (pitch(t), differences
    wrapped to [-180, 180) so an unwrapping turn does not count) and
    ``speed_m_s`` (speed(t)), each with the samples used in ``samples`` and the
    columns in ``columns``; for top views also ``heading_deg`` (heading(t), wrapped).
``alignment``
    ``event``, ``method``, ``t_a_s``, ``t_b_s``, ``offset_s`` (= ``t_b_s - t_a_s``,
    subtracted from B's times) and ``chosen_from`` (the protocol or the data);
    ``clock_sync`` when a side's telemetry log was synced to its video track.

Alignment events (``event``):

* ``surface_up_crossing`` — exits and leaps: the reference point crosses the
  still-water surface (z = 0) upward, the last such crossing before the apex,
  linearly interpolated between samples.
* ``step`` — pitch-ups: the instant the pitch target steps: the first sample of
  the ``PITCH_UP`` phase, else the first jump of ``pitch_ref_deg`` over 1°, else
  (tracks without a command) the onset of the pitch rise, when the pitch first
  exceeds its starting value by 10 % of the rise to its maximum.
* ``sine`` — sine tracking: the first ``SINE`` sample, else the first sample at
  which ``pitch_ref_deg`` departs from its initial value by more than 0.5°.
* ``tap`` — tap rejection: the first tap found in the pitch rate
  (:func:`trackkit.analysis.taps.detect_taps`).
* ``start`` — the first sample of each side (no physical event).

The same detector is used on both sides: the first one in the list above that
works on both, so a tracked video (no phase column) and a simulation are both
aligned by the pitch onset rather than one by its command and one by its motion.
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from trackkit.analysis.step import step_metrics
from trackkit.analysis.taps import detect_taps, tap_metrics
from trackkit.config import load_protocol, load_robot
from trackkit.errors import InputError
from trackkit.io.telemetry import read_telemetry
from trackkit.trial import Trial, read_csv, read_trial

EVENTS = ("auto", "surface_up_crossing", "step", "sine", "tap", "start")

#: Metric names that are not comparable numbers.
_SKIP_METRICS = frozenset({"definitions"})


@dataclass
class Side:
    """One side of a comparison: the files of one trial that share a clock.

    Attributes
    ----------
    label : str
        Name for tables and figures (the file or folder name).
    track : Trial or None
        A lab-frame track (``t_s``, ``x_mm``, ``z_mm``, ``pitch_deg``, ...).
    telemetry : Trial or None
        A telemetry trial (``pitch_est_deg``, ``pitch_ref_deg``, ``phase``, ...).
    metrics : dict
        Metrics found beside the data (``metrics.json``), used for keys that
        cannot be recomputed.
    clock_sync : dict or None
        How a separately recorded telemetry log was put on the track's clock
        (see :func:`load_side`).
    """

    label: str
    track: Trial | None = None
    telemetry: Trial | None = None
    metrics: dict[str, Any] = field(default_factory=dict)
    clock_sync: dict[str, Any] | None = None

    @property
    def trials(self) -> list[Trial]:
        """The trials of this side (track first)."""
        return [t for t in (self.track, self.telemetry) if t is not None]

    @property
    def protocol(self) -> str | None:
        """The protocol named by the trials' metadata, if any."""
        for trial in self.trials:
            if trial.meta.protocol:
                return trial.meta.protocol
        return None

    @property
    def body_length_mm(self) -> float | None:
        """Body length recorded by the trials, if any."""
        for trial in self.trials:
            if trial.meta.body_length_mm:
                return float(trial.meta.body_length_mm)
        return None

    def shifted(self, offset_s: float) -> Side:
        """This side with every time shifted by ``-offset_s``."""
        return Side(
            self.label,
            _shift(self.track, offset_s),
            _shift(self.telemetry, offset_s),
            dict(self.metrics),
            self.clock_sync,
        )


def _shift(trial: Trial | None, offset_s: float) -> Trial | None:
    if trial is None:
        return None
    data = trial.data.copy()
    data["t_s"] = data["t_s"] - offset_s
    return Trial(data, trial.meta)


# ----------------------------------------------------------------------------- reading
def load_side(spec: str | Path | Trial | Side | list[Any], *, robot: Any = None, sync: bool = True) -> Side:
    """Read one side of a comparison.

    Parameters
    ----------
    spec : path, Trial, Side, or a list of them
        A ``trackkit track``/``trackkit sim`` output folder (its files share a
        clock), a track CSV/Parquet, a telemetry log (the robot's 14-field CSV, or
        a telemetry trial), or a list of these for one trial. A string may join
        several paths with ``+``.
    robot : Robot, optional
        Robot config for decoding raw telemetry.
    sync : bool
        When the track and the telemetry come from different files (a video and
        the robot's own log keep different clocks), put the telemetry on the
        track's clock by the lag that maximises the correlation of the tracked
        pitch with the on-board estimate (:func:`clock_offset_s`); recorded in
        ``clock_sync``. ``False`` trusts that they share a clock.

    Returns
    -------
    Side

    Examples
    --------
    >>> import pandas as pd
    >>> from trackkit.trial import make_trial
    >>> tr = make_trial(pd.DataFrame({"t_s": [0.0, 0.1], "x_mm": [0, 1], "z_mm": [-1, 1]}), view="side")
    >>> load_side(tr).track is tr
    True
    """
    if isinstance(spec, Side):
        return spec
    if isinstance(spec, str) and "+" in spec and not Path(spec).exists():
        spec = [p for p in spec.split("+") if p]
    items = spec if isinstance(spec, list) else [spec]
    side = Side(label=" + ".join(_label(i) for i in items))
    came_from = {}
    for i, item in enumerate(items):
        before = (side.track, side.telemetry)
        _add(side, item, robot)
        if side.track is not before[0]:
            came_from["track"] = i
        if side.telemetry is not before[1]:
            came_from["telemetry"] = i
    if side.track is None and side.telemetry is None:
        raise InputError(f"{side.label}: expected a track or telemetry trial, found neither")
    if sync and side.track is not None and side.telemetry is not None and len(set(came_from.values())) > 1:
        _sync_telemetry(side)
    return side


#: The lowest peak correlation accepted when syncing a log to a track.
MIN_SYNC_CORRELATION = 0.6
#: Once synced, the tracked pitch and the logged estimate must agree to this RMS (deg) ...
SYNC_RMS_FLOOR_DEG = 3.0
#: ... or to this fraction of the tracked pitch's standard deviation, whichever is larger.
SYNC_RMS_FRACTION = 0.12


def _samples_before_gyro_saturation(tel: Trial) -> int:
    """Samples of a log before its gyro first reaches an int16 rail (after it, the estimate drifts off)."""
    names = [c for c in ("gx_counts", "gy_counts", "gz_counts") if c in tel.data.columns]
    if not names:
        return len(tel.t_s)
    counts = np.abs(np.column_stack([tel.column(c) for c in names]))
    hit = np.flatnonzero((counts >= 32767).any(axis=1))
    return int(hit[0]) if len(hit) else len(tel.t_s)


def _sync_telemetry(side: Side) -> None:
    """Put the log on the track's clock; refuse a pair that is not one trial.

    The offset maximises the correlation of the tracked pitch and the logged
    estimate (:func:`clock_offset_s`), over the log up to its first gyro
    saturation (past a saturated gyro the firmware's estimate leaves the true
    pitch, in the same trial). The pair is accepted only if, at that offset, the
    correlation is at least :data:`MIN_SYNC_CORRELATION` *and* the two agree in
    degrees: RMS difference at most ``max(SYNC_RMS_FLOOR_DEG, SYNC_RMS_FRACTION x
    sd of the tracked pitch)``. A correlation alone accepts unrelated pairs (a leap
    track and a sine log reached r = 0.88); on the simulated and bundled trials the
    same-trial pairs agree to 0.03-0.2 sd and unrelated, shuffled or different-run
    pairs to 0.15-1.3 sd (tests/test_compare.py).
    """
    tr, tel = side.track, side.telemetry
    if tr is None or tel is None or "pitch_deg" not in tr.data.columns or "pitch_est_deg" not in tel.data:
        raise InputError(
            "expected pitch_deg in the track and pitch_est_deg in the log to sync their clocks, found "
            "them missing (turn the sync off for files that share a clock)",
            param="sync",
            where=side.label,
        )
    k = _samples_before_gyro_saturation(tel)
    if k < 4:
        raise InputError(f"{side.label}: expected a log whose gyro is not saturated from the start, found it")
    t_log, est = tel.t_s[:k], tel.column("pitch_est_deg")[:k]
    pitch = tr.column("pitch_deg")
    offset, corr = clock_offset_s(tr.t_s, pitch, t_log, est)
    on_track = np.interp(tr.t_s, t_log - offset, est, left=np.nan, right=np.nan)
    both = np.isfinite(on_track) & np.isfinite(pitch)
    rms = float(np.sqrt(np.mean((pitch[both] - on_track[both]) ** 2))) if both.any() else math.inf
    limit = max(SYNC_RMS_FLOOR_DEG, SYNC_RMS_FRACTION * float(np.std(pitch[both]))) if both.any() else 0.0
    if corr < MIN_SYNC_CORRELATION or not rms <= limit:
        raise InputError(
            "expected the tracked pitch and the logged estimate to match at some clock offset, found a "
            f"best correlation of {corr:.2f} and an RMS difference of {rms:.1f} deg there (at most "
            f"{limit:.1f} accepted): are they the same trial? (turn the sync off if they share a clock)",
            param="sync",
            where=side.label,
        )
    side.telemetry = _shift(tel, offset)
    side.clock_sync = {
        "telemetry_offset_s": offset,
        "correlation": corr,
        "rms_deg": rms,
        "rms_limit_deg": limit,
        "samples_used": int(both.sum()),
        "method": "max correlation of track pitch_deg and log pitch_est_deg (log up to its first gyro "
        "saturation); accepted when they also agree in degrees",
    }


def clock_offset_s(
    t_a: np.ndarray,
    y_a: np.ndarray,
    t_b: np.ndarray,
    y_b: np.ndarray,
    *,
    rate_hz: float = 200.0,
    min_overlap: float = 0.5,
) -> tuple[float, float]:
    """Offset of clock B from clock A (``t_b - t_a`` of the same instant) that best matches two signals.

    Both series are resampled at ``rate_hz``; at each lag the Pearson correlation
    over the overlapping part is computed (all lags at once by FFT; lags whose
    overlap is shorter than ``min_overlap`` of the shorter series are ignored);
    the peak is refined by a parabola through its neighbours.

    Returns
    -------
    offset_s : float
        Subtract it from B's times to put B on A's clock.
    correlation : float
        The peak correlation (1 for identical shapes).

    Examples
    --------
    >>> t = np.arange(0, 10, 0.01)
    >>> y = np.sin(t**2 / 4)
    >>> off, corr = clock_offset_s(t, y, t[:800] + 6.234, y[123:923])  # B's clock 5.004 s ahead
    >>> round(off, 3), corr > 0.999
    (5.004, True)
    """
    from scipy.signal import correlate, correlation_lags

    def grid(t, y):
        ok = np.isfinite(y)
        t, y = np.asarray(t, float)[ok], np.asarray(y, float)[ok]
        if len(t) < 4:
            raise InputError("clock sync: expected at least 4 finite samples on each side, found fewer")
        tg = np.arange(t[0], t[-1], 1.0 / rate_hz)
        yg = np.interp(tg, t, y)
        sd = yg.std()
        return tg, (yg - yg.mean()) / (sd if sd > 0 else 1.0)

    ta, ya = grid(t_a, y_a)
    tb, yb = grid(t_b, y_b)
    ones_a, ones_b = np.ones_like(ya), np.ones_like(yb)

    def xc(u, v):
        return correlate(u, v, mode="full", method="fft")

    n = np.rint(xc(ones_a, ones_b))
    sa, sb = xc(ya, ones_b), xc(ones_a, yb)
    saa, sbb, sab = xc(ya * ya, ones_b), xc(ones_a, yb * yb), xc(ya, yb)
    lags = correlation_lags(len(ya), len(yb), mode="full")
    enough = n >= max(3.0, min_overlap * min(len(ya), len(yb)))
    nn = np.maximum(n, 1.0)
    var = np.clip(saa - sa * sa / nn, 0, None) * np.clip(sbb - sb * sb / nn, 0, None)
    pearson = (sab - sa * sb / nn) / np.sqrt(np.where(var > 0, var, np.inf))
    score = np.where(enough, pearson, -np.inf)  # the Pearson correlation over the overlap at each lag
    k = int(np.argmax(score))
    lag = float(lags[k])
    if 0 < k < len(score) - 1 and np.isfinite(score[k - 1]) and np.isfinite(score[k + 1]):
        y0, y1, y2 = score[k - 1], score[k], score[k + 1]
        den = y0 - 2 * y1 + y2
        if den < 0:
            lag += 0.5 * (y0 - y2) / den
    return float(tb[0] - ta[0] - lag / rate_hz), float(score[k])


def _label(item: Any) -> str:
    if isinstance(item, Trial):
        return item.origin
    return Path(item).name or str(item)


def _add(side: Side, item: Any, robot: Any) -> None:
    if isinstance(item, Trial):
        _put(side, item, item.origin)
        return
    path = Path(item)
    if path.is_dir():
        found = False
        for name in ("track.csv", "track.parquet"):
            if (path / name).is_file():
                _put(side, read_trial(path / name), str(path / name))
                found = True
                break
        if (path / "telemetry.csv").is_file():
            _put(side, _read_table(path / "telemetry.csv", robot), str(path / "telemetry.csv"))
            found = True
        if (path / "metrics.json").is_file():
            side.metrics.update(_read_metrics(path / "metrics.json"))
        if not found:
            raise InputError(
                f"{path}: expected a trial folder with track.csv or telemetry.csv, found neither"
            )
        return
    if not path.is_file():
        raise InputError(f"{path}: expected a trial file or folder, found nothing there")
    if path.suffix.lower() == ".json":
        side.metrics.update(_read_metrics(path))
        return
    _put(side, _read_table(path, robot), str(path))


def _read_table(path: Path, robot: Any) -> Trial:
    """A trial file, or a raw telemetry log (header ``t_ms,ax,...``) via the telemetry reader."""
    if path.suffix.lower() == ".csv":
        header = read_csv(path, nrows=1).columns
        if "t_ms" in header and "t_s" not in header:
            return read_telemetry(path, robot=robot)
    return read_trial(path)


def _put(side: Side, trial: Trial, origin: str) -> None:
    cols = trial.data.columns
    if "x_mm" in cols and ("z_mm" in cols or "y_mm" in cols):
        slot = "track"
    elif "pitch_est_deg" in cols or "phase" in cols or "pitch_ref_deg" in cols:
        slot = "telemetry"
    elif "pitch_deg" in cols:
        slot = "track"
    else:
        raise InputError(
            f"{origin}: expected a track (x_mm, z_mm) or telemetry (pitch_est_deg, phase) trial, "
            f"found columns {list(cols)}"
        )
    if getattr(side, slot) is not None:
        raise InputError(f"{origin}: expected one {slot} per side, found a second one")
    setattr(side, slot, trial)


def _read_metrics(path: Path) -> dict[str, Any]:
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise InputError(f"{path}: expected metrics JSON, found unreadable text ({exc})") from None
    if not isinstance(data, dict):
        raise InputError(f"{path}: expected a JSON object of metrics, found {type(data).__name__}")
    return data


# ----------------------------------------------------------------------------- events
def event_for_protocol(protocol: Any) -> str:
    """The alignment event a protocol calls for.

    Exits and leaps (a phase ending at a surface event, or named BURST/LEAP) align
    on the surface up-crossing; sine tracking (a phase with sine cycles) on its
    first SINE sample; pitch-ups (a PITCH_UP phase) on the step; tap trials on the first
    tap; others on the start.

    Examples
    --------
    >>> from trackkit.config import load_protocol
    >>> [event_for_protocol(load_protocol(n)) for n in ("leap", "pitch_up", "sine_pivot", "taps")]
    ['surface_up_crossing', 'step', 'sine', 'tap']
    """
    phases = protocol.phases
    if any(
        p.until in ("surface_exit", "fully_exited", "reentry") or p.name in ("BURST", "LEAP") for p in phases
    ):
        return "surface_up_crossing"
    if any(p.sine_cycles is not None or p.sine_amplitude_deg for p in phases):
        return "sine"
    if any(p.name == "PITCH_UP" for p in phases):
        return "step"
    if any(p.taps for p in phases):
        return "tap"
    return "start"


def event_from_data(a: Side, b: Side) -> str:
    """Guess the event from the data: a surface crossing, a SINE phase, a pitch step, or the start."""
    if _surface_crossing(a) is not None and _surface_crossing(b) is not None:
        return "surface_up_crossing"
    if _phase_start(a, "SINE") is not None or _phase_start(b, "SINE") is not None:
        return "sine"
    if _phase_start(a, "PITCH_UP") is not None or _phase_start(b, "PITCH_UP") is not None:
        return "step"
    return "start"


def _surface_crossing(side: Side) -> float | None:
    tr = side.track
    if tr is None or "z_mm" not in tr.data.columns:
        return None
    return surface_up_crossing_s(tr.t_s, tr.column("z_mm"))


def surface_up_crossing_s(t_s: np.ndarray, z_mm: np.ndarray) -> float | None:
    """Time at which ``z`` crosses 0 upward: the last up-crossing before the apex.

    Linear interpolation between the two samples around the crossing; None
    when the track never crosses.

    Examples
    --------
    >>> t = np.array([0.0, 1.0, 2.0, 3.0])
    >>> surface_up_crossing_s(t, np.array([-3.0, -1.0, 1.0, 0.5]))
    1.5
    """
    t = np.asarray(t_s, float)
    z = np.asarray(z_mm, float)
    ok = np.isfinite(z)
    t, z = t[ok], z[ok]
    if len(z) < 2:
        return None
    apex = int(np.argmax(z))
    if z[apex] < 0:
        return None
    below = np.nonzero((z[:apex] < 0) & (z[1 : apex + 1] >= 0))[0]
    if not len(below):
        return None
    i = int(below[-1])
    frac = -z[i] / (z[i + 1] - z[i])
    return float(t[i] + frac * (t[i + 1] - t[i]))


def _phase_start(side: Side, name: str) -> float | None:
    for trial in side.trials:
        if "phase" in trial.data.columns:
            hit = np.nonzero(trial.data["phase"].astype(str).to_numpy() == name)[0]
            if len(hit):
                return float(trial.t_s[hit[0]])
    return None


def _ref_jump(side: Side, threshold_deg: float = 1.0) -> float | None:
    for trial in side.trials:
        if "pitch_ref_deg" in trial.data.columns:
            ref = trial.column("pitch_ref_deg")
            hit = np.nonzero(np.abs(np.diff(ref)) > threshold_deg)[0]
            if len(hit):
                return float(trial.t_s[hit[0] + 1])
    return None


def _ref_departure(side: Side, threshold_deg: float = 0.5) -> float | None:
    for trial in side.trials:
        if "pitch_ref_deg" in trial.data.columns:
            ref = trial.column("pitch_ref_deg")
            hit = np.nonzero(np.abs(ref - ref[0]) > threshold_deg)[0]
            if len(hit):
                return float(trial.t_s[hit[0]])
    return None


def _pitch_onset(side: Side, fraction: float = 0.1) -> float | None:
    t, pitch, _ = _pitch_series(side, prefer_track=True)
    if t is None:
        return None
    ok = np.isfinite(pitch)
    t, pitch = t[ok], pitch[ok]
    if len(t) < 3:
        return None
    start = float(np.median(pitch[: max(3, len(pitch) // 50)]))
    rise = float(np.max(pitch) - start)
    if rise <= 1.0:
        return None
    hit = np.nonzero(pitch > start + fraction * rise)[0]
    return float(t[hit[0]]) if len(hit) else None


def _first_tap(side: Side) -> float | None:
    for trial in (side.telemetry, side.track):
        if trial is not None and "pitch_rate_deg_s" in trial.data.columns:
            taps = detect_taps(trial)["tap_times_s"]
            if taps:
                return float(taps[0])
    return None


def _first_sample(side: Side) -> float | None:
    return min(float(tr.t_s[0]) for tr in side.trials)


#: Detectors per event, best first: (description, function of a side -> time or None).
DETECTORS: dict[str, list[tuple[str, Callable[[Side], float | None]]]] = {
    "surface_up_crossing": [("z_mm crosses 0 upward (last crossing before the apex)", _surface_crossing)],
    "step": [
        ("first sample of phase PITCH_UP", lambda s: _phase_start(s, "PITCH_UP")),
        ("first jump of pitch_ref_deg over 1 deg", _ref_jump),
        ("pitch onset: first sample 10 % of the rise above the start", _pitch_onset),
    ],
    "sine": [
        ("first sample of phase SINE", lambda s: _phase_start(s, "SINE")),
        ("pitch_ref_deg departs from its initial value by 0.5 deg", _ref_departure),
    ],
    "tap": [("first tap (pitch-rate jump, trackkit.analysis.taps.detect_taps)", _first_tap)],
    "start": [("first sample", _first_sample)],
}


def align(a: Side, b: Side, *, event: str = "auto", protocol: Any = None) -> dict[str, Any]:
    """Find the alignment of B onto A.

    Parameters
    ----------
    a, b : Side
        The two sides.
    event : str
        One of :data:`EVENTS`; ``auto`` takes it from the protocol (``protocol``,
        else the one the trials name) or, without one, from the data.
    protocol : Protocol, optional
        The protocol to choose the event from.

    Returns
    -------
    dict
        ``event``, ``method``, ``t_a_s``, ``t_b_s``, ``offset_s`` (B's times minus
        this are on A's clock), ``chosen_from``.

    Raises
    ------
    InputError
        If the event cannot be found on both sides.
    """
    if event not in EVENTS:
        raise InputError(f"expected one of {list(EVENTS)}, found {event!r}", param="event")
    chosen_from = "option"
    if event == "auto":
        if protocol is None:
            name = a.protocol or b.protocol
            if name:
                try:
                    protocol = load_protocol(name)
                except InputError:
                    protocol = None
        if protocol is not None:
            event = event_for_protocol(protocol)
            chosen_from = f"protocol {protocol.name}"
        else:
            event = event_from_data(a, b)
            chosen_from = "data"
    for method, detect in DETECTORS[event]:
        ta, tb = detect(a), detect(b)
        if ta is not None and tb is not None:
            return {
                "event": event,
                "method": method,
                "t_a_s": ta,
                "t_b_s": tb,
                "offset_s": tb - ta,
                "chosen_from": chosen_from,
            }
    raise InputError(
        f"expected the alignment event {event!r} on both sides, found it on "
        f"{'neither' if all(d(a) is None for _, d in DETECTORS[event]) else 'one only'} "
        "(choose another, e.g. start)",
        param="event",
        where=f"{a.label} vs {b.label}",
    )


# ----------------------------------------------------------------------------- series
def _pitch_series(side: Side, *, prefer_track: bool = True):
    order = [side.track, side.telemetry] if prefer_track else [side.telemetry, side.track]
    for trial in order:
        if trial is None:
            continue
        for col in ("pitch_deg", "pitch_est_deg"):
            if col in trial.data.columns:
                return trial.t_s, trial.column(col), col
    return None, None, None


def _speed_series(side: Side):
    tr = side.track
    if tr is None:
        return None, None, None
    if "speed_m_s" in tr.data.columns:
        return tr.t_s, tr.column("speed_m_s"), "speed_m_s"
    if "x_mm" in tr.data.columns and ("z_mm" in tr.data.columns or "y_mm" in tr.data.columns):
        from trackkit.analysis.kinematics import kinematics

        kin = kinematics(tr)
        return tr.t_s, kin["speed_m_s"].to_numpy(dtype=float), "speed_m_s (kinematics smoother)"
    return None, None, None


def wrap_deg(angle_deg: np.ndarray) -> np.ndarray:
    """Angles (or angle differences) wrapped to [-180, 180).

    Examples
    --------
    >>> wrap_deg(np.array([350.0, -190.0, 10.0]))
    array([-10., 170.,  10.])
    """
    return (np.asarray(angle_deg, float) + 180.0) % 360.0 - 180.0


def _rmse_time(ta, ya, tb, yb, *, angle: bool = False) -> tuple[float | None, int]:
    """RMSE of B interpolated on A's times, over the time both cover (NaNs dropped).

    With ``angle`` the differences are wrapped to [-180, 180) degrees.
    """
    oka, okb = np.isfinite(ya), np.isfinite(yb)
    ta, ya, tb, yb = ta[oka], ya[oka], tb[okb], yb[okb]
    if len(ta) < 2 or len(tb) < 2:
        return None, 0
    inside = (ta >= tb[0]) & (ta <= tb[-1])
    if inside.sum() < 2:
        return None, 0
    diff = np.interp(ta[inside], tb, yb) - ya[inside]
    if angle:
        diff = wrap_deg(diff)
    return float(np.sqrt(np.mean(diff**2))), int(inside.sum())


def _x_at(trial: Trial, t_s: float) -> float:
    return float(np.interp(t_s, trial.t_s, trial.column("x_mm")))


def _rmse_z_of_x(a: Side, b: Side, t_event_s: float) -> tuple[float | None, int, str | None]:
    ta_tr, tb_tr = a.track, b.track
    if ta_tr is None or tb_tr is None or not all({"x_mm", "z_mm"} <= set(tr.data) for tr in (ta_tr, tb_tr)):
        return None, 0, "needs x_mm and z_mm on both sides"
    t0 = max(ta_tr.t_s[0], tb_tr.t_s[0])
    t1 = min(ta_tr.t_s[-1], tb_tr.t_s[-1])
    if t1 <= t0:
        return None, 0, "the aligned trials do not overlap in time"
    xs, zs = [], []
    for tr in (ta_tr, tb_tr):
        keep = (tr.t_s >= t0) & (tr.t_s <= t1)
        x = tr.column("x_mm")[keep] - _x_at(tr, t_event_s)
        z = tr.column("z_mm")[keep]
        ok = np.isfinite(x) & np.isfinite(z)
        x, z = x[ok], z[ok]
        if len(x) < 2 or not np.all(np.diff(x) > 0):
            return None, 0, "x does not increase monotonically over the overlap"
        xs.append(x)
        zs.append(z)
    (xa, xb), (za, zb) = xs, zs
    inside = (xa >= xb[0]) & (xa <= xb[-1])
    if inside.sum() < 2:
        return None, 0, "the trajectories do not overlap in x"
    diff = np.interp(xa[inside], xb, zb) - za[inside]
    return float(np.sqrt(np.mean(diff**2))), int(inside.sum()), None


def trajectory_rmse(a: Side, b_aligned: Side, t_event_s: float) -> dict[str, Any]:
    """RMSE of z(x), pitch(t) and speed(t) between A and B (B already on A's clock).

    Examples
    --------
    >>> import pandas as pd
    >>> from trackkit.trial import make_trial
    >>> t = np.linspace(0, 1, 11)
    >>> mk = lambda p: load_side(make_trial(pd.DataFrame({"t_s": t, "x_mm": 100 * t, "z_mm": 0 * t,
    ...                                                    "pitch_deg": p}), view="side"))
    >>> trajectory_rmse(mk(0 * t), mk(0 * t + 2.0), 0.5)["pitch_deg"]
    2.0
    """
    zx, n_zx, why = _rmse_z_of_x(a, b_aligned, t_event_s)
    pa_t, pa, pa_col = _pitch_series(a, prefer_track=True)
    pb_t, pb, pb_col = _pitch_series(b_aligned, prefer_track=pa_col != "pitch_est_deg")
    pitch, n_pitch = (None, 0) if pa_t is None or pb_t is None else _rmse_time(pa_t, pa, pb_t, pb, angle=True)
    sa_t, sa, sa_col = _speed_series(a)
    sb_t, sb, sb_col = _speed_series(b_aligned)
    speed, n_speed = (None, 0) if sa_t is None or sb_t is None else _rmse_time(sa_t, sa, sb_t, sb)
    out: dict[str, Any] = {
        "z_of_x_mm": zx,
        "pitch_deg": pitch,
        "speed_m_s": speed,
        "samples": {"z_of_x_mm": n_zx, "pitch_deg": n_pitch, "speed_m_s": n_speed},
        "columns": {"pitch_deg": [pa_col, pb_col], "speed_m_s": [sa_col, sb_col]},
    }
    if why:
        out["notes"] = {"z_of_x_mm": why}
    ta, tb = a.track, b_aligned.track
    if (
        ta is not None
        and tb is not None
        and "heading_deg" in ta.data.columns
        and "heading_deg" in tb.data.columns
    ):
        heading, n_heading = _rmse_time(
            ta.t_s, ta.column("heading_deg"), tb.t_s, tb.column("heading_deg"), angle=True
        )
        out["heading_deg"] = heading  # top views: heading(t), differences wrapped
        out["samples"]["heading_deg"] = n_heading
    return out


# ----------------------------------------------------------------------------- metrics
def side_metric_values(
    side: Side, *, body_length_mm: float, event: str | None = None, protocol: Any = None
) -> dict[str, float | None]:
    """The comparable metrics of one side.

    Recomputed with the same definitions for both sides: from the track
    (:func:`trackkit.analysis.leap.leap_metrics` for a side view, except for sine tracking,
    :func:`trackkit.analysis.swim.swim_metrics` for a top view) and, for sine
    tracking, pitch-ups and taps, from the telemetry
    (:func:`trackkit.analysis.sine.sine_metrics`,
    :func:`trackkit.analysis.step.step_metrics`, and from
    :func:`trackkit.analysis.taps.tap_metrics` the number of taps, the largest
    excursion and the median recovery; skipped when the log does not hold that
    experiment). Metrics found in ``metrics.json`` fill in keys that
    cannot be recomputed.
    """
    values: dict[str, Any] = {}
    tel = side.telemetry
    if tel is not None and event in ("sine", "step", "tap"):
        cols = set(tel.data.columns)
        try:
            if event == "sine" and {"phase", "pitch_est_deg", "pitch_ref_deg"} <= cols:
                from trackkit.analysis.sine import sine_metrics

                values.update(sine_metrics(tel, protocol=protocol))
            elif event == "step" and {"pitch_est_deg", "pitch_ref_deg"} <= cols:
                values.update(step_metrics(tel))
            elif event == "tap" and {"pitch_rate_deg_s", "pitch_est_deg", "pitch_ref_deg"} <= cols:
                taps = tap_metrics(tel, protocol=protocol)
                recoveries = [r for r in taps["recovery_s"] if r is not None]
                values.update(
                    {
                        "taps": len(taps["tap_times_s"]),
                        "max_excursion_deg": max(taps["max_excursion_deg"]),
                        "median_recovery_s": float(np.median(recoveries)) if recoveries else None,
                    }
                )
        except InputError:
            pass
    tr = side.track
    if tr is not None:
        cols = tr.data.columns
        bl = side.body_length_mm or body_length_mm
        if event == "sine":
            pass  # sine tracking (on the pivot, or swimming): the leap metrics mean nothing there
        elif {"x_mm", "z_mm", "pitch_deg"} <= set(cols):
            from trackkit.analysis.leap import leap_metrics

            values.update(leap_metrics(tr, body_length_mm=bl, waterline_z_mm=0.0))
        elif {"x_mm", "y_mm", "heading_deg"} <= set(cols):
            from trackkit.analysis.swim import swim_metrics

            values.update(swim_metrics(tr, body_length_mm=bl))
    skip = set()
    if event == "sine":
        from trackkit.analysis.leap import KEYS as LEAP_KEYS

        skip = set(LEAP_KEYS)
    for key, value in side.metrics.items():
        if key not in skip:
            values.setdefault(key, value)
    return {k: _number(v) for k, v in values.items() if k not in _SKIP_METRICS and _is_scalar(v)}


def _is_scalar(value: Any) -> bool:
    return value is None or (isinstance(value, int | float | np.number) and not isinstance(value, bool))


def _number(value: Any) -> float | None:
    if value is None:
        return None
    value = float(value)
    return value if math.isfinite(value) else None


def metric_table(ma: dict[str, float | None], mb: dict[str, float | None]) -> dict[str, dict[str, Any]]:
    """Metrics side by side: ``a``, ``b``, ``diff = b - a`` and ``pct = 100 diff / |a|``.

    Examples
    --------
    >>> metric_table({"h": 2.0, "z": 0.0}, {"h": 2.5, "z": 1.0})
    {'h': {'a': 2.0, 'b': 2.5, 'diff': 0.5, 'pct': 25.0}, 'z': {'a': 0.0, 'b': 1.0, 'diff': 1.0, 'pct': None}}
    """
    out = {}
    for key in list(dict.fromkeys([*ma, *mb])):
        a, b = ma.get(key), mb.get(key)
        diff = pct = None
        if a is not None and b is not None:
            diff = b - a
            pct = None if a == 0 else 100.0 * diff / abs(a)
        out[key] = {"a": a, "b": b, "diff": diff, "pct": pct}
    return out


# ----------------------------------------------------------------------------- the comparison
@dataclass(frozen=True)
class Comparison:
    """The result of :func:`compare`; :meth:`to_dict` gives the documented JSON.

    ``b_aligned`` is side B on A's clock (for overlay figures).
    """

    a: Side
    b: Side
    b_aligned: Side
    metrics: dict[str, dict[str, Any]]
    rmse: dict[str, Any]
    alignment: dict[str, Any]

    def to_dict(self) -> dict[str, Any]:
        """``{"a", "b", "metrics", "rmse", "alignment"}``."""
        return {
            "a": self.a.label,
            "b": self.b.label,
            "metrics": self.metrics,
            "rmse": self.rmse,
            "alignment": self.alignment,
        }


def compare(
    a: Any,
    b: Any,
    *,
    event: str = "auto",
    protocol: Any = None,
    robot: Any = None,
    body_length_mm: float | None = None,
    sync: bool = True,
) -> Comparison:
    """Compare two trials: align B onto A by a physical event, then metrics and RMSE.

    Parameters
    ----------
    a, b : path, Trial, Side or list
        The two sides (see :func:`load_side`); A is the reference (usually the
        measurement), ``diff`` is B minus A.
    event : str
        Alignment event (:data:`EVENTS`), ``auto`` by default.
    protocol : Protocol, optional
        Choose the event from this protocol instead of the trials' own.
    robot : Robot, optional
        For raw telemetry and the body length (default: the bundled robot).
    body_length_mm : float, optional
        Body length for BL metrics when the trials do not record one.
    sync : bool
        Sync a separately recorded log to its track (see :func:`load_side`).

    Returns
    -------
    Comparison

    Examples
    --------
    >>> import pandas as pd
    >>> from trackkit.trial import make_trial
    >>> t = np.linspace(0, 2, 201)
    >>> z = lambda t0: 100 * np.sin(np.clip(t - t0, 0, 1) * np.pi) - 50 * (t < t0)
    >>> mk = lambda t0: make_trial(pd.DataFrame({"t_s": t, "x_mm": 200 * t, "z_mm": z(t0)}), view="side")
    >>> res = compare(mk(0.5), mk(0.7), event="surface_up_crossing")
    >>> round(res.alignment["offset_s"], 3)
    0.2
    """
    side_a, side_b = load_side(a, robot=robot, sync=sync), load_side(b, robot=robot, sync=sync)
    alignment = align(side_a, side_b, event=event, protocol=protocol)
    syncs = {k: s.clock_sync for k, s in (("a", side_a), ("b", side_b)) if s.clock_sync}
    if syncs:
        alignment["clock_sync"] = syncs
    b_aligned = side_b.shifted(alignment["offset_s"])
    rmse = trajectory_rmse(side_a, b_aligned, alignment["t_a_s"])
    if body_length_mm is None:
        body_length_mm = side_a.body_length_mm or side_b.body_length_mm
    if body_length_mm is None:
        if robot is None:
            robot = load_robot()
        body_length_mm = robot.body.length_mm
    if _has_metrics(side_a) and _has_metrics(side_b):
        named = side_a.protocol or side_b.protocol
        if protocol is None and named:
            try:
                protocol = load_protocol(named)
            except InputError:
                protocol = None
        opts = {"body_length_mm": body_length_mm, "event": alignment["event"], "protocol": protocol}
        metrics = metric_table(side_metric_values(side_a, **opts), side_metric_values(side_b, **opts))
    else:
        metrics = {}
    return Comparison(side_a, side_b, b_aligned, metrics, rmse, alignment)


def _has_metrics(side: Side) -> bool:
    cols = set(side.track.data.columns) if side.track is not None else set()
    return (
        bool(side.metrics)
        or side.telemetry is not None
        or {"x_mm", "pitch_deg"} <= cols
        or {"x_mm", "y_mm", "heading_deg"} <= cols
    )


__all__ = [
    "EVENTS",
    "Comparison",
    "Side",
    "align",
    "clock_offset_s",
    "compare",
    "event_for_protocol",
    "load_side",
    "metric_table",
    "surface_up_crossing_s",
    "trajectory_rmse",
]
