"""Replay: re-run the firmware's filter and PID over a log's raw IMU and compare with what it logged.

:func:`replay` feeds the raw counts and timestamps of a telemetry trial through
:func:`trackkit.control.run_filter` and :func:`trackkit.control.run_pid` (the
same cores the firmware and the simulator step) and reports the max and RMS
difference against the logged ``pitch_est`` and ``u``, so a firmware change can
be checked against this reference.

What the log does not say is taken as follows:

* idle (gyro-bias adaptation): samples whose phase is idle
  (:func:`trackkit.control.is_idle`, phase ``IDLE``);
* pitch control on/off: from the protocol's phases when one is given; else a
  phase run (consecutive samples of one phase) whose logged ``u`` is exactly 0
  throughout is taken as control off (listed in ``control_off_phases``).

The yaw loop (:func:`trackkit.control.run_yaw`) is replayed against the logged
rudder PWM the same way: loop on/off and the yaw target from the protocol's
phases (``rudder``, ``yaw_target_deg``) when one is given; else a phase run whose
logged rudder PWM is exactly 0 throughout is taken as loop off, the target as 0.

Dropped packets are steps the firmware took and the log lost, so a log with
drops cannot be replayed exactly; the quality report is part of the result.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from trackkit.config import Protocol, Robot
from trackkit.control import FilterConfig, ImuMap, PidConfig, is_idle, run_filter, run_pid, run_yaw
from trackkit.trial import Trial

RAW_COLUMNS = ("ax_counts", "ay_counts", "az_counts", "gx_counts", "gy_counts", "gz_counts")


def control_flags(trial: Trial, protocol: Protocol | None = None) -> tuple[np.ndarray, list[str]]:
    """Per-sample pitch-control flag and the names of the phases where it is off."""
    phase = trial.data["phase"].astype(str).to_numpy()
    u = trial.column("u")
    on = np.ones(len(phase), dtype=bool)
    off_names: list[str] = []
    if protocol is not None:
        table = {ph.name: ph.pitch_control for ph in protocol.phases}
        for name, enabled in table.items():
            if not enabled:
                on[phase == name] = False
                off_names.append(name)
        return on, off_names
    starts = np.flatnonzero(np.r_[True, phase[1:] != phase[:-1]])
    ends = np.r_[starts[1:], len(phase)]
    for a, b in zip(starts.tolist(), ends.tolist(), strict=True):
        if np.all(u[a:b] == 0.0):
            on[a:b] = False
            if phase[a] not in off_names:
                off_names.append(str(phase[a]))
    return on, off_names


def rudder_flags(trial: Trial, protocol: Protocol | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Per-sample yaw-loop flag and yaw target (deg): from the protocol, else from the logged PWM."""
    phase = trial.data["phase"].astype(str).to_numpy()
    on = np.zeros(len(phase), dtype=bool)
    ref = np.zeros(len(phase))
    if protocol is not None:
        for ph in protocol.phases:
            on[phase == ph.name] = ph.rudder
            ref[phase == ph.name] = ph.yaw_target_deg or 0.0
        return on, ref
    pwm = trial.column("rudder_pct")
    starts = np.flatnonzero(np.r_[True, phase[1:] != phase[:-1]]) if len(phase) else np.array([], int)
    ends = np.r_[starts[1:], len(phase)]
    for a, b in zip(starts.tolist(), ends.tolist(), strict=True):
        on[a:b] = not np.all(pwm[a:b] == 0.0)
    return on, ref


def replay(
    trial: Trial,
    robot: Robot,
    *,
    protocol: Protocol | None = None,
    tilt_gate_deg: float | None | str = "config",
) -> dict[str, Any]:
    """Re-run filter and PID over a telemetry trial and compare with the logged values.

    Returns
    -------
    dict
        ``samples``, ``pitch_est_max_diff_deg``, ``pitch_est_rms_diff_deg``,
        ``u_max_diff``, ``u_rms_diff``, ``rudder_max_diff_pct``, ``rudder_rms_diff_pct``
        (the yaw loop's signed PWM), ``accel_rejected`` (samples where the
        accelerometer was skipped), ``control_off_phases``, ``quality`` and the
        replayed arrays under ``trace`` (not JSON: drop it before printing).

    Examples
    --------
    >>> import numpy as np, pandas as pd
    >>> from trackkit.config import load_robot
    >>> from trackkit.io.telemetry import telemetry_trial
    >>> log = pd.DataFrame({"t_ms": [0, 14], "ax": 0, "ay": 0, "az": 16384, "gx": 0, "gy": 0, "gz": 0,
    ...     "pwm_top": 0.0, "pwm_bot": 0.0, "pwm_rud": 0.0, "phase": "HOLD", "pitch_est": 0.0,
    ...     "pitch_ref": 0.0, "u": 0.0})
    >>> r = replay(telemetry_trial(log, load_robot()), load_robot())
    >>> r["pitch_est_max_diff_deg"], r["u_max_diff"]
    (0.0, 0.0)
    """
    t = trial.t_s
    raw = np.column_stack([trial.column(c) for c in RAW_COLUMNS])
    phase = trial.data["phase"].astype(str).to_numpy()
    idle = np.array([is_idle(p) for p in phase], dtype=bool)
    cfg = FilterConfig.from_robot(robot, tilt_gate_deg=tilt_gate_deg)
    tr = run_filter(t, raw, imu=ImuMap.from_robot(robot), cfg=cfg, idle=idle)
    on, off_names = control_flags(trial, protocol)
    u = run_pid(
        t, tr.pitch_est_deg, trial.column("pitch_ref_deg"), cfg=PidConfig.from_robot(robot), enabled=on
    )
    d_pitch = tr.pitch_est_deg - trial.column("pitch_est_deg")
    d_u = u - trial.column("u")
    rud_on, yaw_ref = rudder_flags(trial, protocol)
    yaw = run_yaw(t, raw, robot, rudder=rud_on, idle=idle, yaw_ref_deg=yaw_ref)
    d_rud = yaw.rudder_pct - trial.column("rudder_pct")
    return {
        "samples": int(len(t)),
        "pitch_est_max_diff_deg": float(np.max(np.abs(d_pitch))),
        "pitch_est_rms_diff_deg": float(np.sqrt(np.mean(d_pitch**2))),
        "u_max_diff": float(np.max(np.abs(d_u))),
        "u_rms_diff": float(np.sqrt(np.mean(d_u**2))),
        "rudder_max_diff_pct": float(np.max(np.abs(d_rud))),
        "rudder_rms_diff_pct": float(np.sqrt(np.mean(d_rud**2))),
        "accel_rejected": int((~tr.accel_used).sum()),
        "control_off_phases": off_names,
        "tilt_gate_deg": cfg.tilt_gate_deg,
        "quality": trial.meta.extra.get("quality", {}),
        "trace": {
            "t_s": t,
            "pitch_est_deg": tr.pitch_est_deg,
            "u": u,
            "accel_used": tr.accel_used,
            "yaw_est_deg": yaw.yaw_est_deg,
            "rudder_pct": yaw.rudder_pct,
        },
    }


__all__ = ["RAW_COLUMNS", "control_flags", "replay", "rudder_flags"]
