"""Motor electrics: closed-form cases, the bench calibration, the fast table, the shared bus, real data."""

from __future__ import annotations

import importlib.util
import math
import sys
from pathlib import Path

import numpy as np
import pytest
from conftest import shared_file
from scipy.optimize import brentq, least_squares

from trackkit.config import Motor, Propeller, load_robot
from trackkit.errors import InputError
from trackkit.motor import (
    COPPER_30AWG_OHM_PER_M,
    Bus,
    DCMotor,
    DriveTable,
    Supply,
    bollard,
    drive_table,
    fit_motor,
    operating_points,
    robot_drive,
)
from trackkit.propeller import G_M_S2, solve_operating_points

PROP = Propeller(3, 20.0, 0.6, 0.40)
MOTOR = DCMotor(kt_nm_per_a=5.0e-4, resistance_ohm=1.5, no_load_current_a=0.1)
ELECTRIC = {"supply.thrust_model": "electric"}

REPO_DIR = Path(__file__).resolve().parents[1]


# ----------------------------------------------------------------------------- closed form
def test_stall_current_is_v_over_r_and_no_load_speed_is_v_minus_i0r_over_ke():
    v = 4.0
    # A propeller so big the shaft barely turns: the current tends to V / R.
    near_stall = bollard(Propeller(3, 400.0, 0.6, 0.40), MOTOR, v)
    assert near_stall.rpm < 0.005 * MOTOR.no_load_rpm(v)
    assert near_stall.current_a == pytest.approx(v / MOTOR.resistance_ohm, rel=0.005)
    # A propeller so small it barely loads the motor: the speed tends to (V - I0 R) / Ke.
    near_free = bollard(Propeller(3, 2.0, 0.6, 0.40), MOTOR, v)
    w0 = (v - MOTOR.no_load_current_a * MOTOR.resistance_ohm) / MOTOR.kt_nm_per_a
    assert near_free.rpm == pytest.approx(w0 * 60 / (2 * math.pi), rel=0.005)
    assert near_free.current_a == pytest.approx(MOTOR.no_load_current_a, rel=0.03)
    line = MOTOR.torque_line(v)
    assert line.stall_torque_mNm == pytest.approx(1e3 * 5e-4 * (v / 1.5 - 0.1), rel=1e-12)


def test_power_balance_electrical_in_equals_shaft_plus_copper_plus_friction():
    rng = np.random.default_rng(11)
    volts = rng.uniform(0.5, 16.0, 300)
    va = rng.uniform(0.0, 6.0, 300)
    s = operating_points(PROP, MOTOR, volts, va)
    on = s["torque_nm"] > 0  # powered (freewheeling points have no shaft torque)
    assert on.sum() > 250
    i, w, q = s["current_a"][on], s["rpm"][on] * 2 * math.pi / 60, s["torque_nm"][on]
    kt, r, i0 = MOTOR.kt_nm_per_a, MOTOR.resistance_ohm, MOTOR.no_load_current_a
    np.testing.assert_allclose(volts[on] * i, w * q + i * i * r + w * kt * i0, rtol=1e-7)
    # and the armature equation V = I R + Ke w itself
    np.testing.assert_allclose(volts[on], i * r + kt * w, rtol=1e-7)


def test_coasting_motor_draws_nothing_and_the_propeller_freewheels():
    s = operating_points(PROP, MOTOR, [0.0, 0.04, 3.7], [1.0, 0.0, 60.0])
    # below I0 R the winding's (V - Ke w) / R is all it draws; back-EMF above the voltage: nothing
    assert s["current_a"][0] == 0.0 and s["current_a"][2] == 0.0
    assert 0.0 < s["current_a"][1] <= MOTOR.no_load_current_a
    assert np.all(s["torque_nm"] == 0) and s["thrust_n"][0] < 0 and s["thrust_n"][2] < 0
    assert s["rpm"][1] == 0.0  # 0.04 V cannot overcome the friction (I0 R = 0.15 V)


def test_nominal_motor_is_the_papers_duty_scaled_line():
    robot = load_robot()
    nominal = DCMotor.nominal(robot.motor)
    va = np.linspace(0.0, 2.5, 11)
    for duty in (0.12, 0.24, 0.6, 1.0):
        old = solve_operating_points(va, duty, propeller=PROP, motor=robot.motor)
        new = operating_points(PROP, nominal, duty * robot.motor.voltage_v, va)
        np.testing.assert_allclose(new["thrust_n"], old["thrust_n"], rtol=1e-9)
        np.testing.assert_allclose(new["rpm"], old["rpm"], rtol=1e-9)


