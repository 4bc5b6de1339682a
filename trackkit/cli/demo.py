"""``trackkit demo``: run the toolkit on the bundled sample data."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from trackkit.cli.common import QuietOpt, RobotOpt, check_out_dir, command


def register(app: typer.Typer) -> None:
    app.command("demo")(demo)


@command
def demo(
    out: Annotated[Path, typer.Option("--out", help="Report folder.", callback=check_out_dir)] = Path(
        "demo-out"
    ),
    robot: RobotOpt = None,
    quiet: QuietOpt = False,
) -> None:
    """Run everything on the bundled sample data and write one HTML report (index.html) to --out."""
    from trackkit.demo import run_demo

    sections = run_demo(out, robot_path=robot, quiet=quiet, echo=typer.echo)
    typer.echo(f"Report written to {(out / 'index.html').resolve()} (also report.md, summary.json)")
    failed = [s.title for s in sections if s.error]
    if failed:
        typer.echo(f"error: demo section(s) failed: {', '.join(failed)}", err=True)
        raise typer.Exit(code=1)
