"""Tracking real lab video no one here made (skips when ../shared is absent)."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import shared_file

from trackkit.config import load_robot
from trackkit.vision.track import TrackOptions, track_video


def test_ball_toss_gives_g():
    video = shared_file("realdata", "video", "ball_toss_30fps.mp4")
    opts = TrackOptions(
        view="side",
        target="blob",
        roi=(140, 0, 640, 480),
        waterline="none",
        polarity="bright",
        px_per_mm=0.398709,
    )
    result = track_video(video, opts, load_robot())
    assert result.metrics["flight_g_m_s2"] == pytest.approx(9.81, rel=0.03)
    assert result.info.frames_tracked >= 18  # the ball is in the window from frame 11 to 30


def test_ball_toss_as_a_new_user_would():
    """No window and no polarity: the thrower's hand and the banded stick stay in view. The blob
    is looked for in either polarity and chosen by compactness and movement (main before the
    compact-blob score: no frame ok, g null)."""
    video = shared_file("realdata", "video", "ball_toss_30fps.mp4")
    opts = TrackOptions(view="side", target="blob", waterline="none", px_per_mm=0.398709)
    result = track_video(video, opts, load_robot())
    assert result.info.polarity == "either"
    assert result.metrics["flight_g_m_s2"] == pytest.approx(9.81, rel=0.03)  # measured 10.05
    assert result.info.frames_ok >= 15  # measured 17 of the 20 frames the ball is in view


def test_zebrafish_escape_tracked_in_every_frame():
    video = shared_file("realdata", "video", "zebrafish_escape_1000fps.mkv")
    result = track_video(video, TrackOptions(view="top", target="blob"), load_robot())
    d = result.trial.data
    assert len(d) == 98 and (d["flag"] == "ok").all()
    heading = d["heading_deg"].to_numpy()
    assert np.max(np.abs(np.diff(heading))) < 90.0
    m = result.metrics
    assert m["max_turn_rate_deg_s"] > 1000.0  # a C-start turns at thousands of degrees per second
    # the automatic window follows the turn (11 samples, 21,500 deg/s measured; 9 samples: 24,400):
    # the 97 samples the position noise alone asks for flattened it to 5,600
    assert m["max_turn_rate_deg_s"] > 15000.0 and result.info.smoother["window_samples"] <= 21
    assert m["max_speed_bl_s"] > 5.0
    assert 60 < result.info.body_length_px < 140  # about 100 px
    assert np.isnan(d["x_mm"]).all() and result.info.px_per_mm is None  # no scale: BL units only
