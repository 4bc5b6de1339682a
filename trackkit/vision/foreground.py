"""Background model and foreground contrast: what of a frame is not the scene behind the target.

:class:`BackgroundModel` holds robust per-pixel statistics of a bounded number of
grey frames sampled across the **whole** video (seeked, not decoded end to end:
:func:`sample_frames`), whatever part of it is tracked:

- each sample is first divided by its **gain** (its median brightness over the
  median of all samples' medians), so lighting flicker neither biases the
  statistics nor counts as per-pixel variation;
- the **background** is the per-pixel median of the normalised samples; for a
  known target polarity the statistic moves to the background's side
  (:data:`~trackkit.vision.background.POLARITY_RANK`) where it differs from the
  median by more than :data:`~trackkit.vision.background.SHIFT_MIN_GREY`, so a
  slow target that covers a pixel in up to three quarters of the samples still
  leaves the background;
- the **noise map** ``sigma(x)`` is a low quantile of the per-pixel absolute
  deviations from the median (:data:`NOISE_QUANTILE`, scaled to a Gaussian's
  sigma): pixels that vary a lot over the video (a flowing textured bed, waves,
  moving caustics) get a high value, while a target that crosses a pixel in up to
  three quarters of the samples does not raise it.

The foreground **contrast** of a frame (:meth:`BackgroundModel.contrast`) is, in
grey levels, ``g B - I`` (dark target), ``I - g B`` (bright) or ``|g B - I|``
(``either``: the polarity is decided per pixel, hence per region: a dark target
on a light region and a bright one on a dark region are both foreground in the
same clip), with ``g`` the frame's gain.

The noise map sets the scale at which a pixel's samples split into clusters (the
target's and the scene's; :meth:`BackgroundModel.background`). It is not used as a
per-pixel threshold: on the bundled nuisance scenes (``benchmarks/bench_foreground.py``)
a threshold of ``max(threshold, 4 sigma(x))``, capped at half the target's contrast, cut
the target's own edges where a slow target had sat and lost more frames than the
flowing texture it removed (flowing bed: 70 frames with a position instead of 189 of 540).

Examples
--------
>>> rng = np.random.default_rng(0)
>>> frames = [np.clip(100 + rng.normal(0, 2, (20, 30)), 0, 255).astype(np.uint8) for _ in range(9)]
>>> model = BackgroundModel.from_frames(frames)
>>> frame = frames[0].copy(); frame[5:10, 5:10] = 40
>>> D = model.contrast(frame, "either")
>>> bool(D[7, 7] > 50 and np.median(D) < 5)
True
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np

from trackkit.errors import InputError
from trackkit.vision.background import POLARITY_RANK, SHIFT_MIN_GREY, sort_exchange

#: Frames sampled for the background: 25 in frames under 0.6 Mpx, 9 in larger ones (seeking a
#: long video costs about a GOP of decoding per sample: the whole-video background stays a small
#: fraction of one decode pass). (49 small ones changed which frames of the real ball toss
#: associate, g 10.04 -> 10.24 m/s².)
SAMPLES_SMALL = 25
SAMPLES_LARGE = 9
LARGE_PX = 600_000
#: The noise map is this quantile of the per-pixel |deviation from the median| over the
#: samples (robust to a target covering the pixel in up to 1 - NOISE_QUANTILE of them) ...
NOISE_QUANTILE = 0.25
#: ... divided by that quantile of |N(0, 1)| (so it is a Gaussian sigma).
_ABS_NORMAL_Q25 = 0.31864
#: Noise scale (times the median of the noise map) that separates a pixel's clusters of samples.
K_NOISE = 4.0
#: A region's background moves off the median only where another statistic's foreground area
#: varies over the samples by less than this fraction of the median's (see ``resolved``).
RESOLVE_MARGIN = 0.6
#: Samples are divided by their gains only when some gain is this far from 1: on the bundled
#: side leap (±2.7 % flicker) dividing raised the p95 error from 0.31 to 0.53 px.
FLICKER_MIN = 0.05
#: Every how many pixels the gain's medians are taken (the target does not move them).
_GAIN_STEP = 7


def _sample_gain(values: np.ndarray, reference: np.ndarray) -> float:
    ok = reference > 8
    if ok.sum() < 10:
        return 1.0
    return float(np.clip(np.median(values[ok] / reference[ok]), 0.5, 2.0))


def sample_count(width: int, height: int) -> int:
    """How many frames the background samples (bounded whatever the video's length).

    Examples
    --------
    >>> sample_count(640, 480), sample_count(1280, 720)
    (25, 9)
    """
    return SAMPLES_LARGE if width * height >= LARGE_PX else SAMPLES_SMALL


def spread_indices(total: int, n: int) -> list[int]:
    """``n`` frame indices spread evenly over ``0 .. total - 1`` (first and last included).

    Examples
    --------
    >>> spread_indices(100, 5)
    [0, 25, 50, 74, 99]
    >>> spread_indices(3, 9)
    [0, 1, 2]
    """
    if total <= 0:
        return []
    return np.unique(np.linspace(0, total - 1, min(n, total)).round().astype(int)).tolist()


def sample_frames(
    path: str | Path,
    n: int | None = None,
    *,
    fps: float | None = None,
    known: Mapping[int, np.ndarray] | None = None,
) -> list[np.ndarray]:
    """``n`` grey frames spread over the whole video (or image sequence), by seeking.

    The frames are the same grey images the tracker's stream yields (the luma
    plane where the video has one). A long video is not decoded end to end: each
    sample costs a seek to the keyframe before it and the decoding from there.
    Frames in ``known`` (frame index -> grey image, e.g. those the tracker has
    already decoded) are taken from there.

    Examples
    --------
    >>> sample_frames("/nonexistent.mp4")
    Traceback (most recent call last):
    ...
    trackkit.errors.InputError: /nonexistent.mp4: expected a readable video file, found nothing there
    """
    from trackkit.vision.sequence import ImageSequence, open_source

    src = open_source(path, fps=fps)
    n = sample_count(src.width, src.height) if n is None else n
    idx = spread_indices(src.container_frames, n)
    known = known or {}
    if all(k in known for k in idx):
        return [known[k] for k in idx]
    if isinstance(src, ImageSequence):
        return [src._read(k) for k in idx]
    from trackkit.vision.source import _open

    cap = _open(src.cv_path, luma=src.luma)
    out: list[np.ndarray] = []
    pos = 0  # index of the frame the next read() returns
    try:
        for k in idx:
            if k in known:
                out.append(known[k])
                continue
            if k - pos > 12:  # far ahead: seek (to the keyframe before k, then decode to k)
                cap.set(cv2.CAP_PROP_POS_FRAMES, float(k))
            else:  # near: decoding forward is cheaper than a seek
                while pos < k and cap.grab():
                    pos += 1
            ok, img = cap.read()
            if not ok or img is None:
                break
            pos = k + 1
            if src.luma:
                img = img[: src.height]
            elif img.ndim == 3:
                img = cv2.cvtColor(img, cv2.COLOR_BGR2GRAY)
            out.append(np.ascontiguousarray(img))
    finally:
        cap.release()
    return out


def frame_gain(frame: np.ndarray, background: np.ndarray) -> float:
    """A frame's brightness over the background's: the median ratio over every 7th pixel.

    The median of the per-pixel ratios (not the ratio of the medians, which jumps
    in a scene of two halves of different brightness), over pixels where the
    background is brighter than 8 grey levels; clamped to 0.5–2 (global lighting
    flicker and slow drifts; the target covers a small part of the frame and does
    not move the median).

    Examples
    --------
    >>> B = np.tile(np.array([40.0, 200.0], np.float32), (10, 5))
    >>> frame_gain((1.2 * B).astype(np.uint8), B)
    1.2
    """
    b = np.ascontiguousarray(background).ravel()[::_GAIN_STEP]
    f = np.ascontiguousarray(frame).ravel()[::_GAIN_STEP]
    ok = b > 8
    if ok.sum() < 10:
        return 1.0
    from trackkit.vision.segment import fast_median

    g = fast_median(f[ok].astype(np.float32) / b[ok].astype(np.float32))
    return float(min(max(round(g, 6), 0.5), 2.0))


@dataclass(frozen=True, eq=False)
class BackgroundModel:
    """Per-pixel robust statistics of frames sampled over a video (see the module notes).

    Attributes
    ----------
    ordered : ndarray, uint8 (n, H, W)
        The gain-normalised samples, sorted per pixel (darkest first).
    stack : ndarray, uint8 (n, H, W)
        The same samples in time order.
    median : ndarray, float32 (H, W)
        Per-pixel median of the normalised samples (grey levels).
    noise : ndarray, float32 (H, W)
        Per-pixel noise map ``sigma(x)`` (grey levels).
    gains : tuple of float
        Each sample's gain (brightness over the median brightness of the samples).
    """

    ordered: np.ndarray
    median: np.ndarray
    noise: np.ndarray
    gains: tuple[float, ...]
    stack: np.ndarray | None = None
    _cache: dict = field(default_factory=dict, repr=False)  # per-side statistics, computed once

    @property
    def samples(self) -> int:
        """Number of frames the statistics come from."""
        return int(self.ordered.shape[0])

    @classmethod
    def from_frames(cls, frames: Sequence[np.ndarray], n: int | None = None) -> BackgroundModel:
        """The model of up to ``n`` frames spread evenly over ``frames`` (grey uint8).

        Examples
        --------
        >>> fr = [np.full((10, 10), v, np.uint8) for v in (100, 80, 120, 110, 90)]  # flicker
        >>> m = BackgroundModel.from_frames(fr)
        >>> [round(g, 2) for g in m.gains], float(m.median[0, 0]), float(m.noise.max())
        ([1.0, 0.8, 1.2, 1.1, 0.9], 100.0, 0.0)
        """
        if not frames:
            raise InputError("background: expected at least one frame, found none")
        if n is None:
            n = sample_count(frames[0].shape[1], frames[0].shape[0])
        picked = [frames[i] for i in spread_indices(len(frames), n)]
        # each sample's gain against the plain median of the samples (the median ratio per pixel)
        plain = np.median(np.stack([f.ravel()[::_GAIN_STEP] for f in picked]), axis=0)
        gains = np.array([_sample_gain(f.ravel()[::_GAIN_STEP], plain) for f in picked])
        gains = gains / float(np.median(gains))
        if np.max(np.abs(gains - 1.0)) < FLICKER_MIN:  # weak flicker: the per-frame gain handles it
            gains = np.ones_like(gains)
        stack = np.empty((len(picked), *picked[0].shape), np.uint8)
        for i, (f, g) in enumerate(zip(picked, gains, strict=True)):
            if abs(g - 1.0) < 1e-3:
                stack[i] = f
            else:  # divided by its gain: flicker is neither background nor per-pixel noise
                cv2.convertScaleAbs(f, stack[i], alpha=1.0 / g)
        ordered = np.stack(sort_exchange(list(stack)))  # per-pixel sort (cv2.min/max network)
        m = len(picked)
        lo, hi = (m - 1) // 2, m // 2
        median = 0.5 * (ordered[lo].astype(np.float32) + ordered[hi])
        noise: np.ndarray
        if m >= 4:
            mid = ordered[hi] if m % 2 else cv2.convertScaleAbs(median)  # uint8: 4x less to sort
            devs = sort_exchange([cv2.absdiff(f, mid) for f in stack])
            noise = devs[int(NOISE_QUANTILE * (m - 1))].astype(np.float32) / np.float32(_ABS_NORMAL_Q25)
            # averaged over 7x7 px: one pixel's quantile of a few samples is itself noisy
            noise = cv2.blur(noise, (7, 7))
        else:  # too few samples to tell the scene's variation from the target's
            noise = np.zeros_like(median)
        return cls(ordered, median, noise.astype(np.float32), tuple(float(g) for g in gains), stack)

    @classmethod
    def from_video(
        cls, path: str | Path, n: int | None = None, *, fps: float | None = None
    ) -> BackgroundModel:
        """The model of ``n`` frames sampled across the whole video (:func:`sample_frames`)."""
        frames = sample_frames(path, n, fps=fps)
        if not frames:
            raise InputError(f"{path}: expected frames to build a background from, found none")
        return cls.from_frames(frames, len(frames))

    def background(self, polarity: str | None = None) -> np.ndarray:
        """The background image (float32): the median, or for ``dark``/``bright`` the background's cluster.

        For a dark target, each pixel's background is the median of its **brightest
        cluster** of samples: those within ``max(SHIFT_MIN_GREY, K_NOISE·sigma)`` of
        the second-brightest sample (``sigma``: the median of the noise map; for a
        bright target, the darkest cluster). A pixel the target covered in all but two
        of the samples is still clean. It replaces the median only where the two differ by more than
        :data:`~trackkit.vision.background.SHIFT_MIN_GREY` (where a target sat):
        elsewhere it would only add a noise bias.

        Examples
        --------
        >>> fr = [np.full((8, 8), 100, np.uint8) for _ in range(7)]
        >>> for f, v in zip(fr, (10, 200, 12, 11, 205, 13, 12)):
        ...     f[0, 0] = v
        >>> m = BackgroundModel.from_frames(fr)
        >>> float(m.background()[0, 0]), float(m.background("dark")[0, 0])
        (12.0, 202.5)
        """
        if polarity not in POLARITY_RANK or self.samples < 3:
            return self.median
        key = ("cluster", polarity)
        if key not in self._cache:
            self._cache[key] = self._cluster(polarity)
        return self._cache[key]

    def _cluster(self, polarity: str) -> np.ndarray:
        n = self.samples
        # the scene's typical noise, not the pixel's own (where a target sat, its noise map holds the
        # target's contrast); where the whole scene varies (a flowing bed) the cluster is the median
        width = np.float32(max(SHIFT_MIN_GREY, K_NOISE * float(np.median(self.noise))))
        take = np.take_along_axis
        if polarity == "dark":
            edge = self.ordered[n - 2].astype(np.float32)
            k = np.count_nonzero(self.ordered >= edge - width, axis=0)
            lo_i, hi_i = n - k + (k - 1) // 2, n - k + k // 2  # the middle of the top k
            first, beyond = n - k, np.maximum(n - k - 1, 0)  # the cluster's darkest, the next darker
        else:
            edge = self.ordered[1].astype(np.float32)
            k = np.count_nonzero(self.ordered <= edge + width, axis=0)
            lo_i, hi_i = (k - 1) // 2, k // 2
            first, beyond = k - 1, np.minimum(k, n - 1)

        def at(i: np.ndarray) -> np.ndarray:
            return take(self.ordered, i[None], axis=0)[0].astype(np.float32)

        cluster = 0.5 * (at(lo_i) + at(hi_i))
        # the cluster only where it is one (a gap of half its width to the other samples: bed and
        # target); where the samples spread evenly (waves, a meniscus, texture) the rank statistic
        bimodal = (np.abs(at(first) - at(beyond)) > 0.5 * width) & (k < n)
        cluster = np.where(bimodal, cluster, self._rank(polarity))
        return np.where(np.abs(cluster - self.median) > SHIFT_MIN_GREY, cluster, self.median).astype(
            np.float32
        )

    def _rank(self, polarity: str) -> np.ndarray:
        """The order statistic of :data:`~trackkit.vision.background.POLARITY_RANK` where it differs from
        the median by more than :data:`~trackkit.vision.background.SHIFT_MIN_GREY`, else the median."""
        shifted = self.ordered[int(round(POLARITY_RANK[polarity] * (self.samples - 1)))].astype(np.float32)
        return np.where(np.abs(shifted - self.median) > SHIFT_MIN_GREY, shifted, self.median).astype(
            np.float32
        )

    def resolved(self, polarity: str | None = None) -> tuple[np.ndarray, str | None]:
        """The background with the target's ghost removed region by region, and the target's polarity.

        Candidates: the median, and for each target polarity (only ``polarity``'s when
        it is ``dark`` or ``bright``) its rank statistic and its cluster
        (:meth:`background`). Where they differ from the median, something covered the
        pixels in some of the samples (the target, slow or fast; splash; a bubble).
        Such pixels are grouped into connected regions, and each region takes the
        candidate that best continues its surroundings: the smallest mean absolute
        difference from the median outside the region filled in inwards
        (``cv2.inpaint``, Telea). The background surrounds the target, so a candidate
        that holds the target (or a splash) stands out from its surroundings, the one
        that holds the bed does not. Pixels outside the regions keep the median; so
        does a region that fills most of the frame (something varies everywhere: a
        flowing bed), one whose shift is within twice the noise map there (the
        scene's own variation) and, at equal fit, every region. A hole of a region
        that moved off the median (a core the target covered in every sample: it
        travelled less than its own length) takes the surroundings' prediction where
        the median there is on the target's side of it.

        Returns the background (float32) and the polarity the regions that moved
        off the median agree on, by area (None where none did).

        Examples
        --------
        >>> frames = []
        >>> for k in range(9):  # a dark square 20 px wide that moves 12 px over 9 frames
        ...     f = np.full((40, 80), 150, np.uint8)
        ...     f[10:30, 15 + k + k // 2 : 35 + k + k // 2] = 60
        ...     frames.append(f)
        >>> m = BackgroundModel.from_frames(frames)
        >>> B, pol = m.resolved()
        >>> float(m.median[20, 40]), float(B[20, 40]), pol  # the median holds the square; this does not
        (60.0, 150.0, 'dark')
        """
        if self.samples < 5:
            return self.median, None
        if polarity in POLARITY_RANK:
            out, _, total = self._resolve_side(polarity)
            return out, (polarity if total > 0 else None)
        # each side on its own (one side's candidates moving off the median in a textured bed
        # must not merge the other side's target region into one frame-filling region); per
        # pixel, the side whose region fits its surroundings better
        (out_d, gain_d, total_d), (out_b, gain_b, total_b) = (
            self._resolve_side(p) for p in ("dark", "bright")
        )
        out = np.where(gain_b > gain_d, out_b, out_d).astype(np.float32)
        if max(total_d, total_b) <= 0:
            return out, None
        return out, ("dark" if total_d >= total_b else "bright")

    def _resolve_side(self, polarity: str) -> tuple[np.ndarray, np.ndarray, float]:
        """:meth:`resolved` for one polarity: the background, each pixel's fit gain (its region's error
        with the median minus with the chosen candidate, per pixel), and the total gain."""
        key = ("resolved", polarity)
        if key not in self._cache:
            self._cache[key] = self._resolve_one(polarity)
        return self._cache[key]

    def _resolve_one(self, polarity: str) -> tuple[np.ndarray, np.ndarray, float]:
        cands = [self.median, self._rank(polarity), self.background(polarity)]
        moved = np.zeros(self.median.shape, bool)
        for c in cands[1:]:
            moved |= np.abs(c - self.median) > SHIFT_MIN_GREY
        none = np.zeros(self.median.shape, np.float32)
        if not moved.any():
            return self.median, none, 0.0
        # regions: every pixel whose samples spread (what the target swept, not only where a
        # candidate moves off the median), so that what surrounds a region is untouched scene
        n = self.samples
        width = max(SHIFT_MIN_GREY, K_NOISE * float(np.median(self.noise)))
        # (twice the clusters' width: the second-brightest minus the second-darkest of 25 samples of
        # pure noise is already about 3.5 sigma)
        swept = cv2.subtract(self.ordered[n - 2], self.ordered[1]) > 2 * width
        # the work is done in the bounding box of what moved, with a margin for the surroundings
        ys, xs = np.nonzero(moved | swept)
        H, W = self.median.shape[0], self.median.shape[1]
        m = 16
        box = (
            slice(max(ys.min() - m, 0), min(ys.max() + m + 1, H)),
            slice(max(xs.min() - m, 0), min(xs.max() + m + 1, W)),
        )
        full_size = moved.size
        med, noi = self.median[box], self.noise[box]
        cands = [c[box] for c in cands]
        moved, swept = moved[box], swept[box]
        grown = cv2.dilate((moved | swept).astype(np.uint8), np.ones((5, 5), np.uint8))
        # with their holes (a core the target never left): the surroundings are outside
        from scipy.ndimage import binary_fill_holes  # here: scipy.ndimage costs 0.2-0.4 s to import

        filled = binary_fill_holes(grown)
        core = filled & ~(moved | swept)  # the holes, and the dilation's rim around them
        grown = filled.astype(np.uint8)
        n_reg, labels = cv2.connectedComponents(grown, connectivity=8, ltype=cv2.CV_16U)
        lab = labels[moved].astype(np.int64)
        size = np.bincount(lab, minlength=n_reg).astype(float)
        # what the surroundings predict inside each region: the median outside, filled in inwards
        pred = cv2.inpaint(cv2.convertScaleAbs(med), grown, 3, cv2.INPAINT_TELEA).astype(np.float32)
        err = np.stack([np.bincount(lab, np.abs(c - pred)[moved], minlength=n_reg) for c in cands])
        choice = np.argmin(err, axis=0)  # the first (the median) at equal fit
        extent = np.bincount(labels.ravel().astype(np.int64), minlength=n_reg)
        choice[(extent > 0.5 * full_size) | (size == 0)] = 0
        # a shift within the scene's own variation there (a flowing bed's texture) is no target's
        noise_in = np.bincount(lab, noi[moved], minlength=n_reg) / np.maximum(size, 1)
        shift = np.stack(
            [np.bincount(lab, np.abs(c - med)[moved], minlength=n_reg) for c in cands]
        ) / np.maximum(size, 1)
        choice[shift[choice, np.arange(n_reg)] <= 2.0 * noise_in] = 0
        choice[0] = 0
        pick = np.where(moved, choice[labels], 0)
        out = med.copy()
        for ci in (1, 2):
            sel = pick == ci
            out[sel] = cands[ci][sel]
        # a core the target covered in every sample, inside a region where it moved off the median:
        # the surroundings' prediction, where the median there is on the target's side of it
        # only where the prediction is trustworthy: a shift beyond 3 times the texture of the
        # region's surroundings (the filled-in bed is smooth; on a textured bed the guess costs more
        # than the core: the bundled top turn's p95 0.40 -> 0.55 px)
        ring_lab = cv2.dilate(labels, np.ones((9, 9), np.uint8))
        ring = (grown == 0) & (ring_lab > 0)
        rl = ring_lab[ring].astype(np.int64)
        rv = med[ring].astype(np.float64)
        rn = np.maximum(np.bincount(rl, minlength=n_reg), 1)
        ring_std = np.sqrt(
            np.maximum(
                np.bincount(rl, rv * rv, minlength=n_reg) / rn
                - (np.bincount(rl, rv, minlength=n_reg) / rn) ** 2,
                0,
            )
        )
        sign = 1.0 if polarity == "dark" else -1.0
        core &= (choice[labels] > 0) & (
            sign * (pred - med) > np.maximum(SHIFT_MIN_GREY, 3 * ring_std[labels])
        )
        out[core] = pred[core]
        gain = err[0] - err[choice, np.arange(n_reg)]
        gain_px = np.where(moved, (gain / np.maximum(size, 1))[labels], 0.0).astype(np.float32)
        full = self.median.copy()
        full[box] = out
        gain_full = np.zeros(self.median.shape, np.float32)
        gain_full[box] = gain_px
        return full, gain_full, float(gain.sum())

    def gain(self, frame: np.ndarray) -> float:
        """This frame's gain against the background (:func:`frame_gain`)."""
        return frame_gain(frame, self.median)

    def contrast(
        self, frame: np.ndarray, polarity: str = "either", *, background: np.ndarray | None = None
    ) -> np.ndarray:
        """Foreground contrast of a frame in grey levels (float32; see the module notes).

        Examples
        --------
        >>> m = BackgroundModel.from_frames([np.full((4, 4), 100, np.uint8)] * 5)
        >>> f = np.full((4, 4), 100, np.uint8); f[0, 0], f[3, 3] = 60, 150
        >>> D = m.contrast(f, "either")
        >>> float(D[0, 0]), float(D[3, 3]), float(m.contrast(f, "dark")[3, 3])
        (40.0, 50.0, -50.0)
        """
        B = self.background(polarity) if background is None else background
        g = frame_gain(frame, B)
        return signed_contrast(frame, B, g, polarity)


def signed_contrast(frame: np.ndarray, B: np.ndarray, gain: float, polarity: str) -> np.ndarray:
    """``gain·B − frame`` (dark), ``frame − gain·B`` (bright) or ``|gain·B − frame|`` (either), float32.

    Examples
    --------
    >>> B = np.full((1, 2), 100.0, np.float32)
    >>> signed_contrast(np.array([[80, 130]], np.uint8), B, 1.0, "either").tolist()
    [[20.0, 30.0]]
    """
    d = cv2.addWeighted(B, gain, frame, -1.0, 0.0, dtype=cv2.CV_32F)
    if polarity == "either":
        return np.abs(d)
    return d if polarity == "dark" else -d
