"""Make the bundled telemetry logs (``datasets/telemetry/``) with ground truth known by construction.

Each log follows a bundled protocol (``sine_pivot``, ``taps``, ``pitch_up``) and its
case. For the sine and pitch-up logs the body's true pitch is a chosen analytic
response, so the answers are known in closed form; the taps logs run a plant in
closed loop with the firmware, and their truth is the plant's true state:

* sine: the steady-state response of a second-order closed loop
  ``H(s) = wn² / (s² + 2 ζ wn s + wn²)`` to the command, faded in over the first
  period (which the analysis discards): amplitude ratio ``|H(j2πf)|``, phase
  ``arg H(j2πf)``.
* taps: closed loop. A pivot plant (:class:`PivotPlant`: a lightly damped
  pendulum whose thrust pair pitches it, taps adding a rate jump over 10 ms) is
  integrated at 0.5 ms and driven by the duties the firmware computes from the
  IMU it synthesises (controlled case: the PID acts; uncontrolled: motors and
  loop off). Truth: the tap instants (the schedule), and the largest excursion
  and recovery time of the plant's true pitch on its integration grid.
* pitch-up: ``y0 + (target - y0)·g·s(τ)`` with ``s`` the unit step response of a
  second-order system (``g < 1`` models a target never reached). Truth: 10-90 %
  rise time, ±5 % settling time and overshoot of the continuous response.

From the true pitch the IMU is synthesised as the firmware would sample it:
accelerometer = gravity direction (plus a short linear-acceleration burst at each
tap / at the pitch-up onset that the |f| gate must reject; a tap burst saturates
the ±2 g range), the gyro = the mean pitch rate over the last sample interval
(what a low-pass-filtered rate gyro integrates to), plus noise, a small bias and
int16 quantisation. Timestamps are integer ms with jitter (≈70 Hz). The
firmware's controller (:class:`trackkit.control.Firmware`, the same module the
simulator runs) then computes ``pitch_est``, ``u`` and the duties step by step,
exactly as on the robot; packets are dropped from the log afterwards (never
within 0.2 s of a tap or the step), as a BLE link loses them.

Run ``python datasets/make_telemetry.py`` (deterministic: fixed seeds); it
rewrites the logs and ``truth.json``.
"""

from __future__ import annotations

import dataclasses
import math
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

REPO = Path(__file__).resolve().parent.parent
if str(REPO) not in sys.path:
    sys.path.insert(0, str(REPO))

from trackkit.atomic import write_json  # noqa: E402
from trackkit.config import Protocol, Robot, load_protocol, load_robot  # noqa: E402
from trackkit.control import Firmware, ImuMap, is_idle  # noqa: E402
from trackkit.io.telemetry import write_telemetry  # noqa: E402

OUT = Path(__file__).resolve().parent / "telemetry"
G_COUNTS = 16384.0
GYRO_LSB = 131.0


@dataclass(frozen=True)
class Noise:
    """IMU noise model (MPU-6050-like at a 42 Hz DLPF)."""

    accel_g: float = 0.002
    gyro_deg_s: float = 0.03
    gyro_bias_deg_s: tuple[float, float, float] = (0.4, 0.02, -0.3)


def schedule(protocol: Protocol, t_s: np.ndarray) -> pd.DataFrame:
    """Per-sample phase, command and flags of a fixed-duration protocol."""
    starts = protocol.phase_starts_s()
    ends = [s + ph.planned_duration_s for s, ph in zip(starts, protocol.phases, strict=True)]
    idx = np.searchsorted(np.array(ends), t_s, side="right")
    idx = np.minimum(idx, len(ends) - 1)
    rows = []
    hold = 0.0
    last = -1
    for t, i in zip(t_s.tolist(), idx.tolist(), strict=True):
        ph = protocol.phases[i]
        if i != last and last >= 0:
            prev = protocol.phases[last]
            hold = prev.pitch_target_deg if prev.pitch_target_deg is not None else hold
        last = i
        rows.append(
            {
                "phase": ph.name,
                "t_in_phase_s": t - starts[i],
                "phase_start_s": starts[i],
                "pitch_ref_deg": ph.pitch_ref_deg(t - starts[i], hold_deg=hold),
                "base_duty_pct": ph.base_duty_pct,
                "pitch_control": ph.pitch_control,
                "motors": ph.motors,
                "limits": ph.limits,
            }
        )
    return pd.DataFrame(rows)


