"""The simulated body: side-view outline, mass properties and the submergence table.

The body is the side-view hull outline (:func:`trackkit.geometry.hull_outline_mm`)
extruded by an *effective out-of-plane thickness* chosen so the full volume
``thickness * area`` equals ``mass / rho_water``: the robot is neutrally buoyant
when fully submerged, and partly submerged it displaces ``thickness * A_sub``.

The submerged part is the outline clipped by the water line. Clipping a polygon
at every physics step costs tens of microseconds in Python, so
:class:`SubmergenceTable` precomputes, for a grid of pitch angles and water-line
heights, the submerged area and its first moments (Green's theorem per edge, all
edges and heights at once in numpy) and the simulator interpolates bilinearly
(about 2 µs). The table is continuous in both arguments, so buoyancy is continuous
through exit and re-entry; :func:`clip_below` is the exact reference it is tested
against.

Frames: body frame x forward (nose at +x), z up, origin at the body reference
point (the outline centroid); the lab frame z is up with 0 at the still-water
surface. A body point ``(bx, bz)`` at pitch ``theta`` (nose-up positive) is at lab
height ``z_ref + bx sin(theta) + bz cos(theta)``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from trackkit.config import HullView, Robot
from trackkit.constants import RHO_WATER_KG_M3
from trackkit.geometry import hull_outline_mm, polygon_area_centroid


def clip_below(poly_mm: np.ndarray, theta_rad: float, level_mm: float) -> tuple[float, np.ndarray]:
    """Exact area and centroid (body frame) of the part of ``poly_mm`` below a water line.

    The water line is the set of body points whose projection on the lab "up"
    direction ``(sin theta, cos theta)`` equals ``level_mm`` (that is, minus the
    lab height of the reference point). Sutherland–Hodgman on one half-plane.

    Parameters
    ----------
    poly_mm : ndarray (N, 2)
        Simple polygon in the body frame (either orientation).
    theta_rad : float
        Pitch, nose-up positive.
    level_mm : float
        Water-line level along the lab-up direction, body frame.

    Returns
    -------
    area_mm2 : float
    centroid_mm : ndarray (2,)
        NaN when nothing is submerged.

    Examples
    --------
    >>> sq = np.array([[-1, -1], [1, -1], [1, 1], [-1, 1]], dtype=float)
    >>> a, c = clip_below(sq, 0.0, 0.0)
    >>> round(a, 6), np.round(c, 6).tolist()
    (2.0, [0.0, -0.5])
    """
    up = np.array([math.sin(theta_rad), math.cos(theta_rad)])
    s = poly_mm @ up - level_mm
    out = []
    n = len(poly_mm)
    for i in range(n):
        p, q = poly_mm[i], poly_mm[(i + 1) % n]
        sp, sq = s[i], s[(i + 1) % n]
        if sp <= 0:
            out.append(p)
        if (sp < 0) != (sq < 0) and sp != sq:
            out.append(p + (q - p) * (sp / (sp - sq)))
    if len(out) < 3:
        return 0.0, np.array([np.nan, np.nan])
    area, centroid = polygon_area_centroid(np.array(out))
    if area <= 0:
        return 0.0, np.array([np.nan, np.nan])
    return area, centroid


def _moments_below(poly_mm: np.ndarray, thetas_rad: np.ndarray, levels_mm: np.ndarray) -> np.ndarray:
    """Area and first moments (body frame) of the part below each level: (T, L, 3).

    Rotating the polygon so the lab-up direction is the y axis, the boundary of
    the clipped region is the clipped edges plus a segment of the water line, on
    which dy = 0. With Green's theorem A = ∮ x dy, ∫x dA = ∮ x²/2 dy and
    ∫y dA = ∮ x y dy, the water-line segment contributes nothing, so each edge is
    integrated over its y-range clipped to ``y <= level``: every angle, edge and
    level at once.
    """
    x, z = poly_mm[:, 0], poly_mm[:, 1]
    orientation = 1.0 if (x * np.roll(z, -1) - np.roll(x, -1) * z).sum() > 0 else -1.0
    c = np.cos(thetas_rad)[:, None]
    s = np.sin(thetas_rad)[:, None]
    # rotated coordinates (T, E): y' along lab up, x' along the surface
    x0 = x[None, :] * c - z[None, :] * s
    y0 = x[None, :] * s + z[None, :] * c
    x1, y1 = np.roll(x0, -1, axis=1), np.roll(y0, -1, axis=1)
    dy = y1 - y0
    flat = np.abs(dy) < 1e-12
    k = np.where(flat, 0.0, (x1 - x0) / np.where(flat, 1.0, dy))
    a = x0 - k * y0
    a, k = a[:, :, None], k[:, :, None]
    h = levels_mm[None, None, :]
    ya = np.minimum(y0[:, :, None], h)
    yb = np.where(flat[:, :, None], ya, np.minimum(y1[:, :, None], h))

    def integral(y: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        y2 = y * y
        y3 = y2 * y
        area = a * y + k * y2 / 2
        mx = (a * a * y + a * k * y2 + k * k * y3 / 3) / 2
        my = a * y2 / 2 + k * y3 / 3
        return area, mx, my

    fa, fmx, fmy = integral(yb)
    ga, gmx, gmy = integral(ya)
    area = orientation * (fa - ga).sum(axis=1)
    mxr = orientation * (fmx - gmx).sum(axis=1)
    myr = orientation * (fmy - gmy).sum(axis=1)
    # back to the body frame (inverse rotation)
    mx_body = mxr * c + myr * s
    mz_body = -mxr * s + myr * c
    return np.stack([area, mx_body, mz_body], axis=-1)


@dataclass(frozen=True)
class SubmergenceTable:
    """Submerged area and first moments of the outline on a (pitch, level) grid.

    Attributes
    ----------
    n_theta : int
        Pitch samples over one turn (index ``i`` is ``2π i / n_theta``).
    level0_mm, dlevel_mm : float
        Level grid: ``level0_mm + j * dlevel_mm``, j = 0 .. n_level - 1.
    values : tuple of tuple of (area_mm2, mx_mm3, mz_mm3)
        Flattened row-major table (nested Python tuples: fast scalar lookups).
    area_mm2 : float
        Area of the whole outline.
    """

    n_theta: int
    n_level: int
    level0_mm: float
    dlevel_mm: float
    area_mm2: float
    area: tuple[float, ...]
    mx: tuple[float, ...]
    mz: tuple[float, ...]

    def lookup(self, theta_rad: float, level_mm: float) -> tuple[float, float, float]:
        """Submerged (area_mm2, centroid_x_mm, centroid_z_mm), bilinear; centroid 0 if dry.

        Examples
        --------
        >>> from trackkit.config import load_robot
        >>> tab = submergence_table(load_robot().hull.side)
        >>> a, cx, cz = tab.lookup(0.0, 100.0)        # water line far above: all wet
        >>> round(a / tab.area_mm2, 6), round(cx, 6), round(cz, 6)
        (1.0, 0.0, 0.0)
        >>> tab.lookup(0.0, -100.0)[0]                # far below: dry
        0.0
        """
        u = (level_mm - self.level0_mm) / self.dlevel_mm
        if u <= 0.0:
            return 0.0, 0.0, 0.0
        nl = self.n_level
        if u >= nl - 1:
            return self.area_mm2, 0.0, 0.0
        t = (theta_rad / (2.0 * math.pi)) % 1.0 * self.n_theta
        i = int(t)
        ft = t - i
        i0 = i % self.n_theta
        i1 = (i + 1) % self.n_theta
        j = int(u)
        fu = u - j
        a00 = i0 * nl + j
        a10 = i1 * nl + j
        w00 = (1 - ft) * (1 - fu)
        w01 = (1 - ft) * fu
        w10 = ft * (1 - fu)
        w11 = ft * fu
        A, X, Z = self.area, self.mx, self.mz
        area = w00 * A[a00] + w01 * A[a00 + 1] + w10 * A[a10] + w11 * A[a10 + 1]
        if area <= 1e-9:
            return 0.0, 0.0, 0.0
        mx = w00 * X[a00] + w01 * X[a00 + 1] + w10 * X[a10] + w11 * X[a10 + 1]
        mz = w00 * Z[a00] + w01 * Z[a00 + 1] + w10 * Z[a10] + w11 * Z[a10 + 1]
        return area, mx / area, mz / area


@lru_cache(maxsize=8)
def submergence_table(
    view: HullView, *, n_theta: int = 360, dlevel_mm: float = 1.0, n_outline: int = 60
) -> SubmergenceTable:
    """Precompute the submergence table of one hull view (cached per view).

    Examples
    --------
    >>> from trackkit.config import load_robot
    >>> tab = submergence_table(load_robot().hull.side)
    >>> a, cx, cz = tab.lookup(0.0, 0.0)          # level body, water line through the centroid
    >>> round(a / tab.area_mm2, 2), cz < 0
    (0.5, True)
    """
    poly = hull_outline_mm(view, n_outline)
    full, _ = polygon_area_centroid(poly)
    radius = float(np.hypot(poly[:, 0], poly[:, 1]).max()) + dlevel_mm
    n_level = int(math.ceil(2 * radius / dlevel_mm)) + 1
    levels = -radius + dlevel_mm * np.arange(n_level)
    thetas = 2 * math.pi * np.arange(n_theta) / n_theta
    chunks = [_moments_below(poly, thetas[i : i + 45], levels) for i in range(0, n_theta, 45)]
    table = np.concatenate(chunks).reshape(-1, 3)
    table[:, 0] = np.clip(table[:, 0], 0.0, full)
    return SubmergenceTable(
        n_theta=n_theta,
        n_level=n_level,
        level0_mm=float(levels[0]),
        dlevel_mm=dlevel_mm,
        area_mm2=float(full),
        area=tuple(table[:, 0].tolist()),
        mx=tuple(table[:, 1].tolist()),
        mz=tuple(table[:, 2].tolist()),
    )


def effective_thickness_mm(robot: Robot, rho_kg_m3: float = RHO_WATER_KG_M3) -> float:
    """Out-of-plane thickness that makes the extruded side outline displace the robot's mass.

    Examples
    --------
    >>> from trackkit.config import load_robot
    >>> round(effective_thickness_mm(load_robot()), 2)
    12.08
    """
    area_mm2, _ = polygon_area_centroid(hull_outline_mm(robot.hull.side))
    volume_mm3 = robot.body.mass_g / 1000.0 / rho_kg_m3 * 1e9
    return volume_mm3 / area_mm2


def pitch_inertia_kg_m2(robot: Robot) -> float:
    """Pitch moment of inertia about the CoM: the config value, else from the geometry.

    The default spreads the mass uniformly over the side-view outline (a prism),
    takes its polar moment about the outline centroid and moves it to the CoM
    (parallel-axis theorem).

    Examples
    --------
    >>> from trackkit.config import load_robot
    >>> round(pitch_inertia_kg_m2(load_robot()) * 1e6, 2)
    16.18
    """
    if robot.body.pitch_inertia_kg_m2 is not None:
        return float(robot.body.pitch_inertia_kg_m2)
    poly = hull_outline_mm(robot.hull.side, 200)
    x, z = poly[:, 0], poly[:, 1]
    xn, zn = np.roll(x, -1), np.roll(z, -1)
    cross = x * zn - xn * z
    area = cross.sum() / 2
    ixx = ((z * z + z * zn + zn * zn) * cross).sum() / 12  # ∫ z² dA
    izz = ((x * x + x * xn + xn * xn) * cross).sum() / 12  # ∫ x² dA
    mass_kg = robot.body.mass_g / 1000.0
    polar_mm2 = (ixx + izz) / area
    dx, dz = robot.body.com_from_ref_mm
    return float(mass_kg * (polar_mm2 + dx * dx + dz * dz) * 1e-6)


@dataclass(frozen=True)
class ExtentTable:
    """Lowest and highest point of the outline along lab-up, against pitch (for the surface events).

    ``low[i]``/``high[i]`` are ``min``/``max`` over the outline of ``x sin θ + z cos θ``
    (mm, relative to the reference point) at ``θ = 2π i / n_theta``; linear in
    between, so the event functions are continuous in time and can be interpolated.
    """

    n_theta: int
    low: tuple[float, ...]
    high: tuple[float, ...]

    def lookup(self, theta_rad: float) -> tuple[float, float]:
        """(lowest, highest) body-point height above the reference point, mm.

        Examples
        --------
        >>> from trackkit.config import load_robot
        >>> ext = extent_table(load_robot().hull.side)
        >>> lo, hi = ext.lookup(0.0)
        >>> round(hi - lo, 1)                      # level: the side view's 50 mm height
        50.0
        """
        t = (theta_rad / (2.0 * math.pi)) % 1.0 * self.n_theta
        i = int(t)
        f = t - i
        i0 = i % self.n_theta
        i1 = (i + 1) % self.n_theta
        return (
            self.low[i0] + (self.low[i1] - self.low[i0]) * f,
            self.high[i0] + (self.high[i1] - self.high[i0]) * f,
        )


@lru_cache(maxsize=8)
def extent_table(view: HullView, *, n_theta: int = 720, n_outline: int = 60) -> ExtentTable:
    """Precompute :class:`ExtentTable` of one hull view (cached per view)."""
    poly = hull_outline_mm(view, n_outline)
    thetas = 2 * math.pi * np.arange(n_theta) / n_theta
    heights = poly[:, 0][None, :] * np.sin(thetas)[:, None] + poly[:, 1][None, :] * np.cos(thetas)[:, None]
    return ExtentTable(n_theta, tuple(heights.min(axis=1).tolist()), tuple(heights.max(axis=1).tolist()))
