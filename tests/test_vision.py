"""Renderer, silhouette, segmentation, calibration, water line and video-source units."""

from __future__ import annotations

import dataclasses

import cv2
import numpy as np
import pandas as pd
import pytest

from trackkit.config import load_robot
from trackkit.errors import InputError
from trackkit.geometry import hull_outline_mm, polygon_area_centroid
from trackkit.vision.background import detect_waterline
from trackkit.vision.calibrate import read_calibration
from trackkit.vision.render import NO_NUISANCES, Camera, _transform, coverage, render_top_video
from trackkit.vision.silhouette import fill_polygons, silhouette_mm, silhouette_moments
from trackkit.vision.source import VideoSource
from trackkit.vision.track import TrackOptions, track_video

ROBOT = load_robot()


def test_fill_is_unbiased_for_rotated_polygons():
    rng = np.random.default_rng(0)
    hull = hull_outline_mm(ROBOT.hull.side) * 3.0
    area, _ = polygon_area_centroid(hull)
    errs = []
    for _ in range(20):
        a = rng.uniform(0, 2 * np.pi)
        rot = np.array([[np.cos(a), np.sin(a)], [-np.sin(a), np.cos(a)]])
        p = hull @ rot + rng.uniform(150, 160, 2)
        c = np.zeros((320, 320), np.uint8)
        fill_polygons(c, [p])
        ys, xs = np.nonzero(c)
        _, (cx, cy) = polygon_area_centroid(p)
        errs.append([xs.mean() - cx, ys.mean() - cy, len(xs) - area])
    e = np.abs(np.array(errs))
    assert e[:, 0].max() < 0.05 and e[:, 1].max() < 0.05
    assert e[:, 2].max() < 0.002 * area


def test_coverage_centroid_matches_pose():
    cam = Camera(1.5, 0.0, 400.0, 600, 600)
    polys = silhouette_mm(ROBOT, "side")
    mo = silhouette_moments(ROBOT, "side")
    for ang in (0.0, 33.0, -71.0, 150.0):
        cov, (x0, y0) = coverage([_transform(polys, 150.0, 80.0, ang, cam)], (600, 600))
        ys, xs = np.mgrid[0 : cov.shape[0], 0 : cov.shape[1]]
        cx = (cov * xs).sum() / cov.sum() + x0
        a = np.radians(ang)
        fx, fy = mo.centroid_mm
        tx, ty = cam.to_px(150 + np.cos(a) * fx - np.sin(a) * fy, 80 + np.sin(a) * fx + np.cos(a) * fy)
        assert cx == pytest.approx(float(tx), abs=0.05)
        assert cov.sum() == pytest.approx(mo.area_mm2 * 1.5**2, rel=0.005)


def test_silhouette_appendages_shift_the_blob_centroid_aft():
    side = silhouette_moments(ROBOT, "side")
    assert side.centroid_mm[0] < -3.0  # several mm: why the blob centroid is not the reference point
    assert abs(side.centroid_mm[1]) < 0.01
    assert side.skew_x_mm3 < 0


def test_waterline_detection_subpixel():
    bg = np.vstack([np.full((100, 50), 200.0), np.full((80, 50), 140.0)])
    assert detect_waterline(bg) == pytest.approx(99.5, abs=0.01)


def test_calibration_file(tmp_path):
    p = tmp_path / "c.json"
    p.write_text('{"points_px": [[0, 0], [0, 500]], "distance_mm": 250}')
    assert read_calibration(p) == 2.0
    p.write_text('{"points_px": [[0, 0]], "distance_mm": 250}')
    with pytest.raises(InputError, match="expected points_px"):
        read_calibration(p)


def _turn_track(n=40):
    t = np.arange(n) / 60.0
    return pd.DataFrame(
        {"t_s": t, "x_mm": -80 + 300 * t, "y_mm": 10 * np.sin(3 * t), "heading_deg": 5 + 20 * t}
    )


def test_gaps_interpolated_or_split(tmp_path):
    clean = tmp_path / "clean.mkv"
    render_top_video(
        _turn_track(), ROBOT, clean, fps=60.0, px_per_mm=1.5, size=(480, 240), nuisances=NO_NUISANCES
    )
    cap = cv2.VideoCapture(str(clean))
    frames = []
    while True:
        ok, f = cap.read()
        if not ok:
            break
        frames.append(f)
    blank = np.median(np.stack(frames), axis=0).astype(np.uint8)
    for name, gap in (("short.mkv", range(12, 15)), ("long.mkv", range(12, 24))):
        w = cv2.VideoWriter(str(tmp_path / name), cv2.VideoWriter_fourcc(*"FFV1"), 60.0, (480, 240))
        for k, f in enumerate(frames):
            w.write(blank if k in gap else f)
        w.release()
    short = track_video(tmp_path / "short.mkv", TrackOptions(view="top", px_per_mm=1.5), ROBOT)
    flags = short.trial.data["flag"].to_numpy()
    assert list(flags[12:15]) == ["interpolated"] * 3 and short.info.segments == 1
    longg = track_video(tmp_path / "long.mkv", TrackOptions(view="top", px_per_mm=1.5), ROBOT)
    assert (longg.trial.data["flag"].to_numpy()[12:24] == "lost").all()
    assert longg.info.segments == 2 and any("not found" in w for w in longg.info.warnings)


def test_duplicated_frames_warned_and_fps_override(tmp_path):
    path = tmp_path / "dup.mkv"
    w = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"FFV1"), 25.0, (64, 48))
    rng = np.random.default_rng(1)
    imgs = [rng.integers(0, 255, (48, 64, 3), dtype=np.uint8) for _ in range(5)]
    for img in [imgs[0], imgs[1], imgs[1], imgs[2], imgs[3], imgs[4]]:
        w.write(img)
    w.release()
    src = VideoSource(path, fps=50.0)
    ks = [k for k, _ in src.frames()]
    assert ks == list(range(6))
    assert any("duplicated" in m for m in src.warnings)
    t, how = src.times_s(np.array(ks))
    assert t[1] == pytest.approx(0.02) and "--fps" in how


def test_bad_options_are_input_errors(tmp_path):
    for kw in (
        {"view": "front"},
        {"target": "fish"},
        {"polarity": "grey"},
        {"px_per_mm": -1.0},
        {"roi": (10, 10, 5, 20)},
        {"waterline": "sometimes"},
    ):
        with pytest.raises(InputError):
            TrackOptions(**kw)
    bad = tmp_path / "x.mp4"
    bad.write_text("not a video")
    with pytest.raises(InputError, match="expected a video OpenCV can decode"):
        VideoSource(bad)


def test_render_is_deterministic(tmp_path):
    tr = _turn_track(6)
    nz = dataclasses.replace(NO_NUISANCES, noise_sigma=2.0, caustics=0.1)
    a = render_top_video(
        tr, ROBOT, tmp_path / "a.mkv", fps=60.0, px_per_mm=1.0, size=(320, 200), nuisances=nz
    )
    b = render_top_video(
        tr, ROBOT, tmp_path / "b.mkv", fps=60.0, px_per_mm=1.0, size=(320, 200), nuisances=nz
    )
    assert a.equals(b)
    fa = [g for _, g in VideoSource(tmp_path / "a.mkv").frames()]
    fb = [g for _, g in VideoSource(tmp_path / "b.mkv").frames()]
    assert len(fa) == len(fb) == 6 and all((x == y).all() for x, y in zip(fa, fb, strict=True))
