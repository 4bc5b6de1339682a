"""Dynamometer analysis on generated logs whose truth is known by construction."""

from __future__ import annotations

import importlib.util
import json
import math
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from trackkit.dyno import (
    DynoSettings,
    analyse_log,
    analyse_session,
    find_pulses,
    fit_calibration,
    load_session,
    reject_glitches,
    robust_mean,
)
from trackkit.errors import InputError
from trackkit.io.dyno import read_bench_log

REPO_DIR = Path(__file__).resolve().parents[1]

SESSION = REPO_DIR / "datasets" / "dyno" / "session.toml"
TRUTH = json.loads((REPO_DIR / "datasets" / "dyno" / "truth.json").read_text())


def _generator():
    spec = importlib.util.spec_from_file_location("make_dyno", REPO_DIR / "datasets" / "make_dyno.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # dataclasses look their module up
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="module")
def gen():
    return _generator()


@pytest.fixture(scope="module")
def session_result():
    return analyse_session(SESSION)


def test_bundled_session_recovers_the_truth(session_result):
    assert len(session_result.runs) == 6
    for run, truth in zip(session_result.runs, TRUTH["runs"], strict=True):
        d = run.to_dict()
        assert d["file"] == truth["file"]
        assert d["pulses"] == truth["pulses"] == 5
        assert d["thrust_gf"] == pytest.approx(truth["thrust_gf"], abs=0.5), d["file"]
        assert d["current_a"] == pytest.approx(truth["current_a"], abs=0.03), d["file"]
        assert d["power_w"] == pytest.approx(truth["power_w"], abs=0.15), d["file"]
        assert d["thrust_gf_sd"] == pytest.approx(truth["thrust_gf_sd"], abs=0.5)
        for pulse, t_gf, t_a in zip(
            d["per_pulse"], truth["thrust_gf_pulses"], truth["current_a_pulses"], strict=True
        ):
            assert pulse["thrust_gf"] == pytest.approx(t_gf, abs=0.75)
            assert pulse["current_a"] == pytest.approx(t_a, abs=0.03)
        assert d["thrust_gf_per_a"] == pytest.approx(d["thrust_gf"] / d["current_a"])
        assert d["thrust_gf_per_w"] == pytest.approx(d["thrust_gf"] / d["power_w"])
        assert d["pulse_source"] == "relay" and d["warnings"] == []


def test_json_keys_in_the_documented_order(session_result):
    d = session_result.to_dict()
    keys = ["file", "blades", "diameter_mm", "pulses", "thrust_gf", "thrust_gf_sd", "current_a", "power_w"]
    for run in d["runs"]:
        assert list(run)[:9] == [*keys, "model_thrust_gf"]
        assert isinstance(run["pulses"], int)


def test_model_side_by_side_is_the_electrical_model_at_the_runs_voltage(session_result):
    from trackkit.config import Propeller, load_robot
    from trackkit.motor import DCMotor, bollard

    motor = DCMotor.from_config(load_robot().motor)
    for r in session_result.runs:
        d = r.to_dict()
        # the run's own measured voltage, not the rated 3.7 V
        assert d["model_voltage_v"] == pytest.approx(d["voltage_v"], rel=1e-12) and 4.7 < d["voltage_v"] < 5.0
        prop = Propeller(r.spec.blades, r.spec.diameter_mm, 0.6, 0.40)
        op = bollard(prop, motor, d["voltage_v"])
        assert d["model_thrust_gf"] == op.thrust_gf and d["model_current_a"] == op.current_a
        assert d["model_power_w"] == pytest.approx(d["model_current_a"] * d["voltage_v"], rel=1e-12)
        assert d["model_thrust_gf_per_w"] == pytest.approx(op.thrust_gf / op.power_w, rel=1e-12)
    by = {(r.spec.blades, r.spec.diameter_mm): r.to_dict() for r in session_result.runs}
    # the paper's nominal line is kept beside it: 78.6 gf for B3-D20 at any voltage
    assert by[(3, 20.0)]["model_nominal_thrust_gf"] == pytest.approx(78.6, abs=0.05)
    assert by[(2, 30.0)]["model_nominal_thrust_gf"] == pytest.approx(58.8, abs=0.05)


