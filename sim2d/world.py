"""The physics of one run: a Pymunk body in the vertical plane and every force on it.

Lab frame: Pymunk x is the lab x, Pymunk y the lab z (up, 0 at the still-water
surface); the body angle is the pitch (nose-up positive, counter-clockwise). The
body's origin is the **reference point** (outline centroid) and its centre of
gravity the CoM (``body.com_from_ref_mm``); SI units inside.

Forces (all evaluated **inside Pymunk's velocity update**, ``body.velocity_func``,
so the integration stays symplectic Euler: velocities from the forces at the
current positions, then positions from the new velocities):

* weight ``m g`` at the CoM; buoyancy ``m g · A_sub / A`` (the extruded outline
  is neutrally buoyant) at the submerged centroid of the outline clipped at the
  water line (:mod:`sim2d.hull`), shifted by the config's CoB offset from the
  outline centroid in proportion to the submerged fraction (the 3D body's CoB is
  not the 2D outline's centroid);
* drag on the wetted fraction in water and on the rest in air
  (:mod:`sim2d.fluid`), applied at the wetted/dry centroids against the velocity
  of that point (so a half-submerged body's rotation is damped by its wetted
  part); pitch damping;
* the slender-body normal force at the Kamm-cut base (speed-proportional pitch
  damping and weathercock moment, :mod:`sim2d.fluid`);
* thrust of the two thrusters along the body axis at their vertical offsets, at
  the local advance speed (optionally lagging the duty by the rotors' spin-up,
  :func:`rotor_time_constants_s`); near the surface it ramps down linearly with
  the shaft depth from ``hydro.ventilation_depth_ratio`` radii (ventilation) to
  zero with the shaft at the surface (ratio 0: times the immersed disc fraction);
* tap torque impulses (pivot mount).

**Added mass** ``X, Z`` (surge, heave) and ``M_q`` (pitch), scaled by the
submerged fraction ``φ``, are solved *with* the rigid-body update rather than
added as a lagged ``−X Δu/Δt`` force (which is unstable once the added mass
approaches the body mass): in the body frame (u forward, w up, q nose-up)

    (m + φX) u̇ = F_u + (m + φZ) q w
    (m + φZ) ẇ = F_w − (m + φX) q u
    (I + φM_q) q̇ = M − φ(Z − X) u w        (Munk moment, ``hydro.munk_moment``)

with drag and damping treated semi-implicitly (linearised about the current
speed: unconditionally stable), and the new body-frame velocity rotated to the
lab frame with the angle at the end of the step. Entering the water
(``φ`` rising) the newly entrained added mass takes its share of the body's
momentum, an inelastic impulse (von Kármán's slamming force ``−φ̇ X u``);
leaving it, the fluid keeps its momentum and nothing is returned to the body.

Note (pymunk 7): the custom ``velocity_func`` never calls
``Body.update_velocity``, so it must not rely on ``body.force``/``body.torque``
being reset; nothing in this module applies forces through them (asserted by
the tests).

Mounts: ``free``; ``pivot`` pins the CoM to the lab with a
:class:`pymunk.PivotJoint` (pitch only, as on the paper's tank rig); ``bench``
holds the body fixed.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import pymunk

from sim2d.fluid import fluid_coefficients
from sim2d.hull import effective_thickness_mm, pitch_inertia_kg_m2, submergence_table
from sim2d.tether import TetherDrag
from sim2d.thrusters import ThrustSource
from trackkit.config import Robot
from trackkit.constants import G_M_S2
from trackkit.errors import InputError

try:  # Chipmunk's C functions (pymunk's cffi binding), bypassing the Python properties
    from pymunk._chipmunk import lib as _CP  # type: ignore[import-not-found]
except ImportError:  # pragma: no cover - another binding layout: World uses the properties
    _CP = None

_DEG = 180.0 / math.pi
# state check per step: a non-finite or runaway state stops the run (InputError)
_RUNAWAY_M_S = 100.0
_RUNAWAY_RAD_S = math.radians(20000.0)
MOUNTS = ("free", "pivot", "bench")


@dataclass
class BodyState:
    """Lab-frame state of the reference point and derived quantities at one instant."""

    x_mm: float
    z_mm: float
    pitch_deg: float
    vx_m_s: float
    vz_m_s: float
    pitch_rate_deg_s: float
    com_x_mm: float
    com_z_mm: float
    submerged: float


def rotor_time_constants_s(robot: Robot, thrust: ThrustSource) -> list[float] | None:
    """Spin-up time constant of one thruster at duty 0, 1, ..., 100 %, or None (no lag).

    Linearising ``J ω̇ = Q_motor(ω, d) − Q_prop(ω)`` about the bollard operating
    point gives ``τ = J / (Q_stall/ω₀ + 2 Q/ω)`` (motor line slope plus the
    propeller's ``Q ∝ ω²``), with ``J = sim.rotor_inertia_kg_m2`` (rotor,
    propeller and entrained water). At duty 0 the 1 % value stands for the
    coast-down. None when ``J`` is 0 or the thrust source has no ``rpm`` and
    ``torque_nm`` (e.g. :class:`~sim2d.thrusters.ConstantThrust`).

    Examples
    --------
    >>> from trackkit.config import load_robot
    >>> from sim2d.thrusters import propeller_thrust
    >>> robot = load_robot(overrides={"sim.rotor_inertia_kg_m2": 3e-8})
    >>> taus = rotor_time_constants_s(robot, propeller_thrust(robot))
    >>> round(taus[12] * 1000), round(taus[100] * 1000)
    (23, 8)
    """
    inertia = robot.sim.rotor_inertia_kg_m2
    if inertia <= 0 or not (hasattr(thrust, "rpm") and hasattr(thrust, "torque_nm")):
        return None
    # slope of the motor line: the electrical model's Kt Ke / R, else the nominal line's
    slope = getattr(thrust, "motor_slope_nm_s", None)
    if slope is None:
        slope = robot.motor.stall_torque_mNm * 1e-3 / (robot.motor.no_load_rpm * 2 * math.pi / 60)
    taus = []
    for i in range(101):
        d = max(i, 1) / 100.0
        w = max(thrust.rpm(0.0, d) * 2 * math.pi / 60, 1e-6)
        taus.append(inertia / (slope + 2 * thrust.torque_nm(0.0, d) / w))
    return taus


class World:
    """One simulated body in a Pymunk space with the fluid, thrust and tap forces.

    Parameters
    ----------
    robot : Robot
    thrust : ThrustSource
        Thrust of one thruster vs advance speed and duty.
    mount : {"free", "pivot", "bench"}
    x_mm, z_mm, pitch_deg : float
        Initial pose of the reference point.
    speed_m_s : float
        Initial speed along the body axis (free mount).
    pitch_rate_deg_s : float
        Initial pitch rate.

    Examples
    --------
    A level body at rest well under water, motors off, stays put:

    >>> from trackkit.config import load_robot
    >>> from sim2d.thrusters import ConstantThrust
    >>> robot = load_robot()
    >>> w = World(robot, ConstantThrust(0.0), pitch_deg=22.38)
    >>> for _ in range(500):
    ...     _ = w.step(0.002)
    >>> s = w.state()
    >>> abs(s.z_mm + 100.0) < 0.1, abs(s.pitch_deg - 22.38) < 0.2
    (True, True)
    """

    def __init__(
        self,
        robot: Robot,
        thrust: ThrustSource,
        *,
        mount: str = "free",
        x_mm: float = 0.0,
        z_mm: float = -100.0,
        pitch_deg: float = 0.0,
        speed_m_s: float = 0.0,
        pitch_rate_deg_s: float = 0.0,
    ):
        if mount not in MOUNTS:
            raise InputError(f"mount: expected one of {list(MOUNTS)}, found {mount!r}")
        self.robot = robot
        self.mount = mount
        self.thrust = thrust
        self.fluid = fluid_coefficients(robot)
        self.table = submergence_table(robot.hull.side)
        self.thickness_mm = effective_thickness_mm(robot, robot.hydro.rho_water_kg_m3)
        self.mass_kg = robot.body.mass_g / 1000.0
        self.inertia_kg_m2 = pitch_inertia_kg_m2(robot)
        cx, cz = robot.body.com_from_ref_mm
        bx, bz = robot.body.cob_from_com_mm
        self._com_m = (cx * 1e-3, cz * 1e-3)
        # CoB offset from the outline centroid (what the 2D outline cannot know)
        self._cob_shift_mm = (cx + bx, cz + bz)
        t = robot.thrusters
        self._thr_top_m = ((t.x_mm - cx) * 1e-3, (t.z_top_mm - cz) * 1e-3)
        self._thr_bot_m = ((t.x_mm - cx) * 1e-3, (t.z_bottom_mm - cz) * 1e-3)
        self._thr_ref_mm = (t.x_mm, t.z_top_mm, t.z_bottom_mm)
        # tether attachment: the tail, between the two propeller shafts (lever from the CoM)
        self._tail_m = ((t.x_mm - cx) * 1e-3, ((t.z_top_mm + t.z_bottom_mm) / 2 - cz) * 1e-3)
        self.tether = TetherDrag(robot, math.radians(pitch_deg)) if robot.tether.enabled else None
        self.t_s = 0.0
        self._prop_d_mm = robot.propeller.diameter_mm
        self._lookup = self.table.lookup
        self._thrust_n = thrust.thrust_n
        # the two motors on one shared bus (sim2d.thrusters.ElectricThrusters), when the source has it
        self._pair = thrust.pair() if hasattr(thrust, "pair") else None
        # the shared bus behind the pair (a Bus.pair_n) and the drive table: the rotors' torques
        self._bus = getattr(self._pair, "__self__", None)
        self._va = (0.0, 0.0)
        self._acc = (0.0, 0.0)
        self._phi_prev = 0.0
        self._lag_top = self._lag_bot = 0.0
        self._lag_table: list[float] | None = None
        self._lag_dt = -1.0
        self._taus = rotor_time_constants_s(robot, thrust)
        self._error: Exception | None = None
        #: after each step: (pitch rad, reference-point z m, pitch rate rad/s, reference-point vz m/s, x m)
        self.post = (0.0, 0.0, 0.0, 0.0, 0.0)
        self.u_post = speed_m_s if mount == "free" else 0.0
        self._inv_area = 1.0 / self.table.area_mm2
        self._thrust_scale = robot.hydro.thrust_scale
        self._wake = 1.0 - robot.hydro.wake_fraction
        self._munk = robot.hydro.munk_moment
        self._vent_mm = robot.hydro.ventilation_depth_ratio * robot.propeller.diameter_mm / 2
        self.duty_top = 0.0
        self.duty_bot = 0.0
        self.tap_torque_nm = 0.0
        self.thrust_top_n = 0.0
        self.thrust_bot_n = 0.0
        self.submerged = 0.0

        self.space = pymunk.Space()
        self.space.gravity = (0.0, 0.0)  # gravity is one of our forces
        body = pymunk.Body(self.mass_kg, self.inertia_kg_m2)
        body.center_of_gravity = self._com_m
        body.angle = math.radians(pitch_deg)
        body.position = (x_mm * 1e-3, z_mm * 1e-3)
        c, s = math.cos(body.angle), math.sin(body.angle)
        if mount == "free":
            body.velocity = (speed_m_s * c, speed_m_s * s)
        body.angular_velocity = math.radians(pitch_rate_deg_s) if mount != "bench" else 0.0
        body.velocity_func = self._velocity_update
        self.body = body
        # the Chipmunk body behind the Pymunk one, for the velocity update's getters and setters (they
        # are most of its engine cost); None where this Pymunk does not expose it: the properties
        self._cp_body = getattr(body, "_body", None) if _CP is not None else None
        self.space.add(body)
        if mount in ("pivot", "bench"):
            anchor = body.local_to_world(self._com_m)
            joint = pymunk.PivotJoint(self.space.static_body, body, anchor)
            self.space.add(joint)
            if mount == "bench":
                self.space.add(pymunk.GearJoint(self.space.static_body, body, -body.angle, 1.0))
        self._update_submerged()
        self._phi_prev = self.submerged
        q0, v0 = body.angular_velocity, body.velocity
        vz_ref = v0.y + q0 * (s * self._com_m[1] - c * self._com_m[0])
        self.post = (body.angle, body.position.y, q0, vz_ref, body.position.x)

    # ------------------------------------------------------------------ forces
    def _update_submerged(self) -> tuple[float, float, float]:
        body = self.body
        z_ref_mm = body.position.y * 1000.0
        area, sx, sz = self.table.lookup(body.angle, -z_ref_mm)
        self.submerged = area / self.table.area_mm2
        return area, sx, sz

    def _velocity_update(self, body: pymunk.Body, gravity, damping: float, dt: float) -> None:
        # Pymunk calls this through cffi, which would swallow an exception: keep it for step()
        try:
            self._update_velocity(body, dt)
        except Exception as exc:  # re-raised by step()
            self._error = exc

    def _update_velocity(self, body: pymunk.Body, dt: float) -> None:
        """One physics step's velocity update: the forces, then the momentum-form integration.

        Steps: :meth:`_buoyancy`, :meth:`_thrust` (sets ``thrust_top_n``/``thrust_bot_n``),
        :meth:`_drag` (hull and appendages, semi-implicit), :meth:`_base_lift`,
        :meth:`_tether`, then :meth:`_integrate`.
        """
        cp = self._cp_body
        if cp is not None:  # Chipmunk's own getters (no Vec2d, no Python property): the hot path
            theta = _CP.cpBodyGetAngle(cp)
            v = _CP.cpBodyGetVelocity(cp)
            vx, vz = v.x, v.y
            q = _CP.cpBodyGetAngularVelocity(cp)
            p = _CP.cpBodyGetPosition(cp)
            pos_x, pos_y = p.x, p.y
        else:
            theta = body.angle
            vx, vz = body.velocity
            q = body.angular_velocity
            pos_x, pos_y = body.position
        c, s = math.cos(theta), math.sin(theta)
        u = c * vx + s * vz
        w = -s * vx + c * vz
        z_ref_mm = pos_y * 1000.0
        area, sx_mm, sz_mm = self._lookup(theta, -z_ref_mm)
        phi = area * self._inv_area
        self.submerged = phi

        fu, fw, torque = self._buoyancy(c, s, phi, sx_mm, sz_mm)
        if self.duty_top > 0.0 or self.duty_bot > 0.0 or self._lag_top > 0.0 or self._lag_bot > 0.0:
            t_top, t_bot = self._thrust(u, q, c, s, z_ref_mm, dt)
        else:
            t_top = t_bot = 0.0
        self.thrust_top_n, self.thrust_bot_n = t_top, t_bot
        fu += t_top + t_bot
        torque -= self._thr_top_m[1] * t_top + self._thr_bot_m[1] * t_bot
        d_fu, d_fw, d_torque, lin, rot_damp = self._drag(u, w, q, phi, sx_mm, sz_mm)
        fu += d_fu
        fw += d_fw
        torque += d_torque
        base_damp = 0.0
        if u > 0.0 and phi > 0.0 and self.fluid.base_added_kg_m > 0.0:
            d_fw, d_torque, base_damp = self._base_lift(u, w, q, phi)
            fw += d_fw
            torque += d_torque
        torque += self.tap_torque_nm
        if self.tether is not None:
            d_fu, d_fw, d_torque = self._tether(c, s, pos_y, vx, vz, q, dt)
            fu += d_fu
            fw += d_fw
            torque += d_torque
        self._integrate(
            body,
            dt,
            theta,
            c,
            s,
            vx,
            vz,
            u,
            w,
            q,
            phi,
            fu,
            fw,
            torque,
            lin,
            base_damp,
            rot_damp,
            pos_x,
            pos_y,
        )

    def _buoyancy(
        self, c: float, s: float, phi: float, sx_mm: float, sz_mm: float
    ) -> tuple[float, float, float]:
        """Weight + buoyancy: the net vertical force in the body frame (u, w) and the buoyancy torque."""
        m_g = self.mass_kg * G_M_S2
        buoy = m_g * phi
        net_up = buoy - m_g
        torque = 0.0
        if phi > 0.0:
            cxm, czm = self._com_m
            bx = (sx_mm + phi * self._cob_shift_mm[0]) * 1e-3 - cxm
            bz = (sz_mm + phi * self._cob_shift_mm[1]) * 1e-3 - czm
            torque = (c * bx - s * bz) * buoy  # world-x lever of an upward force
        return s * net_up, c * net_up, torque

    def _thrust(
        self, u: float, q: float, c: float, s: float, z_ref_mm: float, dt: float
    ) -> tuple[float, float]:
        """Delivered thrust (N) of the two thrusters along body +x: steady, spin-up lag, immersion."""
        if self._taus is not None and dt != self._lag_dt:
            self._lag_table = [1.0 - math.exp(-dt / tau) for tau in self._taus]
            self._lag_dt = dt
        d_top, d_bot = self.duty_top, self.duty_bot
        # thrust factor vs the shaft depth h: ventilation ramp h / (k R), or the disc fraction
        if self._vent_mm > 0.0:
            span = self._vent_mm
            offset = 0.0
        else:
            span = self._prop_d_mm * abs(c)
            if span < 2.0:
                span = 2.0
            offset = 0.5
        scale = self._thrust_scale
        wake = self._wake
        # steady thrust of each rotor (in water), then its spin-up/down lag, then the immersion
        va_top = (u - q * self._thr_top_m[1]) * wake
        va_bot = (u - q * self._thr_bot_m[1]) * wake
        self._va = (va_top, va_bot)
        if self._pair is not None:
            ss_top, ss_bot = self._pair(va_top, d_top, va_bot, d_bot)
            ss_top *= scale
            ss_bot *= scale
        else:
            ss_top = self._thrust_n(va_top, d_top) * scale if d_top > 0 else 0.0
            ss_bot = self._thrust_n(va_bot, d_bot) * scale if d_bot > 0 else 0.0
        if self._lag_table is not None:
            table = self._lag_table
            lag_top = self._lag_top + (ss_top - self._lag_top) * table[int(d_top * 100.0 + 0.5)]
            lag_bot = self._lag_bot + (ss_bot - self._lag_bot) * table[int(d_bot * 100.0 + 0.5)]
        else:
            lag_top, lag_bot = ss_top, ss_bot
        self._lag_top, self._lag_bot = lag_top, lag_bot
        xt_mm, zt_mm, zb_mm = self._thr_ref_mm
        t_top = t_bot = 0.0
        immersed = offset - (z_ref_mm + xt_mm * s + zt_mm * c) / span
        if immersed > 0.0:
            t_top = lag_top * (immersed if immersed < 1.0 else 1.0)
        immersed = offset - (z_ref_mm + xt_mm * s + zb_mm * c) / span
        if immersed > 0.0:
            t_bot = lag_bot * (immersed if immersed < 1.0 else 1.0)
        return t_top, t_bot

    def _drag(
        self, u: float, w: float, q: float, phi: float, sx_mm: float, sz_mm: float
    ) -> tuple[float, float, float, float, float]:
        """Quadratic drag against the velocity of its point (wetted / dry centroids).

        Returns the explicit (fu, fw, torque) of its rotational part and moment, the
        translational coefficient ``lin`` (implicit in :meth:`_integrate`) and the
        rotational damping ``rot_damp`` (implicit too).
        """
        fc = self.fluid
        cxm, czm = self._com_m
        kw0 = fc.drag_water_n_s2_m2 * phi
        ka0 = fc.drag_air_n_s2_m2 * (1.0 - phi)
        if 0.0 < phi < 1.0 and kw0 + ka0 > 0.0:
            dry_x = -sx_mm * phi / (1.0 - phi)
            dry_z = -sz_mm * phi / (1.0 - phi)
            lx = ((kw0 * sx_mm + ka0 * dry_x) / (kw0 + ka0)) * 1e-3 - cxm
            lz = ((kw0 * sz_mm + ka0 * dry_z) / (kw0 + ka0)) * 1e-3 - czm
        else:
            lx, lz = -cxm, -czm
        ud, wd = u - q * lz, w + q * lx  # body-frame velocity of the drag point
        speed = math.hypot(ud, wd)
        if speed <= 1e-9:
            return 0.0, 0.0, 0.0, 0.0, 0.0
        aoa = abs(math.atan2(-wd, ud)) * _DEG  # 0 .. 180, 1-degree table
        i = int(aoa)
        table = fc.cd_table
        cd = table[180] if i >= 180 else table[i] + (table[i + 1] - table[i]) * (aoa - i)
        lin = (kw0 + ka0) * cd * speed  # D = -lin * (v + q x r)
        # translational part (implicit below) and its moment; rotational part q x r = (-q lz, q lx)
        torque = lx * (-lin * w) - lz * (-lin * u)
        return lin * q * lz, -lin * q * lx, torque, lin, lin * (lx * lx + lz * lz)

    def _base_lift(self, u: float, w: float, q: float, phi: float) -> tuple[float, float, float]:
        """Slender-body normal force at the Kamm-cut base (forward motion): fw, torque, pitch damping."""
        xb = self.fluid.base_x_m
        k_base = phi * u * self.fluid.base_added_kg_m
        return -k_base * (w + q * xb), -k_base * xb * w, k_base * xb * xb  # the q part: implicit

    def _tether(
        self, c: float, s: float, pos_y: float, vx: float, vz: float, q: float, dt: float
    ) -> tuple[float, float, float]:
        """The tether's force at the tail point: body-frame (fu, fw) and its moment about the CoM."""
        tx, tz = self._tail_m
        cxm, czm = self._com_m
        rx, rz = c * tx - s * tz, s * tx + c * tz  # lever from the CoM, lab frame
        z_tail = pos_y + s * (tx + cxm) + c * (tz + czm)
        fx_t, fz_t = self.tether.force(z_tail, vx - q * rz, vz + q * rx, dt)  # type: ignore[union-attr]
        return c * fx_t + s * fz_t, -s * fx_t + c * fz_t, rx * fz_t - rz * fx_t

    def _integrate(
        self,
        body,
        dt,
        theta,
        c,
        s,
        vx,
        vz,
        u,
        w,
        q,
        phi,
        fu,
        fw,
        torque,
        lin,
        base_damp,
        rot_damp,
        pos_x,
        pos_y,
    ) -> None:
        """Added mass, water-entry momentum sharing, Munk moment, then the momentum-form update.

        The lab-frame impulse of body + added mass changes by the explicit forces; the
        velocity follows at the end-of-step angle, drag implicit along each body axis
        (Kirchhoff): with no force the impulse is constant, so a drag-free spin keeps
        its momentum. Pitch: damping implicit. Checks the state (runaway: InputError).
        """
        fl = self.fluid
        m = self.mass_kg
        mx = m + phi * fl.added_surge_kg
        mz = m + phi * fl.added_heave_kg
        inertia = self.inertia_kg_m2 + phi * fl.added_pitch_kg_m2
        if self._munk:
            torque -= phi * (fl.added_heave_kg - fl.added_surge_kg) * u * w
        # water entry: the added mass the body gains takes its momentum (von Karman slamming);
        # leaving the water, the fluid keeps its momentum (no phi-dot term)
        phi_old = self._phi_prev
        self._phi_prev = phi
        if phi > phi_old:
            gain = phi - phi_old
            u *= (mx - gain * fl.added_surge_kg) / mx
            w *= (mz - gain * fl.added_heave_kg) / mz
            q *= (inertia - gain * fl.added_pitch_kg_m2) / inertia
        damp = phi * (fl.damp_linear_nm_s + fl.damp_quad_nm_s2 * abs(q)) + base_damp + rot_damp
        q_new = (q + dt * torque / inertia) / (1.0 + dt * damp / inertia)
        theta_new = theta + q_new * dt
        pu, pw = mx * u + dt * fu, mz * w + dt * fw
        px, pz = c * pu - s * pw, s * pu + c * pw
        c2, s2 = math.cos(theta_new), math.sin(theta_new)
        u_new = (c2 * px + s2 * pz) / (mx + dt * lin)
        w_new = (-s2 * px + c2 * pz) / (mz + dt * lin)
        vx_new, vz_new = c2 * u_new - s2 * w_new, s2 * u_new + c2 * w_new
        if not (abs(vx_new) + abs(vz_new) < _RUNAWAY_M_S and abs(q_new) < _RUNAWAY_RAD_S):
            self._error = InputError(
                f"the simulation diverged at t = {self.t_s:.4f} s "
                f"(velocity ({vx_new:.3g}, {vz_new:.3g}) m/s, "
                f"pitch rate {q_new * _DEG:.3g} deg/s; expected finite, below {_RUNAWAY_M_S:g} m/s and "
                f"{_RUNAWAY_RAD_S * _DEG:.0f} deg/s)"
            )
            return
        cp = self._cp_body
        if cp is not None:
            _CP.cpBodySetVelocity(cp, (vx_new, vz_new))
            _CP.cpBodySetAngularVelocity(cp, q_new)
        else:
            body.velocity = (vx_new, vz_new)
            body.angular_velocity = q_new
        self._acc = ((vx_new - vx) / dt, (vz_new - vz) / dt)
        #: forward speed of the CoM after the step, along the body axis at the step's angle (sim2d.yaw)
        self.u_post = c * vx_new + s * vz_new
        # the state after this step: Pymunk moves the body first (with the previous velocities), then
        # calls this velocity update, so the positions read here are the step's final ones
        cxm, czm = self._com_m
        self.post = (theta, pos_y, q_new, vz_new + q_new * (s * czm - c * cxm), pos_x)

    def torque_per_thrust(self) -> tuple[float, float]:
        """Shaft torque per unit thrust (N·m/N) of the top and bottom rotors at the last step.

        The model's ``Q/T`` at each rotor's operating point (its duty on the bus
        voltage of the last step, its advance speed), so ``Q = (Q/T) T_delivered``
        (:mod:`sim2d.yaw`: the reaction-torque imbalance). A source without a drive
        table falls back to :func:`sim2d.yaw.shaft_torques_nm` (0 for
        :class:`~sim2d.thrusters.ConstantThrust`).
        """
        table = getattr(self.thrust, "table", None)
        if table is None or self._bus is None:
            from sim2d.yaw import shaft_torques_nm

            return shaft_torques_nm(self.thrust, self.u_post, self.duty_top, self.duty_bot, 1.0, 1.0)
        v_bus = self._bus.voltage_v
        out = []
        for duty, va in ((self.duty_top, self._va[0]), (self.duty_bot, self._va[1])):
            thrust = table.lookup(duty * v_bus, va)[0] if duty > 0.0 else 0.0
            out.append(table.value("torque_nm", duty * v_bus, va) / thrust if thrust > 0.0 else 0.0)
        return out[0], out[1]

    # ------------------------------------------------------------------ stepping
    def step(self, dt_s: float) -> tuple[float, float]:
        """Advance one physics step; returns the CoM acceleration (lab x, z), m/s²."""
        if self.mount == "free":  # no constraint: the velocity update's own change
            self.space.step(dt_s)
            self.t_s += dt_s
            if self._error is not None:
                raise self._error
            return self._acc
        v0 = self.body.velocity
        self.space.step(dt_s)
        self.t_s += dt_s
        if self._error is not None:
            raise self._error
        body = self.body
        v1, theta, q = body.velocity, body.angle, body.angular_velocity
        cx, cz = self._com_m
        c, s = math.cos(theta), math.sin(theta)
        self.post = (theta, body.position.y, q, v1.y + q * (s * cz - c * cx), body.position.x)
        return (v1.x - v0.x) / dt_s, (v1.y - v0.y) / dt_s

    def state(self) -> BodyState:
        """Current lab-frame state (reference point, CoM, submerged fraction)."""
        body = self.body
        self._update_submerged()
        theta = body.angle
        q = body.angular_velocity
        cx, cz = self._com_m
        c, s = math.cos(theta), math.sin(theta)
        vx, vz = body.velocity  # CoM velocity; reference point = CoM - R r_com
        rx, rz = -(c * cx - s * cz), -(s * cx + c * cz)
        px, pz = body.position
        return BodyState(
            x_mm=px * 1000.0,
            z_mm=pz * 1000.0,
            pitch_deg=math.degrees(theta),
            vx_m_s=vx - q * rz,
            vz_m_s=vz + q * rx,
            pitch_rate_deg_s=math.degrees(q),
            com_x_mm=(px - rx) * 1000.0,
            com_z_mm=(pz - rz) * 1000.0,
            submerged=self.submerged,
        )

    def body_points_lab_mm(self, points_mm) -> list[tuple[float, float]]:
        """Lab positions (mm) of body-frame points given relative to the reference point."""
        body = self.body
        c, s = math.cos(body.angle), math.sin(body.angle)
        px, pz = body.position.x * 1000.0, body.position.y * 1000.0
        return [(px + c * bx - s * bz, pz + s * bx + c * bz) for bx, bz in points_mm]
