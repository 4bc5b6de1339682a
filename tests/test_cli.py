"""CLI conventions: help, demo, and the bad-input contract (one line, exit 2, no output)."""

import json
import subprocess
import sys

import pytest
from typer.testing import CliRunner

from cli import app

runner = CliRunner()


def test_help_lists_commands():
    result = runner.invoke(app, ["--help"])
    assert result.exit_code == 0
    assert "demo" in result.output and "info" in result.output


def test_demo_writes_report(tmp_path, monkeypatch):
    import trackkit.demo

    # the CLI wiring only; tests/test_demo.py runs every section
    monkeypatch.setattr(trackkit.demo, "SECTIONS", [trackkit.demo.config_section])
    result = runner.invoke(app, ["demo", "--out", str(tmp_path / "out"), "--quiet"])
    assert result.exit_code == 0, result.output
    assert "leap" in result.output and "dyno_bollard" in result.output
    summary = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert summary["sections"]["Robot and protocols"]["robot"]["mass_g"] == 34.0
    assert (tmp_path / "out" / "report.md").read_text().startswith("# trackkit demo report")


def _bad_inputs(tmp_path):
    empty = tmp_path / "empty.csv"
    empty.write_text("")
    header_only = tmp_path / "header.csv"
    header_only.write_text("t_s,x_mm\n")
    no_time = tmp_path / "notime.csv"
    no_time.write_text("a,b\n1,2\n")
    text_time = tmp_path / "texttime.csv"
    text_time.write_text("t_s,x_mm\n0,1\nabc,2\n")
    backwards = tmp_path / "backwards.csv"
    backwards.write_text("t_s,x_mm\n0,1\n0.2,2\n0.1,3\n")
    binary = tmp_path / "garbage.csv"
    binary.write_bytes(b"\xff\xfe\x00\x81\x00" * 10)
    return {
        "missing": (str(tmp_path / "nope.csv"), "found nothing there"),
        "empty": (str(empty), "empty file"),
        "header only": (str(header_only), "found none"),
        "no t_s": (str(no_time), "expected a 't_s' column"),
        "text time": (str(text_time), "expected numbers in column 't_s'"),
        "backwards": (str(backwards), "strictly increasing"),
        "garbage": (str(binary), "expected"),
    }


@pytest.mark.parametrize(
    "case", ["missing", "empty", "header only", "no t_s", "text time", "backwards", "garbage"]
)
def test_bad_input_is_one_line_exit_2(tmp_path, case):
    path, message = _bad_inputs(tmp_path)[case]
    result = subprocess.run(
        [sys.executable, "-m", "trackkit", "info", path, "--json"],
        capture_output=True,
        text=True,
        cwd=tmp_path,
    )
    assert result.returncode == 2, result.stderr
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and message in lines[0] and "Traceback" not in result.stderr
    assert result.stdout == ""


def test_bad_option_value_exit_2():
    result = runner.invoke(app, ["info", "leap", "--kind", "video"])
    assert result.exit_code == 2
    assert "expected one of auto, trial, robot, protocol" in result.output


def test_bad_robot_config_exit_2(tmp_path):
    bad = tmp_path / "robot.toml"
    bad.write_text("name = 3\n")
    result = runner.invoke(app, ["demo", "--robot", str(bad), "--out", str(tmp_path / "o")])
    assert result.exit_code == 2
    assert "field 'name': expected a string" in result.output
    assert not (tmp_path / "o" / "report.md").exists()


def test_internal_error_hint(monkeypatch):
    import trackkit.describe

    def broken(*a, **k):
        raise ZeroDivisionError("boom")

    monkeypatch.setattr(trackkit.describe, "describe", broken)
    result = runner.invoke(app, ["info", "leap"])
    assert result.exit_code == 1
    assert "internal error: ZeroDivisionError: boom" in result.output and "--debug" in result.output


def test_info_json_on_trial(tmp_path):
    path = tmp_path / "t.csv"
    path.write_text("t_s,x_mm\n0,1\n0.5,2\n")
    result = runner.invoke(app, ["info", str(path), "--json"])
    assert result.exit_code == 0
    assert json.loads(result.output)["duration_s"] == 0.5
