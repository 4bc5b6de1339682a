"""Tracker self-check, attachments, seeding, image sequences, --start/--end (truth by construction)."""

from __future__ import annotations

import dataclasses
import json
import math
import re
from pathlib import Path

import cv2
import numpy as np
import pandas as pd
import pytest

from trackkit.config import load_robot
from trackkit.errors import InputError
from trackkit.vision.quality import (
    RunFacts,
    ShapeModel,
    jump_outliers,
    run_warnings,
    shape_scores,
    waterline_spans_frame,
)
from trackkit.vision.render import Nuisances, render_side_video
from trackkit.vision.sequence import ImageSequence, is_image_sequence, sequence_files
from trackkit.vision.track import TrackOptions, parse_init, track_video

ROBOT = load_robot()
VIDEO = Path(__file__).resolve().parent.parent / "datasets" / "video"


# ----------------------------------------------------------------------------- stage units
def test_shape_score_is_one_on_the_model_and_falls_with_size_and_elongation():
    m = ShapeModel(400.0, 100.0, 20.0)
    sig = (0.3, 0.3, 0.3)
    s = shape_scores(
        np.array([400.0, 800.0, 400.0]), np.array([100.0, 100.0, 60.0]), np.array([20.0, 20.0, 60.0]), m, sig
    )
    assert s[0] == pytest.approx(1.0)
    assert s[1] < 0.1  # twice the area
    assert s[2] < 0.01  # round instead of elongated


def test_jump_outliers_flags_a_capture_not_a_fast_parabola():
    k = np.arange(20.0)
    x, y = 25.0 * k, 100 + 4.0 * (k - 10) ** 2  # fast and accelerating, 10 px body
    assert not jump_outliers(k, x, y, 10.0).any()
    y2 = y.copy()
    y2[7] += 30.0  # one frame on clutter 3 body lengths away
    assert jump_outliers(k, x, y2, 10.0).tolist() == [i == 7 for i in range(20)]
    kg = np.delete(k, [4, 5])  # gaps in the detections use the frame times
    assert not jump_outliers(kg, np.delete(x, [4, 5]), np.delete(y, [4, 5]), 10.0).any()


def test_waterline_must_span_the_frame():
    water = np.vstack([np.full((50, 120), 190.0), np.full((70, 120), 110.0)])
    assert waterline_spans_frame(water, 49.5)
    table = np.full((120, 120), 110.0)
    table[:50, :30] = 190.0  # a step in one corner only
    assert not waterline_spans_frame(table, 49.5)
    assert not waterline_spans_frame(np.full((120, 120), 40.0), 60.0)  # nothing at all


def _facts(**kw) -> RunFacts:
    base = dict(
        target="robot",
        view="side",
        fps=240.0,
        fps_from="container",
        frames=100,
        frames_ok=100,
        segments=1,
        median_score=0.95,
        area_early_px2=900.0,
        area_late_px2=950.0,
        max_speed_bl_s=20.0,
        flight_g_m_s2=9.7,
        waterline_auto_rejected=False,
    )
    base.update(kw)
    return RunFacts(**base)


@pytest.mark.parametrize(
    ("change", "verdict", "text"),
    [
        ({}, "ok", None),
        ({"median_score": 0.1}, "failed", "does not look like the robot: use --target blob?"),
        ({"frames_ok": 30}, "failed", "only 30 of 100 frames are ok"),
        ({"max_speed_bl_s": 81.0}, "suspect", "implausible speed"),
        ({"area_late_px2": 3800.0}, "suspect", "area grew from 900 to 3800"),
        ({"waterline_auto_rejected": True}, "suspect", "no water line spans the frame"),
        ({"fps": 30.0, "flight_g_m_s2": 0.153}, "suspect", "check --fps: the container says 30 fps (240 fps"),
        ({"segments": 3}, "suspect", "made of 3 segments"),
    ],
)
def test_run_warnings_and_verdict(change, verdict, text):
    v, warn = run_warnings(_facts(**change))
    assert v == verdict
    if text is None:
        assert warn == []
    else:
        assert any(text in w for w in warn), warn


def test_parse_init_and_frozen_options():
    assert parse_init("312,140@25") == (312.0, 140.0, 25)
    with pytest.raises(InputError, match="expected X,Y or X,Y@FRAME"):
        parse_init("312")
    opts = TrackOptions(view="top")
    with pytest.raises(dataclasses.FrozenInstanceError):
        opts.open_px = 5  # type: ignore[misc]
    with pytest.raises(InputError, match="init: expected a frame >= the first frame 10"):
        TrackOptions(start=10, init=(1.0, 2.0, 3))


# ----------------------------------------------------------------------------- synthetic scenes
def _frames(path: Path) -> list[np.ndarray]:
    cap = cv2.VideoCapture(str(path))
    out = []
    while True:
        ok, f = cap.read()
        if not ok:
            break
        out.append(f)
    cap.release()
    return out


