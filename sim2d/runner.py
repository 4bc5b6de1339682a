"""Run a protocol on the simulated robot: the firmware in the loop, the same files as the experiments.

:func:`simulate` steps the :class:`~sim2d.world.World` with a fixed physics step
``dt_s / substeps`` and runs the firmware's controller
(:class:`trackkit.control.Firmware`, injected behind :class:`ControllerLike`)
once per loop period ``dt_s = 1 / controller.loop_rate_hz``, fed by the
simulated MPU-6050 (:mod:`sim2d.imu`). The protocol drives the run:

* each phase ends after ``duration_s`` (or ``sine_cycles`` periods), or at its
  ``until`` event, or at ``timeout_s``, checked once per loop step;
* events come from the simulator's ground truth (the robot's firmware uses
  timers; the protocol abstracts them): ``surface_exit`` — the reference point
  (body centre) crosses the water line upward; ``fully_exited`` — no part of the
  hull outline is under water; ``reentry`` — the hull touches the water again
  after being fully out; ``fully_submerged`` — the whole outline is under water;
  ``apex`` — the airborne body centre stops rising; ``pitch_reached`` — the
  firmware's estimate is within ``sim.pitch_tolerance_deg`` of the target (checked
  in phases that wait for it);
* commands: base duty, pitch target (+ sine), pitch control on/off, motors
  on/off, duty limits ``swim``/``exit``; the gyro bias adapts in the phases the
  firmware treats as idle (:func:`trackkit.control.is_idle`); taps are torque pulses of
  ``tap_torque_mNm`` for ``tap_width_ms`` at the phase's tap instants.

Outputs (:class:`SimResult`): ``track`` (side-view trial of the reference point
at the loop rate, plus CoM, submerged fraction, thrusts), ``telemetry`` (the
robot's 14-field log, raw counts), ``metrics`` (:func:`trackkit.analysis.leap.side_metrics`
of the track — the keys of ``trackkit track`` side view), ``events`` and
``truth`` (simulator-only figures: CoM apex, highest body point, CoM crossing
speed, ...).
"""

from __future__ import annotations

import copy
import math
from pathlib import Path
from typing import Any
from typing import Protocol as TypingProtocol

import numpy as np
import pandas as pd

from sim2d.hull import extent_table
from sim2d.imu import Mpu6050
from sim2d.result import TELEMETRY_FIELDS, SimResult
from sim2d.thrusters import ThrustSource, propeller_thrust
from sim2d.world import World
from sim2d.yaw import YawHook
from trackkit.config import Phase, Protocol, Robot
from trackkit.constants import G_M_S2
from trackkit.control import is_idle
from trackkit.errors import InputError
from trackkit.geometry import hull_outline_mm
from trackkit.procs import check_signals, deferring_signals
from trackkit.ranges import check_run_cost
from trackkit.results import with_definitions
from trackkit.trial import Trial, make_trial


class ControllerOutput(TypingProtocol):
    pitch_est_deg: float
    u: float
    duty_top_pct: float
    duty_bot_pct: float
    rudder_pct: float


class ControllerLike(TypingProtocol):
    """One firmware loop step on a raw IMU sample (the :class:`trackkit.control.Firmware` API)."""

    def step(
        self,
        t_s: float,
        raw_counts: tuple[int, ...],
        *,
        base_duty_pct: float,
        pitch_ref_deg: float,
        pitch_control: bool = True,
        motors: bool = True,
        limits: str = "swim",
        idle: bool = False,
        rudder: bool = False,
        yaw_ref_deg: float = 0.0,
    ) -> ControllerOutput: ...


def default_controller(robot: Robot) -> ControllerLike:
    """The firmware's own controller (:class:`trackkit.control.Firmware`)."""
    from trackkit.control import Firmware

    return Firmware(robot)


def _phase_end_time(ph: Phase) -> float | None:
    return ph.planned_duration_s if ph.until is None else ph.timeout_s


def _longest_phase_s(phase: Phase, max_duration_s: float) -> float:
    """The longest a phase can run: its duration, its timeout, its sine cycles, else the run bound."""
    if phase.sine_cycles and phase.sine_freq_hz > 0:
        return phase.sine_cycles / phase.sine_freq_hz
    return phase.duration_s or phase.timeout_s or max_duration_s


