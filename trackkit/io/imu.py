"""Read an IMU recording from any CSV-like file into physical units, in the sensor frame.

Two kinds of file are read:

* **The robot's own 14-field log** (recognised by its header): read with
  :func:`trackkit.io.telemetry.read_telemetry`; counts are scaled by
  ``robot.imu`` and the phase column marks the idle samples. The sensor-to-body
  axes are those of ``robot.imu`` (body x = ``accel_pitch_x``, z =
  ``accel_pitch_z``, y = z × x).
* **Any other table** (CSV, ``;``- or tab-separated), described by a
  :class:`ImuProfile`: a small TOML file (bundled: ``repoimu``, see
  ``trackkit/data/imu/``) or options. A profile says

  - ``sep``, ``decimal`` (``"."``, ``","`` or ``"auto"``: a comma between
    digits in a file that is not comma-separated), ``header_rows`` (several
    header rows are joined per column, an empty cell of a row taking the last
    non-empty cell to its left, as in ``IMU Acceleration;;`` over ``X;Y;Z``);
  - ``columns``: channel -> column name (or a 0-based index); channels ``t``,
    ``ax``, ``ay``, ``az``, ``gx``, ``gy``, ``gz`` and, for a truth
    orientation, ``qw``, ``qx``, ``qy``, ``qz`` (a quaternion, scalar first) or
    ``ref_deg`` (an angle);
  - ``units``: per channel or per group (``t``, ``accel``, ``gyro``): time
    ``s`` or ``ms``; accelerometer ``g``, ``m/s2`` or ``counts:LSB_PER_G``;
    gyro ``deg/s``, ``rad/s`` or ``counts:LSB_PER_DPS``;
  - ``axes``: the body axes as signed sensor axes (see
    :func:`trackkit.analysis.attitude.parse_axes`).

Values are read as floats and only scaled: a file at any full scale stays as it
is (no int16 conversion). Times must be finite and strictly increasing.

Examples
--------
>>> import pathlib, tempfile
>>> p = pathlib.Path(tempfile.mkdtemp()) / "imu.csv"
>>> _ = p.write_text("time;AccX;AccY;AccZ;GyrX;GyrY;GyrZ\\n0,0;0;0;9,80665;0;0;0\\n0,01;0;0;9,80665;0;0;0\\n")
>>> prof = profile_from_options(sep=";", mapping="t=time,ax=AccX,ay=AccY,az=AccZ,gx=GyrX,gy=GyrY,gz=GyrZ",
...                             units="accel=m/s2,gyro=rad/s")
>>> rec = read_imu(p, profile=prof)
>>> rec.t_s.tolist(), rec.accel_g[0].tolist()
([0.0, 0.01], [0.0, 0.0, 1.0])
"""

from __future__ import annotations

import math
import re
import warnings
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from trackkit.bundled import bundled_path
from trackkit.config import Robot, load_robot, nose_up_rate_axis
from trackkit.constants import G_M_S2
from trackkit.control import RAW_FIELDS, is_idle
from trackkit.errors import FieldError, InputError
from trackkit.ranges import check_fields
from trackkit.schema import build, read_toml
from trackkit.timeaxis import check_time

#: Where the bundled profiles live (``<name>.toml``).
PROFILE_DIR = bundled_path("data", "imu")
#: The IMU channels every generic file must map.
CHANNELS = ("t", "ax", "ay", "az", "gx", "gy", "gz")
#: Optional truth channels: a quaternion (scalar first) or an angle.
REFERENCE_CHANNELS = ("qw", "qx", "qy", "qz", "ref_deg")
_GROUP = {"t": "t", **{c: "accel" for c in ("ax", "ay", "az")}, **{c: "gyro" for c in ("gx", "gy", "gz")}}
_DEFAULT_UNITS = {"t": "s", "accel": "g", "gyro": "deg/s", "ref_deg": "deg"}


