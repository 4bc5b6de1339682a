"""The second, independent renderer (trackkit.vision.render_shaded): its truth, and the tracker on it.

The truth is checked the plain way: a static robot on a plain background, segmented with an
OpenCV threshold, must have its centroid, orientation and area where the definitions
(docs/conventions.md: the hull outline's centroid in the view) and the robot config put them.
The tracked scenes assert what holds today on this renderer: no frame more than half a body
length off is flagged ok, and the accuracy measured on the scenes where the tracker works.
"""

from __future__ import annotations

import math

import cv2
import numpy as np
import pandas as pd
import pytest

from trackkit.config import load_robot
from trackkit.geometry import hull_outline_mm, nose_from_ref_mm, polygon_area_centroid
from trackkit.vision.render_shaded import (
    iter_frames,
    outline_centroid_x_mm,
    render_shaded,
    shaded_scene,
)

ROBOT = load_robot()
BL_MM = ROBOT.body.length_mm


def _segment(frame: np.ndarray) -> tuple[float, float, float, float]:
    """Centroid (x, y px), orientation (deg, counter-clockwise on screen, mod 180) and area of the
    dark region, by a threshold half-way between the levels (half coverage: the scenes below have
    gamma 1) and image moments: nothing of the renderer or the tracker."""
    _, mask = cv2.threshold(frame, 140, 1, cv2.THRESH_BINARY_INV)
    m = cv2.moments(mask, binaryImage=True)
    ang = -0.5 * math.degrees(math.atan2(2 * m["mu11"], m["mu20"] - m["mu02"]))
    return m["m10"] / m["m00"], m["m01"] / m["m00"], ang % 180.0, m["m00"]


def _plain(seed, view, motion, **kw):
    """A clean scene at 3 px/mm: plain bright background, an evenly lit dark robot, one sub-exposure
    (shading moves a thresholded centroid toward the darker side: that is the tracker's problem,
    not the truth's)."""
    look = dict(background_gl=200.0, contrast_gl=120.0, air_gain=1.0, ambient=1.0, gamma=1.0)
    look.update(kw)
    return shaded_scene(seed, view, 2, max_size=(640, 480), clean=True, px_per_mm=3.0, motion=motion, **look)


def test_reference_station_is_the_outline_centroid():
    """The renderer's own integration of the outline puts the reference point where geometry.py does."""
    for view in ("side", "top"):
        hv = ROBOT.hull.side if view == "side" else ROBOT.hull.top
        assert outline_centroid_x_mm(ROBOT, view) == pytest.approx(nose_from_ref_mm(hv, n=4000), abs=0.01)


@pytest.mark.parametrize(
    ("seed", "view", "motion"),
    [(5, "side", "leap"), (4, "top", "turn")],
)
def test_hull_alone_segments_to_the_truth(tmp_path, seed, view, motion):
    """Hull only, orthographic, upright: Otsu + moments give the truth point, angle and outline area."""
    sc = render_shaded(_plain(seed, view, motion, appendages=False), tmp_path)
    frames = list(iter_frames(sc))
    hv = ROBOT.hull.side if view == "side" else ROBOT.hull.top
    area_mm2, _ = polygon_area_centroid(hull_outline_mm(hv, n=2000))
    s = sc.px_per_mm
    for i, frame in enumerate(frames):
        tr = sc.truth.iloc[i]
        x, y, ang, area = _segment(frame)
        assert math.hypot(x - tr.axis_x_px, y - tr.axis_y_px) < 0.1
        assert abs((ang - tr.angle_deg + 90) % 180 - 90) < 0.3
        # cv2.fillPoly's inclusive edges grow a shape by ~1/6 px at 3 px/mm: +0.1 % (side), +0.6 % (top)
        assert area / s**2 == pytest.approx(area_mm2, rel=0.01)
        # the rendered hull's centroid (the truth after rendering) is the centre-line point here
        assert math.hypot(tr.x_px - tr.axis_x_px, tr.y_px - tr.axis_y_px) < 0.05
    table = pd.read_csv(sc.path.with_name(sc.path.stem + "_truth.csv"))  # the truth file says the same
    assert {"axis_x_px", "axis_y_px", "ref_ambiguity_px", "angle_deg"} <= set(table.columns)
    assert np.allclose(table[["x_px", "y_px"]], sc.truth[["x_px", "y_px"]], atol=1e-4)


