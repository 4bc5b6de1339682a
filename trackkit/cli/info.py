"""``trackkit info``: validate and summarise trial files, robot configs and protocols."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Literal

import typer

from trackkit.cli.common import JsonOpt, command, print_json
from trackkit.errors import InputError

Kind = Literal["auto", "trial", "robot", "protocol"]


def register(app: typer.Typer) -> None:
    app.command("info")(info)


@command
def info(
    paths: Annotated[list[str], typer.Argument(help="Trial CSV/Parquet, robot TOML or protocol.")],
    kind: Annotated[str, typer.Option("--kind", help="auto, trial, robot or protocol.")] = "auto",
    json: JsonOpt = False,
) -> None:
    """Validate files and print what they hold (columns, duration, config summary)."""
    from trackkit.describe import describe
    from trackkit.report.tables import text_table

    if kind not in ("auto", "trial", "robot", "protocol"):
        raise InputError(f"--kind: expected one of auto, trial, robot, protocol, found {kind!r}")
    results = [describe(Path(p), kind=kind) for p in paths]
    if json:
        print_json(results if len(results) > 1 else results[0])
        return
    for result in results:
        typer.echo(f"{result['path']} ({result['kind']})")
        typer.echo(text_table([{"field": k, "value": v} for k, v in result.items() if k != "path"]))
        typer.echo("")
