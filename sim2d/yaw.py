"""The yaw degree of freedom: sway and yaw of the body, the rudder, the thrusters' torque imbalance.

One model for both planes: the vertical-plane run (:mod:`sim2d.world`, yaw as an
extra degree of freedom about the body's own z axis, stepped by the runner) and
the horizontal-plane run (:mod:`sim2d.plane`, where it is the lateral half of
the x–y dynamics). Body frame: x forward, y left, yaw ``ψ`` and rate ``r``
counter-clockwise seen from the body's top; ``v`` the sway velocity of the CoM;
``u`` the forward speed (given by the plane that owns the surge).

Equations (the pitch plane's of :mod:`sim2d.world` with ``w → v``, ``q → r``;
the side-view outline is now the lateral area)::

    (m + φY) v̇ = F_y − (m + φX) u r
    (I_z + φN_r) ṙ = N − φ(Y − X) u v          (Munk moment)

* **Inertia**: ``I_z`` of the top-view outline with uniform density about the
  CoM; added sway mass ``Y`` and yaw inertia ``N_r`` of the equivalent ellipsoid
  (Lamb; semi-axes length/2, width/2 across the motion, height/2), as
  :func:`sim2d.fluid.ellipsoid_added_mass` does for pitch. This thin, tall body
  has a large ``Y`` (its side view is the area that moves).
* **Hull forces**: strip cross-flow drag ``½ ρ C_Dc h(x) |v + r x| (v + r x)``
  on the side-view heights ``h(x)`` (``hydro.crossflow_cd``); the slender-body
  normal force at the Kamm cut ``−U m′_b (v + r x_b)`` with ``m′_b = ρπ(h_b/2)²``
  (``hydro.base_lift``); linear yaw damping ``yaw.damping_linear_nm_s``.
* **Rudder** (flat plate, hinged at ``thrusters.x_mm``, :func:`rudder_normal_coefficient`):
  normal force ``q A_r C_n(α)`` with ``α = δ + atan2(v_r, u)`` the angle of
  the local flow (``v_r`` the lateral velocity at the rudder), at ``x_cp(α)``
  behind the hinge. Its yaw moment about the CoM, in the paper's form
  ``C_N = M/(q A_f L)`` (Fig. 4E, ``L`` the length with the rudder), is
  :func:`rudder_cn_table`, unless the config tabulates ``rudder.cn_yaw``. The
  deflection is not commanded directly: the gearmotor's torque
  ``pwm · rudder.gearmotor_torque_mNm`` balances the flow's hinge moment
  ``q A_r c C_n(α) x_cp(α)``, and ``δ`` follows that balance with
  ``rudder.response_time_s``, within ±``max_deflection_deg``. With no PWM the
  flow realigns it (``α = 0``, the paper's passive realignment).
* **Thrusters' torque imbalance**: the paper's model, a lateral force
  ``(Q_bot − Q_top) / (z_CoM − z_bot)`` at the lower propeller behind the CoM
  (``yaw.reaction_yaw_sign`` for the handedness, ``yaw.reaction_scale``).

Water forces scale with the wetted fraction ``φ`` (the rudder's with ``φ_r``,
its own immersion), air ones are neglected (no rudder authority in flight).
The update is semi-implicit (damping linearised about the current state), as in
the pitch plane.
"""

from __future__ import annotations

import math
from bisect import bisect_right
from dataclasses import dataclass

import numpy as np

from sim2d.fluid import ellipsoid_added_mass
from trackkit.config import Robot
from trackkit.geometry import half_width_mm, hull_outline_mm, nose_from_ref_mm

_N_STRIPS = 6