@dataclass(frozen=True)
class ImuProfile:
    """How to read a generic IMU table (see the module docstring).

    Examples
    --------
    >>> load_profile("repoimu").axes
    'y,z,x'
    """

    name: str = "custom"
    description: str = ""
    sep: str = ","
    decimal: str = "auto"
    header_rows: int = 1
    columns: dict[str, str] = field(default_factory=dict)
    units: dict[str, str] = field(default_factory=dict)
    axes: str | None = None

    def __post_init__(self) -> None:
        check_fields(self, "ImuProfile")
        if self.decimal not in (".", ",", "auto"):
            raise FieldError(
                "ImuProfile", "decimal", f"expected decimal '.', ',' or 'auto', found {self.decimal!r}"
            )
        if self.header_rows < 0:
            raise FieldError(
                "ImuProfile", "header_rows", f"expected header_rows >= 0, found {self.header_rows}"
            )
        unknown = sorted(set(self.columns) - set(CHANNELS) - set(REFERENCE_CHANNELS))
        if unknown:
            raise FieldError(
                "ImuProfile",
                "columns",
                f"expected columns for {list(CHANNELS + REFERENCE_CHANNELS)}, found unknown {unknown}",
            )
        quat = [c for c in ("qw", "qx", "qy", "qz") if c in self.columns]
        if quat and len(quat) != 4:
            raise FieldError(
                "ImuProfile",
                "columns",
                f"expected all of qw, qx, qy, qz for a reference quaternion, found only {quat}",
            )
        for key, unit in self.units.items():
            try:
                unit_scale(key, unit)
            except InputError as exc:
                raise FieldError("ImuProfile", "units", str(exc)) from None


@dataclass(frozen=True)
class ImuRecording:
    """An IMU recording in physical units, sensor frame.

    Attributes
    ----------
    t_s : array (N,)
        Time since the first sample.
    accel_g, gyro_deg_s : array (N, 3)
        Specific force in g and angular rate in °/s, sensor x, y, z.
    reference_quat_wxyz : array (N, 4) or None
        Truth orientation, scalar first.
    reference_deg : array (N,) or None
        Truth angle.
    idle : bool array (N,) or None
        Samples where the gyro bias may adapt (the robot log's idle phase).
    origin : str
        The file.
    kind : str
        ``"telemetry"`` (the robot's log) or ``"table"``.
    axes : str or None
        The body axes the file's profile (or robot) proposes.
    profile : str
        Profile name (``"robot"`` for the robot's log).
    columns, units : dict
        The column map and units used.
    """

    t_s: np.ndarray
    accel_g: np.ndarray
    gyro_deg_s: np.ndarray
    origin: str
    kind: str
    profile: str
    axes: str | None = None
    reference_quat_wxyz: np.ndarray | None = None
    reference_deg: np.ndarray | None = None
    idle: np.ndarray | None = None
    columns: dict[str, str] = field(default_factory=dict)
    units: dict[str, str] = field(default_factory=dict)

    @property
    def samples(self) -> int:
        """Number of samples."""
        return int(len(self.t_s))


# ----------------------------------------------------------------------------- profiles
def bundled_profiles() -> list[str]:
    """Names of the bundled profiles.

    Examples
    --------
    >>> "repoimu" in bundled_profiles()
    True
    """
    return sorted(p.stem for p in PROFILE_DIR.glob("*.toml"))


def load_profile(name_or_path: str | Path) -> ImuProfile:
    """A bundled profile by name, or a profile TOML file."""
    text = str(name_or_path)
    path = PROFILE_DIR / f"{text}.toml" if (PROFILE_DIR / f"{text}.toml").is_file() else Path(text)
    if not path.is_file():
        raise InputError(
            f"expected a bundled IMU profile {bundled_profiles()} or a TOML file, found {text!r}",
            param="profile",
        )
    data = read_toml(path)
    data.setdefault("name", path.stem)
    return build(ImuProfile, data, origin=str(path))


def parse_pairs(text: str | None, param: str) -> dict[str, str]:
    """``"a=X,b=Y"`` -> ``{"a": "X", "b": "Y"}`` (names may hold spaces, not commas).

    ``param`` is the parameter the text came from, for the error message.

    Examples
    --------
    >>> parse_pairs("t=Time (s), ax=AccX", "mapping")
    {'t': 'Time (s)', 'ax': 'AccX'}
    """
    out: dict[str, str] = {}
    for item in (text or "").split(","):
        if not item.strip():
            continue
        key, sep, value = item.partition("=")
        if not sep or not key.strip() or not value.strip():
            raise InputError(
                f"expected KEY=VALUE pairs separated by commas, found {item.strip()!r}", param=param
            )
        out[key.strip()] = value.strip()
    return out


