"""``trackkit step``: pitch-up step response of telemetry logs."""

from __future__ import annotations

from typing import Annotated

import typer

from trackkit.cli.common import JsonOpt, OutOpt, RobotOpt, command
from trackkit.cli.telemetry_common import emit, load_logs


def register(app: typer.Typer) -> None:
    app.command("step")(step)


@command
def step(
    logs: Annotated[list[str], typer.Argument(help="Telemetry logs (files or globs).")],
    robot: RobotOpt = None,
    json: JsonOpt = False,
    out: OutOpt = None,
) -> None:
    """Rise, reach and settling time and overshoot of pitch_est after the pitch_ref step.

    JSON keys: target_deg, rise_time_s (10-90 %), reach_time_s (first entry into ±5 %, the paper's
    pitch-up figure), settling_time_s (last exit from ±5 %; both band crossings interpolated),
    overshoot_pct; null where not reached; definitions in "definitions". Several logs give the polar
    pitch-vs-time figure.
    """
    from trackkit.analysis.step import step_metrics

    _, trials, names = load_logs(logs, robot)
    emit("step", trials, [step_metrics(tr) for tr in trials], names, json=json, out=out)
