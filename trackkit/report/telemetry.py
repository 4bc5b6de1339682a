"""Figures and Markdown for the telemetry analyses (sine, taps, step, replay), and the demo section.

Drawing only: the numbers come from :mod:`trackkit.analysis.sine`,
:mod:`~trackkit.analysis.taps`, :mod:`~trackkit.analysis.step` and
:mod:`~trackkit.analysis.replay`. Figures are PNG, written atomically, with
matplotlib's object API (no pyplot state).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.figure import Figure
from matplotlib.projections.polar import PolarAxes

from trackkit.analysis.replay import replay
from trackkit.analysis.step import step_metrics
from trackkit.analysis.taps import tap_metrics
from trackkit.atomic import atomic_path, write_json, write_text
from trackkit.bundled import bundled_path
from trackkit.config import load_protocol, load_robot
from trackkit.io.telemetry import read_telemetry
from trackkit.report.section import DemoSection
from trackkit.report.tables import markdown_table, text_table
from trackkit.results import Result, with_definitions
from trackkit.trial import Trial

TAP_COLOR = "#ff69b4"
BUNDLED_DIR = bundled_path("datasets", "telemetry")


def save_figure(fig: Figure, path: Path) -> Path:
    """Write a figure as PNG, atomically."""
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png", dpi=100)
    return Path(path)


def _fmt(value: Any, digits: int = 3) -> Any:
    if value is None:
        return "—"
    if isinstance(value, float):
        return "—" if not math.isfinite(value) else round(value, digits)
    if isinstance(value, list):
        return ", ".join(str(_fmt(v, digits)) for v in value)
    return value


def quality_note(quality: dict[str, Any]) -> str:
    """One line on a log's quality (dropped packets, saturation)."""
    if not quality:
        return ""
    return (
        f"{quality.get('samples', 0)} samples at {_fmt(quality.get('rate_hz'), 1)} Hz, "
        f"{quality.get('dropped_gaps', 0)} gaps (≈{quality.get('dropped_packets_est', 0)} dropped packets), "
        f"{quality.get('saturated_accel', 0)} saturated accel / "
        f"{quality.get('saturated_gyro', 0)} gyro samples"
    )


# ----------------------------------------------------------------------------- sine
def sine_figure(
    path: Path, trials: Sequence[Trial], results: Sequence[Mapping[str, Any]], names: Sequence[str]
):
    """Estimate (solid) against the command (dashed): per amplitude and per frequency, like the paper.

    Left: the logs at the most common frequency (different amplitudes), time in
    seconds from the window start. Right: the logs at the most common amplitude
    (different frequencies), time in commanded periods.
    """
    freqs = [round(r["freq_hz"], 3) for r in results]
    amps = [round(r["amplitude_deg"], 1) for r in results]
    f0 = max(set(freqs), key=freqs.count)
    a0 = max(set(amps), key=amps.count)
    fig = Figure(figsize=(11, 4.2))
    ax1, ax2 = fig.subplots(1, 2)
    colors = ["tab:blue", "tab:red", "tab:green", "tab:purple", "tab:orange", "tab:brown"]
    for i, (tr, r, name) in enumerate(zip(trials, results, names, strict=True)):
        t = tr.t_s
        w = (t >= r["window_s"][0]) & (t <= r["window_s"][1])
        tw = t[w] - r["window_s"][0]
        c = colors[i % len(colors)]
        label = f"{name}: A={r['amplitude_deg']:.0f}°, f={r['freq_hz']:.2f} Hz"
        if round(r["freq_hz"], 3) == f0:
            ax1.plot(tw, tr.column("pitch_est_deg")[w], color=c, lw=1.2, label=label)
            ax1.plot(tw, tr.column("pitch_ref_deg")[w], color=c, lw=1.0, ls="--")
        if round(r["amplitude_deg"], 1) == a0:
            ax2.plot(tw * r["freq_hz"], tr.column("pitch_est_deg")[w], color=c, lw=1.2, label=label)
            ax2.plot(tw * r["freq_hz"], tr.column("pitch_ref_deg")[w], color=c, lw=1.0, ls="--")
    ax1.set(title=f"Amplitudes at {f0:g} Hz", xlabel="time in window (s)", ylabel="pitch (deg)")
    ax2.set(title=f"Frequencies at {a0:g}°", xlabel="time in window (periods)", ylabel="pitch (deg)")
    for ax in (ax1, ax2):
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, loc="upper right")
    fig.suptitle("Sinusoidal tracking: estimate (solid) vs command (dashed)")
    fig.tight_layout()
    return save_figure(fig, path)