def profile_from_options(
    base: ImuProfile | None = None,
    *,
    mapping: str | None = None,
    units: str | None = None,
    sep: str | None = None,
    decimal: str | None = None,
    header_rows: int | None = None,
) -> ImuProfile:
    """A profile from ``base`` (default: an empty one) with command-line overrides on top."""
    prof = base if base is not None else ImuProfile()
    changes: dict[str, Any] = {}
    if mapping:
        changes["columns"] = {**prof.columns, **parse_pairs(mapping, "mapping")}
    if units:
        changes["units"] = {**prof.units, **parse_pairs(units, "units")}
    if sep is not None:
        changes["sep"] = "\t" if sep in ("tab", "\\t") else sep
    if decimal is not None:
        changes["decimal"] = decimal
    if header_rows is not None:
        changes["header_rows"] = header_rows
    try:
        return replace(prof, **changes)
    except FieldError as exc:
        raise InputError(f"IMU profile {prof.name!r}: {exc.problem}") from None


def unit_scale(channel: str, unit: str) -> float:
    """Factor from ``unit`` to the reader's unit of ``channel`` (s, g, °/s, deg).

    Examples
    --------
    >>> unit_scale("accel", "m/s2"), unit_scale("gx", "counts:131")
    (0.10197162129779283, 0.007633587786259542)
    """
    group = _GROUP.get(channel, channel)
    u = unit.strip().lower().replace("²", "2").replace(" ", "")
    if u.startswith("counts:"):
        try:
            lsb = float(u.split(":", 1)[1])
        except ValueError:
            lsb = float("nan")
        if group in ("accel", "gyro") and math.isfinite(lsb) and lsb > 0:
            return 1.0 / lsb
        raise InputError(f"units of {channel}: expected counts:LSB with a positive LSB, found {unit!r}")
    table = {
        "t": {"s": 1.0, "ms": 1e-3, "us": 1e-6},
        "accel": {"g": 1.0, "m/s2": 1.0 / G_M_S2, "m/s^2": 1.0 / G_M_S2},
        "gyro": {"deg/s": 1.0, "dps": 1.0, "rad/s": 180.0 / math.pi},
        "ref_deg": {"deg": 1.0, "rad": 180.0 / math.pi},
    }
    if group not in table:
        raise InputError(f"expected a channel or t/accel/gyro/ref_deg, found {channel!r}", param="units")
    if u not in table[group]:
        raise InputError(f"units of {channel}: expected one of {sorted(table[group])}, found {unit!r}")
    return table[group][u]


# ----------------------------------------------------------------------------- reading
def is_robot_log(path: str | Path) -> bool:
    """Whether a file's first line is the robot's 14-field header.

    Examples
    --------
    >>> from trackkit.bundled import bundled_path
    >>> is_robot_log(bundled_path("datasets", "telemetry", "pitchup_30.csv"))
    True
    """
    try:
        with open(path, encoding="utf-8-sig", errors="replace") as handle:
            first = handle.readline()
    except OSError:
        return False
    cells = tuple(c.strip() for c in first.strip().split(","))
    if not set(RAW_FIELDS) <= set(cells):  # not even the IMU columns: the telemetry reader is not needed
        return False
    from trackkit.io.telemetry import FIELDS  # (imports pandas)

    return cells == FIELDS


def read_imu(
    path: str | Path, *, profile: ImuProfile | None = None, robot: Robot | None = None
) -> ImuRecording:
    """Read an IMU recording (the robot's log, or a table described by ``profile``).

    Parameters
    ----------
    path : path-like
        The file.
    profile : ImuProfile, optional
        Columns, units, axes of a generic table (ignored for the robot's log
        unless it maps columns).
    robot : Robot, optional
        Scaling and axes of the robot's log (default: the bundled robot).

    Raises
    ------
    InputError
        Missing file, unmapped or missing columns, non-numeric values,
        non-increasing time.
    """
    path = Path(path)
    if not path.is_file():
        raise InputError(f"{path}: expected an IMU recording file, found nothing there")
    if is_robot_log(path) and (profile is None or not profile.columns):
        return _robot_log(path, robot if robot is not None else load_robot())
    if profile is None or not profile.columns:
        raise InputError(
            "expected the robot's 14-field log or a column map (a profile with columns), found neither",
            param="profile",
            where=str(path),
        )
    return _table(path, profile)