def rudder_normal_coefficient(alpha_rad: float, aspect_ratio: float, crossflow_cd: float) -> float:
    """Normal-force coefficient of a low-aspect-ratio flat plate at ``alpha_rad``.

    Slender-wing lift (R. T. Jones, NACA TR 835) plus cross-flow drag (Hoerner,
    Fluid-Dynamic Lift, ch. 17): ``C_n = (π AR/2) sin α cos α + C_Dc sin α |sin α|``.
    Odd in ``α``; on the plate area.

    Examples
    --------
    >>> round(rudder_normal_coefficient(math.radians(10.0), 0.44, 1.17), 3)
    0.153
    >>> rudder_normal_coefficient(0.0, 0.44, 1.17)
    0.0
    """
    s, c = math.sin(alpha_rad), math.cos(alpha_rad)
    return 0.5 * math.pi * aspect_ratio * s * c + crossflow_cd * s * abs(s)


def _cp_fraction(alpha_rad: float) -> float:
    """Centre of pressure behind the hinge, fraction of the chord: 0.25 at small α to 0.5 broadside."""
    return 0.25 + 0.25 * abs(math.sin(alpha_rad))


@dataclass(frozen=True)
class YawCoefficients:
    """Per-robot constants of the yaw model (SI; x relative to the CoM, negative aft)."""

    mass_kg: float
    added_surge_kg: float
    added_sway_kg: float
    inertia_kg_m2: float
    added_yaw_kg_m2: float
    strip_x_m: tuple[float, ...]
    strip_k: tuple[float, ...]  # ½ ρ C_Dc h dx per strip (N s²/m²)
    base_added_kg_m: float
    base_x_m: float
    damp_linear_nm_s: float
    rho_kg_m3: float
    rudder_area_m2: float
    rudder_chord_m: float
    rudder_aspect: float
    rudder_cdc: float
    hinge_x_m: float
    rudder_max_rad: float
    gear_torque_nm: float
    rudder_tau_s: float
    reaction_gain: float  # yaw moment per N m of (Q_bot - Q_top)
    prop_x_m: float
    frontal_area_m2: float
    overall_length_m: float
    cn_table: tuple[tuple[float, ...], tuple[float, ...]] | None  # config's C_N(δ) (deg, C_N) or None


def top_inertia_kg_m2(robot: Robot) -> float:
    """Yaw moment of inertia about the CoM: the mass spread uniformly over the top-view outline.

    Examples
    --------
    >>> from trackkit.config import load_robot
    >>> round(top_inertia_kg_m2(load_robot()) * 1e6, 2)
    10.74
    """
    poly = hull_outline_mm(robot.hull.top, 200)
    x, y = poly[:, 0], poly[:, 1]
    xn, yn = np.roll(x, -1), np.roll(y, -1)
    cross = x * yn - xn * y
    area = cross.sum() / 2
    polar = (((x * x + x * xn + xn * xn) + (y * y + y * yn + yn * yn)) * cross).sum() / 12 / area
    dx = robot.body.com_from_ref_mm[0]
    return float(robot.body.mass_g / 1000.0 * (polar + dx * dx) * 1e-6)


