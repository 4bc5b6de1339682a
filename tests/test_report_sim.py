"""trackkit.report.sim: what ``trackkit sim`` writes and prints for a sweep (no simulation runs here)."""

from __future__ import annotations

import json

import pandas as pd

from trackkit.report.sim import (
    ROW_KEYS,
    sweep_columns,
    sweep_document,
    sweep_failure,
    sweep_text,
    write_sweep,
)

KEY = "hydro.thrust_scale"
SIDE_ROWS = [
    {KEY: 0.9, "leap_height_bl": 1.25, "exit_speed_m_s": 1.5, "truth_apex_mm": 80.0, "status": "ok"},
    {KEY: 1.1, "status": "failed", "error": "boom"},
]


def test_write_sweep_writes_the_rows_as_csv_and_the_document_as_json(tmp_path):
    doc = sweep_document("leap", None, KEY, SIDE_ROWS)
    csv_path, json_path = write_sweep(doc, tmp_path / "new" / "dir")
    assert (csv_path.name, json_path.name) == ("sweep.csv", "sweep.json")
    table = pd.read_csv(csv_path)
    assert list(table.columns) == [
        KEY,
        "leap_height_bl",
        "exit_speed_m_s",
        "truth_apex_mm",
        "status",
        "error",
    ]
    assert table[KEY].tolist() == [0.9, 1.1] and table["status"].tolist() == ["ok", "failed"]
    assert json.loads(json_path.read_text()) == {
        "protocol": "leap",
        "case": None,
        "key": KEY,
        "rows": SIDE_ROWS,
    }


def test_side_and_top_sweeps_show_their_own_columns():
    side = sweep_document("leap", None, KEY, SIDE_ROWS)
    assert sweep_columns(side) == (KEY, *ROW_KEYS, "status")
    top_rows = [{KEY: 1.0, "max_turn_rate_deg_s": 250.0, "truth_x_mm": 1.0, "status": "ok"}]
    assert sweep_columns(sweep_document("turn", "left", KEY, top_rows)) == (
        KEY,
        "max_turn_rate_deg_s",
        "status",
    )
    lines = sweep_text(side).splitlines()
    assert lines[0].split() == [KEY, *ROW_KEYS, "status"]
    assert lines[2].split()[:2] == ["0.9", "1.25"] and lines[3].split()[-1] == "failed"


def test_a_failed_value_is_reported_with_the_first_error():
    assert sweep_failure(sweep_document("leap", None, KEY, SIDE_ROWS[:1])) is None
    message = sweep_failure(sweep_document("leap", None, KEY, SIDE_ROWS))
    assert message == f"1 of 2 sweep values failed ({KEY} = 1.1); the first: boom"
