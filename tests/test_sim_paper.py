"""The paper-reproduction table and the demo section of sim2d."""

import json
import math

import pytest

from sim2d.paper import paper_table, reach_time_s, write_paper
from sim2d.report import demo_section
from sim2d.runner import simulate
from trackkit.config import load_protocol, load_robot
from trackkit.errors import InputError


@pytest.fixture
def table(paper):
    return paper  # the session's one paper_table() (tests/conftest.py)


TARGET_KEYS = (
    "cruise_speed_bl_s", "top_speed_bl_s", "leap_apex_bl", "leap_length_bl", "tank_exit_speed_m_s",
    "tank_exit_rise_bl", "field_exit_bl", "pitch_up_s_30", "pitch_up_s_60", "pitch_up_s_90",
)  # fmt: skip


def test_every_row_names_key_point_instant_and_kind(table):
    keys = [r["key"] for r in table["rows"]]
    assert keys[: len(TARGET_KEYS)] == list(TARGET_KEYS) and len(set(keys)) == len(keys)
    for needed in ("pivot_sine_ratio_A20_f0.2", "tap_excursion_controlled_deg", "paper_estimate_bl"):
        assert needed in keys
    for r in table["rows"]:
        assert r["point_and_instant"] and r["kind"] in ("prediction", "calibration", "reference")
        assert isinstance(r["within_target"], bool) and r["target"]
        published = r["published"]
        if isinstance(published, float) and r["kind"] != "reference":
            assert r["pct_diff"] == pytest.approx(100 * (r["simulated"] - published) / published)


def test_target_rows_carry_their_sensitivity_to_thrust_and_drag(table):
    rows = {r["key"]: r for r in table["rows"]}
    for key in TARGET_KEYS:
        sens = rows[key]["sensitivity"]
        assert set(sens) == {"thrust_-10", "thrust_+10", "drag_-10", "drag_+10", "tether_off"}
        assert all(v == v for v in sens.values())  # finite: every perturbed run reached its figure
    for key in ("cruise_speed_bl_s", "top_speed_bl_s", "field_exit_bl"):
        sens, value = rows[key]["sensitivity"], rows[key]["simulated"]
        # more thrust or less drag: faster and higher
        assert sens["thrust_-10"] < value < sens["thrust_+10"] and sens["drag_+10"] < value < sens["drag_-10"]
    for key in ("leap_apex_bl", "leap_length_bl"):
        r = rows[key]
        lo, hi = r["sensitivity"]["thrust_-10"], r["sensitivity"]["thrust_+10"]
        assert r["monotonic_in_thrust"] == (lo < r["simulated"] < hi)
        inside = abs(r["simulated"] / r["published"] - 1) <= 0.2
        assert r["within_target"] == (r["monotonic_in_thrust"] and inside)
    # the tether's drag slows the cruise; the free robot swims faster
    assert rows["cruise_speed_bl_s"]["sensitivity"]["tether_off"] > rows["cruise_speed_bl_s"]["simulated"]
    # the earlier rectangular hull (cuboid Cd) swims slower than the current one at the same duty
    assert rows["cruise_speed_bl_s"]["simulated"] < rows["cruise_speed_bl_s_current_hull"]["simulated"]


def test_estimate_breakdown_goes_from_the_papers_assumptions_down(table):
    steps = [s["com_apex_bl"] for s in table["details"]["estimate_breakdown"]]
    # the estimate's own assumptions in the simulator land near the paper's 4 BL ...
    assert steps[0] == pytest.approx(4.0, rel=0.15)
    # ... and each added effect lowers the rise
    assert steps == sorted(steps, reverse=True) and steps[-1] < 0.85 * steps[0]


def test_tap_calibration_and_prediction(table):
    rows = {r["figure"]: r for r in table["rows"]}
    assert rows["tap swing uncontrolled (deg)"]["kind"] == "calibration"
    assert rows["tap swing uncontrolled (deg)"]["simulated"] == pytest.approx(12.0, rel=0.1)
    assert (
        rows["tap excursion controlled (deg)"]["simulated"]
        < rows["tap swing uncontrolled (deg)"]["simulated"]
    )


def test_reach_time_matches_the_estimate_trace():
    res = simulate(load_protocol("pitch_up").with_case("up30"), load_robot())
    reach = reach_time_s(res)
    tel = res.telemetry
    t = tel["t_ms"].to_numpy() / 1000
    k = int(math.ceil((1.0 + reach) * 100 - 1e-9))  # the first sample at or after the interpolated entry
    # the band is 5 % of the step from the mean estimate over the 0.3 s before it (y0 ~ -1 deg with the
    # tether's pull on the tail, so not 5 % of 30)
    y0 = float(tel["pitch_est"][(t >= 0.7 - 1e-9) & (t < 1.0 - 1e-9)].mean())
    band = 0.05 * abs(30.0 - y0)
    assert abs(tel["pitch_est"].iloc[k] - 30.0) <= band + 1e-9
    assert (abs(tel["pitch_est"][(t >= 1.0) & (t < 1.0 + reach - 1e-9)] - 30.0) > band).all()


def test_paper_files_and_protocol_overrides_rejected(tmp_path, table):
    md, js, polar = write_paper(table, tmp_path)
    assert polar.name == "exit_yaw.png" and polar.stat().st_size > 1000
    assert md.read_text().startswith("# sim2d vs the paper") and "field_exit_bl" in md.read_text()
    assert json.loads(js.read_text())["rows"][0]["key"] == "cruise_speed_bl_s"
    assert "Drag build-up" in md.read_text()
    with pytest.raises(InputError, match="robot overrides only"):
        paper_table(sets={"initial.z_mm": -50.0})


def test_demo_section_writes_runs_and_table(tmp_path, table, monkeypatch):
    import sim2d.paper

    monkeypatch.setattr(sim2d.paper, "paper_table", lambda **kwargs: table)  # computed once per session
    section = demo_section(tmp_path)
    assert section.title == "Simulator (sim2d)" and "leap" in section.summary["runs"]
    assert (tmp_path / "sim" / "leap" / "telemetry.csv").exists()
    assert (tmp_path / "sim" / "trajectories.png").stat().st_size > 1000
    assert "sim/trajectories.png" in section.markdown and len(section.summary["paper"]) >= 15
