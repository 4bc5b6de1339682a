"""trackkit.analysis.compare on constructed trials with a known time shift and known differences."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from trackkit.analysis.compare import align, compare, load_side, metric_table, surface_up_crossing_s
from trackkit.errors import InputError
from trackkit.trial import make_trial, write_trial

G = 9.81


def leap_track(
    t0_s: float,
    *,
    t_cross_s: float = 0.8,
    v_m_s: float = 1.0,
    angle_deg: float = 50.0,
    fps: float = 200.0,
    duration_s: float = 2.0,
    pitch_offset_deg: float = 0.0,
    protocol=None,
):
    """A leap in closed form: straight run up to the surface at ``t_cross_s`` (own clock ``t0_s`` later),
    then ballistic flight from (0, 0). Returns a side-view track on a clock starting at ``-t0_s``."""
    t = np.arange(int(duration_s * fps)) / fps
    tau = t - t_cross_s
    a = np.radians(angle_deg)
    vx, vz = v_m_s * np.cos(a), v_m_s * np.sin(a)
    x_mm = 1000 * vx * tau
    z_mm = np.where(tau < 0, 1000 * vz * tau, 1000 * (vz * tau - 0.5 * G * tau**2))
    vz_t = np.where(tau < 0, vz, vz - G * tau)
    speed = np.hypot(vx, vz_t)
    pitch = np.degrees(np.arctan2(vz_t, vx)) + pitch_offset_deg
    df = pd.DataFrame(
        {"t_s": t + t0_s, "x_mm": x_mm + 500.0, "z_mm": z_mm, "pitch_deg": pitch, "speed_m_s": speed}
    )
    return make_trial(df, view="side", source="sim", protocol=protocol, body_length_mm=65.0)


def test_surface_up_crossing_interpolates_and_skips_splash():
    t = np.arange(8.0)
    z = np.array([-5, 1, -1, -3, 2, 6, 3, -2], float)  # an early blip above 0, then the real exit
    assert surface_up_crossing_s(t, z) == pytest.approx(3 + 3 / 5)
    assert surface_up_crossing_s(t, -np.ones(8)) is None


def test_known_time_shift_is_recovered_and_trajectories_match():
    a = leap_track(0.0)
    b = leap_track(0.237)  # same motion, B's clock 0.237 s later
    res = compare(a, b, event="surface_up_crossing")
    assert res.alignment["event"] == "surface_up_crossing"
    assert res.alignment["offset_s"] == pytest.approx(0.237, abs=1e-9)
    assert res.alignment["t_a_s"] == pytest.approx(0.8, abs=1e-9)
    assert res.rmse["pitch_deg"] == pytest.approx(0.0, abs=1e-6)
    assert res.rmse["speed_m_s"] == pytest.approx(0.0, abs=1e-6)
    assert res.rmse["z_of_x_mm"] == pytest.approx(0.0, abs=1e-6)
    assert res.rmse["samples"]["pitch_deg"] > 300


def test_rmse_sees_known_differences():
    a = leap_track(0.0)
    b = leap_track(0.1, pitch_offset_deg=3.0)
    res = compare(a, b, event="surface_up_crossing")
    assert res.rmse["pitch_deg"] == pytest.approx(3.0, abs=1e-6)
    # a faster exit: z(x) differs by a known amount (flight parabola with another speed)
    fast = leap_track(0.1, v_m_s=1.1)
    res = compare(a, fast, event="surface_up_crossing")
    assert res.alignment["offset_s"] == pytest.approx(0.1, abs=1e-9)
    xa = a.column("x_mm") - 500.0
    a_rad = np.radians(50.0)

    def z_of_x(x_mm, v):
        x = x_mm / 1000
        z = np.where(x < 0, x * np.tan(a_rad), x * np.tan(a_rad) - G * x**2 / (2 * (v * np.cos(a_rad)) ** 2))
        return 1000 * z

    inside = (xa >= (fast.column("x_mm") - 500).min()) & (xa <= (fast.column("x_mm") - 500).max())
    expect = np.sqrt(np.mean((z_of_x(xa[inside], 1.1) - z_of_x(xa[inside], 1.0)) ** 2))
    assert res.rmse["z_of_x_mm"] == pytest.approx(expect, rel=0.02)
    assert res.rmse["z_of_x_mm"] > 10
    # metrics side by side: apex and range scale with v^2, flight time and exit speed with v
    m = res.metrics
    assert m["leap_height_bl"]["pct"] == pytest.approx(21.0, abs=0.5)
    assert m["leap_length_bl"]["pct"] == pytest.approx(21.0, abs=0.5)
    assert m["flight_time_s"]["pct"] == pytest.approx(10.0, abs=0.5)
    assert m["exit_speed_m_s"]["pct"] == pytest.approx(10.0, abs=1.0)
    assert m["leap_height_bl"]["diff"] == pytest.approx(m["leap_height_bl"]["b"] - m["leap_height_bl"]["a"])
    assert m["exit_angle_deg"]["diff"] == pytest.approx(0.0, abs=0.5)


def test_pitch_rmse_ignores_a_full_turn_of_unwrapping():
    a = leap_track(0.0)
    b = leap_track(0.1, pitch_offset_deg=360.0 + 2.0)
    assert compare(a, b, event="surface_up_crossing").rmse["pitch_deg"] == pytest.approx(2.0, abs=1e-6)


def test_protocol_chooses_the_event():
    a, b = leap_track(0.0, protocol="leap"), leap_track(0.3, protocol="leap")
    res = compare(a, b)
    assert res.alignment["event"] == "surface_up_crossing"
    assert res.alignment["chosen_from"] == "protocol leap"
    assert res.alignment["offset_s"] == pytest.approx(0.3, abs=1e-9)


def _step_telemetry(t_step_s: float, t0_s: float = 0.0):
    t = np.arange(0, 3, 0.01) + t0_s
    on = t - t0_s >= t_step_s
    ref = np.where(on, 60.0, 0.0)
    resp = np.where(on, 60 * (1 - np.exp(-np.clip(t - t0_s - t_step_s - 0.05, 0, None) / 0.15)), 0.0)
    phase = np.where(on, "PITCH_UP", "CRUISE")
    return make_trial(
        pd.DataFrame({"t_s": t, "phase": phase, "pitch_ref_deg": ref, "pitch_est_deg": resp}),
        source="telemetry",
    )


def test_step_alignment_by_phase_and_by_onset():
    a, b = _step_telemetry(1.0), _step_telemetry(1.0, t0_s=0.42)
    al = align(load_side(a), load_side(b), event="step")
    assert al["method"].startswith("first sample of phase PITCH_UP")
    assert al["offset_s"] == pytest.approx(0.42, abs=1e-9)
    # a track without commands on one side: both sides use the pitch onset detector
    d = a.data
    track = make_trial(pd.DataFrame({"t_s": d["t_s"] + 5.0, "pitch_deg": d["pitch_est_deg"]}), view="side")
    al = align(load_side(track), load_side(b), event="step")
    assert al["method"].startswith("pitch onset")
    assert al["offset_s"] == pytest.approx(0.42 - 5.0, abs=0.011)


def test_sine_alignment_from_data():
    def sine(t0_s):
        t = np.arange(0, 8, 0.01)
        in_sine = t >= 2.0
        ref = np.where(in_sine, 20 * np.sin(2 * np.pi * 0.33 * (t - 2.0)), 0.0)
        return make_trial(
            pd.DataFrame(
                {
                    "t_s": t + t0_s,
                    "phase": np.where(in_sine, "SINE", "IDLE"),
                    "pitch_ref_deg": ref,
                    "pitch_est_deg": 0.9 * ref,
                }
            ),
            source="telemetry",
        )

    res = compare(sine(0.0), sine(1.5))
    assert res.alignment["event"] == "sine" and res.alignment["chosen_from"] == "data"
    assert res.alignment["offset_s"] == pytest.approx(1.5, abs=1e-9)
    assert res.rmse["pitch_deg"] == pytest.approx(0.0, abs=1e-9)
    assert res.rmse["columns"]["pitch_deg"] == ["pitch_est_deg", "pitch_est_deg"]


def test_missing_event_is_a_clear_error():
    flat = make_trial(
        pd.DataFrame(
            {"t_s": [0.0, 1.0, 2.0], "x_mm": [0, 1, 2], "z_mm": [-5, -5, -5], "pitch_deg": [0, 0, 0]}
        ),
        view="side",
    )
    # the library names its parameter (event); the command line names its option (--align, below)
    with pytest.raises(InputError, match="event: expected the alignment event 'surface_up_crossing'"):
        compare(leap_track(0.0), flat, event="surface_up_crossing")
    with pytest.raises(InputError, match="^event: expected one of"):
        compare(leap_track(0.0), flat, event="apex")


def test_metric_table_diff_and_pct():
    table = metric_table(
        {"leap_height_bl": 1.6, "x": None, "zero": 0.0}, {"leap_height_bl": 2.0, "x": 1.0, "zero": 0.5}
    )
    assert table["leap_height_bl"]["diff"] == pytest.approx(0.4)
    assert table["leap_height_bl"]["pct"] == pytest.approx(25.0)
    assert table["x"] == {"a": None, "b": 1.0, "diff": None, "pct": None}
    assert table["zero"]["pct"] is None


def test_load_side_folder_and_joined_files(tmp_path):
    run = tmp_path / "run"
    write_trial(leap_track(0.0), run / "track.csv")
    (run / "metrics.json").write_text(json.dumps({"custom_metric_s": 1.25, "definitions": {"x": "y"}}))
    tel = _step_telemetry(1.0)
    write_trial(tel, tmp_path / "tel.csv")
    side = load_side(run)
    assert side.track is not None and side.telemetry is None
    assert side.metrics["custom_metric_s"] == 1.25
    joined = load_side(f"{run / 'track.csv'}+{tmp_path / 'tel.csv'}", sync=False)  # trusted to share a clock
    assert joined.track is not None and joined.telemetry is not None and joined.clock_sync is None
    with pytest.raises(InputError, match="best correlation"):  # they do not: a leap and a pitch-up log
        load_side(f"{run / 'track.csv'}+{tmp_path / 'tel.csv'}")
    with pytest.raises(InputError, match="found nothing there"):
        load_side(tmp_path / "nope")
    (tmp_path / "empty").mkdir()
    with pytest.raises(InputError, match="track.csv or telemetry.csv"):
        load_side(tmp_path / "empty")


# ----------------------------------------------------------------------------- the command
def _cli(*args):
    import subprocess
    import sys

    return subprocess.run([sys.executable, "-m", "trackkit", *map(str, args)], capture_output=True, text=True)


def test_compare_command_json_and_figures(tmp_path):
    from typer.testing import CliRunner

    from cli import app

    write_trial(leap_track(0.0, protocol="leap"), tmp_path / "a" / "track.csv")
    write_trial(leap_track(0.25, v_m_s=1.05, protocol="leap"), tmp_path / "b.csv")
    out = tmp_path / "cmp"
    result = CliRunner().invoke(
        app, ["compare", str(tmp_path / "a"), str(tmp_path / "b.csv"), "--json", "--out", str(out)]
    )
    assert result.exit_code == 0, result.output
    data = json.loads(result.output)
    assert {"metrics", "rmse", "alignment"} <= set(data)
    assert set(data["metrics"]["leap_height_bl"]) == {"a", "b", "diff", "pct"}
    assert data["alignment"]["offset_s"] == pytest.approx(0.25, abs=1e-6)
    for name in (
        "compare.json",
        "compare.md",
        "compare_trajectory.png",
        "compare_pitch.png",
        "compare_speed.png",
    ):
        assert (out / name).stat().st_size > 0, name
    assert json.loads((out / "compare.json").read_text())["alignment"] == data["alignment"]


@pytest.mark.parametrize(
    "case,message",
    [
        ("missing", "found nothing there"),
        ("align", "--align: expected one of"),
        ("noevent", "--align: expected the alignment event"),
    ],
)
def test_compare_command_bad_input(tmp_path, case, message):
    write_trial(leap_track(0.0), tmp_path / "a.csv")
    flat = make_trial(
        pd.DataFrame(
            {"t_s": [0.0, 1.0, 2.0], "x_mm": [0, 1, 2], "z_mm": [-5, -5, -5], "pitch_deg": [0, 0, 0]}
        ),
        view="side",
    )
    write_trial(flat, tmp_path / "flat.csv")
    b = {"missing": tmp_path / "nope.csv", "align": tmp_path / "a.csv", "noevent": tmp_path / "flat.csv"}[
        case
    ]
    extra = ["--align", "apex"] if case == "align" else ["--align", "surface_up_crossing"]
    out = tmp_path / "out"
    if case == "missing":  # the real process: one line on stderr, nothing on stdout
        proc = _cli("compare", tmp_path / "a.csv", b, "--out", out, *extra)
        assert proc.returncode == 2 and proc.stdout == ""
        assert proc.stderr.count("\n") == 1 and message in proc.stderr, proc.stderr
        assert "Traceback" not in proc.stderr
    else:
        from typer.testing import CliRunner

        from cli import app

        result = CliRunner().invoke(
            app, ["compare", str(tmp_path / "a.csv"), str(b), "--out", str(out), *extra]
        )
        assert result.exit_code == 2
        assert result.output.count("\n") == 1 and message in result.output, result.output
    assert not out.exists()


# ----------------------------------------------------------------------------- telemetry logs and mixes
TEL = __import__("pathlib").Path(__file__).resolve().parent.parent / "datasets" / "telemetry"


def _later_log(src, dst, skip_ms):
    """The same log with its first ``skip_ms`` cut off (the logger started later)."""
    frame = pd.read_csv(src)
    frame[frame["t_ms"] >= skip_ms].to_csv(dst, index=False)
    return dst


def test_sine_logs_align_on_the_first_sine_sample_and_compare_sine_metrics(tmp_path):
    a = TEL / "sine_A20_f0.33.csv"
    b = _later_log(TEL / "sine_A10_f0.33.csv", tmp_path / "later.csv", 1500)
    res = compare(a, b, protocol=__import__("trackkit.config").config.load_protocol("sine_pivot"))
    assert res.alignment["event"] == "sine" and res.alignment["method"] == "first sample of phase SINE"
    assert res.alignment["offset_s"] == pytest.approx(-1.5, abs=0.03)  # up to one log interval of jitter
    assert res.metrics["amplitude_deg"]["a"] == pytest.approx(20.0, rel=1e-3)
    assert res.metrics["amplitude_deg"]["pct"] == pytest.approx(-50.0, abs=0.1)
    assert res.metrics["amplitude_ratio"]["diff"] == pytest.approx(0.0, abs=0.01)  # same dynamics, both logs


def test_step_logs_compare_step_metrics():
    res = compare(TEL / "pitchup_30.csv", TEL / "pitchup_60.csv", event="step")
    assert res.alignment["method"].startswith("first sample of phase PITCH_UP")
    assert res.metrics["target_deg"]["a"] == pytest.approx(30.0) and res.metrics["target_deg"]["pct"] == 100.0


def test_tap_logs_align_on_the_first_tap_and_compare_tap_metrics():
    from trackkit.config import load_protocol

    res = compare(TEL / "taps_controlled.csv", TEL / "taps_uncontrolled.csv", protocol=load_protocol("taps"))
    assert res.alignment["event"] == "tap"
    assert res.alignment["t_a_s"] == pytest.approx(3.0, abs=0.02)  # the generator's first tap
    assert res.metrics["taps"]["a"] == res.metrics["taps"]["b"] == 3
    assert res.metrics["max_excursion_deg"]["b"] > 2 * res.metrics["max_excursion_deg"]["a"]


def test_simulation_folder_against_a_telemetry_log(tmp_path):
    """A mix: a `trackkit sim` folder (track + telemetry + metrics.json) against a bare robot log."""
    import sim2d
    from trackkit.config import load_protocol, load_robot

    protocol = load_protocol("sine_pivot").with_case("A20_f0.33")
    sim2d.write_outputs(sim2d.simulate(protocol, load_robot(), seed=0), tmp_path / "sim")
    res = compare(TEL / "sine_A20_f0.33.csv", tmp_path / "sim")
    assert res.b.track is not None and res.b.telemetry is not None
    assert res.alignment["event"] == "sine"
    assert res.rmse["columns"]["pitch_deg"] == ["pitch_est_deg", "pitch_est_deg"]  # like for like
    assert res.rmse["pitch_deg"] is not None and res.rmse["z_of_x_mm"] is None
    assert res.metrics["amplitude_deg"]["diff"] == pytest.approx(0.0, abs=0.05)
    assert res.metrics["amplitude_ratio"]["b"] > 0.5
    assert "leap_height_bl" not in res.metrics  # no leap on the pivot


def test_video_track_and_robot_log_are_synced_by_pitch(tmp_path):
    """A mix with two clocks: a 'video' track (camera clock) joined with the robot's own log (board
    clock). The log is put on the camera's clock by correlating the tracked pitch with pitch_est."""
    import sim2d
    from trackkit.config import load_protocol, load_robot

    run = sim2d.simulate(load_protocol("pitch_up").with_case("up60"), load_robot(), seed=0)
    sim2d.write_outputs(run, tmp_path / "sim")  # telemetry.csv: board clock = sim clock
    truth = run.track
    camera_t = np.arange(0.4, 2.9, 1 / 250)  # the camera starts 0.4 s into the run; its clock starts at 0
    video = pd.DataFrame({"t_s": camera_t - 0.4})
    for col in ("x_mm", "z_mm", "pitch_deg"):
        video[col] = np.interp(camera_t, truth.t_s, truth.column(col))
    write_trial(make_trial(video, view="side", source="video", protocol="pitch_up"), tmp_path / "video.csv")
    side = load_side(f"{tmp_path / 'video.csv'}+{tmp_path / 'sim' / 'telemetry.csv'}")
    assert side.clock_sync["telemetry_offset_s"] == pytest.approx(0.4, abs=0.02)  # the estimate lags a little
    assert side.clock_sync["correlation"] > 0.95
    res = compare(f"{tmp_path / 'video.csv'}+{tmp_path / 'sim' / 'telemetry.csv'}", tmp_path / "sim")
    assert res.alignment["event"] == "step" and res.alignment["method"].startswith("first sample of phase")
    assert res.alignment["offset_s"] == pytest.approx(0.4, abs=0.02)
    assert (
        "a" in res.alignment["clock_sync"] and "b" not in res.alignment["clock_sync"]
    )  # a sim folder: one clock
    # the same run, once aligned; what is left comes from the ~6 ms the on-board estimate lags the truth
    assert res.rmse["pitch_deg"] < 1.0
    # unrelated files are refused rather than silently mis-synced
    noise = make_trial(
        pd.DataFrame(
            {
                "t_s": np.arange(0, 3, 0.01),
                "pitch_est_deg": np.random.default_rng(0).standard_normal(300),
                "phase": "CRUISE",
            }
        ),
        source="telemetry",
    )
    with pytest.raises(InputError, match="best correlation"):
        load_side([load_side(tmp_path / "video.csv").track, noise])


