"""trackkit attitude: closed-form cases, any file layout, axes, the robot's log and the real pendulum."""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys

import numpy as np
import pandas as pd
import pytest
from conftest import REPO, shared_file
from scipy.spatial.transform import Rotation
from typer.testing import CliRunner

from cli import app
from trackkit.analysis.attitude import (
    DEFINITIONS,
    attitude,
    axes_text,
    gyro_accel_agreement,
    parse_axes,
    propose_axes,
)
from trackkit.config import load_robot
from trackkit.control import FilterConfig, ImuMap, imu_inputs, run_filter
from trackkit.errors import InputError
from trackkit.io.imu import ImuRecording, load_profile, profile_from_options, read_imu
from trackkit.trial import COLUMNS, read_trial

runner = CliRunner()
G = 9.80665
TELEMETRY = REPO / "datasets" / "telemetry"


def pitching_body(duration_s=6.0, dt=0.01, amp_deg=15.0, f_hz=0.5):
    """Body at rest for 1 s, then pitching amp·sin(2πf(t-1)); exact mean-rate gyro (body frame)."""
    t = np.arange(0.0, duration_s, dt)
    th = np.where(t < 1.0, 0.0, amp_deg * np.sin(2 * math.pi * f_hz * (t - 1.0)))
    rad = np.radians(th)
    acc = np.column_stack([np.sin(rad), 0 * t, np.cos(rad)])
    rate = np.r_[0.0, np.diff(th) / np.diff(t)]  # what a rate gyro integrates to over each step
    gyro = np.column_stack([0 * t, -rate, 0 * t])  # nose-up is a negative rotation about +y (left)
    return t, th, acc, gyro


def test_closed_form_sine_pitch_is_exact_and_every_definition_is_reported():
    t, th, acc, gyro = pitching_body()
    rec = ImuRecording(t, acc, gyro, origin="<sine>", kind="table", profile="custom", axes="x,y,z")
    res = attitude(rec, cfg=FilterConfig())
    tr = res.trace
    # the prediction equals the truth and so does the accelerometer: the filter reproduces it exactly
    assert np.abs(tr["pitch_deg"] - th).max() < 1e-9
    assert np.abs(tr["accel_pitch_deg"] - th).max() < 1e-9
    assert np.abs(tr["pitch_rate_deg_s"].to_numpy()[1:] - np.diff(th) / np.diff(t)).max() < 1e-9
    assert tr["accel_used"].all() and tr["norm_gate_ok"].all()
    s = res.summary
    assert s["samples"] == len(t) and s["axes"] == "x,y,z" and s["axes_agreement"] > 0.99
    assert s["pitch_deg_max"] == pytest.approx(15.0, abs=1e-3)
    assert set(tr.columns) <= set(COLUMNS) and set(DEFINITIONS) >= set(tr.columns) - {"t_s"} | {"rmse_deg"}
    assert s.definitions == DEFINITIONS and s["warnings"] == []


def test_gates_and_bias_follow_their_definitions():
    t, th, acc, gyro = pitching_body()
    acc = acc.copy()
    burst = (t > 2.0) & (t < 2.2)
    acc[burst] *= 1.5  # |f| = 1.5 g: the norm gate rejects it
    gyro = gyro + np.array([0.0, -0.5, 0.0])  # a 0.5 deg/s nose-up gyro bias
    rec = ImuRecording(t, acc, gyro, origin="<sine>", kind="table", profile="custom", axes="x,y,z")
    res = attitude(rec, cfg=FilterConfig(accel_gate_g=0.15, bias_rate_per_s=1.0), idle_s=1.0)
    tr = res.trace
    assert not tr["norm_gate_ok"][burst].any() and not tr["accel_used"][burst].any()
    assert tr["accel_used"][~burst].all() and res.summary["accel_rejected"] == burst.sum()
    # the bias adapts only over t < idle_s: r·dt = 0.01 per step for 100 steps -> 0.5 (1 - 0.99^99)
    bias = tr["gyro_bias_deg_s"].to_numpy()
    assert bias[99] == pytest.approx(0.5 * (1 - 0.99**99), rel=1e-9)
    assert np.all(bias[100:] == bias[99])


