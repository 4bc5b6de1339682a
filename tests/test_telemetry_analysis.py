"""Analyses and replay recover the generator's truth (analytic, or the plant state) in the bundled logs."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from trackkit.analysis.replay import replay
from trackkit.analysis.sine import fit_sine_3p, fit_sine_4p, sine_metrics
from trackkit.analysis.step import step_metrics
from trackkit.analysis.taps import tap_metrics
from trackkit.config import load_protocol, load_robot
from trackkit.errors import InputError
from trackkit.io.telemetry import read_telemetry, telemetry_trial
from trackkit.trial import make_trial

DATA = Path(__file__).resolve().parent.parent / "datasets" / "telemetry"
TRUTH = json.loads((DATA / "truth.json").read_text())


def logs(kind: str) -> list[str]:
    return [name for name, t in TRUTH.items() if t["kind"] == kind]


def median_interval_s(trial) -> float:
    return float(np.median(np.diff(trial.t_s)))


def max_interval_s(trial) -> float:
    return float(np.max(np.diff(trial.t_s)))


@pytest.mark.parametrize("name", logs("sine"))
@pytest.mark.parametrize("freq_from", ["option", "protocol", "fitted"])
def test_sine_recovers_amplitude_ratio_and_phase(name, freq_from):
    truth = TRUTH[name]
    trial = read_telemetry(DATA / name)
    kwargs = {
        "option": {"freq_hz": truth["freq_hz"]},
        "protocol": {"protocol": load_protocol("sine_pivot").with_case(truth["case"])},
        "fitted": {},
    }[freq_from]
    m = sine_metrics(trial, **kwargs)
    assert m["freq_source"] == freq_from
    assert m["freq_hz"] == pytest.approx(truth["freq_hz"], rel=1e-4)
    assert m["amplitude_deg"] == pytest.approx(truth["amplitude_deg"], abs=1e-3)
    assert abs(m["amplitude_ratio"] - truth["amplitude_ratio"]) < 0.005
    assert abs(m["phase_deg"] - truth["phase_deg"]) < 0.5
    # rmse of the analytic sines: (A g sin(x+p) - A sin x) has RMS A sqrt((1 + g² - 2 g cos p) / 2)
    g, p = truth["amplitude_ratio"], math.radians(truth["phase_deg"])
    rmse = truth["amplitude_deg"] * math.sqrt((1 + g * g - 2 * g * math.cos(p)) / 2)
    assert m["rmse_deg"] == pytest.approx(rmse, rel=0.02)
    assert m["rmse_pct"] == pytest.approx(100 * m["rmse_deg"] / m["amplitude_deg"])
    # window: first SINE sample + one period to the last SINE sample
    sine_t = trial.t_s[trial.data["phase"] == "SINE"]
    assert m["window_s"][0] >= sine_t[0] + 1 / truth["freq_hz"] - 1e-9
    assert m["window_s"][0] - (sine_t[0] + 1 / truth["freq_hz"]) < max_interval_s(trial)
    assert m["window_s"][1] == sine_t[-1]


def test_sine_fits_handle_uneven_sampling_and_fit_the_frequency():
    rng = np.random.default_rng(5)
    t = np.sort(rng.uniform(0, 12, 700))
    y = 7.0 * np.sin(2 * np.pi * 0.41 * t - 1.1) + 2.0
    fit = fit_sine_4p(t, y)
    assert fit.freq_hz == pytest.approx(0.41, rel=1e-7)
    assert fit.amplitude == pytest.approx(7.0, rel=1e-6) and fit.phase_rad == pytest.approx(-1.1, abs=1e-6)
    three = fit_sine_3p(t, y, 0.41)
    assert three.c == pytest.approx(2.0, abs=1e-9)


def test_sine_phase_sign_is_estimate_minus_command_negative_lag():
    t = np.arange(0, 12, 0.014)
    ref = 10 * np.sin(2 * np.pi * 0.5 * t)
    est = 9 * np.sin(2 * np.pi * 0.5 * t - math.radians(20))
    tr = make_trial(
        pd.DataFrame({"t_s": t, "phase": "SINE", "pitch_est_deg": est, "pitch_ref_deg": ref}),
        source="telemetry",
    )
    m = sine_metrics(tr, freq_hz=0.5)
    assert m["phase_deg"] == pytest.approx(-20.0, abs=1e-6)
    assert m["amplitude_ratio"] == pytest.approx(0.9, abs=1e-9)


@pytest.mark.parametrize("name", logs("taps"))
def test_taps_times_excursions_and_recovery(name):
    truth = TRUTH[name]
    trial = read_telemetry(DATA / name)
    m = tap_metrics(trial, protocol=load_protocol("taps").with_case(truth["case"]))
    assert len(m["tap_times_s"]) == len(truth["tap_times_s"])
    step = max_interval_s(trial)
    for found, true in zip(m["tap_times_s"], truth["tap_times_s"], strict=True):
        assert abs(found - true) <= step  # to one sample
    assert m["schedule"]["all_matched"]
    # the truth is |plant pitch - 0 (the command)|; the excursion is measured from the pre-tap rest r,
    # so max|θ - r| lies within max|θ| ± |r| (equal for the first tap, from rest at 0)
    for i, (found, true, rest) in enumerate(
        zip(m["max_excursion_deg"], truth["max_excursion_deg"], m["rest_deg"], strict=True)
    ):
        # sampled at ~70 Hz, the log's peak can miss the plant's by 1 - cos(ω dt / 2) (< 3 %)
        slack = 0.05 + 0.03 * true + (abs(rest) if i else 0.05)
        assert abs(found - true) <= slack, (i, found, true, rest)
    for found, true in zip(m["recovery_s"], truth["recovery_s"], strict=True):
        if truth["case"] == "controlled":
            assert found is not None and abs(found - true) < 0.05
        else:
            # still ringing at the next tap (ζ = 0.05): never 0.3 s inside the band, so no recovery
            assert found is None


def test_taps_reduction_factor_against_the_uncontrolled_baseline():
    ctl = read_telemetry(DATA / "taps_controlled.csv")
    unc = read_telemetry(DATA / "taps_uncontrolled.csv")
    m = tap_metrics(ctl, baseline=unc)
    # each excursion is within the plant truth (from 0) ± the pre-tap rest (see above)
    unc_true, ctl_true = (TRUTH[f"taps_{c}.csv"]["max_excursion_deg"] for c in ("uncontrolled", "controlled"))
    unc_rest, ctl_rest = (np.abs(x["rest_deg"]) for x in (m["baseline"], m))
    lo = max(np.array(unc_true) - unc_rest) / max(np.array(ctl_true) + ctl_rest + 0.05)
    hi = max(np.array(unc_true) + unc_rest) / max(np.array(ctl_true) - ctl_rest - 0.05)
    assert 0.98 * lo <= m["reduction_factor"] <= 1.02 * hi
    assert m["reduction_factor"] == pytest.approx(
        max(m["baseline"]["max_excursion_deg"]) / max(m["max_excursion_deg"])
    )
    assert m["reduction_factor"] > 3.0


def test_taps_band_changes_recovery_and_a_smooth_log_has_no_taps():
    ctl = read_telemetry(DATA / "taps_controlled.csv")
    narrow = tap_metrics(ctl, band_deg=0.5)["recovery_s"]
    wide = tap_metrics(ctl, band_deg=2.0)["recovery_s"]
    assert all(w < n for w, n in zip(wide, narrow, strict=True))
    with pytest.raises(InputError, match="expected taps"):
        tap_metrics(read_telemetry(DATA / "sine_A20_f0.33.csv"))


@pytest.mark.parametrize("name", logs("step"))
def test_step_metrics_match_the_analytic_response(name):
    truth = TRUTH[name]
    trial = read_telemetry(DATA / name)
    m = step_metrics(trial)
    assert m["target_deg"] == truth["target_deg"]
    assert m["step_instant_s"] == pytest.approx(truth["step_instant_s"], abs=1e-9)
    # the filter starts from one noisy accelerometer sample and converges with τ = 2 s
    assert m["y0_deg"] == pytest.approx(truth["y0_deg"], abs=0.3)
    for key, tol in (("rise_time_s", median_interval_s(trial)), ("settling_time_s", 0.05)):
        if truth[key] is None:
            assert m[key] is None
        else:
            assert abs(m[key] - truth[key]) < tol, (key, m[key], truth[key])
    if truth["overshoot_pct"] is None:
        assert m["overshoot_pct"] is None
    else:
        assert m["overshoot_pct"] == pytest.approx(truth["overshoot_pct"], abs=0.5)


def test_step_of_a_first_order_response_has_the_closed_form_rise_time():
    t = np.arange(0, 3, 0.005)
    ref = np.where(t >= 1.0, -40.0, 0.0)
    est = np.where(t >= 1.0, -40.0 * (1 - np.exp(-(t - 1.0) / 0.2)), 0.0)
    m = step_metrics(make_trial(pd.DataFrame({"t_s": t, "pitch_est_deg": est, "pitch_ref_deg": ref})))
    assert m["rise_time_s"] == pytest.approx(0.2 * math.log(9), abs=1e-3)  # 10 -> 90 % of a first-order step
    assert m["settling_time_s"] == pytest.approx(0.2 * math.log(20), abs=0.006)
    assert m["overshoot_pct"] == 0.0  # rises past 90 % but never above the target


@pytest.mark.parametrize(
    "name", [n for n in TRUTH if n.startswith(("taps_controlled", "pitchup_30", "sine_A30"))]
)
def test_replay_reproduces_logs_without_dropped_packets(name):
    trial = read_telemetry(DATA / name)
    assert trial.meta.extra["quality"]["dropped_gaps"] == 0
    r = replay(trial, load_robot())
    assert r["pitch_est_max_diff_deg"] < 1e-4  # the log's 4-decimal rounding
    assert r["u_max_diff"] < 2e-3  # kp * rounding of pitch_ref


@pytest.mark.parametrize("name", ["pitchup_60.csv", "sine_A20_f1.csv"])
def test_replay_resync_restarts_after_dropped_packets(name):
    trial = read_telemetry(DATA / name)
    q = trial.meta.extra["quality"]
    plain = replay(trial, load_robot())
    synced = replay(trial, load_robot(), resync=True)
    # the gaps are the log's own: as many, and as many samples missing, as the quality report says
    assert len(plain["gaps"]) == q["dropped_gaps"] >= 1 and plain["resync_samples"] == 0
    assert sum(g["missing_est"] for g in synced["gaps"]) == q["dropped_packets_est"]
    assert synced["resync_samples"] == q["dropped_gaps"]
    # the lost steps make the plain replay drift; restarted from the logged estimate it falls to the
    # log's 4-decimal rounding (5e-5 where it restarts, 5e-5 where it is compared)
    assert plain["pitch_est_max_diff_deg"] > 0.2 and plain["u_max_diff"] > 2.0
    assert synced["pitch_est_max_diff_deg"] < 1e-4
    assert synced["u_max_diff"] < 2e-3


def test_replay_resync_changes_nothing_without_gaps():
    trial = read_telemetry(DATA / "taps_controlled.csv")
    a, b = replay(trial, load_robot()), replay(trial, load_robot(), resync=True)
    assert a["gaps"] == b["gaps"] == [] and np.array_equal(a.trace["u"], b.trace["u"])


def test_replay_sees_a_firmware_change():
    trial = read_telemetry(DATA / "taps_controlled.csv")
    changed = replay(trial, load_robot(overrides={"controller.tau_s": 1.0}))
    assert changed["pitch_est_max_diff_deg"] > 0.01
    gains = replay(trial, load_robot(overrides={"controller.kp": 12.0}))
    assert gains["pitch_est_max_diff_deg"] < 1e-4 and gains["u_max_diff"] > 0.1


def test_replay_infers_control_off_phases_and_uses_the_protocol():
    unc = read_telemetry(DATA / "taps_uncontrolled.csv")
    assert replay(unc, load_robot())["control_off_phases"] == ["IDLE", "HOLD"]
    r = replay(unc, load_robot(), protocol=load_protocol("taps").with_case("uncontrolled"))
    assert r["control_off_phases"] == ["IDLE", "HOLD"] and r["u_max_diff"] == 0.0


def test_generator_is_deterministic(tmp_path):
    import sys

    sys.path.insert(0, str(DATA.parent))
    try:
        import make_telemetry
    finally:
        sys.path.remove(str(DATA.parent))
    path, truth = make_telemetry.make("pitchup_30", tmp_path)
    assert path.read_bytes() == (DATA / "pitchup_30.csv").read_bytes()
    assert truth == TRUTH["pitchup_30.csv"]


def test_analyses_reject_logs_without_the_needed_phase():
    log = pd.DataFrame({"t_ms": [0, 14, 28], "ax": 0, "ay": 0, "az": 16384, "gx": 0, "gy": 0, "gz": 0,
                        "pwm_top": 0.0, "pwm_bot": 0.0, "pwm_rud": 0.0, "phase": "HOLD", "pitch_est": 0.0,
                        "pitch_ref": 0.0, "u": 0.0})  # fmt: skip
    trial = telemetry_trial(log, load_robot())
    with pytest.raises(InputError, match="expected a SINE phase"):
        sine_metrics(trial, freq_hz=0.5)
    with pytest.raises(InputError, match="expected a step"):
        step_metrics(trial)


def test_tap_onset_is_not_moved_by_the_controller_reaction_and_railed_samples_are_ignored():
    # a clean rate step at t = 1.0 s, then two samples later a larger reversal (the loop reacting);
    # later a smooth swing into the gyro rail and an abrupt release from it, which is not a tap
    t = np.round(np.arange(0, 3, 0.01), 6)
    rate = np.zeros_like(t)
    rate[t >= 1.0] += 40.0
    rate[t >= 1.03] -= 100.0
    rate[t >= 1.04] += 60.0
    ramp = (t >= 1.5) & (t < 2.0)
    rate[ramp] = -300.0 * (t[ramp] - 1.5) / 0.4
    counts = np.clip(np.round(rate * 131.0), -32768, 32767)
    log = pd.DataFrame({"t_ms": np.round(t * 1000).astype(int), "ax": 0, "ay": 0, "az": 16384, "gx": 0,
                        "gy": counts.astype(int), "gz": 0, "pwm_top": 0.0, "pwm_bot": 0.0, "pwm_rud": 0.0,
                        "phase": "HOLD", "pitch_est": 0.0, "pitch_ref": 0.0, "u": 0.0})  # fmt: skip
    trial = telemetry_trial(log, load_robot())
    assert trial.meta.extra["quality"]["saturated_gyro"] > 0
    m = tap_metrics(trial)
    assert m["tap_times_s"] == [pytest.approx(0.99)]
