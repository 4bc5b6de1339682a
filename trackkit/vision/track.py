"""Track one target through a video: the body reference point, its orientation, and metrics.

Pipeline (one pass over the video, frames streamed):

1. **Background**: per-pixel median of frames spread over a bounded buffer of the
   first frames (:mod:`trackkit.vision.background`); water line given, detected in
   it (``auto``) or absent.
2. **Segmentation and association** (:mod:`trackkit.vision.segment`): each frame is
   searched only in a window around the position predicted from the last two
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
   ``--target robot``: the region's centroid minus the known offset between the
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
7. **Derivatives**: Savitzky–Golay (:mod:`trackkit.analysis.kinematics`) per segment;
   the window is in the trial metadata and the metric definitions.
"""

from __future__ import annotations

import math
import statistics
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import pandas as pd

from trackkit.analysis.kinematics import Smoother, kinematics
from trackkit.analysis.leap import side_metrics
from trackkit.analysis.swim import top_metrics
from trackkit.config import Robot
from trackkit.errors import InputError
from trackkit.trial import Trial, make_trial
from trackkit.vision.background import buffer_frames, detect_waterline, median_background
from trackkit.vision.calibrate import read_calibration
from trackkit.vision.segment import BLUR_KSIZE, BLUR_PX, Blob, Candidates, candidates, disc, measure
from trackkit.vision.silhouette import silhouette_moments
from trackkit.vision.source import VideoSource

VIEWS = ("side", "top")
#: In large frames a confirmed lone target is followed in a window around its prediction; the
#: whole ROI is then scanned (at reduced resolution) every this many frames for new targets.
SCAN_EVERY = 10
TARGETS = ("robot", "blob")
POLARITIES = ("dark", "bright", "auto")


@dataclass
class TrackOptions:
    """What the user told the tracker (see ``trackkit track --help``)."""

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
    smoother: Smoother = field(default_factory=Smoother)
    open_px: int | None = None  # None: 3 px, or 2.5 mm (the rudder and tether are thinner) when scaled

    def validate(self) -> None:
        """Reject impossible option values with one-line errors."""
        if self.view not in VIEWS:
            raise InputError(f"--view: expected one of {list(VIEWS)}, found {self.view!r}")
        if self.target not in TARGETS:
            raise InputError(f"--target: expected one of {list(TARGETS)}, found {self.target!r}")
        if self.polarity not in POLARITIES:
            raise InputError(f"--polarity: expected one of {list(POLARITIES)}, found {self.polarity!r}")
        if self.px_per_mm is not None and not self.px_per_mm > 0:
            raise InputError(f"--px-per-mm: expected a positive number, found {self.px_per_mm}")
        if self.px_per_mm is not None and self.calib is not None:
            raise InputError("--px-per-mm and --calib: expected at most one scale, found both")
        if isinstance(self.waterline, str) and self.waterline not in ("auto", "none"):
            raise InputError(f"--waterline: expected auto or none, found {self.waterline!r}")
        if self.roi is not None:
            x0, y0, x1, y1 = self.roi
            if x1 <= x0 or y1 <= y0 or x0 < 0 or y0 < 0:
                raise InputError(f"--roi: expected X0,Y0,X1,Y1 with X0 < X1 and Y0 < Y1, found {self.roi}")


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
        raise InputError(f"--roi: expected four numbers X0,Y0,X1,Y1, found {text!r}")
    return vals  # type: ignore[return-value]


@dataclass
class TrackResult:
    """A tracked video: the trial, its metrics and how it was measured."""

    trial: Trial
    metrics: dict[str, Any]
    info: dict[str, Any]
    background: np.ndarray | None = None

    @property
    def quality(self) -> dict[str, Any]:
        """How well the target was followed: frame counts, segments, tracked fraction, warnings."""
        keys = ("frames", "frames_tracked", "frames_interpolated", "frames_lost", "segments", "warnings")
        out = {k: self.info[k] for k in keys if k in self.info}
        frames = int(self.info.get("frames") or 0)
        out["tracked_fraction"] = float(self.info.get("frames_tracked", 0)) / frames if frames else 0.0
        return out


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