def test_model_reproduces_the_calibration_runs_and_flags_the_b_series_misses(session_result):
    by = {(r.spec.blades, r.spec.diameter_mm): r.to_dict() for r in session_result.runs}
    # B3-D20 is the run R was fitted to; B2-D20 and B3-D30 are predictions
    b3 = by[(3, 20.0)]
    assert b3["model_thrust_gf"] == pytest.approx(b3["thrust_gf"], rel=0.01)
    assert b3["model_current_a"] == pytest.approx(b3["current_a"], rel=0.01)
    for key in ((2, 20.0), (3, 30.0)):
        d = by[key]
        assert d["model_thrust_gf"] == pytest.approx(d["thrust_gf"], rel=0.12), key
        assert d["model_current_a"] == pytest.approx(d["current_a"], rel=0.12), key
        assert d["model_thrust_gf_per_a"] == pytest.approx(d["thrust_gf_per_a"], rel=0.03), key
        assert d["model_warnings"] == []
    # the D15 blades (printed too thick, the paper says) and B2-D30 miss by far more: flagged
    for key in ((2, 15.0), (3, 15.0), (2, 30.0)):
        d = by[key]
        assert d["thrust_gf"] < 0.6 * d["model_thrust_gf"]
        assert len(d["model_warnings"]) == 2 and "off the model's" in d["model_warnings"][0]


def test_session_calibration_flags_the_mislabelled_mass(session_result):
    cal = session_result.calibration
    assert [p.mass_g for p in cal.flagged] == TRUTH["calibration"]["flagged_mass_g"]
    assert cal.counts_per_gram == pytest.approx(TRUTH["counts_per_gram"], rel=2e-3)
    # The flagged point is really ~30 g off (120 g on the cell, labelled 150 g).
    flagged = cal.flagged[0]
    assert flagged.residual_g == pytest.approx(120 - 150, abs=1.0)
    assert cal.rms_residual_g < 0.2
    # Trusting it would have biased the slope.
    assert abs(cal.counts_per_gram_all - TRUTH["counts_per_gram"]) > 5 * abs(
        cal.counts_per_gram - TRUTH["counts_per_gram"]
    )


def test_glitches_rejected_exactly():
    for truth in TRUTH["runs"]:
        trial = read_bench_log(SESSION.parent / truth["file"])
        clean, info = reject_glitches(trial.column("hx711_raw"))
        rejected = set(np.flatnonzero(np.isnan(clean)).tolist())
        assert rejected == set(truth["rail_rows"]) | set(truth["spike_rows"]), truth["file"]
        assert info == {"rail": len(truth["rail_rows"]), "spike": len(truth["spike_rows"])}


def test_glitches_would_bias_a_plain_mean():
    # The same analysis with glitches left in would be wrong: the rails are ±8.4e6 counts.
    truth = TRUTH["runs"][3]
    trial = read_bench_log(SESSION.parent / truth["file"])
    raw = trial.column("hx711_raw")
    t = trial.t_s
    on = (t > 21.0) & (t < 24.8)
    assert np.isin(np.flatnonzero(on), truth["rail_rows"] + truth["spike_rows"]).any()
    clean, _ = reject_glitches(raw)
    spread_plain = np.ptp(raw[on])
    spread_clean = np.nanmax(clean[on]) - np.nanmin(clean[on])
    assert spread_plain > 100 * spread_clean


def test_pulses_from_current_when_there_is_no_relay(gen):
    schedule = gen.protocol_schedule("dyno_bollard")
    frame, truth = gen.make_log(7, thrust_gf=60.0, current_a=2.2, schedule=schedule, relay=False)
    trial = _trial(frame)
    assert "relay" not in trial.data.columns
    result = analyse_log(trial, counts_per_gram=gen.COUNTS_PER_GRAM)
    assert result.pulse_source == "current"
    assert len(result.pulses) == 5
    for pulse, (t_on, t_off), t_gf, t_a in zip(
        result.pulses, schedule.on, truth["thrust_gf_pulses"], truth["current_a_pulses"], strict=True
    ):
        assert pulse.t_on_s == pytest.approx(t_on, abs=0.03)
        assert pulse.t_off_s == pytest.approx(t_off, abs=0.03)
        assert pulse.thrust_gf == pytest.approx(t_gf, abs=0.75)
        assert pulse.current_a == pytest.approx(t_a, abs=0.03)


