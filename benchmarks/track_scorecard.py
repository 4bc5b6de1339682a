"""Scorecard: the current tracker on seeded random scenes, per nuisance.

Draws ``--n`` scenes with :func:`trackkit.vision.scenes.random_scene` (seeds
``--seed`` .. ``--seed + n − 1``, side and top views alternating, ``--frames``
frames each), renders each into a temporary folder with its drawn codec, tracks
it with the options given correctly (view, ``px_per_mm``, the water-line row, fps)
through :func:`track_scene` — the one place that calls the tracker — and compares
frame by frame with the exact ground truth (the body reference point, px).

Per scene: the median and 95th percentile of the position error over the frames
that have a position, the frames without one, the **wrong-lock frames flagged
ok** (error > half a body length and flag ``ok``: the issue's count), beside it the stricter
**near-lock frames flagged ok** (error > a tenth of a body length and > 5 px, flag ``ok``: a lock
on the robot's own shadow or a reflection that the half-length rule misses), and the leap / swim metrics
against the #5 tolerances (tests/test_track_video.py: leap height ±0.03 BL, leap
length ±0.05 BL, exit speed ±3 %, exit angle ±2°, max speed ±2 %; top view: max
speed ±2 %, max turn rate ±3 % (turns only), mean speed ±2 %). A metric the
truth has (finite) and the tracker does not counts as a miss.

Per nuisance (binned) a table row: scenes, the median and p95 of the pooled frame
errors, the worst scene (highest median) and its median, wrong-lock ok frames over
all frames, frames without a position, and metrics within tolerance. Targets of
issue #10: on every scene median ≤ 0.5 px and p95 ≤ 1.5 px, worst median ≤ 1 px,
zero wrong-lock ok frames.

Each tracking run is a child process killed after ``--timeout`` seconds (a hung
tracker is recorded as that scene's error); ``scenes.jsonl`` in ``--out`` grows by
one line a scene while the run goes on.

Writes ``scorecard.md`` and ``scorecard.json`` into ``--out`` (default
``./track_scorecard``) and prints the markdown. Keep ``--keep`` to leave the
rendered videos and truth files there too (to replay a failing scene with
``trackkit track``).

``--target blob`` scores ``--target blob`` instead, on the clutter scenes of
:func:`trackkit.vision.blob_scenes.random_blob_scene` (a ball, puck or diabolo over
brick walls, a board that flips the target's polarity, flicker, a person walking
behind, similar balls), tracked with ``--target blob --view side --waterline none
--fps F``: the truth is the target's centroid, a **wrong-lock frame** is one more
than two target diameters off and flagged ok (a near-lock frame: half a diameter), and the
per-nuisance table bins the blob nuisances (:data:`BLOB_BINS`); no metric is checked.

``--renderer shaded`` draws the same seeds' robot motions with the independent renderer
:mod:`trackkit.vision.render_shaded` (a shaded 3D hull, spinning propellers, a wavy water
line, shadows; none of the silhouette code the tracker fits) and bins its nuisances
(:data:`SHADED_BINS`); the tracker options are the same (the scene's view, scale, water line
and fps), and so are the truth definition and the wrong-lock rule.

Run: ``python benchmarks/track_scorecard.py [--n 60] [--seed 1000] [--frames 120] [--renderer shaded]``;
``python benchmarks/track_scorecard.py --target blob [--n 40] [--seed 100] [--frames 60]``.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import pandas as pd

from trackkit.atomic import atomic_path, to_json, write_json
from trackkit.config import Robot, load_robot
from trackkit.vision.blob_scenes import BACKDROPS, SHAPES, BlobScene, random_blob_scene, render_blob_scene
from trackkit.vision.render_shaded import ShadedScene, render_shaded, shaded_scene
from trackkit.vision.scenes import VIEWS, Scene, random_scene, render_scene

#: #5 tolerances: metric -> (kind, tolerance); "abs" in the metric's unit, "rel" a fraction.
TOLERANCES = {
    "side": {
        "leap_height_bl": ("abs", 0.03),
        "leap_length_bl": ("abs", 0.05),
        "exit_speed_m_s": ("rel", 0.03),
        "exit_angle_deg": ("abs", 2.0),
        "max_speed_bl_s": ("rel", 0.02),
    },
    "top": {
        "max_speed_bl_s": ("rel", 0.02),
        "max_turn_rate_deg_s": ("rel", 0.03),
        "mean_speed_bl_s": ("rel", 0.02),
    },
}

#: Nuisance -> bins: a list of (label, predicate on the scene's description dict).
BINS: dict[str, list[tuple[str, object]]] = {}


def _ranges(key: str, edges: list[float], off: bool = False) -> list[tuple[str, object]]:
    out: list[tuple[str, object]] = []
    if off:
        out.append(("off", lambda d, k=key: d[k] == 0))
    for lo, hi in zip(edges[:-1], edges[1:], strict=True):
        out.append((f"{lo:g}–{hi:g}", lambda d, k=key, lo=lo, hi=hi: d[k] != 0 and lo <= d[k] < hi))
    out[-1] = (out[-1][0], lambda d, k=key, lo=edges[-2], hi=edges[-1]: d[k] != 0 and lo <= d[k] <= hi)
    return out


def _onoff(key: str) -> list[tuple[str, object]]:
    return [("off", lambda d, k=key: not d[k]), ("on", lambda d, k=key: bool(d[k]))]


def _choices(key: str, values: tuple) -> list[tuple[str, object]]:
    return [(str(v), lambda d, k=key, v=v: d[k] == v) for v in values]


#: The bins both robot renderers share: the motion, the framing and the target's contrast.
COMMON_BINS: dict[str, list[tuple[str, object]]] = {
    "view": _choices("view", VIEWS),
    "motion": _choices("motion", ("swim", "pitch_up", "leap", "turn")),
    "travel_bl": _ranges("travel_bl", [0.0, 0.5, 1.0, 2.0, 99.0]),
    "px_per_mm": _ranges("px_per_mm", [0.0, 1.0, 1.5, 2.2, 3.01]),
    "fps": _ranges("fps", [60, 120, 250, 500, 1001]),
    "contrast_gl": _ranges("contrast_gl", [8, 15, 25, 40, 60.01]),
    "polarity": _choices("polarity", ("dark", "bright")),
}

BINS.update(
    {
        **COMMON_BINS,
        "background": _choices("background", ("plain", "static", "flow")),
        "patches": _onoff("patches"),
        "split_gl": _onoff("split_gl"),
        "gradient_gl": _ranges("gradient_gl", [0, 20, 40, 60.01]),
        "flicker": _ranges("flicker", [0.1, 0.2, 0.31], off=True),
        "tether_mm": _ranges("tether_mm", [1, 2, 3.01], off=True),
        "tether_steep": [
            ("no tether", lambda d: d["tether_mm"] == 0),
            ("steep (60–120°)", lambda d: d["tether_mm"] > 0 and 60 <= d["tether_dir_deg"] % 360 <= 120),
            ("other direction", lambda d: d["tether_mm"] > 0 and not 60 <= d["tether_dir_deg"] % 360 <= 120),
        ],
        "blur_subframes": [
            ("1", lambda d: d["blur_subframes"] <= 1),
            ("2–4", lambda d: 2 <= d["blur_subframes"] <= 4),
            ("5–7", lambda d: d["blur_subframes"] >= 5),
        ],
        "defocus_px": _onoff("defocus_px"),
        "noise_gl": _ranges("noise_gl", [0, 2, 4, 8.01]),
        "codec": _choices("codec", ("mp4v", "MJPG", "FFV1")),
        "glare": _onoff("glare"),
        "debris": _onoff("debris"),
        "bubbles": _onoff("bubbles"),
        "splash": _onoff("splash"),
        "meniscus": _onoff("meniscus"),
        "shake_px": _onoff("shake_px"),
        "distractors": _onoff("distractors"),
        "tether_length_mm": [
            ("no tether", lambda d: d["tether_mm"] == 0),
            ("to the border", lambda d: d["tether_mm"] > 0 and d["tether_length_mm"] == 0),
            ("loose end in view", lambda d: d["tether_mm"] > 0 and d["tether_length_mm"] > 0),
        ],
        "caustics": _onoff("caustics"),
    }
)


#: Blob-scene nuisance -> bins (``--target blob``).
BLOB_BINS: dict[str, list[tuple[str, object]]] = {
    "backdrop": _choices("backdrop", BACKDROPS),
    "shape": _choices("shape", SHAPES),
    "motion": _choices("motion", ("ballistic", "rail")),
    "diameter_px": _ranges("diameter_px", [8, 16, 30, 60.01]),
    "polarity": _choices("polarity", ("dark", "bright")),
    "contrast_gl": [
        ("< 25", lambda d: abs(d["target_gl"] - d["background_gl"]) < 25),
        ("25–50", lambda d: 25 <= abs(d["target_gl"] - d["background_gl"]) < 50),
        ("≥ 50", lambda d: abs(d["target_gl"] - d["background_gl"]) >= 50),
    ],
    "flicker": _ranges("flicker", [0.05, 0.15, 0.2501], off=True),
    "person": _onoff("person"),
    "balls": _onoff("balls"),
    "shading": _onoff("shading"),
    "blur_subframes": [
        ("1", lambda d: d["blur_subframes"] <= 1),
        ("2–6", lambda d: d["blur_subframes"] >= 2),
    ],
    "defocus_px": _onoff("defocus_px"),
    "noise_gl": _ranges("noise_gl", [0, 2, 4, 6.01]),
    "codec": _choices("codec", ("mp4v", "MJPG", "FFV1")),
}


#: Shaded-renderer nuisance -> bins (``--renderer shaded``).
SHADED_BINS: dict[str, list[tuple[str, object]]] = {
    **COMMON_BINS,
    "texture_gl": _onoff("texture_gl"),
    "specular": _onoff("specular"),
    "underside": _onoff("underside"),
    "roll_deg": [("0", lambda d: d["roll_deg"] == 0), ("≠ 0", lambda d: d["roll_deg"] != 0)],
    "tilt_deg": [("0", lambda d: d["tilt_deg"] == 0), ("≠ 0", lambda d: d["tilt_deg"] != 0)],
    "parallax_px": _ranges("parallax_px", [0.0, 0.5, 1.001], off=True),
    "rudder_wag_deg": _onoff("rudder_wag_deg"),
    "blur_subframes": [
        ("1", lambda d: d["blur_subframes"] <= 1),
        ("2–4", lambda d: 2 <= d["blur_subframes"] <= 4),
        ("5–7", lambda d: d["blur_subframes"] >= 5),
    ],
    "defocus_px": _onoff("defocus_px"),
    "noise_gl": _ranges("noise_gl", [0, 2, 4, 6.01]),
    "jpeg_quality": _onoff("jpeg_quality"),
    "codec": _choices("codec", ("mp4v", "MJPG", "FFV1")),
    "waves_mm": _onoff("waves_mm"),
    "refraction_mm": _onoff("refraction_mm"),
    "meniscus_gl": _onoff("meniscus_gl"),
    "haze": _onoff("haze"),
    "shadow": _onoff("shadow"),
    "shake_px": _onoff("shake_px"),
}


def _render(
    scene: Scene | BlobScene | ShadedScene, folder: Path, robot: Robot
) -> Scene | BlobScene | ShadedScene:
    """The scene's video and truth files, by the renderer that made the scene."""
    if isinstance(scene, BlobScene):
        return render_blob_scene(scene, folder)
    if isinstance(scene, ShadedScene):
        return render_shaded(scene, folder, robot)
    return render_scene(scene, folder, robot)


