"""Benchmark: tracking 1280×720 mp4v video against a plain decode-only loop over the same file.

Clips (rendered once into ``--clips DIR``, reused when there; else a temporary folder):

* ``clean_300``, ``clean_1800``: the bundled side-view leap (every render nuisance on:
  tether, splash, meniscus, gradient, flicker, blur, noise), slowed to fill 300 and
  1,800 frames at 240 fps (``render.render_side_video``);
* ``hard_300``, ``hard_1800``: a hard scene of :mod:`trackkit.vision.scenes` (seed 11,
  side view, pitch-up): a 2 mm tether running to the frame border at 70°, a flowing
  textured bed with two dark/bright patches larger than the robot, noise, 30 grey
  levels of contrast; 240 fps for 300 frames, 1000 fps for 1,800 (the scene's camera
  re-centred in a 1280×720 frame).

For each clip, ``repeats`` rounds run interleaved, after one untimed warm-up of each:

* **decode only**: ``cv2.VideoCapture`` ``grab()``/``retrieve()`` over every frame,
  converted to grey (``cvtColor``), nothing else, in this process;
* **in-process**: ``trackkit.vision.track.track_video`` on the same file (imports
  already paid);
* **fresh CLI**: ``python -m trackkit track CLIP --view side --px-per-mm S --json``
  in a new process (what a CLI user pays: interpreter start, imports, decoder start-up,
  tracking, the metrics document); its peak resident memory (``wait4``: the largest
  of the process and its decoder child) and CPU seconds are recorded too.

It prints per clip the median wall times, the frame rates, the ratios to decode-only
(the issue's target: the fresh CLI process >= 0.8 on 300- and 1,800-frame clips and on
hard scenes, on 2 cores), the CPU seconds of the CLI (with its decoder) and of
decode-only (a check on a loaded machine, where wall times follow the other
processes' load), the CLI's peak memory, and
the in-process track's reference-point error against the clip's ground truth.

It ends with the same numbers as a markdown table (benchmarks/results/bench_track.md).
``--compare TREE`` also runs the fresh CLI of another source tree (a checkout of main) in
the same interleaved rounds: an A/B measured side by side under the same load.

Run: ``python benchmarks/bench_track.py [--clips DIR] [--only clean_300,hard_1800] [--repeats R]
[--compare TREE] [--json FILE]``.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import cv2
import numpy as np
import pandas as pd

from trackkit.config import load_robot
from trackkit.vision.render import Camera, Nuisances, render_side_video
from trackkit.vision.scenes import random_scene, render_scene
from trackkit.vision.track import TrackOptions, track_video

ROOT = Path(__file__).resolve().parents[1]
CLIPS = ("clean_300", "clean_1800", "hard_300", "hard_1800")
SIZE = (1280, 720)


def make_clean(path: Path, frames: int) -> tuple[pd.DataFrame, float]:
    """The bundled side-view leap at 240 fps filling a 1280×720 frame: ``frames`` frames; (truth, px/mm)."""
    sys.path.insert(0, str(ROOT / "datasets"))
    import make_videos  # type: ignore[import-not-found]  # datasets/, put on the path above

    tr = make_videos.side_trajectory()
    tr["t_s"] = tr["t_s"] * frames / 149.0  # the same path, slowed to fill ``frames`` frames at 240 fps
    gt = render_side_video(
        tr, load_robot(), path, fps=240.0, px_per_mm=1.85, size=SIZE, nuisances=Nuisances(), seed=1
    )
    return gt, 1.85


def hard_scene(frames: int):
    """The hard scene (see the module notes), its camera re-centred in a 1280×720 frame."""
    sc = random_scene(
        11,
        view="side",
        n_frames=frames,
        motion="pitch_up",
        fps=240.0 if frames <= 300 else 1000.0,
        px_per_mm=1.85,
        clean=True,
        tether_mm=2.0,
        tether_dir_deg=70.0,
        tether_length_mm=0.0,
        background="flow",
        texture_gl=10.0,
        flow_px_frame=1.0,
        patches=2,
        codec="mp4v",
        noise_gl=3.0,
        contrast_gl=30.0,
        max_size=SIZE,
    )
    cam = sc.camera
    dx, dy = (SIZE[0] - cam.width) // 2, (SIZE[1] - cam.height) // 2
    big = Camera(cam.px_per_mm, cam.ox + dx, cam.oy + dy, *SIZE)
    truth = sc.truth.copy()
    truth["x_px"] += dx
    truth["y_px"] += dy
    return dataclasses.replace(sc, camera=big, truth=truth, waterline_px=big.oy)


def clip(folder: Path, name: str) -> tuple[Path, pd.DataFrame, float]:
    """The clip ``name`` in ``folder`` (rendered if missing), its truth and its scale (px/mm)."""
    kind, frames = name.split("_")
    video = folder / f"{name}.mp4"
    truth_csv = folder / f"{name}_bench_truth.csv"
    if not (video.exists() and truth_csv.exists()):
        t0 = time.perf_counter()
        if kind == "clean":
            gt, scale = make_clean(video, int(frames))
        else:
            sc = render_scene(hard_scene(int(frames)), video)
            gt, scale = sc.truth, sc.px_per_mm
        gt.assign(px_per_mm=scale).to_csv(truth_csv, index=False)
        print(f"rendered {name}: {len(gt)} frames in {time.perf_counter() - t0:.1f} s", flush=True)
    gt = pd.read_csv(truth_csv)
    return video, gt, float(gt["px_per_mm"].iloc[0])


def decode_only(path: Path) -> tuple[float, float]:
    """(wall s, CPU s) of a plain grab/retrieve loop converting every frame to grey."""
    start, cpu = time.perf_counter(), time.process_time()
    cap = cv2.VideoCapture(str(path))
    while cap.grab():
        ok, img = cap.retrieve()
        if not ok:
            break
        cv2.cvtColor(img, cv2.COLOR_BGR2GRAY)
    cap.release()
    return time.perf_counter() - start, time.process_time() - cpu


def in_process(path: Path, scale: float):
    start = time.perf_counter()
    res = track_video(path, TrackOptions(view="side", px_per_mm=scale), load_robot())
    return time.perf_counter() - start, res


def fresh_cli(path: Path, scale: float, tree: Path = ROOT) -> tuple[float, float, float]:
    """(wall s, CPU s, peak RSS MB) of a fresh ``python -m trackkit track ... --json`` process.

    ``tree``: the source tree whose ``trackkit`` runs (this one, or another checkout for an A/B).
    CPU s: the process's threads and its decoder child (``wait4``).
    """
    env = {**os.environ, "PYTHONPATH": str(tree)}
    cmd = [sys.executable, "-m", "trackkit", "track", str(path), "--view", "side"]
    cmd += ["--px-per-mm", f"{scale:.6g}", "--json"]
    start = time.perf_counter()
    proc = subprocess.Popen(cmd, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, cwd=tree)
    _, status, ru = os.wait4(proc.pid, 0)
    wall = time.perf_counter() - start
    proc.returncode = os.waitstatus_to_exitcode(status)
    if proc.returncode != 0:
        raise SystemExit(f"{' '.join(cmd)}: exit status {proc.returncode}")
    return wall, ru.ru_utime + ru.ru_stime, ru.ru_maxrss / 1024.0


def bench_clip(folder: Path, name: str, repeats: int, compare: Path | None = None) -> dict:
    video, gt, scale = clip(folder, name)
    n = int(cv2.VideoCapture(str(video)).get(cv2.CAP_PROP_FRAME_COUNT))
    load = [os.getloadavg()[0]]
    decode_only(video)
    in_process(video, scale)
    fresh_cli(video, scale)
    if compare is not None:
        fresh_cli(video, scale, compare)
    dec, dec_cpu, trk, cli, cpu, rss = [], [], [], [], [], []
    other: list[tuple[float, float, float]] = []
    res = None
    for _ in range(repeats):
        w, c = decode_only(video)
        dec.append(w)
        dec_cpu.append(c)
        dt, res = in_process(video, scale)
        trk.append(dt)
        w, c, m = fresh_cli(video, scale)
        cli.append(w)
        cpu.append(c)
        rss.append(m)
        if compare is not None:
            other.append(fresh_cli(video, scale, compare))
    load.append(os.getloadavg()[0])
    assert res is not None, "repeats must be at least 1"
    d = res.trial.data
    k = d["frame"].to_numpy(int)
    gx, gy = gt["x_px"].to_numpy()[k], gt["y_px"].to_numpy()[k]
    err = np.hypot(d["x_px"].to_numpy() - gx, d["y_px"].to_numpy() - gy)
    ok = d["flag"].to_numpy() == "ok"
    med = {key: statistics.median(v) for key, v in (("decode", dec), ("track", trk), ("cli", cli))}
    extra = {}
    if other:
        extra = {
            "compare_cli_s": statistics.median(o[0] for o in other),
            "compare_cli_cpu_s": statistics.median(o[1] for o in other),
            "compare_peak_rss_mb": max(o[2] for o in other),
        }
        extra["ratio_compare_cli"] = med["decode"] / extra["compare_cli_s"]
    return {
        "clip": name,
        "frames": n,
        "decode_s": med["decode"],
        "in_process_s": med["track"],
        "cli_s": med["cli"],
        "ratio_in_process": med["decode"] / med["track"],
        "ratio_cli": med["decode"] / med["cli"],
        "decode_cpu_s": statistics.median(dec_cpu),
        "cli_cpu_s": statistics.median(cpu),
        "cli_peak_rss_mb": max(rss),
        "runs": {"decode_s": dec, "in_process_s": trk, "cli_s": cli, "compare_cli_s": [o[0] for o in other]},
        "load_average": load,
        **extra,
        "frames_ok": int(ok.sum()),
        "median_err_px": float(np.nanmedian(err[ok])) if ok.any() else float("nan"),
        "p95_err_px": float(np.nanpercentile(err[ok], 95)) if ok.any() else float("nan"),
    }


def markdown_table(rows: list[dict], compare: Path | None = None) -> str:
    """The issue's table: fresh CLI against decode-only per clip (and --compare's), CPU s and load."""
    head = "| clip | frames | decode-only s (CPU s) | fresh CLI s (CPU s) | **ratio** | peak RSS MB |"
    rule = "|---|---|---|---|---|---|"
    if compare is not None:
        head += f" {compare.name} CLI s (CPU s) | {compare.name} ratio |"
        rule += "---|---|"
    head += " in-process ratio | load average (start, end) |"
    rule += "---|---|"
    lines = [head, rule]
    for r in rows:
        line = (
            f"| {r['clip']} | {r['frames']} | {r['decode_s']:.2f} ({r['decode_cpu_s']:.2f}) | "
            f"{r['cli_s']:.2f} ({r['cli_cpu_s']:.2f}) | **{r['ratio_cli']:.2f}** | "
            f"{r['cli_peak_rss_mb']:.0f} |"
        )
        if compare is not None:
            cs, cc = r["compare_cli_s"], r["compare_cli_cpu_s"]
            line += f" {cs:.2f} ({cc:.2f}) | {r['ratio_compare_cli']:.2f} |"
        lo, hi = r["load_average"]
        line += f" {r['ratio_in_process']:.2f} | {lo:.1f}, {hi:.1f} |"
        lines.append(line)
    return "\n".join(lines)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--clips", type=Path, default=None, help="Folder to keep the rendered clips in (reused).")
    ap.add_argument("--only", default=",".join(CLIPS), help=f"Comma-separated subset of {', '.join(CLIPS)}.")
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--json", type=Path, default=None, help="Also write the results to this JSON file.")
    ap.add_argument(
        "--compare",
        type=Path,
        default=None,
        help="Another source tree (e.g. a checkout of main): its fresh CLI runs interleaved too (an A/B).",
    )
    args = ap.parse_args()
    if args.compare is not None and not (args.compare / "trackkit" / "__init__.py").is_file():
        raise SystemExit(f"--compare: expected a source tree holding trackkit/, found {args.compare}")
    names = [s for s in args.only.split(",") if s]
    bad = sorted(set(names) - set(CLIPS))
    if bad:
        raise SystemExit(f"--only: expected names among {', '.join(CLIPS)}, found {', '.join(bad)}")
    with tempfile.TemporaryDirectory() as tmp:
        folder = args.clips or Path(tmp)
        folder.mkdir(parents=True, exist_ok=True)
        rows = []
        print(f"{os.cpu_count()} CPUs, load average {os.getloadavg()[0]:.1f} at the start", flush=True)
        for name in names:
            r = bench_clip(folder, name, args.repeats, args.compare)
            rows.append(r)
            f = r["frames"]
            vs = ""
            if "compare_cli_s" in r:
                vs = (
                    f"; --compare's fresh CLI {r['compare_cli_s']:6.2f} s ({r['ratio_compare_cli']:.2f}x, "
                    f"CPU s {r['compare_cli_cpu_s']:.2f}, peak {r['compare_peak_rss_mb']:.0f} MB)"
                )
            print(
                f"{name:10s} {f:5d} frames: "
                f"decode-only {r['decode_s']:6.2f} s ({f / r['decode_s']:5.0f} fps), "
                f"in-process {r['in_process_s']:6.2f} s ({r['ratio_in_process']:.2f}x), "
                f"fresh CLI {r['cli_s']:6.2f} s ({r['ratio_cli']:.2f}x; "
                f"CPU s: {r['cli_cpu_s']:.2f} vs decode-only {r['decode_cpu_s']:.2f}, "
                f"peak {r['cli_peak_rss_mb']:.0f} MB); "
                f"ok {r['frames_ok']}/{f}, "
                f"error median {r['median_err_px']:.2f} px, p95 {r['p95_err_px']:.2f} px{vs}",
                flush=True,
            )
    print(
        f"load average {os.getloadavg()[0]:.1f} at the end; medians of {args.repeats} interleaved runs; "
        "ratio = decode-only time / tracking time (target >= 0.80)\n"
    )
    print(markdown_table(rows, args.compare))
    if args.json is not None:
        args.json.write_text(json.dumps(rows, indent=1) + "\n", encoding="utf-8")


if __name__ == "__main__":
    main()
