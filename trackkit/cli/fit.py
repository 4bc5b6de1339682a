"""``trackkit fit MEASURED…``: fit simulator parameters to measured trials."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from trackkit.cli.common import JsonOpt, RobotOpt, check_out_dir, command, parse_sets, print_json


def register(app: typer.Typer) -> None:
    app.command("fit")(fit)


@command
def fit(
    measured: Annotated[
        list[str], typer.Argument(help="Measured trials (folders, track CSVs, logs; '+' joins).")
    ],
    params: Annotated[
        str,
        typer.Option("--params", help="Comma-separated parameters; bare names are [hydro] keys."),
    ] = "added_mass_scale,thrust_scale,drag_scale",
    protocol: Annotated[
        str | None, typer.Option("--protocol", help="Protocol for every trial (default: each trial's own).")
    ] = None,
    robot: RobotOpt = None,
    set_: Annotated[
        list[str] | None, typer.Option("--set", help="Fixed robot override KEY=VALUE (repeatable).")
    ] = None,
    case: Annotated[
        str | None, typer.Option("--case", help="Protocol case for every trial (default: each trial's own).")
    ] = None,
    seed: Annotated[
        int | None,
        typer.Option("--seed", min=0, help="Simulator seed (default: a simulated trial's own, else 0)."),
    ] = None,
    start: Annotated[
        str,
        typer.Option("--start", help="grid: best of a coarse ±15 % grid first; robot: the robot's values."),
    ] = "grid",
    out: Annotated[
        Path,
        typer.Option(
            "--out", help="Folder for fit.json, the fitted robot TOML, figures.", callback=check_out_dir
        ),
    ] = Path("fit-out"),
    json: JsonOpt = False,
) -> None:
    """Least squares on the aligned trajectories; fitted values with 95 % CIs, residual before/after."""
    from trackkit.fitting import fit_trials, write_fit
    from trackkit.report.compare import fit_figures
    from trackkit.report.tables import text_table

    result = fit_trials(
        measured,
        params.split(","),
        robot_path=robot,
        overrides=parse_sets(set_),
        protocol=protocol,
        seed=seed,
        case=case,
        start=start,
    )
    result, _ = write_fit(result, out)
    fit_figures(result, out)
    data = result.to_dict()
    if json:
        print_json(data)
        return
    rows = [
        {"param": k, **{c: v[c] for c in ("initial", "value", "ci_low", "ci_high")}}
        for k, v in data["params"].items()
    ]
    typer.echo(text_table(rows))
    before, after = data["residual_before"], data["residual_after"]
    typer.echo(
        f"\nRMS residual {before['rms']:.4g} -> {after['rms']:.4g} ({data['samples']} samples, "
        f"{data['sim_runs']} simulations)"
    )
    for name in after["channels"]:
        typer.echo(f"  {name}: {before['channels'][name]:.4g} -> {after['channels'][name]:.4g}")
    typer.echo(f"Fitted robot config: {data['robot_config']}")