def track_scene(scene: Scene, path: Path, robot: Robot) -> tuple[pd.DataFrame, dict]:
    """Track one rendered scene with the current tracker; the only call into it.

    Returns the per-frame table (at least ``frame, x_px, y_px, flag``) and the metrics.
    """
    from trackkit.vision.track import track_video

    opts = scene.track_options()
    result = track_video(path, opts, robot)
    return result.trial.data, dict(result.metrics)


def metric_checks(scene: Scene | ShadedScene, measured: dict) -> dict[str, dict]:
    """Each toleranced metric the truth has: truth, measured, error, within tolerance."""
    out = {}
    for key, (kind, tol) in TOLERANCES[scene.view].items():
        if key == "max_turn_rate_deg_s" and scene.motion != "turn":
            continue  # a straight swim has no turn to measure (a relative tolerance of ~0 is meaningless)
        true = scene.metrics.get(key, math.nan)
        if not np.isfinite(true):
            continue
        got = measured.get(key, math.nan)
        got = math.nan if got is None else float(got)
        err = got - true
        limit = tol * abs(true) if kind == "rel" else tol
        out[key] = {
            "truth": true,
            "measured": got,
            "error": err,
            "tolerance": limit,
            "ok": bool(np.isfinite(err) and abs(err) <= limit),
        }
    return out


