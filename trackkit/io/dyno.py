"""Bench readers: the HX711 bollard log, RCbenchmark/Tyto thrust-stand exports, HX711 calibration readings.

HX711 bollard log (:func:`read_bench_log`)
    CSV with the header ``t_s,hx711_raw,current_mA,bus_mV,relay`` (≈80 Hz,
    jittered). ``hx711_raw`` is the signed 24-bit count with an arbitrary tare
    offset (glitches are kept as read; :mod:`trackkit.dyno` rejects them);
    ``relay`` (0/1 as commanded) may be absent. The trial (source ``dyno``) has
    ``t_s``, ``hx711_raw``, ``current_a``, ``voltage_v``, ``power_w`` (= V·I per
    sample) and ``relay`` when present.

RCbenchmark / Tyto export (:func:`read_rcbenchmark`)
    The thrust stand's CSV: a UTF-8 byte-order mark, units in brackets with µ
    and · in them (``ESC signal (µs)``, ``Torque (N·m)``), a trailing comma on
    every row, optional columns (no torque on the 1520). Headers map to trial
    columns by :data:`RCB_COLUMNS` (``thrust_gf``, ``current_a``, ``voltage_v``,
    ``power_w``, ``esc_us``, ``torque_nm``, ``rpm``, ...); unknown columns are
    kept under a normalised name. Step-averaged exports have rows that are
    steps and a time that may go backwards (the first rows of a test): the row
    order is authoritative, so ``t_s`` is the recorded time with every
    non-increasing value raised to the previous one plus 1 µs; the recorded time
    stays in ``t_recorded_s`` and the repaired rows are listed in
    ``meta.extra["time_repaired_rows"]``.

    **Tare** (:func:`tare_motor_off`): the stand's load cells are not zeroed
    by the export (the 1000 µs steps of the real 2023 files read −1.08 and
    −0.57 gf). A *motor-off step* is a run of consecutive rows whose ESC
    signal is at most :data:`MOTOR_OFF_US` (1000 µs); its tare is the median
    thrust (and torque) over those rows. Every row is tared by the latest
    motor-off step at or before it (rows before the first one by the first
    one), so each sweep that starts from motor-off is zeroed by its own start
    and drift between sweeps is removed. ``thrust_gf`` and ``torque_nm`` are
    the tared values; the recorded ones stay in ``thrust_raw_gf`` and
    ``torque_raw_nm``; ``meta.extra["tare"]`` reports the rule, whether it
    was applied and each motor-off step (row, rows, time, thrust, torque).
    Without a motor-off step the values are kept as recorded and
    ``tare["applied"]`` is false with a ``warning``. The exported efficiency
    and mechanical-power columns are kept as recorded (untared).

HX711 calibration readings (:func:`read_calibration_readings`)
    A CSV whose header row is the known mass of each column in grams and
    whose columns hold raw counts read with that mass on the cell (columns may
    have different lengths). Returns ``(mass_g, [readings, ...])`` for
    :func:`trackkit.dyno.fit_calibration`.

:func:`detect_format` tells the three apart (and a session TOML) from the file.

Examples
--------
>>> import tempfile, pathlib
>>> p = pathlib.Path(tempfile.mkdtemp()) / "log.csv"
>>> _ = p.write_text("t_s,hx711_raw,current_mA,bus_mV,relay\\n0,100,5,5000,0\\n0.0125,102,2900,4760,1\\n")
>>> tr = read_bench_log(p)
>>> tr.data[["current_a", "voltage_v", "power_w"]].round(4).values.tolist()[1]
[2.9, 4.76, 13.804]
>>> detect_format(p)
'hx711'
"""

from __future__ import annotations

import io
import re
import unicodedata
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from trackkit.errors import InputError
from trackkit.trial import Trial, make_trial, read_csv, require_columns

BENCH_FIELDS = ("t_s", "hx711_raw", "current_mA", "bus_mV", "relay")
"""Header of the HX711 bollard log (``relay`` optional)."""

HX711_MAX = 8388607
HX711_MIN = -8388608
"""The HX711's signed 24-bit rails: a reading at either is a glitch, not a load."""

#: RCbenchmark header (normalised: lower case, µ -> u, · -> ., spaces single) -> trial column.
RCB_COLUMNS: dict[str, str] = {
    "time (s)": "t_recorded_s",
    "esc signal (us)": "esc_us",
    "servo 1 (us)": "servo1_us",
    "servo 2 (us)": "servo2_us",
    "servo 3 (us)": "servo3_us",
    "accx (g)": "accx_g",
    "accy (g)": "accy_g",
    "accz (g)": "accz_g",
    "torque (n.m)": "torque_nm",
    "thrust (gf)": "thrust_gf",
    "voltage (v)": "voltage_v",
    "current (a)": "current_a",
    "motor electrical speed (rpm)": "rpm_electrical",
    "motor optical speed (rpm)": "rpm_optical",
    "electrical power (w)": "power_w",
    "mechanical power (w)": "mech_power_w",
    "motor efficiency (%)": "motor_efficiency_pct",
    "propeller mech. efficiency (gf/w)": "prop_efficiency_gf_w",
    "overall efficiency (gf/w)": "overall_efficiency_gf_w",
    "vibration (g)": "vibration_g",
    "app message": "app_message",
}
RCB_REQUIRED = ("time (s)", "thrust (gf)")

