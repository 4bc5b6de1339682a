"""Source-agnostic kinematics and metrics on closed-form trajectories."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest

from trackkit.analysis.kinematics import Smoother, add_kinematics, smooth_series
from trackkit.analysis.leap import FLIGHT_FIT_KEYS, side_metrics
from trackkit.analysis.leap import KEYS as SIDE_KEYS
from trackkit.analysis.swim import KEYS as TOP_KEYS
from trackkit.analysis.swim import top_metrics
from trackkit.errors import InputError
from trackkit.trial import make_trial

G = 9.81


def parabola_trial(vx=0.8, vz=1.4, fps=500.0, t_cross=0.05, duration=0.4, wl=0.0, noise_mm=0.0, seed=0):
    t = np.arange(0.0, duration, 1.0 / fps) + 0.3 / fps  # crossings fall between samples
    tt = t - t_cross
    z = wl + 1000.0 * (vz * tt - 0.5 * G * tt**2)
    x = 100.0 + 1000.0 * vx * tt
    pitch = np.degrees(np.arctan2(vz - G * tt, vx))
    rng = np.random.default_rng(seed)
    z = z + noise_mm * rng.standard_normal(len(t))
    x = x + noise_mm * rng.standard_normal(len(t))
    return make_trial(pd.DataFrame({"t_s": t, "x_mm": x, "z_mm": z, "pitch_deg": pitch}), view="side")


def test_exact_parabola_gives_closed_form_leap():
    vx, vz, bl = 0.8, 1.4, 65.0
    m = side_metrics(parabola_trial(vx, vz), body_length_mm=bl)
    assert set(SIDE_KEYS) | set(FLIGHT_FIT_KEYS) | {"definitions"} == set(m)
    assert m["leap_height_bl"] == pytest.approx(1000 * vz**2 / (2 * G) / bl, rel=1e-6)
    assert m["leap_length_bl"] == pytest.approx(1000 * 2 * vx * vz / G / bl, rel=1e-4)
    assert m["flight_time_s"] == pytest.approx(2 * vz / G, rel=1e-4)
    assert m["exit_speed_m_s"] == pytest.approx(math.hypot(vx, vz), rel=1e-4)
    assert m["exit_angle_deg"] == pytest.approx(math.degrees(math.atan2(vz, vx)), abs=0.01)
    assert m["flight_g_m_s2"] == pytest.approx(G, rel=1e-9)
    assert m["pitch_at_exit_deg"] == pytest.approx(math.degrees(math.atan2(vz, vx)), abs=0.05)
    # the fastest point of a parabola in the window is one of its ends
    t = parabola_trial(vx, vz).t_s - 0.05
    vmax = np.hypot(vx, vz - G * t[[0, -1]]).max()
    assert m["max_speed_bl_s"] == pytest.approx(1000 * vmax / bl, rel=1e-6)


def test_leap_toward_minus_x_and_raised_waterline():
    tr = parabola_trial(vx=-0.5, vz=1.0, wl=25.0)
    m = side_metrics(tr, body_length_mm=50.0, waterline_z_mm=25.0)
    assert m["exit_angle_deg"] == pytest.approx(math.degrees(math.atan2(1.0, 0.5)), abs=0.01)
    assert m["leap_length_bl"] == pytest.approx(1000 * 2 * 0.5 * 1.0 / G / 50.0, rel=1e-4)


def test_noisy_parabola_stays_close():
    m = side_metrics(parabola_trial(noise_mm=0.2, seed=3), body_length_mm=65.0)
    assert m["flight_g_m_s2"] == pytest.approx(G, rel=0.01)
    assert m["exit_speed_m_s"] == pytest.approx(math.hypot(0.8, 1.4), rel=0.02)


def test_no_waterline_uses_whole_track():
    t = np.arange(0, 0.5, 1 / 30.0)
    z = 1000 * (2.0 * t - 0.5 * G * t**2)
    tr = make_trial(pd.DataFrame({"t_s": t, "x_mm": 300 * t, "z_mm": z}), view="side")
    m = side_metrics(tr, body_length_mm=65.0, waterline_z_mm=None)
    assert m["flight_g_m_s2"] == pytest.approx(G, rel=1e-9)
    assert m["flight_time_s"] == pytest.approx(t[-1])
    assert m["exit_speed_m_s"] == pytest.approx(math.hypot(0.3, 2.0), rel=1e-6)
    assert math.isnan(m["pitch_at_exit_deg"])


def test_never_airborne_gives_nan_but_max_speed():
    t = np.arange(0, 0.5, 0.01)
    tr = make_trial(pd.DataFrame({"t_s": t, "x_mm": 400 * t, "z_mm": -50 + 0 * t}), view="side")
    m = side_metrics(tr, body_length_mm=40.0)
    assert math.isnan(m["leap_height_bl"]) and math.isnan(m["flight_g_m_s2"])
    assert m["max_speed_bl_s"] == pytest.approx(10.0)


def test_bad_body_length_is_input_error():
    with pytest.raises(InputError):
        side_metrics(parabola_trial(), body_length_mm=0.0)


def test_top_metrics_on_a_circle_and_a_yaw_pulse():
    bl = 65.0
    t = np.arange(0.0, 1.0, 1 / 240.0)
    # heading rate: a Gaussian pulse of 209 deg/s; speed ramps from 0.3 to 0.9 m/s
    rate = 209.0 * np.exp(-0.5 * ((t - 0.5) / 0.08) ** 2)
    heading = np.cumsum(rate) / 240.0
    speed = 0.3 + 0.6 * t
    hd = np.radians(heading)
    x = np.cumsum(1000 * speed * np.cos(hd)) / 240.0
    y = np.cumsum(1000 * speed * np.sin(hd)) / 240.0
    tr = make_trial(pd.DataFrame({"t_s": t, "x_mm": x, "y_mm": y, "heading_deg": heading}), view="top")
    m = top_metrics(tr, body_length_mm=bl)
    assert set(TOP_KEYS) | {"definitions"} == set(m)
    assert m["max_turn_rate_deg_s"] == pytest.approx(209.0, rel=0.005)
    assert m["max_speed_bl_s"] == pytest.approx(900 / bl, rel=0.01)
    assert m["mean_speed_bl_s"] == pytest.approx(1000 * 0.6 / bl, rel=0.01)
    # radius = v / omega; smallest near the pulse peak
    r = 1000 * speed / np.radians(np.maximum(rate, 1e-9)) / bl
    assert m["min_turn_radius_bl"] == pytest.approx(r.min(), rel=0.02)


def test_turn_rate_from_course_without_heading():
    t = np.arange(0.0, 2.0, 0.01)
    w = np.radians(45.0)
    tr = make_trial(pd.DataFrame({"t_s": t, "x_mm": 80 * np.sin(w * t), "y_mm": 80 - 80 * np.cos(w * t)}))
    m = top_metrics(tr, body_length_mm=40.0)
    assert m["max_turn_rate_deg_s"] == pytest.approx(45.0, rel=1e-3)
    assert m["min_turn_radius_bl"] == pytest.approx(2.0, rel=1e-3)


def test_smoother_exact_on_cubic_and_nonuniform_times():
    t = np.sort(np.random.default_rng(1).uniform(0, 1, 60))
    y = 2 * t**3 - t + 4
    assert np.allclose(smooth_series(t, y, deriv=1), 6 * t**2 - 1, atol=1e-8)
    with pytest.raises(InputError):
        Smoother(window=8)


def test_add_kinematics_records_window_and_columns():
    tr = add_kinematics(parabola_trial(), body_length_mm=65.0, smoother=Smoother(window=11))
    assert tr.meta.extra["smoother"] == {
        "method": "savitzky-golay",
        "window_samples": 11,
        "polyorder": 3,
        "window_s": pytest.approx(11 / 500.0),
    }
    assert {"vx_m_s", "vz_m_s", "speed_m_s", "speed_bl_s", "pitch_rate_deg_s"} <= set(tr.data.columns)