class TrackerFailed(RuntimeError):
    """The tracking child exited with an error; the message is its last stderr line."""


def _track_one(argv: list[str]) -> int:
    """Child process: rebuild scene ``seed`` (deterministic), track its video, write the result.

    A shaded scene's tracker options are those of this scene (the same seed's motion and framing)."""
    seed, view, frames, size, video, out = argv
    w, h = (int(v) for v in size.split("x"))
    robot = load_robot()
    if view == "blob":  # the blob scene of that seed, tracked as --target blob
        blob = random_blob_scene(int(seed), int(frames), max_size=(w, h))
        data, measured = track_scene(blob, Path(video), robot)  # type: ignore[arg-type]
    else:
        scene = random_scene(int(seed), view, int(frames), max_size=(w, h), robot=robot)
        data, measured = track_scene(scene, Path(video), robot)
    data[["frame", "x_px", "y_px", "flag"]].to_csv(f"{out}.csv", index=False)
    write_json(f"{out}.json", measured)
    return 0


def _track_isolated(
    scene: Scene | BlobScene | ShadedScene, video: Path, size: tuple[int, int], timeout_s: float
) -> tuple[pd.DataFrame, dict]:
    """:func:`track_scene` in a child process (own session) killed after ``timeout_s``: a hung
    tracker is a result of the scorecard, not the end of it."""
    out = video.with_suffix("")
    view = "blob" if isinstance(scene, BlobScene) else scene.view
    args = [str(scene.seed), view, str(scene.n_frames), f"{size[0]}x{size[1]}", str(video), str(out)]
    proc = subprocess.Popen(
        [sys.executable, __file__, "--track-one", *args],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,
    )
    try:
        _, err = proc.communicate(timeout=timeout_s)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)  # the child and its decoder process
        proc.communicate()
        raise TimeoutError(f"tracker still running after {timeout_s:g} s (killed)") from None
    if proc.returncode != 0:
        lines = [ln for ln in err.splitlines() if ln.strip() and "WARN" not in ln]
        raise TrackerFailed(lines[-1] if lines else f"tracker exit status {proc.returncode}")
    return pd.read_csv(f"{out}.csv"), json.loads(Path(f"{out}.json").read_text())


