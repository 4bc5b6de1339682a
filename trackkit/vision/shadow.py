"""The shadow self-check: is the tracked region the robot, or its shadow (or reflection)?

A shadow (or a mirror image) has the robot's own outline, so shape scoring cannot reject it,
and a shadow can have more contrast than a faint robot. Two cues tell them apart here:

* **A twin.** The shadow of a moving body moves rigidly with it: a second region of the same
  outline at a constant offset. :func:`twin_look` looks, in one frame, for the best match of the
  tracked region's contrast pattern ``|I - B|`` elsewhere within :data:`SEARCH_BL` body lengths
  (the tracked region itself blanked out); :func:`judge` asks whether the matches of a run sit
  at one offset (within :data:`RIGID_TOL_BL`) while the target travels. Clutter of a similar
  outline moves on its own and a ghost in the background stays put; neither is rigid.
* **Which twin is the shadow.** A shadow darkens the bed by a roughly constant ratio, so inside
  it ``I / B`` is flat; a body occludes the bed, and its own shading, specular stripe and the
  bed's texture divided out make ``I / B`` vary. :func:`ratio_spread` is the spread of ``I / B``
  over the hull's core relative to its mean darkening. The two twins are compared with each
  other, not with a fixed level, so what a slow target leaves in the median background biases
  both alike (they move together).

When the tracked region is the flatter of the two by :data:`DECIDE_RATIO` in most checked frames,
it is the shadow: its frames are not ``ok``. When neither is clearly flatter, the tool cannot tell
the body from its shadow and says so; its frames are not ``ok`` either (never pick one and call it
ok). The robot is the clearly less flat twin: the track is kept.

Examples
--------
>>> looks = [TwinLook(k, 40.0, 0.0, 0.8, 0.1, 2.0) for k in range(0, 30, 3)]
>>> pos = [(float(k) * 3.0, 0.0) for k in range(0, 30, 3)]
>>> judge(looks, pos, 80.0).state
'shadow'
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np

from trackkit.vision.foreground import frame_gain
from trackkit.vision.shape import posed_px

#: A tracked region is checked every this many frames.
CHECK_EVERY = 3
#: The twin is searched this many body lengths around the tracked region.
SEARCH_BL = 1.0
#: A twin nearer than this (body lengths) merges with the target: not a twin.
MIN_OFFSET_BL = 0.25
#: The normalised correlation of the contrast patterns a twin must reach.
MATCH_MIN = 0.4
#: The twins' offsets must lie within this many body lengths of their median.
RIGID_TOL_BL = 0.12
#: A twin must be found rigid in at least this fraction of the checked frames.
TWIN_FRACTION = 0.5
#: ... and of at least this many frames.
MIN_LOOKS = 4
#: Rigid co-motion is only evidence when the target travels at least this (body lengths).
MIN_TRAVEL_BL = 0.5
#: The flatter twin (ratio spread) must be flatter by this factor to be called the shadow.
DECIDE_RATIO = 2.0
#: ... and flat itself: a shadow's ratio spread is the noise's share (0.03-0.25 on the shaded
#: renderer's shadows); a body against a background that holds its ghost spreads 3-20.
FLAT_MAX = 1.0
#: A twin's mean contrast over the background's must be at least this share of the target's.
ENERGY_MIN = 0.25
#: A twin's outline may overlap the target (blanked) by at most this fraction.
MAX_OVERLAP = 0.25
#: The check works at a resolution where the body is about this long (px).
WORK_BODY_PX = 40.0
#: Blur of the contrast pattern (body lengths): the outline, not its interior detail.
BLUR_BL = 0.03


@dataclass(frozen=True)
class TwinLook:
    """One frame's look for a twin of the tracked region.

    ``dx_px, dy_px``: the twin's offset from the tracked region; ``match``: the normalised
    correlation of their contrast patterns; ``spread_self``, ``spread_twin``: the ratio spread
    (:func:`ratio_spread`) of the tracked region's hull core and of the same core at the twin.
    """

    frame: int
    dx_px: float
    dy_px: float
    match: float
    spread_self: float
    spread_twin: float


@dataclass(frozen=True)
class ShadowVerdict:
    """What :func:`judge` found: ``state`` is ``none`` (no rigid twin), ``body`` (the tracked
    region is the less flat twin), ``shadow`` (it is the flatter one) or ``undecided``; the
    twin's median offset (px) and the number of frames behind it."""

    state: str
    dx_px: float = math.nan
    dy_px: float = math.nan
    frames: int = 0


