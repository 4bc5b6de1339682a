"""sim2d runs: protocol phases and events, the IMU in a burst, outputs, determinism, the CLI."""

import json
import subprocess
import sys

import numpy as np
import pytest
from typer.testing import CliRunner

from cli import app
from sim2d.runner import simulate, write_outputs
from sim2d.sweep import load_run, parse_sweep, split_overrides
from trackkit.analysis.leap import KEYS
from trackkit.analysis.replay import replay
from trackkit.config import load_protocol, load_robot
from trackkit.io.telemetry import FIELDS, read_telemetry
from trackkit.trial import read_trial

runner = CliRunner()


@pytest.fixture(scope="module")
def robot():
    return load_robot()


@pytest.fixture(scope="module")
def leap(robot):
    return simulate(load_protocol("leap"), robot)


def test_halving_the_time_step_changes_leap_metrics_by_under_1_pct(robot, leap):
    fine = simulate(load_protocol("leap"), robot, substeps=2 * robot.sim.substeps)
    for key in ("leap_height_bl", "leap_length_bl", "exit_speed_m_s", "flight_time_s", "max_speed_bl_s"):
        assert fine.metrics[key] == pytest.approx(leap.metrics[key], rel=0.01), key
    assert leap.metrics["leap_height_bl"] > 0.5  # it does leap


def test_leap_phases_follow_the_events(leap):
    ev = leap.events
    names = [n for n, _ in ev["phases"]]
    assert names == ["CRUISE", "PITCH_UP", "BURST", "LEAP", "REENTRY", "CRUISE"]
    start = dict((n, t) for n, t in ev["phases"][1:5])
    # events are interpolated inside the physics step; the protocol switches one physics step later
    h = leap.settings["physics_dt_s"]
    assert ev["surface_exit_s"] < ev["fully_exited_s"] == pytest.approx(start["LEAP"] - h, abs=1e-9)
    assert start["LEAP"] < ev["apex_s"] < ev["reentry_s"] == pytest.approx(start["REENTRY"] - h, abs=1e-9)
    assert [e[2] for e in ev["phase_ends"]] == [start[n] for n in ("BURST", "LEAP", "REENTRY")]
    assert "timeouts" not in ev
    d = leap.track.data
    flight = d[d["phase"] == "LEAP"]
    assert (flight["submerged_frac"] <= 0.0).all()
    assert (flight[["thrust_top_gf", "thrust_bot_gf", "duty_top_pct", "duty_bot_pct"]] == 0).all().all()
    assert leap.metrics["flight_g_m_s2"] == pytest.approx(9.81, rel=0.02)  # ballistic in the air


def test_metrics_have_the_side_view_keys(leap):
    assert set(KEYS) <= set(leap.metrics) and "definitions" not in leap.metrics
    assert "exit_speed_m_s" in leap.metrics.definitions  # attached by the writers
    assert leap.truth["top_apex_bl"] > leap.truth["ref_apex_bl"]
    assert leap.truth["ref_apex_bl"] == pytest.approx(leap.metrics["leap_height_bl"], rel=0.01)


def test_burst_saturates_the_accelerometer_and_trips_the_gate(leap):
    tel = leap.telemetry
    burst = tel[tel["phase"] == "BURST"]
    f = np.sqrt((burst[["ax", "ay", "az"]].astype(float) ** 2).sum(axis=1)) / 16384.0
    assert (abs(f - 1.0) > 0.15).any()  # specific force includes the thrust acceleration
    assert (burst[["ax", "ay", "az"]].abs() >= 32767).any().any()  # ±2 g range saturates
    cruise = tel[tel["phase"] == "CRUISE"].iloc[60:90]  # steady swimming: |f| near 1 g
    fc = np.sqrt((cruise[["ax", "ay", "az"]].astype(float) ** 2).sum(axis=1)) / 16384.0
    assert (abs(fc - 1.0) < 0.05).all()


def test_pivot_pins_the_com(robot):
    res = simulate(load_protocol("taps").with_case("controlled"), robot)
    d = res.track.data
    assert np.ptp(d["com_x_mm"]) < 0.05 and np.ptp(d["com_z_mm"]) < 0.05
    assert np.ptp(d["pitch_deg"]) > 1.0  # but it pitches (taps, control)


