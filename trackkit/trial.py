"""The trial: one time series with unit-carrying columns, for every source.

A video track, a telemetry log and a simulated run all become a :class:`Trial`:
a pandas DataFrame whose column names carry their units, plus :class:`TrialMeta`.
Analyses take trials and never mutate them.

Conventions (the full page is ``docs/conventions.md``):

* Lab frame: x along the tank; z up with 0 at the still-water surface (side
  view); x, y in the horizontal plane (top view). Millimetres.
* Body reference point: the centroid of the hull outline (no rudder, propellers
  or tether). The centre of mass is an offset from it in the robot config.
* ``pitch_deg`` positive nose-up; ``heading_deg`` counter-clockwise from +x,
  unwrapped (continuous, may exceed ±180).

Files: CSV always, Parquet when pyarrow is installed. Metadata travels in a JSON
sidecar ``<file>.meta.json`` (and inside the Parquet schema). All writes are
atomic.
"""

from __future__ import annotations

import dataclasses
import json
import math
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from trackkit.atomic import atomic_path, write_json
from trackkit.errors import FieldError, InputError, where
from trackkit.timeaxis import check_time

#: Documented columns: name -> (unit, description). Other columns are allowed
#: if their names are lower-case identifiers; names should end with a unit.
COLUMNS: dict[str, tuple[str, str]] = {
    # time
    "frame": ("1", "video frame index (0-based)"),
    "t_s": ("s", "time since the start of the trial"),
    # image (px, origin top-left, y down)
    "x_px": ("px", "reference point, image column (sub-pixel)"),
    "y_px": ("px", "reference point, image row, y down (sub-pixel)"),
    "angle_deg": ("deg", "body axis angle in the image, counter-clockwise on screen"),
    "area_px": ("px²", "segmented area of the target"),
    # lab frame
    "x_mm": ("mm", "reference point along the tank (+x)"),
    "y_mm": ("mm", "reference point, horizontal, across the tank (top view)"),
    "z_mm": ("mm", "reference point height above the still-water surface (up +)"),
    "pitch_deg": ("deg", "body pitch, nose-up positive"),
    "heading_deg": ("deg", "body heading, counter-clockwise from +x, unwrapped"),
    "vx_m_s": ("m/s", "velocity along x"),
    "vy_m_s": ("m/s", "velocity along y"),
    "vz_m_s": ("m/s", "velocity along z (up +)"),
    "speed_m_s": ("m/s", "speed of the reference point"),
    "speed_bl_s": ("BL/s", "speed in body lengths per second"),
    "pitch_rate_deg_s": ("deg/s", "pitch rate, nose-up positive"),
    "turn_rate_deg_s": ("deg/s", "heading rate, counter-clockwise positive"),
    # on-board sensors and control
    "ax_g": ("g", "accelerometer x (specific force)"),
    "ay_g": ("g", "accelerometer y"),
    "az_g": ("g", "accelerometer z"),
    "gx_deg_s": ("deg/s", "gyro x"),
    "gy_deg_s": ("deg/s", "gyro y"),
    "gz_deg_s": ("deg/s", "gyro z"),
    "phase": ("", "sequence phase name (IDLE, CRUISE, SINE, HOLD, PITCH_UP, BURST, ...)"),
    "pitch_est_deg": ("deg", "on-board pitch estimate, nose-up positive"),
    "pitch_ref_deg": ("deg", "commanded pitch, nose-up positive"),
    "u": ("%", "pitch controller output (duty trim before saturation)"),
    "t_ms": ("ms", "telemetry board clock as logged"),
    "ax_counts": ("LSB", "raw accelerometer x count (int16)"),
    "ay_counts": ("LSB", "raw accelerometer y count (int16)"),
    "az_counts": ("LSB", "raw accelerometer z count (int16)"),
    "gx_counts": ("LSB", "raw gyro x count (int16)"),
    "gy_counts": ("LSB", "raw gyro y count (int16)"),
    "gz_counts": ("LSB", "raw gyro z count (int16)"),
    "accel_pitch_deg": ("deg", "accelerometer pitch atan2(x, z) per robot.imu, nose-up positive"),
    "f_norm_g": ("g", "norm of the accelerometer's specific force"),
    "norm_gate_ok": ("1", "attitude filter: | |f| - 1 g | within the accel gate (0/1)"),
    "accel_used": ("1", "attitude filter: accelerometer term used, all gates passed (0/1)"),
    "gyro_bias_deg_s": ("deg/s", "attitude filter: gyro pitch-rate bias estimate"),
    "ref_pitch_deg": ("deg", "reference (truth) pitch, nose-up positive"),
    "duty_top_pct": ("%", "top thruster duty"),
    "duty_bot_pct": ("%", "bottom thruster duty"),
    "rudder_pct": ("%", "signed rudder duty"),
    # bench
    "thrust_gf": ("gf", "thrust in gram-force"),
    # simulator truth (sim2d)
    "com_x_mm": ("mm", "centre of mass along x (lab)"),
    "com_z_mm": ("mm", "centre of mass height above the still-water surface"),
    "submerged_frac": ("1", "fraction of the side-view hull outline under water"),
    "thrust_top_gf": ("gf", "top thruster thrust"),
    "thrust_bot_gf": ("gf", "bottom thruster thrust"),
    "current_a": ("A", "motor current"),
    "voltage_v": ("V", "supply voltage"),
    "power_w": ("W", "electrical power"),
    "relay": ("1", "relay state as commanded (0/1)"),
    "hx711_raw": ("counts", "HX711 load-cell reading, signed 24-bit, arbitrary tare"),
    "esc_us": ("µs", "ESC command pulse width (thrust stand)"),
    "torque_nm": ("N·m", "shaft reaction torque (thrust stand)"),
    "t_recorded_s": ("s", "time as recorded by the instrument, possibly non-monotonic"),
    # quality
    "flag": ("", "per-sample quality: ok, interpolated, predicted, lost, ..."),
    "segment": ("1", "track segment index (video: a gap longer than the interpolation limit splits it)"),
}

