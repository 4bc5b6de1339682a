"""Dynamometer reports: per-run traces, measured vs model thrust, Markdown; and the demo section.

:func:`write_session_report` writes, into one folder,

* ``dyno_report.md`` — the run table (thrust mean ± sd over pulses, current,
  power, thrust per ampere and per watt; beside them the electrical model's
  thrust, measured/model ratio, current, gf/A and gf/W at the run's voltage,
  and the paper's nominal-line thrust), the calibration (residuals, flagged
  masses), data and model warnings;
* ``dyno_results.json`` — the ``trackkit dyno --json`` result;
* ``dyno_trace_<log>.png`` per run — thrust (baseline-subtracted per pulse) and
  current against time, the relay pulses, rest windows and settled windows
  shaded, rejected HX711 glitches ticked;
* ``dyno_trace_<log>.csv`` per run — the drift-corrected trial
  (:func:`trackkit.dyno.thrust_trace`: ``t_s, thrust_gf, current_a, voltage_v,
  power_w, relay, flag``) with its metadata sidecar;
* ``dyno_thrust_vs_diameter.png`` — the measured runs (mean ± sd) over the
  model's torque-matched curves for Z = 2 and 3, with the paper's points;
* ``dyno_electrics_vs_diameter.png`` — the measured current and gf/W per run
  over the model's curves (fitted motor at the session's mean voltage).

:func:`write_thrust_stand_report` does the same for an RCbenchmark export.
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.figure import Figure

from trackkit.atomic import write_json, write_text
from trackkit.bundled import bundled_path
from trackkit.config import load_robot
from trackkit.dyno import RunResult, SessionResult, analyse_session, thrust_trace
from trackkit.io.dyno import tare_text
from trackkit.motor import DCMotor
from trackkit.motor import sweep as electric_sweep
from trackkit.propeller import bollard_sweep
from trackkit.report.propeller import (
    PAPER_MEASURED_GF,
    electrics_figure,
    model_figures,
    save_figure,
    thrust_diameter_figure,
)
from trackkit.report.section import DemoSection
from trackkit.report.tables import markdown_table, text_table
from trackkit.trial import write_trial

RUN_COLUMNS = (
    "file",
    "blades",
    "diameter_mm",
    "pulses",
    "thrust_gf",
    "thrust_gf_sd",
    "current_a",
    "power_w",
    "thrust_gf_per_a",
    "thrust_gf_per_w",
    "model_thrust_gf",
    "measured_over_model",
    "model_current_a",
    "model_thrust_gf_per_a",
    "model_thrust_gf_per_w",
    "model_nominal_thrust_gf",
)


def run_rows(result: SessionResult) -> list[dict[str, Any]]:
    """The run table: the JSON keys plus per-A, per-W and measured/model."""
    rows = []
    for run in result.runs:
        d = run.to_dict()
        d["measured_over_model"] = d["thrust_gf"] / d["model_thrust_gf"] if d["model_thrust_gf"] else None
        rows.append({k: d[k] for k in RUN_COLUMNS})
    return rows


def trace_figure(run: RunResult, path: Path) -> Path:
    """Thrust and current vs time with pulses, rest and settled windows shaded."""
    a = run.analysis
    t = a.trial.t_s
    load = a.load_gf
    fig = Figure(figsize=(9.0, 5.0))
    ax_t, ax_i = fig.subplots(2, 1, sharex=True)
    # The load relative to the first zero, so the drift stays visible (dashed: the interpolated zero).
    ref = next((p.before.value for p in a.pulses if p.before), float(np.nanmedian(load)))
    step = max(1, len(t) // 20000)
    ax_t.plot(t[::step], load[::step] - ref, color="0.2", lw=0.6, label="load − first zero")
    ax_i.plot(t[::step], a.trial.column("current_a")[::step], color="tab:orange", lw=0.6)
    for k, p in enumerate(a.pulses):
        for ax in (ax_t, ax_i):
            ax.axvspan(
                p.t_on_s, p.t_off_s, color="gold", alpha=0.18, lw=0, label="relay on" if k == 0 else None
            )
            ax.axvspan(
                p.settled.t0_s,
                p.settled.t1_s,
                color="tab:green",
                alpha=0.25,
                lw=0,
                label="settled window" if k == 0 else None,
            )
            for w in (p.before, p.after):
                if w is not None:
                    first = k == 0 and w is p.before
                    ax.axvspan(
                        w.t0_s,
                        w.t1_s,
                        color="tab:blue",
                        alpha=0.12,
                        lw=0,
                        label="rest window" if first else None,
                    )
        ends = [w for w in (p.before, p.after) if w is not None]
        if len(ends) == 2:
            ax_t.plot([ends[0].t0_s, ends[1].t1_s], [ends[0].value - ref, ends[1].value - ref], "b--", lw=0.8)
        ax_t.plot([p.settled.t0_s, p.settled.t1_s], [p.thrust_gf + _baseline_mid(p) - ref] * 2, "g-", lw=2)
    bad = np.isnan(load)
    if bad.any():
        ymin = np.nanmin(load - ref)
        ax_t.plot(t[bad], np.full(bad.sum(), ymin), "r|", ms=6, label=f"rejected glitches ({int(bad.sum())})")
    spec = run.spec
    ax_t.set_title(
        f"{spec.file}: Z = {spec.blades}, D = {spec.diameter_mm:g} mm — "
        f"{len(a.pulses)} pulses from the {a.pulse_source}",
        fontsize=10,
    )
    top = np.nanmax(load - ref) if np.isfinite(load).any() else 1.0
    ax_t.set_ylim(top=1.45 * top)
    ax_t.set_ylabel("load (gf)")
    ax_i.set_ylabel("current (A)")
    ax_i.set_xlabel("time (s)")
    ax_t.legend(fontsize=7, loc="upper right", ncol=2)
    for ax in (ax_t, ax_i):
        ax.grid(alpha=0.3)
    fig.tight_layout()
    return save_figure(fig, path)


def _baseline_mid(p) -> float:
    ends = [w for w in (p.before, p.after) if w is not None]
    return float(np.mean([w.value for w in ends]))


def measured_model_figure(result: SessionResult, path: Path, *, motor: Any) -> Path:
    """Measured thrust (mean ± sd over pulses) vs diameter over the model curves and the paper's points.

    The curves are the robot's fitted motor (:class:`trackkit.motor.DCMotor`,
    from ``motor``, the robot's ``[motor]``) at the session's mean run voltage.
    """
    geometry = {(r.spec.pitch_ratio, r.spec.area_ratio) for r in result.runs}
    pd_, ae = sorted(geometry)[0]
    d = np.linspace(10.0, 30.0, 81)
    blades = sorted({r.spec.blades for r in result.runs} | {2, 3})
    volts = float(np.mean([r.model.voltage_v for r in result.runs]))
    line = DCMotor.from_config(motor).torque_line(volts)
    sweeps = {
        z: bollard_sweep(d, blades=z, pitch_ratio=pd_, area_ratio=ae, motor=line)
        for z in blades
        if z in (2, 3)
    }
    measured = [
        {
            "blades": r.spec.blades,
            "diameter_mm": r.spec.diameter_mm,
            "thrust_gf": row["thrust_gf"],
            "thrust_gf_sd": row["thrust_gf_sd"],
            "label": "this session",
        }
        for r, row in zip(result.runs, run_rows(result), strict=True)
    ]
    if (pd_, ae) == (0.6, 0.40):
        measured += [
            {"blades": z, "diameter_mm": dm, "thrust_gf": gf, "label": "paper"}
            for (z, dm), gf in PAPER_MEASURED_GF.items()
        ]
    title = f"Measured vs model bollard thrust (P/D {pd_:g}, AE/A0 {ae:g}; fitted motor at {volts:.2f} V)"
    if len(geometry) > 1:
        title += f"; model curves for the first of {len(geometry)} geometries"
    return thrust_diameter_figure(path, sweeps, measured=measured, title=title)


def measured_electrics_figure(result: SessionResult, path: Path, *, motor: Any) -> Path:
    """Measured current and gf/W per run over the fitted motor's curves at the session's mean voltage."""
    geometry = sorted({(r.spec.pitch_ratio, r.spec.area_ratio) for r in result.runs})
    pd_, ae = geometry[0]
    volts = float(np.mean([r.model.voltage_v for r in result.runs]))
    rows = electric_sweep(
        np.linspace(10.0, 30.0, 81),
        motor=DCMotor.from_config(motor),
        voltage_v=volts,
        pitch_ratio=pd_,
        area_ratio=ae,
    )
    measured = [
        {k: d[k] for k in ("blades", "diameter_mm", "current_a", "thrust_gf_per_w")}
        | {"label": "this session"}
        for d in (r.to_dict() for r in result.runs)
    ]
    title = f"Measured vs model current and gf/W (P/D {pd_:g}, AE/A0 {ae:g}; fitted motor at {volts:.2f} V)"
    return electrics_figure(path, rows, measured=measured, title=title)


def session_markdown(result: SessionResult, figures: list[Path]) -> str:
    """The report text (figures linked by file name)."""
    s = result.session
    lines = [f"# Dynamometer report: {s.name or Path(s.source).stem}", ""]
    if s.description:
        lines += [s.description, ""]
    lines += [
        f"Session `{s.source}`" + (f", protocol `{s.protocol}`" if s.protocol else "") + ".",
        "Thrust: robust mean over the settled part of each pulse after subtracting a zero interpolated "
        "between the rest windows before and after it; run values are mean ± sd over pulses. Model: "
        "Wageningen B-series torque match at J = 0 on the robot's fitted DC motor (trackkit.motor: "
        "Kt = Ke, R, I0) at each run's measured voltage; `model_nominal_thrust_gf` on the paper's "
        "nominal 1.8 mN·m / 45 krpm line (Rn(0.75R) ~ 1e4–1e5, far below the regression's basis: "
        "an extrapolation).",
        "",
        markdown_table(run_rows(result)),
        "",
        "## Calibration",
        "",
    ]
    cal = result.calibration
    if cal.points:
        lines.append(
            f"Fitted {cal.counts_per_gram:.4g} counts/g on the trusted points (rms residual "
            f"{cal.rms_residual_g:.3g} g); all points: {cal.counts_per_gram_all:.4g} counts/g."
        )
        lines += [
            "",
            markdown_table(
                [
                    {
                        "mass_g": f"{p.mass_g:g}",
                        "raw_counts": f"{p.raw_counts:.0f}",
                        "readings": p.n_readings,
                        "residual_g": p.residual_g,
                        "flagged": p.flagged,
                        "why": p.reason,
                    }
                    for p in cal.points
                ]
            ),
        ]
    else:
        lines.append(f"Given: {cal.counts_per_gram:.6g} counts/g.")
    fit = result.motor_fit
    if fit is not None:
        lines += [
            "",
            "## Motor constants fitted to this session",
            "",
            f"Kt = Ke = {fit.kt_nm_per_a * 1e3:.4g} mN·m/A and I0 = {fit.no_load_current_a:.4g} A "
            f"(line I = I0 + Q/Kt over {', '.join(f'`{n}`' for n in fit.runs_kt)}, Q from each run's thrust "
            f"by the B-series at J = 0); R = {fit.resistance_ohm:.4g} Ω (V − Ke ω = I R over "
            f"{', '.join(f'`{n}`' for n in fit.runs_r)}). The model columns use the robot's "
            "`[motor]` constants.",
        ]
    warnings = [f"- `{r.spec.file}`: {w}" for r in result.runs for w in r.warnings]
    warnings += [f"- motor fit: {w}" for w in result.motor_fit_warnings]
    warnings += [f"- `{r.spec.file}`: model: {w}" for r in result.runs for w in r.model_warnings]
    rejected = [f"`{r.spec.file}` {r.analysis.rejected}" for r in result.runs]
    lines += ["", "## Data quality", "", "Rejected HX711 samples: " + ", ".join(rejected) + "."]
    lines += ["", *(warnings or ["No warnings."]), "", "## Figures", ""]
    lines += [f"![{p.stem}]({p.name})" for p in figures]
    return "\n".join(lines) + "\n"


def write_session_report(result: SessionResult, out_dir: str | Path, *, robot: Any = None) -> list[Path]:
    """Write the Markdown report, the JSON result and the figures; return the files written."""
    out = Path(out_dir)
    robot = robot if robot is not None else load_robot()
    figures = [
        measured_model_figure(result, out / "dyno_thrust_vs_diameter.png", motor=robot.motor),
        measured_electrics_figure(result, out / "dyno_electrics_vs_diameter.png", motor=robot.motor),
    ]
    traces = []
    for run in result.runs:
        stem = Path(run.spec.file).stem
        figures.append(trace_figure(run, out / f"dyno_trace_{stem}.png"))
        traces.append(write_trial(thrust_trace(run.analysis), out / f"dyno_trace_{stem}.csv"))
    md = write_text(out / "dyno_report.md", session_markdown(result, figures))
    js = write_json(out / "dyno_results.json", result.to_dict())
    return [md, js, *figures, *traces]


def write_thrust_stand_report(summary: dict[str, Any], out_dir: str | Path) -> list[Path]:
    """Figure (thrust, current and gf/W vs ESC signal per sweep) and Markdown for an RCbenchmark export."""
    out = Path(out_dir)
    stem = Path(summary["file"]).stem
    fig = Figure(figsize=(7.5, 5.0))
    ax_t, ax_e = fig.subplots(2, 1, sharex=True)
    steps = summary["steps"]
    for sweep in sorted({s["sweep"] for s in steps}):
        rows = [s for s in steps if s["sweep"] == sweep]
        esc = [s["esc_us"] for s in rows]
        ax_t.plot(esc, [s["thrust_gf"] for s in rows], "o-", ms=3, label=f"thrust, sweep {sweep}")
        ax_e.plot(esc, [s["current_a"] for s in rows], "s-", ms=3, label=f"current, sweep {sweep}")
    ax_t.set_ylabel("thrust (gf)")
    ax_e.set_ylabel("current (A)")
    ax_e.set_xlabel("ESC signal (µs)")
    ax_t.set_title(f"{stem} (RCbenchmark export)", fontsize=10)
    for ax in (ax_t, ax_e):
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    fig.tight_layout()
    figure = save_figure(fig, out / f"thrust_stand_{stem}.png")
    head = {k: v for k, v in summary.items() if k != "steps"}
    if "tare" in head:
        head["tare"] = tare_text(head["tare"])
    md = "\n".join(
        [
            f"# Thrust-stand export: {stem}",
            "",
            markdown_table([{"field": k, "value": v} for k, v in head.items()]),
            "",
            markdown_table(steps),
            "",
            f"![{figure.stem}]({figure.name})",
            "",
        ]
    )
    return [write_text(out / f"thrust_stand_{stem}.md", md), figure]


def demo_section(out_dir: Path, *, robot_path: Path | None = None, quiet: bool = True):
    """The demo's dynamometer part: the bundled session's report and the model figures."""
    start = time.perf_counter()
    robot = load_robot(robot_path)
    folder = Path(out_dir) / "dyno"
    result = analyse_session(bundled_path("datasets", "dyno", "session.toml"), robot=robot)
    files = write_session_report(result, folder, robot=robot)
    files += model_figures(folder, motor=robot.motor, diameters_mm=np.arange(10.0, 30.01, 0.5))
    rows = run_rows(result)
    short = [
        {
            "run": r["file"],
            "thrust_gf": f"{r['thrust_gf']:.1f} ± {r['thrust_gf_sd']:.1f}",
            "current_a": round(r["current_a"], 2),
            "gf_per_w": round(r["thrust_gf_per_w"], 2),
            "model_gf": round(r["model_thrust_gf"], 1),
        }
        for r in rows
    ]
    best = max(rows, key=lambda r: r["thrust_gf"])
    flagged = [p.mass_g for p in result.calibration.flagged]
    rel = lambda p: p.relative_to(out_dir).as_posix()  # noqa: E731
    md = (
        "The bundled bollard session (`datasets/dyno/`, six printed propellers, synthetic with known truth) "
        f"through `trackkit dyno`: calibration {result.calibration.counts_per_gram:.2f} counts/g with "
        f"{len(flagged)} flagged mass(es) {flagged}; best run `{best['file']}` "
        f"{best['thrust_gf']:.1f} gf at {best['current_a']:.2f} A. Full report: "
        f"[{rel(files[0])}]({rel(files[0])}).\n\n"
        + markdown_table(short)
        + "\n\n"
        + "\n".join(f"![{p.stem}]({rel(p)})" for p in files if p.suffix == ".png" and "trace" not in p.stem)
    )
    console = text_table(short) + f"\n({time.perf_counter() - start:.1f} s, report in {folder})"
    summary = {
        "runs": [
            {k: r[k] for k in ("file", "thrust_gf", "thrust_gf_sd", "current_a", "model_thrust_gf")}
            for r in rows
        ],
        "counts_per_gram": result.calibration.counts_per_gram,
        "flagged_mass_g": flagged,
    }
    return DemoSection("Dynamometer and propeller model", md, console, summary, files)


__all__ = [
    "demo_section",
    "measured_electrics_figure",
    "measured_model_figure",
    "run_rows",
    "session_markdown",
    "trace_figure",
    "write_session_report",
    "write_thrust_stand_report",
]
