"""The top-level Python API (trackkit/api.py): names, paths and objects alike; lazy import."""

from __future__ import annotations

import dataclasses
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import trackkit as tk
from trackkit.errors import InputError

REPO_DIR = Path(__file__).resolve().parents[1]
DATA = REPO_DIR / "datasets"


def _run(code: str, tmp_path: Path) -> subprocess.CompletedProcess:
    env = {**os.environ, "PYTHONPATH": str(REPO_DIR)}
    return subprocess.run(
        [sys.executable, "-c", code], cwd=tmp_path, env=env, capture_output=True, text=True, timeout=120
    )


def test_import_trackkit_is_light_and_each_entry_point_loads_its_own_subsystem(tmp_path):
    done = _run(
        "import sys, trackkit as tk; heavy = ('trackkit.api', 'numpy', 'pandas', 'cv2', 'scipy');"
        "print([m for m in heavy if m in sys.modules]); tk.load_protocol;"
        "print('trackkit.api' in sys.modules);"
        "tk.load_protocol('leap'); tk.load_robot(); tk.read_trial('measured_leap');"
        "print([m for m in ('cv2', 'trackkit.vision.track', 'pymunk') if m in sys.modules]);"
        "print(tk.TrackResult.__module__, 'cv2' in sys.modules)",
        tmp_path,
    )
    assert done.returncode == 0, done.stderr
    assert done.stdout.split("\n")[:4] == ["[]", "True", "[]", "trackkit.vision.track True"]


@pytest.mark.slow  # a fresh process; in-process, the README doctest and the simulate test cover it
def test_the_issues_one_liner(tmp_path):
    done = _run("import trackkit as tk; print(tk.simulate('leap').metrics['leap_height_bl'])", tmp_path)
    assert done.returncode == 0, done.stderr
    assert 1.0 < float(done.stdout) < 3.0
    assert done.stderr == ""


def test_unknown_attribute_is_an_attribute_error():
    with pytest.raises(AttributeError, match="no attribute 'nope'"):
        _ = tk.nope
    assert {"track", "simulate", "fit"} <= set(dir(tk))


def test_fit_stays_the_function_after_the_fitting_module_is_imported():
    import trackkit.fitting  # noqa: F401

    assert callable(tk.fit) and tk.fit.__module__ == "trackkit.api"


def test_robot_and_protocol_by_name_path_or_object():
    robot_file = REPO_DIR / "trackkit" / "data" / "robot.toml"
    by_default, by_path = tk.load_robot(), tk.load_robot(robot_file)
    assert by_default == by_path
    assert tk.load_robot(by_path) is by_path
    assert tk.load_robot(robot_file, overrides={"controller.kp": 8.0}).controller.kp == 8.0
    with pytest.raises(InputError, match="loaded Robot"):
        tk.load_robot(by_path, overrides={"controller.kp": 8.0})
    leap = tk.load_protocol("leap")
    from_path = tk.load_protocol(REPO_DIR / "protocols" / "leap.toml")
    assert dataclasses.replace(from_path, source="") == dataclasses.replace(leap, source="")
    assert tk.load_protocol(leap) is leap
    up60 = tk.load_protocol("pitch_up", case="up60")
    assert up60.find_phase("PITCH_UP").pitch_target_deg == 60.0
    from_object = tk.load_protocol(tk.load_protocol("pitch_up"), case="up60")
    assert from_object.find_phase("PITCH_UP") == up60.find_phase("PITCH_UP")


def test_telemetry_by_bundled_name_equals_by_path_and_trials_pass_through():
    by_name = tk.read_telemetry("sine_A20_f0.33")
    by_path = tk.read_telemetry(DATA / "telemetry" / "sine_A20_f0.33.csv")
    assert by_name.data.equals(by_path.data)
    assert tk.read_telemetry(by_name) is by_name
    m_name, m_trial = tk.sine_metrics("sine_A20_f0.33"), tk.sine_metrics(by_path)
    assert m_name["amplitude_ratio"] == m_trial["amplitude_ratio"]
    assert m_name["amplitude_ratio"] == pytest.approx(1.0, abs=0.1)


def test_unknown_sample_name_lists_the_bundled_ones():
    with pytest.raises(InputError, match=r"bundled sample name in \[.*'taps_controlled'"):
        tk.read_telemetry("no_such_log")
    with pytest.raises(InputError, match="'side_leap'"):
        tk.track("no_such_video")


def test_simulate_routes_set_keys_like_the_cli_and_is_deterministic():
    base = tk.simulate("leap", seed=3)
    same = tk.simulate("leap", seed=3)
    assert np.array_equal(base.track.data["z_mm"].to_numpy(), same.track.data["z_mm"].to_numpy())
    assert base.track.meta.source == "sim" and base.telemetry.meta.source == "telemetry"
    assert {"t_s", "pitch_est_deg", "pitch_ref_deg"} <= set(base.telemetry.data.columns)
    weak = tk.simulate("leap", seed=3, set={"hydro.thrust_scale": 0.7, "initial.z_mm": -100.0})
    assert weak.run.robot.hydro.thrust_scale == 0.7  # a robot key
    assert weak.run.protocol.initial.z_mm == -100.0  # a protocol key
    assert weak.track.data["z_mm"].iloc[0] == pytest.approx(-100.0, abs=1.0)
    # 30 % less thrust leaps lower: 0.69x the apex now that the leap is monotonic in thrust (the 0.6
    # margin was the old, ill-conditioned leap's)
    assert weak.metrics["leap_height_bl"] < 0.8 * base.metrics["leap_height_bl"]
    assert set(base.to_dict()) == {"protocol", "metrics", "events", "truth"}


def test_track_gives_trial_metrics_and_quality_of_the_bundled_video():
    result = tk.track("side_leap", px_per_mm=1.4)
    q = result.quality
    assert q["frames"] == len(result.trial.data) and q["frames_lost"] == 0
    assert q["tracked_fraction"] == 1.0 and q["warnings"] == []
    import json

    truth = json.loads((DATA / "video" / "side_leap_truth.json").read_text())["metrics"]
    assert result.metrics["leap_height_bl"] == pytest.approx(truth["leap_height_bl"], abs=0.05)
    with pytest.raises(InputError, match="TrackOptions fields"):
        tk.track("side_leap", no_such_option=1)
    same = tk.compare(result, result)  # a TrackResult is a side of a comparison
    # compare recomputes both sides with one fixed smoother (9 samples); the track's own metrics use
    # the window chosen from its noise: the apex differs by 1e-5 BL here
    a = same.to_dict()["metrics"]["leap_height_bl"]["a"]
    assert a == pytest.approx(result.metrics["leap_height_bl"], abs=1e-3)


def test_dyno_and_bseries_adapters_match_the_library():
    from trackkit.bundled import bundled_path
    from trackkit.config import Propeller, load_robot
    from trackkit.dyno import analyse_session
    from trackkit.propeller import bollard_point

    session = bundled_path("datasets", "dyno", "session.toml")
    assert tk.analyse_dyno("session").to_dict() == analyse_session(session).to_dict()
    with pytest.raises(InputError, match="session TOML"):
        tk.analyse_dyno("B2_D20")
    op = tk.bseries(blades=3, diameter_mm=20.0)
    assert op == bollard_point(Propeller(3, 20.0, 0.6, 0.40), load_robot().motor)
