"""Acquisition: background hypotheses, the faint-target foreground, and nothing found as a result.

Ground truth by construction: synthetic frames whose target (or its absence) is drawn.
"""

from __future__ import annotations

import math

import cv2
import numpy as np
import pandas as pd
import pytest

from trackkit.config import load_robot
from trackkit.trial import make_trial
from trackkit.vision.segment import BLUR_PX, candidates
from trackkit.vision.track import (
    FAINT_BLUR_WIDTH,
    FAINT_FLOOR_GL,
    GHOST_EXTENT_BL,
    THRESHOLD_FLOOR_GL,
    FrameModel,
    Tracker,
    TrackInfo,
    TrackOptions,
    TrackResult,
    background_hypotheses,
    better_run,
    track_video,
)

ROBOT = load_robot()


def _write_video(path, frames, fps=100.0):
    h, w = frames[0].shape
    out = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"FFV1"), fps, (w, h), isColor=False)
    for f in frames:
        out.write(f)
    out.release()
    return path


@pytest.mark.parametrize("target", ["robot", "blob"])
def test_nothing_to_track_is_a_result_not_an_error(tmp_path, target):
    """A video with nothing in it: every frame lost, metrics null, verdict failed, the reason a warning."""
    rng = np.random.default_rng(0)
    frames = [np.clip(120 + rng.normal(0, 2, (120, 160)), 0, 255).astype(np.uint8) for _ in range(20)]
    video = _write_video(tmp_path / "empty.avi", frames)
    opts = TrackOptions(view="top", target=target, px_per_mm=1.0)
    result = track_video(video, opts, ROBOT)
    d = result.trial.data
    assert len(d) == 20 and (d["flag"] == "lost").all()
    assert d["x_px"].isna().all() and "speed_bl_s" in d.columns and d["speed_bl_s"].isna().all()
    assert result.info.verdict == "failed" and result.info.frames_ok == 0
    assert all(math.isnan(v) for k, v in result.metrics.items() if k != "definitions")
    assert any("only 0 of 20 frames are ok" in w for w in result.info.warnings)
    if target == "robot":
        assert any("no region of about the robot's size" in w for w in result.info.warnings)
        assert "median" in result.info.background_from and "resolved" in result.info.background_from
    else:  # a blob has one hypothesis: the median
        assert result.info.background == "median" and result.info.background_from == ""


def _result(x_px, y_px, ok, body_px=100.0, segments=1):
    """A run's result; with ``segments`` > 1 the frames are cut into that many equal segments, each
    ending in 6 lost frames."""
    n = len(x_px)
    data = pd.DataFrame(
        {"frame": np.arange(n), "t_s": np.arange(n) / 100.0, "x_px": x_px, "y_px": y_px, "flag": ok}
    )
    seg = np.arange(n) * segments // n
    if segments > 1:
        per = n // segments
        ok = np.asarray(ok) & (np.arange(n) % per < per - 6)
    data["flag"] = np.where(ok, "ok", "lost")
    data["segment"] = np.where(ok, seg, -1)
    info = TrackInfo(video="v", view="top", target="robot", frames=n, frames_tracked=int(np.sum(ok)),
                     frames_ok=int(np.sum(ok)), body_length_px=body_px, segments=segments,
                     fps=100.0)  # fmt: skip
    return TrackResult(make_trial(data), {}, info)


