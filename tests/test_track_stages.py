"""The tracker's stages one by one on small synthetic cases (truth by construction).

Options → the silhouette's footprint → scoring (fit) → refinement (trim) → the best
chain of tracklets. Each case is a few arrays or one clean rendering; no video.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from trackkit.config import load_robot
from trackkit.errors import InputError
from trackkit.vision import Tracker as TrackerExported
from trackkit.vision.quality import SCORE_MIN, principal_moments
from trackkit.vision.segment import Blob
from trackkit.vision.shape import footprint, silhouette_polygons
from trackkit.vision.track import (
    Candidate,
    FrameModel,
    Tracker,
    TrackOptions,
    _best_chain,
    _render_clean,
    _Tracklet,
    silhouette_offset,
)

ROBOT = load_robot()


# ----------------------------------------------------------------------------- options
@pytest.mark.parametrize(
    "kw, text",
    [
        ({"view": "front"}, "view: expected one of"),
        ({"target": "fish"}, "target: expected one of"),
        ({"px_per_mm": 0.0}, "px_per_mm: expected a positive number"),
        ({"max_speed_bl_s": -1.0}, "max_speed_bl_s"),
        ({"roi": (5, 5, 5, 9)}, "roi: expected X0,Y0,X1,Y1"),
    ],
)
def test_options_are_checked_when_made_without_cli_flag_names(kw, text):
    with pytest.raises(InputError, match=text) as err:
        TrackOptions(**kw)
    assert "--" not in str(err.value)


def test_tracker_resolves_options_once_into_a_copy():
    opts = TrackOptions(view="side", px_per_mm=1.4)
    t = Tracker(opts, ROBOT)
    assert opts.open_px is None and t.options.open_px == 10  # 0.14 of 50 mm at 1.4 px/mm
    assert t.bl_px == pytest.approx(1.4 * ROBOT.body.length_mm)
    assert TrackerExported is Tracker
    with pytest.raises(dataclasses.FrozenInstanceError):
        t.options.view = "top"


# ----------------------------------------------------------------------------- footprint
@pytest.mark.parametrize("view, angle", [("side", 0.0), ("side", 37.0), ("top", -120.0)])
def test_footprint_has_the_silhouettes_area_and_follows_the_pose(view, angle):
    s = 2.0
    polys = silhouette_polygons(ROBOT, view)
    hull = polys[0]
    hull_area_mm2 = 0.5 * abs(
        np.dot(hull[:, 0], np.roll(hull[:, 1], 1)) - np.dot(hull[:, 1], np.roll(hull[:, 0], 1))
    )
    m = footprint([hull], s, (150.0, 120.0), angle, (0, 0, 300, 240), 0.0)
    area = hull_area_mm2 * s * s
    perimeter = float(np.hypot(*np.diff(hull, axis=0, append=hull[:1]).T).sum()) * s
    assert area <= m.sum() <= area + 0.75 * perimeter  # the outline's pixels are in too
    ys, xs = np.nonzero(m)
    # the hull outline centroid is the reference point (docs/conventions.md)
    assert abs(xs.mean() - 150.0) < 0.3 and abs(ys.mean() - 120.0) < 0.3
    # the nose (hull x max) points along the angle, counter-clockwise on screen (y down)
    a = math.radians(angle)
    proj = (xs - 150.0) * math.cos(a) - (ys - 120.0) * math.sin(a)
    assert proj.max() == pytest.approx(float(hull[:, 0].max()) * s, abs=1.5)
    grown = footprint([hull], s, (150.0, 120.0), angle, (0, 0, 300, 240), 3.0)
    assert grown.sum() > m.sum() and (grown >= m).all()


# ----------------------------------------------------------------------------- scoring
def _blob(area: float, lam1: float, lam2: float, x: float = 50.0, y: float = 50.0) -> Blob:
    return Blob(x, y, area, (lam1, 0.0, lam2), 0.0, 0.0, 30.0, 40.0, False, (0, 0, 10, 10))


def test_fit_is_one_on_the_silhouette_and_falls_for_the_wrong_size_or_shape():
    t = Tracker(TrackOptions(view="side", px_per_mm=1.2), ROBOT)
    m = t.model
    assert m is not None
    assert t.fit(_blob(m.area_px2, m.lambda1_px2, m.lambda2_px2)) == pytest.approx(1.0)
    assert t.fit(_blob(2.0 * m.area_px2, 2.0 * m.lambda1_px2, 2.0 * m.lambda2_px2)) < 0.01  # a bigger one
    assert t.fit(_blob(m.area_px2, m.lambda2_px2, m.lambda2_px2)) < SCORE_MIN  # round, not the robot
    cand = Candidate(0.0, 0.0, 0.2 * m.area_px2, (0, 0, 5, 5), 5.0)
    assert not t.plausible(cand) and t.plausible(cand._replace(area_px=m.area_px2))
    blob_t = Tracker(TrackOptions(view="side", target="blob"), None)
    # blobs: no silhouette; the compact-blob score (a filled disc 1, a stick far less)
    disc = _blob(4.0 * math.pi * 9.0, 9.0, 9.0)
    assert blob_t.model is None and blob_t.fit(disc) == pytest.approx(1.0)
    assert blob_t.fit(_blob(4.0 * math.pi * 3.0, 9.0, 1.0)) < 0.1


# ----------------------------------------------------------------------------- refinement
def _clean_scene(view: str, s: float, ang: float, clutter: bool):
    img, cam = _render_clean(ROBOT, view, s, ang, 0.3, -0.2)
    if clutter:  # a dark square glued to the body's side (bed texture, a glare rim, a splash)
        a = math.radians(ang)
        nx, ny = -math.sin(a), -math.cos(a)  # the body's "up" on screen
        half_w = 0.5 * (ROBOT.hull.side if view == "side" else ROBOT.hull.top).max_width_mm * s
        cx, cy = cam.ox + nx * (half_w + 5), cam.oy + ny * (half_w + 5)
        r = int(0.12 * ROBOT.body.length_mm * s)
        img[int(cy) - r : int(cy) + r, int(cx) - r : int(cx) + r] = 50.0
    h, w = img.shape
    B = np.full_like(img, 200.0)
    return img.astype(np.uint8), B, (cam.ox, cam.oy), (0, 0, w, h)


@pytest.mark.parametrize("view, ang", [("side", 20.0), ("top", 130.0)])
def test_trim_cuts_clutter_glued_to_the_body_and_leaves_the_robot_alone(view, ang):
    s = 1.5
    t = Tracker(TrackOptions(view=view, px_per_mm=s, polarity="dark", waterline="none"), ROBOT)
    off = silhouette_offset(ROBOT, view, s, open_px=t.options.open_px or 3)
    errs = {}
    for clutter in (False, True):
        img, B, ref, roi = _clean_scene(view, s, ang, clutter)
        t.start(FrameModel(B, roi, None, "none", False, "dark"), 100.0, [img])
        cand = max(t.candidates(img), key=lambda c: c.area_px)
        raw = t.det.measure(img, cand, None, band_hint=0.0)
        refined = t.measure(img, cand, band_hint=0.0)
        for name, b in (("raw", raw), ("refined", refined)):
            a = math.radians(ang)
            x = b.x_px - (off.forward_px * math.cos(a) - off.up_px * math.sin(a))
            y = b.y_px - (-off.forward_px * math.sin(a) - off.up_px * math.cos(a))
            errs[clutter, name] = math.hypot(x - ref[0], y - ref[1])
    assert errs[False, "refined"] == pytest.approx(errs[False, "raw"], abs=1e-9)  # nothing to cut
    assert errs[False, "refined"] < 0.3
    assert errs[True, "raw"] > 2.0  # the clutter pulls the plain moments off the body
    # what falls inside the footprint's margin stays (measured: side 2.5 -> 1.1 px, top 3.1 -> 1.4 px)
    assert errs[True, "refined"] < 0.6 * errs[True, "raw"]


# ----------------------------------------------------------------------------- association
def _tracklet(k0: int, n: int, x0: float, vx: float, fit: float, area: float = 400.0) -> _Tracklet:
    tr = _Tracklet()
    for i in range(n):
        b = _blob(area, 120.0, 20.0, x0 + vx * i, 100.0)
        tr.add(k0 + i, b, Candidate(b.x_px, b.y_px, area, (0, 0, 30, 10), 30.0), fit)
    return tr


def test_best_chain_prefers_what_fits_over_what_is_long():
    opt = TrackOptions(view="top", px_per_mm=1.0)
    clutter = _tracklet(0, 60, 300.0, 0.0, fit=0.01)  # a patch that sits still all clip long
    robot = _tracklet(0, 30, 20.0, 3.0, fit=0.95)
    assert _best_chain([clutter, robot], opt, 100.0, 65.0, shaped=True)[0] is robot
    # with no shape to fit (every fit 1) the longer, perfectly steady clutter wins: the fit decides
    clutter1, robot1 = _tracklet(0, 60, 300.0, 0.0, fit=1.0), _tracklet(0, 30, 20.0, 3.0, fit=1.0)
    assert _best_chain([clutter1, robot1], opt, 100.0, 65.0)[0] is clutter1


def test_best_chain_joins_a_continuation_but_not_a_misfit_or_a_jump():
    opt = TrackOptions(view="top", px_per_mm=1.0)
    head = _tracklet(0, 30, 20.0, 3.0, fit=0.95)
    tail = _tracklet(34, 20, 20.0 + 3.0 * 34, 3.0, fit=0.9)  # the same motion after a 3-frame gap
    misfit = _tracklet(60, 20, 20.0 + 3.0 * 60, 3.0, fit=0.05)  # in the gate, but not the robot's shape
    far = _tracklet(85, 10, 1600.0, 3.0, fit=0.95)  # fits, but 20 body lengths off the prediction
    chain = _best_chain([head, tail, misfit, far], opt, 100.0, 65.0, shaped=True)
    assert chain == [head, tail]


def test_tracklet_score_weights_hits_by_their_fit():
    good, bad = _tracklet(0, 20, 0.0, 2.0, fit=1.0), _tracklet(0, 20, 0.0, 2.0, fit=0.1)
    assert bad.score() == pytest.approx(0.1 * good.score())
    bad.pop()
    assert len(bad.hits) == 19 and bad.fit_sum == pytest.approx(1.9)
    assert principal_moments(bad.blobs[-1].cov) == (120.0, 20.0)


def test_associate_takes_the_robot_not_nearer_clutter_of_the_wrong_size():
    s = 1.5
    img, cam = _render_clean(ROBOT, "top", s, 0.0, 0.0, 0.0)
    yy, xx = np.mgrid[: img.shape[0], : img.shape[1]]
    disc = np.hypot(xx - cam.ox, yy - (cam.oy + 70)) < 14  # a round blob below the robot
    img[disc] = 50.0
    img = img.astype(np.uint8)
    B = np.full(img.shape, 200.0, np.float32)
    t = Tracker(TrackOptions(view="top", px_per_mm=s, polarity="dark", waterline="none"), ROBOT)
    t.start(FrameModel(B, (0, 0, img.shape[1], img.shape[0]), None, "none", False, "dark"), 100.0, [img])
    cands = t.candidates(img)
    robot_c = max(cands, key=lambda c: c.area_px)
    blob_c = min(cands, key=lambda c: math.hypot(c.x_px - cam.ox, c.y_px - cam.oy - 70))
    assert robot_c is not blob_c
    # a tracklet coming up from below, predicted nearer the clutter than the robot, with an area
    # between the two (the tracklet's own size does not decide)
    area = math.sqrt(robot_c.area_px * blob_c.area_px)
    tr = _Tracklet()
    for i, y in enumerate((cam.oy + 57.0, cam.oy + 52.0, cam.oy + 47.0)):
        b = _blob(area, 400.0, 30.0, robot_c.x_px, y)
        tr.add(i, b, Candidate(b.x_px, y, area, (0, 0, 60, 20), 60.0), 1.0)
    px, py, *_ = t.gates(tr, 3)
    assert math.hypot(px - blob_c.x_px, py - blob_c.y_px) < math.hypot(px - robot_c.x_px, py - robot_c.y_px)
    t.associate(3, img, cands, [tr])
    assert (
        tr.hits[-1] == 3
        and math.hypot(tr.blobs[-1].x_px - robot_c.x_px, tr.blobs[-1].y_px - robot_c.y_px) < 3
    )
    assert tr.fits[-1] > 0.8


# ----------------------------------------------------------------------------- background
def test_background_of_a_video_longer_than_the_buffer_comes_from_the_whole_video(tmp_path, monkeypatch):
    """From the first frame too: not the leading frames the buffer holds (issue #10)."""
    import cv2

    import trackkit.vision.track as track_module
    from trackkit.vision.sequence import open_source

    path = tmp_path / "ramp.avi"
    w = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), 30.0, (32, 24), isColor=False)
    for k in range(80):
        w.write(np.full((24, 32), 3 * k, np.uint8))  # the frame index, as a grey level
    w.release()
    monkeypatch.setattr(track_module, "buffer_frames", lambda w, h, total: 10)
    t = Tracker(TrackOptions(view="top", target="blob", polarity="dark", waterline="none"), None)
    src = open_source(path)
    buf = [(k, g) for k, g in src.frames() if k < 10]
    whole_video = float(np.median(t.background_model(path, src, buf).background))
    assert abs(whole_video - 3 * 39.5) < 8, whole_video  # the median of 0..79, not of the first 10 (13.5)
    only_buffer = float(np.median(t.background_model(path, src, buf, whole=True).background))
    assert abs(only_buffer - 3 * 4.5) < 4, only_buffer