def jittered_times_ms(duration_s: float, rng: np.random.Generator) -> np.ndarray:
    """Integer-ms board clock at ≈70 Hz with jitter (intervals 11-17 ms)."""
    n = int(duration_s * 1000 / 14.0) + 50
    t = np.concatenate([[0], np.cumsum(rng.integers(11, 18, n))])
    return t[t < duration_s * 1000.0]


def gyro_pitch_sign(robot: Robot) -> int:
    """Sign of the nose-up rate on ``gy``, from ``robot.imu`` (the generator writes the rate there)."""
    imu = ImuMap.from_robot(robot)
    if imu.rate_index != 4:
        raise ValueError(f"make_telemetry: expected the pitch rate on gy, found {robot.imu.pitch_rate_axis}")
    return imu.rate_sign


def imu_counts(t_s, pitch_deg, lin_acc_g, noise: Noise, rng, rate_sign: int = -1) -> np.ndarray:
    """Raw counts: gravity direction + linear acceleration (body x, z), mean-rate gyro, noise.

    The board is right-handed, x forward, y left, z up: the nose-up rate reads on
    ``gy`` with ``rate_sign`` (-1: ``robot.imu.pitch_rate_axis = "-gy"``); noise and
    bias are added to the body rate before the sign, as in ``sim2d.imu``, so the
    firmware sees the same rate whatever the mounting.
    """
    th = np.radians(pitch_deg)
    ax = np.sin(th) + lin_acc_g[:, 0] + rng.normal(0, noise.accel_g, len(t_s))
    ay = rng.normal(0, noise.accel_g, len(t_s))
    az = np.cos(th) + lin_acc_g[:, 1] + rng.normal(0, noise.accel_g, len(t_s))
    rate = np.empty(len(t_s))
    rate[1:] = np.diff(pitch_deg) / np.diff(t_s)
    rate[0] = rate[1] if len(t_s) > 1 else 0.0
    bx, by, bz = noise.gyro_bias_deg_s
    gx = bx + rng.normal(0, noise.gyro_deg_s, len(t_s))
    gy = rate_sign * (rate + by + rng.normal(0, noise.gyro_deg_s, len(t_s)))  # body signal, then mounting
    gz = bz + rng.normal(0, noise.gyro_deg_s, len(t_s))
    counts = np.column_stack(
        [ax * G_COUNTS, ay * G_COUNTS, az * G_COUNTS, gx * GYRO_LSB, gy * GYRO_LSB, gz * GYRO_LSB]
    )
    return np.clip(np.round(counts), -32768, 32767)


def run_firmware_log(t_ms, counts, sched: pd.DataFrame, robot: Robot) -> pd.DataFrame:
    """Step the firmware over the samples (as the robot and the simulator do) and build the log."""
    fw = Firmware(robot)
    rows = []
    for k in range(len(t_ms)):
        s = sched.iloc[k]
        out = fw.step(
            t_ms[k] / 1000.0,
            counts[k],
            base_duty_pct=float(s.base_duty_pct),
            pitch_ref_deg=float(s.pitch_ref_deg),
            pitch_control=bool(s.pitch_control),
            motors=bool(s.motors),
            limits=str(s.limits),
            idle=is_idle(str(s.phase)),
        )
        rows.append((out.duty_top_pct, out.duty_bot_pct, out.pitch_est_deg, out.u))
    return log_frame(t_ms, counts, sched, rows)


def log_frame(t_ms, counts, sched: pd.DataFrame, rows) -> pd.DataFrame:
    """The 14-field log from the samples and the firmware outputs ``(top, bot, est, u)`` per step."""
    top, bot, est, u = (np.array(c) for c in zip(*rows, strict=True))
    c = np.asarray(counts).astype(int)
    return pd.DataFrame(
        {
            "t_ms": np.asarray(t_ms).astype(int),
            "ax": c[:, 0],
            "ay": c[:, 1],
            "az": c[:, 2],
            "gx": c[:, 3],
            "gy": c[:, 4],
            "gz": c[:, 5],
            "pwm_top": top,
            "pwm_bot": bot,
            "pwm_rud": 0.0,
            "phase": sched["phase"].to_numpy(),
            "pitch_est": est,
            "pitch_ref": sched["pitch_ref_deg"].to_numpy(),
            "u": u,
        }
    )


