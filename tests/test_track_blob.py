"""``--target blob`` on seeded clutter scenes with exact truth (trackkit.vision.blob_scenes).

The hard requirement: no frame more than two target diameters off the truth is flagged
``ok`` (a wrong lock). The accuracy bounds were measured on these seeds (see
benchmarks/results/blob_scorecard.md for the larger sets); the share of frames ``ok``
keeps the tests from passing by flagging everything lost.
"""

from __future__ import annotations

import math

import cv2
import numpy as np
import pytest

from trackkit.vision.blob_scenes import (
    _person_polys,
    _shape_polys,
    iter_blob_frames,
    random_blob_scene,
    render_blob_scene,
)
from trackkit.vision.compact import compact_score
from trackkit.vision.render import coverage
from trackkit.vision.track import track_video


def _track(scene, tmp_path):
    sc = render_blob_scene(scene, tmp_path / f"blob_{scene.seed}{scene.suffix}")
    data = track_video(sc.path, sc.track_options(), None).trial.data
    err = np.hypot(data["x_px"].to_numpy() - sc.truth["x_px"], data["y_px"].to_numpy() - sc.truth["y_px"])
    ok = (data["flag"] == "ok").to_numpy()
    return sc, err, ok


def _score(polys) -> float:
    cov, _ = coverage([polys], (300, 300))
    m = cv2.moments(cov.astype(np.float64))
    a = m["m00"]
    xx, xy, yy = m["mu20"] / a, m["mu11"] / a, m["mu02"] / a
    mid, r = 0.5 * (xx + yy), math.sqrt(0.25 * (xx - yy) ** 2 + xy * xy)
    return compact_score(a, mid + r, mid - r)


def test_compact_score_prefers_a_ball_to_a_person():
    at = [150.0, 150.0]
    disc = _score([p + at for p in _shape_polys("disc", 40.0, 0.0, 1.0)])
    puck = _score([p + at for p in _shape_polys("ellipse", 40.0, 30.0, 0.6)])
    diabolo = _score([p + at for p in _shape_polys("diabolo", 40.0, 30.0, 1.0)])
    person = max(_score(_person_polys(150.0, 290.0, 250.0, t, 1.0)) for t in (0.0, 0.2, 0.4))
    assert disc > 0.99 and disc > puck > diabolo > 2 * person


def test_blob_scene_truth_is_the_drawn_centre():
    sc = random_blob_scene(5, 8, max_size=(160, 120), shape="disc", blur_subframes=1, person=False, balls=0)
    p, t = sc.motion_params, sc.truth["t_s"].to_numpy()
    x = p["x0"] + p["vx"] * t + 0.5 * p["ax"] * t * t
    y = p["y0"] + p["vy"] * t + 0.5 * p["ay"] * t * t
    assert np.allclose(sc.truth["x_px"], x, atol=0.02) and np.allclose(sc.truth["y_px"], y, atol=0.02)
    again = random_blob_scene(
        5, 8, max_size=(160, 120), shape="disc", blur_subframes=1, person=False, balls=0
    )
    assert all((a == b).all() for a, b in zip(iter_blob_frames(sc), iter_blob_frames(again), strict=True))


def test_random_blob_scenes_never_lock_wrong(tmp_path):
    """Ten scenes of the seeded randomiser as drawn (clutter of every kind on about half)."""
    errs, oks, wrong = [], [], 0
    for seed in range(404, 414):
        sc = random_blob_scene(seed, 20, max_size=(144, 108))
        _, err, ok = _track(sc, tmp_path)
        wrong += int(np.sum(ok & (err > 2 * sc.diameter_px)))
        errs.append(err[ok])
        oks.append(ok)
    pooled = np.concatenate(errs)
    assert wrong == 0
    assert np.concatenate(oks).mean() >= 0.65  # measured 0.72 (scenes with a person are mostly lost)
    assert np.median(pooled) <= 0.5 and np.percentile(pooled, 95) <= 1.75  # measured 0.35, 1.25 px