def test_bad_motor_and_missing_constants_are_input_errors():
    with pytest.raises(InputError, match="expected kt > 0"):
        DCMotor(0.0, 1.0, 0.0)
    with pytest.raises(InputError, match="kt_mNm_per_a and winding_resistance_ohm"):
        DCMotor.from_config(Motor("8520", 1.8, 45000.0))
    with pytest.raises(InputError, match="positive voltage"):
        bollard(PROP, MOTOR, -1.0)
    with pytest.raises(InputError, match="winding_resistance_ohm"):
        load_robot(overrides={"motor.winding_resistance_ohm": -1.0})


# ----------------------------------------------------------------------------- calibration
def _make_dyno():
    spec = importlib.util.spec_from_file_location("make_dyno", REPO_DIR / "datasets" / "make_dyno.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules["make_dyno"] = module
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="module")
def session_runs():
    from trackkit.dyno import analyse_session

    return [r.to_dict() for r in analyse_session(REPO_DIR / "datasets" / "dyno" / "session.toml").runs]


def test_fit_recovers_the_generators_motor_and_robot_toml_holds_the_fit(session_runs):
    fit = fit_motor(session_runs, resistance_from=["B3_D20.csv"])
    gen = _make_dyno()
    # the session's currents were made as I = I0 + Q / kt: the fit recovers both from the logs
    assert fit.kt_nm_per_a == pytest.approx(gen.motor_kt_nm_a(), rel=0.01)
    assert fit.no_load_current_a == pytest.approx(gen.I0_A, abs=0.015)
    m = load_robot().motor
    assert m.kt_mNm_per_a == pytest.approx(fit.kt_nm_per_a * 1e3, rel=1e-3)
    assert m.winding_resistance_ohm == pytest.approx(fit.resistance_ohm, rel=1e-3)
    assert m.no_load_current_a == pytest.approx(fit.no_load_current_a, rel=1e-3)
    assert fit.runs_r == ("B3_D20.csv",) and len(fit.runs_kt) == 6


def test_calibrated_motor_explains_the_issues_two_numbers(session_runs):
    robot = load_robot()
    fitted = DCMotor.from_config(robot.motor)
    nominal = DCMotor.nominal(robot.motor)
    b3 = next(r for r in session_runs if r["file"] == "B3_D20.csv")
    v = b3["voltage_v"]
    # the nominal line at the bench voltage overshoots (~104 gf) and its ideal motor under-draws
    assert bollard(PROP, nominal, v).thrust_gf == pytest.approx(104, abs=3)
    assert bollard(PROP, nominal, 3.7).current_a == pytest.approx(1.85, abs=0.02)
    # the fitted motor at the same voltage: the measured 79.5 gf at 2.96 A
    op = bollard(PROP, fitted, v)
    assert op.thrust_gf == pytest.approx(b3["thrust_gf"], rel=0.01)
    assert op.current_a == pytest.approx(b3["current_a"], rel=0.01)


# ----------------------------------------------------------------------------- fast table and bus
def test_drive_table_interpolates_the_exact_solution_and_is_exact_beyond_its_grid():
    table = DriveTable(PROP, MOTOR, voltage_max_v=17.0)
    rng = np.random.default_rng(4)
    volts = rng.uniform(0.3, 17.0, 200)
    va = rng.uniform(0.0, 8.0, 200)
    exact = operating_points(PROP, MOTOR, volts, va)
    got = np.array([table.lookup(v, a)[:2] for v, a in zip(volts, va, strict=True)])
    full = bollard(PROP, MOTOR, 17.0)
    assert np.max(np.abs(got[:, 0] - exact["thrust_n"])) < 2e-3 * full.thrust_gf * G_M_S2 / 1000
    assert np.max(np.abs(got[:, 1] - exact["current_a"])) < 2e-3 * full.current_a
    # no clamp: beyond 8 m/s the torque match is solved, and thrust keeps falling through 3 and 8 m/s
    for speed in (9.0, 25.0):
        assert table.lookup(12.0, speed)[0] == pytest.approx(
            float(operating_points(PROP, MOTOR, 12.0, speed)["thrust_n"])
        )
    speeds = np.linspace(0.0, 12.0, 97)
    thrust = [table.lookup(12.0, s)[0] for s in speeds]
    assert np.all(np.diff(thrust) < 0)