def drop_packets(log: pd.DataFrame, keep_out_s: list[float], rng, *, fraction: float = 0.01) -> pd.DataFrame:
    """Remove ~``fraction`` of the rows in runs of 2-4, away from the instants in ``keep_out_s``."""
    t = log["t_ms"].to_numpy() / 1000.0
    n = len(t)
    drop = np.zeros(n, dtype=bool)
    for start in rng.choice(np.arange(20, n - 20), size=max(1, int(fraction * n / 3)), replace=False):
        run = int(rng.integers(2, 5))
        if any(abs(t[start] - k) < 0.2 or abs(t[min(start + run, n - 1)] - k) < 0.2 for k in keep_out_s):
            continue
        drop[start : start + run] = True
    return log[~drop].reset_index(drop=True)


def smoothstep(x):
    x = np.clip(x, 0.0, 1.0)
    return x * x * (3 - 2 * x)


def step_response(tau, zeta, wn):
    """Unit step response of wn²/(s²+2ζwn s+wn²), zero for tau < 0 (0 < ζ < 1)."""
    tau = np.asarray(tau, dtype=float)
    wd = wn * math.sqrt(1 - zeta * zeta)
    y = 1 - np.exp(-zeta * wn * tau) * (
        np.cos(wd * tau) + zeta / math.sqrt(1 - zeta * zeta) * np.sin(wd * tau)
    )
    return np.where(tau > 0, y, 0.0)


def step_truth(zeta, wn, gain, duration_s):
    """Rise (10-90 %), settling (±5 %) and overshoot of ``gain·s(τ)`` relative to a unit step."""
    tau = np.arange(0.0, duration_s, 1e-4)
    y = gain * step_response(tau, zeta, wn)

    def first(level):
        i = np.flatnonzero(y >= level)
        return float(tau[i[0]]) if len(i) else None

    t10, t90 = first(0.1), first(0.9)
    outside = np.flatnonzero(np.abs(y - 1.0) > 0.05)
    settled = outside[-1] + 1 < len(y) if len(outside) else True
    return {
        "rise_time_s": (t90 - t10) if (t10 is not None and t90 is not None) else None,
        "settling_time_s": (float(tau[outside[-1]]) if len(outside) else 0.0) if settled else None,
        "overshoot_pct": max(0.0, float((y.max() - 1.0) * 100.0)) if t90 is not None else None,
    }


def sine_log(
    case: str, zeta: float, wn: float, seed: int, robot: Robot, drops: bool
) -> tuple[pd.DataFrame, dict]:
    proto = load_protocol("sine_pivot").with_case(case)
    rng = np.random.default_rng(seed)
    dur = proto.planned_duration_s()
    t_ms = jittered_times_ms(dur, rng)
    t = t_ms / 1000.0
    sched = schedule(proto, t)
    sine = proto.find_phase("SINE")
    f, amp = sine.sine_freq_hz, sine.sine_amplitude_deg
    h = wn**2 / complex(wn**2 - (2 * math.pi * f) ** 2, 2 * zeta * wn * 2 * math.pi * f)
    tau = np.where(sched["phase"] == "SINE", sched["t_in_phase_s"], 0.0)
    insine = (sched["phase"] == "SINE").to_numpy()
    pitch = np.where(
        insine, abs(h) * amp * np.sin(2 * math.pi * f * tau + np.angle(h)) * smoothstep(tau * f), 0.0
    )
    counts = imu_counts(t, pitch, np.zeros((len(t), 2)), Noise(), rng, gyro_pitch_sign(robot))
    log = run_firmware_log(t_ms, counts, sched, robot)
    if drops:
        log = drop_packets(log, [], rng)
    truth = {
        "kind": "sine",
        "protocol": "sine_pivot",
        "case": case,
        "freq_hz": f,
        "amplitude_deg": amp,
        "amplitude_ratio": abs(h),
        "phase_deg": math.degrees(np.angle(h)),
        "zeta": zeta,
        "wn_rad_s": wn,
    }
    return log, truth


@dataclass(frozen=True)
class PivotPlant:
    """The body on the tank pivot (pinned at its CoM, free to pitch), in degrees.

    ``θ̈ = -ω0² θ - 2 ζ0 ω0 θ̇ - b (d_top - d_bot) + tap(t)``: a lightly damped
    buoyancy-restored pendulum, a thrust pair whose duty difference pitches the
    nose down, and taps that each add ``tap_rate_jump_deg_s`` of pitch rate over
    ``tap_width_s``. Integrated by semi-implicit Euler at ``substep_s`` with the
    duties held between firmware steps.
    """

    f0_hz: float = 1.5
    zeta0: float = 0.05
    b_deg_s2_per_pct: float = 60.0
    tap_rate_jump_deg_s: float = 113.0
    tap_width_s: float = 0.010
    substep_s: float = 0.0005


