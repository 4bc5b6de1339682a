"""Issue 13, the definitions half: each metric definition on a closed-form case."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from trackkit.analysis.taps import tap_metrics
from trackkit.errors import InputError
from trackkit.io.dyno import read_rcbenchmark
from trackkit.trial import make_trial

# ----------------------------------------------------------------------------- bench tare


def _rcb_csv(path, esc, thrust, torque):
    head = "Time (s),ESC signal (µs),Torque (N·m),Thrust (gf),Voltage (V),Current (A),Electrical Power (W),"
    rows = [
        f"{4.0 * i:.3f},{e:g},{q:.6f},{f:.4f},7.8,{0.1 + f / 20:.3f},{7.8 * (0.1 + f / 20):.3f},"
        for i, (e, f, q) in enumerate(zip(esc, thrust, torque, strict=True))
    ]
    path.write_bytes(("\ufeff" + "\n".join([head, *rows]) + "\n").encode())
    return path


def test_rcbenchmark_tare_on_synthetic_sweeps_with_drift(tmp_path):
    # two sweeps, each from motor-off; the cell's zero drifts from -1.2 to +0.4 gf between them
    esc = [1000, 1200, 1400, 1000, 1000, 1200, 1400]
    true_thrust = np.array([0.0, 10.0, 30.0, 0.0, 0.0, 10.0, 30.0])
    zero = np.array([-1.2, -1.2, -1.2, 0.3, 0.5, 0.4, 0.4])  # 2nd step: median of 0.3, 0.5
    true_torque = true_thrust * 1e-4
    tq_zero = np.where(np.arange(7) < 3, 2e-4, -1e-4)
    trial = read_rcbenchmark(_rcb_csv(tmp_path / "r.csv", esc, true_thrust + zero, true_torque + tq_zero))
    tare = trial.meta.extra["tare"]
    assert tare["applied"] is True and [s["row"] for s in tare["steps"]] == [0, 3]
    assert [s["rows"] for s in tare["steps"]] == [1, 2]
    assert tare["steps"][0]["thrust_gf"] == pytest.approx(-1.2)
    assert tare["steps"][1]["thrust_gf"] == pytest.approx(0.4)
    np.testing.assert_allclose(trial.column("thrust_gf"), true_thrust + zero - np.r_[[-1.2] * 3, [0.4] * 4])
    np.testing.assert_allclose(trial.column("thrust_raw_gf"), true_thrust + zero, atol=1e-4)
    np.testing.assert_allclose(trial.column("torque_nm"), true_torque, atol=2e-6)


def test_rcbenchmark_without_a_motor_off_step_is_untared_and_says_so(tmp_path):
    trial = read_rcbenchmark(_rcb_csv(tmp_path / "r.csv", [1100, 1200], [5.0, 9.0], [0.0, 0.0]))
    tare = trial.meta.extra["tare"]
    assert tare["applied"] is False and "untared" in tare["warning"]
    np.testing.assert_allclose(trial.column("thrust_gf"), [5.0, 9.0])


# ----------------------------------------------------------------------------- step: reach and settling


def _second_order(t, zeta=0.3, wn=12.0):
    wd = wn * np.sqrt(1 - zeta**2)
    return 1 - np.exp(-zeta * wn * t) * (np.cos(wd * t) + zeta / np.sqrt(1 - zeta**2) * np.sin(wd * t))


def test_step_reach_and_settling_are_the_band_crossings_of_the_continuous_response():
    from scipy.optimize import brentq

    from trackkit.analysis.step import step_metrics

    zeta, wn, size, dt = 0.3, 12.0, 60.0, 0.01
    t = np.round(np.arange(0, 4, dt), 9)
    tau = np.clip(t - 1.0, 0, None)
    est = size * _second_order(tau, zeta, wn)
    ref = np.where(t >= 1.0, size, 0.0)
    tr = make_trial(pd.DataFrame({"t_s": t, "pitch_est_deg": est, "pitch_ref_deg": ref}))
    m = step_metrics(tr)
    # truth from the continuous response: first entry into ±5 %, and the last exit (the last
    # extremum outside the band is followed by its crossing back in)
    err = lambda x: abs(_second_order(x, zeta, wn) - 1) - 0.05  # noqa: E731
    reach = brentq(lambda x: _second_order(x, zeta, wn) - 0.95, 0.01, 0.3)
    wd = wn * np.sqrt(1 - zeta**2)
    peaks = np.arange(1, 20) * np.pi / wd  # extrema of the response
    last = peaks[[abs(_second_order(p, zeta, wn) - 1) > 0.05 for p in peaks]][-1]
    settle = brentq(err, last, last + np.pi / wd / 2)
    # interpolated between 10 ms samples: within a tenth of a sample, not up to a sample late
    assert m["reach_time_s"] == pytest.approx(reach, abs=1e-3)
    assert m["settling_time_s"] == pytest.approx(settle, abs=1e-3)
    assert m["settling_time_s"] > m["reach_time_s"]  # it overshoots out of the band again
    assert set(m.definitions) >= {"reach_time_s", "settling_time_s"}


def test_step_reach_is_null_when_the_band_is_never_entered():
    from trackkit.analysis.step import step_metrics

    t = np.arange(0, 3, 0.01)
    ref = np.where(t >= 1.0, 30.0, 0.0)
    est = np.where(t >= 1.0, 25.0 * (1 - np.exp(-(t - 1.0) / 0.1)), 0.0)  # stalls at 83 %
    m = step_metrics(make_trial(pd.DataFrame({"t_s": t, "pitch_est_deg": est, "pitch_ref_deg": ref})))
    assert m["reach_time_s"] is None and m["settling_time_s"] is None and m["rise_time_s"] is None


# ----------------------------------------------------------------------------- taps


def _tap_log(t, est, phase="HOLD", ref=0.0):
    """A telemetry-like trial; ``est`` is (pitch, its exact rate): taps are the jumps of the rate."""
    est, rate = est
    return make_trial(
        pd.DataFrame({"t_s": t, "phase": phase, "pitch_est_deg": est, "pitch_ref_deg": ref,
                      "pitch_rate_deg_s": rate})  # fmt: skip
    )


def _impulse_response(t, taps, amp_deg, f_hz, decay_s):
    """Damped sines from each tap, θ = A e^{-τ/T} sin(2π f τ) (τ = t - tap), and their exact rate."""
    theta, rate = np.zeros_like(t), np.zeros_like(t)
    w = 2 * np.pi * f_hz
    for tap in taps:
        tau = t - tap
        on = tau > 0
        env = amp_deg * np.exp(-tau[on] / decay_s)
        theta[on] += env * np.sin(w * tau[on])
        rate[on] += env * (w * np.cos(w * tau[on]) - np.sin(w * tau[on]) / decay_s)
    return theta, rate


def _plus(*parts):
    return sum(p[0] for p in parts), sum(p[1] for p in parts)


def test_tap_excursion_is_measured_from_the_rest_not_the_reference():
    # the pivot rests at its 22.4 deg static tilt while pitch_ref is 0; each tap swings it by a
    # damped sine that has died out before the next: the excursion is the sine's peak, not 22.4 + it
    t = np.round(np.arange(0, 8, 0.01), 9)
    taps = [2.0, 4.0, 6.0]
    a, f, decay = 14.0, 2.0, 0.15
    theta, rate = _impulse_response(t, taps, a, f, decay)
    tr = _tap_log(t, (22.4 + theta, rate))
    m = tap_metrics(tr)
    tau = np.linspace(0, 1, 100001)
    peak = float(np.max(a * np.exp(-tau / decay) * np.sin(2 * np.pi * f * tau)))
    assert m["tap_times_s"] == pytest.approx(taps, abs=0.011)
    assert m["rest_deg"] == pytest.approx([22.4] * 3, abs=1e-4)  # the earlier swing has died out
    assert m["max_excursion_deg"] == pytest.approx([peak] * 3, rel=0.01)
    # recovery: the last entry into ±1 deg, from the envelope closed form: a e^{-τ/T} |sin| <= 1
    # is reached for good within one half period after e^{-τ/T} a = 1
    envelope = decay * np.log(a / 1.0)
    for r in m["recovery_s"]:
        assert r is not None and envelope - 1 / (2 * f) <= r <= envelope + 0.011
    assert m["warnings"] == []


def test_a_response_still_ringing_has_no_recovery_time():
    # ±4 deg ringing that barely decays: it crosses the 1 deg band twice a period (for ~25 ms each
    # time at 1 Hz), including near the interval's end, but never stays in it for the 0.3 s hold
    t = np.round(np.arange(0, 8, 0.01), 9)
    taps = [2.0, 5.0]
    tr = _tap_log(t, _impulse_response(t, taps, 4.0, 1.0, 100.0))
    m = tap_metrics(tr)
    assert len(m["tap_times_s"]) == 2
    assert m["recovery_s"] == [None, None]
    # with a hold shorter than one passage through the band, a (meaningless) time comes back
    assert all(r is not None for r in tap_metrics(tr, hold_s=0.0)["recovery_s"])
    with pytest.raises(InputError, match="^hold_s: expected a hold time >= 0 s"):
        tap_metrics(tr, hold_s=-1.0)


def test_only_scheduled_taps_count_with_a_protocol():
    from trackkit.config import load_protocol

    # the bundled taps protocol: HOLD, taps at 1, 3, 5 s into it; add an unplanned knock at 6.2 s
    proto = load_protocol("taps").with_case("controlled")
    t = np.round(np.arange(0, 8, 0.01), 9)
    taps = [1.0, 3.0, 5.0]
    est = _plus(_impulse_response(t, taps, 3.0, 2.0, 0.1), _impulse_response(t, [6.2], 9.0, 2.0, 0.1))
    m = tap_metrics(_tap_log(t, est, phase="HOLD"), protocol=proto)
    assert m["tap_times_s"] == pytest.approx(taps, abs=0.011)
    assert m["schedule"]["unscheduled_s"] == pytest.approx([6.2], abs=0.011)
    assert m["unscheduled"]["tap_times_s"] == pytest.approx([6.2], abs=0.011)
    assert max(m["max_excursion_deg"]) < 3.0 < m["unscheduled"]["max_excursion_deg"][0]
    assert len(m["recovery_s"]) == len(m["rest_deg"]) == 3
    # without the protocol every detection counts
    assert len(tap_metrics(_tap_log(t, est))["tap_times_s"]) == 4


def test_a_tap_on_a_moving_body_is_warned_about():
    t = np.round(np.arange(0, 6, 0.01), 9)
    swing = (5.0 * np.sin(2 * np.pi * t), 10.0 * np.pi * np.cos(2 * np.pi * t))
    est = _plus(swing, _impulse_response(t, [3.0], 8.0, 2.0, 0.1))
    m = tap_metrics(_tap_log(t, est))
    assert m["rest_spread_deg"][0] > 1.0 and "not at rest" in m["warnings"][0]


def test_sim_paper_and_trackkit_taps_share_the_definition_on_the_pivot_at_its_static_tilt():
    from sim2d.paper import tap_excursions_deg
    from sim2d.runner import simulate
    from sim2d.sweep import load_run
    from trackkit.io.telemetry import telemetry_trial

    protocol, robot = load_run("taps", case="uncontrolled")
    res = simulate(protocol, robot, metrics=False)
    m = tap_metrics(telemetry_trial(res.telemetry, res.robot), protocol=res.protocol)
    assert tap_excursions_deg(res) == m["max_excursion_deg"]
    assert m["schedule"]["all_matched"] and len(m["max_excursion_deg"]) == 3
    # it rests at the 22.4 deg static tilt with pitch_ref 0: measured from pitch_ref it read 31-34 deg
    assert m["rest_deg"][0] == pytest.approx(22.4, abs=0.5)
    assert 9.0 < np.mean(m["max_excursion_deg"]) < 15.0


# ----------------------------------------------------------------------------- flight metrics

G = 9.81


def _burst_then_flight(fps, *, a_thrust=30.0, pitch_deg=60.0, v0=1.0, z0=-80.0, t_end=0.5, outline=None):
    """Body accelerating up at ``a_thrust`` (m/s²) until its whole outline clears z = 0, then ballistic.

    Returns the trial and the instant the lowest point of the outline crosses the water line.
    """
    from trackkit.analysis.leap import lowest_point_mm

    low = float(lowest_point_mm(np.zeros(1), np.array([pitch_deg]), outline)[0])  # < 0: below the centre
    # z(t) = z0 + 1000 (v0 t + a t^2 / 2) reaches -low at t1
    a_mm, v_mm = 1000 * a_thrust, 1000 * v0
    t1 = (-v_mm + np.sqrt(v_mm**2 + 2 * a_mm * (-low - z0))) / a_mm
    z1, v1 = -low, v_mm + a_mm * t1
    t = np.arange(0, t_end, 1 / fps) + 0.37 / fps  # the change falls between samples
    tau = t - t1
    z = np.where(t < t1, z0 + v_mm * t + 0.5 * a_mm * t**2, z1 + v1 * tau - 0.5 * 1000 * G * tau**2)
    vz = np.where(t < t1, v_mm + a_mm * t, v1 - 1000 * G * tau) / 1000
    c, s_ = np.cos(np.radians(pitch_deg)), np.sin(np.radians(pitch_deg))
    x = z * c / s_  # moving along the body axis
    tr = make_trial(pd.DataFrame({"t_s": t, "x_mm": x, "z_mm": z, "pitch_deg": pitch_deg}), view="side")
    return tr, t1, vz / s_


def test_flight_g_is_fitted_where_the_whole_silhouette_is_above_the_water_line():
    from trackkit.analysis.leap import parabola_fit, side_metrics
    from trackkit.config import load_robot
    from trackkit.geometry import hull_outline_mm

    outline = hull_outline_mm(load_robot().hull.side)
    tr, t1, _ = _burst_then_flight(500.0, a_thrust=60.0, v0=0.8, z0=-20.0, t_end=0.45, outline=outline)
    m = side_metrics(tr, body_length_mm=65.0, outline_mm=outline)
    t = tr.t_s
    assert m["flight_fit_method"] == "silhouette"
    assert m["flight_g_m_s2"] == pytest.approx(G, rel=1e-9)
    assert m["flight_fit_start_s"] == pytest.approx(t[t > t1][0])  # first sample fully out
    assert m["flight_fit_rms_mm"] < 1e-6
    # the centre-crossing segment mixes in the wet, thrusting samples (what the old definition fitted)
    wet = (tr.column("z_mm") > 0) & (t < m["flight_fit_end_s"] + 1e-9)
    assert abs(parabola_fit(t[wet], tr.column("z_mm")[wet])[0] - G) > 0.002 * G  # 9.774 here
    # a blob (no outline) by the residual test: the same stretch to within a sample
    blob = side_metrics(tr, body_length_mm=65.0)
    assert blob["flight_fit_method"] == "ballistic"
    assert blob["flight_g_m_s2"] == pytest.approx(G, rel=1e-3)
    assert abs(blob["flight_fit_start_s"] - t1) <= 2 / 500.0


def test_blob_flight_excludes_the_frames_where_a_hand_holds_it():
    from trackkit.analysis.leap import side_metrics

    fps, release = 120.0, 0.25
    t = np.arange(0, 0.9, 1 / fps) + 0.4 / fps
    tau = t - release
    # carried up by the hand, decelerating to the release speed, then free
    hand = 200.0 + 1000 * (2.5 * tau + 4.0 * tau**2)
    free = 200.0 + 1000 * (2.5 * tau - 0.5 * G * tau**2)
    rng = np.random.default_rng(7)
    z = np.where(t < release, hand, free) + 0.3 * rng.standard_normal(len(t))
    tr = make_trial(pd.DataFrame({"t_s": t, "x_mm": 0.5 * z, "z_mm": z}), view="side")
    m = side_metrics(tr, body_length_mm=40.0, waterline_z_mm=None)
    assert m["flight_fit_method"] == "ballistic"
    assert abs(m["flight_fit_start_s"] - release) <= 2 / fps
    assert m["flight_g_m_s2"] == pytest.approx(G, rel=0.01)
    assert m["flight_fit_rms_mm"] == pytest.approx(0.3, rel=0.3)  # the noise, not the hand
    naive = np.polynomial.polynomial.polyfit(t - t.mean(), z, 2)[2] * -2 / 1000
    assert abs(naive - G) > 0.05 * G  # the whole track (the old --waterline none answer) is far off


def test_exit_speed_window_is_set_in_time():
    from trackkit.analysis.kinematics import Smoother
    from trackkit.analysis.leap import EXIT_WINDOW_MS, side_metrics
    from trackkit.config import load_robot
    from trackkit.geometry import hull_outline_mm

    assert EXIT_WINDOW_MS == 50.0
    assert Smoother.from_ms(50.0, 100.0).window == 5 and Smoother.from_ms(50.0, 240.0).window == 11
    assert Smoother.from_ms(50.0, 30.0).window == 5  # never fewer than a cubic can smooth
    outline = hull_outline_mm(load_robot().hull.side)
    errors = {}
    for fps in (100.0, 240.0):
        tr, _, v_true = _burst_then_flight(fps, a_thrust=60.0, outline=outline)
        t_up = None
        for window in (EXIT_WINDOW_MS, 90.0):
            m = side_metrics(tr, body_length_mm=65.0, outline_mm=outline, exit_window_ms=window)
            n = Smoother.from_ms(window, fps).window
            assert m["exit_window_ms"] == pytest.approx(1000 * n / fps)
            assert f"{m['exit_window_ms']:.4g} ms" in m["definitions"]["exit_speed_m_s"]
            if t_up is None:  # the up-crossing of the body centre, from the closed form
                z = tr.column("z_mm")
                k = int(np.flatnonzero(z > 0)[0])
                t_up = tr.t_s[k - 1] + (0 - z[k - 1]) / (z[k] - z[k - 1]) * (tr.t_s[k] - tr.t_s[k - 1])
            true = float(np.interp(t_up, tr.t_s, v_true))
            errors[fps, window] = abs(m["exit_speed_m_s"] - true) / true
    # a velocity kink (thrust off) 16 ms after the crossing: both windows straddle it, within 1 %
    assert max(errors.values()) < 0.01


@pytest.mark.parametrize("z0_mm", [-120.0, -220.0])
def test_simulated_leap_g_from_the_fully_airborne_samples(z0_mm):
    from sim2d.runner import simulate
    from sim2d.sweep import load_run
    from trackkit.analysis.leap import side_metrics

    # tether off: the tethered robot drags its wetted pair through the flight (apparent g ~9.6), and
    # this checks the definition against a ballistic truth
    protocol, robot = load_run("leap", sets={"initial.z_mm": z0_mm, "tether.enabled": False})
    res = simulate(protocol, robot)
    m, d = res.metrics, res.track.data
    # the centre-crossing fit read 9.745 at -120 mm; the sim's gravity is 9.80665 (small air drag)
    assert m["flight_g_m_s2"] == pytest.approx(9.80665, rel=0.005)
    dry = d.loc[d["submerged_frac"] <= 0, "t_s"]
    assert m["flight_fit_method"] == "silhouette"
    assert (m["flight_fit_start_s"], m["flight_fit_end_s"]) == pytest.approx((dry.min(), dry.max()))
    assert m["flight_fit_samples"] == len(dry)
    # exit speed against the simulator's true velocity at the up-crossing: the 50 ms window (5 samples
    # at 100 Hz) is closer than the old 9 samples (90 ms, longer than the 60 ms burst)
    t, z = d["t_s"].to_numpy(), d["z_mm"].to_numpy()
    k = int(np.flatnonzero((z[1:] > 0) & (z[:-1] <= 0))[0]) + 1
    t_up = t[k - 1] + (0 - z[k - 1]) / (z[k] - z[k - 1]) * (t[k] - t[k - 1])
    true = np.hypot(np.interp(t_up, t, d["vx_m_s"]), np.interp(t_up, t, d["vz_m_s"]))
    old = side_metrics(res.track, body_length_mm=65.0, exit_window_ms=90.0)
    assert old["exit_window_ms"] == pytest.approx(90.0)
    err_new, err_old = (abs(x["exit_speed_m_s"] - true) / true for x in (m, old))
    # -120 mm: 0.65 % vs 0.70 %, -220 mm: 0.29 % vs 0.44 % since the phases switch at the interpolated
    # events (before: -1.8 % vs -3.0 %, when the thrust cut-off sat on a loop tick)
    assert err_new < 0.02 and err_new < err_old


# ----------------------------------------------------------------------------- the commands' keys


def test_taps_and_step_commands_carry_the_new_keys(tmp_path):
    import json
    from pathlib import Path

    from typer.testing import CliRunner

    from cli import app

    data = Path(__file__).resolve().parent.parent / "datasets" / "telemetry"
    runner = CliRunner()
    res = runner.invoke(app, ["taps", str(data / "taps_uncontrolled.csv"), "--protocol", "taps:uncontrolled",
                              "--hold", "0.5", "--json", "--out", str(tmp_path)])  # fmt: skip
    assert res.exit_code == 0, res.output
    out = json.loads(res.stdout)
    assert out["hold_s"] == 0.5 and len(out["rest_deg"]) == len(out["tap_times_s"]) == 3
    assert out["unscheduled"]["tap_times_s"] == [] and "rest_deg" in out["definitions"]
    assert "not at rest" in res.stderr  # the synthetic pivot is still ringing at taps 2 and 3
    assert "| rest_deg |" in (tmp_path / "taps.md").read_text()
    bad = runner.invoke(app, ["taps", str(data / "taps_controlled.csv"), "--hold", "-1"])
    assert bad.exit_code == 2 and "--hold" in bad.stderr
    res = runner.invoke(app, ["step", str(data / "pitchup_30.csv"), "--json", "--out", str(tmp_path)])
    assert res.exit_code == 0, res.output
    out = json.loads(res.stdout)
    assert 0 < out["rise_time_s"] < out["reach_time_s"] < out["settling_time_s"]
    assert "reach_time_s" in out["definitions"] and "reach_time_s" in (tmp_path / "step.md").read_text()


def test_no_tap_on_the_schedule_is_an_input_error():
    from trackkit.config import load_protocol

    t = np.round(np.arange(0, 8, 0.01), 9)
    tr = _tap_log(t, _impulse_response(t, [0.5], 5.0, 2.0, 0.1))  # HOLD taps planned at 1, 3, 5 s
    with pytest.raises(InputError, match="schedule"):
        tap_metrics(tr, protocol=load_protocol("taps").with_case("controlled"))