def test_supply_loop_resistance_is_the_two_conductors_of_30_awg():
    supply = Supply.from_robot(load_robot())
    assert supply.tether_resistance_ohm == pytest.approx(2 * 1.0 * COPPER_30AWG_OHM_PER_M)
    assert COPPER_30AWG_OHM_PER_M == pytest.approx(0.3386)
    assert supply.time_constant_ms == pytest.approx(0.677, abs=1e-3)  # far under the 10 ms loop tick
    # ripple at full load and 50 % duty, 20 kHz, 1000 uF: ~0.07 V on a 16 V bus
    assert supply.ripple_v(5.5, 0.5) == pytest.approx(5.5 * 0.25 / (2e4 * 1e-3))


def test_bus_solves_the_sag_equation_with_both_motors():
    robot = load_robot(overrides=ELECTRIC)
    supply, motor = robot_drive(robot)
    table = drive_table(robot)
    cases = [((0.0, 0.0), (1.0, 1.0)), ((0.4, 0.5), (0.24, 0.6)), ((1.0, 0.2), (0.7, 0.0))]
    for va, duty in cases:
        bus = Bus(supply, table)
        thrusts = bus.thrusts_n(va, duty)

        def residual(v, va=va, duty=duty):
            load = supply.logic_power_w / v
            for a, d in zip(va, duty, strict=True):
                if d > 0:
                    load += d * float(operating_points(PROP, motor, d * v, a)["current_a"])
            return v - supply.voltage_v + supply.tether_resistance_ohm * load

        v_exact = brentq(residual, 1.0, supply.voltage_v)
        assert bus.voltage_v == pytest.approx(v_exact, abs=0.01)
        for a, d, t in zip(va, duty, thrusts, strict=True):
            want = float(operating_points(PROP, motor, d * v_exact, a)["thrust_n"]) if d > 0 else 0.0
            assert t == pytest.approx(want, rel=3e-3, abs=1e-6)
    # the two motors sag the bus together: each gives less than when alone
    alone = Bus(supply, table).pair_n(0.0, 1.0, 0.0, 0.0)
    both = Bus(supply, table).pair_n(0.0, 1.0, 0.0, 1.0)
    assert both[0] == both[1] < 0.97 * alone[0]
    # the unrolled pair equals the general call
    assert Bus(supply, table).pair_n(0.4, 0.24, 0.5, 0.6) == pytest.approx(
        Bus(supply, table).thrusts_n((0.4, 0.5), (0.24, 0.6)), rel=1e-9
    )


def test_without_tether_the_bus_is_the_supply():
    robot = load_robot(overrides=ELECTRIC | {"tether.resistance_ohm_per_m": 0.0})
    bus = Bus(*robot_drive(robot)[:1], drive_table(robot))
    bus.pair_n(0.0, 1.0, 0.0, 1.0)
    assert bus.voltage_v == robot.supply.voltage_v


def test_simulator_thrusters_share_the_bus_and_are_deterministic():
    from sim2d.thrusters import ElectricThrusters

    th = ElectricThrusters(load_robot(overrides=ELECTRIC))
    seq = [(0.1 * k, 0.24 + 0.01 * k, 0.1 * k, 0.2) for k in range(20)]
    a, b = th.pair(), th.pair()
    assert [a(*x) for x in seq] == [b(*x) for x in seq]
    assert th.thrust_n(0.0, 0.0) == 0.0 and th.thrust_n(0.0, 1.0) > th.pair()(0.0, 1.0, 0.0, 1.0)[0]
    assert th.current_a(0.0, 1.0) > 0 and th.motor_slope_nm_s > 0


