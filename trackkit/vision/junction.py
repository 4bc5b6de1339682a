"""Whether two pieces of a track are one body: the junction check of the association.

The tracker grows tracklets frame to frame and then chains them (``track._best_chain``);
across a gap, a look-alike that appears near where the target was predicted could be
taken for it (a scorecard scene's chain once jumped 3 body lengths across a 6-frame gap
onto a distractor). A junction is accepted only where the two pieces are one smooth,
physically plausible path.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

#: A junction between two pieces of one track is judged on this many positions each side.
JUNCTION_POINTS = 5
#: ... by one constant-acceleration path through them (a quadratic in time per axis): no
#: position may lie further from it than this many times the pieces' own scatter (the rms
#: residual of a straight line through each piece's positions) ...
JUNCTION_SCATTER = 3.0
#: ... nor than this floor (px, plus :data:`JUNCTION_FLOOR_BL` body lengths): a look-alike
#: displaced by a tenth of a body length leaves residuals of about 0.3 of that offset.
JUNCTION_FLOOR_PX = 1.0
JUNCTION_FLOOR_BL = 0.01
#: ... and its acceleration at most this (body lengths / s²; free fall is 151 BL/s² for the
#: lab's 65 mm robot, a tail-beat burst a few times that).
MAX_ACCEL_BL_S2 = 600.0


def _line_scatter(t: np.ndarray, p: np.ndarray) -> tuple[float, int]:
    """Sum of squared residuals of a straight line per axis, and its degrees of freedom."""
    if len(t) < 3:
        return 0.0, 0
    design = np.column_stack([t, np.ones_like(t)])
    coef, *_ = np.linalg.lstsq(design, p, rcond=None)
    return float(np.sum((p - design @ coef) ** 2)), 2 * (len(t) - 2)


def junction_consistent(
    frames_a: Sequence[float],
    xy_a: np.ndarray,
    frames_b: Sequence[float],
    xy_b: np.ndarray,
    body_px: float,
    fps: float,
) -> bool:
    """Whether the end of one piece of track (``frames_a``, positions ``xy_a``, n × 2 px) and the
    start of a later one are the same body moving plausibly across the gap between them.

    One constant-acceleration path (least squares) through the last :data:`JUNCTION_POINTS`
    positions of the first piece and the first of the second must pass within
    ``max(JUNCTION_SCATTER × scatter, JUNCTION_FLOOR_PX + JUNCTION_FLOOR_BL × body_px)`` of every
    one of them (``scatter``: the pieces' own, about straight lines), with an acceleration of
    at most :data:`MAX_ACCEL_BL_S2`. Each side needs at least 2 positions.

    Examples
    --------
    >>> import numpy as np
    >>> k = np.arange(10.0)
    >>> path = np.column_stack([5.0 * k, 0.1 * k**2])  # 5 px per frame, gently curving
    >>> junction_consistent(k[:4], path[:4], k[7:], path[7:], 100.0, 100.0)
    True
    >>> other = path[7:] + [0.0, 10.0]  # a look-alike a tenth of a body length to the side
    >>> junction_consistent(k[:4], path[:4], k[7:], other, 100.0, 100.0)
    False
    """
    n = JUNCTION_POINTS
    ka, kb = np.asarray(frames_a, float)[-n:], np.asarray(frames_b, float)[:n]
    pa, pb = np.asarray(xy_a, float)[-n:], np.asarray(xy_b, float)[:n]
    if len(ka) < 2 or len(kb) < 2 or not (np.isfinite(pa).all() and np.isfinite(pb).all()):
        return False
    mid = 0.5 * (ka[-1] + kb[0])
    ta, tb = (ka - mid) / fps, (kb - mid) / fps  # s, centred on the gap
    t, p = np.concatenate([ta, tb]), np.concatenate([pa, pb])
    design = np.column_stack([t * t, t, np.ones_like(t)])
    coef, *_ = np.linalg.lstsq(design, p, rcond=None)
    worst = float(np.max(np.hypot(*(p - design @ coef).T)))
    ssa, dfa = _line_scatter(ta, pa)
    ssb, dfb = _line_scatter(tb, pb)
    scatter = float(np.sqrt(2.0 * (ssa + ssb) / (dfa + dfb))) if dfa + dfb else 0.0  # per position
    limit = max(JUNCTION_SCATTER * scatter, JUNCTION_FLOOR_PX + JUNCTION_FLOOR_BL * body_px)
    accel = 2.0 * float(np.hypot(coef[0, 0], coef[0, 1]))  # px/s²
    return worst <= limit and accel <= MAX_ACCEL_BL_S2 * body_px
