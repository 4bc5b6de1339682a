"""``trackkit dyno``: dynamometer sessions, single bench logs, thrust-stand exports, calibration readings.

The input's format is detected from the file (:func:`trackkit.io.dyno.detect_format`):

* a session TOML -> every run analysed; ``--json`` prints ``{"runs": [...]}``;
* an HX711 log (``t_s,hx711_raw,...``) -> one run; needs ``--counts-per-gram``,
  ``--blades`` and ``--diameter-mm``; same JSON;
* an RCbenchmark/Tyto export -> the thrust-stand summary (per-step table);
* HX711 calibration readings (masses as header) -> the robust calibration fit.
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from trackkit.cli.common import JsonOpt, OutOpt, RobotOpt, command, print_json
from trackkit.errors import InputError


def register(app: typer.Typer) -> None:
    app.command("dyno")(dyno)


@command
def dyno(
    path: Annotated[
        Path, typer.Argument(help="Session TOML, HX711 log, RCbenchmark CSV or calibration CSV.")
    ],
    counts_per_gram: Annotated[
        float | None, typer.Option("--counts-per-gram", help="Signed load-cell scale (HX711 log only).")
    ] = None,
    blades: Annotated[int | None, typer.Option("--blades", help="Blade count (HX711 log only).")] = None,
    diameter_mm: Annotated[
        float | None, typer.Option("--diameter-mm", help="Diameter (HX711 log only).")
    ] = None,
    pitch_ratio: Annotated[float, typer.Option("--pitch-ratio", help="P/D (HX711 log only).")] = 0.6,
    area_ratio: Annotated[float, typer.Option("--area-ratio", help="AE/A0 (HX711 log only).")] = 0.40,
    robot: RobotOpt = None,
    json: JsonOpt = False,
    out: OutOpt = None,
) -> None:
    """Analyse bollard-dynamometer data: per-run thrust ± sd, current, power, and the B-series model."""
    from trackkit.config import load_robot
    from trackkit.io.dyno import detect_format

    kind = detect_format(path)
    robot_cfg = load_robot(robot)
    if kind in ("session", "hx711"):
        _runs(path, kind, robot_cfg, counts_per_gram, blades, diameter_mm, pitch_ratio, area_ratio, json, out)
    elif kind == "rcbenchmark":
        _thrust_stand(path, json, out)
    else:
        _calibration(path, json)


def _runs(path, kind, robot, counts_per_gram, blades, diameter_mm, pitch_ratio, area_ratio, json, out):
    from trackkit.dyno import analyse_file, analyse_session
    from trackkit.report.dyno import run_rows, write_session_report
    from trackkit.report.tables import text_table

    if kind == "session":
        given = [
            n for n, v in (("--counts-per-gram", counts_per_gram), ("--blades", blades)) if v is not None
        ]
        if given or diameter_mm is not None:
            raise InputError(
                f"{path}: expected no {given or ['--diameter-mm']} with a session file (it names them)"
            )
        result = analyse_session(path, robot=robot)
    else:
        missing = [
            n
            for n, v in (
                ("--counts-per-gram", counts_per_gram),
                ("--blades", blades),
                ("--diameter-mm", diameter_mm),
            )
            if v is None
        ]
        if missing:
            raise InputError(f"{path}: expected {missing} for a single HX711 log (or use a session TOML)")
        result = analyse_file(
            path,
            counts_per_gram=counts_per_gram,
            blades=blades,
            diameter_mm=diameter_mm,
            pitch_ratio=pitch_ratio,
            area_ratio=area_ratio,
            robot=robot,
        )
    files = write_session_report(result, out, robot=robot) if out is not None else []
    for run in result.runs:
        for warning in run.warnings:
            typer.echo(f"warning: {run.spec.file}: {warning}", err=True)
        for warning in run.model_warnings:
            typer.echo(f"warning: {run.spec.file}: model: {warning}", err=True)
    for warning in result.motor_fit_warnings:
        typer.echo(f"warning: motor fit: {warning}", err=True)
    if json:
        print_json(result.to_dict())
        return
    cal = result.calibration
    flagged = [p.mass_g for p in cal.flagged]
    typer.echo(
        f"{path}: {len(result.runs)} run(s), {cal.counts_per_gram:.6g} counts/g"
        + (f" (flagged calibration masses {flagged})" if flagged else "")
    )
    typer.echo(text_table(run_rows(result)))
    for f in files:
        typer.echo(f"wrote {f}")


def _thrust_stand(path, json, out):
    from trackkit.dyno import thrust_stand_summary
    from trackkit.io.dyno import read_rcbenchmark, tare_text
    from trackkit.report.dyno import write_thrust_stand_report
    from trackkit.report.tables import text_table

    summary = thrust_stand_summary(read_rcbenchmark(path))
    if not summary["tare"].get("applied"):
        typer.echo(f"warning: {path}: {summary['tare'].get('warning', 'untared')}", err=True)
    files = write_thrust_stand_report(summary, out) if out is not None else []
    if json:
        print_json(summary)
        return
    head = {k: v for k, v in summary.items() if k not in ("steps", "file")}
    head["tare"] = tare_text(summary["tare"])
    typer.echo(f"{path} (RCbenchmark export)")
    typer.echo(text_table([{"field": k, "value": v} for k, v in head.items()]))
    typer.echo("")
    typer.echo(text_table(summary["steps"]))
    for f in files:
        typer.echo(f"wrote {f}")


def _calibration(path, json):
    from trackkit.dyno import calibration_from_file
    from trackkit.report.tables import text_table

    cal = calibration_from_file(path)
    if json:
        print_json(cal.to_dict())
        return
    typer.echo(
        f"{path}: {cal.counts_per_gram:.6g} counts/g on the trusted points "
        f"(all points: {cal.counts_per_gram_all:.6g}; rms residual {cal.rms_residual_g:.3g} g)"
    )
    rows = [
        {"mass_g": f"{p.mass_g:g}", "raw_counts": f"{p.raw_counts:.0f}", "readings": p.n_readings}
        | {"residual_g": p.residual_g, "flagged": p.flagged, "why": p.reason}
        for p in cal.points
    ]
    typer.echo(text_table(rows))
