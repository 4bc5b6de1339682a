"""What ``trackkit sim`` reports: a run's JSON and text, a sweep's files and table, the paper table's text.

The simulator (:mod:`sim2d`) computes; these functions shape its results into
the documents the command prints and the files it writes (``sweep.csv``,
``sweep.json``). The command line only parses its options and prints.

Examples
--------
>>> doc = sweep_document("leap", None, "hydro.thrust_scale", [{"hydro.thrust_scale": 1.0, "status": "ok"}])
>>> sorted(doc), sweep_failure(doc) is None
(['case', 'key', 'protocol', 'rows'], True)
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import pandas as pd

from trackkit.atomic import atomic_path, write_json
from trackkit.report.tables import text_table
from trackkit.results import with_definitions

#: The side-view metrics a sweep's console table shows (a top-view sweep shows its own).
ROW_KEYS = (
    "leap_height_bl",
    "leap_length_bl",
    "exit_speed_m_s",
    "exit_angle_deg",
    "flight_time_s",
    "max_speed_bl_s",
    "pitch_at_exit_deg",
)


def _cell(value: object) -> str:
    """A console cell of ``trackkit sim``: floats to 4 significant digits, NaN as ``nan``, else ``str``.

    Unlike :func:`trackkit.report.tables.format_value` it shows None and NaN as they are (the
    command's output, kept as it was).

    Examples
    --------
    >>> _cell(2.71828), _cell(float("nan")), _cell(None)
    ('2.718', 'nan', 'None')
    """
    if isinstance(value, float):
        return "nan" if value != value else f"{value:.4g}"
    return str(value)


# ----------------------------------------------------------------------------- one run
def run_document(result: Any, case: str | None) -> dict[str, Any]:
    """The JSON of ``trackkit sim PROTOCOL --json``: protocol, case, metrics (with definitions),
    events, truth.

    ``result`` is a :class:`sim2d.result.SimResult`.
    """
    return {
        "protocol": result.protocol.name,
        "case": case,
        "metrics": with_definitions(result.metrics) if result.metrics is not None else {},
        "events": result.events,
        "truth": result.truth,
    }


def run_text(result: Any, case: str | None, *, out: str | Path | None = None, render: bool = False) -> str:
    """The console text of one run: a heading, metrics and truth as a table, the phases, the files written."""
    rows = [{"metric": k, "value": _cell(v)} for k, v in (result.metrics or {}).items()]
    rows += [{"metric": f"truth.{k}", "value": _cell(v)} for k, v in result.truth.items()]
    lines = [
        f"sim {result.protocol.name}" + (f" [{case}]" if case else "") + f", {result.track.duration_s:.2f} s",
        text_table(rows),
        "phases: " + ", ".join(f"{n}@{t:.2f}s" for n, t in result.events["phases"]),
    ]
    if out is not None:
        video = f", {result.track.meta.view}.mp4" if render else ""
        lines.append(f"wrote {out}/track.csv, telemetry.csv, metrics.json{video}")
    return "\n".join(lines)


# ----------------------------------------------------------------------------- sweeps
def sweep_document(
    protocol: str | Path, case: str | None, key: str, rows: list[dict[str, Any]]
) -> dict[str, Any]:
    """The JSON of a sweep (``sweep.json``, ``--json``): protocol, case, the swept key, a row per value."""
    return {"protocol": str(protocol), "case": case, "key": key, "rows": rows}


def write_sweep(doc: dict[str, Any], out_dir: str | Path) -> list[Path]:
    """Write ``sweep.csv`` (one row per value) and ``sweep.json`` into ``out_dir``; returns the paths."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    with atomic_path(out / "sweep.csv") as tmp:
        pd.DataFrame(doc["rows"]).to_csv(tmp, index=False)
    return [out / "sweep.csv", write_json(out / "sweep.json", doc)]


def sweep_columns(doc: dict[str, Any]) -> Sequence[str]:
    """The console table's columns: the key, :data:`ROW_KEYS` (a top view: its own metrics), status."""
    key = doc["key"]
    ok: dict[str, Any] = next((r for r in doc["rows"] if r.get("status") != "failed"), {})
    if "leap_height_bl" in ok or not ok:
        shown = list(ROW_KEYS)
    else:  # a top-view (horizontal-plane) run: its own metrics
        skip = {key, "status", "error"}
        shown = [k for k in ok if k not in skip and not k.startswith("truth_")]
    return (key, *shown, "status")


def sweep_text(doc: dict[str, Any]) -> str:
    """The console table of a sweep: one line per value."""
    cols = sweep_columns(doc)
    return text_table([{c: _cell(r.get(c)) for c in cols} for r in doc["rows"]])


def sweep_failure(doc: dict[str, Any]) -> str | None:
    """The error line for the failed values of a sweep (with the first one's error), or None."""
    rows, key = doc["rows"], doc["key"]
    failed = [r for r in rows if r.get("status") == "failed"]
    if not failed:
        return None
    return (
        f"{len(failed)} of {len(rows)} sweep values failed ({key} = "
        f"{', '.join(_cell(r[key]) for r in failed)}); the first: {failed[0]['error']}"
    )


# ----------------------------------------------------------------------------- the paper table
def paper_text(result: dict[str, Any]) -> str:
    """The console text of :func:`sim2d.paper.paper_table`: the table, then its notes."""
    return "\n".join([text_table(result["rows_text"]), *(f"- {note}" for note in result["notes"])])


__all__ = [
    "ROW_KEYS",
    "paper_text",
    "run_document",
    "run_text",
    "sweep_columns",
    "sweep_document",
    "sweep_failure",
    "sweep_text",
    "write_sweep",
]