MOTOR_OFF_US = 1000.0
"""ESC signal (µs) at or below which the motor is off: the rows the thrust and torque are tared on."""

#: Load-cell columns tared on the motor-off steps -> the column keeping the recorded value.
TARED_COLUMNS = {"thrust_gf": "thrust_raw_gf", "torque_nm": "torque_raw_nm"}


def read_bench_log(path: str | Path) -> Trial:
    """Read an HX711 bollard log into a trial (source ``dyno``).

    Raises
    ------
    InputError
        Missing file or columns, non-numeric values, non-increasing time, a
        relay value other than 0/1.
    """
    path = Path(path)
    frame = read_csv(path)
    frame.columns = [str(c).strip() for c in frame.columns]
    require_columns(frame, BENCH_FIELDS[:4], str(path))
    numeric = {}
    for name in [c for c in BENCH_FIELDS if c in frame.columns]:
        values = pd.to_numeric(frame[name], errors="coerce")
        bad = values.isna().to_numpy()
        if bad.any():
            row = int(np.argmax(bad))
            raise InputError(
                f"{path}: expected numbers in column {name!r}, "
                f"found {frame[name].iloc[row]!r} at row {row + 2}"
            )
        numeric[name] = values.to_numpy(dtype=float)
    data = {
        "t_s": numeric["t_s"],
        "hx711_raw": numeric["hx711_raw"],
        "current_a": numeric["current_mA"] / 1000.0,
        "voltage_v": numeric["bus_mV"] / 1000.0,
    }
    data["power_w"] = data["current_a"] * data["voltage_v"]
    if "relay" in numeric:
        relay = numeric["relay"]
        odd = ~np.isin(relay, (0.0, 1.0))
        if odd.any():
            row = int(np.argmax(odd))
            raise InputError(f"{path}: expected relay 0 or 1, found {relay[row]:g} at row {row + 2}")
        data["relay"] = relay
    dt = np.diff(data["t_s"])
    rate = float(1.0 / np.median(dt)) if len(dt) and np.median(dt) > 0 else None
    return make_trial(
        pd.DataFrame(data),
        origin=str(path),
        source="dyno",
        fps=rate,
        provenance=[{"file": str(path), "tool": "trackkit.io.dyno.read_bench_log", "format": "hx711"}],
    )


def _normalise_header(name: str) -> str:
    text = unicodedata.normalize("NFKC", str(name)).replace("\ufeff", "").strip().lower()
    text = text.replace("µ", "u").replace("μ", "u").replace("·", ".").replace("⋅", ".")
    return re.sub(r"\s+", " ", text)


def _snake(name: str) -> str:
    base = re.sub(r"[^a-z0-9]+", "_", name).strip("_")
    return base if base and base[0].isalpha() else f"col_{base}"


