"""Figure and files of ``trackkit attitude``: the estimate, its gates, and the truth when there is one.

Drawing and writing only; the numbers come from
:func:`trackkit.analysis.attitude.attitude`. PNG via matplotlib's object API (Agg,
no pyplot state), every file written atomically.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from trackkit.atomic import write_json
from trackkit.trial import make_trial, write_trial

#: Longest trace drawn at full resolution; longer ones are decimated for the figure only.
MAX_POINTS = 20000


def _spans(mask: np.ndarray) -> list[tuple[int, int]]:
    """Index runs ``[a, b)`` where ``mask`` is true."""
    edges = np.diff(np.r_[0, mask.astype(np.int8), 0])
    return list(zip(np.flatnonzero(edges == 1).tolist(), np.flatnonzero(edges == -1).tolist(), strict=True))


def attitude_figure(
    path: Path, trace: pd.DataFrame, summary: dict[str, Any], peers: dict[str, np.ndarray] | None = None
) -> Path:
    """Pitch estimate, accelerometer pitch and reference (top); error or ``|f|`` with the gate (bottom).

    Spans where the accelerometer was rejected are shaded.
    """
    from matplotlib.figure import Figure  # only when a figure is drawn: the CLI starts faster

    from trackkit.report.telemetry import save_figure

    step = max(1, len(trace) // MAX_POINTS)
    tr = trace.iloc[::step]
    t = tr["t_s"].to_numpy()
    fig = Figure(figsize=(10, 5.6))
    ax1, ax2 = fig.subplots(2, 1, sharex=True, height_ratios=[2, 1])
    ax1.plot(t, tr["accel_pitch_deg"], color="0.7", lw=0.7, label="accel_pitch_deg")
    if "ref_pitch_deg" in tr:
        off = summary.get("offset_deg", 0.0) or 0.0
        ax1.plot(t, tr["ref_pitch_deg"] + off, color="k", lw=1.0, ls="--", label="reference (+ offset)")
    for name, track in (peers or {}).items():
        ax1.plot(t, np.asarray(track)[::step], lw=0.7, alpha=0.8, label=name)
    ax1.plot(t, tr["pitch_deg"], color="tab:blue", lw=1.2, label="pitch_deg (trackkit)")
    for a, b in _spans(~trace["accel_used"].to_numpy(dtype=bool)):
        ax1.axvspan(trace["t_s"].iat[a], trace["t_s"].iat[b - 1], color="tab:red", alpha=0.12, lw=0)
    ax1.set_ylabel("pitch (deg, nose-up +)")
    title = f"{Path(summary['file']).name}: axes {summary['axes']}"
    if summary.get("rmse_deg") is not None:
        title += f", RMSE {summary['rmse_deg']:.3f}° from {summary['skip_s']:g} s"
    ax1.set_title(title + " (red: accelerometer rejected)")
    ax1.legend(loc="upper right", fontsize=7, ncol=2)
    if "ref_pitch_deg" in tr:
        d = tr["pitch_deg"] - tr["ref_pitch_deg"] - (summary.get("offset_deg") or 0.0)
        ax2.plot(t, d, color="tab:blue", lw=0.8)
        ax2.axvline(summary["skip_s"], color="0.5", ls=":", lw=1)
        ax2.set_ylabel("error (deg)")
    else:
        gate = summary["filter"]["accel_gate_g"]
        ax2.plot(t, tr["f_norm_g"], color="tab:green", lw=0.8)
        ax2.axhspan(1 - gate, 1 + gate, color="tab:green", alpha=0.1, lw=0)
        ax2.set_ylabel("|f| (g)")
    ax2.set_xlabel("t (s)")
    fig.tight_layout()
    return save_figure(fig, path)


def write_attitude(
    out_dir: Path, trace: pd.DataFrame, summary: dict[str, Any], peers: dict[str, np.ndarray] | None = None
) -> list[Path]:
    """Write ``attitude.csv`` (trial schema, + metadata sidecar), ``attitude.png`` and ``attitude.json``."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    data = trace.copy()
    for name in ("norm_gate_ok", "accel_used"):
        data[name] = data[name].astype(np.int8)
    trial = make_trial(
        data,
        origin=summary["file"],
        source="other",
        provenance=[{"file": summary["file"], "tool": "trackkit attitude"}],
        extra={"axes": summary["axes"], "filter": summary["filter"], "warnings": summary["warnings"]},
    )
    files = [write_trial(trial, out_dir / "attitude.csv")]
    files.append(attitude_figure(out_dir / "attitude.png", trace, summary, peers))
    files.append(write_json(out_dir / "attitude.json", summary))
    return files


def summary_rows(summaries: Sequence[dict[str, Any]]) -> list[dict[str, Any]]:
    """One console/Markdown row per file."""
    keys = ("samples", "axes", "accel_rejected", "pitch_deg_min", "pitch_deg_max", "rmse_deg")
    return [{"file": Path(s["file"]).name, **{k: s.get(k) for k in keys}} for s in summaries]


__all__ = ["attitude_figure", "summary_rows", "write_attitude"]
