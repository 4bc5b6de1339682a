"""Yaw: the firmware's yaw loop, the rudder model, the yaw degree of freedom, turning and exit yaw."""

import math

import numpy as np
import pytest

from sim2d.runner import simulate
from sim2d.yaw import (
    YawDof,
    rudder_cn_table,
    rudder_moment_nm,
    rudder_normal_coefficient,
    yaw_coefficients,
)
from trackkit.config import load_protocol, load_robot
from trackkit.control import Firmware, YawConfig, YawLoop, rudder_pwm, run_yaw
from trackkit.errors import InputError


def gyro_z(rate_deg_s: float) -> tuple[int, int, int, int, int, int]:
    return (0, 0, 16384, 0, 0, round(rate_deg_s * 131.0))


def test_constant_yaw_rate_integrates_to_rate_times_time():
    robot = load_robot()
    loop = YawLoop(robot)
    t = np.arange(0, 201) * 0.01
    yaw = [loop.step(0.01 if k else 0.0, gyro_z(10.0), idle=False, enabled=False, yaw_ref_deg=0.0)[0]
           for k in range(len(t))]  # fmt: skip
    assert yaw[0] == 0.0
    assert np.allclose(yaw, 10.0 * t, atol=1e-9)  # 1310 counts = 10 deg/s exactly
    # the axis and sign come from robot.imu.yaw_rate_axis: a board mounted with its x up and y forward
    mount = {"imu.accel_pitch_x": "+ay", "imu.accel_pitch_z": "+ax", "imu.pitch_rate_axis": "-gz",
             "imu.yaw_rate_axis": "+gx"}  # fmt: skip
    remounted = YawLoop(load_robot(overrides=mount))
    remounted.step(0.0, (0, 0, 0, -1310, 0, 1310), idle=False, enabled=False, yaw_ref_deg=0.0)
    yaw = remounted.step(0.01, (0, 0, 0, -1310, 0, 1310), idle=False, enabled=False, yaw_ref_deg=0.0)[0]
    assert yaw == pytest.approx(-0.1)
    with pytest.raises(InputError, match="yaw_rate_axis"):
        load_robot(overrides={"imu.yaw_rate_axis": "-gz"})
    # while idle the bias adapts, so a constant rate is absorbed
    idle = YawLoop(robot)
    for k in range(3000):
        idle.step(0.01 if k else 0.0, gyro_z(2.0), idle=True, enabled=False, yaw_ref_deg=0.0)
    assert idle.bias_deg_s == pytest.approx(2.0 * (1 - (1 - 0.1 * 0.01) ** 2999), rel=1e-9)


def test_rudder_pwm_sign_saturation_dead_band_and_off():
    cfg = YawConfig(kp=5.0, pwm_max_pct=80.0, dead_band_pct=3.0)
    assert rudder_pwm(10.0, cfg) == -10.0  # yawed left of the target -> rudder right
    assert rudder_pwm(-10.0, cfg) == 10.0
    assert rudder_pwm(500.0, cfg) == -80.0 and rudder_pwm(-500.0, cfg) == 80.0
    assert rudder_pwm(2.0, cfg) == 0.0
    assert rudder_pwm(50.0, cfg, enabled=False) == 0.0


def test_yaw_pid_on_the_plant_drives_the_error_down():
    """Closed loop with true yaw feedback: a 10 deg initial error decays; open loop it does not."""
    robot = load_robot()
    cfg = YawConfig.from_robot(robot)
    finals = {}
    for enabled in (True, False):
        dof = YawDof(robot, yaw_deg=10.0)
        loop = YawLoop(robot)
        loop.yaw_deg = 10.0
        for k in range(100):  # 1 s at 100 Hz, 0.5 m/s forward
            rate = math.degrees(dof.r_rad_s)
            dt = 0.01 if k else 0.0
            _, u, pwm = loop.step(dt, gyro_z(rate), idle=False, enabled=enabled, yaw_ref_deg=0.0)
            if k == 1 and enabled:  # first P step: e = +10 deg -> rudder to the right (negative PWM)
                assert pwm < 0.0 and u > 0.0
            dof.rudder_pwm_pct = pwm
            for _ in range(5):
                dof.step(0.002, 0.5, 1.0, 1.0, 0.0, 0.0)
        finals[enabled] = math.degrees(dof.psi_rad)
    assert abs(finals[True]) < 2.0 < abs(finals[False])
    assert cfg.kp > 0