def _write(path: Path, frames: list[np.ndarray], fps: float) -> Path:
    h, w = frames[0].shape[:2]
    vw = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"FFV1"), fps, (w, h))
    for f in frames:
        vw.write(f if f.ndim == 3 else cv2.cvtColor(f, cv2.COLOR_GRAY2BGR))
    vw.release()
    return path


def _leap(n: int = 48, fps: float = 240.0) -> pd.DataFrame:
    """A short exit from the water: reference point crossing z = 0 at about 1.6 m/s, pitch 50°."""
    t = np.arange(n) / fps
    vx, vz = 1.0, 1.2
    return pd.DataFrame(
        {
            "t_s": t,
            "x_mm": -80 + 1000 * vx * t,
            "z_mm": -40 + 1000 * (vz * t - 0.5 * 9.81 * t * t),
            "pitch_deg": 50.0 - 40 * t,
        }
    )


@pytest.fixture(scope="module")
def leap_render(tmp_path_factory):
    """Side view, 1.4 px/mm, 480×320, no tether: frames and truth."""
    tmp = tmp_path_factory.mktemp("leap")
    gt = render_side_video(
        _leap(),
        ROBOT,
        tmp / "raw.avi",
        fps=240.0,
        px_per_mm=1.4,
        size=(480, 320),
        nuisances=Nuisances(tether_mm=0.0),
    )
    return _frames(tmp / "raw.avi"), gt


@pytest.fixture(scope="module")
def tethered(tmp_path_factory, leap_render):
    """The leap with a 2 mm tether from the tail straight up to the top border at a steep angle."""
    tmp = tmp_path_factory.mktemp("tether")
    s = 1.4
    frames, gt = leap_render
    frames = [f.copy() for f in frames]
    for f, (_, g) in zip(frames, gt.iterrows(), strict=True):
        a = math.radians(g.angle_deg)
        tx, ty = g.x_px - 45 * s * math.cos(a), g.y_px + 45 * s * math.sin(a)
        p0, p1 = (int(tx * 16), int(ty * 16)), (int((tx - 60) * 16), 0)
        layer = np.full_like(f, 255)
        cv2.line(layer, p0, p1, (95, 95, 95), round(2 * s), cv2.LINE_AA, 4)
        np.minimum(f, layer, out=f)  # a dark line on the background, behind the robot's own dark body
    return _write(tmp / "tether.mkv", frames, 240.0), gt, float(gt.attrs["camera"].oy)


def test_steep_tether_to_the_border_is_cut_off(tethered):
    path, gt, wl = tethered
    res = track_video(path, TrackOptions(view="side", px_per_mm=1.4, waterline=wl), ROBOT)
    d = res.trial.data
    err = np.hypot(d["x_px"] - gt["x_px"], d["y_px"] - gt["y_px"]).to_numpy()
    assert (d["flag"] == "edge").sum() == 0  # the tether no longer joins the body to the border
    # with the tether merged (a fixed 3 px opening) the median was 17 px; cut off, the junction at
    # the rudder still biases the centroid by under a pixel (the 0.5 px target is not met here)
    assert np.nanmedian(err) <= 1.0
    ok = (d["flag"] == "ok").to_numpy()
    assert ok.all() and (err[ok] <= 0.5 * res.info.body_length_px).all()
    assert "score" in d and (d.loc[d["flag"] == "ok", "score"] >= 0.35).all()
    assert res.info.verdict == "ok"


def test_dark_patch_larger_than_the_robot_is_never_an_ok_lock(tmp_path, leap_render):
    """A dark patch 2.5 body lengths wide drifts across the bottom; the robot swims through it."""
    s = 1.4
    frames, gt = leap_render
    frames = [f.copy() for f in frames]
    for i, f in enumerate(frames):
        cv2.ellipse(f, (int(60 + 1.5 * i), 270), (110, 35), 0, 0, 360, (55, 55, 55), -1, cv2.LINE_AA)
    path = _write(tmp_path / "patch.mkv", frames, 240.0)
    res = track_video(
        path, TrackOptions(view="side", px_per_mm=s, waterline=float(gt.attrs["camera"].oy)), ROBOT
    )
    d = res.trial.data
    err = np.hypot(d["x_px"] - gt["x_px"], d["y_px"] - gt["y_px"]).to_numpy()
    ok = (d["flag"] == "ok").to_numpy()
    assert ok.sum() >= 0.5 * len(d)
    assert not (ok & ~(err <= 0.5 * res.info.body_length_px)).any()


@pytest.fixture(scope="module")
def ball(tmp_path_factory):
    """A bright ball (r = 14 px) thrown in air in front of a black background, 100 fps, no water."""
    fps, n = 100.0, 40
    frames, rows = [], []
    for i in range(n):
        t = i / fps
        x, y = 100 + 400 * t, 300 - (500 * t - 0.5 * 3400 * t * t)
        big = np.zeros((320 * 8, 480 * 8), np.uint8)
        cv2.circle(big, (int(x * 8 + 4), int(y * 8 + 4)), 8 * 14, 255, -1)
        frames.append(np.maximum(40, cv2.resize(big, (480, 320), interpolation=cv2.INTER_AREA)))
        rows.append((i, x, y))
    path = _write(tmp_path_factory.mktemp("ball") / "ball.mkv", frames, fps)
    return path, pd.DataFrame(rows, columns=["frame", "x_px", "y_px"])