def score_scene(
    scene: Scene | BlobScene | ShadedScene,
    robot: Robot,
    folder: Path,
    size: tuple[int, int],
    timeout_s: float,
) -> dict:
    """Render, track (isolated, with a timeout) and score one scene; a tracker failure is recorded."""
    sc = _render(scene, folder, robot)
    assert sc.path is not None
    row = {**scene.describe(), "video": sc.path.name}
    if "ref_ambiguity_px" in sc.truth:  # shaded: how far the image's hull centroid is from the axis point
        row["ref_ambiguity_px"] = float(np.nanmedian(sc.truth["ref_ambiguity_px"]))
    t0 = time.perf_counter()
    try:
        data, measured = _track_isolated(sc, sc.path, size, timeout_s)
    except Exception as exc:  # the scorecard records every failure and goes on
        text = str(exc) if isinstance(exc, TrackerFailed) else f"{type(exc).__name__}: {exc}"
        row.update(error=text.splitlines()[0], track_s=time.perf_counter() - t0)
        row.update(errors_px=[math.nan] * scene.n_frames, flags=["error"] * scene.n_frames)
        row["metrics"] = _metric_checks(scene, {})  # every metric the truth has is missed
        return row
    row["track_s"] = time.perf_counter() - t0
    truth = sc.truth[["frame", "x_px", "y_px"]]  # a shaded scene's truth is complete once rendered
    got = truth[["frame"]].merge(data[["frame", "x_px", "y_px", "flag"]], on="frame", how="left")
    err = np.hypot(got["x_px"].to_numpy(float) - truth["x_px"], got["y_px"].to_numpy(float) - truth["y_px"])
    row["errors_px"] = [float(e) for e in err]
    row["flags"] = [str(f) if isinstance(f, str) else "missing" for f in got["flag"]]
    row["metrics"] = _metric_checks(scene, measured)
    return row


def _metric_checks(scene: Scene | BlobScene | ShadedScene, measured: dict) -> dict[str, dict]:
    """:func:`metric_checks` for a robot scene; a blob scene has none."""
    return {} if isinstance(scene, BlobScene) else metric_checks(scene, measured)


