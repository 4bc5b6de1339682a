"""Tracking accuracy on the bundled synthetic videos (ground truth by construction)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from trackkit.config import load_robot
from trackkit.vision.track import TrackOptions, track_video

VIDEO = Path(__file__).resolve().parent.parent / "datasets" / "video"


def _truth(name: str) -> tuple[dict, pd.DataFrame]:
    return (
        json.loads((VIDEO / f"{name}_truth.json").read_text()),
        pd.read_csv(VIDEO / f"{name}_truth.csv"),
    )


@pytest.fixture(scope="module")
def side():
    info, gt = _truth("side_leap")
    opts = TrackOptions(view="side", px_per_mm=info["px_per_mm"], waterline=info["waterline_px"])
    return info, gt, track_video(VIDEO / "side_leap.mp4", opts, load_robot())


@pytest.fixture(scope="module")
def top():
    info, gt = _truth("top_turn")
    opts = TrackOptions(view="top", px_per_mm=info["px_per_mm"])
    return info, gt, track_video(VIDEO / "top_turn.mp4", opts, load_robot())


def _errors(gt: pd.DataFrame, result) -> np.ndarray:
    d = result.trial.data
    assert (d["frame"].to_numpy() == gt["frame"].to_numpy()).all()
    return np.hypot(d["x_px"] - gt["x_px"], d["y_px"] - gt["y_px"]).to_numpy()


@pytest.mark.parametrize("case", ["side", "top"])
def test_reference_point_error(case, request):
    info, gt, result = request.getfixturevalue(case)
    err = _errors(gt, result)
    assert np.isfinite(err).all(), "every frame tracked"
    assert np.median(err) <= 0.5
    assert np.percentile(err, 95) <= 1.5


@pytest.mark.parametrize("case", ["side", "top"])
def test_heading_never_flips(case, request):
    _, gt, result = request.getfixturevalue(case)
    ang = result.trial.data["angle_deg"].to_numpy()
    assert np.max(np.abs(ang - gt["angle_deg"].to_numpy())) < 5.0
    assert np.max(np.abs(np.diff(ang))) < 20.0


def test_side_leap_metrics(side):
    info, _, result = side
    m, true = result.metrics, info["metrics"]
    assert abs(m["leap_height_bl"] - true["leap_height_bl"]) <= 0.03
    assert abs(m["leap_length_bl"] - true["leap_length_bl"]) <= 0.05
    assert m["exit_speed_m_s"] == pytest.approx(true["exit_speed_m_s"], rel=0.03)
    assert abs(m["exit_angle_deg"] - true["exit_angle_deg"]) <= 2.0
    assert m["max_speed_bl_s"] == pytest.approx(true["max_speed_bl_s"], rel=0.02)
    assert set(m["definitions"]) >= {"leap_height_bl", "flight_g_m_s2"}


def test_top_turn_metrics(top):
    info, _, result = top
    m, true = result.metrics, info["metrics"]
    assert m["max_speed_bl_s"] == pytest.approx(true["max_speed_bl_s"], rel=0.02)
    assert m["max_turn_rate_deg_s"] == pytest.approx(true["max_turn_rate_deg_s"], rel=0.03)
    assert m["mean_speed_bl_s"] == pytest.approx(true["mean_speed_bl_s"], rel=0.02)


def test_track_trial_schema(side):
    _, _, result = side
    d = result.trial.data
    for col in (
        "frame",
        "t_s",
        "x_px",
        "y_px",
        "angle_deg",
        "x_mm",
        "z_mm",
        "pitch_deg",
        "vx_m_s",
        "vz_m_s",
        "speed_m_s",
        "speed_bl_s",
        "pitch_rate_deg_s",
        "area_px",
        "flag",
    ):
        assert col in d.columns
    sm = result.trial.meta.extra["smoother"]
    assert sm["window_from"] == "position noise" and sm["window_samples"] % 2 == 1
    # the window chosen holds the speed noise, or is the longest allowed
    cap = sm["window_samples"] + 2 > sm["max_window_ms"] * 1e-3 * result.info.fps
    assert sm["speed_noise"] <= sm["speed_noise_fraction"] * sm["median_speed"] or cap
    assert sm == result.info.smoother
    assert result.trial.meta.source == "video"


def test_auto_waterline_and_estimated_scale(side):
    info, _, _ = side
    result = track_video(VIDEO / "side_leap.mp4", TrackOptions(view="side", waterline="auto"), load_robot())
    assert abs(result.info.waterline_px - info["waterline_px"]) < 1.5
    assert result.info.px_per_mm == pytest.approx(info["px_per_mm"], rel=0.02)
    assert abs(result.metrics["leap_height_bl"] - info["metrics"]["leap_height_bl"]) <= 0.05
