"""Published attitude filters on the same input as :func:`trackkit.analysis.attitude.attitude`.

The optional extra ``peers`` (``pip install 'trackkit[peers]'``: the ``ahrs``
and ``imufusion`` packages) gives well-kept implementations to compare the
firmware's filter with: ahrs Madgwick, Mahony and Complementary, and xio
Fusion (imufusion). Each gets the body-frame accelerometer and gyro of the
recording (SI units for ahrs, g and °/s for Fusion) at the recording's median
rate (Fusion: the actual ``dt`` per sample), with the package defaults except:

* ahrs Complementary: ``gain = τ/(τ + dt)`` with the firmware's τ, so both
  complementary filters weigh the gyro alike;
* Fusion: NWU convention, gain 0.5, gyro range 2000 °/s, acceleration
  rejection 10°, recovery after 5 s (the settings of the xio example).

**Peer pitch**: the filter's gravity direction in the body frame ``u = Rᵀ·up``
(``up`` the earth axis the filter aligns with the first specific force), and
``pitch = atan2(u_x, u_z)``: the same angle the accelerometer pitch measures,
nose-up positive. RMSE against the reference as for the firmware filter.

When neither package is installed, :func:`run_peers` returns an empty table
and a message saying how to install them.
"""

from __future__ import annotations

import importlib.util
import math
from typing import Any

import numpy as np

from trackkit.analysis.attitude import rmse_after_offset
from trackkit.constants import G_M_S2

INSTALL_HINT = "install the optional extra: pip install 'trackkit[peers]' (ahrs, imufusion)"


def available() -> dict[str, bool]:
    """Which peer packages are importable."""
    return {name: importlib.util.find_spec(name) is not None for name in ("ahrs", "imufusion")}


def _rotate_to_body(q_wxyz: np.ndarray) -> np.ndarray:
    """Rotation matrices (N, 3, 3) of unit quaternions, body -> earth."""
    w, x, y, z = (q_wxyz[:, i] for i in range(4))
    return np.stack(
        [
            np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], axis=-1),
            np.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], axis=-1),
            np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], axis=-1),
        ],
        axis=1,
    )


def quaternion_pitch_deg(q_wxyz: np.ndarray, accel_body: np.ndarray) -> np.ndarray:
    """Nose-up pitch of a quaternion track (see the module docstring).

    Examples
    --------
    >>> th = np.radians(30.0)  # nose-up 30 deg: a -30 deg rotation about body y
    >>> q = np.array([[math.cos(-th / 2), 0.0, math.sin(-th / 2), 0.0]])
    >>> round(float(quaternion_pitch_deg(q, np.array([[0.5, 0.0, 0.866]]))[0]), 6)
    30.0
    """
    q = np.asarray(q_wxyz, dtype=float)
    q = q / np.linalg.norm(q, axis=1, keepdims=True)
    r = _rotate_to_body(q)
    up = r[:, 2, :]  # earth z in the body frame (row 2 of body->earth)
    if float(up[0] @ accel_body[0]) < 0:
        up = -up
    return np.degrees(np.unwrap(np.arctan2(up[:, 0], up[:, 2])))


def run_peers(t_s: np.ndarray, body: np.ndarray, *, tau_s: float) -> tuple[dict[str, np.ndarray], list[str]]:
    """Pitch tracks of the available peers on body-frame input ``(N, 6)`` (g, °/s).

    Returns
    -------
    tracks : dict
        Peer name -> pitch (deg) per sample.
    notes : list of str
        What could not run and why.
    """
    acc_g, gyr_deg_s = body[:, :3], body[:, 3:]
    dt = np.diff(t_s)
    rate_hz = 1.0 / float(np.median(dt)) if len(dt) else 1.0
    have = available()
    tracks: dict[str, np.ndarray] = {}
    notes: list[str] = []
    if not any(have.values()):
        return tracks, [f"peers: neither ahrs nor imufusion is installed; {INSTALL_HINT}"]
    if have["ahrs"]:
        from ahrs.filters import Complementary, Madgwick, Mahony

        acc, gyr = acc_g * G_M_S2, np.radians(gyr_deg_s)
        gain = tau_s / (tau_s + 1.0 / rate_hz)
        for name, make in (
            ("ahrs_madgwick", lambda: Madgwick(gyr=gyr, acc=acc, frequency=rate_hz)),
            ("ahrs_mahony", lambda: Mahony(gyr=gyr, acc=acc, frequency=rate_hz)),
            ("ahrs_complementary", lambda: Complementary(gyr=gyr, acc=acc, frequency=rate_hz, gain=gain)),
        ):
            tracks[name] = quaternion_pitch_deg(make().Q, acc_g)
    else:
        notes.append(f"peers: ahrs is not installed; {INSTALL_HINT}")
    if have["imufusion"]:
        import imufusion

        settings = imufusion.AhrsSettings()
        settings.convention = imufusion.CONVENTION_NWU
        settings.gain = 0.5
        settings.gyroscope_range = 2000.0
        settings.acceleration_rejection = 10.0
        settings.magnetic_rejection = 0.0
        settings.sample_rate = rate_hz
        settings.rejection_timeout = int(round(5 * rate_hz))
        fusion = imufusion.Ahrs()
        fusion.set_settings(settings)
        q = np.empty((len(t_s), 4))
        steps = np.r_[1.0 / rate_hz, dt].tolist()
        last = None
        for k in range(len(t_s)):
            if steps[k] != last:
                fusion.set_sample_period(steps[k])
                last = steps[k]
            fusion.update_no_magnetometer(gyr_deg_s[k], acc_g[k])
            q[k] = fusion.get_quaternion()
        tracks["fusion"] = quaternion_pitch_deg(q, acc_g)
    else:
        notes.append(f"peers: imufusion is not installed; {INSTALL_HINT}")
    return tracks, notes


def peer_table(
    tracks: dict[str, np.ndarray],
    ours_deg: np.ndarray,
    ref_deg: np.ndarray | None,
    t_s: np.ndarray,
    skip_s: float,
) -> list[dict[str, Any]]:
    """Rows ``filter, rmse_deg, max_abs_diff_to_ours_deg`` (RMSE None without a reference)."""
    rows = []
    for name, track in {"trackkit": ours_deg, **tracks}.items():
        rmse = rmse_after_offset(track, ref_deg, t_s, skip_s)[0] if ref_deg is not None else None
        m = t_s >= skip_s
        diff = track[m] - ours_deg[m]
        spread = float(np.max(np.abs(diff - diff.mean()))) if m.any() else math.nan
        rows.append({"filter": name, "rmse_deg": rmse, "max_diff_to_trackkit_deg": spread})
    return rows


__all__ = ["INSTALL_HINT", "available", "peer_table", "quaternion_pitch_deg", "run_peers"]
