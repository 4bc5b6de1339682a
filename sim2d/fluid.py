"""Fluid-force coefficients of the simulated body: drag table, added mass, pitch damping.

Everything here is computed once per robot (:func:`fluid_coefficients`); the
physics step only does table lookups and products.

* **Drag** ``D = ½ ρ Cd(α) A_f |v|² · drag_scale`` against the velocity of the
  reference point, with ``A_f`` the paper's frontal area (5.69 cm²) and ``Cd``
  interpolated in ``|α|`` from ``hydro.cd_aoa_deg``/``hydro.cd`` (the CFD values,
  0.18 at 0° and 0.2–0.35 over ±30°). **Beyond the table** (documented
  extrapolation) ``Cd`` blends in ``sin²α`` toward the broadside value
  ``crossflow_cd · A_top / A_f`` at 90° (the body moving along its own height
  presents its top-view area to the flow); for motion tail-first (``|α| > 90°``)
  the table is mirrored (``α → 180° − α``). Drag acts on the wetted fraction in
  water and on the rest in air (``ρ_air``).
* **Added mass** in surge and heave (fractions ``k`` of the displaced mass) and
  added pitch inertia: given in the config or, by default, those of the
  equivalent ellipsoid with the body's semi-axes (length/2, height/2, width/2)
  from Lamb's integrals, applied to the actual displaced mass.
* **Pitch damping** ``M = −(c₁ q + c₂ q|q|)``: ``c₁`` from the config, ``c₂``
  from strip theory, ``½ ρ crossflow_cd ∫ w_top(x) |x − x_com|³ dx``.
* **Base lift** (``hydro.base_lift``, slender-body theory): the flow leaves the
  Kamm cut with the cross-flow momentum of the base section, a normal force
  ``F = −U m′_b (w + q x_b)`` at the base, ``U`` the forward speed (≥ 0),
  ``m′_b = ρ π (b/2)²`` the heave added mass per unit length of the base section
  (``b`` its width in the top view) and ``x_b`` the base station from the CoM.
  It damps pitch in proportion to speed and gives the weathercock moment that
  opposes the Munk moment.
* **Drag build-up** (``[hydro.appendages]``): the rudder, hubs, guards and gaps,
  each with its own ``Cd`` on its own area and a source, add their ``Cd·A`` to the
  hull's at every angle of attack (:func:`drag_buildup`); the tether is separate
  (:mod:`sim2d.tether`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TypedDict

import numpy as np
from scipy.integrate import quad

from trackkit.config import Robot
from trackkit.geometry import half_width_mm, hull_outline_mm, nose_from_ref_mm, polygon_area_centroid


def ellipsoid_added_mass(a: float, b: float, c: float) -> tuple[float, float, float]:
    """Lamb's added-mass coefficients of an ellipsoid with semi-axes ``a`` (x), ``b`` (z), ``c`` (y).

    Returns
    -------
    k_x, k_z : float
        Added mass for translation along x and along z, as fractions of the displaced mass.
    k_pitch : float
        Added moment of inertia for rotation about y (in the x–z plane), as a
        fraction of the displaced fluid's own moment ``M (a² + b²) / 5``.

    Examples
    --------
    Lamb's table for a prolate spheroid of axis ratio 2: 0.210, 0.704, 0.240.

    >>> [round(float(k), 2) for k in ellipsoid_added_mass(2.0, 1.0, 1.0)]
    [0.21, 0.7, 0.24]
    """

    def delta(lam: float) -> float:
        return math.sqrt((a * a + lam) * (b * b + lam) * (c * c + lam))

    alpha0 = a * b * c * quad(lambda lam: 1.0 / ((a * a + lam) * delta(lam)), 0, math.inf)[0]
    beta0 = a * b * c * quad(lambda lam: 1.0 / ((b * b + lam) * delta(lam)), 0, math.inf)[0]
    k_x = alpha0 / (2.0 - alpha0)
    k_z = beta0 / (2.0 - beta0)
    d2 = a * a - b * b
    if abs(d2) < 1e-12 * (a * a + b * b):
        return k_x, k_z, 0.0
    k_pitch = d2 * d2 * (beta0 - alpha0) / ((2 * d2 + (a * a + b * b) * (alpha0 - beta0)) * (a * a + b * b))
    return k_x, k_z, k_pitch


class DragRow(TypedDict):
    """One row of :func:`drag_buildup` (areas in mm², ``share`` of the total ``CdA``)."""

    item: str
    area_mm2: float
    cd: float
    cda_mm2: float
    source: str
    share: float


def drag_buildup(robot: Robot) -> list[DragRow]:
    """The drag build-up at zero angle of attack: one row per item, ``CdA`` in mm².

    Rows: the CFD hull, each ``[hydro.appendages]`` item, the tether's tangential
    skin friction when enabled (its wetted surface times ``cf_tangential``), and the
    total; each with ``area_mm2``, ``cd``, ``cda_mm2``, ``share`` (of the total) and
    ``source``.

    Examples
    --------
    >>> from trackkit.config import load_robot
    >>> rows = drag_buildup(load_robot())
    >>> rows[0]["item"], round(rows[0]["cda_mm2"], 1), rows[-1]["item"]
    ('hull', 102.4, 'total')
    """
    hydro = robot.hydro
    # (item, area_mm2, cd, source)
    items: list[tuple[str, float, float, str]] = [
        ("hull", hydro.frontal_area_mm2, hydro.cd[0], "paper: CFD, Fig. 4B (A_f = 5.69 cm^2)"),
    ]
    items += [(name, item.area_mm2, item.cd, item.source) for name, item in hydro.appendages.items()]
    tether = robot.tether
    if tether.enabled:
        wetted = tether.wetted_perimeter_mm * tether.length_m * 1000.0
        items.append(("tether (tangential, trailing straight)", wetted, tether.cf_tangential,
                      "paper: 1 m 30 AWG pair; textbook Ct (robot.toml [tether])"))  # fmt: skip
    total = sum(area * cd for _, area, cd, _ in items)
    rows: list[DragRow] = [
        {"item": name, "area_mm2": area, "cd": cd, "cda_mm2": area * cd, "source": source,
         "share": area * cd / total if total else 0.0}
        for name, area, cd, source in items
    ]  # fmt: skip
    rows.append({"item": "total", "area_mm2": hydro.frontal_area_mm2, "cd": total / hydro.frontal_area_mm2,
                 "cda_mm2": total, "share": 1.0, "source": "sum"})  # fmt: skip
    return rows


def appendage_cda_mm2(robot: Robot) -> float:
    """Sum of ``Cd·A`` over ``[hydro.appendages]`` (mm²)."""
    return float(sum(item.area_mm2 * item.cd for item in robot.hydro.appendages.values()))


def drag_coefficient(aoa_deg: float | np.ndarray, robot: Robot) -> np.ndarray:
    """Drag coefficient (on the frontal area) at angle of attack ``aoa_deg``.

    Examples
    --------
    >>> from trackkit.config import load_robot
    >>> r = load_robot()
    >>> [round(float(drag_coefficient(a, r)), 3) for a in (0, 30, -30, 90, 180)]
    [0.243, 0.413, 0.413, 1.698, 0.243]

    The hull alone (the paper's CFD values) without the appendages:

    >>> bare = load_robot(overrides={"hydro.appendages": {}})
    >>> [round(float(drag_coefficient(a, bare)), 3) for a in (0, 30, 90)]
    [0.18, 0.35, 1.635]
    """
    hydro = robot.hydro
    a = np.abs((np.asarray(aoa_deg, dtype=float) + 180.0) % 360.0 - 180.0)
    a = np.where(a > 90.0, 180.0 - a, a)
    table_end = hydro.cd_aoa_deg[-1]
    inside = np.interp(a, hydro.cd_aoa_deg, hydro.cd)
    top_area_mm2, _ = polygon_area_centroid(hull_outline_mm(robot.hull.top))
    cd90 = hydro.crossflow_cd * top_area_mm2 / hydro.frontal_area_mm2
    s_end = math.sin(math.radians(table_end)) ** 2
    blend = (np.sin(np.radians(a)) ** 2 - s_end) / (1.0 - s_end)
    beyond = hydro.cd[-1] + (cd90 - hydro.cd[-1]) * np.clip(blend, 0.0, 1.0)
    extra = appendage_cda_mm2(robot) / hydro.frontal_area_mm2
    return np.where(a <= table_end, inside, beyond) + extra


@dataclass(frozen=True)
class FluidCoefficients:
    """Per-robot constants of the fluid model (SI units).

    Attributes
    ----------
    cd_table : tuple of float
        ``Cd`` at 0, 1, ..., 180 deg of ``|α|`` (already mirrored past 90°).
    drag_water_n_s2_m2, drag_air_n_s2_m2 : float
        ``½ ρ A_f · drag_scale`` (multiply by ``Cd |v|²``).
    added_surge_kg, added_heave_kg, added_pitch_kg_m2 : float
        Added mass and inertia when fully submerged (times ``added_mass_scale``).
    damp_linear_nm_s, damp_quad_nm_s2 : float
        Pitch damping coefficients in water.
    base_added_kg_m, base_x_m : float
        Base-section added mass per unit length (0 with ``base_lift`` off) and the
        base station relative to the CoM (negative: aft).
    """

    cd_table: tuple[float, ...]
    drag_water_n_s2_m2: float
    drag_air_n_s2_m2: float
    added_surge_kg: float
    added_heave_kg: float
    added_pitch_kg_m2: float
    damp_linear_nm_s: float
    damp_quad_nm_s2: float
    base_added_kg_m: float
    base_x_m: float

    def cd(self, aoa_abs_deg: float) -> float:
        """Linear interpolation in the 1-degree table; ``aoa_abs_deg`` in [0, 180]."""
        i = int(aoa_abs_deg)
        if i >= 180:
            return self.cd_table[180]
        f = aoa_abs_deg - i
        return self.cd_table[i] + (self.cd_table[i + 1] - self.cd_table[i]) * f


def fluid_coefficients(robot: Robot) -> FluidCoefficients:
    """Build the fluid constants of ``robot`` (see the module docstring).

    Examples
    --------
    >>> from trackkit.config import load_robot
    >>> fc = fluid_coefficients(load_robot())
    >>> round(fc.cd(0.0), 3), round(fc.added_surge_kg * 1000, 1), round(fc.added_heave_kg * 1000, 1)
    (0.243, 5.0, 7.6)
    """
    hydro = robot.hydro
    rho = hydro.rho_water_kg_m3
    area_m2 = hydro.frontal_area_mm2 * 1e-6
    cd_table = tuple(float(v) for v in drag_coefficient(np.arange(181.0), robot))
    displaced_kg = robot.body.mass_g / 1000.0  # neutral buoyancy: displaced mass = mass
    a_m = robot.hull.side.length_mm / 2 * 1e-3
    b_m = robot.hull.side.max_width_mm / 2 * 1e-3
    c_m = robot.hull.top.max_width_mm / 2 * 1e-3
    k_x, k_z, k_p = ellipsoid_added_mass(a_m, b_m, c_m)
    k_x = hydro.added_mass_surge if hydro.added_mass_surge is not None else k_x
    k_z = hydro.added_mass_heave if hydro.added_mass_heave is not None else k_z
    if hydro.added_inertia_pitch_kg_m2 is not None:
        added_pitch = hydro.added_inertia_pitch_kg_m2
    else:
        added_pitch = k_p * displaced_kg * (a_m * a_m + b_m * b_m) / 5.0
    scale = hydro.added_mass_scale
    # strip theory for the quadratic pitch damping: strips of the top-view width
    view = robot.hull.top
    nose_mm = nose_from_ref_mm(robot.hull.side)
    s_mm = np.linspace(0.0, view.length_mm, 401)
    x_m = (nose_mm - s_mm - robot.body.com_from_ref_mm[0]) * 1e-3
    width_m = 2 * half_width_mm(view, s_mm) * 1e-3
    damp_quad = 0.5 * rho * hydro.crossflow_cd * float(np.trapezoid(width_m * np.abs(x_m) ** 3, -x_m))
    base_width_m = float(width_m[-1])
    base_added = rho * math.pi * (base_width_m / 2) ** 2 if hydro.base_lift else 0.0
    return FluidCoefficients(
        cd_table=cd_table,
        drag_water_n_s2_m2=0.5 * rho * area_m2 * hydro.drag_scale,
        drag_air_n_s2_m2=0.5 * hydro.rho_air_kg_m3 * area_m2 * hydro.drag_scale,
        added_surge_kg=k_x * displaced_kg * scale,
        added_heave_kg=k_z * displaced_kg * scale,
        added_pitch_kg_m2=added_pitch * scale,
        damp_linear_nm_s=hydro.pitch_damping_linear_nm_s,
        damp_quad_nm_s2=abs(damp_quad),
        base_added_kg_m=base_added,
        base_x_m=float(x_m[-1]),
    )
