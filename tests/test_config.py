import numpy as np
import pytest

from trackkit.config import BUNDLED_PROTOCOLS, DEFAULT_ROBOT, load_protocol, load_robot
from trackkit.errors import InputError
from trackkit.geometry import half_width_mm, hull_outline_mm, polygon_area_centroid


def test_default_robot_holds_the_papers_numbers():
    r = load_robot()
    assert (r.body.length_mm, r.body.mass_g) == (65.0, 34.0)
    assert r.body.cob_from_com_mm == (0.7, 1.7)
    assert (r.motor.stall_torque_mNm, r.motor.no_load_rpm) == (1.8, 45000.0)
    assert (r.propeller.blades, r.propeller.diameter_mm) == (3, 20.0)
    assert (r.imu.accel_lsb_per_g, r.imu.gyro_lsb_per_deg_s) == (16384.0, 131.0)
    c = r.controller
    assert (c.tau_s, c.accel_gate_g, c.kp, c.ki, c.kd) == (2.0, 0.15, 10.0, 0.0, 0.5)
    assert c.limits["swim"].duty_max_pct == 24.0 and c.limits["exit"].duty_max_pct == 100.0
    assert (r.hull.side.max_width_mm, r.hull.side.length_mm, r.hull.side.cut) == (50, 65, 0.5)
    assert (r.hull.front.max_width_mm, r.hull.front.length_mm, r.hull.front.cut) == (15, 50, 0.9)


def _robot_text(tmp_path, old, new):
    text = DEFAULT_ROBOT.read_text().replace(old, new)
    path = tmp_path / "robot.toml"
    path.write_text(text)
    return path


@pytest.mark.parametrize(
    "old, new, message",
    [
        (
            "stall_torque_mNm = 1.8",
            'stall_torque_mNm = "strong"',
            "field 'motor.stall_torque_mNm': expected a number",
        ),
        ("stall_torque_mNm = 1.8", "", "field 'motor.stall_torque_mNm': expected a number, found it missing"),
        ("blades = 3", "blades = 3.5", "field 'propeller.blades': expected an integer"),
        ("kp = 10.0", "kp = 10.0\nkpp = 1.0", "field 'controller.kpp': unknown key"),
        ('pitch_rate_axis = "-gy"', 'pitch_rate_axis = "gy"', "field 'imu.pitch_rate_axis'"),
        ('pitch_rate_axis = "-gy"', 'pitch_rate_axis = "+gy"', "field 'imu': expected pitch_rate_axis '-gy'"),
        ("mass_g = 34.0", "mass_g = 40.0", "mass_breakdown_g to sum"),
        ("[motor]", "[motor", "syntax error"),
    ],
)
def test_robot_errors_name_field_and_file(tmp_path, old, new, message):
    path = _robot_text(tmp_path, old, new)
    with pytest.raises(InputError, match=message) as info:
        load_robot(path)
    assert str(path) in str(info.value) and "\n" not in str(info.value)


def test_robot_overrides():
    assert load_robot(overrides={"controller.kd": 0.7}).controller.kd == 0.7
    with pytest.raises(InputError, match="no table 'nope'"):
        load_robot(overrides={"nope.x": 1})


@pytest.mark.parametrize("name", BUNDLED_PROTOCOLS)
def test_bundled_protocols_load(name):
    p = load_protocol(name)
    assert p.name == name and p.phases


def test_protocols_match_the_paper():
    dyno = load_protocol("dyno_bollard")
    on = [ph for ph in dyno.phases if ph.relay]
    assert len(on) == 5 and {ph.duration_s for ph in on} == {5.0} and on[0].supply_v == 5.0
    assert {ph.duration_s for ph in dyno.phases if ph.name == "REST"} == {20.0}
    taps = load_protocol("taps").find_phase("HOLD")
    assert (taps.taps, taps.tap_interval_s, taps.tap_width_ms) == (3, 2.0, 10.0)
    ups = [
        load_protocol("pitch_up").with_case(c).find_phase("PITCH_UP") for c in ("up0", "up30", "up60", "up90")
    ]
    assert [u.pitch_target_deg for u in ups] == [0, 30, 60, 90] and ups[0].duration_s == 1.5
    sines = load_protocol("sine_pivot")
    amps = {sines.with_case(c.name).find_phase("SINE").sine_amplitude_deg for c in sines.cases}
    freqs = {sines.with_case(c.name).find_phase("SINE").sine_freq_hz for c in sines.cases}
    assert amps == {10, 20, 30} and freqs == {0.2, 0.33, 1.0}
    free = load_protocol("sine_free")
    cases = {
        (
            free.with_case(c.name).find_phase("SINE").sine_amplitude_deg,
            free.with_case(c.name).find_phase("SINE").sine_freq_hz,
        )
        for c in free.cases
    }
    assert cases == {(10, 0.5), (20, 0.5), (10, 0.67), (10, 1.0)}
    exit_ = load_protocol("water_exit")
    assert exit_.initial.pitch_deg == 65 and exit_.find_phase("BURST").base_duty_pct == 100
    leap = [ph.name for ph in load_protocol("leap").phases]
    assert leap == ["CRUISE", "PITCH_UP", "BURST", "LEAP", "REENTRY", "CRUISE"]


def test_phase_needs_exactly_one_end(tmp_path):
    path = tmp_path / "p.toml"
    path.write_text('name="x"\ndescription=""\nmount="free"\n[[phase]]\nname="CRUISE"\n')
    with pytest.raises(InputError, match="exactly one of duration_s, until, sine_cycles"):
        load_protocol(path)
    path.write_text('name="x"\ndescription=""\nmount="free"\n[[phase]]\nname="CRUISE"\nuntil="landing"\n')
    with pytest.raises(InputError, match="field 'phase\\[0\\].until'"):
        load_protocol(path)


def test_unknown_protocol_name():
    with pytest.raises(InputError, match="bundled name"):
        load_protocol("backflip")


def test_hull_outline_is_the_kamm_cut_naca_form():
    side = load_robot().hull.side
    poly = hull_outline_mm(side)
    area, centroid = polygon_area_centroid(poly)
    np.testing.assert_allclose(centroid, 0.0, atol=1e-9)
    assert poly[:, 0].max() - poly[:, 0].min() == pytest.approx(65.0, abs=1e-9)
    assert poly[:, 1].max() == pytest.approx(25.0, abs=1e-3)
    # the cut at c = 0.5 of the chord: NACA thickness there is 88.2 % of the maximum (at 0.3 c)
    assert half_width_mm(side, np.array([65.0]))[0] / 25.0 == pytest.approx(0.8821, abs=2e-4)
    # symmetric section: centroid on the chord line; thick part forward
    assert abs(poly[:, 0].max()) > abs(poly[:, 0].min())