def sine_rows(results: Sequence[Mapping[str, Any]], names: Sequence[str]) -> list[dict[str, Any]]:
    keys = ("freq_hz", "amplitude_deg", "amplitude_ratio", "phase_deg", "rmse_deg", "rmse_pct")
    return [{"log": n, **{k: _fmt(r[k]) for k in keys}} for r, n in zip(results, names, strict=True)]


# ----------------------------------------------------------------------------- taps
def taps_figure(
    path: Path, trials: Sequence[Trial], results: Sequence[Mapping[str, Any]], names: Sequence[str]
):
    """Pitch and per-motor duty, one column per log, tap instants as pink lines."""
    n = len(trials)
    fig = Figure(figsize=(5.2 * n, 5.0))
    axes = fig.subplots(2, n, sharex="col", squeeze=False)
    for j, (tr, r, name) in enumerate(zip(trials, results, names, strict=True)):
        t = tr.t_s
        top, bot = axes[0, j], axes[1, j]
        top.plot(t, tr.column("pitch_est_deg"), color="k", lw=1.0, label="pitch_est")
        top.plot(t, tr.column("pitch_ref_deg"), color="0.5", lw=1.0, ls="--", label="pitch_ref")
        bot.plot(t, tr.column("duty_top_pct"), color="tab:blue", lw=1.0, label="top")
        bot.plot(t, tr.column("duty_bot_pct"), color="tab:red", lw=1.0, label="bottom")
        for tap in r["tap_times_s"]:
            for ax in (top, bot):
                ax.axvline(tap, color=TAP_COLOR, lw=1.2)
        for tap in r.get("unscheduled", {}).get("tap_times_s", []):  # detected, not in the protocol
            for ax in (top, bot):
                ax.axvline(tap, color=TAP_COLOR, lw=1.0, ls=":")
        top.set(title=name, ylabel="pitch (deg)")
        bot.set(xlabel="time (s)", ylabel="duty (%)")
        for ax in (top, bot):
            ax.grid(alpha=0.3)
            ax.legend(fontsize=7, loc="upper right")
    fig.suptitle("Tap rejection: pitch and per-motor duty (taps in pink, unscheduled dotted)")
    fig.tight_layout()
    return save_figure(fig, path)


def taps_rows(results: Sequence[Mapping[str, Any]], names: Sequence[str]) -> list[dict[str, Any]]:
    rows = []
    for r, name in zip(results, names, strict=True):
        for i, t in enumerate(r["tap_times_s"]):
            rows.append(
                {
                    "log": name,
                    "tap": i + 1,
                    "time_s": _fmt(t),
                    "rest_deg": _fmt(r["rest_deg"][i], 2) if "rest_deg" in r else "",
                    "max_excursion_deg": _fmt(r["max_excursion_deg"][i], 2),
                    "recovery_s": _fmt(r["recovery_s"][i]),
                    "reduction_factor": _fmt(r.get("reduction_factor"), 2) if i == 0 else "",
                }
            )
        extra = r.get("unscheduled", {})
        for i, t in enumerate(extra.get("tap_times_s", [])):  # measured alike, not counted
            rows.append(
                {
                    "log": name,
                    "tap": "unscheduled",
                    "time_s": _fmt(t),
                    "rest_deg": _fmt(extra["rest_deg"][i], 2),
                    "max_excursion_deg": _fmt(extra["max_excursion_deg"][i], 2),
                    "recovery_s": _fmt(extra["recovery_s"][i]),
                    "reduction_factor": "",
                }
            )
    return rows


# ----------------------------------------------------------------------------- step
def step_figure(
    path: Path, trials: Sequence[Trial], results: Sequence[Mapping[str, Any]], names: Sequence[str]
):
    """The paper's polar pitch-vs-time figure: angle = pitch estimate, radius = time since the step."""
    fig = Figure(figsize=(6.5, 5.5))
    ax: PolarAxes = fig.add_subplot(projection="polar")  # type: ignore[assignment]
    colors = ["tab:blue", "tab:orange", "tab:green", "tab:red", "tab:purple"]
    rmax = 0.0
    for i, (tr, r, name) in enumerate(zip(trials, results, names, strict=True)):
        t = tr.t_s
        t0, t1 = r["window_s"]
        w = (t >= t0 - 0.3) & (t <= t1)
        c = colors[i % len(colors)]
        ax.plot(np.radians(tr.column("pitch_est_deg")[w]), t[w] - t0 + 0.3, color=c, lw=1.4,
                label=f"{name} (target {r['target_deg']:g}°)")  # fmt: skip
        ax.plot([math.radians(r["target_deg"])] * 2, [0, t1 - t0 + 0.3], color=c, ls=":", lw=1.0)
        if r.get("reach_time_s") is not None:  # first entry into ±5 % of the step
            ax.plot([math.radians(r["target_deg"])], [r["reach_time_s"] + 0.3], "o", color=c, ms=5,
                    label="reach time (±5 %)" if i == 0 else None)  # fmt: skip
        rmax = max(rmax, t1 - t0 + 0.3)
    ax.set_thetamin(-20)
    ax.set_thetamax(110)
    ax.set_rlim(0, rmax)
    ax.set_title("Pitch-up: estimate vs time (radius: s from 0.3 s before the step)")
    ax.legend(fontsize=7, loc="lower left")
    fig.tight_layout()
    return save_figure(fig, path)


