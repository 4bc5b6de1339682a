"""sim2d physics against closed-form results (hover, tilt, pitch period, terminal speed, ballistics)."""

import math

import numpy as np
import pytest

from sim2d.fluid import fluid_coefficients
from sim2d.hull import clip_below, pitch_inertia_kg_m2, submergence_table
from sim2d.thrusters import ConstantThrust
from sim2d.world import World
from trackkit.config import load_robot
from trackkit.geometry import hull_outline_mm

G = 9.80665
# closed-form checks of the hull and the integrator: no tether (its force is tested in test_sim_tether.py)
NO_TETHER = {"tether.enabled": False}
TILT_DEG = math.degrees(math.atan2(0.7, 1.7))  # CoB 0.7 mm forward, 1.7 mm above the CoM


def run(world: World, seconds: float, dt: float = 0.002):
    out = []
    for _ in range(int(round(seconds / dt))):
        world.step(dt)
        out.append(world.state())
    return out


def test_submergence_table_matches_exact_clipping():
    robot = load_robot(overrides=NO_TETHER)
    tab = submergence_table(robot.hull.side)
    poly = hull_outline_mm(robot.hull.side, 120)
    rng = np.random.default_rng(1)
    for _ in range(300):
        theta, level = rng.uniform(-4, 4), rng.uniform(-40, 40)
        area, centroid = clip_below(poly, theta, level)
        a2, cx, cz = tab.lookup(theta, level)
        assert abs(area - a2) < 0.003 * tab.area_mm2
        if area > 100:
            assert math.hypot(centroid[0] - cx, centroid[1] - cz) < 0.4


def test_buoyancy_is_continuous_through_the_surface():
    tab = submergence_table(load_robot(overrides=NO_TETHER).hull.side)
    levels = np.linspace(-40, 40, 2001)
    frac = np.array([tab.lookup(0.7, lv)[0] for lv in levels]) / tab.area_mm2
    assert frac[0] == 0.0 and frac[-1] == 1.0
    assert np.all(np.diff(frac) >= -1e-9) and np.abs(np.diff(frac)).max() < 0.01


def test_neutral_hover_drift_is_zero_over_10_s():
    robot = load_robot(overrides=NO_TETHER)
    # released level, 22 deg off its static tilt: it swings, but the CoM stays put
    world = World(robot, ConstantThrust(0.0), z_mm=-200.0, pitch_deg=0.0)
    com0 = world.state()
    states = run(world, 10.0)
    drift = max(math.hypot(s.com_x_mm - com0.com_x_mm, s.com_z_mm - com0.com_z_mm) for s in states)
    assert drift < 0.05  # mm over 10 s
    assert np.ptp([s.pitch_deg for s in states]) > 20.0
    # released at the static tilt: nothing moves at all
    world = World(robot, ConstantThrust(0.0), z_mm=-200.0, pitch_deg=TILT_DEG)
    com0 = world.state()
    states = run(world, 10.0)
    assert abs(states[-1].pitch_deg - TILT_DEG) < 0.01 and abs(states[-1].com_z_mm - com0.com_z_mm) < 0.01
    # pymunk-7 trap: our velocity_func never leaves forces behind in body.force
    assert tuple(world.body.force) == (0.0, 0.0) and world.body.torque == 0.0


def test_static_nose_up_tilt_from_cob_offset():
    robot = load_robot(overrides={**NO_TETHER, "hydro.pitch_damping_linear_nm_s": 3e-4})
    world = World(robot, ConstantThrust(0.0), mount="pivot", z_mm=-200.0, pitch_deg=0.0)
    states = run(world, 6.0)
    assert abs(states[-1].pitch_deg - TILT_DEG) < 0.1
    assert abs(TILT_DEG - 22.38) < 0.01


