"""Synthetic lab video of the robot at known poses, with the nuisances of real tanks.

:func:`render_side_video` and :func:`render_top_video` draw the robot's known
silhouette (:mod:`trackkit.vision.silhouette`: hull, propellers, rudder) at the
poses of a track (interpolated to the frame times), plus a trailing tether, and
write the video and return the ground truth of the **body reference point** (hull
outline centroid) per frame.

Drawing: each polygon is filled on a 4× supersampled patch with sub-pixel
vertices and averaged down (area coverage, anti-aliased); motion blur averages
the coverage over sub-exposures spread over ``exposure`` of the frame period,
centred on the frame time (the ground-truth time).

Nuisances (:class:`Nuisances`): lighting gradients and a vignette, a global
flicker, sensor noise, motion blur, lossy compression (the codec), the tether;
side view: water and air of different brightness, a meniscus band at the water
line drawn in front of the robot, water climbing the body where it pierces the
surface, lower contrast of the submerged part (partial emergence), splash
droplets at exit and re-entry and bubbles under water; top view: a textured
floor with moving caustics that also light the robot.

Image convention: origin at the top-left pixel's centre, y down. Side view:
``x_px = ox + s x_mm``, ``y_px = oy − s z_mm`` (``oy`` is the water line row);
top view: ``y_px = oy − s y_mm``. ``angle_deg`` is counter-clockwise on screen,
equal to the pitch (side) or heading (top).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
import numpy.typing as npt
import pandas as pd

from trackkit.atomic import atomic_path
from trackkit.config import Robot
from trackkit.constants import G_M_S2
from trackkit.errors import InputError
from trackkit.vision.silhouette import silhouette_mm

FOURCC = {".mp4": "mp4v", ".avi": "MJPG", ".mkv": "FFV1"}
_SS = 4  # supersampling factor
_SHIFT = 6  # sub-pixel bits for cv2 polygon vertices


@dataclass(frozen=True)
class Nuisances:
    """What makes the synthetic video hard; set a field to 0/False to switch it off.

    Attributes
    ----------
    noise_sigma : float
        Sensor noise, grey levels (Gaussian).
    blur_subframes : int
        Sub-exposures averaged for motion blur (1 = none).
    exposure : float
        Exposure time as a fraction of the frame period.
    gradient : float
        Peak-to-peak lighting gradient across the image, grey levels.
    flicker : float
        Relative amplitude of a global brightness flicker (7 Hz).
    tether_mm : float
        Length of the trailing tether (0 = none).
    splash : bool
        Droplets at exit and re-entry, bubbles under water (side view).
    meniscus : bool
        Meniscus band at the water line and water climbing the body (side view).
    caustics : float
        Relative amplitude of moving caustics on the floor and robot (top view).
    quality : int
        MJPG quality (other codecs use their defaults).
    """

    noise_sigma: float = 2.0
    blur_subframes: int = 5
    exposure: float = 0.5
    gradient: float = 40.0
    flicker: float = 0.03
    tether_mm: float = 250.0
    splash: bool = True
    meniscus: bool = True
    caustics: float = 0.15
    quality: int = 85


NO_NUISANCES = Nuisances(0.0, 1, 0.0, 0.0, 0.0, 0.0, False, False, 0.0, 100)


@dataclass(frozen=True)
class Camera:
    """Lab millimetres to image pixels: ``x_px = ox + s x``, ``y_px = oy - s (z or y)``."""

    px_per_mm: float
    ox: float
    oy: float
    width: int
    height: int

    def to_px(self, x_mm: npt.ArrayLike, v_mm: npt.ArrayLike) -> tuple[np.ndarray, np.ndarray]:
        """Image coordinates of lab points, scalars or arrays (v is z in the side view, y in the top view)."""
        return self.ox + self.px_per_mm * np.asarray(x_mm), self.oy - self.px_per_mm * np.asarray(v_mm)


def fit_camera(
    x_mm: np.ndarray, v_mm: np.ndarray, *, px_per_mm: float, size: tuple[int, int], margin_mm: float = 50.0
) -> Camera:
    """A camera that centres the track's bounding box (plus ``margin_mm``) in an image of ``size``.

    Examples
    --------
    >>> cam = fit_camera(np.array([0.0, 100.0]), np.array([0.0, 0.0]), px_per_mm=2.0, size=(400, 200))
    >>> cam.ox, cam.oy
    (100.0, 100.0)
    """
    w, h = size
    cx = 0.5 * (np.nanmin(x_mm) + np.nanmax(x_mm))
    cv = 0.5 * (np.nanmin(v_mm) + np.nanmax(v_mm))
    need_w = (np.nanmax(x_mm) - np.nanmin(x_mm) + 2 * margin_mm) * px_per_mm
    need_h = (np.nanmax(v_mm) - np.nanmin(v_mm) + 2 * margin_mm) * px_per_mm
    if need_w > w or need_h > h:
        raise InputError(
            f"render: expected the track to fit a {w}x{h} image at {px_per_mm:g} px/mm, "
            f"found it needs {need_w:.0f}x{need_h:.0f} px"
        )
    return Camera(px_per_mm, float(w / 2 - px_per_mm * cx), float(h / 2 + px_per_mm * cv), w, h)


def pose_polygons(
    polys: list[np.ndarray], x: float, y: float, angle_deg: float, cam: Camera
) -> list[np.ndarray]:
    """Body-frame mm polygons -> image px (y down) at pose (x, y in lab mm, angle ccw)."""
    a = math.radians(angle_deg)
    c, s = math.cos(a), math.sin(a)
    out = []
    for p in polys:
        lx = x + c * p[:, 0] - s * p[:, 1]
        ly = y + s * p[:, 0] + c * p[:, 1]
        px, py = cam.to_px(lx, ly)
        out.append(np.column_stack([px, py]))
    return out


#: The former private name, still imported by the tracker.
_transform = pose_polygons


def fill_convex(canvas: np.ndarray, polys_px: list[np.ndarray], value: int = 1) -> None:
    """Fill convex polygons exactly as :func:`~trackkit.vision.silhouette.fill_polygons`, faster.

    Same rule (a pixel is set iff its centre is inside: half-open spans ``xa <= x < xb``
    on each row centre, rows ``ceil(ymin) .. ceil(ymax) - 1``), but each row's span comes
    from the polygon's two y-monotone chains (``np.interp``) instead of testing every
    edge, and only the polygon's own columns are compared.

    Examples
    --------
    >>> c = np.zeros((20, 20), np.uint8)
    >>> fill_convex(c, [np.array([[2.0, 2.0], [12.0, 2.0], [12.0, 7.0], [2.0, 7.0]])])
    >>> int(c.sum())
    50
    """
    canvas[:] = 0
    h, w = canvas.shape
    for poly in polys_px:
        p = np.asarray(poly, dtype=float)
        ys = p[:, 1]
        r0 = max(int(math.ceil(ys.min())), 0)
        r1 = min(int(math.ceil(ys.max())), h)
        if r1 <= r0:
            continue
        n = len(p)
        top, bot = int(np.argmin(ys)), int(np.argmax(ys))
        rows = np.arange(r0, r1, dtype=float)
        spans = []
        for step in (1, -1):
            idx = (top + step * np.arange((step * (bot - top)) % n + 1)) % n
            cy, cx = ys[idx], p[idx, 0]
            # a horizontal first edge (flat top) is no edge of any row: start below it
            k = 0
            while k + 1 < len(cy) and cy[k + 1] <= cy[k]:
                k += 1
            spans.append(np.interp(rows, cy[k:], cx[k:]))
        left, right = np.minimum(*spans), np.maximum(*spans)
        c0 = max(int(math.floor(p[:, 0].min())), 0)
        c1 = min(int(math.ceil(p[:, 0].max())) + 1, w)
        if c1 <= c0:
            continue
        cols = np.arange(c0, c1)
        mask = (cols >= np.ceil(left)[:, None]) & (cols < np.ceil(right)[:, None])
        canvas[r0:r1, c0:c1][mask] = value


def coverage(polys_px: list[list[np.ndarray]], shape: tuple[int, int]) -> tuple[np.ndarray, tuple[int, int]]:
    """Average anti-aliased coverage of several poses' polygons (image px), on a tight patch.

    Returns the coverage patch (float32, 0..1) and its top-left corner (x0, y0).

    Examples
    --------
    >>> sq = [[np.array([[10.0, 10.0], [20.0, 10.0], [20.0, 15.0], [10.0, 15.0]])]]
    >>> cov, (x0, y0) = coverage(sq, (40, 40))
    >>> round(float(cov.sum()), 2)
    50.0
    """
    h, w = shape
    allp = np.vstack([p for pose in polys_px for p in pose])
    x0 = max(int(math.floor(allp[:, 0].min())) - 2, 0)
    y0 = max(int(math.floor(allp[:, 1].min())) - 2, 0)
    x1 = min(int(math.ceil(allp[:, 0].max())) + 3, w)
    y1 = min(int(math.ceil(allp[:, 1].max())) + 3, h)
    if x1 <= x0 or y1 <= y0:
        return np.zeros((0, 0), np.float32), (0, 0)
    pw, ph = x1 - x0, y1 - y0
    acc = np.zeros((ph * _SS, pw * _SS), np.float32)
    canvas = np.zeros_like(acc, dtype=np.uint8)
    for pose in polys_px:
        # pixel k spans [k - 0.5, k + 0.5] in image coords; supersampled centre of sub-pixel j is j + 0.5
        fill_convex(canvas, [(p - [x0, y0] + 0.5) * _SS - 0.5 for p in pose], 1)
        acc += canvas
    cov = cv2.resize(acc, (pw, ph), interpolation=cv2.INTER_AREA) / len(polys_px)
    return cov, (x0, y0)


def _interp_track(track: pd.DataFrame, cols: list[str], t: np.ndarray) -> dict[str, np.ndarray]:
    tt = track["t_s"].to_numpy(dtype=float)
    return {c: np.interp(t, tt, track[c].to_numpy(dtype=float)) for c in cols}


def _check_track(track: pd.DataFrame, cols: list[str]) -> None:
    missing = [c for c in cols if c not in track.columns]
    if missing:
        raise InputError(f"render: expected track columns {cols}, found {list(track.columns)}")
    t = track["t_s"].to_numpy(dtype=float)
    if len(t) < 2 or np.any(np.diff(t) <= 0):
        raise InputError("render: expected at least 2 samples with strictly increasing t_s")


def _frame_times(track: pd.DataFrame, fps: float) -> np.ndarray:
    t = track["t_s"].to_numpy(dtype=float)
    n = int(math.floor((t[-1] - t[0]) * fps + 1e-9)) + 1
    return t[0] + np.arange(n) / fps


class VideoFile:
    """Atomic video writer (codec from the file suffix)."""

    def __init__(self, path: str | Path, fps: float, size: tuple[int, int], quality: int):
        self.path = Path(path)
        code = FOURCC.get(self.path.suffix.lower())
        if code is None:
            raise InputError(
                f"{self.path}: expected a video file ending in {sorted(FOURCC)}, found {self.path.suffix!r}"
            )
        self._ctx = atomic_path(self.path)
        tmp = self._ctx.__enter__()
        self.writer = cv2.VideoWriter(str(tmp), cv2.VideoWriter.fourcc(*code), fps, size)
        if code == "MJPG":
            self.writer.set(cv2.VIDEOWRITER_PROP_QUALITY, quality)
        if not self.writer.isOpened():
            self._ctx.__exit__(None, None, None)
            raise InputError(f"{self.path}: OpenCV could not open a {code} writer")

    def write(self, gray: np.ndarray) -> None:
        self.writer.write(cv2.cvtColor(gray, cv2.COLOR_GRAY2BGR))

    def close(self, ok: bool = True) -> None:
        self.writer.release()
        if ok:
            self._ctx.__exit__(None, None, None)
        else:
            self._ctx.__exit__(RuntimeError, RuntimeError("render failed"), None)


def lighting_gradient(w: int, h: int, amp: float) -> np.ndarray:
    ys, xs = np.mgrid[0:h, 0:w].astype(np.float32)
    lin = amp * (0.5 - xs / max(w - 1, 1)) * 0.7 + amp * 0.3 * (0.5 - ys / max(h - 1, 1))
    r2 = ((xs - w / 2) / (0.75 * w)) ** 2 + ((ys - h / 2) / (0.75 * h)) ** 2
    return lin - 0.5 * amp * r2


@dataclass
class _Particle:
    t0: float
    x: float
    y: float
    vx: float
    vy: float
    r: float
    kind: str  # "drop" or "bubble"


def splash_particles(
    t: np.ndarray, x: np.ndarray, z: np.ndarray, rng: np.random.Generator
) -> list[_Particle]:
    """Droplets (mm, m/s) at each water-line crossing, and bubbles under water."""
    out: list[_Particle] = []
    above = z > 0
    for i in np.flatnonzero(np.diff(above.astype(int))):
        tc = float(t[i])
        xc = float(x[i])
        for _ in range(18):
            out.append(
                _Particle(
                    tc + rng.uniform(0, 0.04),
                    xc + rng.uniform(-25, 25),
                    rng.uniform(0, 3),
                    rng.uniform(-0.5, 0.5),
                    rng.uniform(0.3, 1.1),
                    rng.uniform(0.6, 1.6),
                    "drop",
                )
            )
        for _ in range(14):
            out.append(
                _Particle(
                    tc + rng.uniform(0, 0.06),
                    xc + rng.uniform(-30, 30),
                    -rng.uniform(5, 40),
                    rng.uniform(-0.03, 0.03),
                    rng.uniform(0.1, 0.25),
                    rng.uniform(0.8, 2.2),
                    "bubble",
                )
            )
    return out


def draw_particles(img: np.ndarray, parts: list[_Particle], t: float, cam: Camera) -> None:
    one = 1 << 4
    for p in parts:
        dt = t - p.t0
        if dt < 0:
            continue
        if p.kind == "drop":
            x = p.x + 1000 * p.vx * dt
            z = p.y + 1000 * (p.vy * dt - 0.5 * G_M_S2 * dt * dt)
            if z < 0 and dt > 0.01:
                continue
            value, fill = 85.0, -1
        else:
            if dt > 0.35:
                continue
            x = p.x + 1000 * p.vx * dt + 1.5 * math.sin(40 * dt)
            z = p.y + 1000 * p.vy * dt
            if z > -1:
                continue
            value, fill = 235.0, max(1, int(round(0.4 * p.r * cam.px_per_mm)))
        xp, yp = cam.to_px(x, z)
        r = max(p.r * cam.px_per_mm, 0.7)
        cv2.circle(
            img,
            (int(round(float(xp) * one)), int(round(float(yp) * one))),
            int(round(r * one)),
            value,
            fill,
            cv2.LINE_AA,
            4,
        )


def _tether(
    img: np.ndarray, tail_xy: np.ndarray, cam: Camera, length_mm: float, value: float, width_px: float
) -> None:
    """Tether along the tail's past path (newest first), ``length_mm`` long."""
    if length_mm <= 0 or len(tail_xy) < 2:
        return
    seg = np.hypot(*np.diff(tail_xy, axis=0).T)
    keep = np.searchsorted(np.cumsum(seg), length_mm) + 2
    pts = tail_xy[:keep]
    px, py = cam.to_px(pts[:, 0], pts[:, 1])
    one = 1 << 4
    poly = np.round(np.column_stack([px, py]) * one).astype(np.int32)
    cv2.polylines(img, [poly], False, value, max(1, int(round(width_px))), cv2.LINE_AA, 4)


