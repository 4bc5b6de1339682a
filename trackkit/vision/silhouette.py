"""The robot's known silhouette in the side and top views (body frame, mm).

The silhouette is the hull outline (:func:`trackkit.geometry.hull_outline_mm`,
centred on its area centroid = the body reference point) plus the appendages
the robot config describes:

* two propellers (``propeller.diameter_mm``) at ``thrusters.x_mm``, seen edge-on
  as bars :data:`PROP_DEPTH_MM` deep: in the side view one at ``z_top_mm`` and
  one at ``z_bottom_mm``; in the top view they overlap as one bar across y; each
  joined to the hull's cut face by its shaft and hub (:data:`HUB_MM` thick);
* the flat rudder (``rudder.length_mm`` × ``height_mm`` × ``thickness_mm``) hinged
  at ``thrusters.x_mm`` behind the hull: its face in the side view (foreshortened
  by the deflection), a thin plate deflected by ``rudder_deg`` in the top view.

The tether is not part of the silhouette (its shape is unknown); the tracker
removes it from the segmented region (see :mod:`trackkit.vision.track`).

:func:`silhouette_moments` gives the area, centroid and second moments of the
union of these polygons; the offset of that centroid from the reference point
is what the tracker subtracts from the segmented region's centroid.
"""

from __future__ import annotations

import math
from collections import OrderedDict
from collections.abc import Callable, Hashable
from dataclasses import dataclass
from typing import Any

import cv2
import numpy as np

from trackkit.config import Robot
from trackkit.geometry import hull_outline_mm

#: Apparent depth (along x) of a spinning propeller seen edge-on, mm.
PROP_DEPTH_MM = 3.0
#: Diameter of the motor shaft and hub joining each propeller to the hull's cut face, mm.
HUB_MM = 3.0


def _rect(x0: float, x1: float, y0: float, y1: float) -> np.ndarray:
    return np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1]], dtype=float)


def silhouette_mm(robot: Robot, view: str, *, rudder_deg: float = 0.0) -> list[np.ndarray]:
    """Polygons (body frame, mm, x forward; second axis up (side) or left (top)) of the silhouette.

    The first polygon is the hull outline; the others are the appendages.

    Examples
    --------
    >>> from trackkit.config import load_robot
    >>> polys = silhouette_mm(load_robot(), "side")
    >>> len(polys), round(float(polys[0][:, 0].max()), 2)
    (6, 35.24)
    """
    hull_view = robot.hull.side if view == "side" else robot.hull.top
    hull = hull_outline_mm(hull_view)
    xp = robot.thrusters.x_mm
    d = robot.propeller.diameter_mm
    half = PROP_DEPTH_MM / 2
    rl, rh, rt = robot.rudder.length_mm, robot.rudder.height_mm, robot.rudder.thickness_mm
    delta = math.radians(rudder_deg)
    x_cut = float(hull[:, 0].min())
    hub = HUB_MM / 2
    if view == "side":
        zs = (robot.thrusters.z_top_mm, robot.thrusters.z_bottom_mm)
        props = [_rect(xp - half, xp + half, z - d / 2, z + d / 2) for z in zs]
        hubs = [_rect(xp - half, x_cut + 0.5, z - hub, z + hub) for z in zs]
        rudder = _rect(xp - rl * abs(math.cos(delta)), xp, -rh / 2, rh / 2)
        return [hull, *props, *hubs, rudder]
    props = [_rect(xp - half, xp + half, -d / 2, d / 2), _rect(xp - half, x_cut + 0.5, -hub, hub)]
    # thin plate from the hinge backwards, deflected by delta (positive = trailing edge to +y)
    u = np.array([-math.cos(delta), math.sin(delta)])
    n = np.array([-u[1], u[0]]) * rt / 2
    hinge = np.array([xp, 0.0])
    tip = hinge + rl * u
    rudder = np.array([hinge - n, tip - n, tip + n, hinge + n])
    return [hull, *props, rudder]


@dataclass(frozen=True)
class Moments:
    """Area (mm²), centroid (mm, body frame) and central second moments (mm⁴ / area = mm²)."""

    area_mm2: float
    centroid_mm: tuple[float, float]
    cov_mm2: tuple[float, float, float]  # (xx, xy, yy) per unit area
    skew_x_mm3: float  # third central moment along x per unit area (sign tells nose from tail)
    length_mm: float  # extent along x