@deferring_signals("the simulation was stopped")
def simulate(
    protocol: Protocol,
    robot: Robot,
    *,
    seed: int = 0,
    dt_s: float | None = None,
    substeps: int | None = None,
    controller: ControllerLike | None = None,
    thrust: ThrustSource | None = None,
    max_duration_s: float = 120.0,
    metrics: bool = True,
) -> SimResult:
    """Simulate ``protocol`` on ``robot``.

    Parameters
    ----------
    protocol, robot
        Loaded configs (:func:`trackkit.config.load_protocol` / ``load_robot``).
    seed : int
        IMU noise and bias seed; the same seed gives the same run.
    dt_s : float, optional
        Loop (controller, sensor, log) period; default ``1 / controller.loop_rate_hz``.
    substeps : int, optional
        Physics steps per loop period; default ``robot.sim.substeps``.
    controller : ControllerLike, optional
        Default: the firmware (:func:`default_controller`).
    thrust : ThrustSource, optional
        Default: the B-series propeller model (:func:`sim2d.thrusters.propeller_thrust`).
    max_duration_s : float
        Safety bound on the run length.
    metrics : bool
        Compute ``side_metrics`` (skip for speed in sweeps that do not need them).

    Notes
    -----
    The steps (:class:`_Run`): per loop tick the firmware step and the samples
    (:meth:`_Run.controller_tick`), the phase switches it schedules
    (:meth:`_Run.schedule_switch`), then the physics steps
    (:meth:`_Run.physics_steps`: taps, duties, world, yaw, IMU,
    :meth:`_Run.body_events`, :meth:`_Run.start_next_phase`); at the end
    :meth:`_Run.result`.

    Examples
    --------
    >>> from trackkit.config import load_protocol, load_robot
    >>> res = simulate(load_protocol("taps").with_case("controlled"), load_robot())
    >>> res.track.duration_s, list(res.telemetry.columns)[:4]
    (10.0, ['t_ms', 'ax', 'ay', 'az'])
    """
    if protocol.plane == "horizontal":
        from sim2d.plane import simulate_plane

        return simulate_plane(protocol, robot, seed=seed, dt_s=dt_s, substeps=substeps, thrust=thrust)
    if protocol.mount == "bench":
        raise InputError(
            f"{protocol.source}: expected a free or pivot protocol for sim2d, found mount 'bench' "
            "(the bollard bench is the propeller model: trackkit bseries)"
        )
    loop_dt = float(dt_s) if dt_s is not None else 1.0 / robot.controller.loop_rate_hz
    n_sub = int(substeps) if substeps is not None else robot.sim.substeps
    if not (loop_dt > 0 and n_sub >= 1):
        raise InputError(f"simulate: expected dt_s > 0 and substeps >= 1, found {loop_dt}, {n_sub}")
    longest_s = sum(_longest_phase_s(p, max_duration_s) for p in protocol.phase)
    check_run_cost(1.0 / loop_dt, n_sub, min(longest_s, max_duration_s), origin=protocol.source or "simulate")
    run = _Run(protocol, robot, seed=seed, loop_dt=loop_dt, n_sub=n_sub, controller=controller, thrust=thrust)
    while not run.done:
        check_signals(
            f"at t = {run.t:.3f} s"
        )  # a Ctrl-C inside a pymunk callback is lost; here it stops the run
        cmd, raw, before, duty = run.controller_tick()
        run.schedule_switch(cmd)
        run.physics_steps(cmd, raw, before, duty)
        run.end_tick(max_duration_s)
    return run.result(metrics)


def _command(p: Phase, t_in: float, hold_deg: float) -> dict[str, Any]:
    """The firmware's inputs in phase ``p``, ``t_in`` seconds after its start."""
    return {
        "base_duty_pct": p.base_duty_pct, "pitch_ref_deg": p.pitch_ref_deg(t_in, hold_deg=hold_deg),
        "pitch_control": p.pitch_control, "motors": p.motors, "limits": p.limits, "idle": is_idle(p.name),
        "rudder": p.rudder, "yaw_ref_deg": p.yaw_target_deg or 0.0,
    }  # fmt: skip


