"""Benchmark: ``trackkit attitude`` over a one-hour 200 Hz IMU recording (720k rows), fresh processes.

The recording is synthetic, in the RepoIMU layout the bundled ``repoimu``
profile reads (``;``-separated, two header rows, m/s² and rad/s, a truth
quaternion): a body swinging ±30° in pitch with noise and a gyro bias, its
sensor axes (y, z, x) of the body.

The target is the command a user runs, so what is timed is a fresh
``python -m trackkit attitude`` process (interpreter start, imports, reading,
filter, reference, JSON), in two forms:

* ``--profile repoimu --reference --skip-s 3 --json``;
* the generic ``--map t=...,ax=...`` form with ``--sep``, ``--header-rows``,
  ``--units`` and ``--axes`` giving the same columns.

Baselines, measured in the same run and interleaved with it (round-robin, so a
load change on a shared machine hits all of them alike): a fresh
``python -c pass`` (interpreter start) and a fresh process that imports pandas
and runs ``pandas.read_csv`` on the same file (reading alone; the ratios are to
it), and one that runs ``numpy.loadtxt`` (the reader's parser for a table of
plain numbers). Each is run ``--repeats`` times (default 7, at least 5) after
one warm-up; the medians of the wall time and of the CPU time (user + system of
the child) are printed, with the ratios to the read_csv process, and the load
average (on a loaded machine the wall times stretch; the ratios hold). The child processes use a bytecode
cache in a temporary folder, as an installed package has one.

Also printed: the library path in this process (``read_imu`` + ``attitude``)
against ``pandas.read_csv`` in this process, and a check that the CLI's
``rmse_deg`` is the library's and that both CLI forms give the same pitch.

Run: ``python benchmarks/bench_attitude.py [--repeats 7] [--hours 1] [--rate-hz 200]``.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import pandas as pd

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

from timing import median_times_interleaved  # noqa: E402

from trackkit.analysis.attitude import attitude, parse_axes  # noqa: E402
from trackkit.config import load_robot  # noqa: E402
from trackkit.control import FilterConfig  # noqa: E402
from trackkit.io.imu import load_profile, read_imu  # noqa: E402

G = 9.80665
#: The target of issue #13 and the margin aimed at (a loaded CI box).
TARGET_S, AIM_S = 2.0, 1.4
MAP = (
    "t=Time (s),qw=Vicon Orientation W,qx=Vicon Orientation X,qy=Vicon Orientation Y,"
    "qz=Vicon Orientation Z,ax=IMU Acceleration X,ay=IMU Acceleration Y,az=IMU Acceleration Z,"
    "gx=IMU Gyroscope X,gy=IMU Gyroscope Y,gz=IMU Gyroscope Z"
)


def make_recording(path: Path, hours: float, rate_hz: float, seed: int = 0) -> int:
    """Write the synthetic recording; returns its row count."""
    from scipy.spatial.transform import Rotation

    rng = np.random.default_rng(seed)
    n = int(round(hours * 3600 * rate_hz))
    t = np.arange(n) / rate_hz
    pitch = 30 * np.sin(2 * np.pi * 0.5 * t) * np.exp(-((t % 60) / 40.0))
    th = np.radians(pitch)
    rate = np.gradient(pitch, t)
    acc_b = np.column_stack([np.sin(th), np.zeros(n), np.cos(th)]) + rng.normal(0, 0.004, (n, 3))
    gyro_b = np.column_stack([np.zeros(n), -rate, np.zeros(n)]) + rng.normal(0, 0.05, (n, 3)) + 0.2
    m = parse_axes("y,z,x")  # body = m @ sensor
    acc_s, gyro_s = acc_b @ m * G, np.radians(gyro_b @ m)
    q = Rotation.from_rotvec(th[:, None] * np.array([0.0, 0.0, 1.0])).as_quat()[:, [3, 0, 1, 2]]
    frame = pd.DataFrame(np.column_stack([t, q, acc_s, gyro_s]))
    head = "Time (s);Vicon Orientation;;;;IMU Acceleration;;;IMU Gyroscope;;;\n;W;X;Y;Z;X;Y;Z;X;Y;Z;\n"
    with open(path, "w") as handle:
        handle.write(head)
        frame.to_csv(handle, sep=";", header=False, index=False, float_format="%.8g")
    return n


def run_child(argv: list[str], env: dict[str, str]) -> tuple[float, float, str]:
    """Run one fresh process; returns (wall s, CPU s of the child, stdout)."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    start = time.perf_counter()
    out = subprocess.run(argv, capture_output=True, text=True, env=env, check=True)
    wall = time.perf_counter() - start
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return wall, cpu, out.stdout


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=7)
    parser.add_argument("--hours", type=float, default=1.0)
    parser.add_argument("--rate-hz", type=float, default=200.0)
    args = parser.parse_args()
    repeats = max(5, args.repeats)
    robot = load_robot()
    cfg = FilterConfig.from_robot(robot)
    prof = load_profile("repoimu")
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "imu.csv"
        n = make_recording(path, args.hours, args.rate_hz)
        size_mb = path.stat().st_size / 1e6

        # --- in this process: the library path against read_csv
        def baseline():
            return pd.read_csv(path, sep=";", skiprows=2, header=None)

        def ours():
            rec = read_imu(path, profile=prof)
            return attitude(rec, cfg=cfg, reference=True, skip_s=3.0)

        baseline()
        res = ours()  # warm-up of both
        lib = median_times_interleaved({"base": baseline, "ours": ours}, repeats)
        t_base, t_ours = lib["base"], lib["ours"]

        # --- fresh processes, interleaved
        env = {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}
        env.update(PYTHONPATH=str(REPO), PYTHONPYCACHEPREFIX=str(Path(tmp) / "pycache"))
        py = sys.executable
        read_code = f"import pandas; pandas.read_csv({str(path)!r}, sep=';', skiprows=2, header=None)"
        loadtxt_code = (
            f"import numpy; numpy.loadtxt({str(path)!r}, delimiter=';', skiprows=2, usecols=range(11))"
        )
        cli = [py, "-m", "trackkit", "attitude", str(path)]
        commands = {
            "python -c pass": [py, "-c", "pass"],
            "pandas.read_csv process": [py, "-c", read_code],
            "numpy.loadtxt process": [py, "-c", loadtxt_code],
            "CLI --profile repoimu": [*cli, "--profile", "repoimu", "--reference", "--skip-s", "3", "--json"],
            "CLI --map": [
                *cli, "--map", MAP, "--sep", ";", "--header-rows", "2", "--units", "accel=m/s2,gyro=rad/s",
                "--axes", "y,z,x", "--reference", "--skip-s", "3", "--json",
            ],
        }  # fmt: skip
        outputs = {name: run_child(argv, env)[2] for name, argv in commands.items()}  # warm-up
        times: dict[str, list[tuple[float, float]]] = {name: [] for name in commands}
        for _ in range(repeats):
            for name, argv in commands.items():
                wall, cpu, _ = run_child(argv, env)
                times[name].append((wall, cpu))

    wall = {k: statistics.median(w for w, _ in v) for k, v in times.items()}
    cpu = {k: statistics.median(c for _, c in v) for k, v in times.items()}
    ref = "pandas.read_csv process"
    print(f"recording: {n} rows ({args.hours:g} h at {args.rate_hz:g} Hz), {size_mb:.1f} MB")
    print(f"load average at the end: {os.getloadavg()[0]:.1f} on {os.cpu_count()} CPUs")
    print(f"\nin this process, {repeats} interleaved rounds, medians:")
    print(f"  pandas.read_csv (baseline):    {t_base:.3f} s")
    print(f"  read_imu + attitude:           {t_ours:.3f} s   ratio {t_ours / t_base:.2f}")
    print(f"\nfresh processes, {repeats} interleaved rounds, medians (wall / CPU user+sys):")
    for name in commands:
        print(
            f"  {name:26s} wall {wall[name]:6.3f} s  ({wall[name] / wall[ref]:4.2f}x read_csv)   "
            f"CPU {cpu[name]:6.3f} s  ({cpu[name] / cpu[ref]:4.2f}x)"
        )
    for name in ("CLI --profile repoimu", "CLI --map"):
        if n < 720_000:
            print(f"  {name}: the {TARGET_S:g} s target is for 720k rows (--hours 1), not {n}")
            continue
        verdict = "holds" if wall[name] < TARGET_S else "MISSES"
        print(f"  {name}: target < {TARGET_S:g} s {verdict}; aim <= {AIM_S:g} s: {wall[name] <= AIM_S}")
    s = res.summary
    prof_out, map_out = json.loads(outputs["CLI --profile repoimu"]), json.loads(outputs["CLI --map"])
    print(
        f"\ncheck: samples {s['samples']}, rmse_deg {s['rmse_deg']:.6f} (library), "
        f"{prof_out['rmse_deg']:.6f} (--profile), {map_out['rmse_deg']:.6f} (--map)"
    )
    assert s["samples"] == n == prof_out["samples"] == map_out["samples"]
    assert prof_out["rmse_deg"] == s["rmse_deg"] == map_out["rmse_deg"], "the CLI forms must agree"
    assert prof_out["pitch_deg_max"] == map_out["pitch_deg_max"]
    assert s["rmse_deg"] < 1.0, s["rmse_deg"]


if __name__ == "__main__":
    main()