def step_rows(results: Sequence[Mapping[str, Any]], names: Sequence[str]) -> list[dict[str, Any]]:
    keys = ("target_deg", "y0_deg", "rise_time_s", "reach_time_s", "settling_time_s", "overshoot_pct")
    return [{"log": n, **{k: _fmt(r[k]) for k in keys}} for r, n in zip(results, names, strict=True)]


# ----------------------------------------------------------------------------- replay
def replay_figure(
    path: Path, trials: Sequence[Trial], results: Sequence[Mapping[str, Any]], names: Sequence[str]
):
    """Replayed minus logged ``pitch_est`` and ``u`` over time, one line per log (needs ``trace``)."""
    fig = Figure(figsize=(9, 5))
    top, bot = fig.subplots(2, 1, sharex=True)
    for tr, r, name in zip(trials, results, names, strict=True):
        trace = getattr(r, "trace", None)
        if not trace:
            continue
        t = trace["t_s"]
        top.plot(t, trace["pitch_est_deg"] - tr.column("pitch_est_deg"), lw=0.9, label=name)
        bot.plot(t, trace["u"] - tr.column("u"), lw=0.9, label=name)
    top.set(ylabel="Δ pitch_est (deg)", title="Replay minus log (dropped packets show as steps)")
    bot.set(xlabel="time (s)", ylabel="Δ u")
    for ax in (top, bot):
        ax.grid(alpha=0.3)
    top.legend(fontsize=7, loc="upper right", ncol=2)
    fig.tight_layout()
    return save_figure(fig, path)


def replay_rows(results: Sequence[Mapping[str, Any]], names: Sequence[str]) -> list[dict[str, Any]]:
    keys = ("samples", "pitch_est_max_diff_deg", "pitch_est_rms_diff_deg", "u_max_diff", "u_rms_diff")
    return [{"log": n, **{k: _fmt(r[k], 5) for k in keys}} for r, n in zip(results, names, strict=True)]


# ----------------------------------------------------------------------------- reports
ROWS = {"sine": sine_rows, "taps": taps_rows, "step": step_rows, "replay": replay_rows}
FIGURES = {"sine": sine_figure, "taps": taps_figure, "step": step_figure, "replay": replay_figure}
TITLES = {
    "sine": "Sinusoidal pitch tracking",
    "taps": "Tap rejection",
    "step": "Pitch-up steps",
    "replay": "Firmware replay",
}


def result_json(result: Result, *, file: str | None = None, trial: Trial | None = None) -> dict[str, Any]:
    """One log's JSON: ``file`` (if given), the result's keys, its ``definitions``, the log's ``quality``.

    Examples
    --------
    >>> from trackkit.io.telemetry import read_telemetry
    >>> from trackkit.analysis.step import step_metrics
    >>> tr = read_telemetry(BUNDLED_DIR / "pitchup_30.csv")
    >>> item = result_json(step_metrics(tr), file="pitchup_30.csv", trial=tr)
    >>> list(item)[:2], list(item)[-2:]
    (['file', 'target_deg'], ['definitions', 'quality'])
    """
    item: dict[str, Any] = {"file": file} if file is not None else {}
    item.update(with_definitions(result))
    if trial is not None:
        item.setdefault("quality", trial.meta.extra.get("quality", {}))
    return item