_OFFSETS: dict[tuple, SilhouetteOffset] = {}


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
    key = (
        repr(robot.hull),
        repr(robot.thrusters),
        repr(robot.propeller),
        repr(robot.rudder),
        view,
        round(px_per_mm, 6),
        open_px,
    )
    if key in _OFFSETS:  # the same robot, view and scale: measured once per process
        return _OFFSETS[key]
    fw, up, lam, sk = [], [], [], []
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
        d = (blob.axis_deg - ang + 90.0) % 360.0 - 90.0  # the measured axis along or against the body
        sk.append(blob.skew if abs(d) < 90 else -blob.skew)
    off = SilhouetteOffset(
        float(np.mean(fw)), float(np.mean(up)), float(np.mean(lam)), float(np.sign(np.mean(sk)))
    )
    _OFFSETS[key] = off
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
class _Tracklet:
    """Consecutive detections of one object (frame indices and measured blobs)."""

    def __init__(self) -> None:
        self.hits: list[int] = []
        self.blobs: list[Blob] = []
        self.det_areas: list[float] = []
        self.det_lengths: list[float] = []

    def add(self, k: int, blob: Blob, cand: tuple) -> None:
        self.hits.append(k)
        self.blobs.append(blob)
        self.det_areas.append(cand[2])
        self.det_lengths.append(cand[4])

    def pop(self) -> None:
        """Forget the last hit."""
        for lst in (self.hits, self.blobs, self.det_areas, self.det_lengths):
            lst.pop()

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
        """Evidence that this is a real moving body: hits weighted by how well a constant
        acceleration through the previous three hits predicts each next one, and by area
        consistency (clutter jumps and changes size; a body moves smoothly)."""
        n = len(self.hits)
        if n < 4:
            return 0.5 * n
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
        return float(w.sum())

    def path_px(self) -> float:
        xs = np.array([b.x_px for b in self.blobs])
        ys = np.array([b.y_px for b in self.blobs])
        return float(np.hypot(np.diff(xs), np.diff(ys)).sum())


