"""``trackkit batch MANIFEST.toml``: many jobs, one results table, resumable."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from trackkit.cli.common import JsonOpt, QuietOpt, check_out_dir, command, print_json, show_progress


def register(app: typer.Typer) -> None:
    app.command("batch")(batch)


@command
def batch(
    manifest: Annotated[
        Path,
        typer.Argument(
            help="Manifest TOML of [[job]] tables; kinds: sim, compare, fit, track, sine, taps, step, "
            "dyno (docs/compare-fit-batch.md)."
        ),
    ],
    scheduler: Annotated[
        str | None,
        typer.Option("--scheduler", help="Run on a Dask distributed cluster at tcp://HOST:PORT."),
    ] = None,
    workers: Annotated[
        int | None, typer.Option("--workers", min=1, help="Local process pool size (default: CPU count).")
    ] = None,
    out: Annotated[
        Path | None,
        typer.Option("--out", help="Output folder (default: the manifest's 'out').", callback=check_out_dir),
    ] = None,
    quiet: QuietOpt = False,
    json: JsonOpt = False,
) -> None:
    """Run a manifest's jobs (skipping unchanged ones) and write results.csv and results.json."""
    from trackkit.batch import plan_batch, run_batch
    from trackkit.report.tables import text_table

    total = len(plan_batch(manifest, out_dir=out).jobs)  # validates before anything runs
    done = [0]

    def on_done(job, record) -> None:
        done[0] += 1
        if show_progress(quiet):
            typer.echo(f"[{done[0]}/{total}] {job.name}: {record['status']}", err=True)

    result = run_batch(manifest, out_dir=out, workers=workers, scheduler=scheduler, on_done=on_done)
    if json:
        print_json({"jobs": result.rows, "csv": str(result.csv_path), "json": str(result.json_path)})
    else:
        columns = ["job", "kind", "status", "hash", "error"]
        typer.echo(text_table(result.rows, columns))
        typer.echo(f"\nResults table: {result.csv_path} (and {result.json_path.name})")
    if result.failed:
        typer.echo(f"error: {len(result.failed)} job(s) failed: {', '.join(result.failed)}", err=True)
        raise typer.Exit(code=1)
