"""sim2d integrator, tether and drag build-up against closed forms."""

import math

import pytest

from sim2d.fluid import drag_buildup, fluid_coefficients
from sim2d.tether import TetherDrag
from sim2d.thrusters import ConstantThrust
from sim2d.world import World
from trackkit.config import load_robot
from trackkit.errors import InputError

G = 9.80665


@pytest.mark.parametrize("rate_deg_s", [500.0, 1000.0])
def test_drag_free_spin_conserves_linear_momentum(rate_deg_s):
    # in air, no air drag, no tether: only gravity, so vx is constant and vz falls at g exactly
    robot = load_robot(overrides={"hydro.rho_air_kg_m3": 0.0, "tether.enabled": False})
    world = World(robot, ConstantThrust(0.0), z_mm=2000.0, speed_m_s=1.0, pitch_rate_deg_s=rate_deg_s)
    v0 = world.body.velocity
    dt, n = 0.002, 150  # 0.3 s
    for _ in range(n):
        world.step(dt)
    v1 = world.body.velocity
    assert world.submerged == 0.0
    assert abs(v1.x - v0.x) / abs(v0.x) < 1e-3
    assert v1.y - v0.y == pytest.approx(-G * n * dt, rel=1e-3)
    assert math.degrees(world.body.angular_velocity) == pytest.approx(rate_deg_s, rel=1e-9)


def test_chipmunk_getters_and_pymunk_properties_give_the_same_run():
    # the velocity update reads and writes the body through Chipmunk's C functions when it can;
    # the Pymunk properties (the fallback) must give the same steps, through the surface and back
    def run(fast: bool) -> tuple[float, ...]:
        world = World(load_robot(), ConstantThrust(0.3), z_mm=-60.0, pitch_deg=50.0, speed_m_s=0.5)
        if not fast:
            world._cp_body = None
        world.duty_top, world.duty_bot = 1.0, 0.8
        wet = []
        for _ in range(300):
            world.step(0.002)
            wet.append(world.submerged)
        b = world.body
        return (*b.position, b.angle, *b.velocity, b.angular_velocity, min(wet), max(wet))

    fast, slow = run(True), run(False)
    assert fast == slow
    assert fast[-2] < 0.5 < fast[-1]  # it crossed the surface


@pytest.mark.parametrize("thrust_n", [50.0, float("nan")])
def test_runaway_or_non_finite_state_stops_the_run_with_an_input_error(thrust_n):
    # 5 kgf per thruster on 34 g with no drag runs away past 100 m/s; a NaN thrust is non-finite
    robot = load_robot(overrides={"hydro.drag_scale": 0.0, "tether.enabled": False})
    world = World(robot, ConstantThrust(thrust_n), z_mm=-500.0)
    world.duty_top = world.duty_bot = 1.0
    with pytest.raises(InputError, match=r"the simulation diverged at t = \d+\.\d+ s \(velocity"):
        for _ in range(5000):
            world.step(0.002)
    assert world.t_s < 0.2


def test_tether_trailing_straight_is_skin_friction_only():
    robot = load_robot()
    t = robot.tether
    tether = TetherDrag(robot, 0.0)
    fx, fz = tether.force(-0.2, 0.8, 0.0, 0.002)
    k_t = 0.5 * robot.hydro.rho_water_kg_m3 * t.cf_tangential * t.wetted_perimeter_mm * 1e-3 * t.length_m
    assert fx == pytest.approx(-k_t * 0.8**2, rel=1e-12) and abs(fz) < 1e-15
    assert tether.angle_rad == pytest.approx(math.pi)


@pytest.mark.parametrize("bend_m", [None, 0.052])
def test_tether_swept_sideways_adds_cross_flow_on_its_bend_length_and_realigns(bend_m):
    robot = load_robot(overrides={"tether.bend_length_m": bend_m} if bend_m else None)
    t = robot.tether
    tether = TetherDrag(robot, 0.0)  # line along -x from the tail
    fx, fz = tether.force(-0.2, 0.0, 0.5, 0.0001)  # tail moving straight up across the line
    # the swept segment: the whole line (stiff, default) or the limp pair's bend length
    seg = t.length_m if bend_m is None else bend_m
    k_n = 0.5 * robot.hydro.rho_water_kg_m3 * t.cd_normal * t.diameter_mm * 1e-3 * seg / 4
    assert fz == pytest.approx(-k_n * 0.5**2, rel=1e-9) and abs(fx) < 1e-15
    # the segment turns toward trailing the new motion (down-stream of the tail): its angle grows past pi
    assert tether.angle_rad - math.pi == pytest.approx(0.5 * 0.0001 / seg, rel=1e-9)
    # held sideways motion: it ends up trailing the motion (pointing down), and the cross-flow vanishes
    for _ in range(int(40 * seg / 0.0005 / 0.5)):
        fx, fz = tether.force(-0.2, 0.0, 0.5, 0.0005)
    assert tether.angle_rad == pytest.approx(1.5 * math.pi, abs=1e-3) and abs(fx) < 1e-3 * abs(fz)


def test_tether_part_above_the_water_hangs_from_the_tail():
    robot = load_robot()
    tether = TetherDrag(robot, 0.0)
    fx, fz = tether.force(0.05, 0.0, 0.0, 0.002)  # tail 50 mm up, at rest
    assert fx == 0.0 and fz == pytest.approx(-robot.tether.weight_air_g_per_m * 1e-3 * G * 0.05)


def test_drag_build_up_rows_and_the_tether_switch():
    robot = load_robot()
    rows = {r["item"]: r for r in drag_buildup(robot)}
    hull = rows["hull"]["cda_mm2"]
    assert hull == pytest.approx(0.18 * 569.0)
    items = ("rudder_friction", "rudder_edges", "hubs", "guards", "gaps")
    assert set(items) <= set(rows)
    assert all(r["source"] for r in rows.values())
    appendages = sum(rows[k]["cda_mm2"] for k in items)
    assert fluid_coefficients(robot).cd(0.0) * 569.0 == pytest.approx(hull + appendages, rel=1e-9)
    assert rows["total"]["cda_mm2"] > hull + appendages  # the tether's skin friction on top
    free = load_robot(overrides={"tether.enabled": False})
    assert World(free, ConstantThrust(0.0)).tether is None and World(robot, ConstantThrust(0.0)).tether
    assert "tether (tangential, trailing straight)" not in {r["item"] for r in drag_buildup(free)}


def test_tether_slows_the_constant_thrust_cruise_by_its_skin_friction():
    base = {"body.com_from_ref_mm": [-0.5, 0.0], "body.cob_from_com_mm": [0.0, 1.7]}
    speeds = {}
    for on in (False, True):
        robot = load_robot(overrides={**base, "tether.enabled": on})
        world = World(robot, ConstantThrust(0.02), z_mm=-500.0)
        world.duty_top = world.duty_bot = 1.0
        for _ in range(3000):
            world.step(0.002)
        speeds[on] = world.state().vx_m_s
    fc = fluid_coefficients(load_robot())
    t = load_robot().tether
    k_hull = fc.drag_water_n_s2_m2 * fc.cd(0.0)
    k_tether = 0.5 * 998.0 * t.cf_tangential * t.wetted_perimeter_mm * 1e-3 * t.length_m
    assert speeds[False] == pytest.approx(math.sqrt(0.04 / k_hull), rel=0.01)
    assert speeds[True] == pytest.approx(math.sqrt(0.04 / (k_hull + k_tether)), rel=0.01)
