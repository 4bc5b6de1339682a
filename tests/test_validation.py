"""Validation at construction (issue 12): every config and options class refuses bad values itself.

One idiom: ``__post_init__`` raises :class:`trackkit.errors.FieldError` (an
``InputError``) naming the field, the numbers checked by the range table of
:mod:`trackkit.ranges` that the file reader applies too. So an object built
directly in Python is refused like the same value in a TOML file, and the
message speaks of fields, never of command-line flags.
"""

from __future__ import annotations

import dataclasses
import math
import pickle

import pytest

from trackkit.analysis.kinematics import Smoother
from trackkit.config import (
    HullView,
    InitialState,
    Motor,
    Phase,
    Propeller,
    Supply,
    Tether,
    load_protocol,
    load_robot,
)
from trackkit.control import FilterConfig, PidConfig, YawConfig
from trackkit.dyno import DynoSettings, RunSpec
from trackkit.errors import FieldError, InputError
from trackkit.io.imu import ImuProfile
from trackkit.motor import DCMotor
from trackkit.motor import Supply as BusSupply
from trackkit.trial import TrialMeta

ROBOT = load_robot()

# (build with one bad field, the field the message must name)
BAD = [
    (lambda: Motor("8520", -1.8, 45000.0), "stall_torque_mNm"),
    (lambda: Motor("8520", 1.8, 0.0), "no_load_rpm"),
    (lambda: dataclasses.replace(ROBOT.motor, voltage_v=-3.7), "voltage_v"),
    (lambda: dataclasses.replace(ROBOT.motor, winding_resistance_ohm=0.0), "winding_resistance_ohm"),
    (lambda: Propeller(3, -5.0, 0.6, 0.4), "diameter_mm"),
    (lambda: Propeller(3, 20.0, 0.0, 0.4), "pitch_ratio"),
    (lambda: Propeller(9, 20.0, 0.6, 0.4), "blades"),
    (lambda: dataclasses.replace(ROBOT.body, mass_g=0.0, mass_breakdown_g={}), "mass_g"),
    (lambda: dataclasses.replace(ROBOT.body, length_mm=-65.0), "length_mm"),
    (lambda: HullView(max_width_mm=10.0, length_mm=0.0, cut=0.8), "length_mm"),
    (lambda: Supply(voltage_v=0.0), "voltage_v"),
    (lambda: Supply(capacitor_uf=0.0), "capacitor_uf"),
    (lambda: Tether(length_m=-1.0), "length_m"),
    (lambda: Tether(diameter_mm=-1.0), "diameter_mm"),
    (lambda: dataclasses.replace(ROBOT.hydro, rho_water_kg_m3=0.0), "rho_water_kg_m3"),
    (lambda: dataclasses.replace(ROBOT.hydro, cd=(0.18, -0.2, 0.26, 0.35)), "cd[1]"),
    (lambda: dataclasses.replace(ROBOT.controller, tau_s=0.0), "tau_s"),
    (lambda: InitialState(speed_m_s=-0.3), "speed_m_s"),
    (lambda: Phase("CRUISE", duration_s=0.0), "duration_s"),
    (lambda: Phase("CRUISE", duration_s=1.0, base_duty_pct=300.0), "base_duty_pct"),
    (lambda: DCMotor(-5e-4, 1.5), "kt_nm_per_a"),
    (lambda: BusSupply(voltage_v=-16.0, tether_resistance_ohm=0.677), "voltage_v"),
    (lambda: Smoother(window=8), "window"),
    (lambda: FilterConfig(tau_s=-2.0), "tau_s"),
    (lambda: PidConfig(kp=-10.0), "kp"),
    (lambda: YawConfig(pwm_max_pct=150.0), "pwm_max_pct"),
    (lambda: RunSpec("a.csv", 3, diameter_mm=0.0), "diameter_mm"),
    (lambda: DynoSettings(spike_window=4), "spike_window"),
    (lambda: ImuProfile(header_rows=-1), "header_rows"),
    (lambda: TrialMeta(source="camera"), "source"),
    (lambda: TrialMeta(source="video", fps=0.0), "fps"),
    (lambda: TrialMeta(body_length_mm=-65.0), "body_length_mm"),
]


@pytest.mark.parametrize("build, field", BAD, ids=[f for _, f in BAD])
def test_bad_values_are_refused_at_construction_naming_the_field(build, field):
    with pytest.raises(InputError) as info:
        build()
    exc = info.value
    assert isinstance(exc, FieldError) and exc.field == field
    assert f"field '{field}'" in str(exc) and "--" not in str(exc) and "\n" not in str(exc)


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_non_finite_numbers_are_refused_at_construction(bad):
    for build in (
        lambda: Motor("8520", bad, 45000.0),
        lambda: Propeller(3, bad, 0.6, 0.4),
        lambda: InitialState(x_mm=bad),  # an unlisted range still needs a finite number
        lambda: dataclasses.replace(ROBOT.thrusters, x_mm=bad),
    ):
        with pytest.raises(FieldError, match="expected a finite number"):
            build()


def test_construction_uses_the_same_table_as_the_file_reader():
    # the same value, built in Python and loaded from the robot file, is refused with the same reason
    with pytest.raises(FieldError) as direct:
        dataclasses.replace(ROBOT.propeller, diameter_mm=-5.0)
    with pytest.raises(InputError) as loaded:
        load_robot(overrides={"propeller.diameter_mm": -5})
    assert str(loaded.value).endswith(f"field 'propeller.diameter_mm': {direct.value.problem}")
    assert direct.value.problem == "expected a diameter in (0, 2000] mm, found -5"


def test_rules_between_fields_get_the_files_dotted_path():
    with pytest.raises(InputError, match=r"field 'hull\.side\.cut': expected cut in \[0\.3, 1\]"):
        load_robot(overrides={"hull.side.cut": 0.1})
    with pytest.raises(InputError, match=r"field 'phase\[0\]\.duration_s': expected a duration"):
        load_protocol("leap", overrides={"phase.CRUISE.duration_s": 0.0})
    with pytest.raises(InputError, match=r"field 'body': expected mass_breakdown_g to sum"):
        load_robot(overrides={"body.mass_g": 40.0})


def test_good_values_construct_and_field_errors_pickle():
    robot = load_robot()
    assert dataclasses.replace(robot.motor) == robot.motor and dataclasses.replace(robot) == robot
    assert Propeller(2, 20.0, 0.6, 0.4).diameter_mm == 20.0 and Phase("IDLE", duration_s=0.5).taps == 0
    exc = FieldError("Motor", "stall_torque_mNm", "expected a positive torque, found -1")
    back = pickle.loads(pickle.dumps(exc))
    assert (back.owner, back.field, back.problem, str(back)) == (exc.owner, exc.field, exc.problem, str(exc))
