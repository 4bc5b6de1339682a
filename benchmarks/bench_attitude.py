"""Benchmark: ``trackkit attitude`` over a one-hour 200 Hz IMU recording (720k rows).

The recording is synthetic, in the RepoIMU layout the bundled ``repoimu``
profile reads (``;``-separated, two header rows, m/s² and rad/s, a truth
quaternion): a body swinging ±30° in pitch with noise and a gyro bias, its
sensor axes (y, z, x) of the body. Prints the median of repeats for the
library path of the command (``read_imu`` + ``attitude`` with the reference)
against a baseline measured in the same run (plain ``pandas.read_csv`` of the
same file), the end-to-end CLI time once (``--json``, interpreter start
included), and checks the result (RMSE against the truth).

Run: ``python benchmarks/bench_attitude.py [--repeats 5] [--hours 1] [--rate-hz 200]``.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import pandas as pd

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

from timing import median_time  # noqa: E402

from trackkit.analysis.attitude import attitude, parse_axes  # noqa: E402
from trackkit.config import load_robot  # noqa: E402
from trackkit.control import FilterConfig  # noqa: E402
from trackkit.io.imu import load_profile, read_imu  # noqa: E402

G = 9.80665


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


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--hours", type=float, default=1.0)
    parser.add_argument("--rate-hz", type=float, default=200.0)
    args = parser.parse_args()
    robot = load_robot()
    cfg = FilterConfig.from_robot(robot)
    prof = load_profile("repoimu")
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "imu.csv"
        n = make_recording(path, args.hours, args.rate_hz)
        size_mb = path.stat().st_size / 1e6

        def baseline():
            return pd.read_csv(path, sep=";", skiprows=2, header=None)

        def ours():
            rec = read_imu(path, profile=prof)
            return attitude(rec, cfg=cfg, reference=True, skip_s=3.0)

        baseline()
        res = ours()  # warm-up of both
        t_base = median_time(baseline, args.repeats)
        t_ours = median_time(ours, args.repeats)
        env = {**os.environ, "PYTHONPATH": str(REPO)}
        start = time.perf_counter()
        out = subprocess.run(
            [sys.executable, str(REPO / "cli.py"), "attitude", str(path), "--profile", "repoimu",
             "--reference", "--skip-s", "3", "--json"],
            capture_output=True, text=True, env=env, check=True,
        )  # fmt: skip
        t_cli = time.perf_counter() - start
        cli = json.loads(out.stdout)
    print(f"recording: {n} rows ({args.hours:g} h at {args.rate_hz:g} Hz), {size_mb:.1f} MB")
    print(f"pandas.read_csv (baseline):     median {t_base:.3f} s over {args.repeats}")
    print(f"read_imu + attitude (--json):   median {t_ours:.3f} s over {args.repeats}")
    print(f"ratio ours / read_csv:          {t_ours / t_base:.2f}")
    print(f"CLI end to end (one run):       {t_cli:.3f} s (interpreter start and imports included)")
    s = res.summary
    print(f"check: samples {s['samples']}, rmse_deg {s['rmse_deg']:.4f}, CLI rmse_deg {cli['rmse_deg']:.4f}")
    assert s["samples"] == n == cli["samples"]
    assert s["rmse_deg"] < 1.0, s["rmse_deg"]


if __name__ == "__main__":
    main()