def test_better_run_keeps_more_ok_frames_but_never_a_still_ghost():
    n = 40
    first = _result(np.linspace(0, 50, n), np.zeros(n), np.arange(n) < 10)
    moving = _result(np.linspace(0, 50, n), np.zeros(n), np.ones(n, bool))
    # the same number of ok frames, still within GHOST_EXTENT_BL of each other: a ghost
    still = _result(np.full(n, 30.0) + 0.5 * GHOST_EXTENT_BL * 100 * np.sin(np.arange(n)), np.zeros(n),
                    np.ones(n, bool))  # fmt: skip
    fewer = _result(np.linspace(0, 50, n), np.zeros(n), np.arange(n) < 5)
    assert better_run(first, moving) is moving
    assert better_run(first, still) is first
    assert better_run(first, fewer) is first
    assert better_run(first, first) is first  # a tie keeps the first hypothesis
    # more ok frames in several segments: kept only where each segment continues the one before
    # (the same motion across the gap); a jump between them (a chain that went to clutter) is not
    joined = _result(np.linspace(0, 50, n), np.zeros(n), np.ones(n, bool), segments=2)
    assert joined.info.frames_ok > first.info.frames_ok and better_run(first, joined) is joined
    y_jump = np.where(np.arange(n) >= n // 2, 0.5 * joined.info.body_length_px, 0.0)
    jumpy = _result(np.linspace(0, 50, n), y_jump, np.ones(n, bool), segments=2)
    assert better_run(first, jumpy) is first


def test_hypotheses_follow_the_option():
    assert [o.background for o in background_hypotheses(TrackOptions(background="resolved"))] == ["resolved"]
    hyps = background_hypotheses(TrackOptions(view="top", px_per_mm=1.0))
    want = [("median", False), ("resolved", True), ("median", True)]
    assert [(o.background, o.faint) for o in hyps] == want
    assert all(o.px_per_mm == 1.0 and o.view == "top" for o in hyps)  # the user's options kept


def _ellipse_scene(rng, contrast, noise, shape=(120, 200), axes=(40, 8)):
    bed = np.full(shape, 120.0, np.float32)
    mask = np.zeros(shape, np.uint8)
    cv2.ellipse(mask, (100, 60), axes, 20.0, 0, 360, 1, -1)
    img = bed - contrast * mask + rng.normal(0, noise, shape).astype(np.float32)
    return np.clip(np.round(img), 0, 255).astype(np.uint8), bed, mask


def _largest(seg):
    if len(seg.stats) < 2:
        return 0, (math.nan, math.nan)
    lab = 1 + int(np.argmax(seg.stats[1:, 4]))
    return int(seg.stats[lab, 4]), tuple(seg.centroids[lab])


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_faint_foreground_finds_a_body_that_a_pixel_threshold_breaks(seed):
    """A body of ~1,000 px at 6 grey levels under pixel noise of sigma 4: thresholding each pixel
    (blur 1 px, floor 8 gl) leaves fragments; the matched filter (a blur of 0.15 of the body's
    width, 4 sigmas of the smoothed noise) finds one region of about the body's area, where it is."""
    rng = np.random.default_rng(seed)
    img, bed, mask = _ellipse_scene(rng, contrast=6.0, noise=4.0)
    win = (0, 0, img.shape[1], img.shape[0])
    area_true = int(mask.sum())
    pixel = candidates(img, bed, win, polarity="dark", threshold=8.0, open_px=3)
    assert _largest(pixel)[0] < 0.5 * area_true
    width_px = 16.0
    blur = 0.15 * width_px
    D = cv2.GaussianBlur(bed - img.astype(np.float32), (0, 0), blur)
    noise = 1.4826 * float(np.median(np.abs(D[mask == 0] - np.median(D[mask == 0]))))
    faint = candidates(img, bed, win, polarity="dark", threshold=max(4 * noise, 2.0), open_px=3,
                       blur_px=blur, smooth_px=1.0)  # fmt: skip
    area, (cx, cy) = _largest(faint)
    assert 0.7 * area_true <= area <= 1.4 * area_true
    assert math.hypot(cx - 100, cy - 60) < 2.0
    assert blur > BLUR_PX


@pytest.mark.parametrize("polarity", ["dark", "bright"])
def test_auto_background_tracks_a_slow_target_that_the_median_holds(tmp_path, polarity):
    """0.63 body lengths in 40 frames: the median background holds the robot (no frame ok); ``auto``
    tries ``resolved`` after the median's self-check fails, and keeps it."""
    from trackkit.vision.scenes import random_scene, render_scene

    scene = random_scene(1, "top", 40, max_size=(320, 240), robot=ROBOT, clean=True, contrast_gl=30.0,
                         noise_gl=2.0, codec="FFV1", fps=300.0, polarity=polarity)  # fmt: skip
    assert scene.travel_bl < 0.8
    scene = render_scene(scene, tmp_path, ROBOT)
    auto = track_video(scene.path, scene.track_options(), ROBOT)
    # the median's run (the first hypothesis) failed: no frame ok (its polarity vote abstained:
    # neither side fits while the median holds the robot)
    assert auto.info.background_from.startswith("auto: tried median, either (0 of 40 frames ok)")
    assert auto.info.background == "resolved" and auto.info.frames_ok >= 36
    d, gt = auto.trial.data, scene.truth
    ok = (d["flag"] == "ok").to_numpy()
    err = np.hypot(d["x_px"] - gt["x_px"], d["y_px"] - gt["y_px"]).to_numpy()[ok]
    assert np.median(err) <= 0.5 and auto.info.polarity == polarity and auto.info.polarity_from == "fit"
    assert auto.trial.meta.extra["tracking"]["background"] == "resolved"


def test_faint_option_sets_the_detector_of_the_start_stage():
    """``faint``: the detector smooths by FAINT_BLUR_WIDTH of the body's width, with the lower floor."""
    B = np.full((120, 160), 120, np.uint8)
    frames = FrameModel(B, (0, 0, 160, 120), None, "none", False, "dark")
    noisy = [np.clip(120 + np.random.default_rng(k).normal(0, 1, B.shape), 0, 255).astype(np.uint8)
             for k in range(3)]  # fmt: skip
    for faint in (False, True):
        t = Tracker(TrackOptions(view="top", px_per_mm=2.0, faint=faint), ROBOT)
        t.start(frames, 100.0, noisy)
        assert t.width_px == pytest.approx(2.0 * ROBOT.hull.top.max_width_mm)
        if faint:
            assert t.det.blur_px == pytest.approx(FAINT_BLUR_WIDTH * t.width_px)
            assert t.det.base_threshold == pytest.approx(FAINT_FLOOR_GL)  # the smoothed noise is below it
        else:
            assert t.det.blur_px == BLUR_PX and t.det.base_threshold == THRESHOLD_FLOOR_GL
