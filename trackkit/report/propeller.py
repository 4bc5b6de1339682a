"""Figures of the B-series propeller model: torque match, thrust vs diameter, open water, advance.

Drawing only: the numbers come from :mod:`trackkit.propeller`. Figures are
written atomically as PNG with matplotlib's object API (no pyplot state).

Examples
--------
>>> import tempfile, pathlib
>>> from trackkit.config import load_robot
>>> out = pathlib.Path(tempfile.mkdtemp())
>>> files = model_figures(out, motor=load_robot().motor, diameters_mm=np.arange(10, 31, 5.0))
>>> sorted(p.name for p in files)
['bseries_thrust_vs_diameter.png', 'bseries_torque_match.png']
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.figure import Figure

from trackkit.atomic import atomic_path
from trackkit.propeller import (
    RHO_WATER_KG_M3,
    MotorLike,
    bollard_sweep,
    motor_torque_mNm,
)

#: The paper's dynamometer results (gf), keyed by (blades, diameter_mm).
PAPER_MEASURED_GF: dict[tuple[int, float], float] = {
    (2, 15.0): 29.6,
    (3, 15.0): 26.1,
    (2, 20.0): 73.7,
    (3, 20.0): 78.9,
    (2, 30.0): 29.5,
    (3, 30.0): 51.3,
}

BLADE_COLORS = {2: "tab:blue", 3: "tab:red", 4: "tab:green", 5: "tab:purple"}


def save_figure(fig: Figure, path: Path) -> Path:
    """Write a figure as PNG, atomically."""
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png", dpi=110)
    return Path(path)


def torque_match_figure(
    path: Path,
    *,
    motor: MotorLike,
    diameters_mm: Sequence[float] | np.ndarray,
    blades: Sequence[int] = (2, 3),
    pitch_ratio: float = 0.6,
    area_ratio: float = 0.40,
    rho_kg_m3: float = RHO_WATER_KG_M3,
) -> Path:
    """The motor's torque–speed line against the torque parabolas Q = KQ ρ n² D⁵ (J = 0)."""
    fig = Figure(figsize=(6.4, 4.4))
    ax = fig.add_subplot()
    rpm = np.linspace(0.0, float(motor.no_load_rpm), 400)
    ax.plot(rpm / 1000, motor_torque_mNm(rpm, motor), color="k", lw=2, label="motor line")
    styles = {z: ls for z, ls in zip(blades, ("--", "-", ":", "-."), strict=False)}
    cmap = _colormap(len(diameters_mm))
    for z in blades:
        s = bollard_sweep(
            np.asarray(diameters_mm, dtype=float),
            blades=z,
            pitch_ratio=pitch_ratio,
            area_ratio=area_ratio,
            motor=motor,
            rho_kg_m3=rho_kg_m3,
        )
        for i, d_mm in enumerate(s["diameter_mm"]):
            q = s["kq"][i] * rho_kg_m3 * (rpm / 60) ** 2 * (d_mm / 1000) ** 5 * 1000
            keep = q <= 1.15 * motor.stall_torque_mNm
            label = f"D = {d_mm:g} mm" if z == blades[-1] else None
            ax.plot(rpm[keep] / 1000, q[keep], ls=styles[z], color=cmap[i], lw=1.2, label=label)
        ax.plot(s["rpm"] / 1000, s["torque_mNm"], "o", mfc="none", mec="k", ms=7)
    ax.set_xlabel("shaft speed (krpm)")
    ax.set_ylabel("torque (mN·m)")
    ax.set_ylim(0, 1.1 * motor.stall_torque_mNm)
    z_text = ", ".join(f"Z={z} {styles[z]}" for z in blades)
    ax.set_title(f"Torque match at J = 0 (P/D {pitch_ratio:g}, AE/A0 {area_ratio:g}; {z_text})", fontsize=9)
    ax.legend(fontsize=7, ncol=2)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    return save_figure(fig, path)