def read_rcbenchmark(path: str | Path) -> Trial:
    """Read an RCbenchmark/Tyto thrust-stand CSV export into a trial (source ``dyno``).

    See the module docstring for the header mapping and the time repair.
    """
    path = Path(path)
    if not path.is_file():
        raise InputError(f"{path}: expected an RCbenchmark CSV file, found nothing there")
    raw = path.read_bytes()
    try:
        text = raw.decode("utf-8-sig")
    except UnicodeDecodeError:
        text = raw.decode("latin-1")
    try:
        frame = pd.read_csv(io.StringIO(text), index_col=False)
    except (pd.errors.ParserError, pd.errors.EmptyDataError) as exc:
        raise InputError(
            f"{path}: expected an RCbenchmark CSV export, found unparsable text ({exc})"
        ) from None
    # The trailing comma on every row makes an empty, unnamed last column; unused
    # channels (servos on most stands) are empty columns too: drop both.
    frame = frame.loc[:, [c for c in frame.columns if not str(c).startswith("Unnamed:")]]
    frame = frame.loc[:, [c for c in frame.columns if frame[c].notna().any() or c == frame.columns[0]]]
    names = {c: _normalise_header(c) for c in frame.columns}
    missing = [r for r in RCB_REQUIRED if r not in names.values()]
    if missing:
        raise InputError(
            f"{path}: expected RCbenchmark columns 'Time (s)' and 'Thrust (gf)', "
            f"found {list(frame.columns)[:6]}{' ...' if len(frame.columns) > 6 else ''}"
        )
    if len(frame) == 0:
        raise InputError(f"{path}: expected data rows after the header, found none")
    out: dict[str, np.ndarray] = {}
    messages = None
    for col, norm in names.items():
        target = RCB_COLUMNS.get(norm, _snake(norm))
        if target == "app_message":
            messages = frame[col].dropna().astype(str).tolist()
            continue
        values = pd.to_numeric(frame[col], errors="coerce")
        bad = values.isna() & frame[col].notna()
        if bad.any():
            row = int(np.argmax(bad.to_numpy()))
            raise InputError(
                f"{path}: expected numbers in column {col!r}, found {frame[col].iloc[row]!r} at row {row + 2}"
            )
        out[target] = values.to_numpy(dtype=float)
    t_rec = out["t_recorded_s"]
    if not np.all(np.isfinite(t_rec)):
        row = int(np.argmax(~np.isfinite(t_rec)))
        raise InputError(f"{path}: expected a time in every row, found none at row {row + 2}")
    t_s, repaired = repair_time(t_rec)
    data = pd.DataFrame({"t_s": t_s, **out})
    data, tare = tare_motor_off(data)
    dt = np.diff(t_rec)
    positive = dt[dt > 0]
    rate = float(1.0 / np.median(positive)) if len(positive) else None
    extra: dict[str, object] = {
        "format": "rcbenchmark",
        "time_repaired_rows": repaired,
        "columns_original": [str(c) for c in frame.columns],
        "tare": tare,
    }
    if messages:
        extra["app_messages"] = messages
    return make_trial(
        data,
        origin=str(path),
        source="dyno",
        fps=rate,
        provenance=[
            {"file": str(path), "tool": "trackkit.io.dyno.read_rcbenchmark", "format": "rcbenchmark"}
        ],
        extra=extra,
    )


def tare_motor_off(data: pd.DataFrame) -> tuple[pd.DataFrame, dict[str, object]]:
    """Tare thrust and torque on the motor-off (ESC ≤ 1000 µs) steps (rule in the module docstring).

    Returns the frame with tared ``thrust_gf``/``torque_nm`` (recorded values in
    ``thrust_raw_gf``/``torque_raw_nm``, also when nothing could be tared) and
    the tare report.

    Examples
    --------
    >>> d = pd.DataFrame({"t_s": [0.0, 4.0, 8.0, 12.0, 16.0], "esc_us": [1000, 1500, 1000, 1000, 1500],
    ...                   "thrust_gf": [-1.0, 20.0, -0.4, -0.6, 21.0]})
    >>> tared, tare = tare_motor_off(d)
    >>> tared["thrust_gf"].round(3).tolist(), [p["thrust_gf"] for p in tare["steps"]]
    ([0.0, 21.0, 0.1, -0.1, 21.5], [-1.0, -0.5])
    """
    rule = (
        f"thrust and torque minus the median over the latest motor-off step (consecutive rows with the "
        f"ESC signal <= {MOTOR_OFF_US:g} us) at or before each row; rows before the first one use the first"
    )
    present = [c for c in TARED_COLUMNS if c in data.columns]
    esc = data["esc_us"].to_numpy(float) if "esc_us" in data.columns else np.full(len(data), np.nan)
    off = esc <= MOTOR_OFF_US
    starts = np.flatnonzero(off & ~np.r_[False, off[:-1]])
    out = data.copy()
    for c in present:  # the recorded values, whether tared or not
        out.insert(out.columns.get_loc(c) + 1, TARED_COLUMNS[c], data[c].to_numpy(float))
    if not present or not len(starts):
        why = "no ESC signal column" if "esc_us" not in data.columns else "no motor-off (<= 1000 us) step"
        return out, {
            "applied": False,
            "rule": rule,
            "steps": [],
            "warning": f"{why}: thrust and torque are as recorded (untared)",
        }
    steps: list[dict[str, Any]] = []
    owner = np.zeros(len(data), dtype=int)  # index into starts of the step that tares each row
    owner[:] = np.clip(np.searchsorted(starts, np.arange(len(data)), side="right") - 1, 0, None)
    for s in starts.tolist():
        e = s
        while e + 1 < len(off) and off[e + 1]:
            e += 1
        step: dict[str, Any] = {"row": s, "rows": e - s + 1, "t_s": float(data["t_s"].iloc[s])}
        for c in present:
            step[c] = float(np.nanmedian(data[c].to_numpy(float)[s : e + 1]))
        steps.append(step)
    for c in present:
        raw = data[c].to_numpy(float)
        offsets = np.array([float(step[c]) for step in steps])
        out[c] = raw - offsets[owner]
    return out, {"applied": True, "rule": rule, "steps": steps}