def fill_polygons(canvas: np.ndarray, polys_px: list[np.ndarray], value: int = 1) -> None:
    """Fill convex polygons (float px, centres at integers): a pixel is set iff its centre is inside.

    An exact scan-line fill (half-open spans ``xa <= x < xb`` on each row centre), so
    the filled area and centroid match the polygon's without bias; ``cv2.fillPoly``
    instead sets both end pixels of every span and grows shapes by about half a pixel.
    Every polygon of the silhouette is convex (hull form, bars, plate).

    Examples
    --------
    >>> c = np.zeros((20, 20), np.uint8)
    >>> fill_polygons(c, [np.array([[2.0, 2.0], [12.0, 2.0], [12.0, 7.0], [2.0, 7.0]])])
    >>> int(c.sum())
    50
    """
    canvas[:] = 0
    h, w = canvas.shape
    cols = np.arange(w)
    for poly in polys_px:
        p = np.asarray(poly, dtype=float)
        ya, yb = p[:, 1], np.roll(p[:, 1], -1)
        xa, xb = p[:, 0], np.roll(p[:, 0], -1)
        r0 = max(int(np.ceil(p[:, 1].min())), 0)
        r1 = min(int(np.ceil(p[:, 1].max())), h)  # rows r0 .. r1 - 1
        if r1 <= r0:
            continue
        rows = np.arange(r0, r1, dtype=float)[:, None]
        lo, hi = np.minimum(ya, yb), np.maximum(ya, yb)
        valid = (rows >= lo) & (rows < hi)
        with np.errstate(divide="ignore", invalid="ignore"):
            x = xa + (rows - ya) * (xb - xa) / (yb - ya)
        left = np.where(valid, x, np.inf).min(axis=1)
        right = np.where(valid, x, -np.inf).max(axis=1)
        mask = (cols >= np.ceil(left)[:, None]) & (cols < np.ceil(right)[:, None])
        canvas[r0:r1][mask] = value


def raster_moments(polys: list[np.ndarray], px_per_mm: float = 20.0) -> Moments:
    """Moments of the union of polygons, by anti-aliased rasterisation at ``px_per_mm``.

    Examples
    --------
    >>> m = raster_moments([np.array([[0, 0], [4, 0], [4, 2], [0, 2]], float)])
    >>> round(m.area_mm2, 1), [round(c, 2) for c in m.centroid_mm]
    (8.0, [2.0, 1.0])
    """
    allp = np.vstack(polys)
    lo = allp.min(axis=0) - 1.0
    hi = allp.max(axis=0) + 1.0
    ss = 4
    scale = px_per_mm * ss
    w = int(math.ceil((hi[0] - lo[0]) * px_per_mm))
    h = int(math.ceil((hi[1] - lo[1]) * px_per_mm))
    img = np.zeros((h * ss, w * ss), np.uint8)
    fill_polygons(img, [(p - lo) * scale - 0.5 for p in polys], 255)
    cov = cv2.resize(img.astype(np.float32) / 255.0, (w, h), interpolation=cv2.INTER_AREA)
    ys, xs = np.mgrid[0:h, 0:w]
    xm = (xs + 0.5) / px_per_mm + lo[0]
    ym = (ys + 0.5) / px_per_mm + lo[1]
    m0 = cov.sum()
    cx, cy = (cov * xm).sum() / m0, (cov * ym).sum() / m0
    dx, dy = xm - cx, ym - cy
    cxx, cxy, cyy = ((cov * dx * dx).sum() / m0, (cov * dx * dy).sum() / m0, (cov * dy * dy).sum() / m0)
    skew = (cov * dx**3).sum() / m0
    return Moments(
        float(m0 / px_per_mm**2),
        (float(cx), float(cy)),
        (float(cxx), float(cxy), float(cyy)),
        float(skew),
        float(allp[:, 0].max() - allp[:, 0].min()),
    )


def shape_key(robot: Robot) -> tuple:
    """What the silhouette depends on: the robot's hull, thrusters, propeller and rudder.

    They are frozen dataclasses, so the key is hashed by value (no ``repr``).

    >>> from trackkit.config import load_robot
    >>> shape_key(load_robot()) == shape_key(load_robot())
    True
    """
    return (robot.hull, robot.thrusters, robot.propeller, robot.rudder)


class BoundedCache:
    """A least-recently-used cache of at most ``maxsize`` entries (the shape caches of vision/).

    >>> c = BoundedCache(2)
    >>> [c.get(k, lambda: k * 10) for k in (1, 2, 1, 3)]
    [10, 20, 10, 30]
    >>> sorted(c._items)   # 2 was the least recently used
    [1, 3]
    """

    def __init__(self, maxsize: int = 32) -> None:
        self.maxsize = maxsize
        self._items: OrderedDict[Hashable, Any] = OrderedDict()

    def get(self, key: Hashable, make: Callable[[], Any]) -> Any:
        """The cached value for ``key``, made by ``make()`` the first time."""
        if key in self._items:
            self._items.move_to_end(key)
            return self._items[key]
        value = self._items[key] = make()
        if len(self._items) > self.maxsize:
            self._items.popitem(last=False)
        return value


_MOMENTS = BoundedCache()


def silhouette_moments(robot: Robot, view: str, *, rudder_deg: float = 0.0) -> Moments:
    """Moments of the robot's silhouette (hull + appendages), cached per robot and view.

    Examples
    --------
    >>> from trackkit.config import load_robot
    >>> m = silhouette_moments(load_robot(), "side")
    >>> bool(m.centroid_mm[0] < 0), bool(m.skew_x_mm3 < 0)   # appendages pull the centroid aft
    (True, True)
    """
    return _MOMENTS.get(
        (shape_key(robot), view, rudder_deg),
        lambda: raster_moments(silhouette_mm(robot, view, rudder_deg=rudder_deg), px_per_mm=10.0),
    )
