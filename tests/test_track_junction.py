"""The junction check of the association: two pieces of a track are one body moving plausibly.

Ground truth by construction: paths with a known velocity and acceleration, and look-alikes
placed where the old gate (which grew to about 3 body lengths over a 6-frame gap) let them in.
"""

from __future__ import annotations

import numpy as np
import pytest

from trackkit.vision.junction import (
    JUNCTION_FLOOR_BL,
    JUNCTION_FLOOR_PX,
    MAX_ACCEL_BL_S2,
    junction_consistent,
)
from trackkit.vision.segment import Blob
from trackkit.vision.track import Candidate, TrackOptions, _best_chain, _Tracklet

BODY_PX = 100.0


def _path(k: np.ndarray, v_px: float, a_px: float, angle_deg: float = 0.0) -> np.ndarray:
    """Positions (px) along a straight line at speed ``v_px`` px/frame and acceleration ``a_px`` px/frame²."""
    s = v_px * k + 0.5 * a_px * k * k
    a = np.radians(angle_deg)
    return np.column_stack([100.0 + s * np.cos(a), 300.0 + s * np.sin(a)])


@pytest.mark.parametrize("fps", [60.0, 250.0, 1000.0])
@pytest.mark.parametrize("gap", [1, 6, 15])
def test_the_same_body_across_a_gap_joins_at_any_frame_rate(fps, gap):
    rng = np.random.default_rng(int(fps) + gap)
    k = np.arange(30.0)
    # 8 BL/s with 100 BL/s² of acceleration, measured with 0.5 px of noise
    p = _path(k, 8.0 * BODY_PX / fps, 100.0 * BODY_PX / fps**2, 35.0) + rng.normal(0, 0.5, (30, 2))
    a, b = k[:10], k[10 + gap :]
    assert junction_consistent(a, p[:10], b, p[10 + gap :], BODY_PX, fps)


@pytest.mark.parametrize("offset_bl", [0.1, 0.25, 0.5, 1.5])
def test_a_look_alike_beside_the_path_does_not_join(offset_bl):
    fps = 100.0
    k = np.arange(30.0)
    p = _path(k, 5.0, 0.0)
    b = k[16:]
    other = p[16:] + [0.0, offset_bl * BODY_PX]  # the same motion, displaced sideways
    assert not junction_consistent(k[:10], p[:10], b, other, BODY_PX, fps)
    ahead = p[16:] + [offset_bl * BODY_PX, 0.0]  # or along the motion (a second robot ahead)
    assert not junction_consistent(k[:10], p[:10], b, ahead, BODY_PX, fps)


def test_an_impossible_acceleration_does_not_join():
    fps = 100.0
    k = np.arange(20.0)
    # a perfect parabola (nothing left for the residual test) at twice the largest plausible acceleration
    p = _path(k, 0.0, 2.0 * MAX_ACCEL_BL_S2 * BODY_PX / fps**2)
    assert not junction_consistent(k[:6], p[:6], k[9:], p[9:], BODY_PX, fps)
    q = _path(k, 0.0, 0.5 * MAX_ACCEL_BL_S2 * BODY_PX / fps**2)  # at half of it, it joins
    assert junction_consistent(k[:6], q[:6], k[9:], q[9:], BODY_PX, fps)


def test_too_few_positions_or_missing_ones_never_join():
    k = np.arange(10.0)
    p = _path(k, 3.0, 0.0)
    assert not junction_consistent(k[:1], p[:1], k[3:], p[3:], BODY_PX, 100.0)
    q = p.copy()
    q[5, 0] = np.nan
    assert not junction_consistent(k[:3], q[:3], k[4:], q[4:], BODY_PX, 100.0)


def test_the_limit_follows_the_pieces_own_scatter_above_a_floor():
    k = np.arange(20.0)
    p = _path(k, 4.0, 0.0)
    floor = JUNCTION_FLOOR_PX + JUNCTION_FLOOR_BL * BODY_PX
    near = p[12:] + [0.0, 0.5 * floor]  # a small offset (a centroid bias) joins
    assert junction_consistent(k[:8], p[:8], k[12:], near, BODY_PX, 100.0)
    far = p[12:] + [0.0, 8.0 * floor]  # 0.16 body lengths
    assert not junction_consistent(k[:8], p[:8], k[12:], far, BODY_PX, 100.0)
    # positions scattered by 3 px (a noisy centroid) still join: the limit grows with their scatter
    rng = np.random.default_rng(3)
    noisy = p + rng.normal(0.0, 3.0, p.shape)
    assert junction_consistent(k[:8], noisy[:8], k[12:], noisy[12:] + [0.0, 2.0 * floor], BODY_PX, 100.0)


def _tracklet(k0: int, xy: np.ndarray, area: float = 400.0) -> _Tracklet:
    tr = _Tracklet()
    for i, (x, y) in enumerate(xy):
        b = Blob(float(x), float(y), area, (120.0, 0.0, 20.0), 0.0, 0.0, 30.0, 40.0, False, (0, 0, 10, 10))
        tr.add(k0 + i, b, Candidate(b.x_px, b.y_px, area, (0, 0, 30, 10), 30.0), 0.95)
    return tr


def test_best_chain_skips_a_look_alike_that_the_growing_gate_let_in():
    """The chain's gate grows with the gap (about 3 body lengths over 6 frames); a robot-sized
    distractor 1.2 body lengths off the predicted path, after a 6-frame gap, was joined before."""
    opt = TrackOptions(view="side", px_per_mm=1.0)
    bl, fps = 65.0, 100.0
    k = np.arange(120.0)
    p = _path(k, 3.0, 0.0)
    head = _tracklet(0, p[:40])
    look_alike = _tracklet(46, p[46:80] + [0.0, 1.2 * bl])
    assert _best_chain([head, look_alike], opt, fps, bl, shaped=True) == [head]
    # the true continuation after the same gap (and one after a curve) is joined
    tail = _tracklet(46, p[46:80])
    assert _best_chain([head, tail], opt, fps, bl, shaped=True) == [head, tail]
    curve = _path(k, 3.0, 0.02, 10.0)
    h2, t2 = _tracklet(0, curve[:40]), _tracklet(46, curve[46:80])
    assert _best_chain([h2, t2], opt, fps, bl, shaped=True) == [h2, t2]
