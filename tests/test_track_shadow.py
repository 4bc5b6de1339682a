"""The shadow self-check (trackkit.vision.shadow) on frames drawn here, truth by construction.

Each frame: a textured bed, the robot's hull (a shaded body: lit from one side, so its level
crosses the bed's), and its shadow (the bed darkened by a constant factor under the hull's
outline shifted by a light offset, with a soft edge). Nuisances are drawn at random per seed:
scale, heading, offset direction and length, shadow strength and blur, body polarity and
contrast, bed texture, noise. The check must find the twin at the drawn offset, call the shadow
the flatter of the two, and :func:`judge` must say which one a run tracked.
"""

from __future__ import annotations

import math

import cv2
import numpy as np
import pytest

from trackkit.config import load_robot
from trackkit.geometry import hull_outline_mm
from trackkit.vision.shadow import (
    DECIDE_RATIO,
    RIGID_TOL_BL,
    ShadowVerdict,
    TwinLook,
    _hull_mask,
    judge,
    ratio_spread,
    twin_look,
    warning,
)

ROBOT = load_robot()
HULL = hull_outline_mm(ROBOT.hull.top)
BL_MM = ROBOT.body.length_mm


def _scene(rng: np.random.Generator, *, shaded: bool = True):
    """One frame (float32), its bed, the body's pose, the drawn shadow offset and the scale."""
    s = float(rng.uniform(1.0, 2.5))
    body = BL_MM * s
    h, w = int(3.6 * body), int(3.6 * body)
    bed = cv2.GaussianBlur(rng.standard_normal((h, w)).astype(np.float32), (0, 0), float(rng.uniform(4, 15)))
    bed = 125.0 + float(rng.uniform(2, 12)) * bed / max(float(bed.std()), 1e-6)
    ang = float(rng.uniform(-180, 180))
    ref = (w / 2 + float(rng.uniform(-5, 5)), h / 2 + float(rng.uniform(-5, 5)))
    off_len, off_dir = float(rng.uniform(0.35, 0.7)) * body, float(rng.uniform(0, 2 * math.pi))
    off = (off_len * math.cos(off_dir), off_len * math.sin(off_dir))
    m = _hull_mask(HULL, s, ref, ang, (h, w), (0, 0)).astype(np.float32)
    sm = _hull_mask(HULL, s, (ref[0] + off[0], ref[1] + off[1]), ang, (h, w), (0, 0)).astype(np.float32)
    sm = np.asarray(cv2.GaussianBlur(sm, (0, 0), float(rng.uniform(0.5, 3.0)) * s), np.float32)
    img = bed * (1.0 - float(rng.uniform(0.2, 0.5)) * sm)
    if shaded:  # lit from one side: across the body the level runs from darker to brighter than the bed
        a = math.radians(float(rng.uniform(0, 360)))
        yy, xx = np.mgrid[0:h, 0:w].astype(np.float32)
        across = ((xx - ref[0]) * math.cos(a) + (yy - ref[1]) * math.sin(a)) / (7.5 * s)
        level = 125.0 + float(rng.choice([-1, 1])) * float(rng.uniform(5, 30)) + 35.0 * np.clip(across, -1, 1)
    else:
        level = np.full((h, w), 125.0 + float(rng.choice([-1, 1])) * float(rng.uniform(15, 40)), np.float32)
    img = img * (1 - m) + level * m
    img = img + float(rng.uniform(0.5, 3.0)) * rng.standard_normal((h, w)).astype(np.float32)
    return img.astype(np.float32), bed.astype(np.float32), ref, ang, off, s, body


@pytest.mark.parametrize("seed", range(6))
def test_the_twin_is_found_and_the_shadow_is_the_flat_one(seed):
    """Tracking the body: the twin is the shadow at the drawn offset and clearly flatter;
    tracking the shadow: the twin is the body at minus the offset, and the tracked one is flatter."""
    rng = np.random.default_rng(seed)
    img, bed, ref, ang, off, s, body = _scene(rng)
    on_body = twin_look(img, bed, HULL, s, ref, ang, body)
    assert on_body is not None
    assert math.hypot(on_body.dx_px - off[0], on_body.dy_px - off[1]) < 0.08 * body
    assert on_body.spread_twin * DECIDE_RATIO <= on_body.spread_self
    at = (ref[0] + off[0], ref[1] + off[1])
    on_shadow = twin_look(img, bed, HULL, s, at, ang, body)
    assert on_shadow is not None
    # the body's contrast is uneven (its level crosses the bed's): its match may lie off by a
    # little, within the rigid tolerance
    assert math.hypot(on_shadow.dx_px + off[0], on_shadow.dy_px + off[1]) < RIGID_TOL_BL * body
    assert on_shadow.spread_self * DECIDE_RATIO <= on_shadow.spread_twin


