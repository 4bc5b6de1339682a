"""Benchmark: the background/foreground stage on the nuisances it targets, scene by scene.

For each group of seeded scenes (:func:`trackkit.vision.scenes.random_scene`, side
and top views alternating, otherwise clean: the contrast, polarity, sensor noise
and codec drawn from the seed) with one nuisance switched on and drawn widely:

* ``clean``: nothing else;
* ``flow``: a flowing textured stream bed (texture 3–25 grey levels, 0.2–3 px/frame);
* ``flicker``: global lighting flicker (±10–30 %, period 2–12 frames);
* ``split``: a background step across the frame of 2.5–4 times the robot's contrast
  (the robot is darker than one side and brighter than the other: polarity by region);
* ``patches``: a static textured bed with dark and bright patches larger than the robot;
* ``slow``: a target that travels less than about 1 BL over the clip (1000 fps);

it renders the scene, tracks it in this process with the options given correctly
(the scorecard's :func:`track_scene`) and prints per group: frames with a position,
the median and p95 position error over them (px), and the **wrong-lock frames flagged
ok** (error > half a body length, flag ``ok``). ``--polarity`` tracks with that
polarity instead of the default.

Before/after on the same seeds: run it with ``PYTHONPATH`` set to the two checkouts,
e.g. ``PYTHONPATH=../main python benchmarks/bench_foreground.py`` and
``PYTHONPATH=$PWD python benchmarks/bench_foreground.py``. The background's cost
against one decode pass: ``--cost VIDEO``.

Run: ``python benchmarks/bench_foreground.py [--n 6] [--seed 2000] [--frames 90] [--groups flow,slow]``.
"""

from __future__ import annotations

import argparse
import json
import math
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from trackkit.config import load_robot
from trackkit.vision.scenes import RANGES, VIEWS, draw_settings, random_scene, render_scene


def _u(rng: np.random.Generator, key: str) -> float:
    lo, hi = RANGES[key]
    return float(rng.uniform(lo, hi))


def group_overrides(group: str, seed: int, view: str) -> dict:
    """The scene overrides of one group for one seed (clean apart from the targeted nuisance)."""
    _, _, _, _, drawn = draw_settings(seed, view)
    rng = np.random.default_rng([seed, 77])
    base = {
        "contrast_gl": drawn.contrast_gl,
        "polarity": drawn.polarity,
        "noise_gl": drawn.noise_gl,
        "codec": drawn.codec,
        "quality": drawn.quality,
    }
    if group == "clean":
        return base
    if group == "flow":
        return {
            **base,
            "background": "flow",
            "texture_gl": _u(rng, "texture_gl"),
            "flow_px_frame": _u(rng, "flow_px_frame"),
            "flow_dir_deg": float(rng.uniform(0, 360)),
        }
    if group == "flicker":
        return {
            **base,
            "flicker": _u(rng, "flicker"),
            "flicker_period_frames": _u(rng, "flicker_period_frames"),
        }
    if group == "split":
        return {
            **base,
            "split_gl": drawn.contrast_gl * _u(rng, "split_contrasts"),
            "split_dir_deg": float(rng.uniform(0, 360)),
        }
    if group == "patches":
        return {
            **base,
            "background": "static",
            "texture_gl": _u(rng, "texture_gl"),
            "patches": int(rng.integers(1, 5)),
            "patch_gain": _u(rng, "patch_gain"),
        }
    if group == "slow":
        return {**base, "fps": 1000.0, "motion": "swim"}
    raise SystemExit(f"unknown group {group!r}")


GROUPS = ("clean", "flow", "flicker", "split", "patches", "slow")


def track_once(scene, robot, polarity: str | None) -> tuple[np.ndarray, np.ndarray]:
    """Position errors (px, NaN without a position) and flags of one rendered scene."""
    from trackkit.vision.track import track_video

    opts = scene.track_options(**({"polarity": polarity} if polarity else {}))
    try:
        data = track_video(scene.path, opts, robot).trial.data
    except Exception as exc:  # a failed run has no position in any frame
        print(f"  seed {scene.seed}: {type(exc).__name__}: {str(exc).splitlines()[0]}", file=sys.stderr)
        return np.full(scene.n_frames, np.nan), np.full(scene.n_frames, "error", object)
    truth = scene.truth.set_index("frame")
    d = data.set_index("frame").reindex(truth.index)
    err = np.hypot(d["x_px"].to_numpy(float) - truth["x_px"], d["y_px"].to_numpy(float) - truth["y_px"])
    return np.asarray(err, float), d["flag"].fillna("missing").to_numpy(object)