def test_top_view_tracks_compare_swim_metrics_and_heading():
    t = np.arange(0, 2, 0.01)

    def top(t0, turn_deg_s):
        heading = turn_deg_s * t
        x = np.cumsum(np.cos(np.radians(heading))) * 5.0
        y = np.cumsum(np.sin(np.radians(heading))) * 5.0
        df = pd.DataFrame({"t_s": t + t0, "x_mm": x, "y_mm": y, "heading_deg": heading + 360.0 * (t0 > 0)})
        return make_trial(df, view="top", body_length_mm=65.0)

    res = compare(top(0.0, 90.0), top(0.5, 99.0), event="start")
    assert res.rmse["heading_deg"] == pytest.approx(
        np.sqrt(np.mean((9.0 * t) ** 2)), rel=1e-6
    )  # 360 unwrapped
    assert res.metrics["max_turn_rate_deg_s"]["pct"] == pytest.approx(10.0, abs=0.5)
    assert res.rmse["z_of_x_mm"] is None


@pytest.fixture(scope="module")
def sim_runs(tmp_path_factory):
    """Simulated trials (track + the robot's own log, one clock) for the sync tests."""
    import sim2d
    from trackkit.config import load_protocol, load_robot

    out = tmp_path_factory.mktemp("sync")
    for name, case in (("leap", None), ("pitch_up", "up60"), ("water_exit", None)):
        protocol = load_protocol(name) if case is None else load_protocol(name).with_case(case)
        sim2d.write_outputs(sim2d.simulate(protocol, load_robot(), seed=3), out / name)
    return out