def test_rudder_cn_table_sign_monotonic_and_small_angle_slope():
    robot = load_robot()
    table = rudder_cn_table(robot)
    deg = [d for d, _ in table]
    cn = [c for _, c in table]
    assert deg == [0, 10, 20, 30, 40, 50, 60] and cn[0] == 0.0
    assert all(b > a for a, b in zip(cn, cn[1:], strict=False))  # paper: monotonic over +-60 deg
    yc = yaw_coefficients(robot)
    # odd: a negative deflection gives the opposite moment and lateral force
    f_pos, m_pos = rudder_moment_nm(yc, math.radians(20), math.radians(20), 100.0)
    f_neg, m_neg = rudder_moment_nm(yc, math.radians(-20), math.radians(-20), 100.0)
    assert m_pos > 0 and f_pos < 0  # trailing edge to +y: force to -y at the tail, nose turns to +y
    assert m_neg == pytest.approx(-m_pos) and f_neg == pytest.approx(-f_pos)
    # small-angle slope in closed form: (pi AR / 2) A_r (hinge lever + c/4) / (A_f L)
    ar = robot.rudder.height_mm / robot.rudder.length_mm
    lever_m = (robot.body.com_from_ref_mm[0] - robot.thrusters.x_mm + robot.rudder.length_mm / 4) * 1e-3
    slope = 0.5 * math.pi * ar * yc.rudder_area_m2 * lever_m / (yc.frontal_area_m2 * yc.overall_length_m)
    small = rudder_cn_table(robot, [0.05])[0][1] / math.radians(0.05)
    assert small == pytest.approx(slope, rel=0.01)
    assert rudder_normal_coefficient(math.pi / 2, ar, 1.17) == pytest.approx(1.17)
    # a tabulated C_N (a digitised Fig. 4E) replaces the estimate exactly
    digitised = {"rudder.cn_deflection_deg": [0.0, 30.0, 60.0], "rudder.cn_yaw": [0.0, 0.1, 0.3]}
    tab = load_robot(overrides=digitised)
    assert [round(c, 9) for _, c in rudder_cn_table(tab, [0, 15, 30, 60])] == [0.0, 0.05, 0.1, 0.3]


def test_gearmotor_balance_and_passive_realignment():
    robot = load_robot()
    held = {}
    for speed in (0.3, 1.5):
        dof = YawDof(robot)
        dof.rudder_pwm_pct = 30.0
        dof.r_rad_s = 0.0
        for _ in range(200):
            dof.step(0.002, speed, 1.0, 1.0, 0.0, 0.0)
            dof.r_rad_s = dof.v_m_s = 0.0  # hold the body: the rudder alone
        held[speed] = math.degrees(dof.delta_rad)
    assert 0 < held[1.5] < held[0.3] <= 60.0  # the same torque holds less deflection in faster flow
    dof.rudder_pwm_pct = 0.0
    for _ in range(200):
        dof.step(0.002, 1.5, 1.0, 1.0, 0.0, 0.0)
        dof.r_rad_s = dof.v_m_s = 0.0
    assert abs(math.degrees(dof.delta_rad)) < 0.1  # no PWM: the flow realigns it


def test_torque_imbalance_yaws_with_the_configured_sign():
    robot = load_robot()
    for sign in (1, -1):
        dof = YawDof(load_robot(overrides={"yaw.reaction_yaw_sign": sign}))
        for _ in range(100):
            dof.step(0.002, 1.0, 1.0, 1.0, 0.2e-3, 0.3e-3)  # lower thruster stronger
        assert math.copysign(1, dof.r_rad_s) == sign
    assert yaw_coefficients(robot).reaction_gain == pytest.approx(31.5 / 10.0)


def test_turn_trial_top_view_metrics_match_the_simulated_rate():
    res = simulate(load_protocol("turn"), load_robot())
    d = res.track.data
    assert res.track.meta.view == "top"
    assert {"x_mm", "y_mm", "heading_deg", "turn_rate_deg_s"} <= set(d.columns)
    rate = res.metrics["max_turn_rate_deg_s"]
    # the top-view analysis (smoothed heading) finds the simulator's own peak rate
    assert rate == pytest.approx(res.truth["max_turn_rate_deg_s"], rel=0.03)
    turn = d[d["phase"] == "TURN"]
    assert turn["rudder_pct"].iloc[5:].eq(100.0).all()  # the yaw-target step saturates the rudder
    # steady turn: rate = speed / radius of the path (kinematics of the written track)
    last = turn.iloc[-50:]
    r_rad_s = np.radians(last["turn_rate_deg_s"].mean())
    radius_m = res.metrics["min_turn_radius_bl"] * 0.065
    assert last["speed_m_s"].mean() / r_rad_s >= radius_m * 0.95
    assert rate > 100.0  # a turn, not a drift (the paper's 209 deg/s is scored in `sim paper`)