def yaw_coefficients(robot: Robot) -> YawCoefficients:
    """Build the yaw constants of ``robot`` (see the module docstring).

    Examples
    --------
    >>> from trackkit.config import load_robot
    >>> yc = yaw_coefficients(load_robot())
    >>> round(yc.added_sway_kg / yc.mass_kg, 2), round(yc.reaction_gain, 2)
    (2.22, 3.15)
    """
    hydro = robot.hydro
    rho = hydro.rho_water_kg_m3
    mass = robot.body.mass_g / 1000.0
    a = robot.hull.side.length_mm / 2 * 1e-3
    b = robot.hull.top.max_width_mm / 2 * 1e-3  # across the sway motion
    c = robot.hull.side.max_width_mm / 2 * 1e-3
    k_x, k_y, k_yaw = ellipsoid_added_mass(a, b, c)
    scale = hydro.added_mass_scale
    cx = robot.body.com_from_ref_mm[0]
    view = robot.hull.side
    nose = nose_from_ref_mm(view)
    edges = np.linspace(0.0, view.length_mm, _N_STRIPS + 1)
    mid = 0.5 * (edges[1:] + edges[:-1])
    height_m = 2 * half_width_mm(view, mid) * 1e-3
    dx_m = view.length_mm / _N_STRIPS * 1e-3
    strip_x = (nose - mid - cx) * 1e-3
    strip_k = 0.5 * rho * hydro.crossflow_cd * height_m * dx_m * hydro.drag_scale
    h_base = 2 * float(half_width_mm(view, np.array([view.length_mm]))[0]) * 1e-3
    base_added = rho * math.pi * (h_base / 2) ** 2 if hydro.base_lift else 0.0
    base_x = (nose - view.length_mm - cx) * 1e-3
    rud = robot.rudder
    t = robot.thrusters
    lever_x = (cx - t.x_mm) * 1e-3
    lever_z = (robot.body.com_from_ref_mm[1] - t.z_bottom_mm) * 1e-3
    cn = None
    if rud.cn_yaw is not None and rud.cn_deflection_deg is not None:
        cn = (tuple(rud.cn_deflection_deg), tuple(rud.cn_yaw))
    return YawCoefficients(
        mass_kg=mass,
        added_surge_kg=k_x * mass * scale,
        added_sway_kg=k_y * mass * scale,
        inertia_kg_m2=top_inertia_kg_m2(robot),
        added_yaw_kg_m2=k_yaw * mass * (a * a + b * b) / 5.0 * scale,
        strip_x_m=tuple(float(v) for v in strip_x),
        strip_k=tuple(float(v) for v in strip_k),
        base_added_kg_m=base_added,
        base_x_m=base_x,
        damp_linear_nm_s=robot.yaw.damping_linear_nm_s,
        rho_kg_m3=rho,
        rudder_area_m2=rud.length_mm * rud.height_mm * 1e-6,
        rudder_chord_m=rud.length_mm * 1e-3,
        rudder_aspect=rud.height_mm / rud.length_mm,
        rudder_cdc=rud.crossflow_cd,
        hinge_x_m=(t.x_mm - cx) * 1e-3,
        rudder_max_rad=math.radians(rud.max_deflection_deg),
        gear_torque_nm=rud.gearmotor_torque_mNm * 1e-3,
        rudder_tau_s=rud.response_time_s,
        reaction_gain=robot.yaw.reaction_yaw_sign * robot.yaw.reaction_scale * lever_x / lever_z,
        prop_x_m=lever_x,
        frontal_area_m2=hydro.frontal_area_mm2 * 1e-6,
        overall_length_m=(robot.body.length_mm + rud.length_mm) * 1e-3,
        cn_table=cn,
    )


def rudder_moment_nm(
    yc: YawCoefficients, alpha_rad: float, delta_rad: float, q_pa: float
) -> tuple[float, float]:
    """Lateral force (N, +y) and yaw moment about the CoM (N m) of the rudder at flow angle ``alpha_rad``."""
    if yc.cn_table is not None:  # the config's C_N(δ) at the flow angle, the force from the moment
        deg = math.degrees(alpha_rad)
        cn = math.copysign(float(np.interp(abs(deg), yc.cn_table[0], yc.cn_table[1])), deg)
        moment = cn * q_pa * yc.frontal_area_m2 * yc.overall_length_m
        arm = -yc.hinge_x_m * math.cos(delta_rad) + _cp_fraction(alpha_rad) * yc.rudder_chord_m
        return -moment / arm, moment
    normal = q_pa * yc.rudder_area_m2 * rudder_normal_coefficient(alpha_rad, yc.rudder_aspect, yc.rudder_cdc)
    cp = _cp_fraction(alpha_rad) * yc.rudder_chord_m
    # force on the plate along its normal (-sin δ, -cos δ); applied at hinge + cp (-cos δ, sin δ)
    return -normal * math.cos(delta_rad), normal * (-yc.hinge_x_m * math.cos(delta_rad) + cp)