#: Columns that hold text rather than numbers.
TEXT_COLUMNS = frozenset({"phase", "flag"})

SOURCES = frozenset({"video", "telemetry", "sim", "dyno", "other"})
VIEWS = frozenset({"side", "top"})

_NAME = re.compile(r"^[a-z][a-z0-9_]*$")


@dataclass
class TrialMeta:
    """Metadata of a trial.

    Attributes
    ----------
    source : str
        One of ``video``, ``telemetry``, ``sim``, ``dyno``, ``other``.
    view : str or None
        ``side`` or ``top`` for lab-frame tracks, else None.
    fps : float or None
        Frame or sample rate in Hz, where there is a nominal one.
    body_length_mm : float or None
        Body length used for BL units.
    robot : str or None
        Robot config name.
    protocol : str or None
        Protocol name.
    provenance : list of dict
        Input files and the tool that made the trial (``{"file": ..., "tool": ...}``).
    extra : dict
        Anything else a producer records (smoother window, seeds, warnings, ...).
    """

    source: str = "other"
    view: str | None = None
    fps: float | None = None
    body_length_mm: float | None = None
    robot: str | None = None
    protocol: str | None = None
    provenance: list[dict[str, Any]] = field(default_factory=list)
    extra: dict[str, Any] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        """Return the metadata as a JSON-ready dict."""
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, data: dict[str, Any], *, origin: str = "<metadata>") -> TrialMeta:
        """Build metadata from a dict, rejecting unknown keys.

        Examples
        --------
        >>> TrialMeta.from_dict({"source": "sim", "fps": 100.0}).fps
        100.0
        """
        names = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(data) - names)
        if unknown:
            raise InputError(
                f"{origin}: expected trial metadata keys {sorted(names)}, found unknown {unknown}"
            )
        try:
            return cls(**data)
        except FieldError as exc:
            raise InputError(f"{origin}: field {exc.field!r}: {exc.problem}") from None

    def __post_init__(self) -> None:
        if self.source not in SOURCES:
            raise FieldError(
                "TrialMeta", "source", f"expected source in {sorted(SOURCES)}, found {self.source!r}"
            )
        if self.view is not None and self.view not in VIEWS:
            raise FieldError("TrialMeta", "view", f"expected view in {sorted(VIEWS)}, found {self.view!r}")
        for name in ("fps", "body_length_mm"):
            value = getattr(self, name)
            number = isinstance(value, int | float) and not isinstance(value, bool)
            if value is not None and not (number and math.isfinite(value) and value > 0):
                raise FieldError("TrialMeta", name, f"expected a positive finite number, found {value!r}")


