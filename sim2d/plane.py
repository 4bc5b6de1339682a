"""The horizontal-plane mode: a Pymunk body in the lab x–y plane, top view, for turning trials.

A protocol with ``plane = "horizontal"`` (``protocols/turn.toml``) runs here
instead of the vertical-plane :mod:`sim2d.world`: the body swims level and deep
(no free surface, no gravity or buoyancy in the plane, pitch held at 0), with

* **surge** ``(m + X) u̇ = T_top + T_bot − ½ρ C_d(β) A_f u|u| + (m + Y) v r``
  (the B-series thrust at the advance speed, the paper's CFD ``C_d`` at the
  sideslip angle ``β``, :mod:`sim2d.fluid`), semi-implicit as in the vertical plane;
* **the tether** (:mod:`sim2d.tether`, on by default as in the paper's runs):
  its line lies in this plane, all of it wet, pulled from the tail;
* **sway and yaw** from :class:`sim2d.yaw.YawDof` (hull cross-flow and base
  forces, Munk moment, the rudder with its gearmotor balance, the thrusters'
  torque imbalance), the same model as the vertical plane's yaw.

Pymunk integrates the position and heading from the body velocities set in its
velocity update. The firmware (:class:`trackkit.control.Firmware`) runs once per
loop period on the simulated MPU-6050 (level: the gyro's z axis reads the turn
rate), so a yaw target step saturates the rudder and turns the body. The track
is a top-view trial (``t_s, x_mm, y_mm, heading_deg, ...``) of the top-view
reference point, whose :func:`trackkit.analysis.swim.swim_metrics` are those of
``trackkit track --view top``.
"""

from __future__ import annotations

import math
from typing import Any

import pandas as pd
import pymunk

from sim2d.fluid import fluid_coefficients
from sim2d.imu import Mpu6050
from sim2d.result import TELEMETRY_FIELDS, SimResult
from sim2d.tether import TetherDrag
from sim2d.thrusters import ThrustSource, propeller_thrust
from sim2d.yaw import YawDof, shaft_torques_nm
from trackkit.config import Protocol, Robot
from trackkit.constants import G_M_S2
from trackkit.control import Firmware, is_idle
from trackkit.errors import InputError
from trackkit.trial import make_trial

TRACK_COLUMNS = (
    "t_s", "x_mm", "y_mm", "heading_deg", "vx_m_s", "vy_m_s", "speed_m_s", "speed_bl_s",
    "turn_rate_deg_s", "rudder_deg", "rudder_pct", "duty_top_pct", "duty_bot_pct",
    "thrust_top_gf", "thrust_bot_gf",
)  # fmt: skip