def _write_repo_style(path, t, th, acc_body, gyro_body, sensor_of_body: str, quat_axis):
    """A RepoIMU-like file: ';', decimal commas, two header rows, SI units, permuted sensor axes."""
    m = parse_axes(sensor_of_body)  # body = m @ sensor, so sensor = m.T @ body
    acc_s = acc_body @ m * G
    gyro_s = np.radians(gyro_body @ m)
    axis = np.asarray(quat_axis, dtype=float) / np.linalg.norm(quat_axis)
    q = Rotation.from_rotvec(np.radians(th)[:, None] * axis).as_quat()[:, [3, 0, 1, 2]]
    head = "Time (s);Vicon Orientation;;;;IMU Acceleration;;;IMU Gyroscope;;;\n;W;X;Y;Z;X;Y;Z;X;Y;Z;\n"
    rows = np.column_stack([t + 0.5, q, acc_s, gyro_s])
    body = "\n".join(";".join(f"{v:.10f}".replace(".", ",") for v in r) + ";" for r in rows)
    path.write_text(head + body + "\n")
    return path


def test_any_layout_units_axes_and_a_quaternion_truth_through_the_cli(tmp_path):
    t, th, acc, gyro = pitching_body()
    f = _write_repo_style(tmp_path / "rec.csv", t, th, acc, gyro, "y,z,x", quat_axis=(0.2, -0.4, 0.9))
    res = runner.invoke(
        app, [
            "attitude", str(f), "--profile", "repoimu", "--reference", "--skip-s", "1",
            "--json", "--out", str(tmp_path / "out"),
        ],
    )  # fmt: skip
    assert res.exit_code == 0, res.output
    s = json.loads(res.stdout)
    assert s["axes"] == "y,z,x" and s["axes_source"] == "repoimu" and s["samples"] == len(t)
    assert s["rmse_deg"] < 1e-6 and s["rmse_samples"] == int((t >= 1.0).sum())
    assert s["reference"]["kind"] == "quaternion" and s["reference"]["planarity"] > 0.999999
    assert {"definitions", "warnings", "filter", "units"} <= set(s)
    trial = read_trial(tmp_path / "out" / "attitude.csv")
    assert np.abs(trial.column("ref_pitch_deg") - th).max() < 1e-6  # the truth angle, sign from the gyro
    assert np.abs(trial.column("pitch_deg") - th).max() < 1e-6
    assert {p.name for p in (tmp_path / "out").iterdir()} == {
        "attitude.csv", "attitude.csv.meta.json", "attitude.png", "attitude.json",
    }  # fmt: skip


def test_a_json_run_imports_neither_pandas_nor_scipy_nor_matplotlib(tmp_path):
    # the start-up of a fresh `trackkit attitude --json` is most of its time on a long file
    # (benchmarks/bench_attitude.py): the plain-number reader, the filter and the reference need none
    t, th, acc, gyro = pitching_body(duration_s=2.0)
    f = _write_repo_style(tmp_path / "rec.csv", t, th, acc, gyro, "y,z,x", quat_axis=(0.0, 0.0, 1.0))
    text = f.read_text().replace(",", ".")  # decimal points: the fast reader (commas go through pandas)
    f.write_text(text)
    code = (
        "import atexit, runpy, sys\n"
        "atexit.register(lambda: print(sorted({m.split('.')[0] for m in sys.modules} & "
        "{'pandas', 'scipy', 'matplotlib'}), file=sys.stderr))\n"
        f"sys.argv = ['trackkit', 'attitude', {str(f)!r}, '--profile', 'repoimu', '--reference', '--json']\n"
        "runpy.run_module('trackkit', run_name='__main__')\n"
    )
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env)
    assert out.returncode == 0, out.stderr
    assert json.loads(out.stdout)["rmse_deg"] < 1e-6
    assert out.stderr.strip().splitlines()[-1] == "[]", out.stderr


