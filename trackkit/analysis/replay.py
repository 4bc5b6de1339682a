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
drops cannot be replayed exactly; the quality report is part of the result, and
``gaps`` lists every gap (a step longer than ``DROP_FACTOR`` = 2.5 median
intervals, as in :func:`trackkit.io.telemetry.log_quality`): the time of the
sample after it, its length and the samples it implies missing.

**Resync** (``resync=True``): at the first sample after each gap the filter
restarts from the *logged* estimate ``pitch_est`` (its gyro bias carried over,
its tilt-gate timer reset), so the difference measures the firmware, not the
lost steps. Those resync samples equal the log by construction and are left out
of the max/RMS differences of pitch and ``u`` (the D term across a gap needs the
lost estimate); ``resync_samples`` counts them. The PID integral runs on across
the gap (``e·dt`` over the gap's length), exact while ``ki = 0``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Literal

import numpy as np

from trackkit.config import Protocol, Robot
from trackkit.control import FilterConfig, ImuMap, PidConfig, is_idle, run_filter, run_pid, run_yaw
from trackkit.io.telemetry import DROP_FACTOR
from trackkit.results import Result, not_json
from trackkit.trial import Trial

RAW_COLUMNS = ("ax_counts", "ay_counts", "az_counts", "gx_counts", "gy_counts", "gz_counts")


@dataclass(frozen=True)
class ReplayResult(Result):
    """What :func:`replay` returns: the JSON of ``trackkit replay`` and, as ``trace``, the replayed arrays.

    ``trace`` (``t_s``, ``pitch_est_deg``, ``u``, ``accel_used``, ``yaw_est_deg``,
    ``rudder_pct``) is an attribute, not part of the JSON.
    """

    samples: int
    pitch_est_max_diff_deg: float
    pitch_est_rms_diff_deg: float
    u_max_diff: float
    u_rms_diff: float
    rudder_max_diff_pct: float
    rudder_rms_diff_pct: float
    accel_rejected: int
    control_off_phases: tuple[str, ...]
    tilt_gate_deg: float | None
    gaps: tuple[dict[str, float], ...]
    resync: bool
    resync_samples: int
    quality: dict[str, Any]
    trace: dict[str, np.ndarray] = not_json(default_factory=dict)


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


def log_gaps(t_s: np.ndarray) -> list[dict[str, float]]:
    """The gaps of a log: steps longer than ``DROP_FACTOR`` median intervals.

    Returns
    -------
    list of dict
        Per gap ``index`` (the sample after it), ``t_s`` (its time), ``gap_ms``
        and ``missing_est`` (``round(gap / median) - 1`` samples).

    Examples
    --------
    >>> log_gaps(np.array([0.0, 0.01, 0.02, 0.06, 0.07]))
    [{'index': 3, 't_s': 0.06, 'gap_ms': 40.0, 'missing_est': 3}]
    """
    t = np.asarray(t_s, dtype=float)
    if len(t) < 2:
        return []
    steps = np.diff(t)
    median = float(np.median(steps))
    out = []
    for k in np.flatnonzero(steps > DROP_FACTOR * median).tolist():
        gap = float(steps[k])
        out.append(
            {
                "index": k + 1,
                "t_s": float(t[k + 1]),
                "gap_ms": round(gap * 1000.0, 6),
                "missing_est": int(round(gap / median)) - 1,
            }
        )
    return out


def replay(
    trial: Trial,
    robot: Robot,
    *,
    protocol: Protocol | None = None,
    tilt_gate_deg: float | None | Literal["config"] = "config",
    resync: bool = False,
) -> ReplayResult:
    """Re-run filter and PID over a telemetry trial and compare with the logged values.

    Parameters
    ----------
    resync : bool
        Restart the filter from the logged estimate after every gap (see the
        module docstring).

    Returns
    -------
    ReplayResult
        ``samples``, ``pitch_est_max_diff_deg``, ``pitch_est_rms_diff_deg``,
        ``u_max_diff``, ``u_rms_diff``, ``rudder_max_diff_pct``, ``rudder_rms_diff_pct``
        (the yaw loop's signed PWM), ``accel_rejected`` (samples where the
        accelerometer was skipped), ``control_off_phases``, ``gaps``,
        ``resync`` and ``resync_samples``, ``quality`` and the replayed arrays
        as the attribute ``trace`` (not in the JSON).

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
    imu = ImuMap.from_robot(robot)
    logged = trial.column("pitch_est_deg")
    gaps = log_gaps(t)
    starts = [int(g["index"]) for g in gaps] if resync else []
    bounds = [0, *starts, len(t)]
    pitch, used = np.empty(len(t)), np.empty(len(t), dtype=bool)
    bias = 0.0
    for a, b in zip(bounds[:-1], bounds[1:], strict=True):
        seg = run_filter(
            t[a:b], raw[a:b], imu=imu, cfg=cfg, idle=idle[a:b], bias_deg_s=bias,
            pitch_deg=float(logged[a]) if a > 0 else None,
        )  # fmt: skip
        pitch[a:b], used[a:b] = seg.pitch_est_deg, seg.accel_used
        bias = float(seg.bias_deg_s[-1])
    on, off_names = control_flags(trial, protocol)
    u = run_pid(t, pitch, trial.column("pitch_ref_deg"), cfg=PidConfig.from_robot(robot), enabled=on)
    keep = np.ones(len(t), dtype=bool)
    keep[starts] = False
    d_pitch = (pitch - logged)[keep]
    d_u = (u - trial.column("u"))[keep]
    rud_on, yaw_ref = rudder_flags(trial, protocol)
    yaw = run_yaw(t, raw, robot, rudder=rud_on, idle=idle, yaw_ref_deg=yaw_ref)
    d_rud = (yaw.rudder_pct - trial.column("rudder_pct"))[keep]
    return ReplayResult(
        samples=int(len(t)),
        pitch_est_max_diff_deg=float(np.max(np.abs(d_pitch))),
        pitch_est_rms_diff_deg=float(np.sqrt(np.mean(d_pitch**2))),
        u_max_diff=float(np.max(np.abs(d_u))),
        u_rms_diff=float(np.sqrt(np.mean(d_u**2))),
        rudder_max_diff_pct=float(np.max(np.abs(d_rud))),
        rudder_rms_diff_pct=float(np.sqrt(np.mean(d_rud**2))),
        accel_rejected=int((~used).sum()),
        control_off_phases=tuple(off_names),
        tilt_gate_deg=cfg.tilt_gate_deg,
        gaps=tuple({k: v for k, v in g.items() if k != "index"} for g in gaps),
        resync=bool(resync),
        resync_samples=len(starts),
        quality=trial.meta.extra.get("quality", {}),
        trace={
            "t_s": t,
            "pitch_est_deg": pitch,
            "u": u,
            "accel_used": used,
            "yaw_est_deg": yaw.yaw_est_deg,
            "rudder_pct": yaw.rudder_pct,
        },
    )


__all__ = ["RAW_COLUMNS", "ReplayResult", "control_flags", "log_gaps", "replay", "rudder_flags"]