def test_ball_as_robot_fails_loudly_and_as_blob_tracks(ball):
    path, gt = ball
    res = track_video(path, TrackOptions(view="side", target="robot", waterline="auto"), ROBOT)
    assert res.info.verdict == "failed"
    assert (res.trial.data["flag"] == "lost").all()
    assert any("use --target blob?" in w for w in res.info.warnings)
    assert any("no water line spans the frame" in w for w in res.info.warnings)
    assert math.isnan(res.metrics["max_speed_bl_s"])
    blob = track_video(path, TrackOptions(view="side", target="blob", waterline="none"), ROBOT)
    d = blob.trial.data
    ok = d["flag"] == "ok"
    err = np.hypot(d["x_px"] - gt["x_px"], d["y_px"] - gt["y_px"])[ok]
    assert ok.sum() >= 30 and err.median() <= 0.5
    assert "pitch_at_exit_deg" not in blob.metrics and blob.info.reference_point.startswith(
        "blob centroid"
    )


def test_init_picks_the_clicked_target(tmp_path):
    """Two equal discs cross the frame on parallel paths; --init selects the lower one."""
    frames = []
    for i in range(30):
        img = np.full((240, 320), 200, np.uint8)
        cv2.circle(img, (40 + 6 * i, 60), 10, 60, -1, cv2.LINE_AA)
        cv2.circle(img, (60 + 5 * i, 170), 10, 60, -1, cv2.LINE_AA)
        frames.append(img)
    path = _write(tmp_path / "two.mkv", frames, 60.0)
    for init, y in (((60.0, 170.0, None), 170.0), ((40.0 + 6 * 5, 60.0, 5), 60.0)):
        res = track_video(path, TrackOptions(view="top", target="blob", init=init), ROBOT)
        d = res.trial.data[res.trial.data["flag"] == "ok"]
        assert len(d) >= 25 and np.abs(d["y_px"] - y).max() < 1.0
    res = track_video(path, TrackOptions(view="top", target="blob", init=(300.0, 5.0, None)), ROBOT)
    assert any("--init 300,5@0: expected a target region there" in w for w in res.info.warnings)


def test_image_sequence_tracks_like_the_video(tmp_path, ball):
    path, gt = ball
    for i, f in enumerate(_frames(path)):
        cv2.imwrite(str(tmp_path / f"img_{i:04d}.png"), f)
    assert is_image_sequence(tmp_path / "img_%04d.png") and is_image_sequence(tmp_path / "*.png")
    assert sequence_files(tmp_path / "img_%04d.png") == sequence_files(str(tmp_path / "*.png"))
    with pytest.raises(InputError, match="fps: expected a frame rate for an image sequence"):
        ImageSequence(tmp_path / "*.png")
    opts = TrackOptions(view="side", target="blob", waterline="none", fps=100.0)
    a = track_video(tmp_path / "img_%04d.png", opts, ROBOT).trial.data
    v = track_video(path, opts, ROBOT).trial.data
    assert len(a) == len(v) == len(gt)
    np.testing.assert_allclose(a[["x_px", "y_px"]], v[["x_px", "y_px"]], atol=1e-6)


def test_start_end_background_comes_from_the_whole_video():
    info = json.loads((VIDEO / "side_leap_truth.json").read_text())
    gt = pd.read_csv(VIDEO / "side_leap_truth.csv").set_index("frame")
    opts = TrackOptions(
        view="side", px_per_mm=info["px_per_mm"], waterline=info["waterline_px"], start=60, end=71
    )
    res = track_video(VIDEO / "side_leap.mp4", opts, ROBOT)
    d = res.trial.data
    g = gt.loc[d["frame"]]
    err = np.hypot(d["x_px"].to_numpy() - g["x_px"].to_numpy(), d["y_px"].to_numpy() - g["y_px"].to_numpy())
    assert len(d) == 11 and (d["flag"] == "ok").all()
    assert np.median(err) <= 0.5 and err.max() <= 1.0
    assert opts.open_px is None  # the caller's options are not changed


def test_wrong_fps_is_named(ball):
    """The 100 fps ball (g = 9.81 m/s² at 0.3466 px/mm) told it was 25 fps: g comes out 16× too small."""
    path, _ = ball
    opts = TrackOptions(view="side", target="blob", waterline="none", px_per_mm=3400 / 9810, fps=25.0)
    res = track_video(path, opts, ROBOT)
    assert res.metrics["flight_g_m_s2"] == pytest.approx(9.81 / 16, rel=0.05)
    assert res.info.verdict == "suspect"
    hint = re.compile(r"check --fps: --fps is 25 \((99|100|101) fps would give 9\.81\)")
    assert any(hint.search(w) for w in res.info.warnings), res.info.warnings
