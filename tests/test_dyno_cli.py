"""``trackkit dyno``: JSON contract, reports, format detection and bad input."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest
from conftest import shared_file
from typer.testing import CliRunner

from cli import app

REPO_DIR = Path(__file__).resolve().parents[1]

SESSION = REPO_DIR / "datasets" / "dyno" / "session.toml"
TRUTH = json.loads((REPO_DIR / "datasets" / "dyno" / "truth.json").read_text())
KEYS = ["file", "blades", "diameter_mm", "pulses", "thrust_gf", "thrust_gf_sd", "current_a", "power_w"]


def _run(args):
    return CliRunner().invoke(app, ["dyno", *args])


def test_session_json_contract():
    result = _run([str(SESSION), "--json"])
    assert result.exit_code == 0, result.output
    data = json.loads(result.stdout)
    assert len(data["runs"]) == 6
    for run, truth in zip(data["runs"], TRUTH["runs"], strict=True):
        assert list(run)[:9] == [*KEYS, "model_thrust_gf"]
        assert run["file"] == truth["file"] and run["pulses"] == 5
        assert run["thrust_gf"] == pytest.approx(truth["thrust_gf"], abs=0.5)
        assert run["current_a"] == pytest.approx(truth["current_a"], abs=0.03)
    assert data["calibration"]["flagged_mass_g"] == [150.0]


def test_session_report_files(dyno_report):
    result, tmp_path = dyno_report
    assert result.exit_code == 0, result.output
    names = sorted(p.name for p in tmp_path.iterdir())
    assert "dyno_report.md" in names and "dyno_thrust_vs_diameter.png" in names
    assert "dyno_electrics_vs_diameter.png" in names
    assert sum(n.startswith("dyno_trace_") and n.endswith(".png") for n in names) == 6
    assert sum(n.startswith("dyno_trace_") and n.endswith(".csv") for n in names) == 6
    for name in names:
        if name.endswith(".png"):
            assert (tmp_path / name).read_bytes()[:4] == b"\x89PNG"
    md = (tmp_path / "dyno_report.md").read_text()
    assert "B3_D20.csv" in md and "flagged" in md and "![dyno_thrust_vs_diameter]" in md
    saved = json.loads((tmp_path / "dyno_results.json").read_text())
    assert [r["file"] for r in saved["runs"]] == [t["file"] for t in TRUTH["runs"]]


def test_single_log_needs_scale_and_propeller_then_matches_the_session():
    log = SESSION.parent / "B3_D20.csv"
    bad = _run([str(log), "--json"])
    assert bad.exit_code == 2 and "--counts-per-gram" in bad.stderr
    cpg = f"{TRUTH['counts_per_gram']}"
    ok = _run([str(log), "--counts-per-gram", cpg, "--blades", "3", "--diameter-mm", "20", "--json"])
    assert ok.exit_code == 0, ok.output
    run = json.loads(ok.stdout)["runs"][0]
    assert run["thrust_gf"] == pytest.approx(TRUTH["runs"][3]["thrust_gf"], abs=0.5)
    assert run["model_thrust_gf"] == pytest.approx(run["thrust_gf"], rel=0.01)  # B3-D20: R was fitted here
    assert run["model_current_a"] == pytest.approx(run["current_a"], rel=0.01)
    assert run["model_nominal_thrust_gf"] == pytest.approx(78.6, abs=0.05)


def test_real_rcbenchmark_and_calibration_are_auto_detected(tmp_path):
    rcb = shared_file("realdata", "dyno", "rcb_StepsTest_2020-05-22_102946.csv")
    result = _run([str(rcb), "--json", "--out", str(tmp_path)])
    assert result.exit_code == 0, result.output
    data = json.loads(result.stdout)
    assert data["format"] == "rcbenchmark" and data["rows"] == 21
    assert data["thrust_gf_max"] == pytest.approx(48.5, abs=0.1)
    assert {p.suffix for p in tmp_path.iterdir()} == {".md", ".png"}
    cal = shared_file("realdata", "dyno", "hx711_cerdacruz_CalibrationReadings.csv")
    result = _run([str(cal), "--json"])
    assert result.exit_code == 0, result.output
    assert json.loads(result.stdout)["flagged_mass_g"] == [1933.98]


@pytest.mark.parametrize(
    "content, name, message",
    [
        (None, "missing.toml", "found nothing there"),
        ("a,b\n1,2\n", "odd.csv", "expected an HX711 log"),
        ("", "empty.csv", "empty file"),
        ("counts_per_gram = 400\n", "s.toml", "run"),
        ("name = [", "broken.toml", "valid TOML"),
    ],
)
def test_bad_input_one_line_exit_2_no_output(tmp_path, content, name, message):
    path = tmp_path / name
    if content is not None:
        path.write_text(content)
    out = tmp_path / "out"
    result = _run([str(path), "--json", "--out", str(out)])
    assert result.exit_code == 2
    lines = [ln for ln in result.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith("error:") and message in lines[0], result.stderr
    assert result.stdout == "" and not out.exists()


def test_bad_input_in_a_real_process(tmp_path):
    (tmp_path / "s.toml").write_text(
        'counts_per_gram = 400\n[[run]]\nfile = "x.csv"\nblades = 3\ndiameter_mm = 20\n'
    )
    proc = subprocess.run(
        [sys.executable, "-m", "trackkit", "dyno", "s.toml", "--json"],
        capture_output=True,
        text=True,
        cwd=tmp_path,
    )
    assert proc.returncode == 2 and proc.stdout == ""
    assert proc.stderr.count("\n") == 1 and "x.csv" in proc.stderr and "Traceback" not in proc.stderr


def test_report_trace_trials_are_drift_corrected(dyno_report):
    from trackkit.trial import read_trial

    result, tmp_path = dyno_report
    assert result.exit_code == 0, result.output
    truth = TRUTH["runs"][3]
    trial = read_trial(tmp_path / "dyno_trace_B3_D20.csv")
    assert trial.meta.source == "dyno"
    d = trial.data
    assert (d["flag"] == "glitch").sum() == len(truth["rail_rows"]) + len(truth["spike_rows"])
    t = trial.t_s
    rest = (t > 5) & (t < 19)  # before the first pulse
    assert abs(d.loc[rest, "thrust_gf"].median()) < 0.1
    for (t_on, t_off), gf in zip([(20, 25), (45, 50), (70, 75)], truth["thrust_gf_pulses"], strict=False):
        on = (t > t_on + 1) & (t < t_off - 0.2)
        assert d.loc[on, "thrust_gf"].median() == pytest.approx(gf, abs=0.75)
