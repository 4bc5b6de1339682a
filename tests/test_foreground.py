"""The background model and foreground contrast (trackkit.vision.foreground) on small synthetic cases.

Ground truth by construction: each case draws the scene behind the target, the
target and the nuisance separately, so the right background and contrast are known.
"""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from trackkit.vision.foreground import (
    BackgroundModel,
    sample_frames,
    spread_indices,
)


def _bed(rng: np.random.Generator, shape=(48, 64), level=120.0, texture=6.0) -> np.ndarray:
    tex = cv2.GaussianBlur(rng.normal(0, 1, shape).astype(np.float32), (0, 0), 1.5)
    return level + texture * tex / tex.std()


def _u8(img: np.ndarray) -> np.ndarray:
    return np.clip(np.round(img), 0, 255).astype(np.uint8)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_flicker_is_a_gain_not_background_or_noise(seed):
    rng = np.random.default_rng(seed)
    bed = _bed(rng)
    gains = rng.uniform(0.75, 1.25, 15)
    frames = [_u8(g * bed + rng.normal(0, 1.0, bed.shape)) for g in gains]
    model = BackgroundModel.from_frames(frames)
    ref = float(np.median(gains))
    np.testing.assert_allclose(model.gains, gains / ref, atol=0.02)
    assert np.median(np.abs(model.median - ref * bed)) < 1.5  # the scene, at the median gain
    assert np.percentile(model.noise, 90) < 4.0  # flicker is not per-pixel variation
    # a flickered frame with a target: only the target stands out
    f = gains[3] * bed + rng.normal(0, 1.0, bed.shape)
    f[20:30, 20:34] -= 35.0 * gains[3]
    D = model.contrast(_u8(f), "dark")
    assert D[22:28, 22:32].min() > 20 and np.percentile(np.abs(D[:, 40:]), 99) < 8


def test_per_region_polarity_either_sees_both():
    """A target of one grey level is brighter than the dark half and darker than the bright half."""
    rng = np.random.default_rng(3)
    bed = np.where(np.arange(64)[None, :] < 32, 60.0, 180.0) * np.ones((48, 1))
    frames = [_u8(bed + rng.normal(0, 1.5, bed.shape)) for _ in range(9)]
    model = BackgroundModel.from_frames(frames)
    f = bed.copy()
    f[10:20, 5:15] = 120.0  # on the dark half: bright
    f[30:40, 45:55] = 120.0  # on the bright half: dark
    f = _u8(f + rng.normal(0, 1.5, bed.shape))
    either = model.contrast(f, "either")
    assert either[12:18, 7:13].min() > 40 and either[32:38, 47:53].min() > 40
    assert np.percentile(either[25:30, :], 99) < 8  # the step itself is background
    dark = model.contrast(f, "dark")
    assert dark[12:18, 7:13].max() < 0  # one polarity per clip misses the other region's target


def test_noise_map_is_high_where_the_scene_varies():
    """A flowing bed over two thirds of the frame (new texture every frame), a still one elsewhere."""
    rng = np.random.default_rng(4)
    still = _bed(rng)
    frames = []
    for _ in range(15):
        f = still.copy()
        f[:, 22:] = _bed(rng, (48, 42), texture=12.0)
        frames.append(_u8(f + rng.normal(0, 1.0, f.shape)))
    model = BackgroundModel.from_frames(frames)
    assert np.median(model.noise[:, :16]) < 2.5
    assert 8.0 < np.median(model.noise[:, 28:]) < 18.0  # about the texture's 12 grey levels
    # a bed that varies everywhere is no slow target: the background there stays the median
    for polarity in (None, "dark", "bright"):
        B, _ = model.resolved(polarity)
        assert np.abs(B - model.median)[:, 28:].max() == 0


@pytest.mark.parametrize("polarity", ["dark", "bright"])
def test_slow_target_leaves_the_background(polarity):
    """A target that travels one length over the clip: the median holds it, the model does not."""
    rng = np.random.default_rng(5 if polarity == "dark" else 6)
    bed = _bed(rng, (48, 90), level=130.0, texture=3.0)
    sign = -1.0 if polarity == "dark" else 1.0
    frames = []
    for k in range(15):
        f = bed.copy()
        x0 = 20 + round(30 * k / 14)  # 30 px long, 30 px of travel
        f[14:34, x0 : x0 + 30] += sign * 45.0
        frames.append(_u8(f + rng.normal(0, 1.0, f.shape)))
    model = BackgroundModel.from_frames(frames)
    held = (slice(16, 32), slice(38, 62))  # covered in 60-93 % of the frames
    assert np.median(np.abs(model.median[held] - bed[held])) > 20  # the median holds the target
    B, found = model.resolved()
    assert found == polarity
    assert np.median(np.abs(B[held] - bed[held])) < 3
    assert np.abs(B - bed)[:, :15].max() < 5  # the rest of the scene is the median's
    D = model.contrast(frames[7], polarity, background=B)  # the target at x 35..64
    assert np.median(D[16:32, 36:64]) > 35
    assert np.percentile(np.abs(D[:, 66:]), 99) < 8  # no ghost where it is not


def test_fast_target_keeps_the_median():
    rng = np.random.default_rng(7)
    bed = _bed(rng, (48, 120), texture=4.0)
    frames = []
    for k in range(15):
        f = bed.copy()
        f[14:30, 5 + 7 * k : 17 + 7 * k] -= 50.0
        frames.append(_u8(f + rng.normal(0, 1.0, f.shape)))
    model = BackgroundModel.from_frames(frames)
    B, polarity = model.resolved()
    assert np.abs(model.median - bed).max() < 6
    assert np.array_equal(B, model.median) and polarity is None


def test_sample_frames_spread_over_the_whole_video(tmp_path):
    path = tmp_path / "ramp.avi"
    w = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), 30.0, (32, 24), isColor=False)
    for k in range(80):
        w.write(np.full((24, 32), 3 * k, np.uint8))  # the frame index, as a grey level
    w.release()
    frames = sample_frames(path, 7)
    want = spread_indices(80, 7)
    got = [round(float(np.median(f)) / 3) for f in frames]
    assert abs(np.array(got) - np.array(want)).max() <= 1, (got, want)
    assert want[0] == 0 and want[-1] == 79


@pytest.mark.slow
@pytest.mark.parametrize("polarity", ["dark", "bright"])
def test_slow_leap_tracked_end_to_end(tmp_path, polarity):
    """A leap filmed at 895 fps: 1.4 body lengths of travel over the 90 frames (the median held the robot:
    the auto polarity came out wrong and 76 of 90 frames were lost)."""
    from trackkit.config import load_robot
    from trackkit.vision.scenes import random_scene, render_scene
    from trackkit.vision.track import TrackOptions, track_video

    robot = load_robot()
    scene = random_scene(
        2002, "side", 90, max_size=(640, 400), robot=robot, clean=True,
        contrast_gl=32.0, polarity=polarity, noise_gl=2.4, codec="FFV1",
    )  # fmt: skip
    assert scene.travel_bl < 1.5 and scene.fps > 800
    scene = render_scene(scene, tmp_path, robot)
    opts = TrackOptions(view="side", px_per_mm=scene.px_per_mm, waterline=scene.waterline_px, fps=scene.fps)
    result = track_video(scene.path, opts, robot)
    d, gt = result.trial.data, scene.truth
    err = np.hypot(d["x_px"] - gt["x_px"], d["y_px"] - gt["y_px"]).to_numpy()
    assert result.info["polarity"] == polarity
    assert (d["flag"] == "ok").mean() >= 0.9
    assert np.nanmedian(err) <= 0.5
