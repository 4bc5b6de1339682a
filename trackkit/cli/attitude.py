"""``trackkit attitude``: the firmware's complementary filter over any IMU recording."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from trackkit.cli.common import JsonOpt, OutOpt, RobotOpt, command, expand_inputs, print_json


def register(app: typer.Typer) -> None:
    app.command("attitude")(attitude)


@command
def attitude(
    files: Annotated[list[str], typer.Argument(help="IMU recordings (files or globs).")],
    profile: Annotated[
        str | None,
        typer.Option("--profile", help="IMU file profile: a bundled name (repoimu) or a TOML file."),
    ] = None,
    mapping: Annotated[
        str | None,
        typer.Option(
            "--map",
            help="Columns: t=NAME,ax=..,ay=..,az=..,gx=..,gy=..,gz=.. (+ qw,qx,qy,qz or ref_deg); "
            "names or 0-based indices.",
        ),
    ] = None,
    units: Annotated[
        str | None,
        typer.Option(
            "--units",
            help="Units per channel or group: t=s|ms, accel=g|m/s2|counts:LSB_PER_G, "
            "gyro=deg/s|rad/s|counts:LSB_PER_DPS, ref_deg=deg|rad.",
        ),
    ] = None,
    sep: Annotated[str | None, typer.Option("--sep", help="Field separator (',' ';' or 'tab').")] = None,
    decimal: Annotated[
        str | None, typer.Option("--decimal", help="Decimal mark: '.', ',' or 'auto'.")
    ] = None,
    header_rows: Annotated[
        int | None, typer.Option("--header-rows", help="Header rows (joined per column).")
    ] = None,
    axes: Annotated[
        str | None,
        typer.Option(
            "--axes",
            help="Body x,y,z as signed sensor axes (e.g. y,z,x or -y,x,z; right-handed), or 'auto'.",
        ),
    ] = None,
    reference: Annotated[
        bool, typer.Option("--reference", help="Compare with the file's truth (quaternion or angle).")
    ] = False,
    skip_s: Annotated[float, typer.Option("--skip-s", help="RMSE window start (s).")] = 0.0,
    idle_s: Annotated[
        float | None,
        typer.Option(
            "--idle-s", help="Let the gyro bias adapt over t < IDLE_S (default: the log's idle phase)."
        ),
    ] = None,
    tilt_gate: Annotated[
        float | None,
        typer.Option("--tilt-gate", help="Tilt-angle-error gate in deg (default: the robot config's)."),
    ] = None,
    peers: Annotated[
        bool,
        typer.Option(
            "--peers", help="Also run ahrs (Madgwick, Mahony, Complementary) and Fusion (extra 'peers')."
        ),
    ] = False,
    robot: RobotOpt = None,
    json: JsonOpt = False,
    out: OutOpt = None,
) -> None:
    """Pitch from any IMU file with the firmware's filter and gates; RMSE against a truth.

    JSON keys: file, samples, duration_s, rate_hz, gaps, axes, axes_source, axes_agreement, profile,
    units, filter, accel_rejected, accel_rejected_frac, f_norm_median_g, pitch_deg_min, pitch_deg_max;
    with --reference: rmse_deg, rmse_samples, skip_s, offset_deg, reference; with --axes auto:
    axes_auto; with --peers: peers (filter, rmse_deg, max_diff_to_trackkit_deg); warnings,
    definitions. --out DIR writes attitude.csv (+ .meta.json), attitude.png, attitude.json (one
    subfolder per file when there are several).
    """
    from trackkit.analysis.attitude import attitude as run_attitude
    from trackkit.analysis.attitude import body_inputs, parse_axes
    from trackkit.config import load_robot
    from trackkit.control import FilterConfig
    from trackkit.errors import InputError
    from trackkit.io.imu import load_profile, profile_from_options, read_imu
    from trackkit.report.tables import text_table
    from trackkit.results import with_definitions

    if tilt_gate is not None and not tilt_gate > 0:
        raise InputError(f"--tilt-gate: expected a positive angle in deg, found {tilt_gate}")
    if skip_s < 0:
        raise InputError(f"--skip-s: expected a time >= 0 s, found {skip_s}")
    rob = load_robot(robot)
    cfg = FilterConfig.from_robot(rob, tilt_gate_deg="config" if tilt_gate is None else tilt_gate)
    base = load_profile(profile) if profile else None
    custom = any(v is not None for v in (mapping, units, sep, decimal, header_rows))
    prof = (
        profile_from_options(
            base, mapping=mapping, units=units, sep=sep, decimal=decimal, header_rows=header_rows
        )
        if custom
        else base
    )
    if axes not in (None, "auto"):
        parse_axes(axes)  # a bad map fails before any file is read
    paths = expand_inputs(files, what="IMU recording")
    summaries = []
    files_written: list[Path] = []
    for path in paths:
        rec = read_imu(path, profile=prof, robot=rob)
        res = run_attitude(rec, axes=axes, cfg=cfg, reference=reference, skip_s=skip_s, idle_s=idle_s)
        summary = with_definitions(res.summary)  # the JSON, with the peers added below
        tracks = None
        if peers:
            from trackkit.analysis.attitude_peers import peer_table, run_peers

            tracks, notes = run_peers(rec.t_s, body_inputs(rec, parse_axes(summary["axes"])), tau_s=cfg.tau_s)
            ref = res.columns.get("ref_pitch_deg")
            summary["peers"] = peer_table(tracks, res.columns["pitch_deg"], ref, rec.t_s, skip_s)
            summary["warnings"].extend(notes)
        for w in summary["warnings"]:
            typer.echo(f"warning: {path}: {w}", err=True)
        if out is not None:
            target = Path(out) if len(paths) == 1 else Path(out) / Path(path).stem
            from trackkit.report.attitude import write_attitude  # pandas and matplotlib: only for files

            files_written += write_attitude(target, res.trace, summary, tracks)
        summaries.append(summary)
    if json:
        print_json(summaries if len(summaries) > 1 else summaries[0])
        return
    from trackkit.report.attitude import summary_rows

    typer.echo(text_table(summary_rows(summaries)))
    for s in summaries:
        if s.get("peers"):
            typer.echo(f"\n{Path(s['file']).name}: peers on the same input")
            typer.echo(text_table(s["peers"]))
    for f in files_written:
        typer.echo(f"wrote {f}")
