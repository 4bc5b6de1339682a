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


def test_every_row_names_point_instant_and_kind(table):
    figures = [r["figure"] for r in table["rows"]]
    assert figures[:2] == ["leap apex (BL)", "leap length (BL)"]
    for needed in ("pitch-up to 90 deg (s)", "pivot sine ratio A20_f0.2", "tap excursion controlled (deg)",
                   "field exit height (BL)", "paper's estimate (BL)", "tank exit speed (m/s)"):  # fmt: skip
        assert needed in figures
    for r in table["rows"]:
        assert r["point_and_instant"] and r["kind"] in ("prediction", "calibration", "reference")
        published = r["published"]
        if isinstance(published, float) and r["kind"] != "reference":
            assert r["pct_diff"] == pytest.approx(100 * (r["simulated"] - published) / published)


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
    assert abs(tel["pitch_est"].iloc[k] - 30.0) <= 0.05 * 30 + 1e-9
    assert (abs(tel["pitch_est"][(t >= 1.0) & (t < 1.0 + reach - 1e-9)] - 30.0) > 0.05 * 29.5).all()


def test_paper_files_and_protocol_overrides_rejected(tmp_path, table):
    md, js, polar = write_paper(table, tmp_path)
    assert polar.name == "exit_yaw.png" and polar.stat().st_size > 1000
    assert md.read_text().startswith("# sim2d vs the paper") and "field exit height" in md.read_text()
    assert json.loads(js.read_text())["rows"][0]["figure"] == "leap apex (BL)"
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