def pivot_taps_log(case: str, seed: int, robot: Robot, drops: bool, band_deg: float = 1.0):
    """Taps on the pivot in closed loop: the plant is driven by the firmware's duties.

    Truth: the tap instants (the protocol schedule), and the largest excursion and
    recovery time of the plant's true pitch on its 0.5 ms integration grid.
    """
    plant = PivotPlant()
    proto = load_protocol("taps").with_case(case)
    rng = np.random.default_rng(seed)
    dur = proto.planned_duration_s()
    hold_i = [ph.name for ph in proto.phases].index("HOLD")
    start = proto.phase_starts_s()[hold_i]
    taps = [start + x for x in proto.phases[hold_i].tap_times_s]
    t_ms = jittered_times_ms(dur, rng)
    t = t_ms / 1000.0
    n = len(t)
    sched = schedule(proto, t)
    noise = Noise()
    n_acc = rng.normal(0, noise.accel_g, (n, 3))
    n_gyro = rng.normal(0, noise.gyro_deg_s, (n, 3)) + np.array(noise.gyro_bias_deg_s)
    w0 = 2 * math.pi * plant.f0_hz
    tap_acc = plant.tap_rate_jump_deg_s / plant.tap_width_s
    fw = Firmware(robot)
    rate_sign = gyro_pitch_sign(robot)
    th = om = 0.0
    duty = (0.0, 0.0)
    fine_t, fine_th = [0.0], [0.0]
    counts = np.zeros((n, 6))
    rows = []
    for k in range(n):
        rate = 0.0
        if k > 0:
            nsub = int(round((t[k] - t[k - 1]) / plant.substep_s))
            h = (t[k] - t[k - 1]) / nsub
            th_prev = th
            for j in range(nsub):
                ts = t[k - 1] + j * h
                tap = sum(
                    tap_acc * max(0.0, min(ts + h, tk + plant.tap_width_s) - max(ts, tk)) / h for tk in taps
                )
                acc = -w0 * w0 * th - 2 * plant.zeta0 * w0 * om - plant.b_deg_s2_per_pct * (duty[0] - duty[1])
                om += (acc + tap) * h
                th += om * h
                fine_t.append(ts + h)
                fine_th.append(th)
            rate = (th - th_prev) / (t[k] - t[k - 1])  # what the rate gyro integrates to over the interval
        lin = (2.5, -1.0) if any(t[k - 1] < tk <= t[k] for tk in taps) and k > 0 else (0.0, 0.0)
        r = math.radians(th)
        acc_g = np.array([math.sin(r) + lin[0], 0.0, math.cos(r) + lin[1]]) + n_acc[k]
        gyro = n_gyro[k].copy()
        gyro[1] = rate_sign * (rate + gyro[1])  # noise on the body signal, then the mounting sign
        counts[k] = np.clip(np.round(np.r_[acc_g * G_COUNTS, gyro * GYRO_LSB]), -32768, 32767)
        srow = sched.iloc[k]
        out = fw.step(
            t[k],
            counts[k],
            base_duty_pct=float(srow.base_duty_pct),
            pitch_ref_deg=float(srow.pitch_ref_deg),
            pitch_control=bool(srow.pitch_control),
            motors=bool(srow.motors),
            limits=str(srow.limits),
            idle=is_idle(str(srow.phase)),
        )
        duty = (out.duty_top_pct, out.duty_bot_pct)
        rows.append((out.duty_top_pct, out.duty_bot_pct, out.pitch_est_deg, out.u))
    log = log_frame(t_ms, counts, sched, rows)
    if drops:
        log = drop_packets(log, taps, rng)
    fine_t, fine_th = np.array(fine_t), np.array(fine_th)
    bounds = [*taps[1:], dur]
    exc, rec = [], []
    for tk, tn in zip(taps, bounds, strict=True):
        m = (fine_t >= tk) & (fine_t < tn)
        seg, ts = np.abs(fine_th[m]), fine_t[m]  # the command is 0 in HOLD
        exc.append(float(seg.max()))
        out = np.flatnonzero(seg > band_deg)
        if len(out) == 0:
            rec.append(0.0)
        elif out[-1] == len(seg) - 1:
            rec.append(None)
        else:
            rec.append(float(ts[out[-1]] - tk))
    truth = {
        "kind": "taps",
        "protocol": "taps",
        "case": case,
        "tap_times_s": taps,
        "max_excursion_deg": exc,
        "recovery_s": rec,
        "band_deg": band_deg,
        "plant": dataclasses.asdict(plant),
    }
    return log, truth


