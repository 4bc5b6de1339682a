"""The seeded scene randomiser: deterministic, covers its ranges, exact ground truth, fast."""

from __future__ import annotations

import functools
import math

import cv2
import numpy as np
import pandas as pd
import pytest

from trackkit.config import load_robot
from trackkit.errors import InputError
from trackkit.vision.scenes import (
    BACKGROUNDS,
    CODECS,
    RANGES,
    draw_settings,
    iter_frames,
    random_scene,
    render_scene,
    scene_set,
    side_motion,
    truth_metrics,
)
from trackkit.vision.silhouette import raster_moments, silhouette_mm

ROBOT = load_robot()


def _frames(scene) -> np.ndarray:
    return np.array(list(iter_frames(scene, ROBOT)), dtype=float)


def test_same_seed_same_scene_and_frames():
    a, b = (
        random_scene(11, n_frames=6, max_size=(320, 240)),
        random_scene(11, n_frames=6, max_size=(320, 240)),
    )
    assert a.nuisances == b.nuisances and a.describe() == b.describe()
    pd.testing.assert_frame_equal(a.truth, b.truth)
    assert a.metrics == pytest.approx(b.metrics, nan_ok=True)
    assert np.array_equal(_frames(a), _frames(b))
    c = random_scene(12, n_frames=6, max_size=(320, 240))
    assert c.describe() != a.describe()


def test_draws_cover_the_ranges():
    drawn = [draw_settings(seed, ("side", "top")[seed % 2]) for seed in range(400)]
    fps = np.array([d[2] for d in drawn])
    scale = np.array([d[3] for d in drawn])
    nz = [d[4] for d in drawn]
    contrast = np.array([n.contrast_gl for n in nz])
    for values, key in ((fps, "fps"), (scale, "px_per_mm"), (contrast, "contrast_gl")):
        lo, hi = RANGES[key]
        assert lo <= values.min() < lo * 1.15 and hi / 1.15 < values.max() <= hi, key
    assert {n.polarity for n in nz} == {"dark", "bright"}
    assert {n.background for n in nz} == set(BACKGROUNDS)
    assert {n.codec for n in nz} == set(CODECS)
    teth = np.array([n.tether_mm for n in nz])
    assert 0.2 < (teth > 0).mean() < 0.9 and teth[teth > 0].min() < 1.2 and teth.max() > 2.8
    steep = [n.tether_dir_deg for n, d in zip(nz, drawn, strict=True) if d[0] == "side" and n.tether_mm > 0]
    assert any(70 < a < 110 for a in steep), "steep tethers up to the frame top"
    flick = np.array([n.flicker for n in nz])
    assert flick.max() > 0.28 and 0.1 < (flick > 0).mean() < 0.7
    for name in ("glare", "debris", "bubbles", "distractors", "patches", "shake_px", "defocus_px"):
        on = np.array([getattr(n, name) for n in nz]) > 0
        assert 0.1 < on.mean() < 0.9, name
    assert {d[1] for d in drawn} == {"swim", "pitch_up", "leap", "turn"}


@functools.cache
def _silhouette_centroid_mm(view: str, rudder_deg: float) -> tuple[float, float]:
    return raster_moments(silhouette_mm(ROBOT, view, rudder_deg=rudder_deg), px_per_mm=10.0).centroid_mm


def _centroid_error(scene, frames_on: np.ndarray, frames_off: np.ndarray, contrast: float) -> np.ndarray:
    """Distance between the drawn silhouette's centroid minus its known offset and the truth, px."""
    s, view = scene.px_per_mm, scene.view
    mirror = view == "side" and math.cos(math.radians(scene.truth["angle_deg"].iloc[0])) < 0
    ys, xs = np.mgrid[0 : frames_on.shape[1], 0 : frames_on.shape[2]]
    errs = []
    for k in range(len(frames_on)):
        cov = np.abs(frames_off[k] - frames_on[k]) / contrast
        rud = 0.0
        if "rudder_deg" in scene.motion_track:
            tr = scene.motion_track
            rud = round(
                float(np.interp(scene.t0_s + scene.truth["t_s"].iloc[k], tr["t_s"], tr["rudder_deg"])), 1
            )
        cx, cy = _silhouette_centroid_mm(view, rud)
        cy = -cy if mirror else cy
        a = math.radians(scene.truth["angle_deg"].iloc[k])
        ox = s * (cx * math.cos(a) - cy * math.sin(a))
        oy = -s * (cx * math.sin(a) + cy * math.cos(a))
        mx, my = (cov * xs).sum() / cov.sum(), (cov * ys).sum() / cov.sum()
        errs.append(math.hypot(mx - ox - scene.truth["x_px"].iloc[k], my - oy - scene.truth["y_px"].iloc[k]))
    return np.array(errs)


@pytest.mark.parametrize(
    "seed,view,motion,extra",
    [
        (1, "top", "turn", {}),
        (2, "side", "leap", {}),
        (3, "side", "swim", {"shake_px": 1.5}),
        (4, "top", "swim", {"shake_px": 1.2, "blur_subframes": 5, "exposure": 1.0}),
    ],
)
def test_ground_truth_is_exact_on_clean_scenes(seed, view, motion, extra):
    """Rendered silhouette centroid (minus the silhouette's offset from the hull centroid) = truth."""
    kw = {"clean": True, "motion": motion, "blur_subframes": 1, **extra}
    on = random_scene(seed, view, 8, max_size=(480, 320), contrast_gl=60.0, **kw)
    off = random_scene(seed, view, 8, max_size=(480, 320), contrast_gl=0.0, **kw)
    err = _centroid_error(on, _frames(on), _frames(off), 60.0)
    assert err.max() < 0.1, err
    if motion == "leap":
        assert (on.truth["z_mm"] > 0).any(), "the window shows the flight"


