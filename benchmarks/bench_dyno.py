"""Benchmark: a one-hour 80 Hz bollard log (≈290k rows) analysed, and a 200-point diameter sweep.

1. Log: the generator of ``datasets/make_dyno.py`` repeats the ``dyno_bollard``
   protocol for an hour (25 × 145 s, 125 pulses, glitches, drift, inrush).
   Timed: ``read_bench_log`` + ``analyse_log`` end to end (the work of
   ``trackkit dyno`` without the report). Baseline in the same run: plain
   ``pandas.read_csv`` of the same file. Target: well under 2 s. The result is
   checked against the generator's truth (thrust to 0.5 gf, current to 0.03 A).
2. Sweep: ``sweep_rows`` over 200 diameters for Z = 2 and 3 (400 bollard
   points, each with KT, KQ, rpm, torque, thrust, Rn). Baseline in the same
   run: the same 400 points one by one through ``bollard_point``. Target:
   under 0.5 s.
3. The simulator's thrust call, once per physics step for both thrusters on
   the shared bus (``Bus.pair_n``: a Newton step on the bus sag and two table
   lookups, :mod:`trackkit.motor`), with the electric and the nominal model,
   against an empty Python function call; and one ``DriveTable.lookup``.

Medians of repeats. Run: ``python benchmarks/bench_dyno.py [--repeats 5] [--hours 1]``.
"""

from __future__ import annotations

import argparse
import importlib.util
import sys
import tempfile
from pathlib import Path

import numpy as np
import pandas as pd

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from timing import median_time  # noqa: E402

from trackkit.config import Propeller, load_robot  # noqa: E402
from trackkit.dyno import analyse_log  # noqa: E402
from trackkit.io.dyno import read_bench_log  # noqa: E402
from trackkit.motor import Bus, drive_table, robot_drive  # noqa: E402
from trackkit.propeller import bollard_point, sweep_rows  # noqa: E402


def _generator():
    spec = importlib.util.spec_from_file_location("make_dyno", ROOT / "datasets" / "make_dyno.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module
    spec.loader.exec_module(module)
    return module


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--hours", type=float, default=1.0)
    args = parser.parse_args()
    gen = _generator()
    cycles = max(1, round(args.hours * 3600 / 145))
    schedule = gen.protocol_schedule("dyno_bollard", repeats=cycles)
    frame, truth = gen.make_log(1, thrust_gf=78.9, current_a=2.95, schedule=schedule)
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "hour.csv"
        gen.write_log(frame, path)
        size_mb = path.stat().st_size / 1e6

        def analyse():
            return analyse_log(read_bench_log(path), counts_per_gram=gen.COUNTS_PER_GRAM)

        result = analyse()
        t_ours = median_time(analyse, args.repeats)
        t_base = median_time(lambda: pd.read_csv(path), args.repeats)
    thrust = np.array([p.thrust_gf for p in result.pulses])
    current = np.array([p.current_a for p in result.pulses])
    err_t = np.abs(thrust - truth["thrust_gf_pulses"]).max()
    err_i = np.abs(current - truth["current_a_pulses"]).max()
    print(f"log: {len(frame)} rows ({size_mb:.1f} MB), {len(result.pulses)} pulses (truth {truth['pulses']})")
    print(f"  read + analyse      median {t_ours:.3f} s   (target < 2 s)")
    print(f"  pandas.read_csv     median {t_base:.3f} s   (baseline, same file)")
    print(f"  ratio               {t_ours / t_base:.2f} x read_csv")
    print(
        f"  worst pulse error   thrust {err_t:.3f} gf, current {err_i:.4f} A; "
        f"run mean error {abs(thrust.mean() - truth['thrust_gf']):.3f} gf"
    )
    assert len(result.pulses) == truth["pulses"], "pulse count differs from the truth"
    assert abs(thrust.mean() - truth["thrust_gf"]) < 0.5 and abs(current.mean() - truth["current_a"]) < 0.03

    robot = load_robot()
    d = np.linspace(10.0, 30.0, 200)

    def sweep():
        return sweep_rows(d, blades=(2, 3), motor=robot.motor)

    def one_by_one():
        return [bollard_point(Propeller(z, float(x), 0.6, 0.40), robot.motor) for x in d for z in (2, 3)]

    rows = sweep()
    t_sweep = median_time(sweep, args.repeats)
    t_loop = median_time(one_by_one, args.repeats)
    loop = one_by_one()
    worst = max(abs(r["thrust_gf"] - p.thrust_gf) for r, p in zip(rows, loop, strict=True))
    print(f"sweep: 200 diameters x Z = 2, 3 ({len(rows)} bollard points)")
    print(f"  sweep_rows          median {t_sweep * 1000:.2f} ms   (target < 500 ms)")
    print(
        f"  bollard_point loop  median {t_loop * 1000:.2f} ms   "
        f"(baseline, same points; max diff {worst:.1e} gf)"
    )
    print(f"  ratio               {t_sweep / t_loop:.3f} x loop")

    n_calls = 100_000
    rng = np.random.default_rng(0)
    va = rng.uniform(0, 2, n_calls).tolist()
    duty = rng.uniform(0.1, 0.4, n_calls).tolist()

    def empty(v, d, v2, d2):
        return v

    def baseline_calls():
        for v, d in zip(va, duty, strict=True):
            empty(v, d, v, d)

    t_empty = median_time(baseline_calls, args.repeats) / n_calls
    print("simulator thrust, both thrusters on the shared bus, once per physics step")
    for mode in ("electric", "nominal"):
        rob = load_robot(overrides={"supply.thrust_model": mode})
        supply, _ = robot_drive(rob)
        table = drive_table(rob)
        pair = Bus(supply, table).pair_n

        def calls(pair=pair):
            for v, d in zip(va, duty, strict=True):
                pair(v, d, v, d)

        def lookups(lookup=table.lookup):
            for v, d in zip(va, duty, strict=True):
                lookup(d * 16.0, v)

        t_pair = median_time(calls, args.repeats) / n_calls
        t_lookup = median_time(lookups, args.repeats) / n_calls
        print(f"  Bus.pair_n ({mode:8s}) median {t_pair * 1e6:.2f} µs; one lookup {t_lookup * 1e6:.2f} µs")
    print(f"  empty Python call   median {t_empty * 1e6:.2f} µs   (baseline, same arguments)")


if __name__ == "__main__":
    main()
