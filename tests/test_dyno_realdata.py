"""Real bench files from ../shared/realdata/dyno (skipped cleanly when absent)."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import shared_file

from trackkit.dyno import calibration_from_file, thrust_stand_summary
from trackkit.io.dyno import detect_format, read_rcbenchmark

RCB = {
    # file: (rows, step_averaged, sweeps, thrust max gf, current max A, voltage max V)
    "rcb_StepsTest_2020-05-22_102946.csv": (21, True, 1, 48.5, 2.67, 7.85),
    # (thrust tared on the 1000 us steps: +1.08/+0.57 gf and -0.16 gf on the two 2023 files)
    "rcb_StepsTest202306052008_2023-06-05_200852.csv": (26, True, 2, 27.2, 3.41, 4.04),
    "rcb_StepsTest20230624_2023-06-24_190243.csv": (101, False, 1, 37.8, 5.03, 4.16),
    "rcb1520_strawson_a1_11.csv": (11, True, 1, 415.8, 10.97, 11.09),
}


def test_hx711_calibration_flags_the_mislabelled_column():
    path = shared_file("realdata", "dyno", "hx711_cerdacruz_CalibrationReadings.csv")
    assert detect_format(path) == "calibration"
    cal = calibration_from_file(path)
    # The plain fit of every column: ~191.6 counts/g with residuals up to ~±22 g.
    assert cal.counts_per_gram_all == pytest.approx(191.6, abs=0.3)
    # 1933.98 g and 1951.98 g read the same counts: the one far off the line is flagged.
    assert [p.mass_g for p in cal.flagged] == [1933.98]
    assert "label probably wrong" in cal.flagged[0].reason
    assert 190.5 < cal.counts_per_gram < 191.7
    trusted = [p for p in cal.points if not p.flagged]
    assert max(abs(p.residual_g) for p in trusted) < 20
    assert sum(p.n_readings for p in cal.points) == 154 + 5 * 100 - 2


@pytest.mark.parametrize("name", sorted(RCB))
def test_rcbenchmark_exports(name):
    path = shared_file("realdata", "dyno", name)
    assert detect_format(path) == "rcbenchmark"
    trial = read_rcbenchmark(path)
    rows, averaged, sweeps, thrust_max, current_max, volt_max = RCB[name]
    d = trial.data
    assert len(d) == rows
    assert {"t_s", "t_recorded_s", "thrust_gf", "current_a", "voltage_v", "power_w", "esc_us"} <= set(
        d.columns
    )
    assert not any(c.startswith("unnamed") or c.startswith("servo") for c in d.columns)
    assert np.all(np.diff(trial.t_s) > 0)
    # Only the out-of-order rows are touched, by at most a microsecond past their predecessor.
    repaired = trial.meta.extra["time_repaired_rows"]
    untouched = np.setdiff1d(np.arange(rows), repaired)
    np.testing.assert_array_equal(d["t_s"].to_numpy()[untouched], d["t_recorded_s"].to_numpy()[untouched])
    if name != "rcb1520_strawson_a1_11.csv":
        assert repaired == [1] and "torque_nm" in d.columns
    else:
        assert repaired == [] and "torque_nm" not in d.columns
    s = thrust_stand_summary(trial)
    assert s["step_averaged"] is averaged and s["sweeps"] == sweeps
    assert s["thrust_gf_max"] == pytest.approx(thrust_max, abs=0.1)
    assert s["current_a_max"] == pytest.approx(current_max, abs=0.01)
    assert s["voltage_v_max"] == pytest.approx(volt_max, abs=0.01)


def test_rcbenchmark_repeats_differ_by_about_20_percent():
    path = shared_file("realdata", "dyno", "rcb_StepsTest202306052008_2023-06-05_200852.csv")
    s = thrust_stand_summary(read_rcbenchmark(path))
    assert 15 < s["repeat_spread_pct"] < 25
    assert len(s["steps"]) == 26 and {r["sweep"] for r in s["steps"]} == {1, 2}


def test_rcbenchmark_1520_thrust_drops_as_the_voltage_sags():
    path = shared_file("realdata", "dyno", "rcb1520_strawson_a1_11.csv")
    s = thrust_stand_summary(read_rcbenchmark(path))
    thrust = [r["thrust_gf"] for r in s["steps"]]
    assert s["esc_us_at_max"] < 2000 and thrust[-1] < max(thrust)
    assert s["voltage_v_min"] < s["voltage_v_max"] - 2


@pytest.mark.parametrize(
    ("name", "tares_gf"),
    [
        ("rcb_StepsTest202306052008_2023-06-05_200852.csv", [-1.078, -0.569]),
        ("rcb_StepsTest20230624_2023-06-24_190243.csv", [0.157]),
        ("rcb_StepsTest_2020-05-22_102946.csv", None),
        ("rcb1520_strawson_a1_11.csv", None),
    ],
)
def test_rcbenchmark_thrust_and_torque_are_tared_on_the_motor_off_steps(name, tares_gf):
    trial = read_rcbenchmark(shared_file("realdata", "dyno", name))
    d, tare = trial.data, trial.meta.extra["tare"]
    raw = d["thrust_raw_gf"].to_numpy()
    if tares_gf is None:  # no 1000 us step in the file: kept as recorded, and said so
        assert tare["applied"] is False and "untared" in tare["warning"]
        np.testing.assert_array_equal(d["thrust_gf"].to_numpy(), raw)
        return
    assert tare["applied"] is True
    assert [round(s["thrust_gf"], 3) for s in tare["steps"]] == tares_gf
    off = d["esc_us"].to_numpy() <= 1000
    np.testing.assert_allclose(d.loc[off, ["thrust_gf", "torque_nm"]].to_numpy(), 0.0, atol=1e-12)
    # each row is tared by the latest motor-off step at or before it
    owner = np.searchsorted([s["row"] for s in tare["steps"]], np.arange(len(d)), side="right") - 1
    expected = raw - np.array([s["thrust_gf"] for s in tare["steps"]])[owner]
    np.testing.assert_allclose(d["thrust_gf"].to_numpy(), expected)
    assert thrust_stand_summary(trial)["tare"] == tare