def test_map_and_units_options_and_auto_axes(tmp_path):
    t, th, acc, gyro = pitching_body()
    m = parse_axes("-z,x,-y")  # body x = -sensor z, y = sensor x, z = -sensor y
    sensor_acc, sensor_gyro = acc @ m * 16384.0, gyro @ m * math.pi / 180.0
    frame = pd.DataFrame(
        {"ms": t * 1000.0, "A1": sensor_acc[:, 0], "A2": sensor_acc[:, 1], "A3": sensor_acc[:, 2],
         "W1": sensor_gyro[:, 0], "W2": sensor_gyro[:, 1], "W3": sensor_gyro[:, 2], "pitch": th}
    )  # fmt: skip
    path = tmp_path / "tab.csv"
    frame.to_csv(path, index=False)
    args = [
        "attitude", str(path), "--map", "t=ms,ax=A1,ay=A2,az=A3,gx=W1,gy=W2,gz=W3,ref_deg=pitch",
        "--units", "t=ms,accel=counts:16384,gyro=rad/s", "--reference", "--json",
    ]  # fmt: skip
    s = json.loads(runner.invoke(app, [*args, "--axes", "-z,x,-y"]).stdout)
    assert s["rmse_deg"] < 1e-6 and s["reference"] == {"kind": "angle", "sign": 1}
    auto = json.loads(runner.invoke(app, [*args, "--axes", "auto"]).stdout)
    assert auto["axes_auto"]["gravity_axis"] == "-y"
    # auto finds the pitch axis and gravity; forward may come out reversed ((x, y) -> (-x, -y))
    assert auto["axes"] in ("-z,x,-y", "z,-x,-y") and auto["rmse_deg"] < 1e-6
    assert auto["axes_agreement"] > 0.99
    # the units matter: the same file read as g instead of counts is flagged, not silently used
    wrong = runner.invoke(app, [*args[:4], "--units", "t=ms,gyro=rad/s", "--axes", "-z,x,-y", "--json"])
    assert "are the accelerometer units right" in wrong.stderr


def test_propose_axes_warns_when_nothing_pitches():
    t = np.arange(0, 2, 0.01)
    acc = np.tile([0.0, 0.0, 1.0], (len(t), 1))
    rec = ImuRecording(t, acc, np.zeros_like(acc), origin="<still>", kind="table", profile="custom")
    prop = propose_axes(rec)
    assert prop["gravity_axis"] == "+z" and any("no clear pitch motion" in w for w in prop["warnings"])


@pytest.mark.parametrize(
    "args, message",
    [
        (["--axes", "y,x,z"], "left-handed"),
        (["--axes", "x,x,z"], "three different signed sensor axes"),
        (["--units", "accel=furlongs"], "units of accel: expected one of"),
        (["--map", "t=nope,ax=ax,ay=ay,az=az,gx=gx,gy=gy,gz=gz"], "expected a column 'nope' for t"),
        (["--map", "t=t"], "found none for ['ax', 'ay', 'az', 'gx', 'gy', 'gz']"),
        (["--reference"], "expected a reference"),
    ],
)
def test_bad_input_is_one_line_and_exit_2(tmp_path, args, message):
    t, th, acc, gyro = pitching_body(duration_s=1.0)
    path = tmp_path / "tab.csv"
    cols = {
        "t": t,
        "ax": acc[:, 0],
        "ay": acc[:, 1],
        "az": acc[:, 2],
        "gx": 0 * t,
        "gy": gyro[:, 1],
        "gz": 0 * t,
    }
    pd.DataFrame(cols).to_csv(path, index=False)
    base = ["attitude", str(path), "--map", "t=t,ax=ax,ay=ay,az=az,gx=gx,gy=gy,gz=gz"]
    if args[0] == "--map":
        base = base[:2]
    res = runner.invoke(app, [*base, *args])
    assert res.exit_code == 2, res.output
    assert message in res.stderr and len(res.stderr.strip().splitlines()) == 1


def test_float_input_is_not_clipped_to_int16(tmp_path):
    # a ±16 g / ±2000 deg/s recording: 4 g and 600 deg/s must stay what they are
    t = np.arange(0, 1, 0.01)
    path = tmp_path / "hi.csv"
    pd.DataFrame({"t": t, "ax": 4.0, "ay": 0.0, "az": 0.0, "gx": 0.0, "gy": 600.0, "gz": 0.0}).to_csv(path)
    prof = profile_from_options(mapping="t=t,ax=ax,ay=ay,az=az,gx=gx,gy=gy,gz=gz", units="accel=g,gyro=deg/s")
    rec = read_imu(path, profile=prof)
    assert rec.accel_g[:, 0].max() == 4.0 and rec.gyro_deg_s[:, 1].max() == 600.0
    assert load_profile("repoimu").axes == "y,z,x"


