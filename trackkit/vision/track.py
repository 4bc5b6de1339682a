"""Track one target through a video: the body reference point, its orientation, and metrics.

Pipeline (one pass over the video, frames streamed):

1. **Background**: per-pixel median of frames spread over the whole video
   (:mod:`trackkit.vision.background`; ``resolved``: a slow target's ghost removed,
   :mod:`trackkit.vision.foreground`); water line given, detected in it (``auto``) or
   absent. With ``background="auto"`` (the default) :func:`track_video` runs again with
   the other hypotheses of :func:`background_hypotheses` only when a run fails its
   self-check (docs/foreground.md).
2. **Segmentation and association** (:mod:`trackkit.vision.segment`): each frame is
   opened with a disc of :func:`open_px_for` (a fraction of the body's width in px: the
   tether and splash are cut off), searched only in a window around the position predicted from the last two
   measurements (constant velocity); a component is accepted only within the gate
   ``max_speed_bl_s × size / fps`` (+ 10 % of the size) of the prediction, the size
   being the body length in px when the scale is known, else the region's length
   (once a tracklet's velocity is known, the prediction error is also bounded by half
   a size plus 30 % of its speed per frame: clutter that sits still cannot jump onto a
   passing target), and with an
   area within ×2 (and a length within ×3) of the running medians: never simply the largest blob, except to
   acquire the target (the largest component of the ROI). A target missed for more
   than ``max_gap`` frames is searched again in the whole ROI.
3. **Reference point**: ``--target blob``: the centroid of the soft-edged region.
   ``--target robot`` at a known scale: the silhouette aligned to the image around
   the pose of the region's moments (:mod:`trackkit.vision.refine`, ECC over x, y and
   the angle), in every frame where that fit succeeds with the track's nose; otherwise
   the region's centroid minus the known offset between the
   silhouette's segmented centroid and the hull centroid, rotated by the body
   angle. The offset is measured by running the same segmentation on clean
   renderings of the robot's silhouette (hull + propellers + rudder, from the robot
   config) at the video's scale (:func:`silhouette_offset`), so what the
   segmentation removes (a 1 mm top-view rudder, the tether) is accounted for.
4. **Orientation**: the principal axis of the region, unwrapped by continuity
   (never flipping); nose vs tail for the whole track by the sign of the third
   moment along the axis compared with the silhouette's (robot), or by the
   direction of motion (blob, and a robot whose shape vote is weak).
5. **Scale**: ``px_per_mm`` given or from a two-point calibration; else the robot's
   scale from the ratio of its measured second moment to the silhouette's, or (blob)
   lengths in body lengths only, with the body length in pixels = the median extent
   of the region along its axis (mm and m/s outputs are then NaN).
6. **Gaps**: runs of up to ``max_gap`` missed frames are interpolated linearly and
   flagged ``interpolated``; longer runs are flagged ``lost`` and split the track into
   ``segment``s; metrics use the longest segment. Frames whose region touches the
   image border are flagged ``edge``.
7. **Self-check** (:mod:`trackkit.vision.quality`): a per-frame shape-fit ``score``
   (robot: the silhouette's area and second moments at the scale, capped by the residual
   of the silhouette fitted to the image against its neighbours'; blob: the track's own);
   detections that do not fit or jump are dropped before step 6, so a wrong lock is
   ``lost``/``interpolated``, never ``ok``; a run ``verdict`` and warnings.
8. **Derivatives**: Savitzky–Golay (:mod:`trackkit.analysis.kinematics`) per segment;
   the window is in the trial metadata and the metric definitions.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import statistics
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, NamedTuple

import cv2
import numpy as np
import pandas as pd

from trackkit.analysis.kinematics import Smoother, auto_smoother, kinematics, speed_noise_warning
from trackkit.analysis.leap import side_metrics
from trackkit.analysis.swim import top_metrics
from trackkit.config import Robot
from trackkit.errors import InputError
from trackkit.trial import Trial, make_trial
from trackkit.vision import blobchoice, shadow
from trackkit.vision.background import buffer_frames, detect_waterline, median_background
from trackkit.vision.calibrate import read_calibration
from trackkit.vision.compact import EDGE_FACTOR, compact_score
from trackkit.vision.foreground import (
    BackgroundModel,
    frame_gain,
    sample_frames,
    signed_contrast,
)
from trackkit.vision.junction import junction_consistent
from trackkit.vision.quality import (
    POOR_FIT,
    SCORE_MIN,
    SIGMA_BLOB,
    SIGMA_ROBOT,
    RunFacts,
    ShapeModel,
    fit_residual_scores,
    jump_outliers,
    principal_moments,
    run_warnings,
    shape_scores,
    short_runs,
    waterline_spans_frame,
)
from trackkit.vision.refine import PoseFit, fit_pose
from trackkit.vision.segment import (
    BLUR_KSIZE,
    BLUR_PX,
    Blob,
    Candidates,
    candidates,
    disc,
    measure,
)
from trackkit.vision.sequence import open_source
from trackkit.vision.shape import footprint, silhouette_polygons
from trackkit.vision.silhouette import BoundedCache, shape_key, silhouette_moments

VIEWS = ("side", "top")
#: In large frames a confirmed lone target is followed in a window around its prediction; the
#: whole ROI is then scanned (at reduced resolution) every this many frames for new targets.
SCAN_EVERY = 10
TARGETS = ("robot", "blob")
POLARITIES = ("dark", "bright", "either", "auto")
#: Background models: "median" (the per-pixel rank statistic of frames spread over the video),
#: "resolved" (:class:`~trackkit.vision.foreground.BackgroundModel` with a slow target's ghost
#: removed region by region) or "auto" (the default, :func:`track_video`: the median first and,
#: only when its self-check fails, the other hypotheses of :func:`background_hypotheses`,
#: keeping the run that passes more of it).
BACKGROUNDS = ("auto", "median", "resolved")
#: The foreground threshold is at least 4 noise sigmas and at least this (grey levels).
THRESHOLD_FLOOR_GL = 8.0
#: A faint target (``TrackOptions.faint``): the contrast is smoothed by a Gaussian of this
#: fraction of the body's width in the view (a matched filter: a body of ~2,000 px at 8 grey
#: levels stands out of 4-8 grey levels of pixel noise) and thresholded at 4 of the smoothed
#: noise's sigmas, with this floor instead of THRESHOLD_FLOOR_GL.
FAINT_BLUR_WIDTH = 0.15
FAINT_FLOOR_GL = 2.0
#: ... and the contrast image it is measured on is smoothed by a Gaussian of this sigma (px).
FAINT_SMOOTH_PX = 1.0
#: A fallback run whose ``ok`` positions all lie within this many body lengths of each other
#: is a still ghost (a region of the background model, not a target that moves), never kept.
GHOST_EXTENT_BL = 0.25
#: Attachments thinner than this fraction of the body's width in the view are cut off (opening).
#: The side outline is 50 mm tall, the top one 15 mm wide: 7 mm and 3 mm, at or above the
#: thickest tether (3 mm); larger discs eat the hull's tapered ends and cost accuracy (on the
#: 1280×720 benchmark at 1.85 px/mm: p95 0.60 px with 13 px, 2.85 px with 18 px; a 2 mm
#: tether to the border at 1.4 px/mm: median 0.77 px with 10 px, 2.1 px with 7 px).
OPEN_FRACTION = {"side": 0.14, "top": 0.2}
#: The silhouette fit may move the moments' reference point by at most this many body lengths.
MAX_REFINE_BL = 0.15
#: A fit whose ECC correlation drops this much below the previous frame's is tried with the
#: other nose too (a wrong nose fits at 0.81-0.86 where the right one fits at 0.95-0.98).
FLIP_CHECK_CC = 0.05


@dataclass(frozen=True)
class TrackOptions:
    """What the user told the tracker (see ``trackkit track --help``); never changed by tracking."""

    view: str = "side"
    target: str = "robot"
    px_per_mm: float | None = None
    calib: Path | None = None
    waterline: str | float = "auto"  # "auto", "none" or a row in px
    polarity: str = "auto"
    roi: tuple[int, int, int, int] | None = None
    fps: float | None = None
    start: int = 0
    end: int | None = None
    max_speed_bl_s: float = 150.0
    max_gap: int = 5
    smoother: Smoother | None = None  # None: the window is chosen from the track's noise (auto_smoother)
    open_px: int | None = None  # None: OPEN_FRACTION of the body's width when scaled, else 3 px
    init: tuple[float, float, int | None] | None = None  # --init X,Y[@FRAME]: the target is there
    background: str = "auto"  # BACKGROUNDS
    faint: bool = False  # a faint target: the matched-filter foreground (FAINT_BLUR_WIDTH, FAINT_FLOOR_GL)

    def __post_init__(self) -> None:
        """Reject impossible option values with one-line errors (options are checked once, when made)."""
        if self.view not in VIEWS:
            raise InputError(f"view: expected one of {list(VIEWS)}, found {self.view!r}")
        if self.target not in TARGETS:
            raise InputError(f"target: expected one of {list(TARGETS)}, found {self.target!r}")
        if self.background not in BACKGROUNDS:
            raise InputError(f"background: expected one of {list(BACKGROUNDS)}, found {self.background!r}")
        if self.polarity not in POLARITIES:
            raise InputError(f"polarity: expected one of {list(POLARITIES)}, found {self.polarity!r}")
        if self.px_per_mm is not None and not self.px_per_mm > 0:
            raise InputError(f"px_per_mm: expected a positive number, found {self.px_per_mm}")
        if self.px_per_mm is not None and self.calib is not None:
            raise InputError("px_per_mm and calib: expected at most one scale, found both")
        if isinstance(self.waterline, str) and self.waterline not in ("auto", "none"):
            raise InputError(f"waterline: expected auto, none or a row in px, found {self.waterline!r}")
        if not self.max_speed_bl_s > 0 or self.max_gap < 0:
            raise InputError(
                f"max_speed_bl_s, max_gap: expected > 0 and >= 0, found {self.max_speed_bl_s}, {self.max_gap}"
            )
        if self.init is not None and self.init[2] is not None and self.init[2] < self.start:
            raise InputError(f"init: expected a frame >= the first frame {self.start}, found {self.init[2]}")
        if self.roi is not None:
            x0, y0, x1, y1 = self.roi
            if x1 <= x0 or y1 <= y0 or x0 < 0 or y0 < 0:
                raise InputError(f"roi: expected X0,Y0,X1,Y1 with X0 < X1 and Y0 < Y1, found {self.roi}")


def parse_init(text: str | None) -> tuple[float, float, int | None] | None:
    """``"312,140@25"`` -> (312.0, 140.0, 25); without ``@FRAME`` the frame is None (the first).

    Examples
    --------
    >>> parse_init("312,140@25")
    (312.0, 140.0, 25)
    >>> parse_init("10.5,20")
    (10.5, 20.0, None)
    """
    if text is None:
        return None
    point, _, frame = text.partition("@")
    try:
        x, y = (float(v) for v in point.split(","))
        k = int(frame) if frame else None
    except ValueError:
        raise InputError(f"init: expected X,Y or X,Y@FRAME (pixels, frame index), found {text!r}") from None
    if k is not None and k < 0:
        raise InputError(f"init: expected a frame index >= 0, found {k}")
    return x, y, k


def open_px_for(robot: Robot | None, view: str, px_per_mm: float | None, target: str) -> int:
    """Diameter (px) of the opening that cuts attachments off the body before it is measured.

    :data:`OPEN_FRACTION` of the robot's hull width in this view, in pixels (never
    a fixed number of mm): a tether of 1–3 mm, the rudder, splash sheets and
    droplets are thinner and go; the body stays. Without a scale (or for
    ``--target blob``): 3 px.

    Examples
    --------
    >>> from trackkit.config import load_robot
    >>> open_px_for(load_robot(), "side", 1.4, "robot"), open_px_for(None, "side", None, "blob")
    (10, 3)
    """
    if not (px_per_mm and target == "robot" and robot is not None):
        return 3
    width_mm = (robot.hull.side if view == "side" else robot.hull.top).max_width_mm
    return max(3, int(round(OPEN_FRACTION[view] * width_mm * px_per_mm)))


def parse_roi(text: str | None) -> tuple[int, int, int, int] | None:
    """``"140,0,640,480"`` -> (140, 0, 640, 480).

    Examples
    --------
    >>> parse_roi("140,0,640,480")
    (140, 0, 640, 480)
    """
    if text is None:
        return None
    parts = text.split(",")
    try:
        vals = tuple(int(round(float(p))) for p in parts)
    except ValueError:
        vals = ()
    if len(vals) != 4:
        raise InputError(f"roi: expected four numbers X0,Y0,X1,Y1, found {text!r}")
    return vals


@dataclass(frozen=True)
class TrackInfo:
    """How a video was tracked (``metrics.json``'s ``tracking`` block; :meth:`to_dict` keeps its keys).

    Examples
    --------
    >>> info = TrackInfo(video="a.mp4", view="side", target="robot", frames=10, frames_tracked=9)
    >>> info.to_dict()["frames_tracked"], info.verdict
    (9, 'ok')
    """

    video: str
    view: str
    target: str
    frames: int
    frames_tracked: int  # detections that passed the self-check
    frames_interpolated: int = 0
    frames_lost: int = 0
    segments: int = 1
    fps: float = math.nan
    timing: str = ""
    px_per_mm: float | None = None
    scale_from: str | None = None
    body_length_px: float = math.nan
    waterline_px: float | None = None
    waterline_from: str = "none"
    polarity: str = "dark"
    nose_from: str = ""
    reference_point: str = ""
    background_frames: int = 0
    smoother: dict[str, Any] = field(default_factory=dict)
    warnings: tuple[str, ...] = ()
    verdict: str = "ok"
    frames_ok: int = 0
    median_score: float = math.nan
    background: str = "median"  # the background model of this run (BACKGROUNDS, never auto)
    polarity_from: str = "given"  # FrameModel.polarity_from
    faint: bool = False  # the faint-target foreground (TrackOptions.faint) was used
    background_from: str = ""  # with --background auto, the hypotheses tried and their ok frames
    #: the shadow check (trackkit.vision.shadow): none (no rigid twin), body, shadow, undecided
    shadow_check: str = "none"

    def to_dict(self) -> dict[str, Any]:
        """The JSON form (the keys other tools read), warnings as a list."""
        out = {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}
        out["warnings"] = list(self.warnings)
        out["smoother"] = dict(self.smoother)
        return out


@dataclass
class TrackResult:
    """A tracked video: the trial, its metrics and how it was measured."""

    trial: Trial
    metrics: dict[str, Any]
    info: TrackInfo
    background: np.ndarray | None = None

    @property
    def quality(self) -> dict[str, Any]:
        """How well the target was followed: frame counts, segments, tracked fraction, warnings."""
        i = self.info
        return {
            "frames": i.frames,
            "frames_tracked": i.frames_tracked,
            "frames_interpolated": i.frames_interpolated,
            "frames_lost": i.frames_lost,
            "segments": i.segments,
            "warnings": list(i.warnings),
            "tracked_fraction": i.frames_tracked / i.frames if i.frames else 0.0,
        }


# ----------------------------------------------------------------------------- silhouette offset
def _render_clean(robot: Robot, view: str, s: float, ang: float, dx: float, dy: float):
    from trackkit.vision.render import Camera, _transform, coverage
    from trackkit.vision.silhouette import silhouette_mm

    ext = 1.5 * max(robot.body.length_mm, 60.0) * s + 20
    size = int(2 * ext)
    cam = Camera(s, size / 2 + dx, size / 2 + dy, size, size)
    polys = _transform(silhouette_mm(robot, view), 0.0, 0.0, ang, cam)
    cov, (x0, y0) = coverage([polys], (size, size))
    img = np.full((size, size), 200.0, np.float32)
    ph, pw = cov.shape
    img[y0 : y0 + ph, x0 : x0 + pw] = 200.0 * (1 - cov) + 50.0 * cov
    return img, cam


@dataclass(frozen=True)
class SilhouetteOffset:
    """Segmented-silhouette centroid relative to the reference point, body frame (px), and shape."""

    forward_px: float
    up_px: float
    lambda1_px2: float
    skew_sign: float
    area_px2: float = math.nan  # soft area of the segmented silhouette
    lambda2_px2: float = math.nan  # its smaller principal second moment

    def shape(self) -> ShapeModel:
        """What a region that is the robot at this scale measures (for the per-frame fit score)."""
        return ShapeModel(self.area_px2, self.lambda1_px2, self.lambda2_px2)


_OFFSETS = BoundedCache()


def silhouette_offset(robot: Robot, view: str, px_per_mm: float, *, open_px: int = 3) -> SilhouetteOffset:
    """Run the segmentation on clean renderings of the silhouette and return its offsets.

    Averaged over 8 angles and sub-pixel positions. ``forward_px``/``up_px``: the
    segmented centroid minus the reference point along the body axes.

    Examples
    --------
    >>> from trackkit.config import load_robot
    >>> off = silhouette_offset(load_robot(), "side", 1.0)
    >>> round(off.forward_px, 1), off.skew_sign
    (-4.9, -1.0)
    """
    # the same robot, view and scale: measured once per process (a bounded cache)
    return _OFFSETS.get(
        (shape_key(robot), view, round(px_per_mm, 6), open_px),
        lambda: _measure_offset(robot, view, px_per_mm, open_px),
    )


def _measure_offset(robot: Robot, view: str, px_per_mm: float, open_px: int) -> SilhouetteOffset:
    """The measurement behind :func:`silhouette_offset` (uncached)."""
    fw, up, lam, lam2, area, sk = [], [], [], [], [], []
    for i, ang in enumerate(np.linspace(0.0, 315.0, 8) + 7.0):
        dx, dy = 0.37 * (i % 3), 0.29 * (i % 4)
        img, cam = _render_clean(robot, view, px_per_mm, float(ang), dx, dy)
        B = np.full_like(img, 200.0)
        h, w = img.shape
        cand = candidates(img, B, (0, 0, w, h), polarity="dark", threshold=75.0, open_px=open_px)
        k = 1 + int(np.argmax(cand.stats[1:, 4]))
        blob = measure(cand, k, B, img, polarity="dark", band_px=2)
        a = math.radians(ang)
        ex, ey = blob.x_px - cam.ox, blob.y_px - cam.oy  # image coords of the offset
        fw.append(ex * math.cos(a) - ey * math.sin(a))
        up.append(-ex * math.sin(a) - ey * math.cos(a))
        lam.append(_lambda1(blob))
        lam2.append(principal_moments(blob.cov)[1])
        area.append(blob.area_px)
        d = (blob.axis_deg - ang + 90.0) % 360.0 - 90.0  # the measured axis along or against the body
        sk.append(blob.skew if abs(d) < 90 else -blob.skew)
    off = SilhouetteOffset(
        float(np.mean(fw)),
        float(np.mean(up)),
        float(np.mean(lam)),
        float(np.sign(np.mean(sk))),
        float(np.mean(area)),
        float(np.mean(lam2)),
    )
    return off


def _lambda1(b: Blob) -> float:
    xx, xy, yy = b.cov
    return 0.5 * (xx + yy) + math.sqrt(0.25 * (xx - yy) ** 2 + xy * xy)


def _percentile_linear(values: list[float], q: float) -> float:
    """``np.percentile(values, q)`` (linear interpolation) for a short list, without numpy's overhead."""
    a = sorted(values)
    pos = q / 100.0 * (len(a) - 1)
    lo = int(math.floor(pos))
    hi = min(lo + 1, len(a) - 1)
    return a[lo] + (pos - lo) * (a[hi] - a[lo])


# ----------------------------------------------------------------------------- tracking
class Candidate(NamedTuple):
    """One connected region of a frame's foreground (full-resolution pixels).

    ``label`` is its label in the window segmentation it came from (-1: found at
    reduced resolution, measured again at full resolution).
    """

    x_px: float
    y_px: float
    area_px: float
    bbox: tuple[int, int, int, int]
    length_px: float
    label: int = -1


class _Tracklet:
    """Consecutive detections of one object (frame indices and measured blobs)."""

    def __init__(self) -> None:
        self.hits: list[int] = []
        self.blobs: list[Blob] = []
        self.det_areas: list[float] = []
        self.det_lengths: list[float] = []
        self.fits: list[float] = []  # shape fit of each hit in [0, 1] (1 when no shape is known)
        self.fit_sum = 0.0
        self.poses: dict[int, PoseFit | None] = {}  # frame -> the silhouette fitted there (None: failed)
        #: frame -> the fitted reference point, where the shadow check looked (shadow.twin_look)
        self.checked: dict[int, tuple[float, float]] = {}
        self.twins: dict[int, shadow.TwinLook] = {}  # frame -> the twin found there

    def add(self, k: int, blob: Blob, cand: Candidate, fit: float = 1.0) -> None:
        self.hits.append(k)
        self.blobs.append(blob)
        self.det_areas.append(cand.area_px)
        self.det_lengths.append(cand.length_px)
        self.fits.append(fit)
        self.fit_sum += fit

    def pop(self) -> None:
        """Forget the last hit."""
        self.fit_sum -= self.fits[-1]
        self.poses.pop(self.hits[-1], None)
        self.checked.pop(self.hits[-1], None)
        self.twins.pop(self.hits[-1], None)
        for lst in (self.hits, self.blobs, self.det_areas, self.det_lengths, self.fits):
            lst.pop()

    def recent_fit(self, n: int = 10) -> float:
        """Mean shape fit of the last ``n`` hits."""
        last = self.fits[-n:]
        return sum(last) / len(last) if last else 0.0

    def det_length(self) -> float:
        """Median detection bounding-box length of the last hits."""
        return statistics.median(self.det_lengths[-9:])

    def area(self) -> float:
        """Median detection area (binary, at the detection threshold) of the last hits."""
        return statistics.median(self.det_areas[-9:])

    def size_px(self) -> float:
        return statistics.median([b.length_px for b in self.blobs[-9:]])

    def predict(self, k: int) -> tuple[float, float, int]:
        b1, k1 = self.blobs[-1], self.hits[-1]
        if len(self.hits) >= 2:
            b0, k0 = self.blobs[-2], self.hits[-2]
            vx, vy = (b1.x_px - b0.x_px) / (k1 - k0), (b1.y_px - b0.y_px) / (k1 - k0)
        else:
            vx = vy = 0.0
        gap = k - k1
        return b1.x_px + vx * gap, b1.y_px + vy * gap, gap

    def residual_px(self) -> float:
        """Largest error of the constant-velocity prediction over the last hits, px."""
        if len(self.hits) < 4:
            return math.inf
        err = 0.0
        for i in range(len(self.hits) - 5, len(self.hits)):
            if i < 2:
                continue
            b0, b1, b2 = self.blobs[i - 2], self.blobs[i - 1], self.blobs[i]
            k0, k1, k2 = self.hits[i - 2], self.hits[i - 1], self.hits[i]
            px = b1.x_px + (b1.x_px - b0.x_px) / (k1 - k0) * (k2 - k1)
            py = b1.y_px + (b1.y_px - b0.y_px) / (k1 - k0) * (k2 - k1)
            err = max(err, math.hypot(b2.x_px - px, b2.y_px - py))
        return err

    def speed_px(self) -> float:
        if len(self.hits) < 2:
            return 0.0
        b0, b1 = self.blobs[-2], self.blobs[-1]
        return math.hypot(b1.x_px - b0.x_px, b1.y_px - b0.y_px) / (self.hits[-1] - self.hits[-2])

    def score(self) -> float:
        """Evidence that this is the target: hits weighted by how well a constant
        acceleration through the previous three hits predicts each next one, by area
        consistency (clutter jumps and changes size; a body moves smoothly) and by each
        hit's shape fit (clutter of the wrong size or shape counts for nothing)."""
        n = len(self.hits)
        if n < 4:
            return 0.5 * self.fit_sum
        x = np.array([b.x_px for b in self.blobs])
        y = np.array([b.y_px for b in self.blobs])
        k = np.array(self.hits, dtype=float)
        area = np.array([b.area_px for b in self.blobs])
        size = max(self.size_px(), 4.0)
        r0 = max(1.5, 0.05 * size)
        w = np.ones(n)
        # the parabola through hits i-3, i-2, i-1 evaluated at hit i (Lagrange weights, all i at once)
        t0, t1, t2 = k[:-3] - k[3:], k[1:-2] - k[3:], k[2:-1] - k[3:]
        w0 = t1 * t2 / ((t0 - t1) * (t0 - t2))
        w1 = t0 * t2 / ((t1 - t0) * (t1 - t2))
        w2 = t0 * t1 / ((t2 - t0) * (t2 - t1))
        cx = w0 * x[:-3] + w1 * x[1:-2] + w2 * x[2:-1]
        cy = w0 * y[:-3] + w1 * y[1:-2] + w2 * y[2:-1]
        r = np.hypot(x[3:] - cx, y[3:] - cy)
        w[3:] = 1.0 / (1.0 + (r / r0) ** 2)
        w[:3] = np.mean(w[3:])
        w /= 1.0 + np.abs(np.log(area / np.median(area))) / 0.3
        return float((w * np.asarray(self.fits)).sum())

    def xy(self) -> np.ndarray:
        """Positions of the hits (n × 2, px)."""
        return np.array([(b.x_px, b.y_px) for b in self.blobs], float).reshape(-1, 2)

    def path_px(self) -> float:
        xs = np.array([b.x_px for b in self.blobs])
        ys = np.array([b.y_px for b in self.blobs])
        return float(np.hypot(np.diff(xs), np.diff(ys)).sum())


class _Detector:
    """Candidate regions at reduced resolution; precise soft-edged moments at full resolution."""

    def __init__(
        self,
        B: np.ndarray,
        roi,
        polarity: str,
        factor: int,
        open_px: int,
        *,
        floor_gl: float = THRESHOLD_FLOOR_GL,
        blur_px: float = BLUR_PX,
        smooth_px: float = 0.0,
    ) -> None:
        self.B = B
        self.floor_gl = floor_gl
        self.blur_px = blur_px
        self.smooth_px = smooth_px
        self.roi = roi
        self.polarity = polarity
        self.f = factor
        self.open_px = open_px
        x0, y0, x1, y1 = roi
        Br = B[y0:y1, x0:x1]
        self.Bs = (
            cv2.resize(Br, None, fx=1 / factor, fy=1 / factor, interpolation=cv2.INTER_AREA)
            if factor > 1
            else Br
        )
        self.noise = 2.0
        self.threshold = 12.0
        self.base_threshold = 12.0
        self.kernel = disc(max(2, int(round(open_px / factor)))) if open_px >= 2 else None
        self.shape = B.shape

    def _small(self, gray: np.ndarray) -> np.ndarray:
        x0, y0, x1, y1 = self.roi
        g = gray[y0:y1, x0:x1]
        return (
            cv2.resize(g, None, fx=1 / self.f, fy=1 / self.f, interpolation=cv2.INTER_AREA)
            if self.f > 1
            else g
        )

    def gain(self, small: np.ndarray) -> float:
        """This frame's brightness over the background's (lighting flicker): the median per-pixel ratio
        over every 7th pixel, clamped to 0.5–2 (:func:`~trackkit.vision.foreground.frame_gain`)."""
        return frame_gain(small, self.Bs)

    def _diff(self, small: np.ndarray) -> np.ndarray:
        """Blurred contrast at reduced resolution (grey levels)."""
        d = signed_contrast(small, self.Bs, self.gain(small), self.polarity)
        return cv2.GaussianBlur(d, BLUR_KSIZE, max(BLUR_PX, self.blur_px / self.f))

    def calibrate(self, frames: list[np.ndarray]) -> None:
        """Noise and an initial threshold from the buffered frames."""
        noises, tops = [], []
        for g in frames[:: max(1, len(frames) // 7)][:7]:
            d = self._diff(self._small(g))
            med = float(np.median(d))
            noises.append(1.4826 * float(np.median(np.abs(d - med))))
            tops.append(float(np.percentile(d, 99.9)))
        self.noise = max(float(np.median(noises)), 0.5)
        self.base_threshold = max(4.0 * self.noise, self.floor_gl)
        self.threshold = max(self.base_threshold, 0.3 * float(np.median(tops)))

    def update_threshold(self, tracks: list[_Tracklet]) -> None:
        """Follow the contrast of the best tracklet so far (30 % of its low contrasts)."""
        if not tracks:
            return
        best = max(tracks, key=lambda t: len(t.hits))
        if len(best.hits) >= 3:
            c = _percentile_linear([b.contrast for b in best.blobs[-60:]], 10.0)
            self.threshold = max(self.base_threshold, 0.3 * c)

    def detect(self, gray: np.ndarray, keep: int = 12) -> list[Candidate]:
        """Candidates (at reduced resolution, in full-resolution pixels), largest first."""
        small = self._small(gray)
        M: np.ndarray = (self._diff(small) > self.threshold).astype(np.uint8)
        if self.kernel is not None:
            M = np.asarray(cv2.morphologyEx(M, cv2.MORPH_OPEN, self.kernel))
        n, _, stats, cents = cv2.connectedComponentsWithStats(M, connectivity=8)
        f = self.f
        x0, y0 = self.roi[0], self.roi[1]
        out = []
        order: list[int] = (np.argsort(-stats[1:, 4])[:keep] + 1).tolist() if n > 1 else []
        for lab in order:
            area = float(stats[lab, 4]) * f * f
            if area < 6:
                continue
            bx, by, bw, bh = stats[lab, :4]
            bbox = (x0 + bx * f, y0 + by * f, x0 + (bx + bw) * f, y0 + (by + bh) * f)
            length = float(max(bw, bh)) * f
            out.append(
                Candidate(
                    (cents[lab, 0] + 0.5) * f - 0.5 + x0,
                    (cents[lab, 1] + 0.5) * f - 0.5 + y0,
                    area,
                    bbox,
                    length,
                )
            )
        return out

    def _segment(self, gray: np.ndarray, win) -> Candidates:
        """Full-resolution segmentation of a window at the current threshold and noise."""
        return candidates(
            gray,
            self.B,
            win,
            polarity=self.polarity,
            threshold=self.threshold,
            open_px=self.open_px,
            noise=self.noise,
            blur_px=self.blur_px,
            smooth_px=self.smooth_px,
        )

    def detect_window(self, gray: np.ndarray, win) -> tuple[Candidates, list[Candidate]]:
        """Full-resolution candidates in a window, with their labels in the window's segmentation."""
        seg = self._segment(gray, win)
        out = []
        for lab in range(1, len(seg.stats)):
            bx, by, bw, bh, area = (int(v) for v in seg.stats[lab])
            if area < 6:
                continue
            bbox = (win[0] + bx, win[1] + by, win[0] + bx + bw, win[1] + by + bh)
            out.append(
                Candidate(
                    seg.centroids[lab, 0] + win[0],
                    seg.centroids[lab, 1] + win[1],
                    float(area),
                    bbox,
                    float(max(bw, bh)),
                    lab,
                )
            )
        return seg, out

    def measure(
        self,
        gray: np.ndarray,
        cand: Candidate,
        wl,
        *,
        band_hint: float,
        seg: Candidates | None = None,
        trim: Callable[[Candidates, int, Blob], Candidates | None] | None = None,
    ) -> Blob | None:
        """Full-resolution soft-edged moments of the candidate's region.

        ``trim(seg, label, blob)``: a copy of the segmentation with the region cut to what
        may belong to the target (the silhouette's footprint at the measured pose), measured
        again; None keeps the first measurement.
        """
        band = int(min(8, 2 + math.ceil(0.5 * band_hint)))
        region = (seg, cand.label) if seg is not None else self._region(gray, cand, band)
        if region is None:
            return None
        seg, lab = region
        blob = self._moments(seg, lab, gray, wl, band)
        for _ in range(3 if trim is not None else 0):  # each pass from the better pose
            assert trim is not None
            trimmed = trim(seg, lab, blob)
            if trimmed is None:
                break
            seg = trimmed
            blob = self._moments(seg, lab, gray, wl, band)
        return blob

    def _moments(self, seg: Candidates, lab: int, gray: np.ndarray, wl, band: int) -> Blob:
        return measure(
            seg,
            lab,
            self.B,
            gray,
            polarity=self.polarity,
            band_px=band,
            split_row=wl,
            image_shape=self.shape,
        )

    def _region(self, gray: np.ndarray, cand: Candidate, band: int) -> tuple[Candidates, int] | None:
        """The candidate's region segmented at full resolution in a window around its box."""
        pad = band + self.open_px + 2 * self.f + 4
        bx0, by0, bx1, by1 = cand.bbox
        rx0, ry0, rx1, ry1 = self.roi
        win = (
            int(max(rx0, bx0 - pad)),
            int(max(ry0, by0 - pad)),
            int(min(rx1, bx1 + pad)),
            int(min(ry1, by1 + pad)),
        )
        if win[2] - win[0] < 3 or win[3] - win[1] < 3:
            return None
        cand_full = self._segment(gray, win)
        n = len(cand_full.stats)
        if n < 2:
            return None
        # the full-resolution pieces of the candidate region (the meniscus line or a thin gap
        # can split at full resolution what is one region at reduced resolution)
        bx0, by0, bx1, by1 = (v - o for v, o in zip(cand.bbox, (win[0], win[1], win[0], win[1]), strict=True))
        cxs, cys = cand_full.centroids[1:, 0], cand_full.centroids[1:, 1]
        inside = (cxs >= bx0) & (cxs < bx1) & (cys >= by0) & (cys < by1) & (cand_full.stats[1:, 4] >= 6)
        if not inside.any():
            return None
        labs = 1 + np.flatnonzero(inside)
        lab = int(labs[np.argmax(cand_full.stats[labs, 4])])
        if len(labs) > 1:
            merged = np.isin(cand_full.labels, labs)
            cand_full.labels[merged] = lab
            x, y = np.nonzero(merged)[1], np.nonzero(merged)[0]
            cand_full.stats[lab, :4] = (x.min(), y.min(), x.max() - x.min() + 1, y.max() - y.min() + 1)
        return cand_full, lab


def _clipped(bbox, win, roi) -> bool:
    """Whether a region's box touches a window edge that is not the ROI's edge."""
    x0, y0, x1, y1 = bbox
    return bool(
        (x0 <= win[0] and win[0] > roi[0])
        or (y0 <= win[1] and win[1] > roi[1])
        or (x1 >= win[2] and win[2] < roi[2])
        or (y1 >= win[3] and win[3] < roi[3])
    )


def _best_chain(
    tracks: list[_Tracklet],
    opt: TrackOptions,
    fps: float,
    bl_px: float | None,
    shaped: bool = False,
    evidence: Callable[[_Tracklet], float] | None = None,
) -> list[_Tracklet]:
    """The most body-like tracklet (:meth:`_Tracklet.score`, or ``evidence``), extended by
    non-overlapping tracklets that continue its motion within the gate."""
    if not tracks:
        return []
    tracks = sorted(tracks, key=evidence or (lambda t: t.score()), reverse=True)
    if opt.init is not None:  # the user's click picks the first tracklet
        seeded = _seeded(tracks, opt.init, opt.start)
        if seeded is not None:
            tracks.remove(seeded)
            tracks.insert(0, seeded)
    chain = [tracks[0]]
    pending = [
        t for t in tracks[1:] if len(t.hits) >= 3 and not (shaped and statistics.median(t.fits) < SCORE_MIN)
    ]
    grown = True
    while grown:  # a tracklet may continue one that joins later in the pass: pass again until none joins
        grown = False
        for t in list(pending):
            if _continues(chain, t, tracks[0], opt, fps, bl_px):
                chain.append(t)
                pending.remove(t)
                grown = True
    return sorted(chain, key=lambda c: c.hits[0])


def _continues(
    chain: list[_Tracklet], t: _Tracklet, first: _Tracklet, opt: TrackOptions, fps: float, bl_px: float | None
) -> bool:
    """Whether tracklet ``t`` fits into ``chain`` (whose best tracklet is ``first``): it overlaps no
    member, has about the same area, and continues the member before it (or leads into the one
    after it) within the gate and across a consistent junction
    (:func:`~trackkit.vision.junction.junction_consistent`)."""
    s0, s1 = t.hits[0], t.hits[-1]
    if any(not (s1 < c.hits[0] or s0 > c.hits[-1]) for c in chain):
        return False
    if not 0.5 <= t.area() / first.area() <= 2.0:
        return False
    before = [c for c in chain if c.hits[-1] < s0]
    after = [c for c in chain if c.hits[0] > s1]
    ok = False
    ref = bl_px or first.size_px()
    if before:
        c = max(before, key=lambda c: c.hits[-1])
        px, py, gap = c.predict(s0)
        gate = (
            min(opt.max_speed_bl_s * ref / fps * gap + 0.1 * ref, (0.5 * ref + 0.3 * c.speed_px()) * gap)
            + 3.0
        )
        ok = math.hypot(t.blobs[0].x_px - px, t.blobs[0].y_px - py) <= gate
        ok = ok and junction_consistent(c.hits, c.xy(), t.hits, t.xy(), ref, fps)
    if after and not ok:
        c = min(after, key=lambda c: c.hits[0])
        gap = c.hits[0] - s1
        px, py, _ = t.predict(c.hits[0])
        gate = (
            min(opt.max_speed_bl_s * ref / fps * gap + 0.1 * ref, (0.5 * ref + 0.3 * t.speed_px()) * gap)
            + 3.0
        )
        ok = math.hypot(c.blobs[0].x_px - px, c.blobs[0].y_px - py) <= gate
        ok = ok and junction_consistent(t.hits, t.xy(), c.hits, c.xy(), ref, fps)
    return ok


def _seeded(tracks: list[_Tracklet], init: tuple[float, float, int | None], start: int) -> _Tracklet | None:
    """The tracklet whose region at the ``--init`` frame (or its first hit after it) is nearest the
    clicked point, within its own length; None when no region is that near.

    Examples
    --------
    >>> from trackkit.vision.segment import Blob
    >>> a, b = _Tracklet(), _Tracklet()
    >>> c = Candidate(0.0, 0.0, 50.0, (0, 0, 8, 8), 8.0)
    >>> a.add(0, Blob(10.0, 10.0, 50.0, (1, 0, 1), 0.0, 0.0, 8.0, 40.0, False), c)
    >>> b.add(0, Blob(90.0, 10.0, 50.0, (1, 0, 1), 0.0, 0.0, 8.0, 40.0, False), c)
    >>> _seeded([a, b], (88.0, 12.0, None), 0) is b
    True
    """
    x, y, k = init
    k = start if k is None else k
    best, best_d = None, math.inf
    for t in tracks:
        later = [i for i, h in enumerate(t.hits) if h >= k]
        if not later or t.hits[later[0]] - k > 5:
            continue
        b = t.blobs[later[0]]
        d = math.hypot(b.x_px - x, b.y_px - y)
        if d <= max(b.length_px, 10.0) and d < best_d:
            best, best_d = t, d
    return best


def _background_model(
    path: str | Path, fps: float | None, buffered: list[tuple[int, np.ndarray]], *, whole: bool
) -> BackgroundModel:
    """The background model of the whole video, however ``--start/--end`` are set.

    ``whole``: the buffered frames are the whole video (it ended before the buffer
    filled); else frames are sampled across the whole file
    (:func:`~trackkit.vision.foreground.sample_frames`: the buffered ones where they
    fall in the buffer, the others by seeking), falling back to the buffered frames
    when the file cannot be sampled.
    """
    if not whole:
        frames = sample_frames(path, fps=fps, known=dict(buffered))
        if len(frames) >= 3:
            return BackgroundModel.from_frames(frames, len(frames))
    return BackgroundModel.from_frames([g for _, g in buffered])


def _auto_polarity(frames: list[np.ndarray], B: np.ndarray, roi) -> str:
    x0, y0, x1, y1 = roi
    dark = bright = 0.0
    Bs = B[y0:y1:4, x0:x1:4]  # every 4th pixel suffices
    for g in frames[:: max(1, len(frames) // 5)][:5]:
        gs = g[y0:y1:4, x0:x1:4]
        d = -signed_contrast(gs, Bs, frame_gain(gs, Bs), "dark")  # gain: lighting flicker
        dark += float(np.percentile(-d, 99.9))
        bright += float(np.percentile(d, 99.9))
    return "dark" if dark >= bright else "bright"


@dataclass(frozen=True)
class FrameModel:
    """What the background stage found, before any frame is tracked.

    ``background``: the grey background image; ``roi``: the searched window (clipped
    to the frame); ``waterline_px`` (None: no water line) and how it was found;
    ``polarity`` the target's, resolved (never ``auto``), and how it was decided:
    ``"given"``, ``"fit"`` (the side under which a region fits the silhouette) or
    ``"brightness"`` (the brighter tail of the contrast; no silhouette to fit) or
    ``"undecided"`` (neither side fits the silhouette: ``either``, per region).
    """

    background: np.ndarray
    roi: tuple[int, int, int, int]
    waterline_px: float | None
    waterline_from: str
    waterline_rejected: bool
    polarity: str
    polarity_from: str = "given"
    #: the background of both sides (the plain median; None: ``background`` is it): the shadow
    #: check's, since a side statistic keeps the other side's things (a bright robot's path
    #: stays in the dark side's background and stands out as a streak beside its shadow)
    plain_background: np.ndarray | None = None


class Tracker:
    """One tracking run, in stages that can be called (and tested) one by one.

    background model (:meth:`background_model`) → foreground and candidates
    (:meth:`candidates`) → scoring (:meth:`fit`) → association (:meth:`associate`,
    :meth:`step`) → refinement (soft-edged moments of the chosen region,
    :meth:`_Detector.measure`) → the best chain of tracklets (:meth:`best_chain`) →
    quality, gaps and metrics (:meth:`result`). :func:`track_video` is ``Tracker(options,
    robot).run(path)`` for each background hypothesis (:func:`background_hypotheses`) until
    one passes the self-check.

    Examples
    --------
    >>> from trackkit.config import load_robot
    >>> t = Tracker(TrackOptions(view="top", px_per_mm=1.0), load_robot())
    >>> t.options.view, t.model is not None
    ('top', True)
    """

    def __init__(self, options: TrackOptions, robot: Robot | None) -> None:
        self.robot = robot
        scale, scale_from = options.px_per_mm, ("--px-per-mm" if options.px_per_mm else None)
        if options.calib is not None:
            scale, scale_from = read_calibration(options.calib), f"--calib {options.calib}"
        self.scale: float | None = scale
        self.scale_from: str | None = scale_from
        robot_target = robot is not None and options.target == "robot"
        self.bl_mm: float | None = robot.body.length_mm if (robot is not None and robot_target) else None
        if options.open_px is None:  # resolved once, into a copy: the caller's options stay as they were
            options = dataclasses.replace(
                options, open_px=open_px_for(robot, options.view, scale, options.target)
            )
        if options.background == "auto":  # one run has one background: the first hypothesis
            options = dataclasses.replace(options, background="median")
        self.options = options
        self.bl_px: float | None = scale * self.bl_mm if (scale and self.bl_mm) else None
        #: the body's width in this view (px; None: blob, or no scale)
        self.width_px: float | None = (
            scale * (robot.hull.side if options.view == "side" else robot.hull.top).max_width_mm
            if (scale and robot is not None and robot_target)
            else None
        )
        #: known shape (robot at a known scale): every detection is scored against the
        #: silhouette, and the score chooses the target (quality.py checks it again afterwards)
        self.extent_ratio = (
            silhouette_moments(robot, options.view).length_mm / self.bl_mm
            if (robot_target and robot is not None and self.bl_mm)
            else 1.0
        )
        self.tracks: list[_Tracklet] = []
        self.alive: list[_Tracklet] = []
        self._scan_in = 0
        self.fps = 0.0
        self.frames: FrameModel | None = None
        self.det: _Detector | None = None

    @functools.cached_property
    def model(self) -> ShapeModel | None:
        """The robot's shape at the known scale (None: blob, or no scale): what a detection must fit.

        Every detection is scored against it (:meth:`fit`) and the score chooses the target;
        :mod:`trackkit.vision.quality` checks the same score afterwards.
        """
        off = self.offset
        return None if off is None else off.shape()

    @functools.cached_property
    def offset(self) -> SilhouetteOffset | None:
        """The segmented silhouette at the known scale (None: blob, or no scale); measured once."""
        opt, robot = self.options, self.robot
        if robot is None or opt.target != "robot" or not self.scale:
            return None
        return silhouette_offset(robot, opt.view, self.scale, open_px=opt.open_px or 3)

    # ------------------------------------------------------------------ background model
    def background_model(
        self, path: str | Path, src, buf: list[tuple[int, np.ndarray]], *, whole: bool = False
    ) -> FrameModel:
        """Background, water line and polarity (the background from the whole video with --start/--end)."""
        opt = self.options
        W, H = src.width, src.height
        roi = opt.roi or (0, 0, W, H)
        roi = (max(roi[0], 0), max(roi[1], 0), min(roi[2], W), min(roi[3], H))
        if roi[2] - roi[0] < 8 or roi[3] - roi[1] < 8:
            raise InputError(f"roi: expected a window inside the {W}x{H} video, found {opt.roi}")
        # the background model of the whole video, however start/end are set (``whole``: the
        # buffered frames are the whole video); robot: a slow target's ghost removed region by
        # region; blob: the median (arbitrary scenes hold other jittering things of the target's
        # polarity, the ball toss's hand-held stick)
        if opt.background == "resolved":
            bg = _background_model(path, opt.fps, buf, whole=whole)
            B = bg.resolved()[0] if opt.target == "robot" else bg.median
            plain = B  # both sides, a slow target's ghost removed: the shadow check's too
            side_background: Callable[[str], np.ndarray] = lambda pol: bg.resolved(pol)[0]  # noqa: E731
        else:  # the rank statistic of frames spread over the whole video (the buffer when it is all of it)
            # a video longer than the buffer is sampled by seeking, also from its first frame: its
            # leading frames alone (0.2 s at 1000 fps) would keep a slow target in the background
            sample = [g for _, g in buf] if whole else None
            if sample is None:
                sample = sample_frames(path, fps=opt.fps, known=dict(buf)) or [g for _, g in buf]
            B = plain = median_background(sample)
            # each side's statistic once: the chosen polarity's and the fit's other side
            side_background = functools.lru_cache(maxsize=2)(
                lambda pol: median_background(sample, polarity=pol)
            )
        wl_rejected = False
        wl: float | None
        if opt.waterline == "none" or opt.view == "top":
            wl = None
            wl_from = "none"
        elif opt.waterline == "auto":
            wl = detect_waterline(B[roi[1] : roi[3], roi[0] : roi[2]]) + roi[1]
            wl_from = "auto (strongest row step of the background)"
            if not waterline_spans_frame(B[roi[1] : roi[3], roi[0] : roi[2]], wl - roi[1]):
                wl, wl_from, wl_rejected = None, "auto: no water line spans the frame (none used)", True
        else:
            wl = float(opt.waterline)
            if not 0 <= wl < H:
                raise InputError(f"waterline: expected a row inside 0..{H - 1}, found {wl}")
            wl_from = "--waterline-px"
        polarity = opt.polarity if opt.polarity != "auto" else _auto_polarity([g for _, g in buf], B, roi)
        if opt.polarity == "auto" and opt.target == "blob":
            # per region: a target passing from a dark board onto a light wall, or a ball in front of
            # a darker person, is one of either polarity (one vote per clip follows the larger thing)
            polarity = "either"
        if opt.target == "robot" and polarity != "either":  # on the target's own side: a slow robot leaves it
            B = side_background(polarity)
        frames = FrameModel(
            B,
            roi,
            wl,
            wl_from,
            wl_rejected,
            polarity,
            "given" if opt.polarity != "auto" else "brightness",
            plain_background=plain,
        )
        if opt.polarity == "auto" and self.model is not None:
            frames = self.polarity_by_fit(frames, side_background, [g for _, g in buf], plain=B)
        return frames

    def polarity_by_fit(
        self,
        frames: FrameModel,
        background_for: Callable[[str], np.ndarray],
        sample: list[np.ndarray],
        *,
        plain: np.ndarray,
    ) -> FrameModel:
        """The polarity (dark or bright) under which the buffered frames hold a region that fits the
        silhouette best; when neither does (median best fit under SCORE_MIN) the vote abstains:
        ``either`` (per region) on the ``plain`` (both sides') background.

        ``background_for(polarity)``: the background for the target's side. The brightness
        statistics of ``auto`` are fooled by a textured bed or patches with more contrast than
        the robot; the robot's shape is not. Nor is the brightness vote a fallback: on a held-out
        scorecard scene (a dark, faint robot on a flowing bed with a bright patch) it said
        ``bright`` and the patch was tracked, 10 frames ``ok`` 360 px off.
        """
        fits = {}
        models = {}
        for pol in ("dark", "bright"):
            B = frames.background if pol == frames.polarity else background_for(pol)
            fm = dataclasses.replace(frames, background=B, polarity=pol)
            self.start(fm, self.fps or 1.0, sample)
            best = []
            for g in sample[:: max(1, len(sample) // 5)][:5]:
                top = 0.0
                for c in [c for c in self.candidates(g) if self.plausible(c)][:4]:
                    b = self.measure(g, c, band_hint=0.0)
                    top = max(top, self.fit(b)) if b is not None else top
                best.append(top)
            fits[pol], models[pol] = float(np.median(best)) if best else 0.0, fm
        pol = max(fits, key=lambda p: fits[p])
        self.det, self.frames = None, None
        if fits[pol] >= SCORE_MIN:
            return dataclasses.replace(models[pol], polarity_from="fit")
        return dataclasses.replace(frames, background=plain, polarity="either", polarity_from="undecided")

    def start(self, frames: FrameModel, fps: float, calibration: list[np.ndarray]) -> None:
        """Set up the foreground detector (reduced resolution in large frames) for a run."""
        roi = frames.roi
        f = max(1, int(round(math.sqrt((roi[2] - roi[0]) * (roi[3] - roi[1]) / 120_000))))
        assert self.options.open_px is not None
        faint = self.options.faint and self.bl_px is not None
        self.det = _Detector(
            frames.background,
            roi,
            frames.polarity,
            f,
            self.options.open_px,
            floor_gl=FAINT_FLOOR_GL if faint else THRESHOLD_FLOOR_GL,
            blur_px=FAINT_BLUR_WIDTH * self.width_px if (faint and self.width_px) else BLUR_PX,
            smooth_px=FAINT_SMOOTH_PX if faint else 0.0,
        )
        self.det.calibrate(calibration)
        self.frames, self.fps = frames, fps
        self.tracks, self.alive, self._scan_in = [], [], 0
        self.regions: dict[int, list[Candidate]] = {}  # blob: each frame's regions (what lies beside it)

    # ------------------------------------------------------------------ candidates and scoring
    def candidates(self, gray: np.ndarray) -> list[Candidate]:
        """Foreground regions of the whole ROI (reduced resolution in large frames), largest first."""
        assert self.det is not None
        return self.det.detect(gray)

    def fit(self, blob: Blob) -> float:
        """Shape fit of a measured region in [0, 1]: the silhouette's at the known scale (robot), the
        compact-blob score (``--target blob``, :mod:`trackkit.vision.compact`), else 1."""
        if self.options.target == "blob":  # a region cut by the frame border is not a whole blob
            edge = EDGE_FACTOR if blob.touches_edge else 1.0
            return edge * compact_score(blob.area_px, *principal_moments(blob.cov))
        if self.model is None:
            return 1.0
        lam1, lam2 = principal_moments(blob.cov)
        s = shape_scores(
            np.array([blob.area_px]), np.array([lam1]), np.array([lam2]), self.model, SIGMA_ROBOT
        )
        return float(s[0])

    def measure(self, gray: np.ndarray, cand: Candidate, *, band_hint: float, seg=None) -> Blob | None:
        """Refinement: the soft-edged moments of a candidate's region, for the robot (known scale)
        cut to the silhouette's footprint at the measured pose first (:meth:`trim`)."""
        assert self.det is not None and self.frames is not None
        trim = self.trim if self.model is not None else None
        return self.det.measure(gray, cand, self.frames.waterline_px, band_hint=band_hint, seg=seg, trim=trim)

    def trim(self, seg: Candidates, lab: int, blob: Blob) -> Candidates | None:
        """A copy of ``seg`` whose region ``lab`` keeps only the pixels inside the silhouette's
        footprint (grown by a margin) at the pose of ``blob``, the nose where the third moment says
        (or the other way when that covers more of the region); None when nothing falls outside
        it (the region is the robot alone).
        """
        off = self.offset
        assert self.robot is not None and self.scale and self.bl_px and off is not None
        bx, by, bw, bh = (int(v) for v in seg.stats[lab, :4])
        win = (seg.x0 + bx, seg.y0 + by, seg.x0 + bx + bw, seg.y0 + by + bh)
        region = seg.labels[by : by + bh, bx : bx + bw] == lab
        n = int(region.sum())
        margin = (
            1.0 + 0.02 * self.bl_px
        )  # the blur rim (fillPoly adds the outline); the pose error shrinks pass by pass
        polys = silhouette_polygons(self.robot, self.options.view)
        best, best_in = np.zeros_like(region), -1
        # the nose first where the third moment says (as the silhouette's), the other way only if needed
        first = blob.axis_deg if blob.skew * off.skew_sign >= 0 else blob.axis_deg + 180.0
        for ang in (first, first + 180.0):
            if best_in >= 0.9 * n:
                break
            a = math.radians(ang)
            ref = (
                blob.x_px - (off.forward_px * math.cos(a) - off.up_px * math.sin(a)),
                blob.y_px - (-off.forward_px * math.sin(a) - off.up_px * math.cos(a)),
            )
            fp = footprint(polys, self.scale, ref, ang, win, margin).astype(bool)
            n_in = int((region & fp).sum())
            if n_in > best_in:
                best, best_in = fp, n_in
        if n - best_in <= max(2, 0.005 * n) or best_in < 0.5 * n:
            return None  # nothing to cut, or the pose is too far off for the footprint to help
        # a copy of the region's box (plus the band measure() looks at), not of the whole window
        H, W = seg.labels.shape
        pad = 12
        cx0, cy0, cx1, cy1 = max(bx - pad, 0), max(by - pad, 0), min(bx + bw + pad, W), min(by + bh + pad, H)
        labels = seg.labels[cy0:cy1, cx0:cx1].copy()
        labels[by - cy0 : by - cy0 + bh, bx - cx0 : bx - cx0 + bw][region & ~best] = 0
        stats = seg.stats.copy()
        stats[lab, 0], stats[lab, 1] = bx - cx0, by - cy0
        return dataclasses.replace(
            seg, x0=seg.x0 + cx0, y0=seg.y0 + cy0, D=seg.D[cy0:cy1, cx0:cx1], labels=labels, stats=stats
        )

    def plausible(self, cand: Candidate) -> bool:
        """Whether a candidate may start a tracklet: with a known shape, of about the robot's area."""
        return self.model is None or 0.33 <= cand.area_px / self.model.area_px2 <= 3.0

    # ------------------------------------------------------------------ association
    def gates(self, tr: _Tracklet, k: int) -> tuple[float, float, float, float, float]:
        """Prediction (x, y) for frame ``k``, its gate, the one-step speed gate and the size (px)."""
        px, py, gap = tr.predict(k)
        ref = self.bl_px or tr.size_px() / self.extent_ratio
        step_gate = self.options.max_speed_bl_s * ref / self.fps * gap + 0.1 * ref + 3.0
        gate = step_gate
        if len(tr.hits) >= 3:  # known velocity: it changes by at most half a body length per frame
            gate = min(gate, (0.5 * ref + 0.3 * tr.speed_px()) * gap + 3.0)  # (+30 % of the speed)
        return px, py, gate, step_gate, ref

    def associate(
        self, k: int, gray: np.ndarray, cands: list[Candidate], pool: list[_Tracklet], seg=None
    ) -> set[int]:
        """Extend the tracklets of ``pool`` by the candidates within their gates (greedy, cheapest
        first); returns the indices of the candidates taken."""
        assert self.det is not None and self.frames is not None
        if self.options.target == "blob":
            self.regions.setdefault(k, []).extend(cands)
        pairs = []
        for ti, tr in enumerate(pool):
            px, py, gate, step_gate, _ = self.gates(tr, k)
            area, size = tr.area(), tr.det_length()
            last = tr.blobs[-1]
            for ci, c in enumerate(cands):
                ratio = c.area_px / area
                if not (0.5 <= ratio <= 2.0) or not (1 / 3 <= c.length_px / size <= 3.0):
                    continue
                dist = math.hypot(c.x_px - px, c.y_px - py)
                if dist <= gate and math.hypot(c.x_px - last.x_px, c.y_px - last.y_px) <= step_gate:
                    # nearer the prediction, the tracklet's size and (known shape) the robot's size first
                    cost = dist / gate + abs(math.log(ratio))
                    if self.model is not None:
                        cost += abs(math.log(c.area_px / self.model.area_px2))
                    pairs.append((cost, ti, ci))
        used_t, used_c = set(), set()
        for _, ti, ci in sorted(pairs):
            if ti in used_t or ci in used_c:
                continue
            used_t.add(ti)
            used_c.add(ci)
            blob = self.measure(gray, cands[ci], band_hint=pool[ti].speed_px(), seg=seg)
            if blob is not None:
                pool[ti].add(k, blob, cands[ci], self.fit(blob))
        return used_c

    def _follow(self, k: int, gray: np.ndarray, leader: _Tracklet) -> None:
        """Measure a confirmed target in a window around its prediction (full resolution)."""
        assert self.det is not None and self.frames is not None
        roi = self.frames.roi
        px, py, gate, _, ref = self.gates(leader, k)
        last = leader.blobs[-1]
        # the last region's box moved to the prediction, grown by a few times the recent
        # prediction error, the rotation of the box and the blur band
        dx, dy = px - last.x_px, py - last.y_px
        m = min(gate, 4 * leader.residual_px() + 8) + 0.1 * last.length_px + 12
        x0, y0, x1, y1 = last.bbox
        win = (
            int(max(roi[0], math.floor(x0 + dx - m))),
            int(max(roi[1], math.floor(y0 + dy - m))),
            int(min(roi[2], math.ceil(x1 + dx + m))),
            int(min(roi[3], math.ceil(y1 + dy + m))),
        )
        if win[2] - win[0] >= 8 and win[3] - win[1] >= 8:
            seg, cands = self.det.detect_window(gray, win)
            self.associate(k, gray, cands, [leader], seg)
            if leader.hits[-1] == k and _clipped(leader.blobs[-1].bbox, win, roi):
                leader.pop()  # the region reaches the window's edge: measure it again in a wide window
                half = 0.75 * max(last.length_px, ref * self.extent_ratio) + gate + 12
                win = (
                    int(max(roi[0], math.floor(px - half))),
                    int(max(roi[1], math.floor(py - half))),
                    int(min(roi[2], math.ceil(px + half))),
                    int(min(roi[3], math.ceil(py + half))),
                )
                seg, cands = self.det.detect_window(gray, win)
                self.associate(k, gray, cands, [leader], seg)

    def step(self, k: int, gray: np.ndarray) -> None:
        """One frame: follow the confirmed target in a window, or scan the ROI and associate;
        then the pose of every tracklet that fits the silhouette is refined against the image."""
        self._associate_frame(k, gray)
        if self.model is not None:
            for tr in self.alive:
                if tr.hits and tr.hits[-1] == k and tr.fits[-1] >= SCORE_MIN:
                    tr.poses[k] = self.refine(gray, tr.blobs[-1], tr.poses.get(k - 1))
                    if k % shadow.CHECK_EVERY == 0:
                        self.look_for_twin(k, gray, tr)

    def look_for_twin(self, k: int, gray: np.ndarray, tr: _Tracklet) -> None:
        """The shadow check's look at frame ``k`` for a tracklet with a fitted pose there."""
        pose = tr.poses.get(k)
        if pose is None:
            return
        assert self.robot is not None and self.scale and self.bl_px and self.frames is not None
        hull = silhouette_polygons(self.robot, self.options.view)[0]
        tr.checked[k] = (pose.x_px, pose.y_px)
        plain = self.frames.plain_background
        look = shadow.twin_look(
            gray,
            self.frames.background if plain is None else plain,
            hull,
            self.scale,
            (pose.x_px, pose.y_px),
            pose.angle_deg,
            self.bl_px,
            k,
        )
        if look is not None:
            tr.twins[k] = look

    def shadow_doubts(self, chain: list[_Tracklet]) -> tuple[shadow.ShadowVerdict, set[int]]:
        """The shadow check over the chain (:func:`trackkit.vision.shadow.judge`) and the frames
        it takes from ``ok``: the whole chain's where it is the shadow or cannot be told from it
        (a target the user placed with ``--init`` is kept where the check cannot decide)."""
        if self.bl_px is None or not chain:
            return shadow.ShadowVerdict("none"), set()
        checked = sorted((k, xy) for t in chain for k, xy in t.checked.items())
        looks = [t.twins[k] for t in chain for k in sorted(t.twins)]
        verdict = shadow.judge(looks, [xy for _, xy in checked], self.bl_px)
        bad = verdict.state == "shadow" or (verdict.state == "undecided" and self.options.init is None)
        return verdict, ({k for t in chain for k in t.hits} if bad else set())

    def refine(self, gray: np.ndarray, blob: Blob, previous: PoseFit | None = None) -> PoseFit | None:
        """Refinement to sub-pixel: the silhouette aligned to the image
        (:func:`~trackkit.vision.refine.fit_pose`) from the pose of the region's moments; the nose
        as in the previous frame's fit, else where the third moment says. None when the fit fails
        (the frame's score then says so)."""
        off = self.offset
        assert self.robot is not None and self.scale and self.bl_px and off is not None
        assert self.frames is not None
        if previous is not None:  # continuity: the axis direction nearest the last fitted angle
            first = blob.axis_deg + 180.0 * round((previous.angle_deg - blob.axis_deg) / 180.0)
        else:
            first = blob.axis_deg if blob.skew * off.skew_sign >= 0 else blob.axis_deg + 180.0
        best: PoseFit | None = None
        # the other nose too where there is no previous fit, or this one fits worse than the last
        for ang in (first, first + 180.0):
            a = math.radians(ang)
            ref = (
                blob.x_px - (off.forward_px * math.cos(a) - off.up_px * math.sin(a)),
                blob.y_px - (-off.forward_px * math.sin(a) - off.up_px * math.cos(a)),
            )
            pose = fit_pose(
                gray,
                self.frames.background,
                silhouette_polygons(self.robot, self.options.view),
                self.scale,
                ref,
                ang,
                body_px=self.bl_px,
                max_shift_px=MAX_REFINE_BL * self.bl_px,
                split_row=self.frames.waterline_px,
            )
            if pose is not None and (best is None or pose.cc > best.cc):
                best = pose
            if previous is not None and best is not None and best.cc >= previous.cc - FLIP_CHECK_CC:
                break
        return best

    def _associate_frame(self, k: int, gray: np.ndarray) -> None:
        """Follow the confirmed target in a window, or scan the ROI and associate (one frame)."""
        assert self.det is not None and self.frames is not None
        det, alive, opt = self.det, self.alive, self.options
        leader = max(alive, key=lambda t: t.fit_sum) if alive else None
        confirmed = (
            det.f > 1
            and leader is not None
            and len(leader.hits) >= 10
            and leader.hits[-1] == k - 1
            and leader.recent_fit() >= SCORE_MIN
        )
        if confirmed:
            assert leader is not None
            # large frames: a confirmed target is followed in a window, the ROI scanned only
            # every SCAN_EVERY frames (or while other tracklets are alive) for new targets
            self._follow(k, gray, leader)
            self._scan_in -= 1
            # no rival that fits the silhouette (clutter of the wrong shape is no reason to scan)
            rivals = [
                t for t in alive if t is not leader and (self.model is None or t.recent_fit() >= SCORE_MIN)
            ]
            if self._scan_in > 0 and not rivals:
                alive[:] = [t for t in alive if k - t.hits[-1] <= opt.max_gap]
                det.update_threshold(self.tracks)
                return
        self._scan_in = SCAN_EVERY
        cands = self.candidates(gray)
        pool = alive
        if confirmed:
            assert leader is not None
            pool = [t for t in alive if t is not leader]
            if leader.hits[-1] == k:  # its region is taken
                lb = leader.blobs[-1]
                near = 0.6 * lb.length_px
                cands = [c for c in cands if math.hypot(c.x_px - lb.x_px, c.y_px - lb.y_px) > near]
        used = self.associate(k, gray, cands, pool)
        # new tracklets: not specks (2 % of the largest region), and once a target is confirmed,
        # only regions of a comparable size (half its area)
        floor = 0.02 * max((c.area_px for c in cands), default=0.0)
        is_blob = opt.target == "blob"
        if is_blob:  # a small ball beside a large person walking by is still a candidate (a 6 px disc)
            floor = min(floor, 28.0)
        compact_leader = not is_blob or (leader is not None and leader.recent_fit() >= SCORE_MIN)
        if leader is not None and len(leader.hits) >= 10 and compact_leader:
            floor = max(floor, 0.5 * leader.area())
        for ci, c in enumerate(cands):
            if ci in used or c.area_px < floor or not self.plausible(c):
                continue
            blob = self.measure(gray, c, band_hint=0.0)
            if blob is not None:
                tr = _Tracklet()
                tr.add(k, blob, c, self.fit(blob))
                self.tracks.append(tr)
                alive.append(tr)
        # a tracklet must be confirmed in consecutive frames before it may bridge gaps
        alive[:] = [t for t in alive if k - t.hits[-1] <= (opt.max_gap if len(t.hits) >= 3 else 0)]
        det.update_threshold(self.tracks)

    def best_chain(self) -> list[_Tracklet]:
        """The tracklets that make the target's track (see :func:`_best_chain`)."""
        blob = self.options.target == "blob"  # a blob: compact, moving (:mod:`trackkit.vision.blobchoice`)
        evidence = (lambda t: blobchoice.evidence(t, t.size_px())) if blob else None
        return _best_chain(self.tracks, self.options, self.fps, self.bl_px, self.model is not None, evidence)

    # ------------------------------------------------------------------ the run
    def run(self, path: str | Path) -> TrackResult:
        """Track the target of one video (or image sequence) from its first selected frame to its last."""
        opt, robot = self.options, self.robot
        src = open_source(path, fps=opt.fps, start=opt.start, end=opt.end)
        stream = src.frames()
        total = (opt.end or src.container_frames or 0) - opt.start
        nbuf = buffer_frames(src.width, src.height, total)
        buf: list[tuple[int, np.ndarray]] = []
        for k, gray in stream:
            buf.append((k, gray))
            if len(buf) == 1 and opt.target == "robot" and robot is not None:
                silhouette_moments(robot, opt.view)  # cached, while the decoder fills the buffer
                _ = self.model
            if len(buf) >= nbuf:
                break
        frames = self.background_model(
            path, src, buf, whole=len(buf) < nbuf and opt.start == 0 and opt.end is None
        )
        self.start(frames, src.fps, [g for _, g in buf])
        for k, gray in buf:
            self.step(k, gray)
        buf_len = len(buf)
        frame_ids = [k for k, _ in buf]
        buf = []
        for k, gray in stream:
            self.step(k, gray)
            frame_ids.append(k)
        if not frame_ids:
            raise InputError(f"{path}: expected frames in the selected range, found none")
        if not self.tracks and self.model is not None:  # a result (every frame lost), not bad input
            src.warnings.append(
                f"no region of about the robot's size ({self.model.area_px2:.0f} px² at "
                f"{self.scale:g} px/mm) in {len(frame_ids)} frames: check the scale and view, "
                "or track it as target blob"
            )
        chain = self.best_chain()
        if opt.init is not None and _seeded(self.tracks, opt.init, opt.start) is None:
            x, y, k = opt.init
            src.warnings.append(
                f"--init {x:g},{y:g}@{opt.start if k is None else k}: expected a target region there, "
                "found none; the target was chosen automatically"
            )
        doubtful: set[int] = set()
        if opt.target == "blob" and chain:  # frames where the choice or the measurement is in doubt
            doubtful, lines = blobchoice.doubts(
                chain, self.tracks, self.regions, user_chose=opt.init is not None
            )
            src.warnings.extend(lines)
        twin, shadowed = self.shadow_doubts(chain)  # the robot's shadow (or reflection) is never ok
        if shadowed:
            doubtful |= shadowed
            line = shadow.warning(twin, len(shadowed))
            if line:
                src.warnings.append(line)
        records = _records(chain, frame_ids)
        result = _finish(
            path,
            src,
            records,
            opt,
            robot,
            self.scale,
            self.scale_from,
            frames.waterline_px,
            frames.waterline_from,
            frames.polarity,
            frames.background,
            buf_len,
            frames.waterline_rejected,
            doubtful,
        )
        result.info = dataclasses.replace(
            result.info, polarity_from=frames.polarity_from, shadow_check=twin.state
        )
        result.trial.meta.extra["tracking"] = result.info.to_dict()
        return result


def _records(chain: list[_Tracklet], frame_ids: list[int]) -> list[dict[str, Any]]:
    """One record per frame: the chain's measured region there (``found``) and its fitted pose, or nothing."""
    records = []
    by_frame = {k: b for t in chain for k, b in zip(t.hits, t.blobs, strict=True)}
    poses = {k: p for t in chain for k, p in t.poses.items()}
    for k in frame_ids:
        b = by_frame.get(k)
        rec: dict[str, Any] = {"frame": k, "found": b is not None}
        if b is not None:
            rec.update(
                cx=b.x_px,
                cy=b.y_px,
                area=b.area_px,
                axis=b.axis_deg,
                skew=b.skew,
                length=b.length_px,
                lam1=_lambda1(b),
                lam2=principal_moments(b.cov)[1],
                edge=b.touches_edge,
            )
            if k in poses:  # refined: the fitted pose, or (fit failed) NaN
                p = poses[k]
                rec["fit_tried"] = True
                if p is not None:
                    rec.update(fit_x=p.x_px, fit_y=p.y_px, fit_angle=p.angle_deg, fit_cc=p.cc)
        records.append(rec)
    return records


def track_video(path: str | Path, options: TrackOptions, robot: Robot) -> TrackResult:
    """Track the target of one video (see the module notes); returns trial, metrics and info.

    ``Tracker(options, robot).run(path)`` for each background hypothesis
    (:func:`background_hypotheses`) in turn, until one passes the run's self-check;
    :func:`better_run` says which run is kept.

    Examples
    --------
    >>> track_video("/nonexistent.mp4", TrackOptions(), None)
    Traceback (most recent call last):
    ...
    trackkit.errors.InputError: /nonexistent.mp4: expected a readable video file, found nothing there
    """
    kept: TrackResult | None = None
    tried: list[str] = []
    for opt in background_hypotheses(options):
        result = Tracker(opt, robot).run(path)
        tried.append(
            f"{_hypothesis_name(opt)}, {result.info.polarity} "
            f"({result.info.frames_ok} of {result.info.frames} frames ok)"
        )
        kept = result if kept is None else better_run(kept, result)
        if kept.info.verdict != "failed":
            break
    assert kept is not None
    if len(tried) > 1:
        kept.info = dataclasses.replace(
            kept.info, background_from=f"auto: tried {'; '.join(tried)}; kept {kept.info.background}"
        )
        kept.trial.meta.extra["tracking"] = kept.info.to_dict()
    return kept


def _hypothesis_name(opt: TrackOptions) -> str:
    return opt.background + (" faint" if opt.faint else "")


def background_hypotheses(options: TrackOptions) -> list[TrackOptions]:
    """The options of each background hypothesis to try, in order.

    ``--background median`` or ``resolved``: that one. ``auto`` (robot): the median; then
    ``resolved`` (a slow target, which the median holds as background) with the faint-target
    foreground (a matched filter, ``faint``); then the median with that foreground.
    ``auto`` (blob): the median alone (arbitrary scenes hold other moving things of the
    target's polarity).

    On the 20 development scenes (seeds 1000-1019) alone, frames ``ok``: median 849,
    ``resolved`` 1,080, ``resolved`` faint 1,356, median faint 1,075; the faint foreground
    found what ``resolved`` alone did and more, so plain ``resolved`` is not a step.

    Examples
    --------
    >>> [(o.background, o.faint) for o in background_hypotheses(TrackOptions())]
    [('median', False), ('resolved', True), ('median', True)]
    >>> [o.background for o in background_hypotheses(TrackOptions(target="blob"))]
    ['median']
    """
    if options.background != "auto":
        return [options]
    if options.target != "robot":
        return [dataclasses.replace(options, background="median")]
    return [
        dataclasses.replace(options, background="median"),
        dataclasses.replace(options, background="resolved", faint=True),
        dataclasses.replace(options, background="median", faint=True),
    ]


def better_run(first: TrackResult, other: TrackResult) -> TrackResult:
    """The run to keep of two background hypotheses: ``other`` only when it has more ``ok``
    frames, is one track segment, and is not a still ghost (its ``ok`` positions span at
    least :data:`GHOST_EXTENT_BL` body lengths); else ``first``.

    A slow robot's ghost (the median held it where it sat longest, and a background of the
    other side leaves that region standing out) keeps the robot's shape but never moves.
    A later hypothesis finds more clutter (a lower threshold), and a track of several
    segments is where the chain may have jumped to it across a gap: on seed 1042 (three
    robot-sized distractors) such a run was 36 frames of a distractor flagged ``ok``.
    """
    if other.info.frames_ok <= first.info.frames_ok:
        return first
    d = other.trial.data
    ok = (d["flag"] == "ok").to_numpy()
    if other.info.segments > 1 and not segments_join(d, other.info.body_length_px, other.info.fps):
        return first
    x, y = d["x_px"].to_numpy(float)[ok], d["y_px"].to_numpy(float)[ok]
    extent = math.hypot(float(np.ptp(x)), float(np.ptp(y))) if ok.any() else 0.0
    body = other.info.body_length_px
    if math.isfinite(body) and extent < GHOST_EXTENT_BL * body:
        return first
    return other


def segments_join(data: pd.DataFrame, body_px: float, fps: float) -> bool:
    """Whether each track segment of a run's table (``frame``, ``x_px``, ``y_px``, ``flag``,
    ``segment``) continues the one before it: the ``ok`` positions either side of each break
    are one body moving plausibly (:func:`~trackkit.vision.junction.junction_consistent`).

    Examples
    --------
    >>> k = np.arange(20)
    >>> flag, seg = ["ok"] * 8 + ["lost"] * 6 + ["ok"] * 6, [0] * 8 + [-1] * 6 + [1] * 6
    >>> d = pd.DataFrame({"frame": k, "x_px": 4.0 * k, "y_px": 0.0 * k, "flag": flag, "segment": seg})
    >>> segments_join(d, 100.0, 100.0)
    True
    >>> d.loc[14:, "y_px"] = 50.0  # the second segment is half a body length to the side
    >>> segments_join(d, 100.0, 100.0)
    False
    """
    ok = data[(data["flag"] == "ok") & (data["segment"] >= 0)]
    pieces = [g for _, g in ok.groupby("segment", sort=True)]
    if not (math.isfinite(body_px) and math.isfinite(fps)):
        return False
    for a, b in zip(pieces[:-1], pieces[1:], strict=False):
        xy_a, xy_b = a[["x_px", "y_px"]].to_numpy(float), b[["x_px", "y_px"]].to_numpy(float)
        if not junction_consistent(
            a["frame"].to_numpy(float), xy_a, b["frame"].to_numpy(float), xy_b, body_px, fps
        ):
            return False
    return True


def _unwrap_axis(axis: np.ndarray) -> np.ndarray:
    out = axis.copy()
    prev = None
    for i, a in enumerate(axis):
        if not np.isfinite(a):
            continue
        if prev is not None:
            a = a + 180.0 * round((prev - a) / 180.0)
        out[i] = a
        prev = a
    return out


#: The per-frame columns of a measured region (NaN where none).
_MEASURED = ("cx", "cy", "area", "axis", "skew", "length", "lam1", "lam2")


def _finish(
    path,
    src,
    records,
    opt,
    robot,
    scale,
    scale_from,
    wl,
    wl_from,
    polarity,
    B,
    buf_len,
    wl_rejected,
    doubtful=frozenset(),
):
    df = pd.DataFrame(records)
    for col in (*_MEASURED, "fit_x", "fit_y", "fit_angle", "fit_cc"):
        if col not in df:
            df[col] = np.nan
    if "edge" not in df:
        df["edge"] = False
    df["fit_tried"] = df["fit_tried"].eq(True) if "fit_tried" in df else False
    found = df["found"].to_numpy(bool)
    if found.sum() < 2:  # nothing to track is a result: every frame lost, verdict failed
        ids = df["frame"].to_numpy(int)
        return _nothing_found(
            path, src, ids, opt, robot, scale, scale_from, wl, wl_from, polarity, B, buf_len, wl_rejected
        )
    frames = df["frame"].to_numpy(int)
    t_s, timing = src.times_s(frames)
    bl_mm = robot.body.length_mm if (robot is not None and opt.target == "robot") else None
    warnings = list(src.warnings)

    # scale
    off = None
    if opt.target == "robot":
        if not scale:
            lam_med = float(np.nanmedian(df["lam1"]))
            sil = silhouette_moments(robot, opt.view)
            lam_mm = 0.5 * (sil.cov_mm2[0] + sil.cov_mm2[2]) + math.sqrt(
                0.25 * (sil.cov_mm2[0] - sil.cov_mm2[2]) ** 2 + sil.cov_mm2[1] ** 2
            )
            scale = math.sqrt(lam_med / lam_mm)
            for _ in range(2):
                off = silhouette_offset(robot, opt.view, scale, open_px=opt.open_px)
                scale *= math.sqrt(lam_med / off.lambda1_px2)
            scale_from = "estimated from the silhouette's second moment"
        off = silhouette_offset(robot, opt.view, scale, open_px=opt.open_px)
        body_px = scale * bl_mm
    else:
        body_px = float(np.nanmedian(df["length"]))
        if not scale:
            scale_from = None
    mm_known = bool(scale)

    # self-check per frame: the shape fit and jumps; a detection that fails either is dropped
    area_a, lam1_a, lam2_a = (df[c].to_numpy(float) for c in ("area", "lam1", "lam2"))
    if opt.target == "robot":
        model, sigma = off.shape(), SIGMA_ROBOT
    else:
        model = ShapeModel(*(float(np.nanmedian(v[found])) for v in (area_a, lam1_a, lam2_a)))
        sigma = SIGMA_BLOB
    fit_score = np.where(found, shape_scores(area_a, lam1_a, lam2_a, model, sigma), np.nan)
    tried = found & df["fit_tried"].to_numpy(bool)
    if tried.any():  # refined against the image: a poor (or failed) silhouette fit is not ok
        residual = fit_residual_scores(df["fit_cc"].to_numpy(float)[tried])
        fit_score[tried] = np.minimum(fit_score[tried], residual)
    fits = found & (fit_score >= SCORE_MIN)
    if doubtful:  # frames where another object could as well be the target (blob): never ok
        fits &= ~np.isin(frames, sorted(doubtful))
    if opt.target == "robot" and found.any() and float(np.nanmedian(fit_score)) < POOR_FIT:
        # the run as a whole does not look like the robot (the verdict's "poor silhouette fit"):
        # the few detections that happen to fit are clutter, never ok frames
        fits[:] = False
    fi = np.flatnonzero(fits)
    jumps = jump_outliers(frames[fi], df["cx"].to_numpy(float)[fi], df["cy"].to_numpy(float)[fi], body_px)
    fits[fi[jumps]] = False
    fits[short_runs(fits)] = False
    n_rejected = int((found & ~fits).sum())
    nofit = bool(fits.sum() < 2)  # nothing fits: measured as found, but every frame lost, metrics null
    if not nofit:
        df.loc[found & ~fits, [*_MEASURED, "fit_x", "fit_y", "fit_angle"]] = np.nan
        found = fits
        df["found"] = found

    # orientation: unwrap, then choose nose vs tail once for the track
    ang = _unwrap_axis(df["axis"].to_numpy(float))
    cx, cy = df["cx"].to_numpy(float), df["cy"].to_numpy(float)
    flip_from = "motion"
    if opt.target == "robot":
        sgn = np.where(np.abs(((ang - df["axis"].to_numpy(float)) / 180.0).round() % 2) == 1, -1.0, 1.0)
        skew_along = df["skew"].to_numpy(float) * sgn
        lam = df["lam1"].to_numpy(float)
        norm = skew_along / np.where(lam > 0, lam, np.nan) ** 1.5
        vote = np.nansum(np.sign(norm) * off.skew_sign * np.minimum(np.abs(norm) / 0.05, 1.0))
        n_votes = np.isfinite(norm).sum()
        if n_votes and abs(vote) > 0.2 * n_votes:
            if vote < 0:
                ang = ang + 180.0
            flip_from = "shape (third moment vs the silhouette's)"
        else:
            flip_from = "motion (shape vote weak)"
    if flip_from.startswith("motion"):
        good = found & np.isfinite(cx)
        tt = t_s[good]
        if good.sum() >= 3:
            vx = np.gradient(cx[good], tt)
            vy = -np.gradient(cy[good], tt)
            sp = np.hypot(vx, vy)
            mov = sp >= 0.2 * sp.max() if sp.max() > 0 else np.zeros_like(sp, bool)
            a = np.radians(ang[good])
            score = np.sum((np.cos(a) * vx + np.sin(a) * vy)[mov] / sp[mov]) if mov.any() else 0.0
            if score < 0:
                ang = ang + 180.0
    # keep the first angle within (-180, 180]
    first = ang[np.isfinite(ang)][0]
    ang = ang - 360.0 * round(first / 360.0)

    # reference point
    xr, yr = cx.copy(), cy.copy()
    n_refined = 0
    if opt.target == "robot":
        a = np.radians(ang)
        xr = cx - (off.forward_px * np.cos(a) - off.up_px * np.sin(a))
        yr = cy - (-off.forward_px * np.sin(a) - off.up_px * np.cos(a))
        # where the silhouette was fitted to the image with the track's nose: its pose
        d_ang = (df["fit_angle"].to_numpy(float) - ang + 180.0) % 360.0 - 180.0
        fitted = found & np.isfinite(d_ang) & (np.abs(d_ang) < 90.0)
        xr[fitted] = df["fit_x"].to_numpy(float)[fitted]
        yr[fitted] = df["fit_y"].to_numpy(float)[fitted]
        ang[fitted] += d_ang[fitted]
        n_refined = int(fitted.sum())

    # gaps
    flag = np.where(found, "ok", "lost").astype(object)
    flag[found & df["edge"].to_numpy(bool)] = "edge"
    # a few frames clear of the border among frames at it are the same body at the border (its
    # touch test flickered), not a run to trust: a held-out scene's one ok frame 360 px off
    flag[short_runs(flag == "ok")] = "edge"
    idx = np.flatnonzero(found)
    seg = np.full(len(df), -1, int)
    x_i, y_i, a_i = xr.copy(), yr.copy(), ang.copy()
    seg_id = 0
    start = idx[0]
    for i0, i1 in zip(idx[:-1], idx[1:], strict=False):
        gap = i1 - i0 - 1
        if 0 < gap <= opt.max_gap:
            for arr, src_arr in ((x_i, xr), (y_i, yr), (a_i, ang)):
                arr[i0 + 1 : i1] = np.interp(np.arange(i0 + 1, i1), [i0, i1], [src_arr[i0], src_arr[i1]])
            flag[i0 + 1 : i1] = "interpolated"
        elif gap > opt.max_gap:
            seg[start : i0 + 1] = seg_id
            seg_id += 1
            start = i1
    seg[start : idx[-1] + 1] = seg_id
    if nofit:
        flag[:] = "lost"
    n_interp = int((flag == "interpolated").sum())
    n_lost = int((flag == "lost").sum())
    if n_lost:
        warnings.append(f"target not found in {n_lost} frame(s); {seg_id + 1} track segment(s)")
    if n_rejected:
        warnings.append(f"{n_rejected} detection(s) dropped by the self-check (shape fit or jump)")

    # world coordinates
    s_mm = scale if mm_known else 1.0  # px per (mm or, without a scale, px)
    vname, aname = ("z_mm", "pitch_deg") if opt.view == "side" else ("y_mm", "heading_deg")
    y_ref = wl if (opt.view == "side" and wl is not None) else (src.height - 1)
    data = pd.DataFrame(
        {
            "frame": frames,
            "t_s": t_s,
            "x_px": x_i,
            "y_px": y_i,
            "angle_deg": a_i,
            "x_mm": x_i / s_mm,
            vname: (y_ref - y_i) / s_mm,
            aname: a_i,
        }
    )
    bl_units = bl_mm if mm_known and bl_mm else (body_px / s_mm)
    smoother, smoother_meta = _metrics_smoother(data, seg, opt, src.fps)
    noisy = None if nofit else speed_noise_warning(smoother_meta)
    if noisy:
        warnings.append(noisy)
    kin_cols = _segment_kinematics(data, seg, bl_units, smoother, opt.view)
    for c, v in kin_cols.items():
        data[c] = v
    if nofit:  # what was found is not the target: no position (nor its derivatives) is reported
        data.loc[:, [c for c in data.columns if c not in ("frame", "t_s")]] = np.nan
    data["area_px"] = df["area"].to_numpy(float)
    data["score"] = fit_score
    data["flag"] = flag
    data["segment"] = seg
    meta = dict(
        source="video",
        view=opt.view,
        fps=src.fps,
        body_length_mm=bl_units if mm_known else None,
        robot=robot.name if (robot is not None and opt.target == "robot") else None,
        provenance=[{"file": str(path), "tool": "trackkit track"}],
    )
    fields = {
        "video": str(path),
        "view": opt.view,
        "target": opt.target,
        "frames": int(len(df)),
        "frames_tracked": 0 if nofit else int(found.sum()),  # detections that passed the self-check
        "frames_interpolated": n_interp,
        "frames_lost": n_lost,
        "segments": int(seg_id + 1),
        "fps": src.fps,
        "timing": timing,
        "px_per_mm": scale if mm_known else None,
        "scale_from": scale_from,
        "body_length_px": body_px,
        "waterline_px": wl,
        "waterline_from": wl_from,
        "polarity": polarity,
        "nose_from": flip_from,
        "reference_point": (
            (
                f"hull outline centroid: the silhouette fitted to the image in {n_refined} frame(s) "
                "(ECC over x, y and angle); elsewhere the segmented centroid minus the silhouette offset "
                f"({off.forward_px:.2f} px forward, {off.up_px:.2f} px up in the body frame)"
            )
            if opt.target == "robot"
            else "blob centroid (centroid of the segmented region)"
        ),
        "background_frames": int(buf_len),
        "smoother": smoother_meta,
        "background": opt.background,
        "faint": opt.faint,
    }
    meta["extra"] = {"tracking": {**fields, "warnings": warnings}, "smoother": smoother_meta}
    trial_units = make_trial(data, origin=str(path), **meta)
    if nofit:
        from trackkit.analysis import leap, swim

        keys = leap.KEYS if opt.view == "side" else swim.KEYS
        metrics = {k: math.nan for k in keys if not (opt.target == "blob" and k == "pitch_at_exit_deg")}
        metrics["definitions"] = {"null": "no frame fits the target (see the warnings)"}
    else:
        outline = None
        if opt.target == "robot" and opt.view == "side" and mm_known:  # flight g over fully airborne samples
            from trackkit.geometry import hull_outline_mm

            outline = hull_outline_mm(robot.hull.side)
        metrics = _metrics(trial_units, seg, opt, bl_units, wl, mm_known, outline, smoother)
        metrics["definitions"]["smoothing_window"] = (
            f"{smoother.window} samples, cubic: {smoother_meta['window_from']} "
            "(tracking.smoother: the noise and speed uncertainty it was chosen from)"
        )
    if nofit:
        warnings.append(
            f"no frame fits the target (median fit score {float(np.nanmedian(fit_score)):.2f}): "
            "every frame lost, metrics null"
        )
    ok_idx = np.flatnonzero(flag == "ok")
    third = max(1, len(ok_idx) // 3)
    area_ok = df["area"].to_numpy(float)
    facts = RunFacts(
        target=opt.target,
        view=opt.view,
        fps=src.fps,
        fps_from=src.fps_from,
        frames=int(len(df)),
        frames_ok=int(len(ok_idx)),
        segments=int(seg_id + 1),
        median_score=float(np.nanmedian(fit_score)),
        area_early_px2=float(np.median(area_ok[ok_idx[:third]])) if len(ok_idx) >= 6 else math.nan,
        area_late_px2=float(np.median(area_ok[ok_idx[-third:]])) if len(ok_idx) >= 6 else math.nan,
        max_speed_bl_s=float(metrics.get("max_speed_bl_s", math.nan)),
        flight_g_m_s2=float(metrics.get("flight_g_m_s2", math.nan)),
        waterline_auto_rejected=wl_rejected,
    )
    verdict, quality = run_warnings(facts)
    warnings.extend(quality)
    info = TrackInfo(
        **fields,
        warnings=tuple(warnings),
        verdict=verdict,
        frames_ok=int(len(ok_idx)),
        median_score=facts.median_score,
    )
    meta["extra"] = {"tracking": info.to_dict(), "smoother": smoother_meta}
    out = data.copy()
    if not mm_known:
        for c in out.columns:
            if c.endswith(("_mm", "_m_s")):
                out[c] = np.nan
    trial = make_trial(out, origin=str(path), **meta)
    return TrackResult(trial, metrics, info, B)


def _nothing_found(
    path, src, frames, opt, robot, scale, scale_from, wl, wl_from, polarity, B, buf_len, wl_rejected
) -> TrackResult:
    """The result of a run that found the target in fewer than two frames.

    A video in which nothing is found is a result, not bad input: every frame is ``lost``,
    every position and metric is null, and the verdict is ``failed``. The reason (no region
    of the robot's size, say) is among the warnings; the table has the columns of any track.
    """
    n = len(frames)
    t_s, timing = src.times_s(frames)
    robot_target = robot is not None and opt.target == "robot"
    mm_known = bool(scale)
    off = silhouette_offset(robot, opt.view, scale, open_px=opt.open_px) if (robot_target and scale) else None
    bl_mm = robot.body.length_mm if robot_target else None
    vname, aname = ("z_mm", "pitch_deg") if opt.view == "side" else ("y_mm", "heading_deg")
    cols = ("x_px", "y_px", "angle_deg", "x_mm", vname, aname)
    data = pd.DataFrame({"frame": frames, "t_s": t_s, **{c: np.zeros(n) for c in cols}})
    if n >= 2:  # the kinematic columns any track has (computed on a still track, then null)
        for c, v in _segment_kinematics(data, np.zeros(n, int), bl_mm or 1.0, Smoother(), opt.view).items():
            data[c] = v
    data.loc[:, [c for c in data.columns if c not in ("frame", "t_s")]] = np.nan
    data["area_px"] = np.nan
    data["score"] = np.nan
    data["flag"] = np.full(n, "lost", dtype=object)
    data["segment"] = -1
    warnings = list(src.warnings)
    warnings.append(f"target not found in {n} frame(s); 0 track segment(s)")
    fields = {
        "video": str(path),
        "view": opt.view,
        "target": opt.target,
        "frames": n,
        "frames_tracked": 0,
        "frames_interpolated": 0,
        "frames_lost": n,
        "segments": 0,
        "fps": src.fps,
        "timing": timing,
        "px_per_mm": scale if mm_known else None,
        "scale_from": scale_from if mm_known else None,
        "body_length_px": scale * bl_mm if (mm_known and bl_mm) else math.nan,
        "waterline_px": wl,
        "waterline_from": wl_from,
        "polarity": polarity,
        "nose_from": "",
        "reference_point": (
            "hull outline centroid: segmented centroid minus the silhouette offset "
            f"({off.forward_px:.2f} px forward, {off.up_px:.2f} px up in the body frame)"
            if off is not None
            else "hull outline centroid"
            if robot_target
            else "blob centroid (centroid of the segmented region)"
        ),
        "background_frames": int(buf_len),
        "smoother": (opt.smoother or Smoother()).info(src.fps),
        "background": opt.background,
        "faint": opt.faint,
    }
    from trackkit.analysis import leap, swim

    keys = leap.KEYS if opt.view == "side" else swim.KEYS
    blob_only = opt.target == "blob"
    metrics: dict[str, Any] = {k: math.nan for k in keys if not (blob_only and k == "pitch_at_exit_deg")}
    metrics["definitions"] = {"null": "the target was not found (see the warnings)"}
    facts = RunFacts(
        target=opt.target,
        view=opt.view,
        fps=src.fps,
        fps_from=src.fps_from,
        frames=n,
        frames_ok=0,
        segments=0,
        median_score=math.nan,
        area_early_px2=math.nan,
        area_late_px2=math.nan,
        max_speed_bl_s=math.nan,
        flight_g_m_s2=math.nan,
        waterline_auto_rejected=wl_rejected,
    )
    verdict, quality = run_warnings(facts)
    warnings.extend(quality)
    info = TrackInfo(**fields, warnings=tuple(warnings), verdict=verdict, frames_ok=0, median_score=math.nan)
    meta = dict(
        source="video",
        view=opt.view,
        fps=src.fps,
        body_length_mm=bl_mm if mm_known else None,
        robot=robot.name if robot_target else None,
        provenance=[{"file": str(path), "tool": "trackkit track"}],
        extra={"tracking": info.to_dict(), "smoother": (opt.smoother or Smoother()).info(src.fps)},
    )
    return TrackResult(make_trial(data, origin=str(path), **meta), metrics, info, B)


def _metrics_smoother(
    data: pd.DataFrame, seg: np.ndarray, opt: TrackOptions, fps: float
) -> tuple[Smoother, dict]:
    """The smoother of the track's derivatives and metrics, and its metadata (``smoother`` in metrics.json).

    The window given, else the one :func:`~trackkit.analysis.kinematics.auto_smoother` chooses from
    the position noise of the longest segment, short enough to follow its positions and its angle
    (one window for every segment and metric).
    """
    if opt.smoother is not None:
        return opt.smoother, {**opt.smoother.info(fps), "window_from": "given"}
    ids, counts = np.unique(seg[seg >= 0], return_counts=True)
    if not len(ids):
        return Smoother(), {**Smoother().info(fps), "window_from": "default (no track segment)"}
    part = data[seg == ids[int(np.argmax(counts))]]
    vname, aname = ("z_mm", "pitch_deg") if opt.view == "side" else ("y_mm", "heading_deg")
    t = part["t_s"].to_numpy(float)
    positions = [part["x_mm"].to_numpy(float), part[vname].to_numpy(float)]
    sm, why = auto_smoother(t, positions, rates=[part[aname].to_numpy(float)])  # the angle's rate is a metric
    return sm, {**sm.info(fps), **why}


def _segment_kinematics(
    data: pd.DataFrame, seg: np.ndarray, bl: float, smoother: Smoother, view: str
) -> dict:
    cols: dict[str, np.ndarray] = {}
    for s in np.unique(seg[seg >= 0]):
        m = seg == s
        if m.sum() < 2:
            continue
        part = make_trial(data[m].reset_index(drop=True), view=view)
        kin = kinematics(part, body_length_mm=bl, smoother=smoother)
        for c in kin.columns:
            if c.endswith(("_m_s", "_bl_s", "_deg_s")):
                cols.setdefault(c, np.full(len(data), np.nan))[m] = kin[c].to_numpy()
    return cols


def _metrics(
    trial: Trial,
    seg: np.ndarray,
    opt: TrackOptions,
    bl: float,
    wl,
    mm_known: bool,
    outline_mm=None,
    smoother: Smoother | None = None,
) -> dict:
    ids, counts = np.unique(seg[seg >= 0], return_counts=True)
    longest = ids[int(np.argmax(counts))]
    sm = smoother or opt.smoother or Smoother()
    given = opt.smoother if opt.smoother != Smoother() else None  # the default 9 may be cut down
    if given is not None and given.window > counts.max():  # a chosen window is never clamped
        raise InputError(
            f"smoothing window: expected at most {int(counts.max())} samples (the longest track segment), "
            f"found {given.window} (a longer window would be cut down to the segment: one polynomial)"
        )
    part = make_trial(trial.data[seg == longest].reset_index(drop=True), meta=trial.meta)
    if opt.view == "side":
        m = side_metrics(
            part,
            body_length_mm=bl,
            waterline_z_mm=0.0 if wl is not None else None,
            smoother=sm,
            outline_mm=outline_mm,
        )
        if not mm_known:
            m["exit_speed_m_s"] = m["flight_g_m_s2"] = math.nan
            m["definitions"]["units"] = "no scale: metrics in body lengths only; m/s and m/s² are null"
        if opt.target == "blob":  # a blob's axis is not the robot's pitch
            m.pop("pitch_at_exit_deg", None)
            m["definitions"].pop("pitch_at_exit_deg", None)
    else:
        m = top_metrics(part, body_length_mm=bl, smoother=sm)
        if not mm_known:
            m["definitions"]["units"] = "no scale: body length measured in pixels from the video"
    m["definitions"]["segment"] = "metrics use the longest continuous track segment"
    return m