def test_baseline_interpolation_removes_a_strong_drift(gen, tmp_path):
    schedule = gen.protocol_schedule("dyno_bollard")
    frame, truth = gen.make_log(8, thrust_gf=40.0, current_a=1.5, schedule=schedule)
    # Add a 0.5 g/s zero drift (7 g over a pulse cycle), in counts.
    frame["hx711_raw"] = (frame["hx711_raw"] + gen.COUNTS_PER_GRAM * 0.5 * frame["t_s"]).round().astype(int)
    rails = frame["hx711_raw"].abs() > 8e6
    frame.loc[rails, "hx711_raw"] = 8388607
    result = analyse_log(_trial(frame), counts_per_gram=gen.COUNTS_PER_GRAM)
    thrust = np.mean([p.thrust_gf for p in result.pulses])
    assert thrust == pytest.approx(truth["thrust_gf"], abs=0.5)
    # The drift across one pulse is far larger than the tolerance: the interpolation matters.
    pulse = result.pulses[2]
    assert abs(pulse.after.value - pulse.before.value) > 5.0
    const = pulse.thrust_gf + (pulse.after.value - pulse.before.value) / 2
    assert abs(const - truth["thrust_gf_pulses"][2]) > 2.0


def test_settled_window_skips_spin_up_and_inrush(gen):
    schedule = gen.protocol_schedule("dyno_bollard")
    frame, truth = gen.make_log(9, thrust_gf=70.0, current_a=2.5, schedule=schedule)
    trial = _trial(frame)
    settings = DynoSettings()
    result = analyse_log(trial, counts_per_gram=gen.COUNTS_PER_GRAM, settings=settings)
    t = trial.t_s
    current = trial.column("current_a")
    for pulse, (t_on, _) in zip(result.pulses, schedule.on, strict=True):
        assert pulse.settled.t0_s == pytest.approx(pulse.t_on_s + settings.settle_s)
        assert pulse.settled.t1_s == pytest.approx(pulse.t_off_s - settings.tail_s)
        inside = (t >= pulse.settled.t0_s) & (t < pulse.settled.t1_s)
        spin_up = (t >= t_on) & (t < t_on + 0.1)
        assert current[spin_up].max() > 4.0  # the inrush is in the log ...
        assert current[inside].max() < truth["current_a"] * 1.1  # ... but not in the window
        assert pulse.before.t1_s <= pulse.t_on_s - settings.rest_guard_s + 1e-9
        assert pulse.after.t0_s >= pulse.t_off_s + settings.spin_down_s - 1e-9


def _trial(frame: pd.DataFrame):
    import tempfile
    from pathlib import Path

    path = Path(tempfile.mkdtemp()) / "log.csv"
    frame.to_csv(path, index=False, float_format="%.4f")
    return read_bench_log(path)


def test_find_pulses_relay_edges_and_short_pulses():
    t = np.arange(0, 30, 0.0125)
    relay = (((t >= 5) & (t < 10)) | ((t >= 15) & (t < 15.2)) | (t >= 28)).astype(float)
    pulses, source = find_pulses(t, relay=relay, min_pulse_s=0.5)
    assert source == "relay"
    assert [(round(a, 4), round(b, 4)) for a, b in pulses] == [(5.0, 10.0), (28.0, round(t[-1], 4))]


def test_robust_mean_ignores_outliers_and_nan():
    rng = np.random.default_rng(1)
    x = rng.normal(10.0, 1.0, 2000)
    x[::50] = 1e6
    x[5] = np.nan
    mean, sd, n = robust_mean(x)
    assert mean == pytest.approx(10.0, abs=0.1)
    assert sd == pytest.approx(1.0, abs=0.1)
    assert n < 1999 - 39
    assert math.isnan(robust_mean(np.array([np.nan]))[0])


def test_calibration_flags_a_mislabelled_mass_on_a_linear_cell():
    rng = np.random.default_rng(3)
    masses = [0.0, 50.0, 100.0, 110.0, 150.0]
    true = [0.0, 50.0, 110.0, 110.0, 150.0]  # the '100 g' readings were taken at 110 g
    readings = [1000 + 200.0 * m + rng.normal(0, 30.0, 20) for m in true]
    cal = fit_calibration(masses, readings)
    assert [p.mass_g for p in cal.flagged] == [100.0]
    assert cal.counts_per_gram == pytest.approx(200.0, rel=2e-3)