def test_robot_log_runs_exactly_the_firmware():
    path = TELEMETRY / "taps_controlled.csv"  # no dropped packets
    res = runner.invoke(app, ["attitude", str(path), "--json"])
    s = json.loads(res.stdout)
    assert s["axes"] == "x,y,z" and s["axes_source"] == "robot" and s["filter"]["idle_samples"] > 0
    rec = read_imu(path)
    tr = attitude(rec, cfg=FilterConfig.from_robot(load_robot())).trace
    logged = pd.read_csv(path)["pitch_est"].to_numpy()
    assert np.abs(tr["pitch_deg"].to_numpy() - logged).max() < 1e-4  # the log's 4-decimal rounding


def test_axes_text_round_trips_every_rotation():
    import itertools

    count = 0
    for perm in itertools.permutations("xyz"):
        for signs in itertools.product("+-", repeat=3):
            text = ",".join(("-" if s == "-" else "") + a for s, a in zip(signs, perm, strict=True))
            try:
                m = parse_axes(text)
            except InputError as exc:
                assert "left-handed" in str(exc)
                continue
            assert axes_text(m) == text and np.linalg.det(m) == pytest.approx(1.0)
            count += 1
    assert count == 24  # the proper rotations among the 48 signed permutations


# ----------------------------------------------------------------------------- the real pendulum
def test_target_on_the_real_pendulum_reproduces_the_python_api():
    path = shared_file("realdata", "imu", "pendulum_segment1.csv")
    peers = pd.read_csv(shared_file("realdata", "imu", "pendulum_segment1_peers.csv"))
    cmd = ["attitude", str(path), "--profile", "repoimu", "--reference", "--skip-s", "3", "--json"]
    res = runner.invoke(app, cmd)
    assert res.exit_code == 0, res.output
    s = json.loads(res.stdout)
    # the Python API as tests/test_control.py runs it (sensor columns remapped by hand, SI scales)
    raw = pd.read_csv(path, sep=";", skiprows=2, header=None).iloc[:, :14].to_numpy(dtype=float)
    t = raw[:, 0] - raw[0, 0]
    acc, gyro = raw[:, 5:8], raw[:, 8:11]
    counts = np.column_stack([acc[:, 1], acc[:, 2], acc[:, 0], gyro[:, 1], gyro[:, 2], gyro[:, 0]])
    imu = ImuMap(G, math.pi / 180.0, 4, 1, 0, -1, 2, 1)
    api = run_filter(t, counts, imu=imu, cfg=FilterConfig.from_robot(load_robot())).pitch_est_deg
    truth = peers["vicon_swing_deg"].to_numpy()
    d = (api - truth)[t >= 3.0]
    api_rmse = float(np.sqrt(np.mean((d - d.mean()) ** 2)))
    assert s["rmse_deg"] == pytest.approx(api_rmse, abs=1e-6)  # the truth column is rounded to 1e-5
    assert s["rmse_deg"] == pytest.approx(1.577, abs=0.001)
    assert s["samples"] == 4199 and s["axes"] == "y,z,x" and s["accel_rejected"] == 0
    # the reference is the peers file's vicon_swing_deg (stored to 5 decimals); our nose-up sign is
    # the right-handed one, the peers' is about +z of the sensor: opposite
    rec = read_imu(path, profile=load_profile("repoimu"))
    ours = attitude(rec, cfg=FilterConfig.from_robot(load_robot()), reference=True, skip_s=3.0).trace
    assert np.abs(ours["ref_pitch_deg"].to_numpy() + truth).max() < 2e-5
    assert np.abs(ours["pitch_deg"].to_numpy() + api).max() < 1e-9  # same filter, mirrored mounting
    assert propose_axes(rec)["axes"] == "y,z,x"


def test_peers_side_by_side_on_the_real_pendulum():
    pytest.importorskip("ahrs")
    pytest.importorskip("imufusion")
    path = shared_file("realdata", "imu", "pendulum_segment1.csv")
    res = runner.invoke(
        app,
        ["attitude", str(path), "--profile", "repoimu", "--reference", "--skip-s", "3", "--peers", "--json"],
    )
    rows = {r["filter"]: r["rmse_deg"] for r in json.loads(res.stdout)["peers"]}
    assert set(rows) == {"trackkit", "ahrs_madgwick", "ahrs_mahony", "ahrs_complementary", "fusion"}
    # the realdata README's figures for the same packages on the same input (±0.01)
    assert rows["ahrs_complementary"] == pytest.approx(1.55, abs=0.01)
    assert rows["ahrs_mahony"] == pytest.approx(1.56, abs=0.01)
    assert rows["ahrs_madgwick"] == pytest.approx(1.74, abs=0.01)
    assert rows["fusion"] == pytest.approx(1.84, abs=0.01)
    # ours within the README's 0.2 deg noise of the best, better than two of the four
    assert rows["trackkit"] <= min(rows.values()) + 0.2
    assert sum(rows["trackkit"] < v for k, v in rows.items() if k != "trackkit") >= 2