@pytest.mark.slow
def test_appendages_pull_the_centroid_toward_the_tail(tmp_path):
    """With the propellers, hubs and rudder the segmented centroid lies behind the truth, on the axis,
    by about what the tracker's silhouette model says (two independent models of the same parts)."""
    from trackkit.vision.silhouette import silhouette_moments

    for view, motion in (("side", "swim"), ("top", "swim")):
        sc = render_shaded(_plain(7, view, motion, prop_alpha=0.0), tmp_path)
        frame = next(iter(iter_frames(sc)))
        tr = sc.truth.iloc[0]
        x, y, _, _ = _segment(frame)
        a = math.radians(tr.angle_deg)
        along = ((x - tr.x_px) * math.cos(a) - (y - tr.y_px) * math.sin(a)) / sc.px_per_mm
        model = silhouette_moments(ROBOT, view).centroid_mm[0]
        assert along < -0.5
        assert along == pytest.approx(model, abs=2.0)


def test_roll_moves_the_image_centroid_and_says_so(tmp_path):
    """Top view, rolled 6°: the hull's widest section (10 mm above the centre line) swings sideways,
    so the outline's centroid leaves the centre-line point; ref_ambiguity_px measures it."""
    sc = render_shaded(_plain(6, "top", "swim", appendages=False, roll_deg=6.0), tmp_path)
    amb_mm = sc.truth["ref_ambiguity_px"].to_numpy() / sc.px_per_mm
    assert np.all((amb_mm > 0.4) & (amb_mm < 2.0))
    x, y, _, _ = _segment(next(iter(iter_frames(sc))))
    tr = sc.truth.iloc[0]
    assert math.hypot(x - tr.x_px, y - tr.y_px) < 0.15  # the image's own centroid is the truth x_px


def test_same_seed_same_frames():
    a = [f.copy() for f in iter_frames(shaded_scene(11, "top", 2, max_size=(240, 160)))]
    b = list(iter_frames(shaded_scene(11, "top", 2, max_size=(240, 160))))
    assert all(np.array_equal(p, q) for p, q in zip(a, b, strict=True))


# ---------------------------------------------------------------- the tracker on shaded scenes

#: Mild looks on which the tracker works today (texture, roll, blur, noise, JPEG + mp4v, waves,
#: meniscus; no specular stripe, no shadow). Measured on main bf79096 (pose refined against the
#: image), 30 frames, every frame ok, no wrong lock: median / p95 0.24 / 0.31 px (side, seed 26),
#: 0.24 / 0.62 px (side 27), 0.76 / 0.89 px (top, seed 25), 0.37 / 0.56 px (top 44). What is
#: left is a bias across the body in the top view (0.3-0.7 mm: the lit side of the hull weighs
#: less); before that refinement (044cf5f) it was 0.8-1.1 px with 0.2-0.5 mm forward as well.
MILD = dict(
    texture_gl=4.0,
    roll_deg=3.0,
    blur_subframes=2,
    exposure=0.5,
    noise_gl=2.0,
    jpeg_quality=85,
    codec="mp4v",
    waves_mm=1.0,
    meniscus_gl=15.0,
)


def _track(sc, tmp_path, result=False):
    from trackkit.vision.track import track_video

    sc = render_shaded(sc, tmp_path)
    res = track_video(sc.path, sc.track_options(), ROBOT)
    got = sc.truth[["frame", "x_px", "y_px"]].merge(
        res.trial.data[["frame", "x_px", "y_px", "flag"]], on="frame"
    )
    err = np.hypot(got["x_px_x"] - got["x_px_y"], got["y_px_x"] - got["y_px_y"]).to_numpy(float)
    return (sc, err, got["flag"].to_numpy(str)) + ((res,) if result else ())