def test_white_target_from_dark_board_onto_light_wall(tmp_path):
    """Polarity by region: brighter than the dark board, darker than the light wall; ``auto``
    keeps it on both sides of the edge, one polarity for the clip loses a side."""
    sc = random_blob_scene(
        7,
        20,
        max_size=(144, 108),
        backdrop="board",
        board_gl=(50.0, 200.0),
        target_gl=165.0,
        person=False,
        balls=0,
        flicker=0.0,
        shape="disc",
    )
    sc, err, ok = _track(sc, tmp_path)
    half = len(ok) // 2
    assert ok[: half - 2].mean() >= 0.8 and ok[half + 2 :].mean() >= 0.8
    assert np.median(err[ok]) <= 0.5
    dark = track_video(sc.path, sc.track_options(polarity="dark"), None).trial.data
    assert (dark["flag"].to_numpy()[: half - 2] != "ok").all()  # the board side is lost


def test_flicker_every_three_frames(tmp_path):
    """Lighting flicker of 20 % with a 3-frame period (the turtle clip): never a wrong lock; the
    frames lost are those where a slow start leaves the target's ghost in the median background."""
    oks, errs, wrong = [], [], 0
    for seed in (11, 12, 13):
        sc = random_blob_scene(
            seed,
            20,
            max_size=(144, 108),
            flicker=0.2,
            flicker_period_frames=3,
            person=False,
            balls=0,
            backdrop="plain",
        )
        _, err, ok = _track(sc, tmp_path)
        wrong += int(np.sum(ok & (err > 2 * sc.diameter_px)))
        oks.append(ok)
        errs.append(err[ok])
    assert wrong == 0
    assert np.concatenate(oks).mean() >= 0.6  # measured 0.68 (41 of 60 frames)
    assert np.median(np.concatenate(errs)) <= 0.5


def test_a_rival_blob_is_flagged_and_init_settles_it(tmp_path):
    """A diabolo and a ball of its size both moving: no guess (frames lost, a warning naming
    --init); a click on the diabolo in frame 0 tracks it."""
    sc = render_blob_scene(random_blob_scene(428, 20, max_size=(144, 108)), tmp_path)
    result = track_video(sc.path, sc.track_options(), None)
    assert (result.trial.data["flag"] != "ok").all()
    assert any("another moving blob" in w and "--init" in w for w in result.info.warnings)
    click = (float(sc.truth["x_px"][0]), float(sc.truth["y_px"][0]), 0)
    data = track_video(sc.path, sc.track_options(init=click), None).trial.data
    ok = (data["flag"] == "ok").to_numpy()
    err = np.hypot(data["x_px"].to_numpy() - sc.truth["x_px"], data["y_px"].to_numpy() - sc.truth["y_px"])
    assert ok.sum() >= 8 and err[ok].max() <= 1.0  # measured 10 frames, at most 0.41 px


@pytest.mark.slow
def test_blob_scorecard_seeds_never_lock_wrong(tmp_path):
    """Forty larger scenes (320x240, 40 frames): no wrong lock anywhere."""
    wrong, ok_frames = 0, 0
    for seed in range(600, 640):
        sc = random_blob_scene(seed, 40, max_size=(320, 240))
        _, err, ok = _track(sc, tmp_path)
        wrong += int(np.sum(ok & (err > 2 * sc.diameter_px)))
        ok_frames += int(ok.sum())
    assert wrong == 0
    assert ok_frames >= 0.4 * 40 * 40


@pytest.mark.slow
def test_a_still_ball_reached_from_a_merged_region_is_not_the_target(tmp_path):
    """Blob seed 8522 (320x240): the target merges with a person of its grey level in every
    frame, and the chain moved from that merged region onto a ball lying by: 9 frames ok
    92-119 px off before blobchoice.still_part. The compact part of that tracklet never moves,
    so it is residue: no frame more than half a diameter off is ok, and a warning says why."""
    sc = random_blob_scene(8522, 40, max_size=(320, 240))
    _, err, ok = _track(sc, tmp_path)
    assert int(np.sum(ok & ~(err <= 0.5 * sc.diameter_px))) == 0