# ----------------------------------------------------------------------------- real data
def test_real_thrust_stand_current_from_torque_and_speed_by_the_loss_model():
    """RCbenchmark 2020 log (a brushless motor on an ESC): current predicted on held-out steps.

    The ESC's duty is not logged, so only the bus power is modelled:
    ``V I = R I_ph² + ω K_t I_ph`` with ``I_ph = Q / K_t + I_0`` (this module's
    motor with its PWM averaging), fitted on the even steps, predicting the odd
    ones. ``K_t`` is bounded by ``K_e ω <= V`` (duty <= 1).
    """
    from trackkit.io.dyno import read_rcbenchmark

    d = read_rcbenchmark(shared_file("realdata", "dyno", "rcb_StepsTest_2020-05-22_102946.csv")).data
    w = d["rpm_electrical"].to_numpy() * 2 * math.pi / 60
    q = d["mech_power_w"].to_numpy() / w  # the logged torque is rounded to 0.1 mN·m
    v, i = d["voltage_v"].to_numpy(), d["current_a"].to_numpy()

    def predict(p, sel):
        motor = DCMotor(*p)
        i_ph = motor.current_a(q[sel])
        return (motor.resistance_ohm * i_ph**2 + w[sel] * motor.kt_nm_per_a * i_ph) / v[sel]

    train = np.arange(len(d)) % 2 == 0
    fit = least_squares(
        lambda p: predict(p, train) / i[train] - 1,
        [0.002, 0.2, 0.5],
        bounds=([1e-5, 1e-4, 0.0], [float(np.min(v / w)), 10.0, 5.0]),
    )
    err = predict(fit.x, ~train) / i[~train] - 1
    assert np.sqrt(np.mean(err**2)) < 0.08  # measured: 4.3 % RMS on the ten held-out steps
    lossless = w[~train] * q[~train] / v[~train] / i[~train] - 1
    assert np.sqrt(np.mean(lossless**2)) > 0.5  # shaft power alone misses by ~66 %


def test_world_drives_both_thrusters_through_one_bus():
    from sim2d.thrusters import ElectricThrusters
    from sim2d.world import World

    robot = load_robot(overrides=ELECTRIC)
    th = ElectricThrusters(robot)
    world = World(robot, th, mount="bench", z_mm=-200.0)
    world.duty_top, world.duty_bot = 0.5, 0.3
    for _ in range(5):
        world.step(0.002)
    want = th.pair()(0.0, 0.5, 0.0, 0.3)
    assert world.thrust_top_n == pytest.approx(want[0], rel=1e-6)
    assert world.thrust_bot_n == pytest.approx(want[1], rel=1e-6)
    # the bottom motor's load sags the top one's voltage: less than it gets alone
    assert world.thrust_top_n < th.thrust_n(0.0, 0.5)


def test_current_limited_supply_folds_back_to_its_limit():
    robot = load_robot(overrides=ELECTRIC | {"supply.current_limit_a": 5.0})
    supply, motor = robot_drive(robot)
    bus = Bus(supply, drive_table(robot))
    free = Bus(robot_drive(load_robot(overrides=ELECTRIC))[0], drive_table(robot))
    limited = bus.pair_n(0.0, 1.0, 0.0, 1.0)
    unlimited = free.pair_n(0.0, 1.0, 0.0, 1.0)
    assert bus.current_limited and not free.current_limited
    supply_current = sum(bus.currents_a) + supply.logic_power_w / bus.voltage_v
    assert supply_current == pytest.approx(5.0, abs=0.01)
    assert bus.voltage_v < free.voltage_v and limited[0] < unlimited[0]
    # at 24 % the load stays under the limit: constant voltage, the same as without a limit
    assert bus.pair_n(0.0, 0.24, 0.0, 0.24) == pytest.approx(free.pair_n(0.0, 0.24, 0.0, 0.24), rel=1e-6)
    assert not bus.current_limited
    with pytest.raises(InputError, match="current_limit_a"):
        load_robot(overrides={"supply.current_limit_a": 0.0})


def test_real_bench_supply_is_constant_voltage_then_current_limited():
    """RCbenchmark 1520 log at 11.1 V: a stiff source up to ~10.4 A, then a current limit (CC fold-back)."""
    from trackkit.io.dyno import read_rcbenchmark

    d = read_rcbenchmark(shared_file("realdata", "dyno", "rcb1520_strawson_a1_11.csv")).data
    i, v = d["current_a"].to_numpy(), d["voltage_v"].to_numpy()
    cc = i > 0.99 * i.max()
    assert cc.sum() == 2  # the last two steps (1905 and 2000 us)
    slope, v0 = np.polyfit(i[~cc], v[~cc], 1)
    assert np.max(np.abs(v0 + slope * i[~cc] - v[~cc])) < 0.05  # one source resistance explains the sag
    assert 0.0 < -slope < 0.05  # ~0.03 ohm of source and leads
    # at the limit: the current holds within 1 % while the voltage falls by more than 1 V
    assert np.ptp(i[cc]) < 0.01 * i.max() and np.ptp(v[cc]) > 1.0