def test_expected_leap_metrics_of_a_parabola_are_closed_form():
    vx, vz = 0.8, 1.4
    t = np.arange(0.0, 0.4, 1e-4)
    tt = t - 0.05
    tr = pd.DataFrame(
        {
            "t_s": t,
            "x_mm": 1000 * vx * tt,
            "z_mm": 1000 * (vz * tt - 0.5 * 9.81 * tt**2),
            "vx_m_s": vx + 0 * t,
            "vz_m_s": vz - 9.81 * tt,
            "pitch_deg": np.degrees(np.arctan2(vz - 9.81 * tt, vx)),
        }
    )
    m = truth_metrics(tr, "side", 65.0)
    assert m["leap_height_bl"] == pytest.approx(1000 * vz**2 / (2 * 9.81) / 65.0, rel=1e-4)
    assert m["leap_length_bl"] == pytest.approx(1000 * 2 * vx * vz / 9.81 / 65.0, rel=1e-4)
    assert m["flight_time_s"] == pytest.approx(2 * vz / 9.81, rel=1e-4)
    assert m["exit_speed_m_s"] == pytest.approx(math.hypot(vx, vz), rel=1e-4)
    assert m["flight_g_m_s2"] == pytest.approx(9.81, rel=1e-6)
    assert m["exit_angle_deg"] == pytest.approx(math.degrees(math.atan2(vz, vx)), abs=0.01)


def test_leap_motion_exits_and_reenters():
    tr = side_motion("leap", duration_s=0.9, direction=-1)
    z = tr["z_mm"].to_numpy()
    assert z[0] < 0 < z.max() and z[-1] < 0
    assert np.count_nonzero(np.diff((z > 0).astype(int))) == 2, "one exit, one re-entry"
    assert (np.diff(tr["x_mm"].to_numpy()) < 0).all()
    m = truth_metrics(tr, "side", 65.0)
    assert 0.5 < m["leap_height_bl"] < 3.0 and 0.8 < m["flight_g_m_s2"] / 9.81 < 1.3


def test_thirty_short_scenes_render_in_bounds():
    scenes = scene_set(30, seed=100, n_frames=30, max_size=(320, 240))
    assert [s.view for s in scenes[:2]] == ["side", "top"] and len({s.seed for s in scenes}) == 30
    for sc in scenes:
        frames = list(iter_frames(sc, ROBOT))
        assert len(frames) == len(sc.truth) == 30
        assert frames[0].shape == (sc.camera.height, sc.camera.width) and frames[0].dtype == np.uint8
        w, h = sc.size
        assert w <= 320 and h <= 240
        assert sc.truth["x_px"].between(0, w - 1).all() and sc.truth["y_px"].between(0, h - 1).all()
        assert np.allclose(np.diff(sc.truth["t_s"]), 1.0 / sc.fps)
        if sc.view == "side":
            assert 0 < sc.waterline_px < h


def test_tether_reaches_the_frame_border():
    kw = dict(clean=True, motion="swim", contrast_gl=40.0)
    for dir_deg in (90.0, 35.0, 200.0):
        with_t = random_scene(5, "side", 3, max_size=(400, 300), tether_mm=1.0, tether_dir_deg=dir_deg, **kw)
        without = random_scene(5, "side", 3, max_size=(400, 300), **kw)
        d = np.abs(_frames(with_t)[1] - _frames(without)[1]) > 10
        border = np.concatenate([d[0], d[-1], d[:, 0], d[:, -1]])
        assert border.any(), dir_deg
        # 1 mm thick: a thin line, about s px wide
        assert d.sum() < 3 * with_t.px_per_mm * (with_t.size[0] + with_t.size[1])


def test_flicker_has_the_drawn_period():
    sc = random_scene(6, "top", 12, max_size=(256, 192), clean=True, flicker=0.2, flicker_period_frames=3.0)
    mean = _frames(sc).mean(axis=(1, 2))
    assert np.allclose(mean[3:], mean[:-3], rtol=2e-3)
    assert np.ptp(mean[:3]) / mean.mean() > 0.15


def test_render_scene_writes_video_and_truth(tmp_path):
    for codec in CODECS:
        sc = render_scene(random_scene(7, "top", 5, max_size=(256, 192), codec=codec), tmp_path, ROBOT)
        assert sc.path.suffix == CODECS[codec]
        cap = cv2.VideoCapture(str(sc.path))
        n = 0
        while cap.read()[0]:
            n += 1
        cap.release()
        assert n == 5
        stem = sc.path.with_suffix("")
        truth = pd.read_csv(f"{stem}_truth.csv")
        assert np.allclose(truth["x_px"], sc.truth["x_px"], atol=1e-4)
    with pytest.raises(InputError):
        render_scene(sc, tmp_path / "wrong.avi" if sc.suffix != ".avi" else tmp_path / "wrong.mp4")


def test_bad_overrides_are_input_errors():
    with pytest.raises(InputError):
        random_scene(1, "side", 5, motion="turn")
    with pytest.raises(InputError):
        random_scene(1, "side", 5, tether_colour=3)