def step_log(case: str, zeta, wn, gain, y0, seed, robot, drops):
    proto = load_protocol("pitch_up").with_case(case)
    rng = np.random.default_rng(seed)
    dur = proto.planned_duration_s()
    up_i = [ph.name for ph in proto.phases].index("PITCH_UP")
    up = proto.phases[up_i]
    t0 = proto.phase_starts_s()[up_i]
    t1 = t0 + up.duration_s
    target = up.pitch_target_deg
    t_ms = jittered_times_ms(dur, rng)
    t = t_ms / 1000.0
    sched = schedule(proto, t)
    # the step starts at the first sample of PITCH_UP (the first sample with the new target)
    k0 = int(np.searchsorted(t, t0))
    k1 = int(np.searchsorted(t, t1))
    ts0, ts1 = t[k0], t[k1] if k1 < len(t) else dur
    level = y0 + (target - y0) * gain
    pitch = y0 + (target - y0) * gain * step_response(t - ts0, zeta, wn)
    pitch = pitch - (level - y0 * 1.0) * step_response(t - ts1, zeta, wn)
    lin = np.zeros((len(t), 2))
    burst = (t >= ts0) & (t < ts0 + 0.2)  # thrust surge at the onset: |f| > 1.15 g, the gate rejects it
    lin[burst, 0] = 0.6
    counts = imu_counts(t, pitch, lin, Noise(), rng, gyro_pitch_sign(robot))
    log = run_firmware_log(t_ms, counts, sched, robot)
    if drops:
        log = drop_packets(log, [ts0, ts1], rng)
    truth = {
        "kind": "step",
        "protocol": "pitch_up",
        "case": case,
        "target_deg": target,
        "y0_deg": y0,
        "step_instant_s": ts0,
        "zeta": zeta,
        "wn_rad_s": wn,
        "gain": gain,
    }
    truth.update(step_truth(zeta, wn, gain, ts1 - ts0))
    return log, truth


#: The bundled logs: name -> (maker, arguments). Seeds are fixed.
LOGS = {
    "sine_A10_f0.33": (sine_log, dict(case="A10_f0.33", zeta=0.8, wn=2 * math.pi * 1.8, seed=11, drops=True)),
    "sine_A20_f0.33": (sine_log, dict(case="A20_f0.33", zeta=0.8, wn=2 * math.pi * 1.8, seed=12, drops=True)),
    "sine_A30_f0.33": (
        sine_log,
        dict(case="A30_f0.33", zeta=0.8, wn=2 * math.pi * 1.6, seed=13, drops=False),
    ),
    "sine_A20_f0.2": (sine_log, dict(case="A20_f0.2", zeta=0.8, wn=2 * math.pi * 1.8, seed=14, drops=True)),
    "sine_A20_f1": (sine_log, dict(case="A20_f1", zeta=0.7, wn=2 * math.pi * 1.4, seed=15, drops=True)),
    "taps_uncontrolled": (
        pivot_taps_log,
        dict(case="uncontrolled", seed=21, drops=True),
    ),
    "taps_controlled": (
        pivot_taps_log,
        dict(case="controlled", seed=22, drops=False),
    ),
    "pitchup_30": (
        step_log,
        dict(case="up30", zeta=0.55, wn=2 * math.pi * 1.3, gain=1.0, y0=0.5, seed=31, drops=True),
    ),
    "pitchup_60": (
        step_log,
        dict(case="up60", zeta=0.45, wn=2 * math.pi * 1.1, gain=1.0, y0=-0.8, seed=32, drops=True),
    ),
    "pitchup_90": (
        step_log,
        dict(case="up90", zeta=0.7, wn=2 * math.pi * 0.9, gain=0.85, y0=1.0, seed=33, drops=False),
    ),
}


def make(name: str, out_dir: Path = OUT, robot: Robot | None = None) -> tuple[Path, dict]:
    """Make one bundled log by name; returns its path and truth."""
    robot = robot if robot is not None else load_robot()
    maker, kwargs = LOGS[name]
    log, truth = maker(robot=robot, **kwargs)
    path = write_telemetry(log, out_dir / f"{name}.csv")
    return path, truth


def main(out_dir: Path = OUT) -> None:
    robot = load_robot()
    truths = {}
    for name in LOGS:
        path, truth = make(name, out_dir, robot)
        truths[path.name] = truth
        print(f"{path} ({path.stat().st_size // 1024} KB)")
    write_json(out_dir / "truth.json", truths)


if __name__ == "__main__":
    main(Path(sys.argv[1]) if len(sys.argv) > 1 else OUT)
