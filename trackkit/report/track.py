"""Outputs of a tracked video: track.csv, metrics.json, figures, overlay video, Markdown, demo section.

Figures (matplotlib, Agg): ``trajectory.png`` (side view: z against x with the
water line; top view: the path in the horizontal plane, equal axes) and
``kinematics.png`` (speed in BL/s and pitch rate or turn rate against time). The
overlay video draws, on every frame, the measured reference point, the body axis
(nose direction) and, for ``--target robot``, the robot's silhouette outline at the
measured pose, plus the recent path.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from trackkit.analysis import leap, swim
from trackkit.atomic import atomic_path, write_json
from trackkit.bundled import bundled_path
from trackkit.report.tables import markdown_table
from trackkit.trial import write_trial

SIDE_ROW, TOP_ROW = leap.KEYS, swim.KEYS


def metrics_document(result) -> dict[str, Any]:
    """``metrics.json``: the metric keys at the top level, their definitions, the run's verdict and
    warnings, and how it was tracked."""
    doc = {"video": result.info.video, "view": result.info.view}
    doc.update(result.metrics)
    doc["verdict"] = result.info.verdict  # the self-check (trackkit.vision.quality)
    doc["warnings"] = list(result.info.warnings)
    doc["tracking"] = {k: v for k, v in result.info.to_dict().items() if k not in ("video", "view")}
    return doc


def metrics_row(result) -> dict[str, Any]:
    """One row of the several-videos table."""
    keys = SIDE_ROW if result.info.view == "side" else TOP_ROW
    row: dict[str, Any] = {"video": Path(result.info.video).name, "view": result.info.view}
    for k in keys:
        v = result.metrics.get(k)
        row[k] = None if v is None or (isinstance(v, float) and not math.isfinite(v)) else round(float(v), 4)
    row["tracked"] = f"{result.info.frames_tracked}/{result.info.frames}"
    row["verdict"] = result.info.verdict
    return row


def figures(result, out_dir: str | Path, *, prefix: str = "") -> list[Path]:
    """Write ``trajectory.png`` and ``kinematics.png``; return their paths."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out = Path(out_dir)
    d = result.trial.data
    side = result.info.view == "side"
    mm = result.info.px_per_mm is not None
    written = []

    def save(fig, name: str) -> None:
        path = out / f"{prefix}{name}.png"
        with atomic_path(path) as tmp:
            fig.savefig(tmp, format="png", dpi=90)
        plt.close(fig)
        written.append(path)

    fig, ax = plt.subplots(figsize=(6.4, 3.8))
    if mm:
        x = d["x_mm"].to_numpy(float)
        v = d["z_mm" if side else "y_mm"].to_numpy(float)
        unit = "mm"
    else:
        x = d["x_px"].to_numpy(float)
        v = -d["y_px"].to_numpy(float)
        unit = "px, y up"
    ok = d["flag"].to_numpy() != "lost"
    ax.plot(x[ok], v[ok], "-", color="C0", lw=1.3, label="reference point")
    interp = d["flag"].to_numpy() == "interpolated"
    if interp.any():
        ax.plot(x[interp], v[interp], "o", ms=3, color="C1", label="interpolated")
    if side and result.info.waterline_px is not None and mm:
        ax.axhline(0.0, color="C2", lw=1.0, label="water line")
    ax.set_xlabel(f"x ({unit})")
    ax.set_ylabel(f"{'z' if side else 'y'} ({unit})")
    if not side:
        ax.set_aspect("equal", adjustable="datalim")
    ax.set_title(f"{Path(result.info.video).name}: trajectory")
    ax.legend(loc="best", fontsize=8)
    fig.tight_layout()
    save(fig, "trajectory")

    fig, axes = plt.subplots(2, 1, figsize=(6.4, 4.6), sharex=True)
    t = d["t_s"].to_numpy(float)
    if "speed_bl_s" in d:
        axes[0].plot(t, d["speed_bl_s"], color="C0")
    axes[0].set_ylabel("speed (BL/s)")
    rate = "pitch_rate_deg_s" if side else "turn_rate_deg_s"
    if rate in d:
        axes[1].plot(t, d[rate], color="C3")
    axes[1].set_ylabel(("pitch" if side else "turn") + " rate (°/s)")
    axes[1].set_xlabel("t (s)")
    window = result.info.smoother
    axes[0].set_title(
        f"Savitzky-Golay, {window['window_samples']} samples, degree {window['polyorder']}", fontsize=9
    )
    fig.tight_layout()
    save(fig, "kinematics")
    return written


