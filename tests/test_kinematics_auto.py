"""The automatic smoothing window (``auto_smoother``): the noise it measures, the window it picks,
and the #5 tolerances it holds on noisy tracks of known motions (scenes.py's dense trajectories,
sampled at a drawn frame rate with white position noise of a drawn size)."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest

from trackkit.analysis.kinematics import (
    AUTO_MAX_WINDOW_MS,
    AUTO_MIN_WINDOW,
    AUTO_SPEED_NOISE_FRACTION,
    Smoother,
    auto_smoother,
    derivative_noise_gain,
    noise_sigma,
    smooth_series,
    speed_noise_warning,
)
from trackkit.analysis.leap import leap_metrics
from trackkit.analysis.swim import swim_metrics
from trackkit.trial import make_trial
from trackkit.vision.scenes import side_motion, top_motion, truth_metrics

BL_MM = 65.0


@pytest.mark.parametrize("sigma", [0.01, 0.1, 1.0])
def test_noise_sigma_measures_white_noise_on_a_curved_path(sigma):
    t = np.arange(400) / 100.0
    path = 300.0 * t - 2000.0 * np.sin(0.7 * t)  # mm, accelerating
    noise = np.random.default_rng(1).normal(0.0, sigma, len(t))
    assert noise_sigma(path + noise) == pytest.approx(sigma, rel=0.15)  # third differences
    # second differences (the flight fit's) on free flight: a parabola's are constant
    assert noise_sigma(4905.0 * t**2 + noise, order=2) == pytest.approx(sigma, rel=0.15)


def test_derivative_noise_gain_is_the_operator_worst_row():
    """The gain is the largest row norm of the smoother's derivative operator (its end rows)."""
    for window in (7, 9, 25):
        op = np.stack([smooth_series(np.arange(3 * window), e, smoother=Smoother(window), deriv=1)
                       for e in np.eye(3 * window)], axis=1)  # fmt: skip
        assert derivative_noise_gain(window) == pytest.approx(np.sqrt((op**2).sum(axis=1)).max(), rel=1e-9)


def test_noise_free_track_keeps_the_fewest_samples():
    t = np.arange(200) / 500.0
    sm, why = auto_smoother(t, [300.0 * t, 50.0 * np.sin(3 * t)])
    assert sm.window == AUTO_MIN_WINDOW
    assert why["speed_noise"] < 0.01 * AUTO_SPEED_NOISE_FRACTION * why["median_speed"]


@pytest.mark.parametrize(("fps", "sigma"), [(120.0, 0.05), (500.0, 0.02), (900.0, 0.01)])
def test_window_is_the_shortest_that_holds_the_speed_noise(fps, sigma):
    t = np.arange(300) / fps
    x = 300.0 * t + np.random.default_rng(int(fps)).normal(0.0, sigma, len(t))
    sm, why = auto_smoother(t, [x, 0.0 * t])
    limit = AUTO_SPEED_NOISE_FRACTION * why["median_speed"]
    capped = sm.window + 2 > AUTO_MAX_WINDOW_MS * 1e-3 * fps
    assert why["speed_noise"] <= limit or capped
    if sm.window > AUTO_MIN_WINDOW:  # one step shorter would not hold it
        assert why["position_noise"] * derivative_noise_gain(sm.window - 2) * fps > limit


def test_window_never_longer_than_the_time_cap():
    t = np.arange(400) / 800.0
    x = 300.0 * t + np.random.default_rng(3).normal(0.0, 2.0, len(t))  # very noisy
    sm, _ = auto_smoother(t, [x, 0.0 * t])
    assert sm.window <= AUTO_MAX_WINDOW_MS * 1e-3 * 800.0 < sm.window + 2


def _sampled(track: pd.DataFrame, cols: list[str], t0: float, n: int, fps: float, rng, sigma_mm: float):
    t = np.arange(n) / fps
    df = pd.DataFrame({"t_s": t})
    for c in cols:
        noise = 0.3 if c.endswith("_deg") else sigma_mm
        df[c] = np.interp(t0 + t, track["t_s"], track[c]) + rng.normal(0.0, noise, n)
    window = track[(track["t_s"] >= t0 - 1e-9) & (track["t_s"] <= t0 + (n - 1) / fps + 1e-9)]
    return df, window


def test_top_view_max_speed_error_is_within_its_reported_noise():
    """Straight swims and turns of 120 frames at 300–1000 fps with 0.05–0.2 mm of noise (0.3 m/s).

    The automatic window is at its 100 ms cap in most draws, so its speed noise is above the
    0.5 % asked for; it is reported (``speed_noise``), and the error of the maximum speed stays
    within three times it. The maximum is within the #5 tolerance (2 %) in at least 6 of 10
    draws (measured: 7); with the fixed 9 samples in at most 1 (measured: 0, errors 4–60 %).
    """
    ok = {"auto": 0, "nine": 0}
    for seed in range(10):
        rng = np.random.default_rng([seed, 5])
        fps, sigma = float(rng.uniform(300, 1000)), float(rng.uniform(0.05, 0.2))
        track = top_motion(
            "turn" if seed % 2 else "swim", duration_s=1.2, speed0_m_s=float(rng.uniform(0.1, 0.4)),
            speed1_m_s=float(rng.uniform(0.2, 0.6)), peak_rate_deg_s=float(rng.uniform(80, 400)),
            t_peak_s=0.6, width_s=float(rng.uniform(0.08, 0.2)),
        )  # fmt: skip
        n = 120
        t0 = 0.6 - 0.5 * (n - 1) / fps
        df, window = _sampled(track, ["x_mm", "y_mm", "heading_deg"], t0, n, fps, rng, sigma)
        truth = truth_metrics(window, "top", BL_MM)["max_speed_bl_s"]
        trial = make_trial(df, view="top", fps=fps)
        auto, why = auto_smoother(df["t_s"].to_numpy(), [df["x_mm"].to_numpy(), df["y_mm"].to_numpy()])
        for name, sm in (("auto", auto), ("nine", Smoother())):
            got = swim_metrics(trial, body_length_mm=BL_MM, smoother=sm)["max_speed_bl_s"]
            ok[name] += bool(abs(got - truth) <= 0.02 * truth)
            if name == "auto":
                assert abs(got / truth - 1) <= 3 * why["speed_noise"] / why["median_speed"] + 0.005, seed
    assert ok["auto"] >= 6 and ok["nine"] <= 1, ok