@dataclass
class Trial:
    """A time series with unit-carrying columns and its metadata.

    Build one with :func:`make_trial`, which validates the columns.

    Examples
    --------
    >>> import pandas as pd
    >>> tr = make_trial(pd.DataFrame({"t_s": [0.0, 0.1], "x_mm": [0.0, 5.0]}), source="sim")
    >>> tr.duration_s
    0.1
    """

    data: pd.DataFrame
    meta: TrialMeta = field(default_factory=TrialMeta)

    @property
    def t_s(self) -> np.ndarray:
        """Sample times in seconds."""
        return self.data["t_s"].to_numpy(dtype=float)

    @property
    def duration_s(self) -> float:
        """Time from the first to the last sample, in seconds."""
        t = self.t_s
        return float(t[-1] - t[0]) if len(t) else 0.0

    def column(self, name: str) -> np.ndarray:
        """Return a numeric column as a float array, or raise a clear error."""
        if name not in self.data.columns:
            raise InputError(
                f"{self.origin}: expected column {name!r}, found columns {list(self.data.columns)}"
            )
        return self.data[name].to_numpy(dtype=float)

    @property
    def origin(self) -> str:
        """Where the trial came from, for error messages."""
        for item in self.meta.provenance:
            if "file" in item:
                return str(item["file"])
        return f"<{self.meta.source} trial>"


def make_trial(
    data: pd.DataFrame,
    *,
    origin: str = "<trial>",
    meta: TrialMeta | None = None,
    copy: bool = True,
    **meta_fields: Any,
) -> Trial:
    """Validate a DataFrame against the column contract and wrap it as a trial.

    Parameters
    ----------
    data : pandas.DataFrame
        Must hold a numeric, finite, strictly increasing ``t_s`` column.
    origin : str
        Where the data came from, used in error messages.
    meta : TrialMeta, optional
        Metadata; or give its fields as keywords (``source="video"``, ...).
    copy : bool
        Copy the DataFrame (default), so the caller's is never mutated; a reader
        that built the frame itself passes False to hand it over without a copy.

    Returns
    -------
    Trial
        The validated trial.

    Raises
    ------
    InputError
        If ``t_s`` is missing, non-numeric, non-finite or not increasing, or a
        documented numeric column holds text.

    Examples
    --------
    >>> import pandas as pd
    >>> make_trial(pd.DataFrame({"t_s": [0.0, 0.1]}), source="sim").meta.source
    'sim'
    """
    try:  # TrialMeta checks itself when built
        if meta is None:
            meta = TrialMeta(**meta_fields)
        elif meta_fields:
            meta = dataclasses.replace(meta, **meta_fields)
    except FieldError as exc:
        raise InputError(f"{origin}: field {exc.field!r}: {exc.problem}") from None
    frame = data.copy() if copy else data
    for name in frame.columns:
        if not isinstance(name, str) or not _NAME.match(name):
            raise InputError(
                f"{origin}: expected lower-case column names with units (e.g. 'x_mm'), found {name!r}"
            )
    if "t_s" not in frame.columns:
        raise InputError(f"{origin}: expected a 't_s' column, found columns {list(frame.columns)}")
    if len(frame) == 0:
        raise InputError(f"{origin}: expected at least one sample, found an empty table")
    for name in frame.columns:
        if name in COLUMNS and name not in TEXT_COLUMNS and not pd.api.types.is_float_dtype(frame[name]):
            frame[name] = _numeric(frame[name], name, origin)
    check_time(frame["t_s"].to_numpy(dtype=float), origin, column="t_s")
    return Trial(frame.reset_index(drop=True), meta)


def _numeric(values: pd.Series, name: str, origin: str) -> pd.Series:
    converted = pd.to_numeric(values, errors="coerce")
    bad = converted.isna() & values.notna()
    if bad.any():
        row = int(np.argmax(bad.to_numpy()))
        raise InputError(
            f"{origin}: expected numbers in column {name!r}, found {values.iloc[row]!r} at row {row + 1}"
        )
    return converted.astype(float) if name != "frame" else converted


def sidecar_path(path: str | Path) -> Path:
    """The metadata sidecar of a trial file: ``track.csv`` -> ``track.csv.meta.json``."""
    path = Path(path)
    return path.with_name(path.name + ".meta.json")


