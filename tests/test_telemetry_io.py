"""The 14-field telemetry log: exact writer, reader, quality report, input errors."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from trackkit.errors import InputError
from trackkit.io.telemetry import FIELDS, read_telemetry, write_telemetry


def frame(n: int = 50, step_ms: int = 14) -> pd.DataFrame:
    t = np.arange(n) * step_ms
    return pd.DataFrame(
        {
            "t_ms": t,
            "ax": 2859,
            "ay": -3,
            "az": 16135,
            "gx": 1,
            "gy": np.arange(n) * 10,
            "gz": -2,
            "pwm_top": 13.5,
            "pwm_bot": 10.5,
            "pwm_rud": -5.0,
            "phase": ["IDLE"] * 10 + ["HOLD"] * (n - 10),
            "pitch_est": 10.0123456,
            "pitch_ref": 0.0,
            "u": 1.5,
        }
    )


def test_writer_is_exact_and_round_trips(tmp_path):
    path = write_telemetry(frame(), tmp_path / "log.csv")
    lines = path.read_text().splitlines()
    assert lines[0] == ",".join(FIELDS)
    assert lines[2] == "14,2859,-3,16135,1,10,-2,13.50,10.50,-5.00,IDLE,10.0123,0.0000,1.5000"
    tr = read_telemetry(path)
    assert tr.meta.source == "telemetry"
    assert tr.column("gy_deg_s")[1] == pytest.approx(10 / 131)
    assert tr.column("pitch_rate_deg_s")[1] == pytest.approx(-10 / 131)  # nose-up is -gy
    assert tr.column("accel_pitch_deg")[0] == pytest.approx(np.degrees(np.arctan2(2859, 16135)))
    assert tr.column("ax_g")[0] == pytest.approx(2859 / 16384)
    assert list(tr.data["phase"].unique()) == ["IDLE", "HOLD"]
    # writing the trial back gives the same bytes
    again = write_telemetry(tr, tmp_path / "again.csv")
    assert again.read_text() == path.read_text()
    q = tr.meta.extra["quality"]
    assert q["dropped_gaps"] == 0 and q["saturated_accel"] == 0 and q["rate_hz"] == pytest.approx(1000 / 14)
    assert q["phases"] == ["IDLE", "HOLD"]


def test_quality_reports_drops_and_saturation(tmp_path):
    f = frame(100)
    # gaps of 4 and 3 intervals count; one missing packet (2 intervals) is below the 2.5x threshold
    f = f.drop(index=[30, 31, 32, 60, 61, 80]).reset_index(drop=True)
    f.loc[5, "az"] = 40000  # clipped to the rail by the writer, as the sensor saturates
    f.loc[7, "gy"] = -32768
    tr = read_telemetry(write_telemetry(f, tmp_path / "log.csv"))
    q = tr.meta.extra["quality"]
    assert q["dropped_gaps"] == 2 and q["dropped_packets_est"] == 5
    assert q["saturated_accel"] == 1 and q["saturated_gyro"] == 1
    assert tr.column("az_counts")[5] == 32767


def test_jitter_below_the_drop_threshold_is_not_a_drop(tmp_path):
    f = frame(100)
    rng = np.random.default_rng(0)
    f["t_ms"] = np.cumsum(rng.integers(10, 19, 100))
    q = read_telemetry(write_telemetry(f, tmp_path / "log.csv")).meta.extra["quality"]
    assert q["dropped_gaps"] == 0


@pytest.mark.parametrize(
    "edit, message",
    [
        (lambda f: f.drop(columns=["gy"]), "missing ['gy']"),
        (lambda f: f.assign(t_ms=f["t_ms"].where(f.index != 5, 0)), "strictly increasing 't_ms'"),
        (lambda f: f.assign(az=f["az"].astype(object).where(f.index != 3, "x")), "column 'az'"),
    ],
)
def test_bad_logs_are_one_line_input_errors(tmp_path, edit, message):
    path = tmp_path / "bad.csv"
    edit(frame()).to_csv(path, index=False)
    with pytest.raises(InputError) as info:
        read_telemetry(path)
    assert message in str(info.value) and "\n" not in str(info.value) and str(path) in str(info.value)


def test_writer_refuses_bad_frames_and_leaves_no_file(tmp_path):
    with pytest.raises(InputError, match="missing"):
        write_telemetry(frame().drop(columns=["u"]), tmp_path / "x.csv")
    bad = frame()
    bad.loc[3, "t_ms"] = 0
    with pytest.raises(InputError, match="strictly increasing"):
        write_telemetry(bad, tmp_path / "x.csv")
    assert list(tmp_path.iterdir()) == []