class _Run:
    """One vertical-plane run in progress: world, sensors, firmware, the phase schedule and the samples.

    A phase switch is scheduled as ``switch = (time, reason)``; the protocol reacts
    one physics step after a body event and one loop period after the estimate
    crossed its tolerance, both interpolated, so event times and what follows them
    move continuously with the parameters.
    """

    def __init__(self, protocol, robot, *, seed, loop_dt, n_sub, controller, thrust):
        self.protocol, self.robot, self.seed = protocol, robot, seed
        self.loop_dt, self.n_sub = loop_dt, n_sub
        self.h = h = loop_dt / n_sub
        init = protocol.initial
        self.world = world = World(
            robot,
            thrust if thrust is not None else propeller_thrust(robot),
            mount=protocol.mount,
            x_mm=init.x_mm,
            z_mm=init.z_mm,
            pitch_deg=init.pitch_deg,
            speed_m_s=init.speed_m_s,
            pitch_rate_deg_s=init.pitch_rate_deg_s,
        )
        self.imu = Mpu6050(robot, seed=seed)
        self.yaw = YawHook.for_world(world, robot, init)
        self.fw = controller if controller is not None else default_controller(robot)
        self.tol = robot.sim.pitch_tolerance_deg
        self.bl = robot.body.length_mm
        # settle the IMU filter on the initial state
        self.imu.update(0.0, 0.0, world.body.angle, world.body.angular_velocity, h)
        self.track: dict[str, list[float]] = {k: [] for k in _TRACK_COLS}
        self.phase_col: list[str] = []
        self.tele: list[tuple[Any, ...]] = []
        self.events: dict[str, Any] = {}
        self.phase_starts: list[list[Any]] = []
        self.ext = ext = extent_table(robot.hull.side)
        self.reach_mm = max(max(map(abs, ext.low)), max(map(abs, ext.high))) + 10.0
        self.k = 0
        self.t = 0.0
        self.i_phase = 0
        self.phases = protocol.phases
        self.t_start = 0.0
        self.est = init.pitch_deg
        self.st = world.state()
        self.z0, self.lo0, self.hi0, self.vz0 = self.probe()
        self.was_out = self.lo0 > 0.0
        self.prev_err: float | None = None
        self.switch: tuple[float, str] | None = None
        self.ph, self.taps, self.tap_w, self.tap_nm = self.begin(0, 0.0)
        self.hold = self.est
        self._ends = False  # the current phase's duration ends in this tick
        self.done = False

    def probe(self) -> tuple[float, float, float, float]:
        """Event functions after a step: body-centre height, lowest and highest hull point (mm), vz."""
        theta, z_m, _, vz_ref, _ = self.world.post
        z_ref = z_m * 1000.0
        reach = self.reach_mm
        if z_ref < -reach or z_ref > reach:  # far from the surface: the signs are certain
            return z_ref, z_ref - reach, z_ref + reach, vz_ref
        lo, hi = self.ext.lookup(theta)
        return z_ref, z_ref + lo, z_ref + hi, vz_ref

    def begin(self, i: int, t0: float) -> tuple[Phase, list[float], float, float]:
        """Start phase ``i`` at ``t0``: the phase, its tap times, the tap width (s) and torque (N m)."""
        p = self.phases[i]
        self.phase_starts.append([p.name, round(t0, 9)])
        return p, [t0 + x for x in p.tap_times_s], p.tap_width_ms / 1000.0, p.tap_torque_mNm / 1000.0

    def controller_tick(self) -> tuple[dict[str, Any], tuple[int, ...], Any, tuple[float, float]]:
        """The firmware's step at the tick and the samples: (command, raw IMU, pre-step firmware, duty).

        The pre-step firmware (to preview the next phase's output at a switch) is kept
        only when a switch may come in this tick: one is due, the duration ends, or the
        phase waits for an event.
        """
        ph, t = self.ph, self.t
        cmd = _command(ph, t - self.t_start, self.hold)
        raw = self.imu.sample()
        limit = _phase_end_time(ph)
        self._ends = limit is not None and self.t_start + limit <= t + self.loop_dt + 1e-9
        before = copy.copy(self.fw) if self.switch is not None or self._ends or ph.until is not None else None
        out = self.fw.step(t, raw, **cmd)
        self.est = out.pitch_est_deg
        duty = (out.duty_top_pct, out.duty_bot_pct)
        _record(self.track, self.phase_col, self.st, ph.name, t, self.world, duty, self.bl)
        if self.yaw is not None:
            self.yaw.dof.rudder_pwm_pct = out.rudder_pct
            self.yaw.record()
        self.tele.append(
            (
                int(round(t * 1000.0)),
                *raw,
                *duty,
                out.rudder_pct,
                ph.name,
                self.est,
                cmd["pitch_ref_deg"],
                out.u,
            )
        )
        return cmd, raw, before, duty

    def schedule_switch(self, cmd: dict[str, Any]) -> None:
        """Schedule the switch of a ``pitch_reached`` phase (interpolated) or of a phase whose time ends."""
        ph, t, loop_dt = self.ph, self.t, self.loop_dt
        if self.switch is None and ph.until == "pitch_reached":
            err = abs(self.est - cmd["pitch_ref_deg"]) - self.tol
            prev_err = self.prev_err
            if err <= 0.0:
                f = prev_err / (prev_err - err) if prev_err is not None and prev_err > 0.0 else 1.0
                self.switch = (t + f * loop_dt, "pitch_reached")  # crossing at t - dt + f dt, one loop later
            self.prev_err = err
        limit = _phase_end_time(ph)
        if self._ends and limit is not None:
            if self.switch is None or self.t_start + limit < self.switch[0]:
                self.switch = (max(self.t_start + limit, t), "time")

    def physics_steps(
        self, cmd: dict[str, Any], raw: tuple[int, ...], before: Any, duty: tuple[float, float]
    ) -> None:
        """The loop period's physics steps: taps, duties (blended at a switch), world, yaw, IMU, events."""
        world, yaw, imu, h, t, reach = self.world, self.yaw, self.imu, self.h, self.t, self.reach_mm
        blended = False
        for j in range(self.n_sub):
            ts = t + j * h
            taps = self.taps
            if taps:
                torque = 0.0
                tap_w, tap_nm = self.tap_w, self.tap_nm
                for tt in taps:
                    # overlap of [ts, ts + h) with the tap pulse [tt, tt + width)
                    ov = min(ts + h, tt + tap_w) - max(ts, tt)
                    if ov > 0:
                        torque += tap_nm * ov / h
                world.tap_torque_nm = torque
            # a switch at the end of the tick (a duration on the tick grid) takes effect there: the
            # next tick's firmware step already runs the new phase
            switch = self.switch
            switching = (
                switch is not None and switch[0] <= ts + h + 1e-9 and self.i_phase + 1 < len(self.phases)
            )
            new = duty
            if switching:
                nxt = self.phases[self.i_phase + 1]
                assert before is not None and switch is not None  # kept whenever a switch can come
                preview = copy.copy(before).step(t, raw, **_command(nxt, 0.0, self.est))
                new = (preview.duty_top_pct, preview.duty_bot_pct)
                f_old = min(max((switch[0] - ts) / h, 0.0), 1.0)
                world.duty_top = (f_old * duty[0] + (1.0 - f_old) * new[0]) / 100.0
                world.duty_bot = (f_old * duty[1] + (1.0 - f_old) * new[1]) / 100.0
            elif j == 0 or blended:
                world.duty_top, world.duty_bot = duty[0] / 100.0, duty[1] / 100.0
            blended = switching
            ax, az = world.step(h)
            r = yaw.step(h) if yaw is not None else 0.0
            post = world.post
            imu.update(ax, az, post[0], post[2], h, r)
            z_ref = post[1] * 1000.0
            if z_ref < -reach and self.z0 < -reach:  # deep before and after: no event can fire
                self.z0, self.lo0, self.hi0, self.vz0 = z_ref, z_ref - reach, z_ref + reach, post[3]
            else:
                self.body_events(ts)
            if switching:  # the new phase starts at the switch instant
                self.start_next_phase()
                duty = new

    def body_events(self, ts: float) -> None:
        """The body events of the physics step starting at ``ts``, interpolated linearly inside it."""
        h = self.h
        z0, lo0, hi0, vz0 = self.z0, self.lo0, self.hi0, self.vz0
        z1, lo1, hi1, vz1 = self.probe()
        fired: list[tuple[str, float]] = []
        if z0 < 0.0 <= z1:
            fired.append(("surface_exit", ts + h * -z0 / (z1 - z0)))
        if lo0 <= 0.0 < lo1:
            fired.append(("fully_exited", ts + h * -lo0 / (lo1 - lo0)))
            self.was_out = True
        if self.was_out and lo0 > 0.0 >= lo1:
            fired.append(("reentry", ts + h * lo0 / (lo0 - lo1)))
            self.was_out = False
        if hi0 > 0.0 >= hi1:
            fired.append(("fully_submerged", ts + h * hi0 / (hi0 - hi1)))
        if lo0 > 0.0 and lo1 > 0.0 and vz0 > 0.0 >= vz1:
            fired.append(("apex", ts + h * vz0 / (vz0 - vz1)))
        self.z0, self.lo0, self.hi0, self.vz0 = z1, lo1, hi1, vz1
        for name, te in fired:
            self.events.setdefault(name + "_s", round(te, 9))
            if self.ph.until == name and self.switch is None:
                self.switch = (te + h, name)

    def start_next_phase(self) -> None:
        """End the current phase at the scheduled switch (recording why) and start the next there."""
        assert self.switch is not None
        t_sw, reason = self.switch
        ph, events = self.ph, self.events
        if reason == "pitch_reached":
            events.setdefault("pitch_reached_s", round(t_sw, 9))
        if ph.until is not None:
            if reason == "time":
                events.setdefault("timeouts", []).append(ph.name)
            else:
                events.setdefault("phase_ends", []).append([ph.name, ph.until, round(t_sw, 9)])
        self.i_phase += 1
        self.t_start = t_sw
        self.ph, self.taps, self.tap_w, self.tap_nm = self.begin(self.i_phase, t_sw)
        self.hold = self.est
        self.prev_err = None
        self.switch = None

    def end_tick(self, max_duration_s: float) -> None:
        """Advance the loop clock; the run is done when the last phase ends or at ``max_duration_s``."""
        self.world.tap_torque_nm = 0.0
        self.k += 1
        self.t = t = self.k * self.loop_dt
        self.st = self.world.state()
        switch, ph, events = self.switch, self.ph, self.events
        if switch is not None and self.i_phase + 1 >= len(self.phases) and switch[0] <= t + 1e-9:
            if ph.until is not None:  # the last phase ends: at its event or its timeout
                if switch[1] == "time":
                    events.setdefault("timeouts", []).append(ph.name)
                else:
                    events.setdefault("phase_ends", []).append([ph.name, ph.until, round(switch[0], 9)])
            self.i_phase += 1
            self.done = True
        elif t > max_duration_s:
            events.setdefault("timeouts", []).append("max_duration_s")
            self.done = True

    def result(self, metrics: bool) -> SimResult:
        """One more loop step of the last phase (the firmware's real output); the track, log, metrics."""
        world, robot, t, bl = self.world, self.robot, self.t, self.bl
        ph = self.phases[min(self.i_phase, len(self.phases) - 1)]
        raw = self.imu.sample()
        ref = ph.pitch_ref_deg(t - self.phase_starts[-1][1], hold_deg=self.hold)
        out = self.fw.step(
            t, raw, base_duty_pct=ph.base_duty_pct, pitch_ref_deg=ref, pitch_control=ph.pitch_control,
            motors=ph.motors, limits=ph.limits, idle=is_idle(ph.name), rudder=ph.rudder,
            yaw_ref_deg=ph.yaw_target_deg or 0.0,
        )  # fmt: skip
        duty = (out.duty_top_pct, out.duty_bot_pct)
        world.duty_top, world.duty_bot = duty[0] / 100.0, duty[1] / 100.0
        _record(self.track, self.phase_col, world.state(), ph.name, t, world, duty, bl)
        if self.yaw is not None:
            self.yaw.dof.rudder_pwm_pct = out.rudder_pct
            self.yaw.record()
        self.tele.append(
            (int(round(t * 1000.0)), *raw, *duty, out.rudder_pct, ph.name, out.pitch_est_deg, ref, out.u)
        )
        events = self.events
        events["phases"] = self.phase_starts
        events["end_s"] = round(t, 9)
        protocol, loop_dt = self.protocol, self.loop_dt
        frame = pd.DataFrame(self.track)
        frame.insert(frame.columns.get_loc("pitch_rate_deg_s") + 1, "phase", self.phase_col)
        for key, values in (self.yaw.columns() if self.yaw is not None else {}).items():
            frame[key] = values
        trial = make_trial(
            frame,
            origin=f"sim:{protocol.name}",
            source="sim",
            view="side",
            fps=1.0 / loop_dt,
            body_length_mm=bl,
            robot=robot.name,
            protocol=protocol.name,
            provenance=[{"tool": "sim2d", "protocol": protocol.source, "robot": robot.source}],
            extra={"seed": self.seed, "dt_s": loop_dt, "substeps": self.n_sub, "mount": protocol.mount},
        )
        telemetry = pd.DataFrame(self.tele, columns=list(TELEMETRY_FIELDS))
        result_metrics = None
        if metrics:
            from trackkit.analysis.leap import leap_metrics
            from trackkit.geometry import hull_outline_mm

            result_metrics = leap_metrics(
                trial, body_length_mm=bl, waterline_z_mm=0.0, outline_mm=hull_outline_mm(robot.hull.side)
            )  # flight_g_m_s2 over the samples with the whole hull above the water line
        truth = truth_figures(trial, events, robot)
        return SimResult(
            track=trial,
            telemetry=telemetry,
            metrics=result_metrics,
            events=events,
            truth=truth,
            protocol=protocol,
            robot=robot,
            seed=self.seed,
            settings={"dt_s": loop_dt, "substeps": self.n_sub, "physics_dt_s": self.h},
        )


