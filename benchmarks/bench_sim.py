"""sim2d speed: real-time factor of a leap, cost per physics step vs bare Pymunk, a 200-run sweep.

Run: ``python benchmarks/bench_sim.py [--runs 200] [--jobs 2]``. Prints medians.
The default robot: drag build-up, tether, interpolated events and the thrusters
of ``[supply]`` all included.

* Real-time factor (simulated seconds per wall second) of the bundled ``leap``
  and of a 5 s leap (first cruise lengthened), metrics included; targets: a 5 s
  trial in < 0.1 s, RTF >= 50. Also by the process's CPU time, which other load
  on a shared machine leaves alone (wall / CPU above 1 shows that load).
* Cost per physics step of the whole run (forces, IMU, firmware, logging) against
  the engine's floor measured in the same run: bare ``space.step`` of the same
  body (same mass, moment, centre of gravity, step) with Pymunk's own velocity
  update.
* The yaw degree of freedom's share (:mod:`sim2d.yaw`, on in every free-mount run):
  the 5 s trial against the same trial with the yaw hook detached, same run.
* A parameter sweep of ``--runs`` leaps in ``--jobs`` processes; target: 200 runs
  in < 60 s on 2 cores.
"""

from __future__ import annotations

import argparse
import statistics
import time

import pymunk
from timing import median_time

from sim2d.runner import simulate
from sim2d.sweep import run_sweep
from sim2d.thrusters import propeller_thrust
from sim2d.world import World
from trackkit.config import load_protocol, load_robot


def bare_step_us(robot, dt_s: float, steps: int) -> float:
    """Median µs per space.step of the same body with Pymunk's own integrator (no forces)."""
    world = World(robot, propeller_thrust(robot))  # same mass properties
    space = pymunk.Space()
    body = pymunk.Body(world.body.mass, world.body.moment)
    body.center_of_gravity = world.body.center_of_gravity
    body.velocity = (1.0, 0.5)
    space.add(body)

    def loop():
        for _ in range(steps):
            space.step(dt_s)

    return median_time(loop, 5) / steps * 1e6


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=200)
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--repeats", type=int, default=7)
    args = parser.parse_args()

    robot = load_robot()
    leap = load_protocol("leap")
    leap5 = load_protocol("leap", overrides={"phase.CRUISE.duration_s": 2.7})
    simulate(leap, robot)  # warm caches (thrust table, submergence table)

    res = simulate(leap, robot)
    res5 = simulate(leap5, robot)
    dur, dur5 = res.track.duration_s, res5.track.duration_s
    t_leap = median_time(lambda: simulate(leap, robot), args.repeats)
    t_leap5 = median_time(lambda: simulate(leap5, robot), args.repeats)
    t_nometrics = median_time(lambda: simulate(leap5, robot, metrics=False), args.repeats)
    cpu5 = []  # the process's own CPU time: what the other processes on a shared machine do not change
    for _ in range(args.repeats):
        start = time.process_time()
        simulate(leap5, robot)
        cpu5.append(time.process_time() - start)
    c_leap5 = statistics.median(cpu5)
    import sim2d.runner as runner_module

    attach = runner_module.YawHook.for_world
    runner_module.YawHook.for_world = classmethod(lambda cls, *a, **k: None)
    try:
        t_noyaw = median_time(lambda: simulate(leap5, robot, metrics=False), args.repeats)
    finally:
        runner_module.YawHook.for_world = attach
    steps5 = round(dur5 / res5.settings["physics_dt_s"])
    ours_us = t_nometrics / steps5 * 1e6
    floor_us = bare_step_us(robot, res5.settings["physics_dt_s"], steps5)

    print(
        f"leap ({dur:.2f} s simulated): {t_leap * 1000:.1f} ms median -> real-time factor {dur / t_leap:.0f}"
    )
    print(
        f"5 s leap ({dur5:.2f} s): {t_leap5 * 1000:.1f} ms median -> real-time factor {dur5 / t_leap5:.0f} "
        f"(target: < 100 ms, RTF >= 50)"
    )
    print(
        f"5 s leap, CPU time of this process: {c_leap5 * 1000:.1f} ms median -> CPU real-time factor "
        f"{dur5 / c_leap5:.0f} (wall / CPU {t_leap5 / c_leap5:.2f}: above 1, other load on the machine)"
    )
    print(
        f"per physics step (dt {res5.settings['physics_dt_s'] * 1000:g} ms, {steps5} steps, no metrics): "
        f"{ours_us:.1f} us vs bare pymunk space.step {floor_us:.2f} us -> {ours_us / floor_us:.0f}x the floor"
    )

    print(
        f"yaw degree of freedom: 5 s trial {t_nometrics * 1000:.1f} ms with it, {t_noyaw * 1000:.1f} ms "
        f"without (x{t_nometrics / t_noyaw:.2f})"
    )

    values = [round(0.9 + 0.2 * i / (args.runs - 1), 6) for i in range(args.runs)]
    start = time.perf_counter()
    rows = run_sweep("leap", "hydro.thrust_scale", values, jobs=args.jobs)
    t_sweep = time.perf_counter() - start
    print(
        f"sweep: {len(rows)} leaps in {args.jobs} processes: {t_sweep:.1f} s "
        f"({t_sweep / len(rows) * 1000:.0f} ms per run; target: 200 in < 60 s)"
    )


if __name__ == "__main__":
    main()