def run_group(group: str, args, robot, folder: Path) -> dict:
    errs, flags, wrong, meds = [], [], 0, []
    for i in range(args.n):
        seed = args.seed + i
        view = VIEWS[i % 2]
        over = group_overrides(group, seed, view)
        scene = random_scene(seed, view, args.frames, max_size=(640, 400), robot=robot, clean=True, **over)
        scene = render_scene(scene, folder, robot)
        e, f = track_once(scene, robot, args.polarity)
        bl_px = robot.body.length_mm * scene.px_per_mm
        wrong += int(np.sum(np.isfinite(e) & (e > 0.5 * bl_px) & (f == "ok")))
        errs.append(e)
        flags.append(f)
        fin = e[np.isfinite(e)]
        meds.append(float(np.median(fin)) if len(fin) else math.nan)
    e = np.concatenate(errs)
    fin = e[np.isfinite(e)]
    return {
        "group": group,
        "scenes": args.n,
        "frames": int(len(e)),
        "frames_with_position": int(len(fin)),
        "median_px": float(np.median(fin)) if len(fin) else math.nan,
        "p95_px": float(np.percentile(fin, 95)) if len(fin) else math.nan,
        "wrong_lock_ok_frames": wrong,
        "scene_medians_px": [round(m, 2) for m in meds],
    }


def cost(video: Path, repeats: int) -> None:
    """The whole-video background's cost against one decode pass of the same file (medians, interleaved)."""
    from trackkit.vision.foreground import BackgroundModel, sample_frames
    from trackkit.vision.source import VideoSource, _open

    src = VideoSource(video)
    dec, smp, stat = [], [], []
    for _ in range(repeats):
        cap = _open(src.cv_path, luma=src.luma)
        t = time.perf_counter()
        while cap.grab():
            cap.retrieve()
        dec.append(time.perf_counter() - t)
        cap.release()
        t = time.perf_counter()
        frames = sample_frames(video)
        smp.append(time.perf_counter() - t)
        t = time.perf_counter()
        BackgroundModel.from_frames(frames, len(frames))
        stat.append(time.perf_counter() - t)
    d, s, m = (statistics.median(v) for v in (dec, smp, stat))
    print(
        f"{video.name}: {src.container_frames} frames {src.width}x{src.height}; decode pass {d:.2f} s; "
        f"sampling {len(frames)} frames {s:.3f} s ({s / d:.1%} of it); statistics {m:.3f} s ({m / d:.1%}); "
        f"together {(s + m) / d:.1%} (medians of {repeats})"
    )


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=6, help="scenes per group (side and top alternating)")
    ap.add_argument("--seed", type=int, default=2000, help="first seed")
    ap.add_argument("--frames", type=int, default=90, help="frames per scene")
    ap.add_argument("--groups", default=",".join(GROUPS), help="comma-separated groups")
    ap.add_argument("--polarity", default=None, help="track with this polarity (default: the tracker's)")
    ap.add_argument("--json", type=Path, default=None, help="also write the results here")
    ap.add_argument("--cost", type=Path, default=None, help="only measure the background's cost on VIDEO")
    ap.add_argument("--repeats", type=int, default=3, help="repeats of --cost")
    args = ap.parse_args(argv)
    if args.cost:
        cost(args.cost, args.repeats)
        return 0
    import trackkit

    print(f"trackkit from {Path(trackkit.__file__).parent}", file=sys.stderr)
    robot = load_robot()
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for group in args.groups.split(","):
            t0 = time.perf_counter()
            rec = run_group(group, args, robot, Path(tmp))
            rec["wall_s"] = round(time.perf_counter() - t0, 1)
            rows.append(rec)
            print(
                f"{group:8s} frames with position {rec['frames_with_position']:4d}/{rec['frames']}  "
                f"median {rec['median_px']:.2f} px  p95 {rec['p95_px']:.2f} px  "
                f"wrong-lock ok {rec['wrong_lock_ok_frames']}  scene medians {rec['scene_medians_px']}",
                flush=True,
            )
    if args.json:
        args.json.write_text(json.dumps(rows, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