def robot_axes(robot: Robot) -> str:
    """The body axes of ``robot.imu``: x = ``accel_pitch_x``, z = ``accel_pitch_z``, y = z × x.

    Examples
    --------
    >>> robot_axes(load_robot())
    'x,y,z'
    """
    x, z = robot.imu.accel_pitch_x, robot.imu.accel_pitch_z
    rate = nose_up_rate_axis(x, z)  # "-gy": nose-up is minus the rate about +y
    y = ("" if rate[0] == "-" else "-") + rate[-1]
    return ",".join([("-" if x[0] == "-" else "") + x[-1], y, ("-" if z[0] == "-" else "") + z[-1]])


def _robot_log(path: Path, robot: Robot) -> ImuRecording:
    from trackkit.io.telemetry import read_telemetry  # (imports pandas)

    trial = read_telemetry(path, robot)
    accel = np.column_stack([trial.column(f"a{c}_g") for c in "xyz"])
    gyro = np.column_stack([trial.column(f"g{c}_deg_s") for c in "xyz"])
    idle = np.array([is_idle(p) for p in trial.data["phase"].astype(str)], dtype=bool)
    axes = robot_axes(robot)
    lsb = robot.imu
    return ImuRecording(
        t_s=trial.t_s,
        accel_g=accel,
        gyro_deg_s=gyro,
        origin=str(path),
        kind="telemetry",
        profile="robot",
        axes=axes,
        idle=idle,
        columns={c: c for c in ("t_ms", "ax", "ay", "az", "gx", "gy", "gz")},
        units={
            "t": "ms",
            "accel": f"counts:{lsb.accel_lsb_per_g:g}",
            "gyro": f"counts:{lsb.gyro_lsb_per_deg_s:g}",
        },
    )


def header_names(lines: list[list[str]]) -> list[str]:
    """Join several header rows into one name per column (empty cells inherit from the left).

    Examples
    --------
    >>> header_names([["Time (s)", "IMU Acceleration", "", ""], ["", "X", "Y", "Z"]])
    ['Time (s)', 'IMU Acceleration X', 'IMU Acceleration Y', 'IMU Acceleration Z']
    """
    width = max((len(r) for r in lines), default=0)
    names = [""] * width
    for r, row in enumerate(lines):
        last = ""
        for j in range(width):
            cell = row[j].strip() if j < len(row) else ""
            if r < len(lines) - 1:  # upper rows span the empty cells to their right
                cell = cell or last
                last = cell
            names[j] = f"{names[j]} {cell}".strip()
    return names


def _numbers_fast(
    path: Path, sep: str, decimal: str, header_rows: int, use: list[int]
) -> dict[int, np.ndarray] | None:
    """The used columns of a clean numeric table (file column -> values), or None to read it checked.

    ``numpy.loadtxt`` parses a table of plain numbers as fast as ``pandas.read_csv`` and does
    not need pandas, which costs a command ~0.2 s to import. Anything else -- a decimal comma,
    a cell that is not a number, a short row, no rows, a non-finite value -- returns None, and
    :func:`_numbers_checked` reads the file again and says what is wrong where.
    """
    if decimal != ".":
        return None
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # "input contains no data": handled below
            table = np.loadtxt(
                path, dtype=float, delimiter=sep, comments=None, skiprows=header_rows, usecols=use,
                ndmin=2, encoding="utf-8-sig",
            )  # fmt: skip
    except (ValueError, UnicodeDecodeError):
        return None
    if len(table) == 0 or not np.isfinite(table).all():
        return None
    return {col: table[:, k] for k, col in enumerate(use)}