#: A frame flagged ok further off than this many px is a near lock whatever its scale (beside
#: the scale-relative limit: at 0.7 px/mm a tenth of a body length is only 4.6 px).
NEAR_LOCK_MIN_PX = 5.0


def _scene_summary(row: dict, wrong_px: float, near_px: float = math.inf) -> dict:
    """Per-scene numbers; a frame more than ``wrong_px`` off and flagged ok is a wrong lock, one
    more than ``near_px`` off (and more than :data:`NEAR_LOCK_MIN_PX`) and flagged ok a near lock
    (the stricter count: a lock on the robot's shadow or a reflection nearer than ``wrong_px``)."""
    err = np.asarray(row["errors_px"], float)
    flags = np.asarray(row["flags"])
    fin = np.isfinite(err)
    wrong_ok = int(np.sum(fin & (err > wrong_px) & (flags == "ok")))
    near_ok = int(np.sum(fin & (err > max(near_px, NEAR_LOCK_MIN_PX)) & (flags == "ok")))
    mets = row["metrics"]
    return {
        "median_px": float(np.median(err[fin])) if fin.any() else math.nan,
        "p95_px": float(np.percentile(err[fin], 95)) if fin.any() else math.nan,
        "frames": int(len(err)),
        "frames_without_position": int(np.sum(~fin)),
        "frames_ok": int(np.sum(flags == "ok")),
        "wrong_lock_ok_frames": wrong_ok,
        "near_lock_ok_frames": near_ok,
        "metrics_ok": int(sum(m["ok"] for m in mets.values())),
        "metrics_checked": int(len(mets)),
        "meets_position_targets": bool(fin.all() and np.median(err) <= 0.5 and np.percentile(err, 95) <= 1.5),
    }


def metric_table(rows: list[dict]) -> tuple[dict, str]:
    """Per #5 metric: checked, within tolerance, not measured, and the median error of the measured
    (relative metrics in %, the others in their unit); JSON-able dict and markdown."""
    out: dict[str, dict] = {}
    for key in dict.fromkeys(k for view in TOLERANCES.values() for k in view):
        checks = [r["metrics"][key] for r in rows if key in r.get("metrics", {})]
        if not checks:
            continue
        rel = any(TOLERANCES[v].get(key, ("abs",))[0] == "rel" for v in TOLERANCES)
        errs = [c["error"] / abs(c["truth"]) * (100.0 if rel else 1.0) for c in checks
                if c["error"] is not None and np.isfinite(c["error"])]  # fmt: skip
        out[key] = {
            "checked": len(checks),
            "within_tolerance": sum(bool(c["ok"]) for c in checks),
            "not_measured": len(checks) - len(errs),
            "median_error": float(np.median(errs)) if errs else math.nan,
            "median_abs_error": float(np.median(np.abs(errs))) if errs else math.nan,
            "error_unit": "%" if rel else ("deg" if key.endswith("_deg") else "BL"),
        }
    md = [
        "| metric | within tol. / checked | not measured | median error | median abs. error |",
        "|---|---|---|---|---|",
    ]
    for key, m in out.items():
        unit = m["error_unit"]
        md.append(
            f"| {key} | {m['within_tolerance']} / {m['checked']} | {m['not_measured']} "
            f"| {_fmt(m['median_error'])} {unit} | {_fmt(m['median_abs_error'])} {unit} |"
        )
    return out, "\n".join(md)


def _fmt(x: float, nd: int = 2) -> str:
    return "—" if not np.isfinite(x) else f"{x:.{nd}f}"