def write_trial(trial: Trial, path: str | Path) -> Path:
    """Write a trial as CSV (``.csv``) or Parquet (``.parquet``), atomically, with metadata.

    Examples
    --------
    >>> import pandas as pd, tempfile, pathlib
    >>> tr = make_trial(pd.DataFrame({"t_s": [0.0, 0.5]}), source="sim")
    >>> p = write_trial(tr, pathlib.Path(tempfile.mkdtemp()) / "t.csv")
    >>> read_trial(p).meta.source
    'sim'
    """
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix == ".csv":
        with atomic_path(path) as tmp:
            trial.data.to_csv(tmp, index=False, float_format="%.9g")
    elif suffix == ".parquet":
        pa, pq = _pyarrow(path)
        table = pa.Table.from_pandas(trial.data, preserve_index=False)
        schema_meta = dict(table.schema.metadata or {})
        schema_meta[b"trackkit"] = json.dumps(trial.meta.to_dict()).encode()
        table = table.replace_schema_metadata(schema_meta)
        with atomic_path(path) as tmp:
            pq.write_table(table, tmp)
    else:
        raise InputError(f"{path}: expected a .csv or .parquet file name, found {path.suffix!r}")
    write_json(sidecar_path(path), trial.meta.to_dict())
    return path


def read_trial(path: str | Path) -> Trial:
    """Read a trial written by :func:`write_trial` (or any CSV with a ``t_s`` column).

    The metadata comes from the sidecar (or the Parquet schema); without either
    the trial gets default metadata and its file as provenance.

    Raises
    ------
    InputError
        If the file is missing, empty, unreadable or fails the column contract.
    """
    path = Path(path)
    if not path.is_file():
        raise InputError(f"{path}: expected a trial file, found nothing there")
    suffix = path.suffix.lower()
    meta_dict: dict[str, Any] | None = None
    if suffix == ".parquet":
        pa, pq = _pyarrow(path)
        try:
            table = pq.read_table(path)
        except Exception as exc:  # pyarrow raises several types
            raise InputError(f"{path}: expected a Parquet file, found unreadable data ({exc})") from None
        raw = (table.schema.metadata or {}).get(b"trackkit")
        if raw:
            meta_dict = json.loads(raw)
        frame = table.to_pandas()
    else:
        frame = read_csv(path)
    side = sidecar_path(path)
    if side.is_file():
        try:
            meta_dict = json.loads(side.read_text(encoding="utf-8"))
        except json.JSONDecodeError as exc:
            raise InputError(f"{side}: expected JSON metadata, found invalid JSON ({exc.msg})") from None
    meta = TrialMeta.from_dict(meta_dict, origin=str(side)) if meta_dict else TrialMeta()
    if not any(item.get("file") == str(path) for item in meta.provenance):
        meta.provenance.insert(0, {"file": str(path), "tool": "read_trial"})
    return make_trial(frame, origin=str(path), meta=meta)


def read_csv(path: str | Path, **kwargs: Any) -> pd.DataFrame:
    """Read a CSV file with one-line errors for missing, empty or unreadable files.

    Extra keyword arguments go to :func:`pandas.read_csv`.
    """
    path = Path(path)
    if not path.is_file():
        raise InputError(f"{path}: expected a CSV file, found nothing there")
    try:
        frame = pd.read_csv(path, **kwargs)
    except pd.errors.EmptyDataError:
        raise InputError(f"{path}: expected a CSV table with a header row, found an empty file") from None
    except (pd.errors.ParserError, UnicodeDecodeError, ValueError) as exc:
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise InputError(f"{path}: expected a CSV table, found unparsable text ({first})") from None
    if len(frame) == 0:
        raise InputError(f"{path}: expected data rows after the header, found none")
    return frame


def require_columns(frame: pd.DataFrame, columns: list[str] | tuple[str, ...], origin: str) -> None:
    """Raise :class:`InputError` naming the missing columns, if any.

    Examples
    --------
    >>> import pandas as pd
    >>> require_columns(pd.DataFrame({"a": [1]}), ["a", "b"], "x.csv")
    Traceback (most recent call last):
    ...
    trackkit.errors.InputError: x.csv: expected columns ['a', 'b'], found ['a'] (missing ['b'])
    """
    missing = [c for c in columns if c not in frame.columns]
    if missing:
        raise InputError(
            f"{origin}: expected columns {list(columns)}, found {list(frame.columns)} (missing {missing})"
        )


def _pyarrow(path: Path):
    try:
        import pyarrow as pa
        import pyarrow.parquet as pq
    except ImportError:
        raise InputError(
            f"{path}: Parquet needs pyarrow, found it not installed (pip install pyarrow)"
        ) from None
    return pa, pq


__all__ = [
    "COLUMNS",
    "TEXT_COLUMNS",
    "Trial",
    "TrialMeta",
    "check_time",
    "make_trial",
    "read_csv",
    "read_trial",
    "require_columns",
    "sidecar_path",
    "where",
    "write_trial",
]