def _numbers_checked(
    path: Path,
    sep: str,
    decimal: str,
    header_rows: int,
    use: list[int],
    index: dict[str, int],
    columns: dict[str, str],
) -> dict[int, np.ndarray]:
    """The used columns read with pandas (decimal commas), naming the first cell that is no number."""
    import pandas as pd

    origin = str(path)
    options = dict(
        sep=sep, header=None, skiprows=header_rows, usecols=use, decimal=decimal,
        encoding="utf-8-sig", skip_blank_lines=True, engine="c",
    )  # fmt: skip
    try:
        try:  # all numbers: parsed straight to float (fast)
            frame = pd.read_csv(path, dtype=float, **options)
        except ValueError:  # some cell is not a number: read as text to say which
            frame = pd.read_csv(path, low_memory=False, **options)
    except (pd.errors.ParserError, ValueError, UnicodeDecodeError) as exc:
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise InputError(
            f"{origin}: expected a {sep!r}-separated table, found unparsable text ({first})"
        ) from None
    if len(frame) == 0:
        raise InputError(f"{origin}: expected data rows after the header, found none")
    values: dict[int, np.ndarray] = {}  # file column -> its numbers (one contiguous array each)
    for col in frame.columns:
        series = frame[col]
        v = (
            series.to_numpy(dtype=float)
            if series.dtype.kind in "fi"
            else pd.to_numeric(series, errors="coerce").to_numpy(float)
        )
        bad = ~np.isfinite(v)
        if bad.any():
            row = int(np.argmax(bad))
            ch = next(c for c, j in index.items() if j == col)
            cell = series.iloc[row]
            found = repr(cell) if isinstance(cell, str) else "nothing or NaN" if np.isnan(v[row]) else v[row]
            raise InputError(
                f"{origin}: expected numbers in column {columns[ch]!r} ({ch}), "
                f"found {found} at data row {row + 1}"
            )
        values[col] = v
    return values


def _table(path: Path, prof: ImuProfile) -> ImuRecording:
    origin = str(path)
    sep = prof.sep
    with open(path, encoding="utf-8-sig", errors="replace") as handle:
        head = [handle.readline() for _ in range(prof.header_rows + 5)]
    header = [line.rstrip("\r\n").split(sep) for line in head[: prof.header_rows]]
    names = header_names(header) if header else []
    sample = "".join(head[prof.header_rows :])
    if not sample.strip():
        raise InputError(f"{origin}: expected data rows after {prof.header_rows} header row(s), found none")
    decimal = prof.decimal
    if decimal == "auto":
        decimal = "," if sep != "," and re.search(r"\d,\d", sample) else "."
    wanted = {ch: col for ch, col in prof.columns.items()}
    missing = [c for c in CHANNELS if c not in wanted]
    if missing:
        raise InputError(f"{origin}: expected a column map for {list(CHANNELS)}, found none for {missing}")
    index: dict[str, int] = {}
    lowered = [n.lower() for n in names]
    for ch, col in wanted.items():
        if col.lower() in lowered:
            index[ch] = lowered.index(col.lower())
        elif col.isdigit():
            index[ch] = int(col)
        else:
            raise InputError(f"{origin}: expected a column {col!r} for {ch}, found columns {names}")
    use = sorted(set(index.values()))
    values = _numbers_fast(path, sep, decimal, prof.header_rows, use)
    if values is None:
        values = _numbers_checked(path, sep, decimal, prof.header_rows, use, index, prof.columns)
    rows = len(values[use[0]])

    def block(channels: tuple[str, ...]) -> np.ndarray:
        """The channels' columns in the reader's units, as one (N, k) array."""
        out = np.empty((rows, len(channels)), order="F")  # column-contiguous, as it is used
        for k, c in enumerate(channels):
            group = _GROUP.get(c, c)
            unit = prof.units.get(c, prof.units.get(group, _DEFAULT_UNITS.get(group, "")))
            np.multiply(values[index[c]], unit_scale(c, unit) if unit else 1.0, out=out[:, k])
        return out

    t = block(("t",))[:, 0]
    check_time(t, origin, column=prof.columns["t"])
    quat = block(("qw", "qx", "qy", "qz")) if all(c in index for c in ("qw", "qx", "qy", "qz")) else None
    ref = block(("ref_deg",))[:, 0] if "ref_deg" in index else None
    accel, gyro = block(("ax", "ay", "az")), block(("gx", "gy", "gz"))
    used_units = {g: prof.units.get(g, _DEFAULT_UNITS[g]) for g in ("t", "accel", "gyro")}
    used_units.update({k: v for k, v in prof.units.items() if k in CHANNELS})
    return ImuRecording(
        t_s=t - t[0],
        accel_g=accel,
        gyro_deg_s=gyro,
        origin=origin,
        kind="table",
        profile=prof.name,
        axes=prof.axes,
        reference_quat_wxyz=quat,
        reference_deg=ref,
        columns=dict(prof.columns),
        units=used_units,
    )


__all__ = [
    "CHANNELS",
    "REFERENCE_CHANNELS",
    "ImuProfile",
    "ImuRecording",
    "bundled_profiles",
    "header_names",
    "is_robot_log",
    "load_profile",
    "parse_pairs",
    "profile_from_options",
    "read_imu",
    "robot_axes",
    "unit_scale",
]