_TRACK_COLS = (
    "t_s", "x_mm", "z_mm", "pitch_deg", "vx_m_s", "vz_m_s", "speed_m_s", "speed_bl_s",
    "pitch_rate_deg_s", "com_x_mm", "com_z_mm", "submerged_frac", "thrust_top_gf",
    "thrust_bot_gf", "duty_top_pct", "duty_bot_pct",
)  # fmt: skip


def _record(track, phase_col, st, name, t, world, duty, bl) -> None:
    speed = math.hypot(st.vx_m_s, st.vz_m_s)
    g = G_M_S2 / 1000.0
    values = (
        t, st.x_mm, st.z_mm, st.pitch_deg, st.vx_m_s, st.vz_m_s, speed, speed * 1000.0 / bl,
        st.pitch_rate_deg_s, st.com_x_mm, st.com_z_mm, st.submerged, world.thrust_top_n / g,
        world.thrust_bot_n / g, duty[0], duty[1],
    )  # fmt: skip
    for key, value in zip(_TRACK_COLS, values, strict=True):
        track[key].append(value)
    phase_col.append(name)


def truth_figures(trial: Trial, events: dict[str, Any], robot: Robot) -> dict[str, Any]:
    """Simulator-only figures of a run, each defined by body point and instant.

    * ``ref_apex_bl`` / ``com_apex_bl``: highest reference point (body centre) /
      CoM above the water line, BL.
    * ``top_apex_bl``: highest point of the hull outline above the water line, BL
      (what a "height reached" in a photo shows).
    * ``com_up_speed_m_s``: CoM speed when the CoM crosses the water line upward;
      ``com_ballistic_rise_bl``: ``v_z²/2g`` from that crossing (what free flight
      from there would give).
    * ``ref_speed_at_full_exit_m_s``: body-centre speed when the hull is fully out
      (thrust ends as the propellers leave the water).
    * ``max_speed_bl_s``: largest body-centre speed.
    """
    d = trial.data
    bl = robot.body.length_mm
    z = d["z_mm"].to_numpy()
    zc = d["com_z_mm"].to_numpy()
    t = d["t_s"].to_numpy()
    out: dict[str, Any] = {
        "ref_apex_bl": float(z.max() / bl),
        "com_apex_bl": float(zc.max() / bl),
        "max_speed_bl_s": float(d["speed_bl_s"].max()),
    }
    # highest hull point: sample the outline at the apex frames
    outline = hull_outline_mm(robot.hull.side, 40)
    i = int(np.argmax(z))
    top = -math.inf
    for j in range(max(0, i - 20), min(len(z), i + 21)):
        pitch = math.radians(float(d["pitch_deg"].iloc[j]))
        c, s = math.cos(pitch), math.sin(pitch)
        top = max(top, float(z[j]) + float((outline[:, 0] * s + outline[:, 1] * c).max()))
    out["top_apex_bl"] = top / bl
    up = np.flatnonzero((zc[:-1] < 0) & (zc[1:] >= 0))
    if len(up):
        j = int(up[0])
        f = -zc[j] / (zc[j + 1] - zc[j])
        vx = d["vx_m_s"].to_numpy()
        vz = d["vz_m_s"].to_numpy()
        # CoM velocity ~ reference point velocity (the offset is 1 mm)
        vxc = vx[j] + f * (vx[j + 1] - vx[j])
        vzc = vz[j] + f * (vz[j + 1] - vz[j])
        out["com_up_crossing_s"] = float(t[j] + f * (t[j + 1] - t[j]))
        out["com_up_speed_m_s"] = float(math.hypot(vxc, vzc))
        out["com_ballistic_rise_bl"] = float(vzc * vzc / (2 * G_M_S2) * 1000.0 / bl)
    else:
        out["com_up_crossing_s"] = out["com_up_speed_m_s"] = out["com_ballistic_rise_bl"] = float("nan")
    if "fully_exited_s" in events:
        j = int(np.searchsorted(t, events["fully_exited_s"]))
        j = min(j, len(t) - 1)
        out["ref_speed_at_full_exit_m_s"] = float(d["speed_m_s"].iloc[j])
        out["ref_z_at_full_exit_bl"] = float(z[j] / bl)
    else:
        out["ref_speed_at_full_exit_m_s"] = out["ref_z_at_full_exit_bl"] = float("nan")
    return out