def test_same_seed_same_run_other_seed_other_noise(robot):
    p = load_protocol("water_exit")
    a, b, c = simulate(p, robot, seed=3), simulate(p, robot, seed=3), simulate(p, robot, seed=4)
    assert a.telemetry.equals(b.telemetry) and a.track.data.equals(b.track.data)
    assert not a.telemetry[["ax", "gy"]].equals(c.telemetry[["ax", "gy"]])


def test_outputs_run_through_the_telemetry_analyses(tmp_path, robot, leap):
    paths = write_outputs(leap, tmp_path)
    track = read_trial(paths["track"])
    assert track.meta.source == "sim" and track.meta.view == "side"
    assert list(read_telemetry(paths["telemetry"]).data["phase"].unique())[:2] == ["CRUISE", "PITCH_UP"]
    assert (tmp_path / "telemetry.csv").read_text().splitlines()[0] == ",".join(FIELDS)
    doc = json.loads(paths["metrics"].read_text())
    assert set(KEYS) <= set(doc) and doc["events"]["phases"][0] == ["CRUISE", 0.0]
    # the logged estimate and controller output are the firmware's: replay reproduces them
    rep = replay(read_telemetry(paths["telemetry"], robot), robot, protocol=leap.protocol)
    assert rep["pitch_est_max_diff_deg"] < 1e-3 and rep["u_max_diff"] < 1e-3


def test_overrides_split_between_robot_and_protocol():
    robot_sets, protocol_sets = split_overrides({"hydro.drag_scale": 2.0, "initial.z_mm": -50.0})
    assert robot_sets == {"hydro.drag_scale": 2.0} and protocol_sets == {"initial.z_mm": -50.0}
    p, r = load_run("water_exit", case="surface_start", sets={"initial.z_mm": -50.0, "hydro.drag_scale": 2.0})
    assert p.initial.z_mm == -50.0 and p.initial.pitch_deg == 90.0 and r.hydro.drag_scale == 2.0
    assert parse_sweep("controller.kp=8:10:1") == ("controller.kp", [8.0, 9.0, 10.0])


def test_drag_and_thrust_scales_move_the_exit_the_right_way(robot):
    p = load_protocol("water_exit")
    base = simulate(p, robot).metrics["leap_height_bl"]
    draggy = simulate(p, load_robot(overrides={"hydro.drag_scale": 2.0})).metrics["leap_height_bl"]
    strong = simulate(p, load_robot(overrides={"hydro.thrust_scale": 1.2})).metrics["leap_height_bl"]
    heavy = simulate(p, load_robot(overrides={"hydro.added_mass_scale": 3.0})).metrics["leap_height_bl"]
    assert draggy < base < strong and heavy < base


def test_cli_sim_writes_outputs_and_json(tmp_path):
    out = tmp_path / "run"
    result = runner.invoke(app, ["sim", "water_exit", "--out", str(out), "--json", "--seed", "1"])
    assert result.exit_code == 0, result.output
    doc = json.loads(result.output)
    assert doc["metrics"]["leap_height_bl"] > 1.0 and doc["protocol"] == "water_exit"
    assert {p.name for p in out.iterdir()} >= {"track.csv", "telemetry.csv", "metrics.json"}


def test_cli_sweep_table(tmp_path):
    out = tmp_path / "sweep"
    args = ["sim", "water_exit", "--sweep", "hydro.thrust_scale=0.9:1.1:0.1", "--jobs", "2"]
    args += ["--out", str(out)]
    result = runner.invoke(app, args + ["--quiet"])
    assert result.exit_code == 0, result.output
    rows = json.loads((out / "sweep.json").read_text())["rows"]
    assert [r["hydro.thrust_scale"] for r in rows] == [0.9, 1.0, 1.1]
    heights = [r["leap_height_bl"] for r in rows]
    assert heights == sorted(heights) and (out / "sweep.csv").read_text().count("\n") == 4


