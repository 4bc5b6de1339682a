"""``trackkit track``: track the robot (or any compact target) in lab video."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from trackkit.cli.common import (
    JsonOpt,
    OutOpt,
    QuietOpt,
    RobotOpt,
    command,
    expand_inputs,
    print_json,
    progress,
    unique_labels,
)
from trackkit.errors import InputError


def register(app: typer.Typer) -> None:
    app.command("track")(track)


def _waterline(waterline: str | None, waterline_px: float | None) -> str | float:
    if waterline is not None and waterline_px is not None:
        raise InputError("--waterline and --waterline-px: expected one of them, found both")
    if waterline_px is not None:
        return float(waterline_px)
    if waterline is None:
        return "auto"
    if waterline not in ("auto", "none"):
        raise InputError(
            f"--waterline: expected auto or none (or give --waterline-px Y), found {waterline!r}"
        )
    return waterline


@command
def track(
    videos: Annotated[
        list[str],
        typer.Argument(
            help="Video files or globs (several give one metrics table); an image sequence is a glob of "
            "images in quotes ('run/*.png') or a %0Nd pattern (run/img_%04d.png), with --fps."
        ),
    ],
    view: Annotated[str, typer.Option("--view", help="side or top.")] = "side",
    target: Annotated[
        str, typer.Option("--target", help="robot (known silhouette) or blob (region centroid).")
    ] = "robot",
    robot: RobotOpt = None,
    px_per_mm: Annotated[float | None, typer.Option("--px-per-mm", help="Image scale.")] = None,
    calib: Annotated[
        Path | None, typer.Option("--calib", help="TOML/JSON: points_px = [[x,y],[x,y]], distance_mm.")
    ] = None,
    waterline_px: Annotated[
        float | None, typer.Option("--waterline-px", help="Water line image row (side view).")
    ] = None,
    waterline: Annotated[
        str | None, typer.Option("--waterline", help="auto (detect, default) or none (no water).")
    ] = None,
    polarity: Annotated[
        str,
        typer.Option(
            "--polarity",
            help="dark, bright, either (per pixel) or auto (per clip; for --target blob: either).",
        ),
    ] = "auto",
    background: Annotated[
        str,
        typer.Option(
            "--background",
            help="auto (default: median, then resolved and a faint-target foreground when the run's "
            "self-check fails), median (rank statistic of frames over the whole video) or resolved "
            "(slow targets' ghosts removed); see docs/foreground.md.",
        ),
    ] = "auto",
    roi: Annotated[str | None, typer.Option("--roi", help="Search window X0,Y0,X1,Y1 (px).")] = None,
    init: Annotated[
        str | None,
        typer.Option("--init", help="X,Y[@FRAME]: the target is at this pixel (in FRAME, default --start)."),
    ] = None,
    fps: Annotated[float | None, typer.Option("--fps", help="Frame rate (default: the container's).")] = None,
    start: Annotated[int, typer.Option("--start", help="First frame (0-based).")] = 0,
    end: Annotated[int | None, typer.Option("--end", help="Stop before this frame.")] = None,
    smooth: Annotated[
        int | None,
        typer.Option(
            "--smooth",
            help="Savitzky-Golay window for derivatives (odd, samples); "
            "default: chosen from the track's position noise (docs/tracking.md).",
        ),
    ] = None,
    out: OutOpt = None,
    overlay: Annotated[bool, typer.Option("--overlay", help="Also write an annotated overlay.mp4.")] = False,
    rrd: Annotated[bool, typer.Option("--rrd", help="Also write a Rerun recording track.rrd.")] = False,
    json: JsonOpt = False,
    quiet: QuietOpt = False,
) -> None:
    """Track videos: track.csv, metrics.json and figures per video into --out; one metrics table.

    With one video, --out receives the files directly; with several, one subfolder per
    video plus metrics.csv and metrics.json for all of them.
    """
    from trackkit.vision.sequence import is_image_sequence
    from trackkit.vision.source import prefetch

    first = Path(videos[0]) if videos else None
    if first is not None and first.is_file() and not is_image_sequence(first):
        prefetch(first, start=start, end=end)  # decoding starts now, while the tracker is imported
    from trackkit.analysis.kinematics import Smoother
    from trackkit.atomic import atomic_path, write_json
    from trackkit.config import load_robot
    from trackkit.report.tables import text_table
    from trackkit.report.track import metrics_document, metrics_row, write_outputs
    from trackkit.vision.track import TrackOptions, parse_init, parse_roi, track_video

    options = TrackOptions(
        view=view,
        target=target,
        px_per_mm=px_per_mm,
        calib=calib,
        waterline=_waterline(waterline, waterline_px),
        polarity=polarity,
        background=background,
        roi=parse_roi(roi),
        init=parse_init(init),
        fps=fps,
        start=start,
        end=end,
        smoother=Smoother(window=smooth) if smooth is not None else None,
    )
    if (overlay or rrd) and out is None:
        raise InputError("--overlay/--rrd: expected --out DIR to write them into, found no --out")
    paths = []
    for v in videos:  # an image sequence (glob of images or %0Nd) is one input; other globs expand
        paths.extend([Path(v)] if is_image_sequence(v) else expand_inputs([v], what="input video"))
    robot_cfg = load_robot(robot)
    results = []
    for path in progress(paths, total=len(paths), label="tracking", quiet=quiet):
        results.append(track_video(path, options, robot_cfg))
    if out is not None:
        for label, result in zip(unique_labels(paths), results, strict=True):
            folder = out if len(paths) == 1 else out / label  # a/clip.mp4 and b/clip.mp4 never collide
            write_outputs(result, folder, robot=robot_cfg, overlay=overlay, rrd=rrd)
        if len(paths) > 1:
            import pandas as pd

            with atomic_path(out / "metrics.csv") as tmp:
                pd.DataFrame([metrics_row(r) for r in results]).to_csv(tmp, index=False)
            write_json(out / "metrics.json", [metrics_document(r) for r in results])
    for r in results:  # on stderr whatever the output format, one line each
        name = Path(r.info.video).name
        for w in r.info.warnings:
            typer.echo(f"warning: {name}: {w}", err=True)
        if r.info.verdict != "ok":
            typer.echo(f"verdict: {name}: {r.info.verdict}", err=True)
    if json:
        docs = [metrics_document(r) for r in results]
        print_json(docs[0] if len(docs) == 1 else docs)
        return
    typer.echo(text_table([metrics_row(r) for r in results]))