def test_exit_yaw_loop_on_is_smaller_than_loop_off():
    from sim2d.yaw_report import exit_yaw_trials

    trials = exit_yaw_trials(n=2)
    on = [abs(r["yaw_at_apex_deg"]) for r in trials["loop_on"]]
    off = [abs(r["yaw_at_apex_deg"]) for r in trials["loop_off"]]
    assert max(on) < min(off) / 3
    assert max(on) <= 6.0
    # the seeds differ (IMU noise/bias, initial yaw): not one trial repeated
    assert len({round(r["yaw_at_apex_deg"], 6) for r in trials["loop_on"]}) == 2


def test_replay_of_simulated_telemetry_reproduces_the_rudder_command(tmp_path):
    from sim2d.runner import write_outputs
    from trackkit.analysis.replay import replay
    from trackkit.io.telemetry import read_telemetry

    robot = load_robot()
    protocol = load_protocol("water_exit")
    res = simulate(protocol, robot, seed=3)
    write_outputs(res, tmp_path)
    log = read_telemetry(tmp_path / "telemetry.csv", robot)
    rep = replay(log, robot, protocol=protocol)
    assert np.abs(log.column("rudder_pct")).max() > 1.0  # the loop did command the rudder
    assert rep["rudder_max_diff_pct"] <= 0.006  # the log's 2-decimal rounding
    # the gyro-integrated yaw follows the simulated yaw (bias 0.2 deg/s over ~1 s, filter lag)
    # until re-entry, where the tail-first flip saturates the gyro (docs/sim2d.md, known limits)
    est = rep.trace["yaw_est_deg"]
    before = log.t_s < res.events["reentry_s"]
    assert np.abs(est - res.track.column("yaw_deg"))[before].max() < 1.0
    # stepwise firmware == whole-log replay, bit for bit
    fw = Firmware(robot)
    raw = np.column_stack([log.column(c) for c in ("ax_counts", "ay_counts", "az_counts", "gx_counts",
                                                   "gy_counts", "gz_counts")]).astype(int)  # fmt: skip
    on = np.array([protocol.find_phase(p).rudder for p in log.data["phase"]])
    steps = [fw.step(float(t), raw[k], base_duty_pct=0.0, pitch_ref_deg=0.0, rudder=bool(on[k])).rudder_pct
             for k, t in enumerate(log.t_s)]  # fmt: skip
    assert np.array_equal(steps, run_yaw(log.t_s, raw, robot, rudder=on).rudder_pct)


def test_a_copied_firmware_has_its_own_yaw_state():
    import copy

    fw = Firmware(load_robot())
    fw.step(0.0, gyro_z(10.0), base_duty_pct=0.0, pitch_ref_deg=0.0, rudder=True)
    preview = copy.copy(fw)
    preview.step(0.01, gyro_z(10.0), base_duty_pct=0.0, pitch_ref_deg=0.0, rudder=True)
    assert preview.yaw.yaw_deg == pytest.approx(0.1) and fw.yaw.yaw_deg == 0.0
    assert fw.step(0.01, gyro_z(10.0), base_duty_pct=0.0, pitch_ref_deg=0.0, rudder=True).yaw_est_deg == 0.1


@pytest.mark.parametrize(
    ("override", "message"),
    [
        ({"yaw.reaction_yaw_sign": 2}, "reaction_yaw_sign 1 or -1"),
        ({"rudder.response_time_s": 0.0}, "rudder.response_time_s"),
        ({"controller.yaw.pwm_max_pct": 150.0}, "controller.yaw.pwm_max_pct"),
        ({"rudder.cn_deflection_deg": [0.0, 30.0]}, "both cn_deflection_deg and cn_yaw"),
    ],
)
def test_bad_yaw_config_is_one_line_input_error(override, message):
    with pytest.raises(InputError, match=message) as err:
        load_robot(overrides=override)
    assert "\n" not in str(err.value)