def tables(rows: list[dict], bins_by_name: dict | None = None) -> tuple[dict, str]:
    """Per-nuisance binned tables (JSON-able dict and markdown); ``bins_by_name``: :data:`BINS` by default."""
    out: dict[str, list[dict]] = {}
    md = []
    for name, bins in (BINS if bins_by_name is None else bins_by_name).items():
        lines = [
            f"### {name}",
            "",
            "| bin | scenes | median px | p95 px | worst scene (median px) | wrong-lock ok frames "
            "| near-lock ok | frames without position | metrics within tol. |",
            "|---|---|---|---|---|---|---|---|---|",
        ]
        out[name] = []
        for label, pred in bins:
            sel = [r for r in rows if pred(r)]
            if not sel:
                continue
            err = np.concatenate([np.asarray(r["errors_px"], float) for r in sel])
            fin = err[np.isfinite(err)]
            worst = max(
                sel, key=lambda r: math.inf if not np.isfinite(r["s"]["median_px"]) else r["s"]["median_px"]
            )
            rec = {
                "bin": label,
                "scenes": len(sel),
                "median_px": float(np.median(fin)) if len(fin) else math.nan,
                "p95_px": float(np.percentile(fin, 95)) if len(fin) else math.nan,
                "worst_seed": worst["seed"],
                "worst_view": worst.get("view"),
                "worst_median_px": worst["s"]["median_px"],
                "wrong_lock_ok_frames": sum(r["s"]["wrong_lock_ok_frames"] for r in sel),
                "near_lock_ok_frames": sum(r["s"]["near_lock_ok_frames"] for r in sel),
                "frames": int(len(err)),
                "frames_without_position": int(np.sum(~np.isfinite(err))),
                "metrics_ok": sum(r["s"]["metrics_ok"] for r in sel),
                "metrics_checked": sum(r["s"]["metrics_checked"] for r in sel),
            }
            out[name].append(rec)
            lines.append(
                f"| {label} | {rec['scenes']} | {_fmt(rec['median_px'])} | {_fmt(rec['p95_px'])} "
                f"| {rec['worst_seed']} {rec['worst_view'] or ''} ({_fmt(rec['worst_median_px'])}) "
                f"| {rec['wrong_lock_ok_frames']} / {rec['frames']} | {rec['near_lock_ok_frames']} "
                f"| {rec['frames_without_position']} | {rec['metrics_ok']} / {rec['metrics_checked']} |"
            )
        md.append("\n".join(lines))
    return out, "\n\n".join(md)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=60, help="scenes (side and top alternating)")
    ap.add_argument("--seed", type=int, default=1000, help="first seed")
    ap.add_argument("--frames", type=int, default=None, help="frames per scene (robot 120, blob 60)")
    ap.add_argument("--max-size", default=None, help="largest frame, WxH (robot 960x540, blob 640x480)")
    ap.add_argument(
        "--target", choices=("robot", "blob"), default="robot", help="robot scenes, or blob clutter scenes"
    )
    ap.add_argument(
        "--renderer",
        choices=("scenes", "shaded"),
        default="scenes",
        help="robot scenes drawn by scenes.py, or by the shaded 3D renderer",
    )
    ap.add_argument("--out", type=Path, default=Path("track_scorecard"), help="folder for scorecard.md/.json")
    ap.add_argument("--keep", action="store_true", help="keep the rendered videos and truth files in --out")
    ap.add_argument(
        "--timeout", type=float, default=240.0, help="seconds before a tracking run counts as hung"
    )
    argv = sys.argv[1:] if argv is None else argv
    if argv[:1] == ["--track-one"]:
        return _track_one(argv[1:])
    args = ap.parse_args(argv)
    blob = args.target == "blob"
    args.frames = args.frames or (60 if blob else 120)
    args.max_size = args.max_size or ("640x480" if blob else "960x540")
    w, h = (int(v) for v in args.max_size.lower().split("x"))
    robot = load_robot()
    args.out.mkdir(parents=True, exist_ok=True)
    rows = []
    t_start = time.perf_counter()
    with tempfile.TemporaryDirectory() as tmp:
        folder = args.out / "scenes" if args.keep else Path(tmp)
        folder.mkdir(parents=True, exist_ok=True)
        for i in range(args.n):
            seed = args.seed + i
            scene: Scene | BlobScene | ShadedScene
            if blob:  # wrong lock: more than two target diameters off; near lock: half a diameter
                scene = random_blob_scene(seed, args.frames, max_size=(w, h))
                wrong_px, near_px = 2.0 * scene.diameter_px, 0.5 * scene.diameter_px
                what = f"blob {scene.nuisances.backdrop} {scene.nuisances.shape}"
            else:  # wrong lock: more than half a body length off; near lock: a tenth
                make = shaded_scene if args.renderer == "shaded" else random_scene
                scene = make(seed, VIEWS[i % 2], args.frames, max_size=(w, h), robot=robot)
                wrong_px = 0.5 * robot.body.length_mm * scene.px_per_mm
                near_px = 0.1 * robot.body.length_mm * scene.px_per_mm
                what = f"{scene.view} {scene.motion}"
            row = score_scene(scene, robot, folder, (w, h), args.timeout)
            row["s"] = _scene_summary(row, wrong_px, near_px)
            rows.append(row)
            with open(args.out / "scenes.jsonl", "a" if i else "w") as log:  # progress, one line a scene
                brief = {k: v for k, v in row.items() if k not in ("errors_px", "flags")}
                log.write(json.dumps(json.loads(to_json(brief))) + "\n")
            s = row["s"]
            print(
                f"[{i + 1}/{args.n}] seed {seed} {what}: "
                f"median {_fmt(s['median_px'])} px, "
                f"p95 {_fmt(s['p95_px'])}, wrong-lock ok {s['wrong_lock_ok_frames']}, "
                f"near-lock ok {s['near_lock_ok_frames']}, "
                f"metrics {s['metrics_ok']}/{s['metrics_checked']}"
                + (f", ERROR {row['error']}" if "error" in row else ""),
                file=sys.stderr,
            )
    per_bin, md_tables = tables(
        rows, BLOB_BINS if blob else SHADED_BINS if args.renderer == "shaded" else BINS
    )
    med = np.array([r["s"]["median_px"] for r in rows])
    worst = rows[int(np.nanargmax(np.where(np.isfinite(med), med, np.inf)))]
    tracked = [r for r in rows if np.isfinite(r["s"]["median_px"])]
    worst_tracked = max(tracked, key=lambda r: r["s"]["median_px"]) if tracked else worst
    summary = {
        "scenes": len(rows),
        "renderer": "blob_scenes" if blob else args.renderer,
        "frames_per_scene": args.frames,
        "first_seed": args.seed,
        "scenes_meeting_position_targets": sum(r["s"]["meets_position_targets"] for r in rows),
        "scenes_with_tracker_error": sum("error" in r for r in rows),
        "worst_scene": {
            "seed": worst["seed"],
            "view": worst.get("view"),
            "median_px": worst["s"]["median_px"],
        },
        "worst_tracked_scene": {
            "seed": worst_tracked["seed"],
            "view": worst_tracked.get("view"),
            "median_px": worst_tracked["s"]["median_px"],
        },
        "median_of_scene_medians_px": float(np.nanmedian(med)) if np.isfinite(med).any() else math.nan,
        "wrong_lock_ok_frames": sum(r["s"]["wrong_lock_ok_frames"] for r in rows),
        "near_lock_ok_frames": sum(r["s"]["near_lock_ok_frames"] for r in rows),
        "frames": sum(r["s"]["frames"] for r in rows),
        "metrics_ok": sum(r["s"]["metrics_ok"] for r in rows),
        "metrics_checked": sum(r["s"]["metrics_checked"] for r in rows),
        "per_metric": metric_table(rows)[0],
        "wall_s": time.perf_counter() - t_start,
    }
    md = (_blob_markdown if blob else _robot_markdown)(rows, summary, args, (w, h), md_tables)
    with atomic_path(args.out / "scorecard.md") as tmp:
        Path(tmp).write_text(md)
    write_json(args.out / "scorecard.json", {"summary": summary, "per_nuisance": per_bin, "scenes": rows})
    print(md)
    return 0