def _tail_history(fn, t: float, length_mm: float, speed_floor_mm_s: float = 50.0, n: int = 200) -> np.ndarray:
    """Positions of the tail point going back in time (a path-following tether)."""
    span = length_mm / speed_floor_mm_s
    ts = t - np.linspace(0.0, span, n)
    return np.array([fn(tt) for tt in ts])


def _render(
    view: str,
    track: pd.DataFrame,
    robot: Robot,
    path: str | Path,
    *,
    fps: float,
    px_per_mm: float,
    size: tuple[int, int],
    camera: Camera | None,
    nuisances: Nuisances,
    seed: int,
) -> pd.DataFrame:
    vcol, acol = ("z_mm", "pitch_deg") if view == "side" else ("y_mm", "heading_deg")
    _check_track(track, ["t_s", "x_mm", vcol, acol])
    if fps <= 0 or px_per_mm <= 0:
        raise InputError(f"render: expected fps > 0 and px_per_mm > 0, found {fps}, {px_per_mm}")
    nz = nuisances
    rng = np.random.default_rng(seed)
    t_frames = _frame_times(track, fps)
    ttrack = track["t_s"].to_numpy(dtype=float)
    cols = ["x_mm", vcol, acol] + (["rudder_deg"] if "rudder_deg" in track else [])
    truth = _interp_track(track, cols, t_frames)
    cam = camera or fit_camera(truth["x_mm"], truth[vcol], px_per_mm=px_per_mm, size=size)
    w, h = cam.width, cam.height
    pose = _interp_track(track, cols, ttrack)

    def at(tt: float) -> tuple[float, float, float, float]:
        tt = min(max(tt, ttrack[0]), ttrack[-1])
        rud = float(np.interp(tt, ttrack, pose["rudder_deg"])) if "rudder_deg" in pose else 0.0
        return (
            float(np.interp(tt, ttrack, pose["x_mm"])),
            float(np.interp(tt, ttrack, pose[vcol])),
            float(np.interp(tt, ttrack, pose[acol])),
            rud,
        )

    polys_cache: dict[float, list[np.ndarray]] = {}

    def polys(rud: float) -> list[np.ndarray]:
        key = round(rud, 1)
        if key not in polys_cache:
            polys_cache[key] = silhouette_mm(robot, view, rudder_deg=key)
        return polys_cache[key]

    tail_x = robot.thrusters.x_mm - robot.rudder.length_mm

    def tail_point(tt: float) -> tuple[float, float]:
        x, v, a, _ = at(tt)
        ar = math.radians(a)
        return x + tail_x * math.cos(ar), v + tail_x * math.sin(ar)

    # static background
    base = np.full((h, w), 150.0, np.float32) + lighting_gradient(w, h, nz.gradient)
    rows = np.arange(h, dtype=np.float32)[:, None]
    if view == "side":
        water = rows >= cam.oy
        depth = np.clip((rows - cam.oy) / max(h - cam.oy, 1), 0, 1)
        base = np.where(water, 150.0 - 35.0 * depth, 205.0) + lighting_gradient(w, h, nz.gradient)
        base = base.astype(np.float32)
        robot_value_air, robot_value_water = 35.0, 70.0
        robot_map = np.broadcast_to(np.where(water, robot_value_water, robot_value_air), (h, w)).astype(
            np.float32
        )
    else:
        tex = cv2.GaussianBlur(rng.normal(0, 1, (h, w)).astype(np.float32), (0, 0), 9.0)
        base = base + 8.0 * tex / max(float(tex.std()), 1e-6)
        robot_map = np.full((h, w), 45.0, np.float32)
    parts = splash_particles(ttrack, pose["x_mm"], pose[vcol], rng) if (view == "side" and nz.splash) else []
    n_sub = max(1, nz.blur_subframes)
    offsets = (np.linspace(-0.5, 0.5, n_sub) if n_sub > 1 else np.zeros(1)) * nz.exposure / fps
    ys_c, xs_c = np.mgrid[0 : h // 4 + 1, 0 : w // 4 + 1].astype(np.float32) * 4.0
    out_rows = []
    video = VideoFile(path, fps, (w, h), nz.quality)
    ok = False
    try:
        for k, tf in enumerate(t_frames):
            frame = base.copy()
            # tether behind the robot
            if nz.tether_mm > 0:
                hist = _tail_history(tail_point, tf, nz.tether_mm)
                _tether(frame, hist, cam, nz.tether_mm, 95.0, max(1.0, 1.0 * px_per_mm))
            poses = []
            for dt in offsets:
                x, v, a, rud = at(tf + dt)
                poses.append(pose_polygons(polys(rud), x, v, a, cam))
            cov, (x0, y0) = coverage(poses, (h, w))
            ph, pw = cov.shape
            if ph and pw:
                sl = (slice(y0, y0 + ph), slice(x0, x0 + pw))
                frame[sl] = frame[sl] * (1 - cov) + robot_map[sl] * cov
            if parts:
                draw_particles(frame, parts, tf, cam)
            if view == "side" and nz.meniscus:
                draw_meniscus(frame, cam, cov, (x0, y0), rng)
            gain = 1.0 + nz.flicker * math.sin(2 * math.pi * 7.0 * tf)
            frame *= gain
            if view == "top" and nz.caustics > 0:
                frame *= caustics_gain(xs_c, ys_c, tf, nz.caustics, (w, h))
            if nz.noise_sigma > 0:
                frame += rng.normal(0.0, nz.noise_sigma, frame.shape).astype(np.float32)
            video.write(np.clip(frame + 0.5, 0, 255).astype(np.uint8))
            xp, yp = cam.to_px(truth["x_mm"][k], truth[vcol][k])
            row = {
                "frame": k,
                "t_s": float(tf - t_frames[0]),
                "x_px": float(xp),
                "y_px": float(yp),
                "angle_deg": float(truth[acol][k]),
                "x_mm": float(truth["x_mm"][k]),
                vcol: float(truth[vcol][k]),
                acol: float(truth[acol][k]),
            }
            out_rows.append(row)
        ok = True
    finally:
        video.close(ok)
    gt = pd.DataFrame(out_rows)
    gt.attrs["camera"] = cam
    return gt


def draw_meniscus(frame: np.ndarray, cam: Camera, cov: np.ndarray, corner: tuple[int, int], rng) -> None:
    """Dark band with a bright edge at the water line (in front of the robot); water climbing the body."""
    y = cam.oy
    iy = int(round(y))
    h = frame.shape[0]
    if not 1 <= iy < h - 2:
        return
    frame[iy - 1] = frame[iy - 1] * 0.55 + 235 * 0.45
    frame[iy] *= 0.7
    frame[iy + 1] *= 0.85
    x0, y0 = corner
    r = iy - y0
    if cov.size and 0 <= r < cov.shape[0]:
        cols = np.flatnonzero(cov[r] > 0.5)
        if len(cols):
            for xe, sgn in ((x0 + cols[0], -1), (x0 + cols[-1], 1)):
                hgt = 2.0 + 2.0 * cam.px_per_mm
                tri = np.array([[xe, iy], [xe + sgn * 2.5 * hgt, iy], [xe, iy - hgt]], np.float32)
                cv2.fillPoly(frame, [np.round(tri * 16).astype(np.int32)], 110.0, cv2.LINE_AA, 4)


def caustics_gain(xs: np.ndarray, ys: np.ndarray, t: float, amp: float, size: tuple[int, int]) -> np.ndarray:
    """Moving caustic gain field (1 + amp * pattern), computed at 1/4 resolution."""
    waves = ((0.045, 0.021, 3.1), (-0.017, 0.041, -2.3), (0.030, -0.035, 2.7))
    acc = np.zeros_like(xs)
    for kx, ky, wt in waves:
        acc += np.cos(kx * xs + ky * ys + wt * t)
    pattern = np.clip(acc - 1.0, 0, None) ** 2 / 4.0 - 0.1
    field = cv2.resize(pattern.astype(np.float32), size, interpolation=cv2.INTER_LINEAR)
    return 1.0 + amp * field


def render_side_video(
    track: pd.DataFrame,
    robot: Robot,
    path: str | Path,
    *,
    fps: float,
    px_per_mm: float,
    size: tuple[int, int] = (960, 480),
    camera: Camera | None = None,
    nuisances: Nuisances = Nuisances(),
    seed: int = 0,
) -> pd.DataFrame:
    """Render a side-view video of a track and return the per-frame ground truth.

    Parameters
    ----------
    track : DataFrame
        ``t_s``, ``x_mm``, ``z_mm`` (reference point; z up, 0 at the water line) and
        ``pitch_deg``; optional ``rudder_deg``. Interpolated linearly to frame times.
    robot : Robot
        Silhouette source.
    path : path-like
        ``.mp4`` (mp4v), ``.avi`` (MJPG) or ``.mkv`` (FFV1); written atomically.
    fps, px_per_mm : float
        Frame rate and scale.
    size : (width, height)
        Image size when ``camera`` is None (the track is centred, water line at ``oy``).
    camera : Camera, optional
        Explicit placement.
    nuisances : Nuisances
        See :class:`Nuisances`.
    seed : int
        Seed of every random nuisance.

    Returns
    -------
    DataFrame
        ``frame, t_s, x_px, y_px, angle_deg, x_mm, z_mm, pitch_deg`` per frame (t from 0);
        ``.attrs["camera"]`` holds the :class:`Camera` (the water line is row ``oy``).

    Examples
    --------
    >>> import tempfile, pathlib
    >>> from trackkit.config import load_robot
    >>> tr = pd.DataFrame({"t_s": [0.0, 0.1], "x_mm": [0.0, 50.0], "z_mm": [-60.0, -50.0],
    ...                    "pitch_deg": [10.0, 10.0]})
    >>> gt = render_side_video(tr, load_robot(), pathlib.Path(tempfile.mkdtemp()) / "a.avi",
    ...                        fps=50.0, px_per_mm=1.0, size=(320, 240))
    >>> len(gt), round(float(gt["x_px"].iloc[-1] - gt["x_px"].iloc[0]), 6)
    (6, 50.0)
    """
    return _render(
        "side",
        track,
        robot,
        path,
        fps=fps,
        px_per_mm=px_per_mm,
        size=size,
        camera=camera,
        nuisances=nuisances,
        seed=seed,
    )


def render_top_video(
    track: pd.DataFrame,
    robot: Robot,
    path: str | Path,
    *,
    fps: float,
    px_per_mm: float,
    size: tuple[int, int] = (640, 480),
    camera: Camera | None = None,
    nuisances: Nuisances = Nuisances(),
    seed: int = 0,
) -> pd.DataFrame:
    """Render a top-view video of a track (``t_s, x_mm, y_mm, heading_deg``, optional ``rudder_deg``).

    Same conventions as :func:`render_side_video`; returns ``frame, t_s, x_px, y_px,
    angle_deg, x_mm, y_mm, heading_deg``.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> from trackkit.config import load_robot
    >>> tr = pd.DataFrame({"t_s": [0.0, 0.1], "x_mm": [0.0, 30.0], "y_mm": [0.0, 0.0],
    ...                    "heading_deg": [0.0, 20.0]})
    >>> gt = render_top_video(tr, load_robot(), pathlib.Path(tempfile.mkdtemp()) / "b.avi",
    ...                       fps=50.0, px_per_mm=1.0, size=(320, 240))
    >>> list(gt.columns)[-3:]
    ['x_mm', 'y_mm', 'heading_deg']
    """
    return _render(
        "top",
        track,
        robot,
        path,
        fps=fps,
        px_per_mm=px_per_mm,
        size=size,
        camera=camera,
        nuisances=nuisances,
        seed=seed,
    )