def test_calibration_duplicate_reading_rule_on_a_nonlinear_cell():
    # A cell with +-8 g of nonlinearity: a 10 g label error hides in the residuals,
    # but two masses reading the same counts cannot both be right.
    rng = np.random.default_rng(3)
    masses = [0.0, 50.0, 100.0, 110.0, 150.0, 200.0]
    true = [0.0, 50.0, 110.0, 110.0, 150.0, 200.0]
    readings = [1000 + 200.0 * (m + 8 * np.sin(m / 30)) + rng.normal(0, 30.0, 20) for m in true]
    cal = fit_calibration(masses, readings)
    assert len(cal.flagged) == 1 and cal.flagged[0].mass_g in (100.0, 110.0)
    assert "label probably wrong" in cal.flagged[0].reason
    # Without the duplicate, nothing is flagged: the residual rule alone would not see it.
    clean = fit_calibration(masses[:2] + masses[3:], readings[:2] + readings[3:])
    assert clean.flagged == []


def test_calibration_errors():
    with pytest.raises(InputError, match="at least 3 different masses"):
        fit_calibration([5.0, 5.0], [1.0, 2.0])
    with pytest.raises(InputError, match="at least 3 different masses"):
        fit_calibration([1933.98, 1951.98], [370000.0, 370000.0])  # two masses, identical counts
    rng = np.random.default_rng(0)  # a near-zero slope: 0.01 counts/g on a cell with 30 counts of noise
    with pytest.raises(InputError, match="noise"):
        fit_calibration([0.0, 100.0, 200.0], [1000 + 0.01 * m + rng.normal(0, 30, 10) for m in (0, 100, 200)])
    with pytest.raises(InputError, match="one reading"):
        fit_calibration([0.0, 1.0], [1.0])
    with pytest.raises(InputError, match="flat response"):
        fit_calibration([0.0, 1.0, 2.0], [3.0, 3.0, 3.0])


def _session(tmp_path, text: str, log: bool = True):
    if log:
        (tmp_path / "a.csv").write_text(
            "t_s,hx711_raw,current_mA,bus_mV,relay\n0,1,2,5000,0\n0.1,1,2,5000,0\n"
        )
    path = tmp_path / "s.toml"
    path.write_text(text)
    return path


@pytest.mark.parametrize(
    "text, message",
    [
        (
            'counts_per_gram = 400\n[[run]]\nfile = "nope.csv"\nblades = 3\ndiameter_mm = 20\n',
            "nothing there",
        ),
        ('[[run]]\nfile = "a.csv"\nblades = 3\ndiameter_mm = 20\n', "exactly one of counts_per_gram"),
        (
            'counts_per_gram = 400\n[calibration]\nfile = "c.csv"\n[[run]]\nfile = "a.csv"\nblades = 3\n'
            "diameter_mm = 20\n",
            "exactly one of",
        ),
        ('counts_per_gram = 0\n[[run]]\nfile = "a.csv"\nblades = 3\ndiameter_mm = 20\n', "non-zero"),
        ('counts_per_gram = 400\n[[run]]\nfile = "a.csv"\nblades = 3\n', "diameter_mm"),
        (
            'counts_per_gram = 400\n[[run]]\nfile = "a.csv"\nblades = 3\ndiameter_mm = 20\ncolour = 1\n',
            "unknown",
        ),
        (
            'counts_per_gram = 400\n[analysis]\nspike_window = 4\n[[run]]\nfile = "a.csv"\nblades = 3\n'
            "diameter_mm = 20\n",
            "odd spike_window",
        ),
        ("counts_per_gram = 400\n", "run"),
    ],
)
def test_bad_sessions_are_one_line_input_errors(tmp_path, text, message):
    with pytest.raises(InputError, match=message) as info:
        load_session(_session(tmp_path, text))
    assert "\n" not in str(info.value)


@pytest.mark.parametrize(
    "body, message",
    [
        ("t_s,hx711_raw,current_mA\n0,1,2\n", "missing ['bus_mV']"),
        (
            "t_s,hx711_raw,current_mA,bus_mV,relay\n0,1,2,3,0\n0.1,x,2,3,0\n",
            "expected numbers in column 'hx711_raw'",
        ),
        ("t_s,hx711_raw,current_mA,bus_mV,relay\n0,1,2,3,0\n0.1,1,2,3,2\n", "relay 0 or 1"),
        ("t_s,hx711_raw,current_mA,bus_mV,relay\n0,1,2,3,0\n0,1,2,3,0\n", "strictly increasing"),
    ],
)
def test_bad_logs_are_one_line_input_errors(tmp_path, body, message):
    path = tmp_path / "log.csv"
    path.write_text(body)
    with pytest.raises(InputError) as info:
        read_bench_log(path)
    assert message in str(info.value) and "\n" not in str(info.value)