def write_overlay(result, video: str | Path, path: str | Path, robot=None) -> Path:
    """Annotated copy of the video (codec from the suffix: .mp4 mp4v, .avi MJPG, .mkv FFV1)."""
    import cv2

    from trackkit.vision.render import FOURCC
    from trackkit.vision.silhouette import silhouette_mm
    from trackkit.vision.source import opencv_path

    path = Path(path)
    code = FOURCC.get(path.suffix.lower(), "mp4v")
    d = result.trial.data.set_index("frame")
    polys = (
        silhouette_mm(robot, result.info.view)
        if (robot is not None and result.info.target == "robot")
        else []
    )
    scale = result.info.px_per_mm
    cap = cv2.VideoCapture(str(opencv_path(video)))
    fps = result.info.fps
    trail: list[tuple[int, int]] = []
    with atomic_path(path) as tmp:
        writer = None
        k = 0
        try:
            while True:
                ok, img = cap.read()
                if not ok:
                    break
                if writer is None:
                    writer = cv2.VideoWriter(
                        str(tmp), cv2.VideoWriter.fourcc(*code), fps, (img.shape[1], img.shape[0])
                    )
                if k in d.index and d.at[k, "flag"] != "lost":
                    x, y, a = (
                        float(d.at[k, "x_px"]),
                        float(d.at[k, "y_px"]),
                        math.radians(float(d.at[k, "angle_deg"])),
                    )
                    trail.append((int(round(x * 16)), int(round(y * 16))))
                    if polys and scale:
                        c, s = math.cos(a), math.sin(a)
                        for p in polys:
                            px = x + scale * (c * p[:, 0] - s * p[:, 1])
                            py = y - scale * (s * p[:, 0] + c * p[:, 1])
                            pts = np.round(np.column_stack([px, py]) * 16).astype(np.int32)
                            cv2.polylines(img, [pts], True, (0, 200, 255), 1, cv2.LINE_AA, 4)
                    L = 0.5 * (result.info.body_length_px or 40.0)
                    tip = (int(round((x + L * math.cos(a)) * 16)), int(round((y - L * math.sin(a)) * 16)))
                    cv2.line(img, trail[-1], tip, (0, 0, 255), 1, cv2.LINE_AA, 4)
                    cv2.circle(img, trail[-1], 3 * 16, (0, 0, 255), 1, cv2.LINE_AA, 4)
                if len(trail) > 1:
                    cv2.polylines(
                        img, [np.array(trail[-120:], np.int32)], False, (255, 120, 0), 1, cv2.LINE_AA, 4
                    )
                label = d.at[k, "flag"] if k in d.index else "-"
                cv2.putText(img, f"frame {k} {label}", (8, 20), cv2.FONT_HERSHEY_SIMPLEX, 0.5, (0, 0, 255), 1)
                writer.write(img)
                k += 1
        finally:
            cap.release()
            if writer is not None:
                writer.release()
    return path


def write_outputs(
    result, out_dir: str | Path, *, robot=None, overlay: bool = False, rrd: bool = False
) -> list[Path]:
    """Write track.csv (+ sidecar), metrics.json, the figures and, on request, overlay.mp4 and track.rrd."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    files = [
        write_trial(result.trial, out / "track.csv"),
        write_json(out / "metrics.json", metrics_document(result)),
    ]
    files += figures(result, out)
    if overlay:
        files.append(write_overlay(result, result.info.video, out / "overlay.mp4", robot))
    if rrd:
        from trackkit.viz import write_rrd

        files.append(write_rrd(result, result.info.video, out / "track.rrd", robot=robot))
    return files


def markdown(result, files: list[Path], base: Path | None = None) -> str:
    """A short Markdown section: metrics, definitions, tracking notes, figure links."""
    rows = [{"metric": k, "value": v} for k, v in metrics_row(result).items() if k not in ("video", "view")]
    defs = "\n".join(f"- `{k}`: {v}" for k, v in result.metrics["definitions"].items())
    info = result.info
    notes = (
        f"{info.frames_tracked}/{info.frames} frames tracked, "
        f"{info.frames_interpolated} interpolated; "
        f"scale {info.px_per_mm if info.px_per_mm else 'none'} px/mm ({info.scale_from}); "
        f"water line {info.waterline_from}; nose from {info.nose_from}; "
        f"reference point: {info.reference_point}. Verdict: **{info.verdict}**."
    )
    if info.warnings:
        notes += "\n\nWarnings:\n\n" + "\n".join(f"- {w}" for w in info.warnings)
    links = "\n".join(
        f"![{p.stem}]({p.relative_to(base) if base else p.name})" for p in files if p.suffix == ".png"
    )
    return f"{markdown_table(rows)}\n\n{notes}\n\nDefinitions:\n\n{defs}\n\n{links}\n"


def demo_section(out_dir: Path, *, robot_path: Path | None = None, quiet: bool = True):
    """Track the bundled synthetic videos and compare with their ground truth."""
    import json

    from trackkit.config import load_robot
    from trackkit.report.section import DemoSection
    from trackkit.vision.track import TrackOptions, track_video

    robot = load_robot(robot_path)
    here = bundled_path("datasets", "video")
    md, console, summary, files = [], [], {}, []
    for name in ("side_leap", "top_turn"):
        video = here / f"{name}.mp4"
        truth = json.loads((here / f"{name}_truth.json").read_text(encoding="utf-8"))
        opts = TrackOptions(view=truth["view"], px_per_mm=truth["px_per_mm"], waterline="auto")
        result = track_video(video, opts, robot)
        sub = out_dir / "track" / name
        written = write_outputs(result, sub, robot=robot)
        files += written
        rows = []
        for k, true in truth["metrics"].items():
            got = result.metrics[k]
            rows.append(
                {
                    "metric": k,
                    "tracked": round(got, 4),
                    "truth": round(true, 4),
                    "error %": round(100 * (got / true - 1), 2),
                }
            )
        summary[name] = {
            "metrics": {k: result.metrics[k] for k in truth["metrics"]},
            "truth": truth["metrics"],
        }
        md.append(
            f"### `{name}.mp4` ({truth['view']} view, {truth['fps']:g} fps)\n\n"
            + markdown_table(rows)
            + "\n\n"
            + markdown(result, written, base=out_dir).split("\n\n", 1)[1]
        )
        console.append(
            f"{name}: " + ", ".join(f"{r['metric']} {r['tracked']} (truth {r['truth']})" for r in rows)
        )
    text = (
        "The bundled synthetic videos (`datasets/make_videos.py`: known trajectories with a tether, "
        "splash, meniscus, caustics, gradients, noise, blur, lossy mp4v) tracked with `trackkit track`, "
        "water line detected automatically, against their ground truth.\n\n" + "\n\n".join(md)
    )
    return DemoSection("Video tracking", text, "\n".join(console), summary, files)
