"""Attitude from any IMU recording: the firmware's complementary filter, its gates, and a truth check.

:func:`attitude` maps a recording (:class:`trackkit.io.imu.ImuRecording`, sensor
frame, g and °/s) to the body frame and runs the filter of
:mod:`trackkit.control` on it (:func:`~trackkit.control.run_filter`, the same
cores the firmware, the simulator and ``replay`` run). Definitions (also in the
result's ``definitions`` block, :data:`DEFINITIONS`):

* **Body axes** (``axes``): three signed sensor axes giving body x (forward),
  y (left) and z (up), e.g. ``"y,z,x"`` (body x = sensor y, ...) or
  ``"-y,x,z"``. The map must be a rotation (right-handed, det = +1): a
  left-handed map is an error, as it would flip one sign of the filter's
  inputs. ``auto`` proposes a map (:func:`propose_axes`): body z is the signed
  sensor axis nearest the specific force over a static start (gravity reaction,
  up); body y is the remaining axis (of the two, with + sign) whose rate best
  agrees with the accelerometer pitch it implies (correlation of the
  gyro-integrated and the accelerometer pitch, both detrended); x = y × z.
  Which end is forward cannot be observed: (x, y) -> (-x, -y) fits equally.
* ``pitch_rate_deg_s`` = −(body-y rate): nose-up positive (a nose-up pitch is
  a negative rotation about the left-pointing y).
* ``accel_pitch_deg`` = ``atan2(f_x, f_z)`` of the body specific force;
  ``f_norm_g`` = ``|f|`` in g.
* ``pitch_deg``: the complementary filter (``trackkit.control``), started at
  the first sample's accelerometer pitch: ``pred = pitch + (rate - bias)·dt``,
  ``pitch = α·pred + (1-α)·accel_pitch`` with ``α = τ/(τ+dt)`` where the
  accelerometer is used, else ``pred``.
* ``norm_gate_ok``: ``| |f| - 1 | <= accel_gate_g``; ``accel_used``: both gates
  (norm and, when set, tilt) passed and the accelerometer term entered.
* ``gyro_bias_deg_s``: adapts only over idle samples (the robot log's idle
  phase, or the first ``idle_s`` seconds), else stays at its start value 0.
* **Reference** (``ref_pitch_deg``): from a truth quaternion ``q_k`` (W, X, Y,
  Z): its rotation vector ``r_k`` (axis × angle), projected on the principal
  axis ``n`` of the centred ``r_k`` (first right-singular vector):
  ``ref = (r_k · n)`` in degrees, its sign chosen so it correlates positively
  with the integrated ``pitch_rate_deg_s``. From an angle column: that angle,
  sign matched the same way.
* ``rmse_deg``: ``sqrt(mean((d - mean(d))²))`` with ``d = pitch - ref`` over
  ``t_s >= skip_s`` (a constant offset removed: truth and sensor frames differ
  by a fixed rotation); ``rmse_samples`` counts them.

Examples
--------
A body pitching as 20 sin(2π·0.5 t), with the exact mean rate over each step:

>>> import numpy as np
>>> from trackkit.io.imu import ImuRecording
>>> t = np.arange(0, 4, 0.01); th = np.radians(20 * np.sin(np.pi * t))
>>> acc = np.column_stack([np.sin(th), 0 * t, np.cos(th)])
>>> rate = np.r_[0, np.diff(np.degrees(th)) / 0.01]
>>> gyro = np.column_stack([0 * t, -rate, 0 * t])
>>> rec = ImuRecording(t, acc, gyro, origin="<sine>", kind="table", profile="custom", axes="x,y,z")
>>> res = attitude(rec)
>>> bool(np.abs(res.trace["pitch_deg"] - np.degrees(th)).max() < 1e-9)
True
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from trackkit.control import FilterConfig, ImuMap, run_filter
from trackkit.errors import InputError
from trackkit.io.imu import ImuRecording
from trackkit.results import Result, omit_none

if TYPE_CHECKING:
    import pandas as pd

#: Body-frame float inputs: accelerometer in g and gyro in °/s, nose-up = -gy.
BODY_IMU = ImuMap(1.0, 1.0, rate_index=4, rate_sign=-1, x_index=0, x_sign=1, z_index=2, z_sign=1)
#: A step longer than this many median intervals is a gap (as in the telemetry quality report).
GAP_FACTOR = 2.5
#: Warn when the accelerometer is rejected on more than this fraction of samples.
REJECT_WARN_FRAC = 0.5
#: Warn when the median |f| is this far from 1 g (wrong accelerometer units?).
NORM_WARN_G = 0.2

DEFINITIONS: dict[str, str] = {
    "axes": "body x (forward), y (left), z (up) as signed sensor axes; must be right-handed (det +1)",
    "pitch_rate_deg_s": "-(body y rate), deg/s: nose-up positive",
    "accel_pitch_deg": "atan2(f_x, f_z) of the body specific force, deg",
    "f_norm_g": "|f| of the accelerometer, g",
    "pitch_deg": (
        "complementary filter of trackkit.control: pred = pitch + (rate - bias) dt; "
        "pitch = a pred + (1 - a) accel_pitch with a = tau / (tau + dt) where the accelerometer is used, "
        "else pred; starts at the first accel_pitch"
    ),
    "norm_gate_ok": "| |f| - 1 g | <= accel_gate_g",
    "accel_used": "the accelerometer term entered (norm gate and, when set, tilt gate passed)",
    "gyro_bias_deg_s": "gyro bias, adapting only over idle samples (robot log idle phase or t_s < idle_s)",
    "ref_pitch_deg": (
        "truth quaternion -> rotation vector r_k; ref = r_k . n (deg) with n the principal axis of the "
        "centred r_k; or the reference angle column; sign so it correlates positively with the integrated "
        "pitch_rate_deg_s"
    ),
    "rmse_deg": "RMS of (pitch_deg - ref_pitch_deg) minus its mean, over t_s >= skip_s",
}


@dataclass(frozen=True, kw_only=True)
class AttitudeSummary(Result):
    """The JSON of ``trackkit attitude`` for one recording (definitions :data:`DEFINITIONS`).

    ``axes_auto`` is there with ``axes="auto"``; ``rmse_deg``, ``rmse_samples``,
    ``skip_s``, ``offset_deg`` and ``reference`` with a reference.
    """

    definitions = DEFINITIONS

    file: str
    samples: int
    duration_s: float
    rate_hz: float
    gaps: int
    axes: str
    axes_source: str | None
    axes_agreement: float
    profile: str | None
    units: Any
    filter: dict[str, Any]
    accel_rejected: int
    accel_rejected_frac: float
    f_norm_median_g: float
    pitch_deg_min: float
    pitch_deg_max: float
    axes_auto: dict[str, Any] | None = omit_none()
    rmse_deg: float | None = omit_none()
    rmse_samples: int | None = omit_none()
    skip_s: float | None = omit_none()
    offset_deg: float | None = omit_none()
    reference: dict[str, Any] | None = omit_none()
    warnings: tuple[str, ...] = ()


@dataclass(frozen=True)
class AttitudeResult:
    """What :func:`attitude` returns: the ``summary`` (JSON keys) and the per-sample ``columns``.

    ``trace`` is the same columns as a DataFrame, built on first use (a ``--json`` run needs
    no pandas, which costs ~0.2 s to import).
    """

    summary: AttitudeSummary
    columns: dict[str, np.ndarray]

    @functools.cached_property
    def trace(self) -> pd.DataFrame:
        """The per-sample columns (:data:`DEFINITIONS`) as a DataFrame."""
        import pandas as pd

        return pd.DataFrame(self.columns)


# ----------------------------------------------------------------------------- axes
def parse_axes(text: str) -> np.ndarray:
    """Signed sensor axes of body x, y, z -> the 3×3 matrix ``M`` with ``body = M @ sensor``.

    Raises
    ------
    InputError
        Not three signed axes, an axis used twice, or a left-handed map.

    Examples
    --------
    >>> parse_axes("y,z,x").astype(int).tolist()
    [[0, 1, 0], [0, 0, 1], [1, 0, 0]]
    >>> parse_axes("y,x,z")  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    trackkit.errors.InputError: axes: expected a right-handed ... found 'y,x,z', a left-handed one ...
    """
    parts = [p.strip().lower() for p in str(text).split(",")]
    m = np.zeros((3, 3))
    for row, part in enumerate(parts if len(parts) == 3 else []):
        sign = -1.0 if part.startswith("-") else 1.0
        name = part.lstrip("+-")
        if name not in ("x", "y", "z"):
            break
        m[row, "xyz".index(name)] = sign
    else:
        if len(parts) == 3 and (np.abs(m).sum(axis=0) == 1).all():
            det = round(float(np.linalg.det(m)))
            if det != 1:
                fix = ",".join(
                    [("" if parts[0].startswith("-") else "-") + parts[0].lstrip("+-"), *parts[1:]]
                )
                raise InputError(
                    f"expected a right-handed sensor->body map (det +1), found {text!r}, a left-handed "
                    f"one (det -1); negate one axis, e.g. {fix!r}",
                    param="axes",
                )
            return m
    raise InputError(
        "expected three different signed sensor axes for body x, y, z (e.g. 'y,z,x' or '-y,x,z'), "
        f"or 'auto', found {text!r}",
        param="axes",
    )


def axes_text(m: np.ndarray) -> str:
    """Inverse of :func:`parse_axes`.

    Examples
    --------
    >>> axes_text(parse_axes("-y,x,z"))
    '-y,x,z'
    """
    out = []
    for row in np.asarray(m):
        j = int(np.argmax(np.abs(row)))
        out.append(("-" if row[j] < 0 else "") + "xyz"[j])
    return ",".join(out)


def body_inputs(rec: ImuRecording, m: np.ndarray) -> np.ndarray:
    """(N, 6) body-frame accelerometer (g) and gyro (°/s): the filter's float input.

    ``m`` is a signed permutation, so each body channel is one sensor channel
    with its sign (no matrix product over the samples).
    """
    out = np.empty((rec.samples, 6), order="F")  # column-contiguous: the filter reads it by channel
    for row in range(3):
        j = int(np.argmax(np.abs(m[row])))
        sign = float(m[row, j])
        np.multiply(rec.accel_g[:, j], sign, out=out[:, row])
        np.multiply(rec.gyro_deg_s[:, j], sign, out=out[:, 3 + row])
    return out


def _dot(a: np.ndarray, b: np.ndarray) -> float:
    """``a · b`` of two 1-D arrays without BLAS.

    ``a @ b`` (and ``np.dot``, ``np.vdot``) on long vectors go through the threaded BLAS,
    whose threads spin for tens of ms per call on a loaded machine; ``einsum`` sums in
    NumPy's own loop (0.2 ms for 720k samples).

    Examples
    --------
    >>> _dot(np.array([1.0, 2.0]), np.array([3.0, 4.0]))
    11.0
    """
    return float(np.einsum("i,i->", a, b))


def _detrended_corr(a: np.ndarray, b: np.ndarray, t: np.ndarray) -> float:
    """Pearson correlation of ``a`` and ``b`` after removing a straight line in ``t`` from each.

    Dot products are :func:`_dot`.
    """
    if len(t) < 3:
        return 0.0
    tc = t - t.mean()
    tt = _dot(tc, tc)
    if tt <= 0:
        return 0.0
    ra = a - a.mean()
    ra -= tc * (_dot(tc, ra) / tt)
    rb = b - b.mean()
    rb -= tc * (_dot(tc, rb) / tt)
    den = math.sqrt(_dot(ra, ra) * _dot(rb, rb))
    return _dot(ra, rb) / den if den > 0 else 0.0


def pitch_agreement(t_s: np.ndarray, rate_deg_s: np.ndarray, accel_pitch_deg: np.ndarray) -> float:
    """Correlation of the gyro-integrated and the accelerometer pitch (both detrended).

    Near +1 when the axes are right (the rate is the derivative of the tilt);
    near 0 when the body does not pitch; negative for a sign error.
    """
    dt = np.empty_like(t_s)
    dt[0] = 0.0
    np.subtract(t_s[1:], t_s[:-1], out=dt[1:])
    acc = np.asarray(accel_pitch_deg, dtype=float)
    if len(acc) > 1 and np.abs(np.diff(acc)).max() >= 180.0:  # unwrap only changes such jumps
        acc = np.unwrap(acc, period=360.0)
    return _detrended_corr(np.cumsum(rate_deg_s * dt), acc, t_s)


def gyro_accel_agreement(rec: ImuRecording, m: np.ndarray) -> float:
    """:func:`pitch_agreement` of a recording under the axis map ``m``."""
    body = body_inputs(rec, m)
    acc = np.degrees(np.arctan2(body[:, 0], body[:, 2]))
    return pitch_agreement(rec.t_s, -body[:, 4], acc)


def static_start(rec: ImuRecording, window_s: float = 0.5) -> np.ndarray:
    """Boolean mask of the first ``window_s`` seconds (at least 5 samples)."""
    mask = rec.t_s <= rec.t_s[0] + window_s
    mask[: min(5, len(mask))] = True
    return mask


def propose_axes(rec: ImuRecording, *, window_s: float = 0.5) -> dict[str, Any]:
    """Propose a sensor->body map from a static start and gyro–accelerometer agreement.

    Returns
    -------
    dict
        ``axes``, ``gravity_axis`` (signed sensor axis along +z), ``gravity_cos``
        (cosine between it and the mean specific force), ``static_gyro_deg_s``
        (mean rate norm over the start), ``agreement`` per candidate, and
        ``warnings``.
    """
    warn: list[str] = []
    start = static_start(rec, window_s)
    f = rec.accel_g[start].mean(axis=0)
    rate = float(np.linalg.norm(rec.gyro_deg_s[start], axis=1).mean())
    k = int(np.argmax(np.abs(f)))
    norm = float(np.linalg.norm(f))
    cos = abs(float(f[k])) / norm if norm > 0 else 0.0
    sign_z = 1.0 if f[k] > 0 else -1.0
    if rate > 5.0:
        warn.append(f"axes auto: the start is not static (mean rate {rate:.1f} deg/s over {window_s:g} s)")
    if cos < math.cos(math.radians(30.0)):
        warn.append(
            f"axes auto: gravity is {math.degrees(math.acos(min(cos, 1.0))):.0f} deg off any sensor axis"
        )
    others = [j for j in range(3) if j != k]
    scores: dict[str, float] = {}
    best, best_score = None, -2.0
    for j in others:
        ey, ez = np.zeros(3), np.zeros(3)
        ey[j], ez[k] = 1.0, sign_z
        ex = np.cross(ey, ez)
        m = np.vstack([ex, ey, ez])
        score = gyro_accel_agreement(rec, m)
        scores[axes_text(m)] = round(score, 4)
        if score > best_score:
            best, best_score = m, score
    if best_score < 0.5:
        warn.append(
            f"axes auto: no clear pitch motion to tell body x from y (best agreement {best_score:.2f}); "
            "check the proposed map"
        )
    assert best is not None  # two candidates, each scored in [-1, 1]
    return {
        "axes": axes_text(best),
        "gravity_axis": ("-" if sign_z < 0 else "+") + "xyz"[k],
        "gravity_cos": round(cos, 4),
        "static_gyro_deg_s": round(rate, 3),
        "agreement": scores,
        "ambiguity": "(x, y) -> (-x, -y) fits equally: which end is forward is not observable",
        "warnings": warn,
    }


# ----------------------------------------------------------------------------- reference
def reference_angle(
    rec: ImuRecording, pitch_rate_deg_s: np.ndarray
) -> tuple[np.ndarray | None, dict[str, Any]]:
    """The truth angle of a recording (see the module docstring), or None without one."""
    if rec.reference_quat_wxyz is not None:
        q = rec.reference_quat_wxyz
        norms = quaternion_norms(q)
        if not (norms > 0.5).all():
            row = int(np.argmax(~(norms > 0.5)))
            raise InputError(
                f"{rec.origin}: expected unit reference quaternions, "
                f"found |q| = {norms[row]:.3g} at data row {row + 1}"
            )
        rv = rotation_vectors(q)
        c = [rv[:, i] - rv[:, i].mean() for i in range(3)]
        cov = np.array([[_dot(c[i], c[j]) for j in range(3)] for i in range(3)])
        eig, vec = np.linalg.eigh(cov)  # the principal axis: first right-singular vector of c
        axis = vec[:, -1] * (1.0 if vec[np.argmax(np.abs(vec[:, -1])), -1] > 0 else -1.0)
        angle = np.degrees(rv[:, 0] * axis[0] + rv[:, 1] * axis[1] + rv[:, 2] * axis[2])
        info: dict[str, Any] = {
            "kind": "quaternion",
            "principal_axis": [round(float(v), 6) for v in axis],
            "planarity": round(float(eig[-1] / max(float(eig.sum()), 1e-300)), 6),
        }
    elif rec.reference_deg is not None:
        angle = np.asarray(rec.reference_deg, dtype=float).copy()
        info = {"kind": "angle"}
    else:
        return None, {}
    dt = np.r_[0.0, np.diff(rec.t_s)]
    gyro = np.cumsum(pitch_rate_deg_s * dt)
    sign = 1.0 if _detrended_corr(angle, gyro, rec.t_s) >= 0 else -1.0
    info["sign"] = int(sign)
    return sign * angle, info


def rotation_vectors(q_wxyz: np.ndarray) -> np.ndarray:
    """Rotation vectors (axis × angle, rad) of quaternions, scalar first; the shorter rotation.

    The same numbers as ``scipy.spatial.transform.Rotation.as_rotvec``, without
    building N rotation objects (a one-hour file has 720k).

    Examples
    --------
    >>> th = 0.3
    >>> rotation_vectors(np.array([[math.cos(th / 2), 0.0, 0.0, math.sin(th / 2)]])).round(12).tolist()
    [[0.0, 0.0, 0.3]]
    """
    q = np.asarray(q_wxyz, dtype=float)
    w, x, y, z = (q[:, i] for i in range(4))  # column by column: no (N, 4) temporaries
    norm = quaternion_norms(q)
    norm = np.where(w < 0, -norm, norm)  # q and -q are one rotation: take the one with w >= 0
    w, x, y, z = w / norm, x / norm, y / norm, z / norm
    s = np.sqrt(x * x + y * y + z * z)
    angle = 2.0 * np.arctan2(s, w)
    scale = np.where(s > 1e-12, angle / np.where(s > 1e-12, s, 1.0), 2.0)
    out = np.empty((len(q), 3), order="F")
    for k, v in enumerate((x, y, z)):
        np.multiply(v, scale, out=out[:, k])
    return out


def quaternion_norms(q_wxyz: np.ndarray) -> np.ndarray:
    """``|q|`` of each quaternion (rows W, X, Y, Z).

    Examples
    --------
    >>> quaternion_norms(np.array([[1.0, 2.0, 2.0, 4.0]])).tolist()
    [5.0]
    """
    q = np.asarray(q_wxyz, dtype=float)
    w, x, y, z = (q[:, i] for i in range(4))
    return np.sqrt(w * w + x * x + y * y + z * z)


def rmse_after_offset(
    est_deg: np.ndarray, ref_deg: np.ndarray, t_s: np.ndarray, skip_s: float
) -> tuple[float, int]:
    """RMS difference after removing the mean difference, over ``t_s >= skip_s``.

    Examples
    --------
    >>> rmse_after_offset(np.array([1.0, 2.0, 5.0, 5.0]), np.array([0.0, 0.0, 1.0, 3.0]), np.arange(4.0), 2.0)
    (1.0, 2)
    """
    m = np.asarray(t_s) >= skip_s
    if not m.any():
        return float("nan"), 0
    d = np.asarray(est_deg)[m] - np.asarray(ref_deg)[m]
    d = d - d.mean()
    return float(np.sqrt(np.mean(d * d))), int(m.sum())


# ----------------------------------------------------------------------------- the analysis
def attitude(
    rec: ImuRecording,
    *,
    axes: str | None = None,
    cfg: FilterConfig | None = None,
    reference: bool = False,
    skip_s: float = 0.0,
    idle_s: float | None = None,
) -> AttitudeResult:
    """Run the firmware's filter over a recording (see the module docstring).

    Parameters
    ----------
    rec : ImuRecording
        Sensor-frame recording.
    axes : str, optional
        Body axes (``"y,z,x"``), ``"auto"``, or None for the recording's own
        (profile or robot); ``x,y,z`` when it has none.
    cfg : FilterConfig, optional
        Filter settings (``FilterConfig.from_robot(robot)``; default ``FilterConfig()``).
    reference : bool
        Compare with the recording's truth (an error when it has none).
    skip_s : float
        Start of the RMSE window.
    idle_s : float, optional
        Let the gyro bias adapt over ``t_s < idle_s`` (default: the recording's
        idle samples, none for a generic table).

    Returns
    -------
    AttitudeResult
        ``summary`` (:class:`AttitudeSummary`) keys: ``file``, ``samples``, ``duration_s``, ``rate_hz``,
        ``gaps``, ``axes``, ``axes_source``, ``axes_agreement``, ``profile``,
        ``units``, ``filter``, ``accel_rejected``, ``accel_rejected_frac``,
        ``f_norm_median_g``, ``pitch_deg_min``, ``pitch_deg_max``, and with a
        reference ``rmse_deg``, ``rmse_samples``, ``skip_s``, ``reference``;
        ``warnings``; the definitions are ``summary.definitions``.
    """
    cfg = cfg if cfg is not None else FilterConfig()
    warn: list[str] = []
    auto = None
    if axes == "auto":
        auto = propose_axes(rec)
        text, source = auto["axes"], "auto"
        warn.extend(auto["warnings"])
    elif axes:
        text, source = axes, "option"
    elif rec.axes:
        text, source = rec.axes, rec.profile
    else:
        text, source = "x,y,z", "default"
    m = parse_axes(text)
    body = body_inputs(rec, m)
    idle: np.ndarray | None = rec.t_s < idle_s if idle_s is not None else rec.idle
    tr = run_filter(rec.t_s, body, imu=BODY_IMU, cfg=cfg, idle=idle)
    norm_ok = np.abs(tr.f_norm_g - 1.0) <= cfg.accel_gate_g
    columns = {
        "t_s": rec.t_s,
        "pitch_deg": tr.pitch_est_deg,
        "pitch_rate_deg_s": tr.rate_raw_deg_s - tr.bias_deg_s,
        "gyro_bias_deg_s": tr.bias_deg_s,
        "accel_pitch_deg": tr.accel_pitch_deg,
        "f_norm_g": tr.f_norm_g,
        "norm_gate_ok": norm_ok,
        "accel_used": tr.accel_used,
    }
    n = rec.samples
    steps = np.diff(rec.t_s)
    median = float(np.median(steps)) if len(steps) else float("nan")
    gaps = int((steps > GAP_FACTOR * median).sum()) if len(steps) else 0
    rejected = int((~tr.accel_used).sum())
    fmed = float(np.median(tr.f_norm_g))
    agreement = pitch_agreement(rec.t_s, tr.rate_raw_deg_s, tr.accel_pitch_deg)
    if abs(fmed - 1.0) > NORM_WARN_G:
        warn.append(f"median |f| is {fmed:.3g} g, not ~1 g: are the accelerometer units right?")
    if n and rejected / n > REJECT_WARN_FRAC:
        warn.append(
            f"the accelerometer was rejected on {100 * rejected / n:.0f} % of samples: "
            "mostly gyro integration"
        )
    if agreement < 0.0:
        warn.append(
            f"the gyro rate disagrees with the accelerometer pitch (correlation {agreement:.2f}): "
            "check the axes and their signs"
        )
    if gaps:
        warn.append(f"{gaps} gaps longer than {GAP_FACTOR:g} median intervals (dropped samples)")
    summary: dict[str, Any] = {
        "file": rec.origin,
        "samples": n,
        "duration_s": float(rec.t_s[-1] - rec.t_s[0]) if n else 0.0,
        "rate_hz": 1.0 / median if median > 0 else float("nan"),
        "gaps": gaps,
        "axes": text,
        "axes_source": source,
        "axes_agreement": round(agreement, 4),
        "profile": rec.profile,
        "units": rec.units,
        "filter": {
            "tau_s": cfg.tau_s,
            "accel_gate_g": cfg.accel_gate_g,
            "tilt_gate_deg": cfg.tilt_gate_deg,
            "tilt_gate_recovery_s": cfg.tilt_gate_recovery_s,
            "bias_rate_per_s": cfg.bias_rate_per_s,
            "idle_samples": int(np.sum(idle)) if idle is not None else 0,
        },
        "accel_rejected": rejected,
        "accel_rejected_frac": rejected / n if n else float("nan"),
        "f_norm_median_g": fmed,
        "pitch_deg_min": float(tr.pitch_est_deg.min()),
        "pitch_deg_max": float(tr.pitch_est_deg.max()),
    }
    if auto is not None:
        summary["axes_auto"] = {k: v for k, v in auto.items() if k != "warnings"}
    if reference:
        ref, info = reference_angle(rec, columns["pitch_rate_deg_s"])
        if ref is None:
            raise InputError(
                "expected a reference (qw,qx,qy,qz or ref_deg in the column map), found none",
                param="reference",
                where=rec.origin,
            )
        columns["ref_pitch_deg"] = ref
        rmse, used = rmse_after_offset(tr.pitch_est_deg, ref, rec.t_s, skip_s)
        if used == 0:
            warn.append(f"no samples at t_s >= skip_s = {skip_s:g} s: no RMSE")
        d = tr.pitch_est_deg[rec.t_s >= skip_s] - ref[rec.t_s >= skip_s]
        summary.update(
            {
                "rmse_deg": rmse,
                "rmse_samples": used,
                "skip_s": skip_s,
                "offset_deg": float(d.mean()) if used else float("nan"),
                "reference": info,
            }
        )
    return AttitudeResult(AttitudeSummary(**summary, warnings=tuple(warn)), columns)


__all__ = [
    "BODY_IMU",
    "DEFINITIONS",
    "AttitudeResult",
    "AttitudeSummary",
    "attitude",
    "axes_text",
    "body_inputs",
    "gyro_accel_agreement",
    "parse_axes",
    "pitch_agreement",
    "propose_axes",
    "quaternion_norms",
    "reference_angle",
    "rmse_after_offset",
    "rotation_vectors",
]
