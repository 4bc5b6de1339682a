"""The power tether pulled from the tail: skin friction, cross-flow and the airborne part's weight.

The paper's robot is powered over a 1 m, 30 AWG twisted pair, and every run it
reports was tethered. The model (parameters in ``[tether]`` of the robot TOML):

* the tether leaves the tail at a lab-frame angle ``a`` (direction from the tail
  toward its far end), starting straight behind the body. Its normal drag per
  length is ~20× its tangential (``C_n d`` against ``C_t P``), so its far part
  moves along itself; the segment of **bend length** ``ℓ`` next to the tail is
  what the tail sweeps sideways. Default (``bend_length_m`` unset): the whole
  wetted length, a straight line turning about its far end (a stiff limit). A
  limp pair bends within the radius at which the skin-friction tension balances
  a cross-flow load, ``ℓ = C_t P L_w / (C_n d)`` = 5.2 cm (``bend_length_m =
  0.052``): that limit makes the whole wetted length slide at the tail's speed
  as soon as the segment has turned, also during a pitch-up's tail swing, which
  over-counts the friction of a far cable that a 0.3 s transient cannot set
  moving (the pitch-up to 90° then takes 1.0 s instead of 0.6 s); a cable model
  with inertia would sit between the two;
* **tangential skin friction** on the whole wetted surface, the tension at the
  tail: ``F_t = −½ ρ C_t (P L_w) |v_t| v_t`` (``P`` the pair's wetted perimeter);
* **normal cross-flow** on the near segment: when the tail moves across the line
  at ``v_n`` the segment turns about its far end, ``ȧ = −v_n / ℓ`` (element at
  fraction ``σ`` moving at ``σ v_n``), and the moment balance about that end
  leaves ``F_n = −½ ρ C_n d ℓ |v_n| v_n / 4`` at the tail;
* the part above the water (tail higher than the surface) hangs from the tail:
  ``w_air · z_tail`` downward, the wetted length ``L_w = L − z_tail``; the in-water
  weight ``w_water`` per metre acts at the tail too (0 by default: the robot's
  reported neutral trim includes its tether).

Swimming straight the line trails behind and only the skin friction acts
(≈ ``C_t P L = 63 mm²`` of ``Cd·A``, a third of the robot's total); turning or
pitching up sweeps the line and adds the cross-flow term. Either limit cuts the
simulated leap apex from 2.6 BL (no tether) to 1.65-1.72 BL: the wetted pair is
pulled through the water during the whole flight. Not modelled: the tether's inertia and added
mass, its catenary, the slack and the part in air above the water near the
supply, and any pull from the supply end.
"""

from __future__ import annotations

import math

from trackkit.config import Robot

G_M_S2 = 9.80665


class TetherDrag:
    """Force of the tether on the tail, one call per physics step.

    Parameters
    ----------
    robot : Robot
        ``robot.tether`` holds the sizes and coefficients.
    pitch_rad : float
        Initial body pitch: the line starts straight behind the body.

    Examples
    --------
    Swimming forward at 1 m/s with the line trailing behind, only the skin friction acts:

    >>> from trackkit.config import load_robot
    >>> t = TetherDrag(load_robot(), 0.0)
    >>> fx, fz = t.force(-0.1, 1.0, 0.0, 0.002)
    >>> round(fx * 1000, 1), round(fz * 1000, 3)
    (-31.3, 0.0)
    """

    def __init__(self, robot: Robot, pitch_rad: float):
        tether = robot.tether
        rho = robot.hydro.rho_water_kg_m3
        scale = robot.hydro.drag_scale  # the fit's drag scale covers the tether's drag too
        self.length_m = tether.length_m
        self.k_tangential = 0.5 * rho * tether.cf_tangential * tether.wetted_perimeter_mm * 1e-3 * scale
        self.k_normal = 0.5 * rho * tether.cd_normal * tether.diameter_mm * 1e-3 / 4.0 * scale
        self.bend_m = tether.bend_length_m  # None: the whole wetted length
        self.w_air_n_m = tether.weight_air_g_per_m * 1e-3 * G_M_S2
        self.w_water_n_m = tether.weight_water_g_per_m * 1e-3 * G_M_S2
        self.angle_rad = pitch_rad + math.pi

    def force(self, z_tail_m: float, vx_m_s: float, vz_m_s: float, dt_s: float) -> tuple[float, float]:
        """Lab-frame force (N) on the tail at height ``z_tail_m`` moving at ``(vx, vz)``; turns the line."""
        length = self.length_m
        air = z_tail_m if z_tail_m > 0.0 else 0.0
        if air > length:
            air = length
        wet = length - air
        c, s = math.cos(self.angle_rad), math.sin(self.angle_rad)
        vt = vx_m_s * c + vz_m_s * s
        vn = -vx_m_s * s + vz_m_s * c
        bend = wet if self.bend_m is None or self.bend_m > wet else self.bend_m
        ft = -self.k_tangential * wet * abs(vt) * vt
        fn = -self.k_normal * bend * abs(vn) * vn
        fx = ft * c - fn * s
        fz = ft * s + fn * c - self.w_air_n_m * air - self.w_water_n_m * wet
        if bend > 1e-4:
            step = vn * dt_s / bend
            # the segment cannot turn past the motion it follows (stiff for dt v_n > bend)
            self.angle_rad -= step if -0.5 < step < 0.5 else (0.5 if step > 0 else -0.5)
        return fx, fz
