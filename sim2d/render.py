"""Render a simulated run as a side-view video (the tracker's end-to-end check).

The drawing itself is :func:`trackkit.vision.render.render_side_video` (shared
with the bundled sample videos); this module only chooses the frame rate, the
scale and the frame size so the whole trajectory and the water line fit.
"""

from __future__ import annotations

from pathlib import Path

from sim2d.result import SimResult


def render_run(result: SimResult, path: str | Path, *, fps: float = 100.0, width_px: int = 960) -> Path:
    """Write the side-view video of ``result`` to ``path`` (mp4v/MJPG/FFV1 by suffix).

    The scale fits the track's x range plus one body length each side into
    ``width_px``; the height fits the z range and the water line. The per-frame
    ground truth is saved next to the video as ``<name>.truth.csv``.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> from trackkit.config import load_protocol, load_robot
    >>> from sim2d.runner import simulate
    >>> res = simulate(load_protocol("water_exit", overrides={"phase.REENTRY.duration_s": 0.05}),
    ...                load_robot())
    >>> out = render_run(res, pathlib.Path(tempfile.mkdtemp()) / "side.avi", fps=25.0, width_px=320)
    >>> out.exists(), out.with_name("side.avi.truth.csv").exists()
    (True, True)
    """
    from trackkit.vision.render import render_side_video

    data = result.track.data
    bl = result.robot.body.length_mm
    if result.track.meta.view == "top":  # a horizontal-plane run (sim2d.plane)
        return _render_top(result, Path(path), fps=fps, width_px=width_px)
    x0, x1 = float(data["x_mm"].min()) - bl, float(data["x_mm"].max()) + bl
    z0, z1 = min(float(data["z_mm"].min()), 0.0) - bl, max(float(data["z_mm"].max()), 0.0) + bl
    px_per_mm = width_px / max(x1 - x0, 1e-6)
    height_px = int(round((z1 - z0) * px_per_mm / 2)) * 2
    height_px = max(height_px, 64)
    path = Path(path)
    truth = render_side_video(
        data[["t_s", "x_mm", "z_mm", "pitch_deg"]],
        result.robot,
        path,
        fps=fps,
        px_per_mm=px_per_mm,
        size=(width_px, height_px),
        seed=result.seed,
    )
    return _with_truth(path, truth)


def plot_runs(results: dict[str, SimResult], path: str | Path) -> Path:
    """One PNG: body-centre trajectories z(x) with the water line, and pitch vs time, per run.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> from trackkit.config import load_protocol, load_robot
    >>> from sim2d.runner import simulate
    >>> res = simulate(load_protocol("water_exit"), load_robot())
    >>> plot_runs({"exit": res}, pathlib.Path(tempfile.mkdtemp()) / "a.png").suffix
    '.png'
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from trackkit.atomic import atomic_path

    fig, (ax_z, ax_p) = plt.subplots(1, 2, figsize=(10, 3.6), constrained_layout=True)
    for name, res in results.items():
        d = res.track.data
        bl = res.robot.body.length_mm
        ax_z.plot((d["x_mm"] - d["x_mm"].iloc[0]) / bl, d["z_mm"] / bl, label=name)
        ax_p.plot(d["t_s"], d["pitch_deg"], label=name)
    ax_z.axhline(0.0, color="tab:blue", lw=0.8, ls="--")
    ax_z.set(xlabel="x from start (BL)", ylabel="z above still water (BL)", title="body centre")
    ax_p.set(xlabel="t (s)", ylabel="pitch (deg)", title="pitch (truth)")
    ax_z.legend(fontsize=7)
    path = Path(path)
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png", dpi=90)
    plt.close(fig)
    return path


def _render_top(result: SimResult, path: Path, *, fps: float, width_px: int) -> Path:
    """Top-view video of a horizontal-plane run (x right, y up on screen), truth beside it."""
    from trackkit.vision.render import render_top_video

    data = result.track.data
    bl = result.robot.body.length_mm
    x0, x1 = float(data["x_mm"].min()) - bl, float(data["x_mm"].max()) + bl
    y0, y1 = float(data["y_mm"].min()) - bl, float(data["y_mm"].max()) + bl
    px_per_mm = width_px / max(x1 - x0, 1e-6)
    height_px = max(int(round((y1 - y0) * px_per_mm / 2)) * 2, 64)
    truth = render_top_video(
        data[["t_s", "x_mm", "y_mm", "heading_deg", "rudder_deg"]],
        result.robot,
        path,
        fps=fps,
        px_per_mm=px_per_mm,
        size=(width_px, height_px),
        seed=result.seed,
    )
    return _with_truth(path, truth)


def _with_truth(path: Path, truth) -> Path:
    """Write the renderer's ground truth beside the video (``<video>.truth.csv``); return the video."""
    from trackkit.atomic import atomic_path

    with atomic_path(path.with_name(path.name + ".truth.csv")) as tmp:
        truth.to_csv(tmp, index=False)
    return path