def ratio_spread(img: np.ndarray, background: np.ndarray, core: np.ndarray) -> float:
    """Spread of ``img / background`` over the ``core`` pixels, relative to its mean darkening.

    The interquartile range of the ratio, over ``|1 - median|``: a shadow (a constant factor on
    the bed) gives little more than the noise's share, a shaded body much more. NaN with fewer
    than 12 core pixels.

    Examples
    --------
    >>> rng = np.random.default_rng(0)
    >>> bed = 120.0 + 10.0 * rng.standard_normal((20, 20))
    >>> core = np.ones((20, 20), bool)
    >>> round(ratio_spread(0.6 * bed, bed, core), 3)
    0.0
    >>> ratio_spread(np.full((20, 20), 72.0), bed, core) > 0.1  # a flat body occludes the texture
    True
    """
    if int(core.sum()) < 12:
        return math.nan
    r = img[core].astype(np.float64) / np.maximum(background[core].astype(np.float64), 1.0)
    q1, med, q3 = np.percentile(r, (25, 50, 75))
    return float((q3 - q1) / max(abs(1.0 - med), 1e-3))


def _hull_mask(
    hull_mm: np.ndarray, px_per_mm: float, ref_xy: tuple[float, float], angle_deg: float, shape, origin
) -> np.ndarray:
    """The hull outline at a pose, filled, on a crop of ``shape`` whose corner is ``origin``."""
    poly = posed_px([hull_mm], px_per_mm, ref_xy, angle_deg)[0] - np.asarray(origin, float)
    m = np.zeros(shape, np.uint8)
    cv2.fillPoly(m, [np.round(poly * 16).astype(np.int32)], 1, shift=4)
    return m