@pytest.mark.parametrize("added", [0.0, 1.0])
def test_small_angle_restoring_pitch_period(added):
    robot = load_robot(
        overrides={
            **NO_TETHER,
            "hydro.pitch_damping_linear_nm_s": 0.0,
            "hydro.crossflow_cd": 0.0,
            "hydro.added_mass_scale": added,
            "hydro.added_inertia_pitch_kg_m2": 4e-6,
        }
    )
    world = World(robot, ConstantThrust(0.0), mount="pivot", z_mm=-200.0, pitch_deg=TILT_DEG + 2.0)
    dt = 0.001
    states = run(world, 5.0, dt)
    dev = np.array([s.pitch_deg for s in states]) - TILT_DEG
    t = dt * np.arange(1, len(dev) + 1)
    down = np.flatnonzero((dev[:-1] > 0) & (dev[1:] <= 0))
    tc = t[down] + dt * dev[down] / (dev[down] - dev[down + 1])
    period = float(np.mean(np.diff(tc)))
    inertia = pitch_inertia_kg_m2(robot) + fluid_coefficients(robot).added_pitch_kg_m2
    lever_m = math.hypot(0.7, 1.7) * 1e-3
    expected = 2 * math.pi * math.sqrt(inertia / (robot.body.mass_g / 1000 * G * lever_m))
    assert period == pytest.approx(expected, rel=0.01)
    assert abs(dev).max() < 2.05  # no damping: the amplitude stays


@pytest.mark.parametrize("added_mass_scale", [0.0, 1.0, 20.0])
def test_terminal_speed_under_constant_thrust(added_mass_scale):
    # scale 20: added mass 3x the body's; a lagged -X du/dt force would blow up, the solved one follows
    # symmetric body: CoB straight above the CoM, thrusters symmetric about it, level run
    robot = load_robot(
        overrides={
            **NO_TETHER,
            "body.com_from_ref_mm": [-0.5, 0.0],
            "body.cob_from_com_mm": [0.0, 1.7],
            "hydro.added_mass_scale": added_mass_scale,
        }
    )
    thrust_n = 0.05  # per thruster
    world = World(robot, ConstantThrust(thrust_n), z_mm=-500.0)
    world.duty_top = world.duty_bot = 1.0
    dt = 0.001
    states = run(world, 4.0, dt)
    fc = fluid_coefficients(robot)
    k = fc.drag_water_n_s2_m2 * fc.cd(0.0)  # hull + appendages
    v_term = math.sqrt(2 * thrust_n / k)
    mass = robot.body.mass_g / 1000 + fc.added_surge_kg
    tau = mass / (k * v_term)  # v(t) = v_t tanh(t / tau)
    v = np.array([s.vx_m_s for s in states])
    t = dt * np.arange(1, len(v) + 1)
    assert v[-1] == pytest.approx(v_term * math.tanh(t[-1] / tau), rel=0.002)
    i = int(round(tau / dt)) - 1
    assert v[i] == pytest.approx(v_term * math.tanh(t[i] / tau), rel=0.01)
    assert max(abs(s.vz_m_s) for s in states) < 1e-6 and max(abs(s.pitch_deg) for s in states) < 1e-6


def test_added_mass_slows_the_acceleration():
    base = {"body.com_from_ref_mm": [-0.5, 0.0], "body.cob_from_com_mm": [0.0, 1.7]}
    speeds = []
    for scale in (0.0, 1.0):
        world = World(
            load_robot(overrides={**NO_TETHER, **base, "hydro.added_mass_scale": scale}),
            ConstantThrust(0.05),
            z_mm=-500,
        )
        world.duty_top = world.duty_bot = 1.0
        speeds.append(run(world, 0.1, 0.001)[-1].vx_m_s)
    mass = 0.034
    added = fluid_coefficients(load_robot(overrides=NO_TETHER)).added_surge_kg
    assert speeds[0] / speeds[1] == pytest.approx((mass + added) / mass, rel=0.02)


def _flight(rho_air: float):
    robot = load_robot(overrides={**NO_TETHER, "hydro.rho_air_kg_m3": rho_air})
    world = World(robot, ConstantThrust(0.0), z_mm=300.0, pitch_deg=55.0, speed_m_s=2.5)
    dt = 0.0005
    z0, x0 = world.state().com_z_mm, world.state().com_x_mm
    states = run(world, 0.6, dt)
    z = np.array([s.com_z_mm for s in states])
    x = np.array([s.com_x_mm for s in states])
    back = int(np.flatnonzero((z[:-1] >= z0) & (z[1:] < z0))[0])
    f = (z[back] - z0) / (z[back] - z[back + 1])
    return z.max() - z0, x[back] + f * (x[back + 1] - x[back]) - x0