def _camera(track_csv: Path, out: Path, shift_s: float = 0.4) -> Path:
    """The track on a camera clock that starts ``shift_s`` into the run."""
    from trackkit.trial import read_trial

    truth = read_trial(track_csv)
    keep = truth.t_s >= shift_s
    video = pd.DataFrame({"t_s": truth.t_s[keep] - shift_s, "pitch_deg": truth.column("pitch_deg")[keep]})
    video["x_mm"], video["z_mm"] = truth.column("x_mm")[keep], truth.column("z_mm")[keep]
    path = out / f"{track_csv.parent.name}_video.csv"
    write_trial(make_trial(video, view="side", source="video"), path)
    return path


def _shuffled(log_csv: Path, out: Path, seed: int) -> Path:
    lines = log_csv.read_text().splitlines()
    body = lines[1:]
    blocks = np.array_split(np.arange(len(body)), 12)
    order = np.random.default_rng(seed).permutation(12)
    est = [body[i].split(",")[11] for b in (blocks[j] for j in order) for i in b]
    rows = [",".join([*r.split(",")[:11], e, *r.split(",")[12:]]) for r, e in zip(body, est, strict=True)]
    path = out / f"shuffled{seed}_{log_csv.parent.name}.csv"
    path.write_text("\n".join([lines[0], *rows]) + "\n")
    return path


