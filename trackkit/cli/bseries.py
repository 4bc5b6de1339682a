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
    import numpy as np

    from trackkit.config import Propeller, load_robot
    from trackkit.motor import advance_curves, bollard, choose_motor, with_electrics
    from trackkit.motor import sweep as electric_sweep
    from trackkit.propeller import geometry_warning, open_water, reynolds_warning
    from trackkit.report import propeller as figures
    from trackkit.report.tables import text_table

    if not (math.isfinite(rho_kg_m3) and rho_kg_m3 > 0):
        raise InputError(f"--rho: expected a positive density in kg/m³, found {rho_kg_m3}")
    motor_cfg = load_robot(robot).motor
    motor = choose_motor(motor_cfg, motor_name)
    volts = float(motor_cfg.voltage_v if voltage_v is None else voltage_v)
    if not (math.isfinite(volts) and volts > 0):
        raise InputError(f"--voltage-v: expected a positive voltage in V, found {volts}")
    line = motor.torque_line(volts)
    described = (
        f"{motor_name} motor at {volts:g} V ({line.stall_torque_mNm:.3g} mN·m stall / "
        f"{line.no_load_rpm:.0f} rpm no-load)"
    )
    if sweep is not None:
        diameters = np.array(parse_range(sweep))
        zs = (blades,) if blades is not None else (2, 3)
        rows = electric_sweep(
            diameters,
            motor=motor,
            voltage_v=volts,
            blades=zs,
            pitch_ratio=pitch_ratio,
            area_ratio=area_ratio,
            rho_kg_m3=rho_kg_m3,
            reynolds_correction=reynolds_correction,
        )
        low = min(r["reynolds"] for r in rows)
        warning = reynolds_warning(low)
        if warning:
            typer.echo(f"warning: {warning} (lowest in the sweep)", err=True)
        for z in zs:
            geometry = geometry_warning(z, pitch_ratio, area_ratio)
            if geometry:
                typer.echo(f"warning: {geometry}", err=True)
        files = []
        if out is not None:
            files = figures.model_figures(
                out,
                motor=line,
                diameters_mm=diameters,
                blades=zs,
                pitch_ratio=pitch_ratio,
                area_ratio=area_ratio,
                rho_kg_m3=rho_kg_m3,
            )
            files.append(
                figures.electrics_figure(
                    out / "bseries_electrics_vs_diameter.png",
                    rows,
                    title=f"Model current and gf/W, {described}",
                )
            )
        if json:
            print_json({"rows": rows})
        else:
            table = []
            for d in diameters:
                row: dict[str, object] = {"diameter_mm": float(d)}
                for r in rows:
                    if r["diameter_mm"] == float(d):
                        row[f"Z{r['blades']}_thrust_gf"] = round(r["thrust_gf"], 1)
                        row[f"Z{r['blades']}_rpm"] = round(r["rpm"])
                        row[f"Z{r['blades']}_current_a"] = round(r["current_a"], 2)
                        row[f"Z{r['blades']}_gf_per_w"] = round(r["thrust_gf_per_w"], 2)
                table.append(row)
            typer.echo(
                f"Torque-matched bollard thrust, P/D {pitch_ratio:g}, AE/A0 {area_ratio:g}, {described}"
            )
            typer.echo(text_table(table))
            for path in files:
                typer.echo(f"wrote {path}")
        return
    if blades is None or diameter_mm is None:
        raise InputError(
            "bseries: expected --blades and --diameter-mm (or --sweep START:STOP:STEP), found neither"
        )
    prop = Propeller(blades, diameter_mm, pitch_ratio, area_ratio)
    op = bollard(prop, motor, volts, rho_kg_m3=rho_kg_m3, reynolds_correction=reynolds_correction)
    for warning in op.warnings:
        typer.echo(f"warning: {warning}", err=True)
    files = []
    if out is not None:
        name = f"B{blades}-{round(area_ratio * 100)}, P/D {pitch_ratio:g}, D = {diameter_mm:g} mm"
        files.append(
            figures.open_water_figure(
                out / "bseries_open_water.png",
                open_water(
                    np.linspace(0.0, 1.2 * pitch_ratio + 0.2, 200),
                    blades=blades,
                    pitch_ratio=pitch_ratio,
                    area_ratio=area_ratio,
                ),
                title=f"Open water, {name}",
            )
        )
        va = np.linspace(0.0, 2.0, 101)
        curves = advance_curves(prop, motor, volts, va, rho_kg_m3=rho_kg_m3)
        files.append(
            figures.advance_figure(
                out / "bseries_thrust_vs_advance.png",
                va,
                {label: c["thrust_gf"] for label, c in curves.items()},
                title=f"Torque-matched thrust, {name}, {motor_name} motor, duty × {volts:g} V",
            )
        )
    result = with_electrics(op.point.to_dict(), motor, volts)
    if json:
        print_json(result)
        return
    typer.echo(f"B{blades}-{round(area_ratio * 100)} P/D {pitch_ratio:g}, D = {diameter_mm:g} mm")
    typer.echo(f"at J = 0 on the {described}")
    typer.echo(text_table([{"quantity": k, "value": v} for k, v in result.items()]))
    for path in files:
        typer.echo(f"wrote {path}")
