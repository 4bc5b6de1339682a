"""Refinement on a shaded body (vision/refine.py): the level of the body changes across it.

Ground truth by construction: the robot's silhouette drawn with anti-aliased coverage at a
known sub-pixel pose over a flat background, but with a body level that is not one number: lit
from one side, flat-shaded facets from 65 grey levels below the background on the dark side to
20 on the lit side. A fit of the coverage with one level (or one plane) reads the dim
side as partly covered and moves off the body's centre; the second, local-level alignment must
not. An evenly lit body must give exactly the plane's answer.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from trackkit.config import load_robot
from trackkit.vision import refine
from trackkit.vision.refine import fit_pose, local_level
from trackkit.vision.render import coverage
from trackkit.vision.shape import posed_px, silhouette_polygons

ROBOT = load_robot()
BG = 150.0


def _shaded(rng, view: str, s: float, level, size=(220, 280)):
    """Image, background, pose: the silhouette at a random pose, its level ``level(u, v)`` with
    u along the body (px, forward) and v across it (px, to the body's left/up)."""
    polys = silhouette_polygons(ROBOT, view)
    h, w = size
    x, y = w / 2 + rng.uniform(-4, 4), h / 2 + rng.uniform(-4, 4)
    ang = rng.uniform(-180, 180)
    cov, (x0, y0) = coverage([posed_px(polys, s, (x, y), ang)], (h, w))
    yy, xx = np.mgrid[0:h, 0:w].astype(np.float64)
    a = math.radians(ang)
    u = (xx - x) * math.cos(a) - (yy - y) * math.sin(a)
    v = -(xx - x) * math.sin(a) - (yy - y) * math.cos(a)
    L = level(u, v)
    img = np.full((h, w), BG, np.float32)
    win = (slice(y0, y0 + cov.shape[0]), slice(x0, x0 + cov.shape[1]))
    img[win] += (cov * (L[win] - BG)).astype(np.float32)
    noisy = np.clip(img + rng.normal(0, 1.5, img.shape), 0, 255).astype(np.uint8)
    return noisy, np.full((h, w), BG, np.float32), (x, y, ang), polys


def _fit(img, B, pose, polys, s, rng):
    x, y, ang = pose
    bl = ROBOT.body.length_mm * s
    return fit_pose(
        img, B, polys, s, (x + rng.uniform(-2, 2), y + rng.uniform(-2, 2)), ang + rng.uniform(-3, 3),
        body_px=bl, max_shift_px=0.15 * bl,
    )


def _errors(view, level, *, local: bool, n=5, seed=4):
    rng = np.random.default_rng(seed)
    out = []
    old = refine.LOCAL_LEVEL
    refine.LOCAL_LEVEL = local
    try:
        for _ in range(n):
            s = rng.uniform(1.0, 2.0)
            img, B, pose, polys = _shaded(rng, view, s, lambda u, v, s=s: level(u, v / s))
            fit = _fit(img, B, pose, polys, s, rng)
            assert fit is not None
            out.append(math.hypot(fit.x_px - pose[0], fit.y_px - pose[1]))
    finally:
        refine.LOCAL_LEVEL = old
    return np.array(out)


def _lit_from_one_side(view):
    """A dark hull lit from its left (v in mm across the body): flat-shaded facets, 65 grey
    levels below the background on the dark side, 20 on the lit side, not a plane across."""
    half = 25.0 if view == "side" else 7.5
    return lambda u, v: BG - 42.5 + 22.5 * np.round(4 * np.sin(0.5 * np.pi * np.clip(v / half, -1, 1))) / 4


@pytest.mark.parametrize("view", ["side", "top"])
def test_a_body_lit_from_one_side_is_fitted_on_its_outline(view):
    local = _errors(view, _lit_from_one_side(view), local=True)
    plane = _errors(view, _lit_from_one_side(view), local=False)
    # measured: side 0.10 px (max 0.12), top 0.14 px (max 0.29)
    assert np.median(local) < 0.2 and local.max() < 0.35
    # the failure the local level removes: the plane reads the lit side as partly covered
    # (measured: side 0.16 px; top 0.77 px, where the plane slopes along the body only)
    assert np.median(plane) > 1.4 * np.median(local)


def test_an_evenly_lit_body_gives_the_plane_fit_exactly():
    """The local level is used only as far as the plane leaves the interior's spread above the
    noise: on an evenly lit body the answer is the plane's, bit for bit."""
    rng = np.random.default_rng(9)
    for view in ("side", "top"):
        s = 1.3
        img, B, pose, polys = _shaded(rng, view, s, lambda u, v: np.full_like(u, BG - 45.0))
        fits = []
        for local in (False, True):
            refine.LOCAL_LEVEL = local
            try:
                fits.append(_fit(img, B, pose, polys, s, np.random.default_rng(1)))
            finally:
                refine.LOCAL_LEVEL = True
        assert fits[0] == fits[1]
        assert math.hypot(fits[1].x_px - pose[0], fits[1].y_px - pose[1]) < 0.15


def test_local_level_carries_the_interior_out_to_the_edge():
    """Inside: the smoothed interior; outside: the value at the nearest interior pixel."""
    img = np.tile(np.linspace(20.0, 80.0, 30, dtype=np.float32), (20, 1))
    inside = np.zeros((20, 30), bool)
    inside[5:15, 8:22] = True
    lv = local_level(img, inside)
    assert abs(float(lv[10, 15]) - float(img[10, 15])) < 1.0
    assert float(lv[10, 0]) == float(lv[10, 8]) and float(lv[0, 29]) == float(lv[5, 21])
