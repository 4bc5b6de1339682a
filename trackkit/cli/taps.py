"""``trackkit taps``: tap (impulsive-disturbance) rejection of telemetry logs."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from trackkit.cli.common import JsonOpt, OutOpt, RobotOpt, command
from trackkit.cli.telemetry_common import ProtocolOpt, emit, load_logs, load_protocol_option
from trackkit.errors import InputError


def register(app: typer.Typer) -> None:
    app.command("taps")(taps)


@command
def taps(
    logs: Annotated[list[str], typer.Argument(help="Telemetry logs (files or globs).")],
    baseline: Annotated[
        Path | None, typer.Option("--baseline", help="Uncontrolled log: adds reduction_factor.")
    ] = None,
    band: Annotated[
        float, typer.Option("--band", help="Recovery band half-width about the pre-tap rest, deg.")
    ] = 1.0,
    hold: Annotated[
        float, typer.Option("--hold", help="Time inside the band for a recovery to count, s.")
    ] = 0.3,
    protocol: ProtocolOpt = None,
    robot: RobotOpt = None,
    json: JsonOpt = False,
    out: OutOpt = None,
) -> None:
    """Detect taps from gyro spikes; per tap the largest excursion and the recovery time.

    JSON keys: tap_times_s, rest_deg, max_excursion_deg, recovery_s (lists, one per counted tap;
    excursion from the pre-tap resting pitch; recovery null unless the response stays --hold s inside
    the band); with --baseline also reduction_factor (baseline max excursion / controlled).
    --protocol checks the detected taps against the planned schedule and counts only the scheduled
    ones (the others under "unscheduled"); definitions in "definitions".
    """
    from trackkit.analysis.taps import tap_metrics
    from trackkit.io.telemetry import read_telemetry

    if not band > 0:
        raise InputError(f"--band: expected a positive band in degrees, found {band}")
    proto = load_protocol_option(protocol)
    rob, trials, names = load_logs(logs, robot)
    base = read_telemetry(baseline, rob) if baseline is not None else None
    results = [tap_metrics(tr, baseline=base, band_deg=band, protocol=proto, hold_s=hold) for tr in trials]
    for name, r in zip(names, results, strict=True):
        for w in r["warnings"]:
            typer.echo(f"warning: {name}: {w}", err=True)
    emit("taps", trials, results, names, json=json, out=out)