def test_peers_absent_is_a_clear_message(monkeypatch):
    from trackkit.analysis import attitude_peers

    monkeypatch.setattr(attitude_peers, "available", lambda: {"ahrs": False, "imufusion": False})
    t, th, acc, gyro = pitching_body(duration_s=1.0)
    tracks, notes = attitude_peers.run_peers(t, np.column_stack([acc, gyro]), tau_s=2.0)
    assert tracks == {} and "pip install 'trackkit[peers]'" in notes[0]


# ----------------------------------------------------------------------------- the robot's axis triple
def test_default_imu_triple_is_right_handed_for_an_x_forward_z_up_board():
    # body frame of docs/conventions.md: x forward, y left, z up (right-handed). Nose-up by θ is the
    # rotation -θ about +y (the nose rises), turning at ω_body = -θ' e_y; at rest the accelerometer
    # reads the gravity reaction R^T e_z. The MPU-6050 sits with its axes along the body's.
    robot = load_robot()
    imu = ImuMap.from_robot(robot)
    for theta, rate in ((25.0, 40.0), (-60.0, -10.0)):
        rot = Rotation.from_rotvec(np.radians(-theta) * np.array([0.0, 1.0, 0.0]))
        assert np.sign(rot.apply([1.0, 0.0, 0.0])[2]) == np.sign(theta)  # the nose goes up for θ > 0
        f = rot.inv().apply([0.0, 0.0, 1.0])
        w = np.array([0.0, -rate, 0.0])
        counts = np.r_[f * robot.imu.accel_lsb_per_g, w * robot.imu.gyro_lsb_per_deg_s]
        r, acc, _ = imu_inputs(counts, imu)
        assert r == pytest.approx(rate) and acc == pytest.approx(theta)
    # the former default (+gy with atan2(+ax, +az)) reads the rate with the wrong sign: left-handed
    assert (robot.imu.pitch_rate_axis, robot.imu.accel_pitch_x, robot.imu.accel_pitch_z) == (
        "-gy",
        "+ax",
        "+az",
    )
    with pytest.raises(InputError, match="expected pitch_rate_axis '-gy' for a right-handed board"):
        load_robot(overrides={"imu.pitch_rate_axis": "+gy"})
    # and the attitude command's axes for the robot's log are that same right-handed frame
    assert read_imu(TELEMETRY / "pitchup_30.csv").axes == "x,y,z"


@pytest.mark.parametrize("name", ["sine_A20_f1.csv", "pitchup_60.csv"])
def test_bundled_logs_agree_with_the_right_handed_triple(name):
    # the regenerated logs: gyro-integrated and accelerometer pitch agree under the robot's axes,
    # and under the former left-handed reading (+gy) they would disagree
    rec = read_imu(TELEMETRY / name)
    assert gyro_accel_agreement(rec, parse_axes(rec.axes)) > 0.95
    assert gyro_accel_agreement(rec, parse_axes("-x,-y,z")) > 0.95  # forward reversed: the same fit
    flipped = ImuRecording(rec.t_s, rec.accel_g, rec.gyro_deg_s * [1, -1, 1], rec.origin, "table", "x")
    assert gyro_accel_agreement(flipped, parse_axes("x,y,z")) < -0.95


def test_a_non_number_is_named_with_its_column_and_row(tmp_path):
    path = tmp_path / "bad.csv"
    path.write_text("t;ax;ay;az;gx;gy;gz\n0;0;0;1;0;0;0\n0,01;0;x;1;0;0;0\n")
    res = runner.invoke(
        app, ["attitude", str(path), "--sep", ";", "--map", "t=t,ax=ax,ay=ay,az=az,gx=gx,gy=gy,gz=gz"]
    )
    assert (
        res.exit_code == 2 and "expected numbers in column 'ay' (ay), found 'x' at data row 2" in res.stderr
    )
