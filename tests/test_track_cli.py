"""``trackkit track`` end to end: outputs, several videos, bad input."""

from __future__ import annotations

import json
from pathlib import Path

import pandas as pd
from typer.testing import CliRunner

from cli import app

VIDEO = Path(__file__).resolve().parent.parent / "datasets" / "video"
runner = CliRunner()


def test_track_writes_outputs(tmp_path):
    out = tmp_path / "o"
    res = runner.invoke(
        app,
        [
            "track",
            str(VIDEO / "side_leap.mp4"),
            "--px-per-mm",
            "1.4",
            "--out",
            str(out),
            "--overlay",
            "--rrd",
        ],
    )
    assert res.exit_code == 0, res.output
    for name in (
        "track.csv",
        "track.csv.meta.json",
        "metrics.json",
        "trajectory.png",
        "kinematics.png",
        "overlay.mp4",
        "track.rrd",
    ):
        assert (out / name).stat().st_size > 0, name
    m = json.loads((out / "metrics.json").read_text())
    assert 1.25 < m["leap_height_bl"] < 1.45 and "definitions" in m and m["tracking"]["px_per_mm"] == 1.4
    meta = json.loads((out / "track.csv.meta.json").read_text())
    assert meta["extra"]["smoother"] == m["tracking"]["smoother"]  # the window used, and how it was chosen
    assert meta["extra"]["smoother"]["window_from"] == "position noise"
    assert len(pd.read_csv(out / "track.csv")) == 149


def test_several_videos_one_table_and_json(tmp_path):
    res = runner.invoke(app, ["track", str(VIDEO / "*.mp4"), "--view", "top", "--px-per-mm", "1.5", "--json"])
    assert res.exit_code == 0, res.output
    docs = json.loads(res.stdout)
    assert [Path(d["video"]).name for d in docs] == ["side_leap.mp4", "top_turn.mp4"]
    assert all("max_turn_rate_deg_s" in d for d in docs)
    out = tmp_path / "many"
    res = runner.invoke(
        app,
        [
            "track",
            str(VIDEO / "top_turn.mp4"),
            str(VIDEO / "top_turn.mp4"),
            "--view",
            "top",
            "--out",
            str(out),
        ],
    )
    assert res.exit_code == 0, res.output
    assert len(pd.read_csv(out / "metrics.csv")) == 2


def test_calib_file(tmp_path):
    calib = tmp_path / "ruler.toml"
    calib.write_text("points_px = [[10, 10], [10, 150]]\ndistance_mm = 100.0\n")
    res = runner.invoke(
        app, ["track", str(VIDEO / "top_turn.mp4"), "--view", "top", "--calib", str(calib), "--json"]
    )
    assert res.exit_code == 0, res.output
    assert json.loads(res.stdout)["tracking"]["px_per_mm"] == 1.4


def test_bad_input_one_line_exit_2(tmp_path):
    bad = tmp_path / "bad.mp4"
    bad.write_text("nope")
    cases = [
        [str(tmp_path / "missing.mp4")],
        [str(bad)],
        [str(VIDEO / "side_leap.mp4"), "--view", "front"],
        [str(VIDEO / "side_leap.mp4"), "--roi", "1,2,3"],
        [str(VIDEO / "side_leap.mp4"), "--px-per-mm", "1", "--calib", str(bad)],
        [str(VIDEO / "side_leap.mp4"), "--waterline", "maybe"],
        [str(VIDEO / "side_leap.mp4"), "--smooth", "8"],
        [str(VIDEO / "side_leap.mp4"), "--overlay"],
    ]
    for args in cases:
        out = tmp_path / "never"
        res = runner.invoke(app, ["track", *args, *(["--out", str(out)] if "--overlay" not in args else [])])
        assert res.exit_code == 2, (args, res.output)
        lines = [ln for ln in res.output.strip().splitlines() if ln]
        assert len(lines) == 1 and lines[0].startswith("error: "), (args, res.output)
        assert not out.exists(), args