def rudder_cn_table(robot: Robot, deflections_deg=range(0, 61, 10)) -> list[tuple[float, float]]:
    """The rudder's yaw-moment coefficient ``C_N = M/(q A_f L)`` in straight flow, per deflection.

    ``A_f`` the frontal area (5.69 cm²), ``L`` the body length with the rudder
    (paper Fig. 4E's definition). The config's ``rudder.cn_yaw`` if given, else
    the flat-plate estimate.

    Examples
    --------
    >>> from trackkit.config import load_robot
    >>> [round(cn, 3) for _, cn in rudder_cn_table(load_robot(), (0, 30, 60))]
    [0.0, 0.116, 0.173]
    """
    yc = yaw_coefficients(robot)
    q = 1.0
    return [
        (float(d), rudder_moment_nm(yc, math.radians(d), math.radians(d), q)[1]
         / (q * yc.frontal_area_m2 * yc.overall_length_m))
        for d in deflections_deg
    ]  # fmt: skip


class YawDof:
    """Sway, yaw and rudder state, stepped with the forward speed of the plane that owns the surge.

    Parameters
    ----------
    robot : Robot
    yaw_deg, yaw_rate_deg_s : float
        Initial yaw angle and rate.

    Examples
    --------
    A deflected rudder in a 0.5 m/s stream yaws the body toward the deflection (positive PWM,
    counter-clockwise):

    >>> from trackkit.config import load_robot
    >>> dof = YawDof(load_robot())
    >>> dof.rudder_pwm_pct = 50.0
    >>> for _ in range(250):
    ...     dof.step(0.002, 0.5, 1.0, 1.0, 0.0, 0.0)
    >>> dof.delta_rad > 0, dof.r_rad_s > 0
    (True, True)
    """

    def __init__(self, robot: Robot, *, yaw_deg: float = 0.0, yaw_rate_deg_s: float = 0.0):
        self.c = yaw_coefficients(robot)
        self.psi_rad = math.radians(yaw_deg)
        self.r_rad_s = math.radians(yaw_rate_deg_s)
        self.v_m_s = 0.0
        self.delta_rad = 0.0
        self.rudder_pwm_pct = 0.0
        self.moment_reaction_nm = 0.0
        self.moment_rudder_nm = 0.0
        alphas = np.radians(np.linspace(0.0, 89.0, 90))
        c = self.c
        hinge = [
            rudder_normal_coefficient(a, c.rudder_aspect, c.rudder_cdc) * _cp_fraction(a) for a in alphas
        ]
        per_q = np.array(hinge) * c.rudder_area_m2 * c.rudder_chord_m  # hinge moment per pascal
        self._hinge_table = (per_q.tolist(), alphas.tolist())
        self._lag_dt = -1.0
        self._lag = 0.0
        self._strips = list(zip(c.strip_x_m, c.strip_k, strict=True))

    def _rudder_balance(self, q_pa: float, beta_r: float) -> float:
        """Deflection where the gearmotor's torque meets the flow's hinge moment."""
        c = self.c
        pwm = self.rudder_pwm_pct
        if pwm == 0.0:
            target = -beta_r  # the flow realigns the free rudder
        else:
            torque = abs(pwm) / 100.0 * c.gear_torque_nm
            per_q, alphas = self._hinge_table
            if q_pa * per_q[-1] <= torque:
                target = math.copysign(c.rudder_max_rad, pwm)
            else:  # invert the monotonic hinge-moment table
                x = torque / q_pa
                i = bisect_right(per_q, x)
                f = (x - per_q[i - 1]) / (per_q[i] - per_q[i - 1])
                alpha = alphas[i - 1] + f * (alphas[i] - alphas[i - 1])
                target = math.copysign(alpha, pwm) - beta_r
        m = c.rudder_max_rad
        return m if target > m else (-m if target < -m else target)

    def step(
        self,
        dt_s: float,
        u_m_s: float,
        phi: float,
        phi_rudder: float,
        q_top_nm: float,
        q_bot_nm: float,
        fy_ext_n: float = 0.0,
        moment_ext_nm: float = 0.0,
    ) -> None:
        """Advance ``dt_s`` at forward speed ``u_m_s``, wetted fractions of the hull and the rudder,
        the two thrusters' shaft torques (N m) and any other lateral force and yaw moment (the tether)."""
        c = self.c
        u, v, r = u_m_s, self.v_m_s, self.r_rad_s
        if phi <= 0.0 and phi_rudder <= 0.0 and q_top_nm == q_bot_nm and not (fy_ext_n or moment_ext_nm):
            self.moment_rudder_nm = self.moment_reaction_nm = 0.0
            self.psi_rad += r * dt_s
            return
        fy = fy_ext_n
        moment = moment_ext_nm
        damp = 0.0
        kv = 0.0
        if phi > 0.0:
            # strip cross-flow drag (linearised: -k |v_s| (v + r x)); sums of k|v_s|, k|v_s| x, k|v_s| x²
            s0 = s1 = s2 = 0.0
            for x, k in self._strips:
                vs = v + r * x
                lin = k * (vs if vs >= 0.0 else -vs)
                s0 += lin
                s1 += lin * x
                s2 += lin * x * x
            kv += phi * s0
            fy -= phi * s1 * r
            moment -= phi * s1 * v
            damp += phi * s2
            if c.base_added_kg_m > 0.0 and u > 0.0:
                kb = phi * u * c.base_added_kg_m
                kv += kb
                fy -= kb * r * c.base_x_m
                moment -= kb * c.base_x_m * v
                damp += kb * c.base_x_m * c.base_x_m
            damp += phi * c.damp_linear_nm_s
            moment -= phi * (c.added_sway_kg - c.added_surge_kg) * u * v
        # rudder: flow angle at its centre of pressure, hinge balance, lag
        xr = c.hinge_x_m - 0.3 * c.rudder_chord_m
        vr = v + r * xr
        beta = math.atan2(vr, u) if (u > 1e-3 or abs(vr) > 1e-3) else 0.0
        q_pa = 0.5 * c.rho_kg_m3 * (u * u + vr * vr) * phi_rudder
        target = self._rudder_balance(q_pa, beta)
        if dt_s != self._lag_dt:
            self._lag_dt, self._lag = dt_s, 1.0 - math.exp(-dt_s / c.rudder_tau_s)
        self.delta_rad += (target - self.delta_rad) * self._lag
        self.moment_rudder_nm = 0.0
        if q_pa > 0.0:
            f_r, m_r = rudder_moment_nm(c, self.delta_rad + beta, self.delta_rad, q_pa)
            fy += f_r
            moment += m_r
            self.moment_rudder_nm = m_r
        # the thrusters' torque imbalance as a lateral force at the lower propeller
        m_q = c.reaction_gain * (q_bot_nm - q_top_nm)
        self.moment_reaction_nm = m_q
        moment += m_q
        fy -= m_q / c.prop_x_m
        my = c.mass_kg + phi * c.added_sway_kg
        mx = c.mass_kg + phi * c.added_surge_kg
        iz = c.inertia_kg_m2 + phi * c.added_yaw_kg_m2
        self.v_m_s = (v + dt_s * (fy - mx * u * r) / my) / (1.0 + dt_s * kv / my)
        self.r_rad_s = (r + dt_s * moment / iz) / (1.0 + dt_s * damp / iz)
        self.psi_rad += self.r_rad_s * dt_s


