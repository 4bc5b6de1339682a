"""``trackkit replay``: re-run the firmware's filter and PID over a log and compare with it."""

from __future__ import annotations

from typing import Annotated, Literal

import typer

from trackkit.cli.common import JsonOpt, OutOpt, RobotOpt, command
from trackkit.cli.telemetry_common import ProtocolOpt, emit, load_logs, load_protocol_option
from trackkit.errors import InputError


def register(app: typer.Typer) -> None:
    app.command("replay")(replay)


@command
def replay(
    logs: Annotated[list[str], typer.Argument(help="Telemetry logs (files or globs).")],
    tilt_gate: Annotated[
        float | None,
        typer.Option("--tilt-gate", help="Tilt-angle-error gate in deg (default: the robot config's)."),
    ] = None,
    resync: Annotated[
        bool,
        typer.Option("--resync", help="Restart from the logged estimate after each gap (dropped packets)."),
    ] = False,
    protocol: ProtocolOpt = None,
    robot: RobotOpt = None,
    json: JsonOpt = False,
    out: OutOpt = None,
) -> None:
    """Max and RMS difference between the replayed and the logged pitch_est, u and rudder PWM.

    JSON keys: samples, pitch_est_max_diff_deg, pitch_est_rms_diff_deg, u_max_diff, u_rms_diff,
    rudder_max_diff_pct, rudder_rms_diff_pct, accel_rejected, control_off_phases, gaps (t_s, gap_ms,
    missing_est each), resync, resync_samples, quality. Dropped packets make exact replay impossible;
    --resync restarts from the logged estimate after each gap, and leaves those samples out of the
    differences (the yaw estimate is not logged: the rudder replay cannot resync).
    """
    from trackkit.analysis.replay import replay as run_replay

    if tilt_gate is not None and not tilt_gate > 0:
        raise InputError(f"--tilt-gate: expected a positive angle in deg, found {tilt_gate}")
    proto = load_protocol_option(protocol)
    rob, trials, names = load_logs(logs, robot)
    gate: float | Literal["config"] = "config" if tilt_gate is None else tilt_gate
    results = [run_replay(tr, rob, protocol=proto, tilt_gate_deg=gate, resync=resync) for tr in trials]
    emit("replay", trials, results, names, json=json, out=out)
