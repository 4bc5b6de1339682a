"""``trackkit bseries``: the Wageningen B-series model against the robot's motor at a voltage."""

from __future__ import annotations

import math
from typing import Annotated

import typer

from trackkit.cli.common import JsonOpt, OutOpt, RobotOpt, command, print_json
from trackkit.errors import InputError


def register(app: typer.Typer) -> None:
    app.command("bseries")(bseries)


def parse_range(text: str, *, option: str = "--sweep") -> list[float]:
    """Parse ``START:STOP:STEP`` (inclusive of STOP) into a list of values.

    Examples
    --------
    >>> parse_range("10:30:5")
    [10.0, 15.0, 20.0, 25.0, 30.0]
    >>> parse_range("10:30")
    Traceback (most recent call last):
    ...
    trackkit.errors.InputError: --sweep: expected START:STOP:STEP in mm (e.g. 10:30:1), found '10:30'
    """
    parts = text.split(":")
    try:
        start, stop, step = (float(p) for p in parts)
        if len(parts) != 3:
            raise ValueError
    except ValueError:
        raise InputError(f"{option}: expected START:STOP:STEP in mm (e.g. 10:30:1), found {text!r}") from None
    if not (math.isfinite(start) and math.isfinite(stop) and step > 0 and 0 < start <= stop):
        raise InputError(f"{option}: expected 0 < START <= STOP and STEP > 0, found {text!r}")
    count = int(math.floor((stop - start) / step + 1e-9)) + 1
    if count > 100_000:
        raise InputError(f"{option}: expected at most 100000 points, found {count} in {text!r}")
    return [round(start + i * step, 10) for i in range(count)]


@command
def bseries(
    blades: Annotated[int | None, typer.Option("--blades", help="Blade count Z.")] = None,
    diameter_mm: Annotated[float | None, typer.Option("--diameter-mm", help="Diameter D in mm.")] = None,
    pitch_ratio: Annotated[float, typer.Option("--pitch-ratio", help="Pitch ratio P/D.")] = 0.6,
    area_ratio: Annotated[float, typer.Option("--area-ratio", help="Expanded area ratio AE/A0.")] = 0.40,
    sweep: Annotated[
        str | None,
        typer.Option(
            "--sweep", help="Diameters START:STOP:STEP in mm: thrust-vs-diameter table, Z = 2 and 3."
        ),
    ] = None,
    motor_name: Annotated[
        str,
        typer.Option(
            "--motor",
            help="nominal: the paper's 1.8 mN·m / 45 krpm line as an ideal motor; "
            "fitted: the robot's bench-fitted Kt, R, I0.",
        ),
    ] = "nominal",
    voltage_v: Annotated[
        float | None,
        typer.Option(
            "--voltage-v", help="Motor terminal voltage (default: the robot's rated motor.voltage_v)."
        ),
    ] = None,
    reynolds_correction: Annotated[
        bool, typer.Option("--reynolds-correction", help="Apply the Reynolds correction (only Rn > 2e6).")
    ] = False,
    rho_kg_m3: Annotated[float, typer.Option("--rho", help="Water density, kg/m³.")] = 998.0,
    robot: RobotOpt = None,
    json: JsonOpt = False,
    out: OutOpt = None,
) -> None:
    """Torque-matched bollard point of a B-series propeller on the motor at a voltage (or a diameter sweep).

    JSON: ``kt, kq, rpm, torque_mNm, thrust_gf, reynolds`` then the model's
    electrics ``voltage_v, current_a, power_w, thrust_gf_per_a,
    thrust_gf_per_w`` for one propeller; ``{"rows": [{diameter_mm, blades, kt,
    ...}]}`` for ``--sweep``. With ``--out``: the open-water and advance
    figures (one propeller) or the torque-match and thrust-vs-diameter figures
    (sweep).
    """
    from trackkit.config import Propeller, load_robot
    from trackkit.motor import choose_motor
    from trackkit.report.bseries import bollard_report, sweep_report

    if not (math.isfinite(rho_kg_m3) and rho_kg_m3 > 0):
        raise InputError(f"--rho: expected a positive density in kg/m³, found {rho_kg_m3}")
    motor_cfg = load_robot(robot).motor
    motor = choose_motor(motor_cfg, motor_name)
    volts = float(motor_cfg.voltage_v if voltage_v is None else voltage_v)
    if not (math.isfinite(volts) and volts > 0):
        raise InputError(f"--voltage-v: expected a positive voltage in V, found {volts}")
    if sweep is not None:
        report = sweep_report(
            parse_range(sweep),
            motor=motor,
            voltage_v=volts,
            blades=(blades,) if blades is not None else (2, 3),
            pitch_ratio=pitch_ratio,
            area_ratio=area_ratio,
            motor_name=motor_name,
            rho_kg_m3=rho_kg_m3,
            reynolds_correction=reynolds_correction,
            out_dir=out,
        )
    elif blades is None or diameter_mm is None:
        raise InputError(
            "bseries: expected --blades and --diameter-mm (or --sweep START:STOP:STEP), found neither"
        )
    else:
        report = bollard_report(
            Propeller(blades, diameter_mm, pitch_ratio, area_ratio),
            motor,
            volts,
            motor_name=motor_name,
            rho_kg_m3=rho_kg_m3,
            reynolds_correction=reynolds_correction,
            out_dir=out,
        )
    for warning in report.warnings:
        typer.echo(f"warning: {warning}", err=True)
    if json:
        print_json(report.document)
        return
    typer.echo(report.text)
    for path in report.files:
        typer.echo(f"wrote {path}")