def test_ballistic_apex_and_range_in_air():
    speed, angle = 2.5, math.radians(55.0)
    vz, vx = speed * math.sin(angle), speed * math.cos(angle)
    apex, rng = vz**2 / (2 * G) * 1000, 2 * vx * vz / G * 1000
    apex0, range0 = _flight(0.0)
    assert apex0 == pytest.approx(apex, rel=0.005) and range0 == pytest.approx(rng, rel=0.005)
    apex1, range1 = _flight(1.2)  # air drag: present, under 1 %
    assert apex1 < apex0 and range1 < range0
    assert apex1 == pytest.approx(apex, rel=0.01) and range1 == pytest.approx(rng, rel=0.01)


def test_water_entry_shares_momentum_with_the_added_mass():
    # nose-down, falling along its axis, no drag: momentum balance through the entry
    robot = load_robot(overrides={**NO_TETHER, "hydro.drag_scale": 0.0, "hydro.base_lift": False})
    world = World(robot, ConstantThrust(0.0), z_mm=60.0, pitch_deg=-90.0, speed_m_s=2.0)
    mass, added = robot.body.mass_g / 1000, fluid_coefficients(robot).added_surge_kg
    dt = 0.0002
    impulse = 0.0  # of weight + buoyancy along the fall (down +)
    p0 = mass * -world.state().vz_m_s
    while world.submerged < 1.0:
        impulse += mass * G * (1.0 - world.submerged) * dt
        world.step(dt)
    p1 = (mass + added) * -world.state().vz_m_s
    assert p1 == pytest.approx(p0 + impulse, rel=0.01)
    # the entrained water took its share: slower than the same impulse on the bare body
    assert -world.state().vz_m_s < 0.9 * (p0 + impulse) / mass


def test_rotor_lag_is_first_order_with_the_documented_time_constant():
    from sim2d.thrusters import propeller_thrust
    from sim2d.world import rotor_time_constants_s

    robot = load_robot(overrides={**NO_TETHER, "sim.rotor_inertia_kg_m2": 3e-8})
    tm = propeller_thrust(robot)
    tau = rotor_time_constants_s(robot, tm)[50]
    world = World(robot, tm, mount="bench", z_mm=-200.0)
    world.duty_top = world.duty_bot = 0.5
    dt = 0.0002
    thrust = []
    for _ in range(int(round(5 * tau / dt))):
        world.step(dt)
        thrust.append(world.thrust_top_n)
    steady = tm.thrust_n(0.0, 0.5)
    k = int(round(tau / dt)) - 1
    assert thrust[k] == pytest.approx(steady * (1 - math.exp(-1)), rel=0.02)
    assert thrust[-1] == pytest.approx(steady, rel=0.01)
    # off by default: the thrust follows the duty at once
    world = World(load_robot(overrides=NO_TETHER), tm, mount="bench", z_mm=-200.0)
    world.duty_top = 0.5
    world.step(dt)
    assert world.thrust_top_n == pytest.approx(steady)


def test_imu_counts_specific_force_rate_and_saturation():
    from sim2d.imu import Mpu6050

    quiet = {"sim.accel_noise_g": 0.0, "sim.gyro_noise_deg_s": 0.0, "sim.accel_bias_g": 0.0,
             "sim.gyro_bias_deg_s": 0.0}  # fmt: skip
    robot = load_robot(overrides=quiet)

    def settle(ax, az, pitch_deg, q_deg_s):
        imu = Mpu6050(robot)
        for _ in range(200):
            imu.update(ax, az, math.radians(pitch_deg), math.radians(q_deg_s), 0.002)
        return imu.sample()

    # pitched 30 deg at rest: gravity reaction in the body frame; atan2(ax, az) = 30 deg
    ax, ay, az, gx, gy, gz = settle(0.0, 0.0, 30.0, 0.0)
    assert (ax, az) == (round(16384 * 0.5), round(16384 * math.cos(math.radians(30))))
    # level, accelerating forward at 0.5 g: the specific force includes it
    assert settle(0.5 * G, 0.0, 0.0, 0.0)[:3] == (8192, 0, 16384)
    # a 3 g burst and a 300 deg/s spin saturate at the ±2 g / ±250 deg/s rails
    assert settle(3.0 * G, 0.0, 0.0, 0.0)[0] == 32767
    assert settle(0.0, 0.0, 0.0, 300.0)[4] == -32768 and settle(0.0, 0.0, 0.0, -300.0)[4] == 32767
    assert settle(0.0, 0.0, 0.0, 100.0)[4] == -100 * 131  # nose-up rate on -gy (right-handed board)
