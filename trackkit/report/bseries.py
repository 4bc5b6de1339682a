"""What ``trackkit bseries`` reports: a B-series propeller's bollard point on the motor, or a diameter sweep.

Each function computes the model's numbers (:mod:`trackkit.motor`,
:mod:`trackkit.propeller`), collects the model's warnings, formats the console
text and, given a folder, draws the figures (:mod:`trackkit.report.propeller`).
The command line only parses its options and prints a :class:`BSeriesReport`.

Examples
--------
>>> from trackkit.config import Propeller, load_robot
>>> from trackkit.motor import choose_motor
>>> motor = choose_motor(load_robot().motor, "nominal")
>>> report = bollard_report(Propeller(3, 20.0, 0.6, 0.4), motor, 3.7)
>>> sorted(report.document)[:3], report.files
(['current_a', 'kq', 'kt'], [])
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from trackkit.config import Propeller
from trackkit.motor import DCMotor, advance_curves, bollard, with_electrics
from trackkit.motor import sweep as electric_sweep
from trackkit.propeller import RHO_WATER_KG_M3, geometry_warning, open_water, reynolds_warning
from trackkit.report.tables import text_table

#: Advance speeds (m/s) of the thrust-vs-advance figure.
ADVANCE_SPEEDS_M_S = np.linspace(0.0, 2.0, 101)


@dataclass(frozen=True)
class BSeriesReport:
    """One ``trackkit bseries`` result.

    Attributes
    ----------
    document : dict
        The JSON: the operating point with its electrics, or ``{"rows": [...]}`` for a sweep.
    text : str
        The console text: a heading and a table.
    warnings : list of str
        The model's warnings (Reynolds number, geometry outside the tested series).
    files : list of Path
        Figures written (none without an output folder).
    """

    document: dict[str, Any]
    text: str
    warnings: list[str] = field(default_factory=list)
    files: list[Path] = field(default_factory=list)


def describe_motor(motor: DCMotor, voltage_v: float, motor_name: str) -> str:
    """``"nominal motor at 3.7 V (1.8 mN·m stall / 45000 rpm no-load)"``: the torque line, for titles.

    Examples
    --------
    >>> describe_motor(DCMotor(5e-4, 1.5, 0.1), 3.0, "fitted")
    'fitted motor at 3 V (0.95 mN·m stall / 54431 rpm no-load)'
    """
    line = motor.torque_line(voltage_v)
    return (
        f"{motor_name} motor at {voltage_v:g} V ({line.stall_torque_mNm:.3g} mN·m stall / "
        f"{line.no_load_rpm:.0f} rpm no-load)"
    )


def bollard_report(
    propeller: Propeller,
    motor: DCMotor,
    voltage_v: float,
    *,
    motor_name: str = "nominal",
    rho_kg_m3: float = RHO_WATER_KG_M3,
    reynolds_correction: bool = False,
    out_dir: Path | None = None,
) -> BSeriesReport:
    """The torque-matched bollard (J = 0) point, its electrics and, with ``out_dir``, two figures.

    The figures are the open-water curves (``bseries_open_water.png``) and the
    torque-matched thrust against advance speed at three duties
    (``bseries_thrust_vs_advance.png``).
    """
    op = bollard(propeller, motor, voltage_v, rho_kg_m3=rho_kg_m3, reynolds_correction=reynolds_correction)
    blades, pitch_ratio, area_ratio = propeller.blades, propeller.pitch_ratio, propeller.area_ratio
    name = f"B{blades}-{round(area_ratio * 100)}"
    files: list[Path] = []
    if out_dir is not None:
        from trackkit.report import propeller as figures  # matplotlib: only when a figure is drawn

        title = f"{name}, P/D {pitch_ratio:g}, D = {propeller.diameter_mm:g} mm"
        j = np.linspace(0.0, 1.2 * pitch_ratio + 0.2, 200)
        files.append(
            figures.open_water_figure(
                out_dir / "bseries_open_water.png",
                open_water(j, blades=blades, pitch_ratio=pitch_ratio, area_ratio=area_ratio),
                title=f"Open water, {title}",
            )
        )
        curves = advance_curves(propeller, motor, voltage_v, ADVANCE_SPEEDS_M_S, rho_kg_m3=rho_kg_m3)
        files.append(
            figures.advance_figure(
                out_dir / "bseries_thrust_vs_advance.png",
                ADVANCE_SPEEDS_M_S,
                {label: c["thrust_gf"] for label, c in curves.items()},
                title=f"Torque-matched thrust, {title}, {motor_name} motor, duty × {voltage_v:g} V",
            )
        )
    assert op.point is not None  # bollard() always keeps the propeller's point
    result = with_electrics(op.point.to_dict(), motor, voltage_v)
    text = "\n".join(
        [
            f"{name} P/D {pitch_ratio:g}, D = {propeller.diameter_mm:g} mm",
            f"at J = 0 on the {describe_motor(motor, voltage_v, motor_name)}",
            text_table([{"quantity": k, "value": v} for k, v in result.items()]),
        ]
    )
    return BSeriesReport(result, text, list(op.warnings), files)


def sweep_table(
    rows: Sequence[dict[str, Any]], diameters_mm: Sequence[float] | np.ndarray
) -> list[dict[str, Any]]:
    """The console table of a sweep: one row per diameter, ``Z<blades>_thrust_gf``, ``_rpm``, ... (rounded).

    Examples
    --------
    >>> rows = [{"diameter_mm": 20.0, "blades": 2, "thrust_gf": 76.71, "rpm": 20123.4,
    ...          "current_a": 1.843, "thrust_gf_per_w": 11.256}]
    >>> sweep_table(rows, [20.0])
    [{'diameter_mm': 20.0, 'Z2_thrust_gf': 76.7, 'Z2_rpm': 20123, 'Z2_current_a': 1.84, 'Z2_gf_per_w': 11.26}]
    """
    table = []
    for d in diameters_mm:
        row: dict[str, Any] = {"diameter_mm": float(d)}
        for r in rows:
            if r["diameter_mm"] == float(d):
                row[f"Z{r['blades']}_thrust_gf"] = round(r["thrust_gf"], 1)
                row[f"Z{r['blades']}_rpm"] = round(r["rpm"])
                row[f"Z{r['blades']}_current_a"] = round(r["current_a"], 2)
                row[f"Z{r['blades']}_gf_per_w"] = round(r["thrust_gf_per_w"], 2)
        table.append(row)
    return table


def sweep_report(
    diameters_mm: Sequence[float] | np.ndarray,
    *,
    motor: DCMotor,
    voltage_v: float,
    blades: tuple[int, ...] = (2, 3),
    pitch_ratio: float = 0.6,
    area_ratio: float = 0.40,
    motor_name: str = "nominal",
    rho_kg_m3: float = RHO_WATER_KG_M3,
    reynolds_correction: bool = False,
    out_dir: Path | None = None,
) -> BSeriesReport:
    """Torque-matched bollard thrust, rpm and electrics against diameter, per blade count.

    With ``out_dir``: the torque-match and thrust-vs-diameter figures
    (:func:`trackkit.report.propeller.model_figures`) and the electrics
    against diameter (``bseries_electrics_vs_diameter.png``).

    Examples
    --------
    >>> from trackkit.config import load_robot
    >>> from trackkit.motor import choose_motor
    >>> motor = choose_motor(load_robot().motor, "nominal")
    >>> report = sweep_report([15.0, 20.0], motor=motor, voltage_v=3.7)
    >>> [(r["blades"], r["diameter_mm"]) for r in report.document["rows"]]
    [(2, 15.0), (3, 15.0), (2, 20.0), (3, 20.0)]
    """
    diameters = np.asarray(diameters_mm, dtype=float)
    rows = electric_sweep(
        diameters,
        motor=motor,
        voltage_v=voltage_v,
        blades=blades,
        pitch_ratio=pitch_ratio,
        area_ratio=area_ratio,
        rho_kg_m3=rho_kg_m3,
        reynolds_correction=reynolds_correction,
    )
    warnings = []
    reynolds = reynolds_warning(min(r["reynolds"] for r in rows))
    if reynolds:
        warnings.append(f"{reynolds} (lowest in the sweep)")
    warnings += [w for w in (geometry_warning(z, pitch_ratio, area_ratio) for z in blades) if w]
    described = describe_motor(motor, voltage_v, motor_name)
    files: list[Path] = []
    if out_dir is not None:
        from trackkit.report import propeller as figures  # matplotlib: only when a figure is drawn

        files = figures.model_figures(
            out_dir,
            motor=motor.torque_line(voltage_v),
            diameters_mm=diameters,
            blades=blades,
            pitch_ratio=pitch_ratio,
            area_ratio=area_ratio,
            rho_kg_m3=rho_kg_m3,
        )
        files.append(
            figures.electrics_figure(
                out_dir / "bseries_electrics_vs_diameter.png",
                rows,
                title=f"Model current and gf/W, {described}",
            )
        )
    text = (
        f"Torque-matched bollard thrust, P/D {pitch_ratio:g}, AE/A0 {area_ratio:g}, {described}\n"
        + text_table(sweep_table(rows, diameters))
    )
    return BSeriesReport({"rows": rows}, text, warnings, files)


__all__ = [
    "ADVANCE_SPEEDS_M_S",
    "BSeriesReport",
    "bollard_report",
    "describe_motor",
    "sweep_report",
    "sweep_table",
]
