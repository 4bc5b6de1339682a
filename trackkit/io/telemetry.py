"""The robot's telemetry log: 14-field CSV, read into a Trial and written back exactly.

Both streams (≈70 Hz BLE telemetry and the ≈25 Hz on-board log) share one format,
a CSV with this header row (:data:`FIELDS`)::

    t_ms,ax,ay,az,gx,gy,gz,pwm_top,pwm_bot,pwm_rud,phase,pitch_est,pitch_ref,u

``t_ms`` board clock (ms, jittered, packets may be missing); ``ax..az`` raw int16
MPU-6050 counts (±2 g, 16384 LSB/g), ``gx..gz`` raw int16 (±250 °/s, 131
LSB/(°/s)); ``pwm_top``/``pwm_bot`` duty %; ``pwm_rud`` signed rudder duty %;
``phase`` the sequence phase name; ``pitch_est``/``pitch_ref`` degrees,
nose-up positive; ``u`` the controller output.

:func:`read_telemetry` returns a :class:`~trackkit.trial.Trial` (source
``telemetry``) with the columns

* ``t_s`` (seconds since the first sample), ``t_ms`` (board clock as logged);
* ``ax_counts`` … ``gz_counts`` (raw counts, kept for :mod:`trackkit.control`
  replay), ``ax_g`` … ``az_g`` and ``gx_deg_s`` … ``gz_deg_s`` (scaled by
  ``robot.imu``), ``pitch_rate_deg_s`` (``robot.imu.pitch_rate_axis``) and
  ``accel_pitch_deg`` (``atan2`` of ``robot.imu.accel_pitch_x/z``);
* ``duty_top_pct``, ``duty_bot_pct``, ``rudder_pct``, ``phase``,
  ``pitch_est_deg``, ``pitch_ref_deg``, ``u``.

Its ``meta.extra["quality"]`` reports, never hides (:func:`log_quality`):
median interval and rate, dropped packets (gaps longer than 2.5× the median
interval, with an estimate of the missing samples), saturated accelerometer /
gyro samples (a raw count at the int16 rails), and the phases in order.
Missing columns, non-numeric or non-finite values, values outside what the
firmware can log (:data:`FIELD_RANGES`: int16 counts, duties in 0–100 %, angles
within ±360°) and non-monotonic time are :class:`~trackkit.errors.InputError`.

:func:`write_telemetry` writes the exact 14-field format (integers for ``t_ms``
and counts, ``%.2f`` duties, ``%.4f`` angles and ``u``), atomically; the
simulator writes its ``telemetry.csv`` with it.

Examples
--------
>>> import pandas as pd, tempfile, pathlib
>>> frame = pd.DataFrame({"t_ms": [0, 14, 29], "ax": 0, "ay": 0, "az": 16384, "gx": 0, "gy": -131,
...     "gz": 0, "pwm_top": 12.0, "pwm_bot": 12.0, "pwm_rud": 0.0, "phase": "HOLD",
...     "pitch_est": 0.0, "pitch_ref": 0.0, "u": 0.0})
>>> path = write_telemetry(frame, pathlib.Path(tempfile.mkdtemp()) / "log.csv")
>>> path.read_text().splitlines()[1]
'0,0,0,16384,0,-131,0,12.00,12.00,0.00,HOLD,0.0000,0.0000,0.0000'
>>> trial = read_telemetry(path)
>>> trial.column("pitch_rate_deg_s").tolist(), trial.t_s.tolist()
([1.0, 1.0, 1.0], [0.0, 0.014, 0.029])
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from trackkit.atomic import atomic_open
from trackkit.config import Robot, load_robot
from trackkit.control import RAW_FIELDS, ImuMap, imu_inputs_array
from trackkit.errors import InputError
from trackkit.trial import Trial, check_time, make_trial, read_csv, require_columns

#: The 14 fields of the log, in order.
FIELDS = (
    "t_ms",
    "ax",
    "ay",
    "az",
    "gx",
    "gy",
    "gz",
    "pwm_top",
    "pwm_bot",
    "pwm_rud",
    "phase",
    "pitch_est",
    "pitch_ref",
    "u",
)
#: Log field -> trial column for the non-IMU fields.
TRIAL_NAMES = {
    "pwm_top": "duty_top_pct",
    "pwm_bot": "duty_bot_pct",
    "pwm_rud": "rudder_pct",
    "phase": "phase",
    "pitch_est": "pitch_est_deg",
    "pitch_ref": "pitch_ref_deg",
    "u": "u",
}
#: The values a log field can hold (the firmware's types and units); anything else is not this log.
FIELD_RANGES: dict[str, tuple[float, float, str]] = {
    "t_ms": (0.0, 1e12, "ms"),
    **{name: (-32768.0, 32767.0, "int16 counts") for name in ("ax", "ay", "az", "gx", "gy", "gz")},
    "pwm_top": (0.0, 100.0, "% duty"),
    "pwm_bot": (0.0, 100.0, "% duty"),
    "pwm_rud": (-100.0, 100.0, "% signed duty"),
    "pitch_est": (-360.0, 360.0, "deg"),
    "pitch_ref": (-360.0, 360.0, "deg"),
    "u": (-1e6, 1e6, "controller output"),
}
#: A gap longer than this many median intervals counts as dropped packets.
DROP_FACTOR = 2.5
INT16_MIN, INT16_MAX = -32768, 32767


def read_telemetry(path: str | Path, robot: Robot | None = None) -> Trial:
    """Read a 14-field telemetry log into a Trial (see the module docstring).

    Parameters
    ----------
    path : path-like
        The CSV log.
    robot : Robot, optional
        IMU scaling and axes (default: the bundled robot).

    Returns
    -------
    Trial
        Source ``telemetry``; ``meta.extra["quality"]`` holds :func:`log_quality`.

    Raises
    ------
    InputError
        Missing file or columns, non-numeric values, non-monotonic ``t_ms``.
    """
    path = Path(path)
    origin = str(path)
    robot = robot if robot is not None else load_robot()
    streamed = _stream_fields(path)
    if streamed is not None:
        num, counts, phase = streamed
        for name, values in num.items():
            _check_numbers(values, name, origin)
        for i, name in enumerate(RAW_FIELDS):
            _check_numbers(counts[:, i], name, origin)
        return _build_trial(num, counts, phase, robot, origin)
    raw = read_csv(path, dtype={"phase": str})  # not a plain log: the slow path finds the bad row
    raw.columns = [str(c).strip() for c in raw.columns]
    require_columns(raw, FIELDS, origin)
    return telemetry_trial(raw, robot, origin=origin)


#: Rows per chunk of the streaming reader.
CHUNK_ROWS = 1 << 15


def _stream_fields(path: Path) -> tuple[dict[str, np.ndarray], np.ndarray, pd.Categorical] | None:
    """Read a plain log in chunks into preallocated arrays (memory ~ the output, not the file's text).

    Returns ``(numeric fields, (n, 6) raw counts, phases)``, or None when the file
    is not a plain log (a missing column, text in a numeric column, an odd
    layout): the caller then reads it the slow way, which names the problem.
    """
    try:
        header = pd.read_csv(path, nrows=0)
        names = {str(c).strip(): c for c in header.columns}
        if not set(FIELDS) <= set(names):
            return None
        with open(path, "rb") as handle:
            lines = sum(block.count(b"\n") for block in iter(lambda: handle.read(1 << 22), b""))
        dtype = {names[f]: (str if f == "phase" else np.float64) for f in FIELDS}
        reader = pd.read_csv(path, usecols=[names[f] for f in FIELDS], dtype=dtype, chunksize=CHUNK_ROWS)
        cap = lines + 1
        other = [f for f in FIELDS if f != "phase" and f not in RAW_FIELDS]
        num = {f: np.empty(cap) for f in other}
        counts = np.empty((cap, len(RAW_FIELDS)))
        codes = np.empty(cap, np.int32)
        categories: dict[str, int] = {}
        n = 0
        for chunk in reader:
            k = len(chunk)
            for f in other:
                num[f][n : n + k] = chunk[names[f]].to_numpy()
            for i, f in enumerate(RAW_FIELDS):
                counts[n : n + k, i] = chunk[names[f]].to_numpy()
            phases = chunk[names["phase"]].fillna("").str.strip()
            uniq, inverse = np.unique(phases.to_numpy(dtype=str), return_inverse=True)
            lookup = np.array([categories.setdefault(str(u), len(categories)) for u in uniq], np.int32)
            codes[n : n + k] = lookup[inverse]
            n += k
    except (ValueError, pd.errors.ParserError, pd.errors.EmptyDataError, UnicodeDecodeError, OSError):
        return None
    if n == 0:
        return None
    num = {f: v[:n] for f, v in num.items()}
    phase = pd.Categorical.from_codes(codes[:n], categories=list(categories))
    return num, counts[:n], phase


def telemetry_trial(frame: pd.DataFrame, robot: Robot, *, origin: str = "<telemetry>") -> Trial:
    """Build the telemetry Trial from a DataFrame holding the 14 log fields."""
    require_columns(frame, FIELDS, origin)
    num: dict[str, np.ndarray] = {}
    for name in FIELDS:
        if name == "phase":
            continue
        num[name] = _numbers(frame[name], name, origin)
    counts = np.column_stack([num.pop(n) for n in RAW_FIELDS])
    phase = frame["phase"].fillna("").astype(str).str.strip().to_numpy()
    return _build_trial(num, counts, phase, robot, origin)


def _build_trial(
    num: dict[str, np.ndarray], counts: np.ndarray, phase: Any, robot: Robot, origin: str
) -> Trial:
    """The telemetry Trial from checked fields: ``num`` (all but the counts and phase), ``(n, 6)`` counts."""
    t_ms = num["t_ms"]
    check_time(t_ms, origin, column="t_ms")
    imu = ImuMap.from_robot(robot)
    rate, acc_pitch = np.empty(len(t_ms)), np.empty(len(t_ms))
    for i in range(0, len(t_ms), CHUNK_ROWS):  # in blocks: the temporaries stay small on long logs
        block = slice(i, i + CHUNK_ROWS)
        rate[block], acc_pitch[block], _ = imu_inputs_array(counts[block], imu)
    data: dict[str, Any] = {"t_s": (t_ms - t_ms[0]) / 1000.0, "t_ms": t_ms}
    for i, name in enumerate(RAW_FIELDS):
        data[f"{name}_counts"] = counts[:, i]
    for i, name in enumerate(RAW_FIELDS[:3]):
        data[f"{name}_g"] = counts[:, i] / imu.accel_lsb_per_g
    for i, name in enumerate(RAW_FIELDS[3:]):
        data[f"{name}_deg_s"] = counts[:, 3 + i] / imu.gyro_lsb_per_deg_s
    data["pitch_rate_deg_s"] = rate
    data["accel_pitch_deg"] = acc_pitch
    for name, col in TRIAL_NAMES.items():
        data[col] = phase if name == "phase" else num[name]
    out = pd.DataFrame(data, copy=False)
    quality = log_quality(t_ms, counts, phase)
    fps = 1000.0 / quality["median_interval_ms"] if quality["median_interval_ms"] else None
    return make_trial(
        out,
        origin=origin,
        copy=False,  # built here: hand it over
        source="telemetry",
        fps=fps,
        robot=robot.name,
        body_length_mm=robot.body.length_mm,
        provenance=[{"file": origin, "tool": "read_telemetry"}],
        extra={"quality": quality},
    )


def log_quality(t_ms: np.ndarray, counts: np.ndarray, phase: np.ndarray | None = None) -> dict[str, Any]:
    """What a log's timing and sensor data say about its quality.

    Returns
    -------
    dict
        ``samples``, ``duration_s``, ``median_interval_ms``, ``rate_hz``,
        ``dropped_gaps`` (gaps > 2.5× median), ``dropped_packets_est`` (missing
        samples implied by those gaps), ``largest_gap_ms``, ``saturated_accel``,
        ``saturated_gyro`` (samples with any count at the int16 rails),
        ``phases`` (the phase names in order of appearance, consecutive
        repeats merged).

    Examples
    --------
    >>> q = log_quality(np.array([0, 10, 20, 60, 70]), np.zeros((5, 6)))
    >>> q["dropped_gaps"], q["dropped_packets_est"], q["rate_hz"]
    (1, 3, 100.0)
    """
    t = np.asarray(t_ms, dtype=float)
    steps = np.diff(t)
    median = float(np.median(steps)) if len(steps) else float("nan")
    gaps = steps[steps > DROP_FACTOR * median] if len(steps) else steps
    counts = np.asarray(counts, dtype=float)
    rails = (counts <= INT16_MIN) | (counts >= INT16_MAX)
    phases: list[str] = []
    if phase is not None and len(phase):
        codes, names = pd.factorize(phase)  # integer codes: no per-sample Python objects
        starts = np.concatenate([[0], np.flatnonzero(np.diff(codes)) + 1])
        phases = [str(names[codes[i]]) for i in starts]
    return {
        "samples": int(len(t)),
        "duration_s": float((t[-1] - t[0]) / 1000.0) if len(t) else 0.0,
        "median_interval_ms": median,
        "rate_hz": 1000.0 / median if median > 0 else float("nan"),
        "dropped_gaps": int(len(gaps)),
        "dropped_packets_est": int(np.sum(np.round(gaps / median) - 1)) if len(gaps) else 0,
        "largest_gap_ms": float(steps.max()) if len(steps) else float("nan"),
        "saturated_accel": int(rails[:, :3].any(axis=1).sum()),
        "saturated_gyro": int(rails[:, 3:].any(axis=1).sum()),
        "phases": phases,
    }


def write_telemetry(frame: pd.DataFrame | Trial, path: str | Path) -> Path:
    """Write the robot's exact 14-field CSV log, atomically.

    Parameters
    ----------
    frame : DataFrame or Trial
        Either the 14 log fields by their log names (:data:`FIELDS`), or a
        telemetry Trial from :func:`read_telemetry` (``t_ms``, ``*_counts`` and
        the trial names of the other fields).
    path : path-like
        Output CSV.

    Notes
    -----
    ``t_ms`` and the raw counts are rounded to integers; counts are clipped to
    the int16 range, as the sensor saturates. ``t_ms`` must be strictly
    increasing after rounding.

    Raises
    ------
    InputError
        Missing fields, non-finite numbers or non-monotonic time.
    """
    data = frame.data if isinstance(frame, Trial) else frame
    origin = str(path)
    if "pitch_est" not in data.columns and "pitch_est_deg" in data.columns:
        renamed = {f"{n}_counts": n for n in RAW_FIELDS}
        renamed.update({v: k for k, v in TRIAL_NAMES.items()})
        data = data.rename(columns=renamed)
    require_columns(data, FIELDS, origin)
    t_ms = np.round(_numbers(data["t_ms"], "t_ms", origin)).astype(np.int64)
    check_time(t_ms.astype(float), origin, column="t_ms")
    cols: dict[str, Any] = {"t_ms": t_ms}
    for name in RAW_FIELDS:
        counts = _numbers(data[name], name, origin, ranged=False)  # saturated here, as the sensor does
        cols[name] = np.clip(np.round(counts), INT16_MIN, INT16_MAX).astype(int)
    for name in ("pwm_top", "pwm_bot", "pwm_rud", "pitch_est", "pitch_ref", "u"):
        cols[name] = _numbers(data[name], name, origin)
    phase = data["phase"].fillna("").astype(str).to_numpy()
    bad = [p for p in set(phase) if "," in p or "\n" in p]
    if bad:
        raise InputError(f"{origin}: expected phase names without commas or newlines, found {bad[0]!r}")
    lines = [",".join(FIELDS)]
    ints = np.column_stack([cols[n] for n in ("t_ms", *RAW_FIELDS)]).tolist()
    duty = np.column_stack([cols[n] for n in ("pwm_top", "pwm_bot", "pwm_rud")]).tolist()
    ang = np.column_stack([cols[n] for n in ("pitch_est", "pitch_ref", "u")]).tolist()
    for i, p, d, a in zip(ints, phase.tolist(), duty, ang, strict=True):
        lines.append(
            "%d,%d,%d,%d,%d,%d,%d,%.2f,%.2f,%.2f,%s,%.4f,%.4f,%.4f" % (*i, *d, p, *a)  # noqa: UP031
        )
    with atomic_open(path, "w") as handle:
        handle.write("\n".join(lines) + "\n")
    return Path(path)


def _numbers(values: pd.Series, name: str, origin: str, *, ranged: bool = True) -> np.ndarray:
    converted = pd.to_numeric(values, errors="coerce").to_numpy(dtype=float)
    _check_numbers(converted, name, origin, text=values, ranged=ranged)
    return converted


def _check_numbers(
    values: np.ndarray, name: str, origin: str, *, text: pd.Series | None = None, ranged: bool = True
) -> None:
    """Raise unless every value is finite and (``ranged``) within :data:`FIELD_RANGES` of its field."""
    bad = ~np.isfinite(values)
    if bad.any():
        row = int(np.argmax(bad))
        shown = text.iloc[row] if text is not None else values[row]
        raise InputError(
            f"{origin}: expected finite numbers in column {name!r}, found {shown!r} at row {row + 1}"
        )
    lo, hi, unit = FIELD_RANGES.get(name, (-np.inf, np.inf, "")) if ranged else (-np.inf, np.inf, "")
    out = (values < lo) | (values > hi)
    if out.any():
        row = int(np.argmax(out))
        shown = text.iloc[row] if text is not None else values[row]
        raise InputError(
            f"{origin}: expected values in [{lo:g}, {hi:g}] ({unit}) in column {name!r}, "
            f"found {shown!r} at row {row + 1}"
        )


__all__ = ["FIELDS", "TRIAL_NAMES", "log_quality", "read_telemetry", "telemetry_trial", "write_telemetry"]