@pytest.mark.parametrize(
    "args, message",
    [
        (["nope"], "expected a file or a bundled name"),
        (["dyno_bollard"], "expected a free or pivot protocol"),
        (["taps", "--case", "x"], "--case: expected one of"),
        (["leap", "--set", "hydro.nope=1"], "unknown key"),
        (["leap", "--set", "phase.NOPE.base_duty_pct=1"], "expected"),
        (["leap", "--sweep", "hydro.thrust_scale=1:0"], "--sweep: expected"),
        (["leap", "--render"], "--render: expected --out"),
    ],
)
def test_cli_bad_input_is_one_line_exit_2_no_output(tmp_path, args, message):
    """In-process; the next test takes the same path through a real process."""
    out = tmp_path / "out"
    extra = [] if "--render" in args else ["--out", str(out)]
    result = runner.invoke(app, ["sim", *args, *extra])
    assert result.exit_code == 2, result.stderr
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and message in lines[0] and "Traceback" not in result.stderr
    assert not out.exists()


def test_cli_bad_input_in_a_real_process(tmp_path):
    out = tmp_path / "out"
    proc = subprocess.run(
        [sys.executable, "-m", "trackkit", "sim", "nope", "--out", str(out)],
        capture_output=True, text=True, timeout=60,
    )  # fmt: skip
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "expected a file or a bundled name" in lines[0]
    assert "Traceback" not in proc.stderr
    assert not out.exists()


def test_telemetry_commands_run_unchanged_on_simulated_logs(tmp_path):
    for protocol, case in (("sine_pivot", "A20_f0.33"), ("taps", "controlled"), ("pitch_up", "up60")):
        result = runner.invoke(app, ["sim", protocol, "--case", case, "--out", str(tmp_path / protocol)])
        assert result.exit_code == 0, result.output
    sine = runner.invoke(app, ["sine", str(tmp_path / "sine_pivot" / "telemetry.csv"), "--json"])
    assert sine.exit_code == 0, sine.output
    doc = json.loads(sine.output)
    assert doc["freq_hz"] == pytest.approx(0.33, rel=0.01) and 0.8 < doc["amplitude_ratio"] < 1.1
    taps = runner.invoke(
        app, ["taps", str(tmp_path / "taps" / "telemetry.csv"), "--protocol", "taps:controlled", "--json"]
    )
    assert taps.exit_code == 0, taps.output
    planned = json.loads(taps.output)["schedule"]["planned_s"]
    detected = json.loads(taps.output)["tap_times_s"]
    assert all(min(abs(d - p) for d in detected) < 0.05 for p in planned)  # every scheduled tap found
    step = runner.invoke(app, ["step", str(tmp_path / "pitch_up" / "telemetry.csv"), "--json"])
    assert step.exit_code == 0, step.output
    assert json.loads(step.output)["target_deg"] == 60.0 and json.loads(step.output)["rise_time_s"] < 0.75


def test_an_event_phase_that_never_sees_its_event_times_out(robot):
    p = load_protocol("water_exit", overrides={"phase.BURST.motors": False})
    res = simulate(p, robot)
    assert res.events["timeouts"][0] == "BURST"
    burst_end = dict((n, t) for n, t in res.events["phases"])["LEAP"]
    assert burst_end == pytest.approx(p.find_phase("BURST").timeout_s)
    assert np.isnan(res.metrics["leap_height_bl"])  # it never left the water


def test_a_protocol_file_from_anywhere(tmp_path, robot):
    path = tmp_path / "hover.toml"
    path.write_text(
        'name = "hover"\ndescription = "rest"\nmount = "free"\n[initial]\nz_mm = -300.0\n'
        '[[phase]]\nname = "IDLE"\nduration_s = 0.5\nmotors = false\npitch_control = false\n'
    )
    result = runner.invoke(app, ["sim", str(path), "--json"])
    assert result.exit_code == 0, result.output
    assert json.loads(result.output)["events"]["end_s"] == 0.5


@pytest.mark.parametrize("key", ["hydro.thrust_scale", "hydro.drag_scale"])
def test_leap_figures_are_smooth_in_the_fit_scales(leap, key):
    # events are interpolated inside the physics step and the phases switch at the interpolated
    # instant: a 1 % step of a fit scale moves the leap by under 1 %, not by a loop tick's jump
    for value in (0.99, 1.01):
        res = simulate(load_protocol("leap"), load_robot(overrides={key: value}))
        for metric in ("leap_height_bl", "leap_length_bl"):
            assert res.metrics[metric] == pytest.approx(leap.metrics[metric], rel=0.01), (value, metric)
        assert res.events["fully_exited_s"] != leap.events["fully_exited_s"]  # it did move