def test_leap_metrics_hold_with_the_automatic_window():
    """Leaps at 80–1000 fps with 0.02–0.2 mm of noise: every #5 leap metric the window has stays
    within its tolerance, and the maximum speed in at least 9 of 10 draws (measured: 10)."""
    tol = {"leap_height_bl": 0.03, "leap_length_bl": 0.05, "exit_angle_deg": 2.0}
    max_ok = 0
    for seed in range(10):
        rng = np.random.default_rng([seed, 6])
        fps, sigma = float(np.exp(rng.uniform(math.log(80), math.log(1000)))), float(rng.uniform(0.02, 0.2))
        track = side_motion(
            "leap", duration_s=0.9, z0_mm=float(rng.uniform(-110, -60)),
            speed0_m_s=float(rng.uniform(0.5, 1.0)), speed1_m_s=float(rng.uniform(1.3, 1.9)),
            climb_deg=float(rng.uniform(35, 65)), t_ramp_s=float(rng.uniform(0.1, 0.2)),
        )  # fmt: skip
        above = np.flatnonzero(track["z_mm"].to_numpy() > 0)
        n, span = 120, 119 / fps
        centre = 0.5 * (track["t_s"].iloc[above[0]] + track["t_s"].iloc[above[-1]])
        t0 = min(max(centre - span / 2, 0.0), track["t_s"].iloc[-1] - span)
        df, window = _sampled(track, ["x_mm", "z_mm", "pitch_deg"], t0, n, fps, rng, sigma)
        truth = truth_metrics(window, "side", BL_MM)
        auto, _ = auto_smoother(df["t_s"].to_numpy(), [df["x_mm"].to_numpy(), df["z_mm"].to_numpy()])
        m = leap_metrics(make_trial(df, view="side", fps=fps), body_length_mm=BL_MM, smoother=auto)
        for key, limit in tol.items():
            if np.isfinite(truth[key]):
                assert abs(m[key] - truth[key]) <= limit, (seed, key, m[key], truth[key])
        if np.isfinite(truth["exit_speed_m_s"]):
            assert m["exit_speed_m_s"] == pytest.approx(truth["exit_speed_m_s"], rel=0.03)
        max_ok += bool(abs(m["max_speed_bl_s"] - truth["max_speed_bl_s"]) <= 0.02 * truth["max_speed_bl_s"])
    assert max_ok >= 9, max_ok


def test_speed_noise_above_the_tolerance_is_warned():
    """60 fps, 100 mm/s, 1 mm of noise: even 7 samples (117 ms) leave more than 2 % of speed noise."""
    t = np.arange(120) / 60.0
    rng = np.random.default_rng(4)
    noisy, why = auto_smoother(t, [100.0 * t + rng.normal(0.0, 1.0, len(t)), 0.0 * t])
    assert why["speed_noise"] > 0.02 * why["median_speed"]
    assert "speeds uncertain" in speed_noise_warning(why)
    _, clean = auto_smoother(t, [100.0 * t + rng.normal(0.0, 0.01, len(t)), 0.0 * t])
    assert speed_noise_warning(clean) is None


def test_a_fast_turn_keeps_a_window_short_enough_to_follow_it():
    """A 100 deg turn whose rate is a 5 ms Gaussian pulse (8,000 deg/s) at 1000 fps, on a slow, noisy
    path: noise alone asks for the 100 ms cap and flattens the peak; with the heading among the
    ``rates`` (Lepski's rule) the window stays short and the peak rate within 10 %."""
    rng = np.random.default_rng(8)
    t = np.arange(200) / 1000.0
    width = 0.005
    true_rate = 100.0 / (math.sqrt(2 * math.pi) * width) * np.exp(-0.5 * ((t - 0.1) / width) ** 2)
    heading = 100.0 * 0.5 * (1 + np.vectorize(math.erf)((t - 0.1) / (width * math.sqrt(2))))
    heading = heading + rng.normal(0.0, 0.3, len(t))
    path = [50.0 * t + rng.normal(0.0, 0.05, len(t)), rng.normal(0.0, 0.05, len(t))]
    blind, _ = auto_smoother(t, path)
    sm, why = auto_smoother(t, path, rates=[heading])
    assert blind.window == 99 and sm.window <= 25 and "follow the motion" in why["window_from"]  # measured 19
    peak = true_rate.max()
    assert float(np.max(smooth_series(t, heading, smoother=sm, deriv=1))) == pytest.approx(peak, rel=0.1)
    assert float(np.max(smooth_series(t, heading, smoother=blind, deriv=1))) < 0.5 * peak


def test_a_constant_angle_does_not_shorten_the_window():
    """A blob whose axis never turns: its angle's derivatives agree to rounding, which is not motion."""
    t = np.arange(300) / 500.0
    x = 300.0 * t + np.random.default_rng(5).normal(0.0, 0.1, len(t))
    free, _ = auto_smoother(t, [x, 0.0 * t])
    fixed, _ = auto_smoother(t, [x, 0.0 * t], rates=[np.full(len(t), 37.0)])
    assert fixed.window == free.window == 49
