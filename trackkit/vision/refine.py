"""Sub-pixel pose of the robot: its silhouette aligned to the image (ECC).

The segmented region's moments give a pose that is only as good as the region: a
background that holds part of a slow robot (its ghost), a body passing onto a
background of its own brightness, texture, a splash or a tether glued to the edge
move the centroid by pixels. :func:`fit_pose` instead aligns the known silhouette
to the image around a first pose:

1. The image's **coverage** of the target, ``F = (I - g B) / (L - g B)``: 0 on the
   background, 1 on the body whatever the polarity (``L`` is the body's own level over
   the silhouette's interior, separately above and below the water line: a plane where
   one explains it much better than a constant (a lighting gradient across the body),
   else the median; ``g`` the window's gain against the background ``B``). The body is
   opaque, so a textured bed behind it does not enter ``L``.
2. A **mask** of the pixels that carry information: where the body's level differs
   from the background's by at least :data:`MIN_CONTRAST_NOISE` noise levels and a
   quarter of its typical contrast (a ghost in the background, a patch of the body's
   own brightness, the air above the water line when the body has the air's level
   there), minus foreground outside the silhouette grown by the largest expected
   correction (a tether, a splash, a neighbour).
3. The anti-aliased silhouette (:func:`trackkit.vision.render.coverage`) at the first
   pose is aligned to ``F`` over the mask by ``cv2.findTransformECC`` (Euclidean:
   x, y and the angle; the scale is known). Large bodies are aligned at reduced
   resolution (about :data:`FIT_BODY_PX` px per body length), then polished at full
   resolution (:data:`POLISH_ITERATIONS` iterations).

The result carries its own quality: the ECC correlation (1 = the image is the
silhouette), the fraction of the silhouette's edge with contrast, and whether the
fit converged within the allowed shift; :mod:`trackkit.vision.track` uses it for the
reference point, the angle and the per-frame ``score``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np

from trackkit.vision.segment import contrast_image, disc, fast_median
from trackkit.vision.shape import posed_px

#: A pixel counts when the body's level differs from its background by this many noise levels.
MIN_CONTRAST_NOISE = 2.0
#: Bodies longer than this (px) are aligned at a reduced resolution of about this many px.
FIT_BODY_PX = 110.0
#: ECC stops after this many iterations or a parameter step below this (px).
ECC_ITERATIONS = 40
ECC_EPS = 1e-3
#: Iterations of the full-resolution polish after a reduced-resolution fit.
POLISH_ITERATIONS = 3
#: A fit whose edge has contrast on less than this fraction of it is underdetermined.
MIN_SUPPORT = 0.35
#: An interior narrower than this fraction of its length gets a level sloping along its axis only.
PLANE_MIN_ASPECT = 0.5
#: The plane is used only where it cuts the interior's spread (median absolute residual) to this fraction.
PLANE_GAIN = 0.7
#: The second alignment judges the outline against the body's local level: the interior (the
#: silhouette eroded by this many px) smoothed by a Gaussian of this sigma (px), carried out to the edge.
LOCAL_INSET_PX = 2
LOCAL_SIGMA_PX = 1.0
#: It is used in full where the interior's spread about the plane (robust sigma) is one noise level
#: above this many noise levels, not at all below it (an evenly lit body: the plane is exact).
LOCAL_FROM_SPREAD = 1.5
#: Switch for that second alignment (off: the plane level alone, as before).
LOCAL_LEVEL = True


@dataclass(frozen=True)
class PoseFit:
    """A silhouette fitted to the image: reference point (px, image y down), angle
    (degrees counter-clockwise on screen) and how well it fitted.

    ``cc``: the ECC correlation over the pixels used (1: the image is the silhouette);
    ``support``: the fraction of the silhouette's edge band with contrast;
    ``shift_px``: how far the fit moved the reference point from the first pose.
    """

    x_px: float
    y_px: float
    angle_deg: float
    cc: float
    support: float
    shift_px: float


def _levels(img: np.ndarray, interior: np.ndarray, split_row: float | None) -> np.ndarray:
    """The body's own grey level over the window: a plane fitted to ``img`` over the
    silhouette's interior (the body is opaque, whatever the bed's texture behind it, and lit
    like its surroundings: a lighting gradient tilts it), separately above and below
    ``split_row`` (window rows; the emerged part of a body has another level).

    >>> yy, xx = np.mgrid[0:20, 0:30]
    >>> lit = (100 + 0.5 * xx - 0.2 * yy).astype(np.float32)
    >>> inside = np.zeros((20, 30), bool); inside[3:17, 5:25] = True
    >>> bool(np.allclose(_levels(lit, inside, None), lit, atol=1e-3))
    True
    """
    h, w = img.shape
    out = np.empty((h, w), np.float32)
    parts = [slice(0, h)]
    if split_row is not None and 0 < split_row < h:
        r = int(math.ceil(split_row))
        parts = [slice(0, r), slice(r, h)]
    for rows in parts:
        if len(parts) == 1 or np.count_nonzero(interior[rows]) < 30:  # a part too small: the whole's
            fit = _plane(img, interior, 0)
        else:
            fit = _plane(img[rows], interior[rows], rows.start)
        out[rows] = fit(rows.start, rows.stop, w)
    return out


def _plane(img: np.ndarray, sel: np.ndarray, row0: int):
    """A least-squares plane through ``img[sel]`` (rows offset by ``row0``), returned as a
    function of a row range. Across a narrow interior (its minor extent under
    :data:`PLANE_MIN_ASPECT` of its major one: the top view's 15 mm body) the slope is
    poorly constrained and extrapolates badly to the edge, so only the slope along the long
    axis is fitted; with too few pixels, a constant."""
    ys, xs = np.nonzero(sel)
    step = max(1, len(xs) // 4000)
    ys, xs = ys[::step].astype(np.float64), xs[::step].astype(np.float64)
    v = img[ys.astype(int), xs.astype(int)].astype(np.float64)
    if len(v) < 30:
        level = float(np.median(v)) if len(v) else 0.0
        return lambda r0, r1, w: np.full((r1 - r0, w), level, np.float32)
    yy_, xx_ = ys + row0, xs
    mx, my = xx_.mean(), yy_.mean()
    evals, evecs = np.linalg.eigh(np.cov(np.vstack([xx_ - mx, yy_ - my])))
    major = evecs[:, 1]
    u = (xx_ - mx) * major[0] + (yy_ - my) * major[1]
    if evals[0] >= (PLANE_MIN_ASPECT**2) * evals[1]:
        A = np.column_stack([np.ones(len(v)), xx_ - mx, yy_ - my])
        coef = np.linalg.lstsq(A, v, rcond=None)[0]
        fitted = A @ coef
    else:
        c0, c1 = np.linalg.lstsq(np.column_stack([np.ones(len(v)), u]), v, rcond=None)[0]
        coef = np.array([c0, c1 * major[0], c1 * major[1]])
        fitted = c0 + c1 * u
    # a slope only where it explains the interior (a lighting gradient), not where a pattern
    # on the body (caustics) tilts a least-squares plane: else the median level
    med = float(np.median(v))
    spread0 = float(np.median(np.abs(v - med)))
    spread1 = float(np.median(np.abs(v - fitted)))
    if not spread1 <= PLANE_GAIN * spread0:
        return lambda r0, r1, w: np.full((r1 - r0, w), med, np.float32)

    def field(r0: int, r1: int, w: int) -> np.ndarray:
        along_x = coef[0] + coef[1] * (np.arange(w) - mx)
        return (along_x[None, :] + coef[2] * (np.arange(r0, r1) - my)[:, None]).astype(np.float32)

    return field


def local_level(img: np.ndarray, interior: np.ndarray) -> np.ndarray:
    """The body's own level near every pixel of the window: ``img`` averaged over the interior
    nearby (a Gaussian of :data:`LOCAL_SIGMA_PX`, normalised by the interior's weight), each
    pixel outside the interior taking the value at its nearest interior pixel.

    Shading, a specular stripe or light from one side give the body a level that changes
    across it; each stretch of the outline is then judged against the shade just inside it,
    so a dim side is not read as a partly covered one.

    >>> img = np.zeros((10, 12), np.float32); img[:5] = 50.0; img[5:] = 90.0
    >>> inside = np.zeros((10, 12), bool); inside[2:8, 3:9] = True
    >>> lv = local_level(img, inside)
    >>> round(float(lv[0, 6])), round(float(lv[9, 6])), float(lv[0, 0]) == float(lv[2, 3])
    (50, 90, True)
    """
    m = interior.astype(np.float32)
    num = cv2.GaussianBlur(img.astype(np.float32) * m, (0, 0), LOCAL_SIGMA_PX)
    den = cv2.GaussianBlur(m, (0, 0), LOCAL_SIGMA_PX)
    ys, xs = np.nonzero(interior)
    smooth = num[ys, xs] / den[ys, xs]  # den > 0 on the interior itself
    # every pixel labelled by its nearest interior pixel (the zero pixels of ~interior)
    _, labels = cv2.distanceTransformWithLabels(
        (~interior).astype(np.uint8), cv2.DIST_L2, 3, labelType=cv2.DIST_LABEL_PIXEL
    )
    lut = np.zeros(int(labels.max()) + 1, np.float32)
    lut[labels[ys, xs]] = smooth
    return lut[labels]


def _raster(polys_px: list[np.ndarray], shape: tuple[int, int]) -> np.ndarray:
    """Anti-aliased coverage of one pose's polygons over a window of ``shape`` (float32)."""
    from trackkit.vision.render import coverage

    T = np.zeros(shape, np.float32)
    cov, (cx0, cy0) = coverage([polys_px], shape)
    T[cy0 : cy0 + cov.shape[0], cx0 : cx0 + cov.shape[1]] = cov
    return T


def _reduced(a: np.ndarray, f: int) -> np.ndarray:
    """``a`` averaged over f × f blocks (the last partial blocks dropped); ``a`` itself for f = 1."""
    if f == 1:
        return a
    h, w = a.shape[0] // f, a.shape[1] // f
    return np.asarray(cv2.resize(a[: h * f, : w * f], (w, h), interpolation=cv2.INTER_AREA))


def fit_pose(
    img: np.ndarray,
    B: np.ndarray,
    polys_mm: tuple[np.ndarray, ...] | list[np.ndarray],
    px_per_mm: float,
    ref_xy: tuple[float, float],
    angle_deg: float,
    *,
    body_px: float,
    max_shift_px: float,
    split_row: float | None = None,
) -> PoseFit | None:
    """Align the silhouette (body-frame mm polygons) to a grey frame, from a first pose.

    Parameters
    ----------
    img, B
        The frame and its background (same shape, grey).
    polys_mm, px_per_mm
        The silhouette (:func:`trackkit.vision.shape.silhouette_polygons`) and the scale.
    ref_xy, angle_deg
        The first pose: the reference point (px) and the nose's angle (degrees, CCW on screen).
    body_px
        The body length in px (sets the working resolution).
    max_shift_px
        The largest correction accepted; a fit that moves further is refused (None).
    split_row
        The water line's row (side view), or None.

    Returns
    -------
    PoseFit or None
        None when the window holds too little of the body, the edge has too little
        contrast, ECC does not converge or the fit moves further than ``max_shift_px``.

    Examples
    --------
    >>> from trackkit.vision.render import coverage
    >>> sq = [np.array([[-10.0, -4.0], [10.0, -4.0], [10.0, 4.0], [-10.0, 4.0]])]
    >>> cov, (x0, y0) = coverage([posed_px(sq, 1.0, (40.3, 30.6), 10.0)], (60, 80))
    >>> img = np.full((60, 80), 200.0, np.float32)
    >>> img[y0 : y0 + cov.shape[0], x0 : x0 + cov.shape[1]] -= 120.0 * cov
    >>> B = np.full_like(img, 200.0)
    >>> fit = fit_pose(img, B, sq, 1.0, (39.0, 31.5), 7.0, body_px=20.0, max_shift_px=5.0)
    >>> round(fit.x_px, 1), round(fit.y_px, 1), round(fit.angle_deg, 1)
    (40.3, 30.6, 10.0)
    """
    H, W = img.shape[:2]
    posed = posed_px(polys_mm, px_per_mm, ref_xy, angle_deg)
    allp = np.vstack(posed)
    pad = int(math.ceil(max_shift_px)) + 4
    x0 = max(int(math.floor(allp[:, 0].min())) - pad, 0)
    y0 = max(int(math.floor(allp[:, 1].min())) - pad, 0)
    x1 = min(int(math.ceil(allp[:, 0].max())) + pad + 1, W)
    y1 = min(int(math.ceil(allp[:, 1].max())) + pad + 1, H)
    if x1 - x0 < 8 or y1 - y0 < 8:
        return None
    D, gain, noise = contrast_image(img, B, (x0, y0, x1, y1), "bright")  # I - g B
    split = None if split_row is None else split_row - y0
    win = _Window(img[y0:y1, x0:x1], gain * B[y0:y1, x0:x1], D, noise, pad, split)
    shape = (polys_mm, px_per_mm, body_px)
    fit = _align(win, shape, (ref_xy[0] - x0, ref_xy[1] - y0, angle_deg), local=False)
    if fit is not None and LOCAL_LEVEL:  # again, the body's level now taken where it is
        fit = _align(win, shape, fit[:3], local=True) or fit
    if fit is None:
        return None
    x, y, ang, cc, support = fit
    shift = float(math.hypot(x + x0 - ref_xy[0], y + y0 - ref_xy[1]))
    if not np.isfinite(shift) or shift > max_shift_px:
        return None
    return PoseFit(float(x + x0), float(y + y0), float(ang), float(cc), float(support), shift)


@dataclass(frozen=True)
class _Window:
    """The frame around the body: the image, the background times the gain, their difference
    ``D = I - g B``, the noise level, the margin (px) and the water line's row (or None)."""

    img: np.ndarray
    gB: np.ndarray
    D: np.ndarray
    noise: float
    pad: int
    split_row: float | None


def _align(
    win: _Window,
    shape: tuple[tuple[np.ndarray, ...] | list[np.ndarray], float, float],
    pose: tuple[float, float, float],
    *,
    local: bool,
) -> tuple[float, float, float, float, float] | None:
    """One ECC alignment of the silhouette to the window's coverage image from ``pose`` (window
    px, degrees CCW): the pose, the ECC correlation and the edge support, or None.

    The body's level ``L`` is the plane of :func:`_levels` (``local`` False: robust far from the
    answer) or :func:`local_level` (``local`` True: each part of the outline judged against the
    shade of the body just inside it, for a start near the answer)."""
    polys_mm, px_per_mm, body_px = shape
    h, w = win.D.shape
    posed = posed_px(polys_mm, px_per_mm, pose[:2], pose[2])
    T = _raster(posed, (h, w))
    inside = (T > 0.999).astype(np.uint8)
    interior = cv2.erode(inside, disc(3)) > 0
    if np.count_nonzero(interior) < 10:
        return None
    level = _levels(win.img, interior, win.split_row)
    if local:  # as far as the plane leaves the interior's shading unexplained (beyond the noise)
        resid = (win.img - level)[interior]
        spread = 1.4826 * float(np.median(np.abs(resid - np.median(resid)))) / win.noise
        weight = min(max(spread - LOCAL_FROM_SPREAD, 0.0), 1.0)
        deep = cv2.erode(inside, disc(2 * LOCAL_INSET_PX + 1)) > 0
        if weight <= 0.0 or np.count_nonzero(deep) < 10:
            return None
        level = level + weight * (local_level(win.img, deep) - level)
    full = level - win.gB
    afull = np.abs(full)
    thr = max(MIN_CONTRAST_NOISE * win.noise, 0.25 * fast_median(afull[interior]))
    mask = afull >= thr
    F = np.zeros((h, w), np.float32)
    np.divide(win.D, full, out=F, where=mask)
    np.clip(F, -0.5, 1.5, out=F)
    # foreground beyond the reach of the silhouette (a tether, a splash, a neighbour) is not the body
    reach = cv2.distanceTransform((T <= 0).astype(np.uint8), cv2.DIST_L2, 3) < win.pad
    clutter = cv2.dilate(((F > 0.5) & ~reach).astype(np.uint8), disc(5)) > 0
    mask &= ~clutter
    edge = (T > 0.02) & (T < 0.98)
    edge = cv2.dilate(edge.astype(np.uint8), disc(3)) > 0
    support = np.count_nonzero(mask & edge) / max(int(np.count_nonzero(edge)), 1)
    if support < MIN_SUPPORT:
        return None
    f = max(1, int(round(body_px / FIT_BODY_PX)))
    Ts, Fs, Ms = (
        _reduced(T, f),
        _reduced(F, f),
        (_reduced(mask.astype(np.float32), f) > 0.99).astype(np.uint8),
    )
    warp0 = np.eye(2, 3, dtype=np.float32)
    criteria = (cv2.TERM_CRITERIA_EPS | cv2.TERM_CRITERIA_COUNT, ECC_ITERATIONS, ECC_EPS / f)
    try:
        cc, warp = cv2.findTransformECC(Ts, Fs, warp0, cv2.MOTION_EUCLIDEAN, criteria, Ms, 3)
    except cv2.error:  # did not converge, or the images do not correlate
        return None
    R = warp[:, :2].astype(float)
    t = warp[:, 2].astype(float)
    if f > 1:  # the warp in full-resolution pixels (p = f p_s + c, c the small pixel's centre)
        c = np.full(2, (f - 1) / 2.0)
        t = f * t + c - R @ c
        polish = (cv2.TERM_CRITERIA_EPS | cv2.TERM_CRITERIA_COUNT, POLISH_ITERATIONS, ECC_EPS)
        try:  # polished at full resolution
            cc, polished = cv2.findTransformECC(
                T,
                F,
                np.hstack([R, t[:, None]]).astype(np.float32),
                cv2.MOTION_EUCLIDEAN,
                polish,
                mask.astype(np.uint8),
                3,
            )
            R, t = polished[:, :2].astype(float), polished[:, 2].astype(float)
        except cv2.error:  # keep the reduced-resolution fit
            pass
    q = R @ np.array(pose[:2]) + t
    if not np.all(np.isfinite(q)):
        return None
    rot = math.degrees(math.atan2(R[1, 0], R[0, 0]))  # image y down: positive is clockwise on screen
    return float(q[0]), float(q[1]), pose[2] - rot, float(cc), float(support)