def test_clock_sync_accepts_one_trial_and_refuses_unrelated_shuffled_and_other_runs(sim_runs, tmp_path):
    shifts = {"leap": 0.4, "pitch_up": 0.4, "water_exit": 0.1}  # the exit's gyro saturates at ~0.5 s
    same = {name: (_camera(sim_runs / name / "track.csv", tmp_path, shift), sim_runs / name / "telemetry.csv")
            for name, shift in shifts.items()}  # fmt: skip
    for name, (video, log) in same.items():
        side = load_side(f"{video}+{log}")
        assert side.clock_sync["telemetry_offset_s"] == pytest.approx(shifts[name], abs=0.02)
        assert side.clock_sync["rms_deg"] <= side.clock_sync["rms_limit_deg"]
    leap_video, pu_video = same["leap"][0], same["pitch_up"][0]
    unrelated = [
        (leap_video, TEL / "sine_A20_f0.33.csv"),  # the case: r = 0.88 passed before
        (leap_video, TEL / "sine_A10_f0.33.csv"),
        (leap_video, TEL / "taps_uncontrolled.csv"),
        (leap_video, sim_runs / "pitch_up" / "telemetry.csv"),
        (pu_video, TEL / "sine_A20_f0.2.csv"),
        (pu_video, sim_runs / "leap" / "telemetry.csv"),
        (pu_video, TEL / "pitchup_60.csv"),  # another run of the same step, made by other hands
        (leap_video, _shuffled(sim_runs / "leap" / "telemetry.csv", tmp_path, 0)),
        (pu_video, _shuffled(sim_runs / "pitch_up" / "telemetry.csv", tmp_path, 1)),
    ]
    for video, log in unrelated:
        with pytest.raises(InputError, match="same trial"):
            load_side(f"{video}+{log}")