def test_no_twin_on_a_textured_bed_alone():
    """A body on a textured, noisy bed with nothing of its outline nearby has no twin."""
    for seed in range(4):
        rng = np.random.default_rng(100 + seed)
        s = 1.5
        body = BL_MM * s
        h = w = int(3.6 * body)
        bed = (
            125.0 + 8.0 * cv2.GaussianBlur(rng.standard_normal((h, w)).astype(np.float32), (0, 0), 8.0) / 0.05
        )
        bed = np.clip(bed, 60, 190).astype(np.float32)
        m = _hull_mask(HULL, s, (w / 2, h / 2), 30.0 * seed, (h, w), (0, 0)).astype(bool)
        img = bed.copy()
        img[m] = 90.0
        img += 2.0 * rng.standard_normal((h, w)).astype(np.float32)
        assert twin_look(img, bed, HULL, s, (w / 2, h / 2), 30.0 * seed, body) is None


def test_a_flat_body_cannot_be_told_from_its_shadow_on_a_plain_bed():
    """A body of one level on a plain bed and its shadow: both are flat (the ratio to the bed is
    constant over each), so neither is clearly the shadow: the run is undecided, never ok."""
    rng = np.random.default_rng(7)
    s, body = 1.5, BL_MM * 1.5
    h = w = int(3.6 * body)
    bed = np.full((h, w), 125.0, np.float32)
    looks, pos = [], []
    for i in range(12):
        ref = (w / 2 - 0.5 * body + 0.1 * body * i, h / 2)
        m = _hull_mask(HULL, s, ref, 0.0, (h, w), (0, 0)).astype(bool)
        sm = _hull_mask(HULL, s, (ref[0], ref[1] + 0.4 * body), 0.0, (h, w), (0, 0)).astype(bool)
        img = bed.copy()
        img[sm] *= 0.6
        img[m] = 80.0
        img += 1.5 * rng.standard_normal((h, w)).astype(np.float32)
        look = twin_look(img, bed, HULL, s, ref, 0.0, body, frame=3 * i)
        assert look is not None
        looks.append(look)
        pos.append(ref)
    v = judge(looks, pos, body)
    assert v.state == "undecided"
    assert "cannot tell the robot from its shadow" in (warning(v, 36) or "")


def _looks(offsets, self_spread, twin_spread):
    return [TwinLook(3 * i, dx, dy, 0.8, self_spread, twin_spread) for i, (dx, dy) in enumerate(offsets)]


def test_judge_needs_a_rigid_twin_and_a_moving_target():
    body = 80.0
    pos = [(10.0 * i, 0.0) for i in range(10)]
    rigid = [(40.0, -10.0)] * 10
    assert judge(_looks(rigid, 0.1, 2.0), pos, body).state == "shadow"
    assert judge(_looks(rigid, 2.0, 0.1), pos, body).state == "body"
    assert judge(_looks(rigid, 0.5, 0.6), pos, body).state == "undecided"
    # a look-alike moving on its own (the offset wanders) is not a twin
    wander = [(40.0 + 15.0 * i, -10.0) for i in range(10)]
    assert judge(_looks(wander, 0.1, 2.0), pos, body).state == "none"
    # a still target: a constant offset is no evidence (a dark patch beside a robot at rest)
    still = [(100.0, 50.0)] * 10
    assert judge(_looks(rigid, 0.1, 2.0), still, body).state == "none"
    # a twin in too few of the checked frames
    assert judge(_looks(rigid[:3], 0.1, 2.0), pos, body).state == "none"
    assert warning(ShadowVerdict("body", 40.0, -10.0, 10), 30) is None


def test_ratio_spread_is_flat_under_a_constant_darkening():
    rng = np.random.default_rng(3)
    bed = 120.0 + 10.0 * rng.standard_normal((30, 30))
    core = np.ones((30, 30), bool)
    assert ratio_spread(0.55 * bed, bed, core) < 0.01
    assert ratio_spread(np.full((30, 30), 66.0), bed, core) > 0.1  # a flat body hides the bed's texture
    assert math.isnan(ratio_spread(bed, bed, np.zeros((30, 30), bool)))