def _check(sc, err, flag, median_px, min_ok):
    bl_px = BL_MM * sc.px_per_mm
    ok = flag == "ok"
    assert int(np.sum(ok & ~(err <= 0.5 * bl_px))) == 0  # no wrong lock flagged ok (NaN counts as off)
    assert ok.mean() >= min_ok
    assert float(np.nanmedian(err[ok])) <= median_px


@pytest.mark.parametrize(
    ("seed", "view"),
    [
        (25, "top"),
        pytest.param(26, "side", marks=pytest.mark.slow),
        pytest.param(27, "side", marks=pytest.mark.slow),
        pytest.param(44, "top", marks=pytest.mark.slow),
    ],
)
def test_tracker_on_mild_shaded_scenes(tmp_path, seed, view):
    """No wrong lock, every frame ok, and the measured accuracy (with a margin) on mild looks."""
    sc = shaded_scene(seed, view, 30, max_size=(480, 320), clean=True, **MILD)
    median_px = 0.5 if view == "side" else 1.0
    _check(*_track(sc, tmp_path), median_px=median_px, min_ok=0.95)


@pytest.mark.slow
@pytest.mark.parametrize("seed", range(100, 112))
def test_tracker_on_drawn_shaded_scenes_has_no_wrong_lock(tmp_path, seed):
    """Drawn (wide) looks without a shadow: whatever the tracker finds, nothing more than half a
    body length off is ok. (With the drawn shadow, seed 111 was a wrong lock: see below.)"""
    sc = shaded_scene(seed, ("side", "top")[seed % 2], 60, max_size=(640, 400), shadow=0.0)
    try:
        sc, err, flag = _track(sc, tmp_path)
    except Exception as exc:  # the tracker may stop with "no region of about the robot's size"
        assert "robot's size" in str(exc)
        return
    bl_px = BL_MM * sc.px_per_mm
    assert int(np.sum((flag == "ok") & ~(err <= 0.5 * bl_px))) == 0


@pytest.mark.slow
def test_top_view_shadow_far_off_is_not_tracked_as_the_robot(tmp_path):
    """Seed 111 (top view, a dark robot 8 grey levels below a textured bed, its shadow 39 mm away
    and 0.46 darker): on main 044cf5f to e90790b 48 of 60 frames were flagged ok 0.58-0.61 BL off,
    on the shadow, verdict ok, no warning. The shadow check (trackkit.vision.shadow) finds the
    body moving rigidly beside the tracked region and the tracked region the flat one (a constant
    darkening of the bed): no frame is ok, and the warning says why."""
    sc = shaded_scene(111, "top", 60, max_size=(640, 400))
    sc, err, flag, res = _track(sc, tmp_path, result=True)
    assert int(np.sum((flag == "ok") & ~(err <= 0.1 * BL_MM * sc.px_per_mm))) == 0
    assert res.info.shadow_check == "shadow"
    assert any("looks like the shadow" in w for w in res.info.warnings)


@pytest.mark.slow
def test_top_view_shadow_is_not_tracked_as_the_robot(tmp_path):
    """Seed 1003 (top view, a bright glossy robot, its shadow 29 mm to the side, 0.36 darker): on
    main 044cf5f to e90790b, 50 of 60 frames were flagged ok at a median 41 px (0.44 BL) from the
    robot, on the shadow, verdict ok (under the issue's 0.5 BL rule). The shadow check takes them
    from ok: no frame more than a tenth of a body length off is ok."""
    sc = shaded_scene(1003, "top", 60, max_size=(960, 540))
    sc, err, flag, res = _track(sc, tmp_path, result=True)
    ok = flag == "ok"
    assert int(np.sum(ok & ~(err <= 0.1 * BL_MM * sc.px_per_mm))) == 0
    assert res.info.shadow_check == "shadow"
    assert res.info.verdict == "failed"