def _robot_markdown(rows: list[dict], summary: dict, args, size: tuple[int, int], md_tables: str) -> str:
    """The robot scorecard: summary, per-nuisance tables, per-scene lines."""
    w, h = size
    med = np.array([r["s"]["median_px"] for r in rows])
    worst = rows[int(np.nanargmax(np.where(np.isfinite(med), med, np.inf)))]
    tracked = [r for r in rows if np.isfinite(r["s"]["median_px"])]
    worst_tracked = max(tracked, key=lambda r: r["s"]["median_px"]) if tracked else worst
    scenes_md = [
        "| seed | view | motion | px/mm | fps | median px | p95 px | no position "
        "| wrong-lock ok | near-lock ok | metrics | note |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        s = r["s"]
        scenes_md.append(
            f"| {r['seed']} | {r['view']} | {r['motion']} | {r['px_per_mm']:.2f} | {r['fps']:g} "
            f"| {_fmt(s['median_px'])} | {_fmt(s['p95_px'])} | {s['frames_without_position']} "
            f"| {s['wrong_lock_ok_frames']} | {s['near_lock_ok_frames']} "
            f"| {s['metrics_ok']}/{s['metrics_checked']} "
            f"| {r.get('error', '')} |"
        )
    return "\n".join(
        [
            "# Tracking scorecard",
            "",
            f"{summary['scenes']} seeded scenes (seeds {args.seed}–{args.seed + args.n - 1}, "
            f"{args.frames} frames, at most {w}×{h}); targets: every scene median ≤ 0.5 px and p95 ≤ 1.5 px, "
            "worst median ≤ 1 px, no wrong-lock frame flagged ok (> 0.5 BL off).",
            "",
            "- scenes meeting the position targets: "
            f"{summary['scenes_meeting_position_targets']} / {len(rows)}",
            f"- worst scene: seed {worst['seed']} ({worst['view']}), "
            f"median {_fmt(worst['s']['median_px'])} px (— = no position at all); worst with positions: "
            f"seed {worst_tracked['seed']} ({worst_tracked['view']}), "
            f"median {_fmt(worst_tracked['s']['median_px'])} px",
            f"- median of the scene medians: {_fmt(summary['median_of_scene_medians_px'])} px",
            f"- wrong-lock frames flagged ok: {summary['wrong_lock_ok_frames']} / {summary['frames']}",
            f"- near-lock frames flagged ok (> 0.1 BL and > {NEAR_LOCK_MIN_PX:g} px off): "
            f"{summary['near_lock_ok_frames']}",
            f"- metrics within the #5 tolerances: {summary['metrics_ok']} / {summary['metrics_checked']}",
            f"- tracker errors (exceptions): {summary['scenes_with_tracker_error']}",
            "",
            "## Per metric (#5 tolerances)",
            "",
            metric_table(rows)[1],
            "",
            "## Per nuisance",
            "",
            md_tables,
            "",
            "## Per scene",
            "",
            "\n".join(scenes_md),
            "",
        ]
    )


def _blob_markdown(rows: list[dict], summary: dict, args, size: tuple[int, int], md_tables: str) -> str:
    """The ``--target blob`` scorecard: summary, per-nuisance tables, per-scene lines."""
    w, h = size
    lines = [
        "| seed | backdrop | shape | motion | diameter px | person | balls | flicker | fps | median px "
        "| p95 px | no position | ok frames | wrong-lock ok | near-lock ok | note |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        s = r["s"]
        lines.append(
            f"| {r['seed']} | {r['backdrop']} | {r['shape']} | {r['motion']} | {r['diameter_px']:.0f} "
            f"| {'yes' if r['person'] else ''} | {r['balls'] or ''} | {r['flicker']:.2f} | {r['fps']:.0f} "
            f"| {_fmt(s['median_px'])} | {_fmt(s['p95_px'])} | {s['frames_without_position']} "
            f"| {s['frames_ok']} | {s['wrong_lock_ok_frames']} | {s['near_lock_ok_frames']} "
            f"| {r.get('error', '')} |"
        )
    frames_ok = sum(r["s"]["frames_ok"] for r in rows)
    no_pos = sum(r["s"]["frames_without_position"] for r in rows)
    wt = summary["worst_tracked_scene"]
    return "\n".join(
        [
            "# Blob tracking scorecard (--target blob)",
            "",
            f"{summary['scenes']} seeded blob scenes (seeds {args.seed}–{args.seed + args.n - 1}, "
            f"{args.frames} frames, {w}×{h}); a wrong-lock frame is more than two target diameters "
            "off the truth and flagged ok (the hard requirement: none).",
            "",
            f"- wrong-lock frames flagged ok: {summary['wrong_lock_ok_frames']} / {summary['frames']}",
            f"- near-lock frames flagged ok (> half a diameter and > {NEAR_LOCK_MIN_PX:g} px off): "
            f"{summary['near_lock_ok_frames']}",
            f"- frames ok: {frames_ok}; frames without a position: {no_pos}",
            f"- median of the scene medians: {_fmt(summary['median_of_scene_medians_px'])} px",
            f"- worst tracked scene: seed {wt['seed']}, median {_fmt(wt['median_px'])} px",
            f"- tracker errors (exceptions): {summary['scenes_with_tracker_error']}",
            "",
            "## Per nuisance",
            "",
            md_tables,
            "",
            "## Per scene",
            "",
            "\n".join(lines),
            "",
        ]
    )


if __name__ == "__main__":
    raise SystemExit(main())
