"""Order statistics of frames, and the water line.

The tracker's background model is :class:`trackkit.vision.foreground.BackgroundModel`
(frames sampled across the whole video, flicker-normalised, a noise map, a slow
target's ghost removed region by region). This module holds the pieces it builds on:
the exchange networks of ``cv2.min``/``cv2.max`` that sort a few images per pixel
(:func:`sort_exchange`, :func:`median9`), the rank of the background's side for a known
target polarity (:data:`POLARITY_RANK`: the 7th of 9 for a dark target, the 3rd for a
bright one) and the minimum shift (:data:`SHIFT_MIN_GREY`) below which the median is
kept. :func:`median_background` is the older order statistic of a list of frames.

The water line (side view) is the row of the strongest step between the mean
brightness of the rows above and below, in the background, refined to sub-pixel
by a parabola through the peak.
"""

from __future__ import annotations

import numpy as np

from trackkit.errors import InputError

#: Frames held for the background are capped at this many bytes of grey pixels.
BUFFER_BYTES = 192 * 2**20
MAX_BUFFER_FRAMES = 400


def buffer_frames(width: int, height: int, total: int) -> int:
    """How many leading frames to hold for the background (bounded memory).

    Examples
    --------
    >>> buffer_frames(640, 480, 32)
    32
    """
    cap = max(8, BUFFER_BYTES // max(width * height, 1))
    return int(min(cap, MAX_BUFFER_FRAMES, total if total > 0 else MAX_BUFFER_FRAMES))


#: Devillard's median-of-9 exchange network (19 compare-exchanges; the median ends in slot 4).
_MED9 = (
    (1, 2),
    (4, 5),
    (7, 8),
    (0, 1),
    (3, 4),
    (6, 7),
    (1, 2),
    (4, 5),
    (7, 8),
    (0, 3),
    (5, 8),
    (4, 7),
    (3, 6),
    (1, 4),
    (2, 5),
    (4, 7),
    (4, 2),
    (6, 4),
    (4, 2),
)


def median9(images: list[np.ndarray]) -> np.ndarray:
    """Per-pixel median of exactly nine images by an exchange network of ``cv2.min``/``cv2.max``.

    Examples
    --------
    >>> rng = np.random.default_rng(0)
    >>> ims = [rng.integers(0, 255, (4, 5), dtype=np.uint8) for _ in range(9)]
    >>> bool((median9(ims) == np.median(np.stack(ims), axis=0)).all())
    True
    """
    import cv2

    p = [np.ascontiguousarray(im) for im in images]
    for a, b in _MED9:
        lo, hi = cv2.min(p[a], p[b]), cv2.max(p[a], p[b])
        p[a], p[b] = lo, hi
    return p[4]


#: Where the background statistic sits for a known target polarity, as a fraction of the way
#: from the darkest (0) to the brightest (1) sampled value: away from the target's side.
POLARITY_RANK = {"dark": 0.75, "bright": 0.25}
#: The shifted statistic replaces the median only where they differ by more than this (grey levels).
SHIFT_MIN_GREY = 10.0


def sort_exchange(images: list[np.ndarray]) -> list[np.ndarray]:
    """Per-pixel sort of a few images (a bubble exchange network of ``cv2.min``/``cv2.max``).

    Examples
    --------
    >>> ims = [np.full((1, 2), v, np.uint8) for v in (9, 3, 7)]
    >>> [int(im[0, 0]) for im in sort_exchange(ims)]
    [3, 7, 9]
    """
    import cv2

    p = [np.ascontiguousarray(im) for im in images]
    for i in range(len(p) - 1):
        for j in range(len(p) - 1 - i):
            p[j], p[j + 1] = cv2.min(p[j], p[j + 1]), cv2.max(p[j], p[j + 1])
    return p


def median_background(
    frames: list[np.ndarray], n: int | None = None, *, polarity: str | None = None
) -> np.ndarray:
    """Per-pixel order statistic of up to ``n`` frames spread evenly over ``frames`` (float32).

    The median with ``polarity`` None; for ``"dark"``/``"bright"`` the statistic
    of :data:`POLARITY_RANK` (see the module notes).

    Examples
    --------
    >>> fr = [np.full((2, 2), v, np.uint8) for v in (10, 200, 12, 11)]
    >>> float(median_background(fr)[0, 0])
    11.5
    >>> fr = [np.full((2, 2), v, np.uint8) for v in (10, 200, 12, 11, 205)]
    >>> float(median_background(fr, polarity="dark")[0, 0])
    200.0
    """
    if not frames:
        raise InputError("background: expected at least one frame, found none")
    if n is None:  # large frames: nine, by the fast exchange network; small ones: 25
        n = 9 if frames[0].size >= 500_000 else 25
    idx = np.unique(np.linspace(0, len(frames) - 1, min(n, len(frames))).round().astype(int))
    if polarity in POLARITY_RANK:
        rank = int(round(POLARITY_RANK[polarity] * (len(idx) - 1)))
        mid = (len(idx) - 1) / 2.0
        if len(idx) <= 9:
            ordered = sort_exchange([frames[i] for i in idx])
            shifted = ordered[rank].astype(np.float32)
            lo, hi = ordered[int(mid)], ordered[int(np.ceil(mid))]
            med = 0.5 * (lo.astype(np.float32) + hi)
        else:
            stack = np.stack([frames[i] for i in idx])
            k_lo, k_hi = int(mid), int(np.ceil(mid))
            part = np.partition(stack, sorted({rank, k_lo, k_hi}), axis=0)
            shifted = part[rank].astype(np.float32)
            med = 0.5 * (part[k_lo].astype(np.float32) + part[k_hi])
        # the shifted statistic only where a target darkened (brightened) the median: elsewhere it
        # would only add a noise bias and make a jittering edge look like a target
        return np.where(np.abs(shifted - med) > SHIFT_MIN_GREY, shifted, med).astype(np.float32)
    if len(idx) == 9:
        return median9([frames[i] for i in idx]).astype(np.float32)
    stack = np.stack([frames[i] for i in idx])
    mid = len(idx) // 2
    if len(idx) % 2:  # odd count: the middle order statistic (cheaper than np.median)
        return np.partition(stack, mid, axis=0)[mid].astype(np.float32)
    return np.median(stack, axis=0).astype(np.float32)


def detect_waterline(background: np.ndarray, *, band: int = 3) -> float:
    """Row (sub-pixel, y down) of the strongest horizontal brightness step in the background.

    Examples
    --------
    >>> bg = np.vstack([np.full((40, 10), 200.0), np.full((60, 10), 120.0)])
    >>> round(detect_waterline(bg), 1)
    39.5
    """
    prof = background.mean(axis=1).astype(float)
    h = len(prof)
    if h < 2 * band + 3:
        raise InputError(f"water line: expected an image taller than {2 * band + 3} rows, found {h}")
    c = np.concatenate([[0.0], np.cumsum(prof)])
    rows = np.arange(band, h - band + 1)  # boundary between row r-1 and r
    above = (c[rows] - c[rows - band]) / band
    below = (c[rows + band] - c[rows]) / band
    step = np.abs(above - below)
    k = int(np.argmax(step))
    off = 0.0
    if 0 < k < len(step) - 1:
        s0, s1, s2 = step[k - 1], step[k], step[k + 1]
        den = s0 - 2 * s1 + s2
        if den < 0:
            off = 0.5 * (s0 - s2) / den
    return float(rows[k] - 0.5 + off)