def twin_look(
    img: np.ndarray,
    background: np.ndarray,
    hull_mm: np.ndarray,
    px_per_mm: float,
    ref_xy: tuple[float, float],
    angle_deg: float,
    body_px: float,
    frame: int = 0,
) -> TwinLook | None:
    """Look for a twin of the robot's region posed at ``ref_xy``, ``angle_deg`` in one frame.

    ``hull_mm``: the hull outline (body frame, mm). None when the crop leaves the frame or no
    match reaches :data:`MATCH_MIN`.

    Examples
    --------
    >>> from trackkit.geometry import hull_outline_mm
    >>> from trackkit.config import load_robot
    >>> hull = hull_outline_mm(load_robot().hull.top)
    >>> bed = np.full((200, 300), 120.0, np.float32)
    >>> img = bed.copy()
    >>> m = _hull_mask(hull, 1.0, (100.0, 100.0), 0.0, img.shape, (0, 0)).astype(bool)
    >>> shading = np.linspace(60.0, 180.0, 200)[:, None] * np.ones((1, 300))  # lit from below
    >>> img[np.roll(m, 30, axis=0)] *= 0.6  # the shadow, 30 px below the body
    >>> img[m] = shading[m]
    >>> look = twin_look(img, bed, hull, 1.0, (100.0, 100.0), 0.0, 65.0)
    >>> abs(look.dx_px) <= 2, abs(look.dy_px - 30) <= 2, look.spread_self > DECIDE_RATIO * look.spread_twin
    (True, True, True)
    """
    h, w = img.shape
    reach = SEARCH_BL * body_px + 0.6 * body_px
    x0, y0 = int(math.floor(ref_xy[0] - reach)), int(math.floor(ref_xy[1] - reach))
    x1, y1 = int(math.ceil(ref_xy[0] + reach)), int(math.ceil(ref_xy[1] + reach))
    x0, y0, x1, y1 = max(x0, 0), max(y0, 0), min(x1, w), min(y1, h)
    if x1 - x0 < 16 or y1 - y0 < 16:
        return None
    im: np.ndarray = img[y0:y1, x0:x1].astype(np.float32)
    bg: np.ndarray = background[y0:y1, x0:x1].astype(np.float32)
    f = max(1.0, body_px / WORK_BODY_PX)  # at a working resolution: the outline, not its detail
    if f > 1.0:
        size = (max(1, round(im.shape[1] / f)), max(1, round(im.shape[0] / f)))
        im = cv2.resize(im, size, interpolation=cv2.INTER_AREA)
        bg = cv2.resize(bg, size, interpolation=cv2.INTER_AREA)
    fx, fy = (x1 - x0) / im.shape[1], (y1 - y0) / im.shape[0]
    body_px = body_px / f
    sigma = max(1.0, BLUR_BL * body_px)
    bg = bg * frame_gain(im, bg)  # lighting flicker: else the whole bed stands out
    d = cv2.GaussianBlur(np.abs(im - bg), (0, 0), sigma)
    ref = ((ref_xy[0] - x0) / fx - 0.5 + 0.5 / fx, (ref_xy[1] - y0) / fy - 0.5 + 0.5 / fy)
    m = _hull_mask(hull_mm, px_per_mm / f, ref, angle_deg, d.shape, (0, 0))
    if int(m.sum()) < 12:
        return None
    grow = max(2, int(round(0.06 * body_px)))
    ker = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * grow + 1, 2 * grow + 1))
    near = cv2.dilate(m, ker).astype(bool)  # the tracked region itself, with its blurred edge
    ys, xs = np.nonzero(near)
    ty0, ty1, tx0, tx1 = ys.min() - grow, ys.max() + 1 + grow, xs.min() - grow, xs.max() + 1 + grow
    if ty0 < 0 or tx0 < 0 or ty1 > d.shape[0] or tx1 > d.shape[1]:
        return None
    # the template is the outline (blurred as the contrast is), not the target's interior: a
    # shadow and the body it falls from share the outline, not the pattern inside
    templ = cv2.GaussianBlur(m.astype(np.float32), (0, 0), sigma)[ty0:ty1, tx0:tx1]
    if templ.shape[0] >= d.shape[0] or templ.shape[1] >= d.shape[1] or float(templ.std()) < 1e-3:
        return None
    search = d.copy()
    if not (~near).any():
        return None
    level = float(np.median(d[~near]))  # the noise's |I - B| after the blur
    search[near] = level
    self_contrast = float(d[m.astype(bool)].mean()) - level
    score = cv2.matchTemplate(search, templ, cv2.TM_CCOEFF_NORMED)
    # a twin stands out from the background as the target does (not a pattern in the noise)
    mean = cv2.matchTemplate(search, templ / templ.size, cv2.TM_CCORR)  # outline-weighted mean
    twin_contrast = mean / float(templ.mean()) - level  # the mean contrast over the outline there
    score[twin_contrast < ENERGY_MIN * self_contrast] = -1.0
    # a twin lies clear of the blanked target: where the outline overlaps the blank, its match
    # is the blank's edge (a flat patch beside the bed's noise), at a fixed offset: not a twin
    body_in = (templ > 0.5).astype(np.float32)
    overlap = cv2.matchTemplate(near.astype(np.float32), body_in, cv2.TM_CCORR) / max(
        float(body_in.sum()), 1.0
    )
    score[overlap > MAX_OVERLAP] = -1.0
    oy, ox = np.mgrid[0 : score.shape[0], 0 : score.shape[1]]
    off_x, off_y = ox - tx0, oy - ty0
    score[np.hypot(off_x, off_y) < MIN_OFFSET_BL * body_px] = -1.0
    score[~np.isfinite(score)] = -1.0
    iy, ix = np.unravel_index(int(np.argmax(score)), score.shape)
    match = float(score[iy, ix])
    if match < MATCH_MIN:
        return None
    dx, dy = int(off_x[iy, ix]), int(off_y[iy, ix])
    core = cv2.erode(m, ker).astype(bool)
    if int(core.sum()) < 12:  # a thin body at a small scale: the filled hull
        core = m.astype(bool)
    moved = np.zeros_like(core)
    ch, cw = core.shape
    sy, sx = slice(max(dy, 0), min(ch + dy, ch)), slice(max(dx, 0), min(cw + dx, cw))
    moved[sy, sx] = core[max(-dy, 0) : min(ch - dy, ch), max(-dx, 0) : min(cw - dx, cw)]
    return TwinLook(frame, dx * fx, dy * fy, match, ratio_spread(im, bg, core), ratio_spread(im, bg, moved))


