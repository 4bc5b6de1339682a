"""The firmware's controller: hand-built cases, driver identity, and the real pendulum."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest
from conftest import shared_file

from trackkit.config import load_robot
from trackkit.control import (
    FilterConfig,
    Firmware,
    ImuMap,
    PidConfig,
    filter_step,
    imu_inputs,
    imu_inputs_array,
    mix,
    run_filter,
    run_firmware,
)

G = 16384.0
LSB = 131.0


def level(pitch_deg: float, rate_deg_s: float = 0.0, fnorm_g: float = 1.0) -> list[float]:
    """Raw counts of a body at ``pitch_deg`` turning at ``rate_deg_s`` (-gy nose-up)."""
    th = math.radians(pitch_deg)
    return [fnorm_g * G * math.sin(th), 0.0, fnorm_g * G * math.cos(th), 0.0, -rate_deg_s * LSB, 0.0]


def test_imu_inputs_follow_the_config_axes():
    # board turned 90 deg about z: body x = -ay, z = +az, y = z × x = +ax, nose-up = -gx
    robot = load_robot(overrides={"imu.pitch_rate_axis": "-gx", "imu.accel_pitch_x": "-ay"})
    imu = ImuMap.from_robot(robot)
    rate, acc, fnorm = imu_inputs((0, -G / 2, G / 2, -262, 0, 0), imu)
    assert rate == pytest.approx(2.0)
    assert acc == pytest.approx(45.0)
    assert fnorm == pytest.approx(math.sqrt(0.5))


def test_pure_rotation_integrates_the_gyro_when_the_accelerometer_agrees():
    # the body turns at 20 deg/s and the accelerometer sees the true tilt: the
    # estimate follows the truth with the lag of a τ=2 s filter on a ramp (≈ 0).
    t = np.arange(0, 2.0, 0.01)
    raw = np.array([level(20.0 * tk, 20.0) for tk in t])
    tr = run_filter(t, raw, cfg=FilterConfig())
    assert np.abs(tr.pitch_est_deg - 20.0 * t).max() < 1e-6
    assert tr.accel_used.all()


def test_gyro_only_when_accelerometer_disagrees_blends_with_tau():
    # gyro says 0 rate, accelerometer says 10 deg: first-order approach, time constant τ
    cfg = FilterConfig(tau_s=2.0)
    t = np.arange(0, 4.0001, 0.01)
    raw = np.array([level(0.0)] + [level(10.0, 0.0)] * (len(t) - 1))
    est = run_filter(t, raw, cfg=cfg).pitch_est_deg
    # alpha^n after 2 s (200 steps) = (2/2.01)^200 ≈ e^{-1}
    expected = 10.0 * (1.0 - (2.0 / 2.01) ** 200)
    assert est[200] == pytest.approx(expected, rel=1e-9)
    assert 10.0 * (1 - math.exp(-1.0)) == pytest.approx(est[200], abs=0.02)


def test_accel_gate_fires_on_specific_force_off_one_g():
    cfg = FilterConfig(accel_gate_g=0.15)
    p, _, used, _ = filter_step(0.0, 0.0, 0.01, 0.0, 30.0, 1.2, False, cfg)
    assert not used and p == 0.0
    p, _, used, _ = filter_step(0.0, 0.0, 0.01, 0.0, 30.0, 1.14, False, cfg)
    assert used and p > 0.1


def test_tilt_gate_rejects_a_one_g_force_pointing_the_wrong_way():
    # |f| stays at 1 g but its direction says 40 deg while the gyro says the body is level
    t = np.arange(0, 1.0, 0.01)
    raw = np.array([level(0.0)] + [level(40.0)] * (len(t) - 1))
    plain = run_filter(t, raw, cfg=FilterConfig(tilt_gate_deg=None))
    gated = run_filter(t, raw, cfg=FilterConfig(tilt_gate_deg=10.0))
    assert plain.accel_used.all() and plain.pitch_est_deg[-1] > 15.0
    assert not gated.accel_used[1:].any() and np.abs(gated.pitch_est_deg).max() == 0.0


def test_tilt_gate_recovers_after_a_lockout():
    # the gyro saturates during a fast 90 deg turn: the estimate lags the truth by far more than the
    # gate, so without recovery the accelerometer would be locked out for good
    t = np.arange(0, 8.0, 0.01)
    truth = np.clip((t - 1.0) * 400.0, 0.0, 90.0)  # 400 deg/s for 0.225 s
    rate = np.clip(np.r_[0.0, np.diff(truth) / 0.01], -250, 250)  # the ±250 deg/s range clips it
    raw = np.array([level(p, r) for p, r in zip(truth, rate, strict=True)])
    locked = run_filter(t, raw, cfg=FilterConfig(tilt_gate_deg=10.0, tilt_gate_recovery_s=None))
    freed = run_filter(t, raw, cfg=FilterConfig(tilt_gate_deg=10.0, tilt_gate_recovery_s=1.0))
    assert abs(locked.pitch_est_deg[-1] - 90.0) > 30.0 and not locked.accel_used[200:].any()
    # rejected from ~1.07 s (error > 10 deg), used again 1 s later, then converging with tau = 2 s
    first = int(np.argmax(freed.accel_used[110:])) + 110
    assert 2.0 <= t[first] <= 2.2
    assert freed.accel_used[first:].all()
    assert abs(freed.pitch_est_deg[-1] - 90.0) < 0.1 * abs(locked.pitch_est_deg[-1] - 90.0)


def test_tilt_gate_catches_a_thrust_surge_the_norm_gate_misses():
    # pitch-up 0 -> 30 deg while the thrusters surge 0.15 g forward (body x) for 0.6 s: |f| stays
    # within 1 ± 0.15 g, so the |f| gate lets the tilted specific force in; the tilt gate rejects it.
    t = np.arange(0, 3, 0.014)
    truth = np.where(t < 1, 0.0, 30 * (1 - np.exp(-(t - 1) / 0.15)))
    surge = np.where((t >= 1) & (t < 1.6), 0.15, 0.0)
    rate = np.r_[0.0, np.diff(truth) / np.diff(t)]  # the mean rate over each interval
    th = np.radians(truth)
    gy = -LSB * rate  # nose-up on -gy
    raw = np.column_stack([G * (np.sin(th) + surge), 0 * t, G * np.cos(th), 0 * t, gy, 0 * t]).round()
    plain = run_filter(t, raw, cfg=FilterConfig(tilt_gate_deg=None))
    gated = run_filter(t, raw, cfg=FilterConfig(tilt_gate_deg=5.0))
    surge_f = plain.f_norm_g[surge > 0]
    assert np.all(np.abs(surge_f - 1) < 0.15) and plain.accel_used.all()
    assert np.abs(plain.pitch_est_deg - truth).max() > 1.0
    assert np.abs(gated.pitch_est_deg - truth).max() < 0.01
    assert (~gated.accel_used).sum() >= (surge > 0).sum() - 1


def test_bias_adapts_only_while_idle():
    # a constant 2 deg/s gyro bias on a body at rest
    t = np.arange(0, 60.0, 0.01)
    raw = np.array([level(0.0, 2.0)] * len(t))
    idle = t < 30.0
    tr = run_filter(t, raw, cfg=FilterConfig(bias_rate_per_s=0.1), idle=idle)
    i30 = np.searchsorted(t, 30.0)
    # after 30 s of idle at rate 0.1/s: 2 * (1 - (1-0.001)^2999) ≈ 2 * (1 - e^-3)
    assert tr.bias_deg_s[i30 - 1] == pytest.approx(2.0 * (1 - 0.999 ** (i30 - 1)), rel=1e-9)
    assert tr.bias_deg_s[i30 - 1] > 1.8
    # frozen once not idle
    assert np.all(tr.bias_deg_s[i30:] == tr.bias_deg_s[i30 - 1])
    # never idle: no bias learned
    assert np.all(run_filter(t, raw).bias_deg_s == 0.0)
    # and a commanded rotation while not idle is not absorbed
    raw2 = np.array([level(5.0 * tk, 5.0) for tk in t])
    assert np.all(run_filter(t, raw2, idle=np.zeros(len(t), bool)).bias_deg_s == 0.0)


def test_pid_and_mixer_follow_the_paper():
    cfg = PidConfig(kp=10.0, ki=2.0, kd=0.5)
    robot = load_robot(overrides={"controller.ki": 2.0})
    fw = Firmware(robot)
    fw.step(0.0, level(0.0), base_duty_pct=12.0, pitch_ref_deg=0.0)
    out = fw.step(0.01, level(1.0), base_duty_pct=12.0, pitch_ref_deg=0.0)
    e = out.pitch_est_deg
    assert out.u == pytest.approx(cfg.kp * e + cfg.ki * e * 0.01 + cfg.kd * e / 0.01)
    assert out.delta_pct == pytest.approx(out.u)
    assert out.duty_top_pct == pytest.approx(12.0 + out.u)
    assert out.duty_bot_pct == pytest.approx(12.0 - out.u)
    assert mix(-40.0, 12.0, 24.0, 24.0) == (-24.0, 0.0, 24.0)
    assert mix(10.0, 90.0, 100.0, 100.0) == (10.0, 100.0, 80.0)
    off = fw.step(0.02, level(1.0), base_duty_pct=12.0, pitch_ref_deg=0.0, pitch_control=False)
    assert off.u == 0.0 and off.duty_top_pct == 12.0 and fw.integral == 0.0
    assert fw.step(0.03, level(1.0), base_duty_pct=12.0, pitch_ref_deg=0.0, motors=False).duty_top_pct == 0.0


@pytest.mark.parametrize("tilt_gate_deg", [8.0, None])
def test_stepwise_and_array_drivers_are_identical(tilt_gate_deg):
    # tilt gate off: run_filter takes its fixed-bias recursion between the idle stretches; on: the core
    rng = np.random.default_rng(3)
    n = 3000
    t = np.cumsum(rng.uniform(0.010, 0.020, n))
    truth = 25.0 * np.sin(2 * np.pi * 0.5 * t)
    raw = np.array(
        [
            level(p, r, f)
            for p, r, f in zip(truth, rng.normal(0, 30, n), rng.uniform(0.8, 1.2, n), strict=True)
        ]
    )
    raw = np.round(raw + rng.normal(0, 200, raw.shape))
    ref = 10.0 * np.sin(2 * np.pi * 0.33 * t)
    idle = (t < 5.0) | ((t > 12.0) & (t < 13.0))  # a second idle stretch: the bias adapts again
    control = t > 8.0
    limits = np.where(t > 20.0, "exit", "swim")
    base = np.where(t > 10.0, 24.0, 12.0)
    robot = load_robot(overrides={"controller.tilt_gate_deg": 8.0, "controller.ki": 1.0})
    tr = run_firmware(
        t, raw, ref, robot, base_duty_pct=base, pitch_control=control, idle=idle, limits=limits,
        tilt_gate_deg=tilt_gate_deg,
    )  # fmt: skip
    fw = Firmware(robot, tilt_gate_deg=tilt_gate_deg)
    rows = [
        fw.step(
            t[k],
            raw[k],
            base_duty_pct=base[k],
            pitch_ref_deg=ref[k],
            pitch_control=bool(control[k]),
            limits=str(limits[k]),
            idle=bool(idle[k]),
        )
        for k in range(n)
    ]
    assert np.array_equal(tr.pitch_est_deg, [r.pitch_est_deg for r in rows])
    assert np.array_equal(tr.accel_used, [r.accel_used for r in rows])
    assert np.array_equal(tr.bias_deg_s, [r.bias_deg_s for r in rows])
    assert np.array_equal(tr.u, [r.u for r in rows])
    assert np.array_equal(tr.duty_top_pct, [r.duty_top_pct for r in rows])
    assert np.array_equal(tr.duty_bot_pct, [r.duty_bot_pct for r in rows])
    assert 0 < (~tr.accel_used).sum() < n  # both gates were exercised


@pytest.mark.parametrize("counts", [True, False])
def test_array_inputs_equal_the_scalar_inputs_bit_for_bit(counts):
    # run_filter's vectorised inputs must be the numbers Firmware.step computes, sample by sample
    rng = np.random.default_rng(7)
    raw = rng.normal(0.0, 1.5, (4000, 6))
    if counts:
        imu, raw = ImuMap(), np.round(raw * 9000.0)
    else:  # float inputs in g and deg/s, another axis map, column-major like attitude's body inputs
        imu, raw = ImuMap(1.0, 1.0, rate_index=3, rate_sign=1, x_index=1, x_sign=-1), np.asfortranarray(raw)
    rate, acc, fnorm = imu_inputs_array(raw, imu)
    scalar = np.array([imu_inputs(row, imu) for row in raw.tolist()])
    assert np.array_equal(rate, scalar[:, 0])
    assert np.array_equal(acc, scalar[:, 1])
    assert np.array_equal(fnorm, scalar[:, 2])


# ----------------------------------------------------------------------------- real pendulum
def _pendulum():
    raw = pd.read_csv(
        shared_file("realdata", "imu", "pendulum_segment1.csv"), sep=";", skiprows=2, header=None
    )
    peers = pd.read_csv(shared_file("realdata", "imu", "pendulum_segment1_peers.csv"))
    raw = raw.iloc[:, :14].to_numpy(dtype=float)
    t = raw[:, 0] - raw[0, 0]
    acc, gyro = raw[:, 5:8], raw[:, 8:11]
    # body axes (x, y, z) = sensor (y, z, x); swing about sensor z is body pitch
    counts = np.column_stack([acc[:, 1], acc[:, 2], acc[:, 0], gyro[:, 1], gyro[:, 2], gyro[:, 0]])
    return t, counts, peers


def _rmse_after_offset(est, truth, t):
    m = t >= 3.0
    d = est[m] - truth[m]
    d = d - d.mean()
    return float(np.sqrt(np.mean(d * d)))


def test_filter_on_real_pendulum_is_no_worse_than_published_peers():
    t, counts, peers = _pendulum()
    assert np.abs(t - peers["t_s"].to_numpy()).max() < 1e-9
    truth = peers["vicon_swing_deg"].to_numpy()
    # m/s² and rad/s in, so the "counts" scale is 9.80665 per g and pi/180 per deg/s. The pitch
    # sign of the peers (gyro-integrated about +z) makes the accelerometer pitch atan2(-x, z): a
    # mounting difference (the board turned 180 deg about z: -ax, +az, +gy, still right-handed),
    # set through the same ImuMap a robot config gives.
    robot = load_robot(overrides={"imu.accel_pitch_x": "-ax", "imu.pitch_rate_axis": "+gy"})
    imu = ImuMap.from_robot(robot)
    imu = ImuMap(
        9.80665,
        math.pi / 180.0,
        imu.rate_index,
        imu.rate_sign,
        imu.x_index,
        imu.x_sign,
        imu.z_index,
        imu.z_sign,
    )
    ours = run_filter(t, counts, imu=imu, cfg=FilterConfig.from_robot(robot)).pitch_est_deg
    ours_rmse = _rmse_after_offset(ours, truth, t)
    names = [
        "gyro_int_deg",
        "fusion_pitch_deg",
        "fusion_norej_pitch_deg",
        "ahrs_compl_pitch_deg",
        "ahrs_mahony_pitch_deg",
        "ahrs_madgwick_pitch_deg",
        "acc_only_pitch_deg",
    ]
    peer_rmse = {n: _rmse_after_offset(peers[n].to_numpy(), truth, t) for n in names}
    # the README's figures, recomputed here
    assert peer_rmse["ahrs_compl_pitch_deg"] == pytest.approx(1.55, abs=0.01)
    assert peer_rmse["fusion_pitch_deg"] == pytest.approx(1.84, abs=0.01)
    # no worse than any peer, within the README's noise level of 0.2 deg; better than most
    assert ours_rmse <= min(peer_rmse.values()) + 0.2, (ours_rmse, peer_rmse)
    assert sum(ours_rmse < v for v in peer_rmse.values()) >= 4, (ours_rmse, peer_rmse)
    # the peers file also holds a reference complementary filter with the firmware's settings
    # (tau 2 s, 0.15 g gate). It takes the accelerometer pitch as atan2(-x, sqrt(y² + z²)) where the
    # issue (and we) use atan2(x, z): 0.03 deg apart on this slightly non-planar swing ...
    reference = peers["ref_cf_tau2_gate015_pitch_deg"].to_numpy()
    assert np.abs(ours - reference).max() < 0.05
    # ... and identical once fed that pitch (fold y into z: same |f|, atan2(x, z') = its formula)
    folded = counts.copy()
    folded[:, 2] = np.hypot(counts[:, 1], counts[:, 2])
    folded[:, 1] = 0.0
    same = run_filter(t, folded, imu=imu, cfg=FilterConfig.from_robot(robot)).pitch_est_deg
    assert np.abs(same - reference).max() < 1e-4  # the reference is stored to 5 decimals
    # the |f| gate rejects nothing on this swing (the README's finding)
    assert run_filter(t, counts, imu=imu, cfg=FilterConfig.from_robot(robot)).accel_used.all()