def test_relay_column_without_pulses_falls_back_to_current(gen):
    schedule = gen.protocol_schedule("dyno_bollard")
    frame, truth = gen.make_log(11, thrust_gf=50.0, current_a=2.0, schedule=schedule)
    frame["relay"] = 0
    result = analyse_log(_trial(frame), counts_per_gram=gen.COUNTS_PER_GRAM)
    assert result.pulse_source == "current" and len(result.pulses) == 5
    assert any("relay column holds no pulse" in w for w in result.warnings)
    assert np.mean([p.thrust_gf for p in result.pulses]) == pytest.approx(truth["thrust_gf"], abs=0.5)


def test_session_with_counts_per_gram_and_calibration_aliases(tmp_path, gen):
    schedule = gen.protocol_schedule("dyno_bollard")
    frame, truth = gen.make_log(12, thrust_gf=45.0, current_a=1.8, schedule=schedule, counts_per_gram=210.0)
    gen.write_log(frame, tmp_path / "log.csv")
    run = '[[run]]\nfile = "log.csv"\nblades = 2\ndiameter_mm = 20\n'
    (tmp_path / "a.toml").write_text("counts_per_gram = 210.0\n" + run)
    masses = [0, 50, 100, 200]
    raw = [5000 + 210.0 * m for m in masses]
    (tmp_path / "b.toml").write_text(f"[calibration]\nmasses_g = {masses}\nreadings = {raw}\n" + run)
    for name in ("a.toml", "b.toml"):
        result = analyse_session(tmp_path / name)
        d = result.runs[0].to_dict()
        assert result.calibration.counts_per_gram == pytest.approx(210.0, rel=1e-9)
        assert d["thrust_gf"] == pytest.approx(truth["thrust_gf"], abs=0.5)
        assert d["current_a"] == pytest.approx(truth["current_a"], abs=0.03)


def test_protocol_expectations_are_checked(tmp_path, gen):
    # A log with four 3 s pulses, analysed against the dyno_bollard protocol (five of 5 s).
    schedule = gen.Schedule(on=((10.0, 13.0), (30.0, 33.0), (50.0, 53.0), (70.0, 73.0)), duration_s=90.0)
    frame, _ = gen.make_log(13, thrust_gf=40.0, current_a=1.5, schedule=schedule)
    gen.write_log(frame, tmp_path / "log.csv")
    run = '[[run]]\nfile = "log.csv"\nblades = 3\ndiameter_mm = 20\n'
    (tmp_path / "s.toml").write_text('counts_per_gram = -419.37\nprotocol = "dyno_bollard"\n' + run)
    warnings = analyse_session(tmp_path / "s.toml").runs[0].warnings
    assert "expected 5 pulses (protocol), found 4" in warnings
    assert sum("the protocol says 5 s" in w for w in warnings) == 4
    (tmp_path / "bad.toml").write_text('counts_per_gram = -419.37\nprotocol = "nope"\n' + run)
    with pytest.raises(InputError, match="protocol 'nope'"):
        load_session(tmp_path / "bad.toml")


def test_session_refits_the_motor_and_warns_when_the_robot_disagrees(session_result):
    from trackkit.config import load_robot

    fit = session_result.to_dict()["motor_fit"]
    robot = load_robot().motor
    assert fit["kt_mNm_per_a"] == pytest.approx(robot.kt_mNm_per_a, rel=1e-3)
    assert fit["winding_resistance_ohm"] == pytest.approx(robot.winding_resistance_ohm, rel=1e-3)
    assert fit["runs_r"] == ["B3_D20.csv"] and fit["warnings"] == []
    other = analyse_session(SESSION, robot=load_robot(overrides={"motor.winding_resistance_ohm": 2.0}))
    assert other.motor_fit_warnings == ["robot [motor] winding_resistance_ohm = 2, this session fits 1.445"]