class PlaneWorld:
    """The body in the horizontal plane: surge here, sway and yaw in :class:`sim2d.yaw.YawDof`.

    Examples
    --------
    Straight at 24 % duty the body accelerates along +x and holds its heading:

    >>> from trackkit.config import load_robot
    >>> w = PlaneWorld(load_robot(), propeller_thrust(load_robot()))
    >>> w.duty_top = w.duty_bot = 0.24
    >>> for _ in range(500):
    ...     _ = w.step(0.002)
    >>> w.body.velocity.x > 0.3, abs(w.body.angle) < 1e-9
    (True, True)
    """

    def __init__(
        self, robot: Robot, thrust: ThrustSource, *, heading_deg: float = 0.0, speed_m_s: float = 0.0
    ):
        self.robot = robot
        self.thrust = thrust
        self.fluid = fluid_coefficients(robot)
        self.dof = YawDof(robot, yaw_deg=heading_deg)
        self.mass_kg = robot.body.mass_g / 1000.0
        self._cx_m = robot.body.com_from_ref_mm[0] * 1e-3
        self._scale = robot.hydro.thrust_scale
        self.duty_top = self.duty_bot = 0.0
        self.thrust_top_n = self.thrust_bot_n = 0.0
        self.space = pymunk.Space()
        body = pymunk.Body(self.mass_kg, self.dof.c.inertia_kg_m2)
        body.center_of_gravity = (self._cx_m, 0.0)
        body.angle = math.radians(heading_deg)
        body.velocity = (speed_m_s * math.cos(body.angle), speed_m_s * math.sin(body.angle))
        body.velocity_func = self._velocity_update
        self.body = body
        self.space.add(body)
        self._acc_u = 0.0
        self._error: Exception | None = None
        # the power tether pulled from the tail (sim2d.tether), its line in this plane
        self.tether = TetherDrag(robot, body.angle) if robot.tether.enabled else None
        self._tail_m = (robot.thrusters.x_mm - robot.body.com_from_ref_mm[0]) * 1e-3

    def _velocity_update(self, body, gravity, damping, dt) -> None:
        try:  # cffi would swallow the exception: keep it for step()
            self._update(body, dt)
        except Exception as exc:
            self._error = exc

    def _update(self, body: pymunk.Body, dt: float) -> None:
        c, s = math.cos(body.angle), math.sin(body.angle)
        vx, vy = body.velocity
        u = c * vx + s * vy
        v = -s * vx + c * vy
        self.dof.v_m_s = v
        self.dof.r_rad_s = body.angular_velocity
        th = self.thrust
        t_top = th.thrust_n(u, self.duty_top) * self._scale if self.duty_top > 0 else 0.0
        t_bot = th.thrust_n(u, self.duty_bot) * self._scale if self.duty_bot > 0 else 0.0
        self.thrust_top_n, self.thrust_bot_n = t_top, t_bot
        fc = self.fluid
        beta = abs(math.degrees(math.atan2(v, u))) if (u or v) else 0.0
        lin = fc.drag_water_n_s2_m2 * fc.cd(beta) * abs(u)
        yc = self.dof.c
        mx = yc.mass_kg + yc.added_surge_kg
        my = yc.mass_kg + yc.added_sway_kg
        f_tu = f_tv = 0.0
        if self.tether is not None:  # deep: the whole line is wet; the tail at x_tail behind the CoM
            r = body.angular_velocity
            fx_t, fy_t = self.tether.force(-1.0, vx - r * s * self._tail_m, vy + r * c * self._tail_m, dt)
            f_tu, f_tv = c * fx_t + s * fy_t, -s * fx_t + c * fy_t
        f_u = t_top + t_bot + f_tu + my * v * body.angular_velocity
        u_new = (u + dt * f_u / mx) / (1.0 + dt * lin / mx)
        q_top, q_bot = shaft_torques_nm(th, u, self.duty_top, self.duty_bot, t_top, t_bot)
        self.dof.step(dt, u, 1.0, 1.0, q_top, q_bot, f_tv, self._tail_m * f_tv)
        self._acc_u = (u_new - u) / dt
        v_new, r_new = self.dof.v_m_s, self.dof.r_rad_s
        body.velocity = (c * u_new - s * v_new, s * u_new + c * v_new)
        body.angular_velocity = r_new

    def step(self, dt_s: float) -> float:
        """Advance one physics step; returns the forward acceleration (m/s², body x)."""
        self.space.step(dt_s)
        if self._error is not None:
            raise self._error
        return self._acc_u

    def reference_state(self) -> tuple[float, float, float, float, float, float]:
        """``x_mm, y_mm, heading_deg, vx, vy, r_deg_s`` of the top-view reference point."""
        b = self.body
        c, s = math.cos(b.angle), math.sin(b.angle)
        w = b.angular_velocity
        dx, dy = -c * self._cx_m, -s * self._cx_m  # CoM -> reference point, lab frame
        vx, vy = b.velocity
        px, py = b.position
        return px * 1e3, py * 1e3, math.degrees(b.angle), vx - w * dy, vy + w * dx, math.degrees(w)