def judge(looks: list[TwinLook], positions: list[tuple[float, float]], body_px: float) -> ShadowVerdict:
    """Whether a run of looks (``positions``: the tracked reference point at each checked frame,
    a look or not) shows a rigid twin, and which of the two is the shadow.

    Examples
    --------
    >>> looks = [TwinLook(k, 40.0, 0.0, 0.8, 3.0, 0.2) for k in range(0, 30, 3)]
    >>> pos = [(float(k) * 3.0, 0.0) for k in range(0, 30, 3)]
    >>> judge(looks, pos, 80.0).state
    'body'
    >>> judge(looks[:2], pos, 80.0).state
    'none'
    >>> judge([TwinLook(k, 40.0, 0.0, 0.8, 3.0, 9.0) for k in range(0, 30, 3)], pos, 80.0).state
    'none'
    """
    if len(positions) < MIN_LOOKS or not looks:
        return ShadowVerdict("none")
    p = np.asarray(positions, float)
    travel = float(np.hypot(*(p.max(axis=0) - p.min(axis=0))))
    if travel < MIN_TRAVEL_BL * body_px:
        return ShadowVerdict("none")
    off = np.array([(t.dx_px, t.dy_px) for t in looks])
    med = np.median(off, axis=0)
    rigid = np.hypot(*(off - med).T) <= RIGID_TOL_BL * body_px
    n = int(rigid.sum())
    if n < max(MIN_LOOKS, TWIN_FRACTION * len(positions)):
        return ShadowVerdict("none")
    votes = []  # -1: the tracked region is the shadow, 1: the twin is, 0: both flat, 2: neither
    for t, r in zip(looks, rigid, strict=True):
        if r and math.isfinite(t.spread_self) and math.isfinite(t.spread_twin):
            flat_self, flat_twin = t.spread_self <= FLAT_MAX, t.spread_twin <= FLAT_MAX
            if flat_self and t.spread_self * DECIDE_RATIO <= t.spread_twin:
                votes.append(-1)
            elif flat_twin and t.spread_twin * DECIDE_RATIO <= t.spread_self:
                votes.append(1)
            else:
                votes.append(0 if (flat_self or flat_twin) else 2)
    if not votes or sum(v == 2 for v in votes) > 0.5 * len(votes):
        return ShadowVerdict("none")  # a rigid look-alike, but neither is flat: no shadow
    state = "undecided"
    if sum(v == 1 for v in votes) > 0.5 * len(votes):
        state = "body"
    elif sum(v == -1 for v in votes) > 0.5 * len(votes):
        state = "shadow"
    return ShadowVerdict(state, float(med[0]), float(med[1]), n)


def warning(v: ShadowVerdict, frames: int) -> str | None:
    """The run's warning line for a verdict (None for ``none`` and ``body``).

    Examples
    --------
    >>> warning(ShadowVerdict("shadow", 40.0, -3.0, 12), 60)[:44]
    'the tracked region looks like the shadow (or'
    """
    where = (
        f"a second region of the same outline moves rigidly with it, {v.dx_px:+.0f},{v.dy_px:+.0f} px away"
    )
    if v.state == "shadow":
        return (
            f"the tracked region looks like the shadow (or reflection) of the robot: {where} "
            f"(in {v.frames} checked frames) and is the body; {frames} frame(s) not ok: "
            "place the robot with --init X,Y"
        )
    if v.state == "undecided":
        return (
            f"cannot tell the robot from its shadow (or reflection): {where} "
            f"(in {v.frames} checked frames); {frames} frame(s) not ok: place the robot with --init X,Y"
        )
    return None