def write_report(
    kind: str,
    out_dir: Path,
    trials: Sequence[Trial],
    results: Sequence[Result],
    names: Sequence[str],
    *,
    files: Sequence[str] | None = None,
) -> list[Path]:
    """Write ``<kind>.png``, ``<kind>.md`` and ``<kind>.json`` into ``out_dir``.

    ``files`` (the inputs as given) adds ``file`` and ``quality`` to each JSON
    object, as ``--json`` prints them (:func:`result_json`).

    Examples
    --------
    >>> import tempfile
    >>> from trackkit.io.telemetry import read_telemetry
    >>> from trackkit.analysis.step import step_metrics
    >>> tr = read_telemetry(BUNDLED_DIR / "pitchup_30.csv")
    >>> files = write_report("step", Path(tempfile.mkdtemp()), [tr], [step_metrics(tr)], ["up30"])
    >>> [p.name for p in files]
    ['step.png', 'step.md', 'step.json']
    """
    out_dir = Path(out_dir)
    written: list[Path] = []
    md = [f"# {TITLES[kind]}", ""]
    if kind in FIGURES:
        fig = FIGURES[kind](out_dir / f"{kind}.png", trials, results, names)
        written.append(fig)
        md += [f"![{TITLES[kind]}]({fig.name})", ""]
    md += [markdown_table(ROWS[kind](results, names)), ""]
    md += ["Log quality:", ""]
    md += [
        f"- `{n}`: {quality_note(tr.meta.extra.get('quality', {}))}"
        for tr, n in zip(trials, names, strict=True)
    ]
    defs = results[0].definitions if results else None
    if defs:
        md += ["", "Definitions:", ""] + [f"- `{k}`: {v}" for k, v in defs.items()]
    written.append(write_text(out_dir / f"{kind}.md", "\n".join(md) + "\n"))
    if files is None:
        plain = [result_json(r) for r in results]
    else:
        plain = [result_json(r, file=f, trial=tr) for r, f, tr in zip(results, files, trials, strict=True)]
    written.append(write_json(out_dir / f"{kind}.json", plain if len(plain) > 1 else plain[0]))
    return written


def console_table(kind: str, results: Sequence[Mapping[str, Any]], names: Sequence[str]) -> str:
    """The result table as terminal text."""
    return text_table(ROWS[kind](results, names))


# ----------------------------------------------------------------------------- demo
def demo_section(out_dir: Path, *, robot_path: Path | None = None, quiet: bool = True):
    """Run sine, taps, step and replay on the bundled logs; figures and tables into ``out_dir/telemetry``."""
    from trackkit.analysis.sine import sine_metrics

    robot = load_robot(robot_path)
    out = Path(out_dir) / "telemetry"

    def load(pattern: str) -> tuple[list[Trial], list[str]]:
        paths = sorted(BUNDLED_DIR.glob(pattern))
        return [read_telemetry(p, robot) for p in paths], [p.stem for p in paths]

    sine_tr, sine_names = load("sine_*.csv")
    sine_res = [sine_metrics(tr) for tr in sine_tr]
    taps_tr, taps_names = load("taps_*.csv")
    base = dict(zip(taps_names, taps_tr, strict=True)).get("taps_uncontrolled")
    proto = load_protocol("taps")
    taps_res = [
        tap_metrics(tr, protocol=proto, baseline=None if n == "taps_uncontrolled" else base)
        for tr, n in zip(taps_tr, taps_names, strict=True)
    ]
    step_tr, step_names = load("pitchup_*.csv")
    step_res = [step_metrics(tr) for tr in step_tr]
    all_tr, all_names = sine_tr + taps_tr + step_tr, sine_names + taps_names + step_names
    rep_res = [replay(tr, robot) for tr in all_tr]
    files: list[Path] = []
    md: list[str] = [
        "The bundled telemetry logs (`datasets/telemetry/`, made by `datasets/make_telemetry.py` with "
        "analytic ground truth in `truth.json`) through `trackkit sine`, `taps`, `step` and `replay`. "
        "Files in `telemetry/`.",
        "",
    ]
    console: list[str] = []
    for kind, trs, res, names in (
        ("sine", sine_tr, sine_res, sine_names),
        ("taps", taps_tr, taps_res, taps_names),
        ("step", step_tr, step_res, step_names),
        ("replay", all_tr, rep_res, all_names),
    ):
        files += write_report(kind, out, trs, res, names)
        md += [f"### {TITLES[kind]}", ""]
        if kind in FIGURES:
            md += [f"![{TITLES[kind]}](telemetry/{kind}.png)", ""]
        md += [markdown_table(ROWS[kind](res, names)), ""]
        console += [TITLES[kind], console_table(kind, res, names), ""]
    summary = {
        "sine": dict(zip(sine_names, [_strip(r) for r in sine_res], strict=True)),
        "taps": dict(zip(taps_names, [_strip(r) for r in taps_res], strict=True)),
        "step": dict(zip(step_names, [_strip(r) for r in step_res], strict=True)),
        "replay": dict(zip(all_names, [_strip(r) for r in rep_res], strict=True)),
    }
    return DemoSection("Telemetry and pitch control", "\n".join(md), "\n".join(console), summary, files)


def _strip(result: Result) -> dict[str, Any]:
    return {k: v for k, v in result.to_dict().items() if k not in ("baseline", "quality")}


__all__ = [
    "console_table",
    "demo_section",
    "quality_note",
    "replay_figure",
    "result_json",
    "sine_figure",
    "step_figure",
    "taps_figure",
    "write_report",
]