def simulate_plane(
    protocol: Protocol,
    robot: Robot,
    *,
    seed: int = 0,
    dt_s: float | None = None,
    substeps: int | None = None,
    thrust: ThrustSource | None = None,
):
    """Run a horizontal-plane protocol (fixed-duration phases) and return a :class:`sim2d.runner.SimResult`.

    The ``track`` is a top-view trial; ``metrics`` are :func:`trackkit.analysis.swim.swim_metrics`;
    ``truth`` holds the simulator's own turn rate (``max_turn_rate_deg_s``, from the body's
    angular velocity, unsmoothed) and the steady speed before the turn.

    Examples
    --------
    >>> from trackkit.config import load_protocol, load_robot
    >>> res = simulate_plane(load_protocol("turn"), load_robot())
    >>> res.track.meta.view, res.metrics["max_turn_rate_deg_s"] > 50
    ('top', True)
    """
    from trackkit.analysis.swim import swim_metrics

    if protocol.mount != "free":
        raise InputError(
            f"{protocol.source}: expected mount 'free' for plane 'horizontal', found {protocol.mount!r}"
        )
    for ph in protocol.phases:
        if ph.until is not None:
            raise InputError(
                f"{protocol.source}: phase {ph.name}: expected a fixed duration in the horizontal plane "
                f"(no free surface, no events), found until = {ph.until!r}"
            )
    loop_dt = float(dt_s) if dt_s is not None else 1.0 / robot.controller.loop_rate_hz
    n_sub = int(substeps) if substeps is not None else robot.sim.substeps
    h = loop_dt / n_sub
    init = protocol.initial
    world = PlaneWorld(
        robot, thrust if thrust is not None else propeller_thrust(robot),
        heading_deg=init.yaw_deg, speed_m_s=init.speed_m_s,
    )  # fmt: skip
    world.body.angular_velocity = math.radians(init.yaw_rate_deg_s)
    world.body.position = (init.x_mm * 1e-3, 0.0)
    imu = Mpu6050(robot, seed=seed)
    fw = Firmware(robot)
    bl = robot.body.length_mm
    imu.update(0.0, 0.0, 0.0, 0.0, h, world.body.angular_velocity)
    cols: dict[str, list[float]] = {k: [] for k in TRACK_COLUMNS}
    phase_col: list[str] = []
    tele: list[tuple[Any, ...]] = []
    phase_starts: list[list[Any]] = []
    k = 0
    t = 0.0
    for ph in protocol.phases:
        t_start = t
        phase_starts.append([ph.name, round(t_start, 9)])
        duration = ph.planned_duration_s or 0.0
        last = ph is protocol.phases[-1]
        while t - t_start < duration - 1e-9 or (last and t - t_start <= duration + 1e-9):
            ref = ph.pitch_ref_deg(t - t_start)
            raw = imu.sample()
            out = fw.step(
                t, raw, base_duty_pct=ph.base_duty_pct, pitch_ref_deg=ref, pitch_control=ph.pitch_control,
                motors=ph.motors, limits=ph.limits, idle=is_idle(ph.name), rudder=ph.rudder,
                yaw_ref_deg=ph.yaw_target_deg or 0.0,
            )  # fmt: skip
            world.duty_top, world.duty_bot = out.duty_top_pct / 100.0, out.duty_bot_pct / 100.0
            world.dof.rudder_pwm_pct = out.rudder_pct
            x, y, hd, vx, vy, r = world.reference_state()
            speed = math.hypot(vx, vy)
            values = (
                t, x, y, hd, vx, vy, speed, speed * 1000.0 / bl, r, math.degrees(world.dof.delta_rad),
                out.rudder_pct, out.duty_top_pct, out.duty_bot_pct, world.thrust_top_n / (G_M_S2 * 1e-3),
                world.thrust_bot_n / (G_M_S2 * 1e-3),
            )  # fmt: skip
            for key, value in zip(TRACK_COLUMNS, values, strict=True):
                cols[key].append(value)
            phase_col.append(ph.name)
            tele.append(
                (int(round(t * 1000.0)), *raw, out.duty_top_pct, out.duty_bot_pct, out.rudder_pct, ph.name,
                 out.pitch_est_deg, ref, out.u)
            )  # fmt: skip
            if last and t - t_start >= duration - 1e-9:
                break
            for _ in range(n_sub):
                a_u = world.step(h)
                imu.update(a_u, 0.0, 0.0, 0.0, h, world.body.angular_velocity)
            k += 1
            t = k * loop_dt
    frame = pd.DataFrame(cols)
    frame.insert(frame.columns.get_loc("turn_rate_deg_s") + 1, "phase", phase_col)
    trial = make_trial(
        frame, origin=f"sim:{protocol.name}", source="sim", view="top", fps=1.0 / loop_dt,
        body_length_mm=bl, robot=robot.name, protocol=protocol.name,
        provenance=[{"tool": "sim2d.plane", "protocol": protocol.source, "robot": robot.source}],
        extra={"seed": seed, "dt_s": loop_dt, "substeps": n_sub, "mount": "free", "plane": "horizontal"},
    )  # fmt: skip
    metrics = swim_metrics(trial, body_length_mm=bl)
    rate = frame["turn_rate_deg_s"].abs()
    first = protocol.phases[0].name
    truth = {
        "max_turn_rate_deg_s": float(rate.max()),
        "speed_before_turn_bl_s": float(frame.loc[frame["phase"] == first, "speed_bl_s"].iloc[-1]),
        "max_rudder_deg": float(frame["rudder_deg"].abs().max()),
    }
    events = {"phases": phase_starts, "end_s": round(t, 9)}
    return SimResult(
        track=trial, telemetry=pd.DataFrame(tele, columns=list(TELEMETRY_FIELDS)), metrics=metrics,
        events=events, truth=truth, protocol=protocol, robot=robot, seed=seed,
        settings={"dt_s": loop_dt, "substeps": n_sub, "physics_dt_s": h, "plane": "horizontal"},
    )  # fmt: skip