def shaft_torques_nm(thrust, u_m_s: float, duty_top: float, duty_bot: float, t_top_n: float, t_bot_n: float):
    """Shaft torques of the two thrusters from their delivered thrust (same Q/T as the model's).

    A thrust source without ``torque_nm`` (e.g. :class:`sim2d.thrusters.ConstantThrust`) gives (0, 0).
    """
    if not hasattr(thrust, "torque_nm"):
        return 0.0, 0.0
    out = []
    for d, t_n in ((duty_top, t_top_n), (duty_bot, t_bot_n)):
        if d <= 0.0 or t_n <= 0.0:
            out.append(0.0)
            continue
        full = thrust.thrust_n(u_m_s, d)
        out.append(thrust.torque_nm(u_m_s, d) * (t_n / full) if full > 0 else 0.0)  # the model's Q/T
    return out[0], out[1]


class YawHook:
    """The yaw degree of freedom attached to a vertical-plane :class:`sim2d.world.World` (free mount).

    The runner calls :meth:`step` after every physics step (it returns the yaw rate for the
    IMU's gz), sets :attr:`dof` ``.rudder_pwm_pct`` from the firmware, :meth:`record` at every
    loop sample and adds :meth:`columns` to the track.
    """

    def __init__(self, world, robot: Robot, *, yaw_deg: float = 0.0, yaw_rate_deg_s: float = 0.0):
        self.world = world
        self.dof = YawDof(robot, yaw_deg=yaw_deg, yaw_rate_deg_s=yaw_rate_deg_s)
        r = robot.rudder
        self._rud_x_mm = robot.thrusters.x_mm - r.length_mm / 2
        self._rud_l_mm, self._rud_h_mm = r.length_mm, r.height_mm
        self._cols: dict[str, list[float]] = {k: [] for k in self.COLUMNS}
        self._ratio_key: tuple[float, float] | None = None
        self._ratio = (0.0, 0.0)
        self._ratio_u = 0.0

    COLUMNS = ("yaw_deg", "yaw_rate_deg_s", "rudder_deg", "rudder_pct")

    @classmethod
    def for_world(cls, world, robot: Robot, initial) -> YawHook | None:
        """A hook for a free-mount world (None on the pivot and the bench: yaw is held there)."""
        if world.mount != "free":
            return None
        return cls(world, robot, yaw_deg=initial.yaw_deg, yaw_rate_deg_s=initial.yaw_rate_deg_s)

    def step(self, dt_s: float) -> float:
        """Advance the yaw state over the physics step just taken by the world; returns ``r`` (rad/s)."""
        w = self.world
        theta, z_m = w.post[0], w.post[1]  # the world's post-step state (no engine calls)
        c, s = math.cos(theta), math.sin(theta)
        u = w.u_post  # forward speed after the step (c vx + s vz at this angle)
        z_mm = z_m * 1000.0 + self._rud_x_mm * s
        if z_mm < -60.0:  # well under water: the whole rudder is wet
            phi_r = 1.0
        else:
            span = max(self._rud_h_mm * abs(c) + self._rud_l_mm * abs(s), 2.0)
            phi_r = 0.5 - z_mm / span
            phi_r = 0.0 if phi_r < 0.0 else (1.0 if phi_r > 1.0 else phi_r)
        t_top, t_bot = w.thrust_top_n, w.thrust_bot_n
        if t_top > 0.0 or t_bot > 0.0:
            # torque per thrust of each rotor, once per duty command (a loop tick) at the current speed
            key = (w.duty_top, w.duty_bot)
            if key != self._ratio_key or abs(u - self._ratio_u) > 0.05:
                self._ratio_key, self._ratio_u = key, u
                self._ratio = w.torque_per_thrust()
            q_top, q_bot = self._ratio[0] * t_top, self._ratio[1] * t_bot
        else:
            q_top = q_bot = 0.0
        self.dof.step(dt_s, u, w.submerged, phi_r, q_top, q_bot)
        return self.dof.r_rad_s

    def record(self) -> None:
        d = self.dof
        for key, value in zip(
            self.COLUMNS,
            (math.degrees(d.psi_rad), math.degrees(d.r_rad_s), math.degrees(d.delta_rad), d.rudder_pwm_pct),
            strict=True,
        ):
            self._cols[key].append(value)

    def columns(self) -> dict[str, list[float]]:
        """The recorded track columns (one value per loop sample)."""
        return self._cols
