"""Typed results (issue 12): each analysis returns a frozen dataclass whose to_dict() keeps the JSON keys.

The key lists below are the contract: they are the keys the CLI printed before the
results were typed (``trackkit sine/taps/step/replay/sim/attitude --json`` on the
bundled data), in that order. Definitions are not part of a result: the writers
attach the analysis' ``DEFINITIONS`` (``with_definitions``).
"""

from __future__ import annotations

import dataclasses
import json
import math
import pickle

import numpy as np
import pandas as pd
import pytest
from conftest import REPO

from trackkit.analysis import attitude, leap, replay, sine, step, swim, taps
from trackkit.config import load_protocol, load_robot
from trackkit.io.imu import ImuRecording
from trackkit.io.telemetry import read_telemetry
from trackkit.results import Result, with_definitions
from trackkit.trial import make_trial

TELEMETRY = REPO / "datasets" / "telemetry"

SINE_KEYS = [
    "freq_hz", "amplitude_deg", "amplitude_ratio", "phase_deg", "rmse_deg", "rmse_pct", "freq_source",
    "window_s", "samples", "offset_deg",
]  # fmt: skip
STEP_KEYS = [
    "target_deg", "rise_time_s", "reach_time_s", "settling_time_s", "overshoot_pct", "step_instant_s",
    "y0_deg", "window_s", "peak_deg",
]  # fmt: skip
PER_TAP = ["tap_times_s", "rest_deg", "rest_spread_deg", "max_excursion_deg", "recovery_s"]
TAPS_KEYS = [
    *PER_TAP, "band_deg", "hold_s", "rest_s", "schedule", "detection", "unscheduled", "baseline",
    "reduction_factor", "warnings",
]  # fmt: skip
TAPS_BASELINE_KEYS = [
    *PER_TAP, "band_deg", "hold_s", "rest_s", "schedule", "detection", "unscheduled", "warnings",
]  # fmt: skip
TAPS_PLAIN_KEYS = [*PER_TAP, "band_deg", "hold_s", "rest_s", "detection", "warnings"]
REPLAY_KEYS = [
    "samples", "pitch_est_max_diff_deg", "pitch_est_rms_diff_deg", "u_max_diff", "u_rms_diff",
    "rudder_max_diff_pct", "rudder_rms_diff_pct", "accel_rejected", "control_off_phases", "tilt_gate_deg",
    "gaps", "resync", "resync_samples", "quality",
]  # fmt: skip
SIDE_KEYS = [
    "leap_height_bl", "leap_length_bl", "exit_speed_m_s", "exit_angle_deg", "flight_time_s", "flight_g_m_s2",
    "max_speed_bl_s", "pitch_at_exit_deg", "flight_fit_method", "flight_fit_samples", "flight_fit_start_s",
    "flight_fit_end_s", "flight_fit_rms_mm", "exit_window_ms",
]  # fmt: skip
TOP_KEYS = ["max_speed_bl_s", "mean_speed_bl_s", "max_turn_rate_deg_s", "min_turn_radius_bl"]
ATTITUDE_KEYS = [
    "file", "samples", "duration_s", "rate_hz", "gaps", "axes", "axes_source", "axes_agreement", "profile",
    "units", "filter", "accel_rejected", "accel_rejected_frac", "f_norm_median_g", "pitch_deg_min",
    "pitch_deg_max", "warnings",
]  # fmt: skip


@pytest.fixture(scope="module")
def robot():
    return load_robot()


@pytest.fixture(scope="module")
def logs(robot):
    names = ("sine_A20_f0.33", "pitchup_30", "taps_controlled", "taps_uncontrolled")
    return {n: read_telemetry(TELEMETRY / f"{n}.csv", robot) for n in names}


def _check_round_trip(result, keys, definitions):
    """The JSON keys in order, dict-style reading = to_dict(), JSON-clean, frozen, definitions outside."""
    assert isinstance(result, Result) and dataclasses.is_dataclass(result)
    data = result.to_dict()
    assert list(data) == keys and list(result) == keys and len(result) == len(keys)
    assert json.loads(json.dumps(data)) == json.loads(json.dumps(dict(result)))
    for k in keys:
        assert json.dumps(result[k]) == json.dumps(data[k])
    assert "definitions" not in data and "definitions" not in result
    with pytest.raises(KeyError):
        result["definitions"]
    out = with_definitions(result)
    if definitions:
        assert list(out) == [*keys, "definitions"] and out["definitions"] == dict(definitions)
    else:
        assert out == data
    field = dataclasses.fields(result)[0].name
    with pytest.raises(dataclasses.FrozenInstanceError):
        setattr(result, field, None)
    assert dataclasses.replace(result) == result


def test_sine_result(logs):
    r = sine.sine_metrics(logs["sine_A20_f0.33"])
    _check_round_trip(r, SINE_KEYS, sine.DEFINITIONS)
    assert isinstance(r.window_s, tuple) and r.to_dict()["window_s"] == list(r.window_s)
    assert r.amplitude_ratio == r["amplitude_ratio"] and 0.9 < r.amplitude_ratio < 1.1


def test_step_result(logs):
    r = step.step_metrics(logs["pitchup_30"])
    _check_round_trip(r, STEP_KEYS, step.DEFINITIONS)
    assert r.target_deg == 30.0 and r.reach_time_s is not None and r.reach_time_s < r.settling_time_s + 1e-12


