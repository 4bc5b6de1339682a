"""Shared glue of the telemetry commands (``sine``, ``taps``, ``step``, ``replay``): load, emit."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Any

import typer

from trackkit.cli.common import expand_inputs, print_json, unique_labels

ProtocolOpt = Annotated[
    str | None,
    typer.Option("--protocol", help="Protocol name or TOML (the expected schedule), optionally NAME:CASE."),
]


def load_logs(patterns: list[str], robot_path: Path | None):
    """Expand files/globs and read each as a telemetry trial; returns (robot, trials, names)."""
    from trackkit.config import load_robot
    from trackkit.io.telemetry import read_telemetry

    robot = load_robot(robot_path)
    paths = expand_inputs(patterns, what="telemetry log")
    return robot, [read_telemetry(p, robot) for p in paths], [str(p) for p in paths]


def load_protocol_option(text: str | None):
    """``NAME`` or ``NAME:CASE`` (or a path) -> Protocol, None when not given."""
    if not text:
        return None
    from trackkit.config import load_protocol

    name, sep, case = text.partition(":")
    proto = load_protocol(name)
    return proto.with_case(case) if sep else proto


def emit(kind: str, trials, results: list[Any], names: list[str], *, json: bool, out: Path | None):
    """Print JSON (with definitions) or a table, and write figures + Markdown + JSON into ``out``."""
    from trackkit.report.telemetry import console_table, quality_note, result_json, write_report

    plain = [result_json(r, file=n, trial=tr) for r, n, tr in zip(results, names, trials, strict=True)]
    stems = unique_labels([Path(n) for n in names])  # a/x.csv and b/x.csv get different figures
    files = write_report(kind, out, trials, results, stems, files=names) if out is not None else []
    if json:
        print_json(plain if len(plain) > 1 else plain[0])
    else:
        typer.echo(console_table(kind, plain, stems))
        for tr, n in zip(trials, names, strict=True):
            typer.echo(f"{n}: {quality_note(tr.meta.extra.get('quality', {}))}")
    for f in files:
        if not json:
            typer.echo(f"wrote {f}")
