"""The telemetry commands: JSON keys, --out files, globs, and the bad-input contract."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from typer.testing import CliRunner

from cli import app

DATA = Path(__file__).resolve().parent.parent / "datasets" / "telemetry"
runner = CliRunner()


def run(args):
    return runner.invoke(app, args)


def test_sine_json_keys_and_sweep_output(tmp_path):
    res = run(["sine", str(DATA / "sine_*.csv"), "--json", "--out", str(tmp_path)])
    assert res.exit_code == 0, res.output
    rows = json.loads(res.stdout)
    assert len(rows) == 5
    for key in ("freq_hz", "amplitude_deg", "amplitude_ratio", "phase_deg", "rmse_deg", "rmse_pct"):
        assert all(isinstance(r[key], float) for r in rows)
    assert {p.name for p in tmp_path.iterdir()} == {"sine.png", "sine.md", "sine.json"}
    assert "| sine_A20_f1 |" in (tmp_path / "sine.md").read_text()


def test_sine_freq_option_is_used():
    res = run(["sine", str(DATA / "sine_A20_f1.csv"), "--freq", "1.0", "--json"])
    out = json.loads(res.stdout)
    assert out["freq_hz"] == 1.0 and out["freq_source"] == "option"


def test_taps_with_baseline_and_band(tmp_path):
    base = str(DATA / "taps_uncontrolled.csv")
    args = ["--band", "1.5", "--protocol", "taps:controlled", "--json", "--out", str(tmp_path)]
    res = run(["taps", str(DATA / "taps_controlled.csv"), "--baseline", base, *args])
    assert res.exit_code == 0, res.output
    out = json.loads(res.stdout)
    assert len(out["tap_times_s"]) == 3 and len(out["recovery_s"]) == 3 and len(out["max_excursion_deg"]) == 3
    assert out["reduction_factor"] > 3 and out["band_deg"] == 1.5 and out["schedule"]["all_matched"]
    assert out["quality"]["saturated_accel"] == 3
    assert (tmp_path / "taps.png").stat().st_size > 10_000


def test_step_several_logs_and_nulls(tmp_path):
    res = run(["step", str(DATA / "pitchup_*.csv"), "--json", "--out", str(tmp_path)])
    assert res.exit_code == 0, res.output
    rows = {Path(r["file"]).stem: r for r in json.loads(res.stdout)}
    assert rows["pitchup_90"]["rise_time_s"] is None and rows["pitchup_90"]["overshoot_pct"] is None
    assert rows["pitchup_30"]["rise_time_s"] > 0 and rows["pitchup_60"]["target_deg"] == 60.0
    assert (tmp_path / "step.png").exists()


def test_replay_reports_differences_and_quality():
    res = run(["replay", str(DATA / "taps_controlled.csv"), str(DATA / "pitchup_60.csv"), "--json"])
    assert res.exit_code == 0, res.output
    a, b = json.loads(res.stdout)
    assert a["pitch_est_max_diff_deg"] < 1e-4 and b["quality"]["dropped_gaps"] >= 1
    synced = json.loads(run(["replay", str(DATA / "pitchup_60.csv"), "--resync", "--json"]).stdout)
    assert synced["resync"] and synced["pitch_est_max_diff_deg"] < 1e-4 < b["pitch_est_max_diff_deg"]
    assert [g["gap_ms"] for g in synced["gaps"]] == [g["gap_ms"] for g in b["gaps"]] != []
    text = run(["replay", str(DATA / "taps_controlled.csv")]).stdout
    assert "pitch_est_max_diff_deg" in text and "dropped packets" in text


def _write(path: Path, text: str) -> str:
    path.write_text(text)
    return str(path)


HEADER = "t_ms,ax,ay,az,gx,gy,gz,pwm_top,pwm_bot,pwm_rud,phase,pitch_est,pitch_ref,u\n"


@pytest.mark.parametrize("command", ["sine", "taps", "step", "replay"])
@pytest.mark.parametrize(
    "content, expected",
    [
        ("t_ms,ax\n0,1\n", "missing"),
        (
            HEADER + "0,0,0,16384,0,0,0,0,0,0,SINE,0,0,0\n10,0,0,16384,0,0,0,0,0,0,SINE,0,0,0\n"
            "5,0,0,16384,0,0,0,0,0,0,SINE,0,0,0\n",
            "strictly increasing 't_ms'",
        ),  # fmt: skip
        ("", "empty file"),
    ],
)
def test_bad_logs_exit_2_with_one_line(tmp_path, command, content, expected):
    path = _write(tmp_path / "bad.csv", content)
    out = tmp_path / "out"
    res = run([command, path, "--out", str(out)])
    assert res.exit_code == 2
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and expected in lines[0] and "bad.csv" in lines[0]
    assert not out.exists()


def test_bad_options_exit_2(tmp_path):
    log = str(DATA / "taps_controlled.csv")
    cases = [["taps", log, "--band", "-1"], ["sine", log, "--freq", "0"], ["sine", str(tmp_path / "*.csv")]]
    cases += [["sine", log], ["step", log]]  # no SINE phase; no step in pitch_ref
    for args in [*cases, ["taps", log, "--protocol", "nosuch"]]:
        res = run(args)
        assert res.exit_code == 2, (args, res.output)
        assert len(res.stderr.strip().splitlines()) == 1


def test_replay_out_writes_figure_and_report(tmp_path):
    res = run(["replay", str(DATA / "pitchup_*.csv"), "--out", str(tmp_path), "--tilt-gate", "10"])
    assert res.exit_code == 0, res.output
    assert {p.name for p in tmp_path.iterdir()} == {"replay.png", "replay.md", "replay.json"}
    rows = json.loads((tmp_path / "replay.json").read_text())
    assert len(rows) == 3 and all(r["tilt_gate_deg"] == 10.0 for r in rows)
    assert "trace" not in rows[0]