def test_step_result_without_a_step_size_keeps_the_null_keys():
    t = np.arange(0, 2, 0.01)
    tr = make_trial(pd.DataFrame({"t_s": t, "pitch_est_deg": np.where(t >= 1, 5.0, 0.0),
                                  "pitch_ref_deg": np.where(t >= 1, 5.0, 0.0)}))  # fmt: skip
    r = step.step_metrics(tr)  # the estimate was already there at the step instant: every time is 0
    assert list(r.to_dict()) == STEP_KEYS and r.reach_time_s == 0.0 and r.settling_time_s == 0.0


def test_taps_result_with_schedule_and_baseline(logs):
    proto = load_protocol("taps").with_case("controlled")
    r = taps.tap_metrics(logs["taps_controlled"], baseline=logs["taps_uncontrolled"], protocol=proto)
    _check_round_trip(r, TAPS_KEYS, taps.DEFINITIONS)
    d = r.to_dict()
    assert list(d["schedule"]) == ["planned_s", "offsets_s", "unscheduled_s", "missed_s", "all_matched"]
    assert list(d["detection"]) == ["jump_deg_s", "threshold_deg_s"] and list(d["unscheduled"]) == PER_TAP
    assert list(d["baseline"]) == TAPS_BASELINE_KEYS and "definitions" not in d["baseline"]
    assert isinstance(r.baseline, taps.TapMetrics) and isinstance(r.schedule, taps.TapSchedule)
    assert r.reduction_factor == pytest.approx(max(r.baseline.max_excursion_deg) / max(r.max_excursion_deg))
    assert r["schedule"]["all_matched"] is r.schedule.all_matched
    assert len(r.tap_times_s) == len(r.recovery_s) == len(r.rest_deg) > 0


def test_taps_result_without_options_leaves_their_keys_out(logs):
    r = taps.tap_metrics(logs["taps_controlled"])
    _check_round_trip(r, TAPS_PLAIN_KEYS, taps.DEFINITIONS)
    assert r.schedule is None and r.baseline is None and r.reduction_factor is None
    assert "reduction_factor" not in r and r.get("reduction_factor") is None


def test_replay_result_keeps_the_trace_out_of_the_json(logs, robot):
    r = replay.replay(logs["pitchup_30"], robot)
    _check_round_trip(r, REPLAY_KEYS, {})
    assert "trace" not in r and len(r.trace["t_s"]) == r.samples and "u" in r.trace


def _parabola_trial(vx=0.8, vz=1.2, g=9.81):
    t = np.arange(0, 0.4, 0.002)
    tt = t - 0.1
    z = 1000 * (vz * tt - 0.5 * g * tt**2)
    return make_trial(pd.DataFrame({"t_s": t, "x_mm": 1000 * vx * t, "z_mm": z, "pitch_deg": 40.0 + 0 * t}))


def test_side_result_and_its_dict_form():
    tr = _parabola_trial()
    r = leap.leap_metrics(tr, body_length_mm=65.0)
    _check_round_trip(r, SIDE_KEYS, r.definitions)
    assert r.flight_g_m_s2 == pytest.approx(9.81, rel=1e-3) and r.flight_fit_method == "ballistic"
    assert "50 ms" in r.definitions["exit_speed_m_s"]  # worded from the run's own settings
    legacy = leap.side_metrics(tr, body_length_mm=65.0)  # the tracker's editable dict
    assert legacy == with_definitions(r) and list(legacy)[-1] == "definitions"
    t = np.arange(0, 0.4, 0.002)
    below = make_trial(pd.DataFrame({"t_s": t, "x_mm": 800 * t, "z_mm": -100 - 10 * t}))
    nothing = leap.leap_metrics(below, body_length_mm=65.0)  # never above the water line
    assert list(nothing.to_dict()) == SIDE_KEYS and math.isnan(nothing.leap_height_bl)
    assert nothing.flight_fit_method is None


def test_top_result_and_its_dict_form():
    t = np.arange(0, 1.0, 0.01)
    w = np.radians(90.0)
    df = pd.DataFrame({"t_s": t, "x_mm": 100 * np.cos(w * t), "y_mm": 100 * np.sin(w * t),
                       "heading_deg": 90.0 + 90.0 * t})  # fmt: skip
    tr = make_trial(df, view="top")
    r = swim.swim_metrics(tr, body_length_mm=50.0)
    _check_round_trip(r, TOP_KEYS, r.definitions)
    assert r.max_turn_rate_deg_s == pytest.approx(90.0, abs=1e-6)
    assert swim.top_metrics(tr, body_length_mm=50.0) == with_definitions(r)


def test_attitude_summary():
    t = np.arange(0.0, 4.0, 0.01)
    th = np.radians(10.0 * np.sin(2 * np.pi * 0.5 * t))
    acc = np.column_stack([np.sin(th), 0 * t, np.cos(th)])
    gyro = np.column_stack([0 * t, -np.degrees(np.r_[0.0, np.diff(th) / np.diff(t)]), 0 * t])
    rec = ImuRecording(t, acc, gyro, origin="<sine>", kind="table", profile="custom", axes="x,y,z")
    s = attitude.attitude(rec).summary
    _check_round_trip(s, ATTITUDE_KEYS, attitude.DEFINITIONS)
    assert s.rmse_deg is None and "rmse_deg" not in s and s.samples == len(t)


def test_results_pickle_for_the_batch_workers(logs):
    r = sine.sine_metrics(logs["sine_A20_f0.33"])
    assert pickle.loads(pickle.dumps(r)) == r
