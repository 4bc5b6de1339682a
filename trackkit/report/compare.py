"""Overlay figures and tables of a sim-vs-experiment comparison (matplotlib, Agg)."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from trackkit.analysis.compare import Comparison, Side, align, compare
from trackkit.atomic import atomic_path, write_json, write_text
from trackkit.bundled import bundled_path
from trackkit.config import load_protocol, load_robot
from trackkit.fitting import DEFAULT_PARAMS, fit_trials, param_key, write_fit
from trackkit.report.section import DemoSection
from trackkit.report.tables import format_value, markdown_table, text_table


def metric_rows(result: Comparison | dict[str, Any]) -> list[dict[str, Any]]:
    """One row per metric: ``metric``, ``a``, ``b``, ``diff``, ``pct``.

    Examples
    --------
    >>> metric_rows({"metrics": {"h": {"a": 1.0, "b": 1.5, "diff": 0.5, "pct": 50.0}}})
    [{'metric': 'h', 'a': 1.0, 'b': 1.5, 'diff': 0.5, 'pct': 50.0}]
    """
    data = result.to_dict() if isinstance(result, Comparison) else result
    return [{"metric": k, **v} for k, v in data["metrics"].items()]


def rmse_rows(result: Comparison | dict[str, Any]) -> list[dict[str, Any]]:
    """One row per trajectory RMSE: ``series``, ``rmse``, ``samples``."""
    data = result.to_dict() if isinstance(result, Comparison) else result
    rmse = data["rmse"]
    return [
        {"series": k, "rmse": rmse[k], "samples": rmse["samples"][k]}
        for k in ("z_of_x_mm", "pitch_deg", "speed_m_s")
    ]


def summary_text(result: Comparison, *, markdown: bool = False) -> str:
    """The comparison as text: alignment, metrics side by side, RMSE."""
    table = markdown_table if markdown else text_table
    al = result.alignment
    head = (
        f"A = {result.a.label}, B = {result.b.label}; aligned on {al['event']} ({al['method']}; "
        f"chosen from {al['chosen_from']}): t_A = {al['t_a_s']:.4f} s, t_B = {al['t_b_s']:.4f} s, "
        f"offset {al['offset_s']:+.4f} s"
    )
    for key, sync in al.get("clock_sync", {}).items():
        head += (
            f"; {key.upper()}'s log synced to its video by {sync['telemetry_offset_s']:+.4f} s "
            f"(pitch correlation {sync['correlation']:.3f})"
        )
    parts = [head, ""]
    rows = metric_rows(result)
    if rows:
        parts += [table(rows, ["metric", "a", "b", "diff", "pct"]), ""]
    parts.append(table(rmse_rows(result)))
    return "\n".join(parts)


def _series(side: Side, names: tuple[str, ...]):
    for trial in side.trials:
        for name in names:
            if name in trial.data.columns:
                return trial.t_s, trial.column(name)
    return None, None


def overlay_figures(result: Comparison, out_dir: str | Path, *, prefix: str = "compare") -> list[Path]:
    """Write the overlay figures: z(x), pitch(t), speed(t) of A and aligned B.

    Positions are relative to each side's x at the aligned event; times to the event.
    Returns the written PNG paths (a figure is skipped when neither side has its data).
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out = Path(out_dir)
    t_event = result.alignment["t_a_s"]
    sides = [
        (result.a, "A: " + result.a.label, "C0", "-"),
        (result.b_aligned, "B: " + result.b.label, "C3", "--"),
    ]
    written: list[Path] = []

    def save(fig, name: str) -> None:
        path = out / f"{prefix}_{name}.png"
        with atomic_path(path) as tmp:
            fig.savefig(tmp, format="png", dpi=90)
        plt.close(fig)
        written.append(path)

    t_lo = max(min(tr.t_s[0] for tr in s.trials) for s, *_ in sides) - 0.15  # the common time, + a margin
    t_hi = min(max(tr.t_s[-1] for tr in s.trials) for s, *_ in sides) + 0.15
    if all(s.track is not None and {"x_mm", "z_mm"} <= set(s.track.data.columns) for s, *_ in sides):
        fig, ax = plt.subplots(figsize=(6.4, 3.6))
        for side, label, color, style in sides:
            tr = side.track
            assert tr is not None  # checked above
            x = tr.column("x_mm")
            ok = np.isfinite(x)
            x0 = float(np.interp(t_event, tr.t_s[ok], x[ok]))
            win = (tr.t_s >= t_lo) & (tr.t_s <= t_hi)
            ax.plot((x - x0)[win], tr.column("z_mm")[win], style, color=color, label=label, lw=1.4)
        ax.axhline(0.0, color="0.5", lw=0.8, label="still-water surface")
        ax.set_xlabel("x from the aligned event (mm)")
        ax.set_ylabel("z (mm)")
        ax.set_aspect("equal", adjustable="datalim")
        ax.legend(fontsize=7)
        ax.set_title("Trajectory z(x)")
        fig.tight_layout()
        save(fig, "trajectory")
    for name, cols, ylabel in (
        ("pitch", ("pitch_deg", "pitch_est_deg"), "pitch (deg, nose-up +)"),
        ("speed", ("speed_m_s",), "speed (m/s)"),
    ):
        curves = [(_series(s, cols), label, color, style) for s, label, color, style in sides]
        if not any(c[0][0] is not None for c in curves):
            continue
        fig, ax = plt.subplots(figsize=(6.4, 3.0))
        for (t, y), label, color, style in curves:
            if t is not None:
                win = (t >= t_lo) & (t <= t_hi)
                ax.plot(t[win] - t_event, y[win], style, color=color, label=label, lw=1.4)
        ax.axvline(0.0, color="0.5", lw=0.8)
        ax.set_xlabel(f"time from {result.alignment['event']} (s)")
        ax.set_ylabel(ylabel)
        ax.legend(fontsize=7)
        fig.tight_layout()
        save(fig, name)
    return written


