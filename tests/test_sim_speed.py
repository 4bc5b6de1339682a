"""Steady level swimming speed (sim2d.speed) against the simulator, and what the speed gap measures."""

import pytest

from sim2d.speed import force_factor, steady_speed_m_s
from trackkit.config import load_robot
from trackkit.errors import InputError


def test_steady_speed_matches_the_simulated_cruises(paper):
    # the paper table's simulated top speed (cruise/full) and the current hull's 24 % sine run (peak)
    rows = {r["key"]: r["simulated"] for r in paper["rows"]}
    robot = load_robot()
    bl_m = robot.body.length_mm / 1000.0
    # the balance ignores the pitch trim and the tether's cross-flow: a few per cent
    assert steady_speed_m_s(robot, 1.0) / bl_m == pytest.approx(rows["top_speed_bl_s"], rel=0.03)
    assert steady_speed_m_s(robot, 0.24) / bl_m == pytest.approx(
        rows["cruise_speed_bl_s_current_hull"], rel=0.05
    )


@pytest.mark.parametrize("factor", [0.5, 3.0, 16.0])
def test_force_factor_inverts_the_steady_speed(factor):
    robot = load_robot()
    for duty in (0.24, 1.0):
        v = steady_speed_m_s(robot, duty, drag_factor=factor)
        assert force_factor(robot, duty, v) == pytest.approx(factor, rel=1e-4)


def test_more_thrust_or_less_drag_swims_faster_and_the_wake_fraction_speeds_up():
    base = steady_speed_m_s(load_robot(), 0.24)
    assert steady_speed_m_s(load_robot(overrides={"hydro.thrust_scale": 1.1}), 0.24) > base
    assert steady_speed_m_s(load_robot(overrides={"hydro.drag_scale": 1.1}), 0.24) < base
    assert steady_speed_m_s(load_robot(overrides={"hydro.wake_fraction": 0.2}), 0.24) > base


def test_a_supply_current_limit_slows_full_duty_below_part_duty():
    # constant current: the PWM steps the motor current up at part duty (a buck converter), so a limit
    # that caps the full-duty speed leaves 24 % duty faster than 100 %: it cannot compress the top alone
    robot = load_robot(overrides={"supply.thrust_model": "electric", "supply.current_limit_a": 1.2})
    free = load_robot(overrides={"supply.thrust_model": "electric"})
    assert steady_speed_m_s(robot, 1.0) < 0.3 * steady_speed_m_s(free, 1.0)
    assert steady_speed_m_s(robot, 0.24) > steady_speed_m_s(robot, 1.0)
    assert steady_speed_m_s(robot, 0.24) == pytest.approx(steady_speed_m_s(free, 0.24), rel=0.01)


def test_bad_duty_or_speed_is_an_input_error():
    with pytest.raises(InputError, match="duty"):
        steady_speed_m_s(load_robot(), 0.0)
    with pytest.raises(InputError, match="positive speed"):
        force_factor(load_robot(), 0.5, 0.0)


def test_paper_speed_budget_per_thrust_model(paper):
    budget = paper["details"]["speed_budget"]
    assert set(budget) == {"default", "electric_16v"}
    for items in budget.values():
        keys = ["cruise_speed_bl_s (4)", "cruise_speed_bl_s (6)", "top_speed_bl_s"]
        assert [b["key"] for b in items] == keys
        for b in items:
            # a model faster than the published speed has thrust to spare there, and the other way round
            assert (b["steady_bl_s"] > b["published_bl_s"]) == (b["force_factor"] > 1.0)
        assert items[0]["force_factor"] > items[1]["force_factor"]  # 4 BL/s needs more drag than 6
    assert sum("speed budget" in n for n in paper["notes"]) == 2