class _Detector:
    """Candidate regions at reduced resolution; precise soft-edged moments at full resolution."""

    def __init__(self, B: np.ndarray, roi, polarity: str, factor: int, open_px: int) -> None:
        self.B = B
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

    def _diff(self, small: np.ndarray) -> np.ndarray:
        d = self.Bs - small.astype(np.float32)
        return cv2.GaussianBlur(d if self.polarity == "dark" else -d, BLUR_KSIZE, BLUR_PX)

    def calibrate(self, frames: list[np.ndarray]) -> None:
        """Noise and an initial threshold from the buffered frames."""
        noises, tops = [], []
        for g in frames[:: max(1, len(frames) // 7)][:7]:
            d = self._diff(self._small(g))
            med = float(np.median(d))
            noises.append(1.4826 * float(np.median(np.abs(d - med))))
            tops.append(float(np.percentile(d, 99.9)))
        self.noise = max(float(np.median(noises)), 0.5)
        self.base_threshold = max(4.0 * self.noise, 8.0)
        self.threshold = max(self.base_threshold, 0.3 * float(np.median(tops)))

    def update_threshold(self, tracks: list[_Tracklet]) -> None:
        """Follow the contrast of the best tracklet so far (30 % of its low contrasts)."""
        if not tracks:
            return
        best = max(tracks, key=lambda t: len(t.hits))
        if len(best.hits) >= 3:
            c = _percentile_linear([b.contrast for b in best.blobs[-60:]], 10.0)
            self.threshold = max(self.base_threshold, 0.3 * c)

    def detect(self, gray: np.ndarray, keep: int = 12) -> list[tuple[float, float, float, tuple]]:
        """Candidates ``(x_px, y_px, area_px, bbox_full)`` in full-resolution pixels, largest first."""
        small = self._small(gray)
        M = (self._diff(small) > self.threshold).astype(np.uint8)
        if self.kernel is not None:
            M = cv2.morphologyEx(M, cv2.MORPH_OPEN, self.kernel)
        n, _, stats, cents = cv2.connectedComponentsWithStats(M, connectivity=8)
        f = self.f
        x0, y0 = self.roi[0], self.roi[1]
        out = []
        order = np.argsort(-stats[1:, 4])[:keep] + 1 if n > 1 else []
        for lab in order:
            area = float(stats[lab, 4]) * f * f
            if area < 6:
                continue
            bx, by, bw, bh = stats[lab, :4]
            bbox = (x0 + bx * f, y0 + by * f, x0 + (bx + bw) * f, y0 + (by + bh) * f)
            length = float(max(bw, bh)) * f
            out.append(
                (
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
        )

    def detect_window(self, gray: np.ndarray, win) -> tuple[Candidates, list]:
        """Full-resolution candidates in a window (same tuples as :meth:`detect`)."""
        seg = self._segment(gray, win)
        out = []
        for lab in range(1, len(seg.stats)):
            bx, by, bw, bh, area = (int(v) for v in seg.stats[lab])
            if area < 6:
                continue
            bbox = (win[0] + bx, win[1] + by, win[0] + bx + bw, win[1] + by + bh)
            out.append(
                (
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
        self, gray: np.ndarray, cand, wl, *, band_hint: float, seg: Candidates | None = None
    ) -> Blob | None:
        """Full-resolution soft-edged moments of the candidate's region."""
        band = int(min(8, 2 + math.ceil(0.5 * band_hint)))
        H, W = self.shape
        if seg is not None:
            return measure(
                seg,
                cand[5],
                self.B,
                gray,
                polarity=self.polarity,
                band_px=band,
                split_row=wl,
                image_shape=(H, W),
            )
        pad = band + self.open_px + 2 * self.f + 4
        bx0, by0, bx1, by1 = cand[3]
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
        bx0, by0, bx1, by1 = (v - o for v, o in zip(cand[3], (win[0], win[1], win[0], win[1]), strict=True))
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
        return measure(
            cand_full,
            lab,
            self.B,
            gray,
            polarity=self.polarity,
            band_px=band,
            split_row=wl,
            image_shape=(H, W),
        )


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
    tracks: list[_Tracklet], opt: TrackOptions, fps: float, bl_px: float | None
) -> list[_Tracklet]:
    """The most body-like tracklet (:meth:`_Tracklet.score`), extended by non-overlapping tracklets
    that continue its motion within the gate."""
    if not tracks:
        return []
    tracks = sorted(tracks, key=lambda t: t.score(), reverse=True)
    chain = [tracks[0]]
    for t in tracks[1:]:
        if len(t.hits) < 3:
            continue
        s0, s1 = t.hits[0], t.hits[-1]
        if any(not (s1 < c.hits[0] or s0 > c.hits[-1]) for c in chain):
            continue
        if not 0.5 <= t.area() / tracks[0].area() <= 2.0:
            continue
        before = [c for c in chain if c.hits[-1] < s0]
        after = [c for c in chain if c.hits[0] > s1]
        ok = False
        ref = bl_px or tracks[0].size_px()
        if before:
            c = max(before, key=lambda c: c.hits[-1])
            px, py, gap = c.predict(s0)
            gate = (
                min(opt.max_speed_bl_s * ref / fps * gap + 0.1 * ref, (0.5 * ref + 0.3 * c.speed_px()) * gap)
                + 3.0
            )
            ok = math.hypot(t.blobs[0].x_px - px, t.blobs[0].y_px - py) <= gate
        if after and not ok:
            c = min(after, key=lambda c: c.hits[0])
            gap = c.hits[0] - s1
            px, py, _ = t.predict(c.hits[0])
            gate = (
                min(opt.max_speed_bl_s * ref / fps * gap + 0.1 * ref, (0.5 * ref + 0.3 * t.speed_px()) * gap)
                + 3.0
            )
            ok = math.hypot(c.blobs[0].x_px - px, c.blobs[0].y_px - py) <= gate
        if ok:
            chain.append(t)
    return sorted(chain, key=lambda c: c.hits[0])


def _auto_polarity(frames: list[np.ndarray], B: np.ndarray, roi) -> str:
    x0, y0, x1, y1 = roi
    dark = bright = 0.0
    for g in frames[:: max(1, len(frames) // 5)][:5]:
        d = g[y0:y1:4, x0:x1:4].astype(np.float32) - B[y0:y1:4, x0:x1:4]  # every 4th pixel suffices
        dark += float(np.percentile(-d, 99.9))
        bright += float(np.percentile(d, 99.9))
    return "dark" if dark >= bright else "bright"


def track_video(path: str | Path, options: TrackOptions, robot: Robot) -> TrackResult:
    """Track the target of one video (see the module notes); returns trial, metrics and info.

    Examples
    --------
    >>> track_video("/nonexistent.mp4", TrackOptions(), None)
    Traceback (most recent call last):
    ...
    trackkit.errors.InputError: /nonexistent.mp4: expected a readable video file, found nothing there
    """
    opt = options
    opt.validate()
    src = VideoSource(path, fps=opt.fps, start=opt.start, end=opt.end)
    W, H = src.width, src.height
    roi = opt.roi or (0, 0, W, H)
    roi = (max(roi[0], 0), max(roi[1], 0), min(roi[2], W), min(roi[3], H))
    if roi[2] - roi[0] < 8 or roi[3] - roi[1] < 8:
        raise InputError(f"--roi: expected a window inside the {W}x{H} video, found {opt.roi}")
    scale = opt.px_per_mm
    scale_from = "--px-per-mm" if scale else None
    if opt.calib is not None:
        scale, scale_from = read_calibration(opt.calib), f"--calib {opt.calib}"
    bl_mm = robot.body.length_mm if (robot is not None and opt.target == "robot") else None
    if opt.open_px is None:
        opt.open_px = max(3, int(round(2.5 * scale))) if (scale and opt.target == "robot") else 3

    stream = src.frames()
    total = (opt.end or src.container_frames or 0) - opt.start
    nbuf = buffer_frames(W, H, total)
    buf: list[tuple[int, np.ndarray]] = []
    for k, gray in stream:
        buf.append((k, gray))
        if len(buf) == 1 and opt.target == "robot":
            # the silhouette's moments and offset (both cached) now, while the decoder fills the buffer
            silhouette_moments(robot, opt.view)
            if scale:
                silhouette_offset(robot, opt.view, scale, open_px=opt.open_px)
        if len(buf) >= nbuf:
            break
    B = median_background([g for _, g in buf])
    if opt.waterline == "none" or opt.view == "top":
        wl = None
        wl_from = "none"
    elif opt.waterline == "auto":
        wl = detect_waterline(B[roi[1] : roi[3], roi[0] : roi[2]]) + roi[1]
        wl_from = "auto (strongest row step of the background)"
    else:
        wl = float(opt.waterline)
        if not 0 <= wl < H:
            raise InputError(f"--waterline-px: expected a row inside 0..{H - 1}, found {wl}")
        wl_from = "--waterline-px"
    polarity = opt.polarity if opt.polarity != "auto" else _auto_polarity([g for _, g in buf], B, roi)
    if opt.target == "robot":  # on the background's side: a slow robot at a high frame rate leaves it
        B = median_background([g for _, g in buf], polarity=polarity)

    # detection at reduced resolution (large frames), precise measurement at full resolution
    f = max(1, int(round(math.sqrt((roi[2] - roi[0]) * (roi[3] - roi[1]) / 120_000))))
    det = _Detector(B, roi, polarity, f, opt.open_px)
    det.calibrate([g for _, g in buf])
    extent_ratio = silhouette_moments(robot, opt.view).length_mm / bl_mm if opt.target == "robot" else 1.0
    tracks: list[_Tracklet] = []
    alive: list[_Tracklet] = []

    blpx = scale * bl_mm if (scale and bl_mm) else None
    state = {"scan_in": 0}

    def gates(tr: _Tracklet, k: int) -> tuple[float, float, float, float, float]:
        px, py, gap = tr.predict(k)
        ref = blpx or tr.size_px() / extent_ratio
        step_gate = opt.max_speed_bl_s * ref / src.fps * gap + 0.1 * ref + 3.0
        gate = step_gate
        if len(tr.hits) >= 3:  # known velocity: it changes by at most half a body length per frame
            gate = min(gate, (0.5 * ref + 0.3 * tr.speed_px()) * gap + 3.0)  # (+30 % of the speed)
        return px, py, gate, step_gate, ref

    def associate(k: int, gray: np.ndarray, cands: list, pool: list[_Tracklet], seg=None) -> set[int]:
        pairs = []
        for ti, tr in enumerate(pool):
            px, py, gate, step_gate, _ = gates(tr, k)
            area, size = tr.area(), tr.det_length()
            last = tr.blobs[-1]
            for ci, c in enumerate(cands):
                ratio = c[2] / area
                if not (0.5 <= ratio <= 2.0) or not (1 / 3 <= c[4] / size <= 3.0):
                    continue
                dist = math.hypot(c[0] - px, c[1] - py)
                if dist <= gate and math.hypot(c[0] - last.x_px, c[1] - last.y_px) <= step_gate:
                    pairs.append((dist / gate + abs(math.log(ratio)), ti, ci))
        used_t, used_c = set(), set()
        for _, ti, ci in sorted(pairs):
            if ti in used_t or ci in used_c:
                continue
            used_t.add(ti)
            used_c.add(ci)
            blob = det.measure(gray, cands[ci], wl, band_hint=pool[ti].speed_px(), seg=seg)
            if blob is not None:
                pool[ti].add(k, blob, cands[ci])
        return used_c

    def follow(k: int, gray: np.ndarray, leader: _Tracklet) -> None:
        """Measure a confirmed target in a window around its prediction (full resolution)."""
        px, py, gate, _, ref = gates(leader, k)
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
            seg, cands = det.detect_window(gray, win)
            associate(k, gray, cands, [leader], seg)
            if leader.hits[-1] == k and _clipped(leader.blobs[-1].bbox, win, roi):
                leader.pop()  # the region reaches the window's edge: measure it again in a wide window
                half = 0.75 * max(last.length_px, ref * extent_ratio) + gate + 12
                win = (
                    int(max(roi[0], math.floor(px - half))),
                    int(max(roi[1], math.floor(py - half))),
                    int(min(roi[2], math.ceil(px + half))),
                    int(min(roi[3], math.ceil(py + half))),
                )
                seg, cands = det.detect_window(gray, win)
                associate(k, gray, cands, [leader], seg)

    def process(k: int, gray: np.ndarray) -> None:
        leader = max(alive, key=lambda t: len(t.hits)) if alive else None
        confirmed = f > 1 and leader is not None and len(leader.hits) >= 10 and leader.hits[-1] == k - 1
        if confirmed:
            # large frames: a confirmed target is followed in a window, the ROI scanned only
            # every SCAN_EVERY frames (or while other tracklets are alive) for new targets
            follow(k, gray, leader)
            state["scan_in"] -= 1
            if state["scan_in"] > 0 and len(alive) == 1:
                alive[:] = [t for t in alive if k - t.hits[-1] <= opt.max_gap]
                det.update_threshold(tracks)
                return
        state["scan_in"] = SCAN_EVERY
        cands = det.detect(gray)
        pool = alive
        if confirmed:
            pool = [t for t in alive if t is not leader]
            if leader.hits[-1] == k:  # its region is taken
                lb = leader.blobs[-1]
                cands = [c for c in cands if math.hypot(c[0] - lb.x_px, c[1] - lb.y_px) > 0.6 * lb.length_px]
        used = associate(k, gray, cands, pool)
        # new tracklets: not specks (2 % of the largest region), and once a target is confirmed,
        # only regions of a comparable size (half its area)
        floor = 0.02 * max((c[2] for c in cands), default=0.0)
        if leader is not None and len(leader.hits) >= 10:
            floor = max(floor, 0.5 * leader.area())
        for ci, c in enumerate(cands):
            if ci in used or c[2] < floor:
                continue
            blob = det.measure(gray, c, wl, band_hint=0.0)
            if blob is not None:
                tr = _Tracklet()
                tr.add(k, blob, c)
                tracks.append(tr)
                alive.append(tr)
        # a tracklet must be confirmed in consecutive frames before it may bridge gaps
        alive[:] = [t for t in alive if k - t.hits[-1] <= (opt.max_gap if len(t.hits) >= 3 else 0)]
        det.update_threshold(tracks)

    for k, gray in buf:
        process(k, gray)
    buf_len = len(buf)
    frame_ids = [k for k, _ in buf]
    buf = []
    for k, gray in stream:
        process(k, gray)
        frame_ids.append(k)
    if not frame_ids:
        raise InputError(f"{path}: expected frames in the selected range, found none")
    chain = _best_chain(tracks, opt, src.fps, scale * bl_mm if (scale and bl_mm) else None)
    records = []
    by_frame = {k: b for t in chain for k, b in zip(t.hits, t.blobs, strict=True)}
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
                edge=b.touches_edge,
            )
        records.append(rec)
    return _finish(path, src, records, opt, robot, scale, scale_from, wl, wl_from, polarity, B, buf_len)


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


def _finish(path, src, records, opt, robot, scale, scale_from, wl, wl_from, polarity, B, buf_len):
    df = pd.DataFrame(records)
    for col in ("cx", "cy", "area", "axis", "skew", "length", "lam1"):
        if col not in df:
            df[col] = np.nan
    if "edge" not in df:
        df["edge"] = False
    found = df["found"].to_numpy(bool)
    if found.sum() < 2:
        raise InputError(f"{path}: expected a target to track, found one in {int(found.sum())} frame(s)")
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
    if opt.target == "robot":
        a = np.radians(ang)
        xr = cx - (off.forward_px * np.cos(a) - off.up_px * np.sin(a))
        yr = cy - (-off.forward_px * np.sin(a) - off.up_px * np.cos(a))

    # gaps
    flag = np.where(found, "ok", "lost").astype(object)
    flag[found & df["edge"].to_numpy(bool)] = "edge"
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
    n_interp = int((flag == "interpolated").sum())
    n_lost = int((flag == "lost").sum())
    if n_lost:
        warnings.append(f"target not found in {n_lost} frame(s); {seg_id + 1} track segment(s)")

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
    kin_cols = _segment_kinematics(data, seg, opt, bl_units)
    for c, v in kin_cols.items():
        data[c] = v
    data["area_px"] = df["area"].to_numpy(float)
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
    info = {
        "video": str(path),
        "view": opt.view,
        "target": opt.target,
        "frames": int(len(df)),
        "frames_tracked": int(found.sum()),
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
            "hull outline centroid: segmented centroid minus the silhouette offset "
            f"({off.forward_px:.2f} px forward, {off.up_px:.2f} px up in the body frame)"
            if opt.target == "robot"
            else "centroid of the segmented region"
        ),
        "background_frames": int(buf_len),
        "smoother": opt.smoother.info(src.fps),
        "warnings": warnings,
    }
    meta["extra"] = {"tracking": info, "smoother": opt.smoother.info(src.fps)}
    trial_units = make_trial(data, origin=str(path), **meta)
    metrics = _metrics(trial_units, seg, opt, bl_units, wl, mm_known)
    out = data.copy()
    if not mm_known:
        for c in out.columns:
            if c.endswith(("_mm", "_m_s")):
                out[c] = np.nan
    trial = make_trial(out, origin=str(path), **meta)
    return TrackResult(trial, metrics, info, B)


def _segment_kinematics(data: pd.DataFrame, seg: np.ndarray, opt: TrackOptions, bl: float) -> dict:
    cols: dict[str, np.ndarray] = {}
    for s in np.unique(seg[seg >= 0]):
        m = seg == s
        if m.sum() < 2:
            continue
        part = make_trial(data[m].reset_index(drop=True), view=opt.view)
        kin = kinematics(part, body_length_mm=bl, smoother=opt.smoother)
        for c in kin.columns:
            if c.endswith(("_m_s", "_bl_s", "_deg_s")):
                cols.setdefault(c, np.full(len(data), np.nan))[m] = kin[c].to_numpy()
    return cols


def _metrics(trial: Trial, seg: np.ndarray, opt: TrackOptions, bl: float, wl, mm_known: bool) -> dict:
    ids, counts = np.unique(seg[seg >= 0], return_counts=True)
    longest = ids[int(np.argmax(counts))]
    part = make_trial(trial.data[seg == longest].reset_index(drop=True), meta=trial.meta)
    if opt.view == "side":
        m = side_metrics(
            part, body_length_mm=bl, waterline_z_mm=0.0 if wl is not None else None, smoother=opt.smoother
        )
        if not mm_known:
            m["exit_speed_m_s"] = m["flight_g_m_s2"] = math.nan
            m["definitions"]["units"] = "no scale: metrics in body lengths only; m/s and m/s² are null"
    else:
        m = top_metrics(part, body_length_mm=bl, smoother=opt.smoother)
        if not mm_known:
            m["definitions"]["units"] = "no scale: body length measured in pixels from the video"
    m["definitions"]["segment"] = "metrics use the longest continuous track segment"
    return m