def thrust_diameter_figure(
    path: Path,
    sweeps: dict[int, dict[str, np.ndarray]],
    *,
    measured: Sequence[dict[str, Any]] = (),
    title: str = "Bollard thrust vs diameter",
) -> Path:
    """Model thrust-vs-diameter curves per blade count, with measured points as symbols.

    ``measured`` rows have ``blades``, ``diameter_mm``, ``thrust_gf``, optional
    ``thrust_gf_sd`` and ``label`` (e.g. ``"paper"``, ``"this session"``).
    """
    fig = Figure(figsize=(6.4, 4.4))
    ax = fig.add_subplot()
    for z, s in sorted(sweeps.items()):
        ax.plot(s["diameter_mm"], s["thrust_gf"], color=BLADE_COLORS.get(z, "k"), label=f"model Z={z}")
    for row in measured:
        label = str(row.get("label", "measured"))
        z = int(row["blades"])
        color = BLADE_COLORS.get(z, "k")
        reference = label == "paper"  # published points: open squares under the new ones
        ax.errorbar(
            row["diameter_mm"],
            row["thrust_gf"],
            yerr=row.get("thrust_gf_sd"),
            fmt="s" if reference else "o",
            ms=9 if reference else 5,
            mfc="none" if reference else color,
            mec=color,
            ecolor=color,
            capsize=3,
            zorder=2 if reference else 3,
            label=f"{label} Z={z}",
        )
    handles, labels = ax.get_legend_handles_labels()
    unique = dict(zip(labels, handles, strict=True))
    ax.legend(unique.values(), unique.keys(), fontsize=8)
    ax.set_xlabel("diameter D (mm)")
    ax.set_ylabel("bollard thrust (gf)")
    ax.set_title(title, fontsize=10)
    ax.set_ylim(bottom=0)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    return save_figure(fig, path)


def open_water_figure(path: Path, curves: dict[str, np.ndarray], *, title: str) -> Path:
    """KT, 10·KQ and η0 against J (from :func:`trackkit.propeller.open_water`)."""
    fig = Figure(figsize=(6.4, 4.2))
    ax = fig.add_subplot()
    j = curves["j"]
    ok = curves["kt"] > 0
    ax.plot(j, curves["kt"], label="KT")
    ax.plot(j, 10 * curves["kq"], label="10·KQ")
    ax.plot(j[ok], curves["eta0"][ok], label="η0")
    ax.axhline(0, color="k", lw=0.6)
    ax.set_xlabel("advance ratio J")
    ax.set_ylim(-0.05, max(1.0, float(np.nanmax(curves["kt"])) * 1.1))
    ax.set_title(title, fontsize=10)
    ax.legend()
    ax.grid(alpha=0.3)
    fig.tight_layout()
    return save_figure(fig, path)


def advance_figure(path: Path, va_m_s: np.ndarray, thrust_gf: dict[str, np.ndarray], *, title: str) -> Path:
    """Thrust at the torque-matched point vs advance speed, one curve per duty label."""
    fig = Figure(figsize=(6.4, 4.2))
    ax = fig.add_subplot()
    for label, values in thrust_gf.items():
        ax.plot(va_m_s, values, label=label)
    ax.axhline(0, color="k", lw=0.6)
    ax.set_xlabel("advance speed Va (m/s)")
    ax.set_ylabel("thrust (gf)")
    ax.set_title(title, fontsize=10)
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    return save_figure(fig, path)


