"""``trackkit sine``: sinusoidal pitch tracking of telemetry logs."""

from __future__ import annotations

from typing import Annotated

import typer

from trackkit.cli.common import JsonOpt, OutOpt, RobotOpt, command
from trackkit.cli.telemetry_common import ProtocolOpt, emit, load_logs, load_protocol_option
from trackkit.errors import InputError


def register(app: typer.Typer) -> None:
    app.command("sine")(sine)


@command
def sine(
    logs: Annotated[list[str], typer.Argument(help="Telemetry logs (files or globs).")],
    freq: Annotated[float | None, typer.Option("--freq", help="Commanded frequency in Hz.")] = None,
    protocol: ProtocolOpt = None,
    robot: RobotOpt = None,
    json: JsonOpt = False,
    out: OutOpt = None,
) -> None:
    """Amplitude ratio, phase and RMSE of pitch_est against a sinusoidal pitch_ref.

    JSON keys: freq_hz, amplitude_deg, amplitude_ratio, phase_deg, rmse_deg, rmse_pct (one object per
    log). Frequency: --freq, else the protocol's SINE phase, else fitted to pitch_ref. Several logs
    give a sweep table and figure.
    """
    from trackkit.analysis.sine import sine_metrics

    if freq is not None and not freq > 0:
        raise InputError(f"--freq: expected a positive frequency in Hz, found {freq}")
    proto = load_protocol_option(protocol)
    _, trials, names = load_logs(logs, robot)
    results = [sine_metrics(tr, freq_hz=freq, protocol=proto) for tr in trials]
    emit("sine", trials, results, names, json=json, out=out)