def write_comparison(result: Comparison, out_dir: str | Path) -> list[Path]:
    """Write ``compare.json``, ``compare.md`` and the overlay figures into ``out_dir``."""
    out = Path(out_dir)
    files = [write_json(out / "compare.json", result.to_dict())]
    figures = overlay_figures(result, out)
    md = summary_text(result, markdown=True) + "\n\n" + "\n".join(f"![{p.stem}]({p.name})" for p in figures)
    files.append(write_text(out / "compare.md", md + "\n"))
    return files + figures


def fit_figures(result: Any, out_dir: str | Path, *, prefix: str = "fit") -> list[Path]:
    """Overlay each measured trial with its simulation before and after the fit (z(x) and pitch(t)).

    ``result`` is a :class:`trackkit.fitting.FitResult`; each simulation is aligned
    onto its trial by the event the fit used.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt


    out = Path(out_dir)
    written: list[Path] = []
    runs = zip(result.trials, result.sims_before, result.sims_after, result.alignments, strict=True)
    for i, (meas, before, after, used) in enumerate(runs):
        t_event = used["t_a_s"]
        fig, (ax_z, ax_p) = plt.subplots(1, 2, figsize=(10, 3.6))
        curves = [(meas, f"measured: {meas.label}", "k", "-")]
        for sim, label, color, style in (
            (before, "simulated, start values", "C0", ":"),
            (after, "simulated, fitted", "C3", "--"),
        ):
            offset = align(meas, sim, event=used["event"])["offset_s"]
            curves.append((sim.shifted(offset), label, color, style))
        t_lo = min(tr.t_s[0] for tr in meas.trials) - 0.15  # draw the simulations where measured, + a margin
        t_hi = max(tr.t_s[-1] for tr in meas.trials) + 0.15
        for side, label, color, style in curves:
            tr = side.track
            if tr is not None and {"x_mm", "z_mm"} <= set(tr.data.columns):
                x = tr.column("x_mm")
                ok = np.isfinite(x)
                x0 = np.interp(t_event, tr.t_s[ok], x[ok])
                win = (tr.t_s >= t_lo) & (tr.t_s <= t_hi)
                ax_z.plot((x - x0)[win], tr.column("z_mm")[win], style, color=color, label=label, lw=1.3)
            t, y = _series(side, ("pitch_deg", "pitch_est_deg"))
            if t is not None:
                win = (t >= t_lo) & (t <= t_hi)
                ax_p.plot(t[win] - t_event, y[win], style, color=color, label=label, lw=1.3)
        ax_z.axhline(0.0, color="0.6", lw=0.8)
        ax_z.set_xlabel("x from the aligned event (mm)")
        ax_z.set_ylabel("z (mm)")
        ax_z.set_title("Trajectory z(x)")
        ax_p.set_xlabel(f"time from {used['event']} (s)")
        ax_p.set_ylabel("pitch (deg)")
        ax_p.legend(fontsize=7)
        fig.tight_layout()
        path = out / f"{prefix}_{i}.png"
        with atomic_path(path) as tmp:
            fig.savefig(tmp, format="png", dpi=90)
        plt.close(fig)
        written.append(path)
    return written


def demo_section(out_dir: Path, *, robot_path: Path | None = None, quiet: bool = True):
    """The demo's compare + fit section on the bundled (synthetic) "measured" leap.

    Simulates the leap protocol with the robot config, compares the measured leap
    with it (metrics, RMSE, overlays), then fits the three hydrodynamic scale
    factors and writes the fitted robot config.
    """
    import sim2d

    data_dir = bundled_path("datasets", "measured_leap")
    out = Path(out_dir) / "compare_fit"
    robot = load_robot(robot_path)
    run = sim2d.simulate(load_protocol("leap"), robot, seed=0)
    sim2d.write_outputs(run, out / "sim_leap")
    result = compare(data_dir, out / "sim_leap", robot=robot)
    files = write_comparison(result, out)
    fit = fit_trials([data_dir], DEFAULT_PARAMS, robot_path=robot_path, seed=0)
    files += write_fit(fit, out)
    files += fit_figures(fit, out)
    truth = json.loads((data_dir / "truth.json").read_text(encoding="utf-8"))["overrides"]
    fit_rows = []
    for i, name in enumerate(fit.names):
        true = truth.get(param_key(name))
        fit_rows.append(
            {
                "parameter": name,
                "start": float(fit.initial[i]),
                "fitted": float(fit.values[i]),
                "95% CI": f"[{fit.ci_low[i]:.4g}, {fit.ci_high[i]:.4g}]",
                "generated with": true,
                "error %": None if true is None else 100 * (fit.values[i] - true) / true,
            }
        )
    rel = lambda p: p.relative_to(Path(out_dir)).as_posix()  # noqa: E731
    before, after = fit.residual_before, fit.residual_after
    channel_rows = [
        {"channel": k, "RMS before": before["channels"][k], "RMS after": v}
        for k, v in after["channels"].items()
    ]
    md = "\n\n".join(
        [
            '**The "measured" leap is synthetic**: `datasets/make_measured_leap.py` simulated the leap with '
            "known hydrodynamic factors (the *generated with* column), resampled it to 250 fps and added "
            "tracking noise; it is not a recording of the robot.",
            "### Measured vs simulated (default robot)",
            summary_text(result, markdown=True),
            " ".join(
                f"![{p.stem}]({rel(p)})" for p in files if p.suffix == ".png" and p.stem.startswith("compare")
            ),
            "### Fit of the hydrodynamic scale factors",
            markdown_table(fit_rows),
            f"RMS residual {before['rms']:.3g} → {after['rms']:.3g} (1 mm ≙ 1°; {fit.samples} residuals, "
            f"{fit.sim_runs} simulations). Fitted robot config: `{rel(fit.robot_path)}`.",
            markdown_table(channel_rows),
            " ".join(
                f"![{p.stem}]({rel(p)})" for p in files if p.suffix == ".png" and p.stem.startswith("fit")
            ),
            "The same from the command line:",
            "```\n"
            "trackkit sim leap --out sim_leap\n"
            "trackkit compare datasets/measured_leap sim_leap --out compare\n"
            "trackkit fit datasets/measured_leap --out fit\n"
            "trackkit sim leap --robot fit/robot_fitted.toml --out sim_fitted\n"
            "```",
        ]
    )
    console = (
        summary_text(result)
        + "\n\nFit:\n"
        + text_table(fit_rows)
        + f"\nRMS residual {before['rms']:.3g} -> {after['rms']:.3g}"
    )
    height_pct = result.metrics.get("leap_height_bl", {}).get("pct")
    fitted = ", ".join(
        f"{r['parameter']} {r['fitted']:.3g} (truth {r['generated with']:.3g})" for r in fit_rows
    )
    summary = {
        "headline": f"leap height {format_value(height_pct, 2)} % sim vs measured; "
        f"fit: {fitted}; RMS {before['rms']:.3g} → {after['rms']:.3g}",
        "compare": {
            "metrics": result.metrics,
            "rmse": {k: result.rmse[k] for k in ("z_of_x_mm", "pitch_deg", "speed_m_s")},
            "offset_s": result.alignment["offset_s"],
        },
        "fit": {r["parameter"]: {"fitted": r["fitted"], "truth": r["generated with"]} for r in fit_rows},
        "rms_before": before["rms"],
        "rms_after": after["rms"],
    }
    return DemoSection("Measured vs simulated leap, and the fit", md, console, summary, files)