def write_outputs(result: SimResult, out_dir: str | Path, *, render: bool = False) -> dict[str, Path]:
    """Write ``track.csv``, ``telemetry.csv``, ``metrics.json`` (and ``side.mp4`` with ``render``).

    ``metrics.json`` holds the side-view metrics (the keys of ``trackkit track``)
    plus ``events`` and ``truth`` blocks. Every file is written atomically.

    Examples
    --------
    >>> import tempfile
    >>> from trackkit.config import load_protocol, load_robot
    >>> res = simulate(load_protocol("taps").with_case("uncontrolled"), load_robot())
    >>> sorted(p.name for p in write_outputs(res, tempfile.mkdtemp()).values())
    ['metrics.json', 'telemetry.csv', 'track.csv']
    """
    from trackkit.atomic import write_json
    from trackkit.io.telemetry import write_telemetry
    from trackkit.trial import write_trial

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths = {
        "track": write_trial(result.track, out / "track.csv"),
        "telemetry": write_telemetry(result.telemetry, out / "telemetry.csv"),
    }
    doc = with_definitions(result.metrics) if result.metrics is not None else {}
    doc["events"] = result.events
    doc["truth"] = result.truth
    doc["sim"] = {
        "protocol": result.protocol.name,
        "robot": result.robot.name,
        "seed": result.seed,
        **result.settings,
    }
    write_json(out / "metrics.json", doc)
    paths["metrics"] = out / "metrics.json"
    if render:
        from sim2d.render import render_run

        paths["video"] = render_run(result, out / f"{result.track.meta.view}.mp4")  # side or top
    return paths
