"""Benchmark: tracking a 1280×720 video against a plain decode-only loop over the same file.

Renders a synthetic side-view leap at 1280×720 (mp4v, every nuisance on) into a
temporary folder, then alternates ``repeats`` runs of

* decode only: ``cv2.VideoCapture.read()`` over every frame, nothing else;
* ``trackkit.vision.track.track_video`` on the same file (decoding in its decoder
  process, tracking in the caller's),
* a fresh ``trackkit track`` process on the same file (what a CLI user pays:
  interpreter start, imports, silhouette calibration, tracking, writing nothing),

after one untimed warm-up of each, and prints the median frame rates and their
ratios to decode-only (the issue's target is >= 0.8 for the fresh process, on 2
cores). The default clip is 1200 frames (5 s at 240 fps, a typical high-speed
take): tracking has a fixed start-up (decoder process, background median,
silhouette calibration; plus interpreter start and imports for the fresh
process) that a short clip does not amortise: ``--frames 300`` shows it.

Run: ``python benchmarks/bench_track.py [--frames N] [--repeats R]``.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
import time
from pathlib import Path

import cv2
import numpy as np
import pandas as pd

from trackkit.config import load_robot
from trackkit.vision.render import Nuisances, render_side_video
from trackkit.vision.track import TrackOptions, track_video


def make_video(path: Path, frames: int) -> pd.DataFrame:
    """A leap at 240 fps filling a 1280×720 frame: ``frames`` frames."""
    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "datasets"))
    import make_videos

    tr = make_videos.side_trajectory()
    tr["t_s"] = tr["t_s"] * frames / 149.0  # the same path, slowed to fill ``frames`` frames at 240 fps
    return render_side_video(
        tr, load_robot(), path, fps=240.0, px_per_mm=1.85, size=(1280, 720), nuisances=Nuisances(), seed=1
    )


def decode_only(path: Path) -> tuple[int, float]:
    start = time.perf_counter()
    cap = cv2.VideoCapture(str(path))
    n = 0
    while True:
        ok, _ = cap.read()
        if not ok:
            break
        n += 1
    cap.release()
    return n, time.perf_counter() - start


def tracking(path: Path) -> tuple[int, float, object]:
    start = time.perf_counter()
    res = track_video(path, TrackOptions(view="side", px_per_mm=1.85), load_robot())
    return len(res.trial.data), time.perf_counter() - start, res


def cli_process(path: Path) -> float:
    """Seconds of a fresh ``trackkit track`` process (the repository's ``cli.py``) on ``path``."""
    import os
    import subprocess

    root = Path(__file__).resolve().parents[1]
    env = {**os.environ, "PYTHONPATH": str(root)}
    cmd = [sys.executable, str(root / "cli.py"), "track", str(path), "--view", "side", "--px-per-mm", "1.85"]
    start = time.perf_counter()
    subprocess.run(cmd, check=True, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    return time.perf_counter() - start


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=1200)
    ap.add_argument("--repeats", type=int, default=5)
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        video = Path(tmp) / "bench_720p.mp4"
        t0 = time.perf_counter()
        gt = make_video(video, args.frames)
        print(f"rendered {len(gt)} frames 1280x720 in {time.perf_counter() - t0:.1f} s")
        dec, trk, cli = [], [], []
        decode_only(video)
        res = tracking(video)[2]
        cli_process(video)
        for _ in range(args.repeats):
            n, dt = decode_only(video)
            dec.append(n / dt)
            m, dt, res = tracking(video)
            trk.append(m / dt)
            cli.append(n / cli_process(video))
        err = np.hypot(res.trial.data["x_px"] - gt["x_px"], res.trial.data["y_px"] - gt["y_px"])
        d_med, t_med = statistics.median(dec), statistics.median(trk)
        print(f"decode only : median {d_med:7.1f} fps  (runs: {', '.join(f'{v:.0f}' for v in dec)})")
        print(f"tracking    : median {t_med:7.1f} fps  (runs: {', '.join(f'{v:.0f}' for v in trk)})")
        c_med = statistics.median(cli)
        print(f"fresh CLI   : median {c_med:7.1f} fps  (runs: {', '.join(f'{v:.0f}' for v in cli)})")
        print(f"ratio tracking / decode-only = {t_med / d_med:.2f}")
        print(f"ratio fresh trackkit track process / decode-only = {c_med / d_med:.2f}  (target >= 0.80)")
        print(
            f"reference-point error on this video: median {np.nanmedian(err):.3f} px, "
            f"95th percentile {np.nanpercentile(err, 95):.3f} px"
        )


if __name__ == "__main__":
    main()