def tare_text(tare: dict[str, Any]) -> str:
    """One line for tables: the tare per motor-off step, or the warning.

    Examples
    --------
    >>> tare_text({"applied": True, "steps": [{"row": 0, "thrust_gf": -1.08, "torque_nm": 5e-05}]})
    'thrust -1.08 gf, torque 5e-05 N·m (row 0)'
    """
    if not tare.get("applied"):
        return str(tare.get("warning", "untared"))
    parts = []
    for step in tare.get("steps") or []:
        text = f"thrust {step['thrust_gf']:.3g} gf"
        if "torque_nm" in step:
            text += f", torque {step['torque_nm']:.3g} N·m"
        parts.append(f"{text} (row {step['row']})")
    return "; ".join(parts)


def repair_time(t_recorded_s: np.ndarray, *, step_s: float = 1e-6) -> tuple[np.ndarray, list[int]]:
    """Make a recorded time strictly increasing, keeping the row order.

    Each value that does not exceed its predecessor becomes the predecessor
    plus ``step_s``. Returns the time and the 0-based rows that were changed.

    Examples
    --------
    >>> t, rows = repair_time(np.array([0.42, 0.38, 4.3, 8.3]))
    >>> t.round(6).tolist(), rows
    ([0.42, 0.420001, 4.3, 8.3], [1])
    """
    t = np.asarray(t_recorded_s, dtype=float).copy()
    repaired = []
    for i in range(1, len(t)):
        if t[i] <= t[i - 1]:
            t[i] = t[i - 1] + step_s
            repaired.append(i)
    return t, repaired


def read_calibration_readings(path: str | Path) -> tuple[np.ndarray, list[np.ndarray]]:
    """Read HX711 calibration readings: header = masses (g), each column = raw counts.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> p = pathlib.Path(tempfile.mkdtemp()) / "cal.csv"
    >>> _ = p.write_text("0.00,500.00\\n-317387,-221652\\n-317431,\\n")
    >>> m, r = read_calibration_readings(p)
    >>> m.tolist(), [x.tolist() for x in r]
    ([0.0, 500.0], [[-317387.0, -317431.0], [-221652.0]])
    """
    path = Path(path)
    frame = read_csv(path, encoding="utf-8-sig")
    masses = []
    for col in frame.columns:
        try:
            masses.append(float(str(col).strip()))
        except ValueError:
            raise InputError(
                f"{path}: expected a header row of known masses in grams, found {str(col)!r}"
            ) from None
    readings = []
    for col in frame.columns:
        values = pd.to_numeric(frame[col], errors="coerce")
        bad = values.isna() & frame[col].notna()
        if bad.any():
            row = int(np.argmax(bad.to_numpy()))
            raise InputError(
                f"{path}: expected raw counts in column {col!r}, "
                f"found {frame[col].iloc[row]!r} at row {row + 2}"
            )
        readings.append(values.dropna().to_numpy(dtype=float))
    if any(len(r) == 0 for r in readings):
        empty = [str(c) for c, r in zip(frame.columns, readings, strict=True) if len(r) == 0]
        raise InputError(f"{path}: expected readings under every mass, found none under {empty}")
    return np.array(masses), readings


def detect_format(path: str | Path) -> str:
    """``session`` (TOML), ``hx711`` (bollard log), ``rcbenchmark`` or ``calibration`` (readings).

    Raises
    ------
    InputError
        If the file is missing or none of the formats.
    """
    path = Path(path)
    if not path.is_file():
        raise InputError(f"{path}: expected a dyno session TOML or a bench CSV, found nothing there")
    if path.suffix.lower() == ".toml":
        return "session"
    with open(path, "rb") as handle:
        head = handle.read(4096)
    first = head.decode("utf-8-sig", errors="replace").splitlines()[0] if head.strip() else ""
    names = [_normalise_header(n) for n in first.split(",") if n.strip()]
    if not names:
        raise InputError(f"{path}: expected a CSV header row, found an empty file")
    if "thrust (gf)" in names and "time (s)" in names:
        return "rcbenchmark"
    if {"t_s", "hx711_raw"} <= {n.strip() for n in first.split(",")}:
        return "hx711"
    try:
        [float(n) for n in names]
    except ValueError:
        pass
    else:
        return "calibration"
    raise InputError(
        f"{path}: expected an HX711 log (t_s,hx711_raw,...), an RCbenchmark export or calibration "
        f"readings (masses as header), found header {first[:80]!r}"
    )


__all__ = [
    "BENCH_FIELDS",
    "HX711_MAX",
    "HX711_MIN",
    "RCB_COLUMNS",
    "detect_format",
    "read_bench_log",
    "read_calibration_readings",
    "read_rcbenchmark",
    "repair_time",
    "tare_motor_off",
    "tare_text",
    "MOTOR_OFF_US",
    "TARED_COLUMNS",
]