def electrics_figure(
    path: Path,
    rows: Sequence[dict[str, Any]],
    *,
    measured: Sequence[dict[str, Any]] = (),
    title: str = "Model current and thrust per watt vs diameter",
) -> Path:
    """The model's current and gf/W against diameter per blade count, measured points as symbols.

    ``rows``: :func:`trackkit.motor.sweep` rows (``diameter_mm, blades,
    current_a, thrust_gf_per_w``); ``measured``: rows with ``blades,
    diameter_mm, current_a, thrust_gf_per_w`` and an optional ``label``.
    """
    fig = Figure(figsize=(6.4, 5.6))
    ax_i, ax_w = fig.subplots(2, 1, sharex=True)
    for z in sorted({int(r["blades"]) for r in rows}):
        mine = [r for r in rows if int(r["blades"]) == z]
        d = [r["diameter_mm"] for r in mine]
        color = BLADE_COLORS.get(z, "k")
        ax_i.plot(d, [r["current_a"] for r in mine], color=color, label=f"model Z={z}")
        ax_w.plot(d, [r["thrust_gf_per_w"] for r in mine], color=color, label=f"model Z={z}")
    for row in measured:
        color = BLADE_COLORS.get(int(row["blades"]), "k")
        label = f"{row.get('label', 'measured')} Z={int(row['blades'])}"
        ax_i.plot(row["diameter_mm"], row["current_a"], "o", color=color, label=label)
        ax_w.plot(row["diameter_mm"], row["thrust_gf_per_w"], "o", color=color, label=label)
    for ax, name in ((ax_i, "current (A)"), (ax_w, "thrust per power (gf/W)")):
        handles, labels = ax.get_legend_handles_labels()
        unique = dict(zip(labels, handles, strict=True))
        ax.legend(unique.values(), unique.keys(), fontsize=7)
        ax.set_ylabel(name)
        ax.set_ylim(bottom=0)
        ax.grid(alpha=0.3)
    ax_w.set_xlabel("diameter D (mm)")
    ax_i.set_title(title, fontsize=10)
    fig.tight_layout()
    return save_figure(fig, path)


def model_figures(
    out_dir: Path,
    *,
    motor: MotorLike,
    diameters_mm: np.ndarray,
    blades: Sequence[int] = (2, 3),
    pitch_ratio: float = 0.6,
    area_ratio: float = 0.40,
    rho_kg_m3: float = RHO_WATER_KG_M3,
    measured: Sequence[dict[str, Any]] | None = None,
) -> list[Path]:
    """The paper's two model figures: torque match and thrust vs diameter (with measured points).

    ``measured`` defaults to the paper's six dynamometer results when the
    geometry is the paper's (P/D 0.6, AE/A0 0.40).
    """
    d = np.asarray(diameters_mm, dtype=float)
    sweeps = {
        z: bollard_sweep(
            d, blades=z, pitch_ratio=pitch_ratio, area_ratio=area_ratio, motor=motor, rho_kg_m3=rho_kg_m3
        )
        for z in blades
    }
    if measured is None:
        paper_geometry = abs(pitch_ratio - 0.6) < 1e-9 and abs(area_ratio - 0.40) < 1e-9
        measured = (
            [
                {"blades": z, "diameter_mm": dm, "thrust_gf": gf, "label": "paper"}
                for (z, dm), gf in PAPER_MEASURED_GF.items()
                if z in blades
            ]
            if paper_geometry
            else []
        )
    # Parabolas at round diameters (the paper draws D = 10, 15, ..., 30 mm).
    round_d = d[np.isclose(np.mod(d, 5.0), 0.0) | np.isclose(np.mod(d, 5.0), 5.0)]
    parabola_d = round_d if 2 <= len(round_d) <= 8 else d[:: max(1, len(d) // 5)]
    return [
        torque_match_figure(
            Path(out_dir) / "bseries_torque_match.png",
            motor=motor,
            diameters_mm=parabola_d,
            blades=blades,
            pitch_ratio=pitch_ratio,
            area_ratio=area_ratio,
            rho_kg_m3=rho_kg_m3,
        ),
        thrust_diameter_figure(
            Path(out_dir) / "bseries_thrust_vs_diameter.png",
            sweeps,
            measured=measured,
            title=f"Torque-matched bollard thrust (P/D {pitch_ratio:g}, AE/A0 {area_ratio:g})",
        ),
    ]


def _colormap(n: int) -> list[Any]:
    from matplotlib import colormaps

    cmap = colormaps["viridis"]
    return [cmap(x) for x in np.linspace(0.05, 0.9, max(n, 1))]


__all__ = [
    "PAPER_MEASURED_GF",
    "advance_figure",
    "electrics_figure",
    "model_figures",
    "open_water_figure",
    "save_figure",
    "thrust_diameter_figure",
    "torque_match_figure",
]
