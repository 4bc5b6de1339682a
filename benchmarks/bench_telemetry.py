"""Benchmark: load a one-hour ≈70 Hz telemetry log (≈250k rows) and replay it through the firmware.

Prints the median of repeats for ``read_telemetry`` + ``replay`` against a
baseline measured in the same run (plain ``pandas.read_csv`` of the same file),
and checks the replay against the log (the log is written by stepping the same
filter, so the replayed estimate must match it to the logged precision).

Run: ``python benchmarks/bench_telemetry.py [--repeats 5] [--hours 1]``.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path

import numpy as np
import pandas as pd

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from timing import median_time

from trackkit.analysis.replay import replay  # noqa: E402
from trackkit.config import load_robot  # noqa: E402
from trackkit.control import run_firmware  # noqa: E402
from trackkit.io.telemetry import read_telemetry, write_telemetry  # noqa: E402


def make_log(path: Path, hours: float, seed: int = 0) -> int:
    """A long swinging log: jittered 70 Hz clock, noisy IMU, firmware outputs from the array driver."""
    rng = np.random.default_rng(seed)
    n = int(hours * 3600 * 70)
    t_ms = np.cumsum(rng.integers(11, 18, n))
    t = t_ms / 1000.0
    pitch = 15 * np.sin(2 * np.pi * 0.33 * t) + 5 * np.sin(2 * np.pi * 0.05 * t)
    rate = np.gradient(pitch, t)
    th = np.radians(pitch)
    raw = np.column_stack(
        [16384 * np.sin(th), np.zeros(n), 16384 * np.cos(th), np.zeros(n), -131 * rate, np.zeros(n)]
    )
    raw = np.clip(np.round(raw + rng.normal(0, [40, 40, 40, 5, 5, 5], raw.shape)), -32768, 32767)
    ref = 15 * np.sin(2 * np.pi * 0.33 * t)
    robot = load_robot()
    tr = run_firmware(t, raw, ref, robot, base_duty_pct=12.0)
    frame = pd.DataFrame(raw.astype(int), columns=["ax", "ay", "az", "gx", "gy", "gz"])
    frame.insert(0, "t_ms", t_ms)
    frame["pwm_top"], frame["pwm_bot"], frame["pwm_rud"] = tr.duty_top_pct, tr.duty_bot_pct, 0.0
    frame["phase"] = "SINE"
    frame["pitch_est"], frame["pitch_ref"], frame["u"] = tr.pitch_est_deg, ref, tr.u
    write_telemetry(frame, path)
    return n


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--hours", type=float, default=1.0)
    args = parser.parse_args()
    robot = load_robot()
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "hour.csv"
        n = make_log(path, args.hours)
        size_mb = path.stat().st_size / 1e6
        baseline = median_time(lambda: pd.read_csv(path), args.repeats)
        load = median_time(lambda: read_telemetry(path, robot), args.repeats)
        trial = read_telemetry(path, robot)
        rep = median_time(lambda: replay(trial, robot), args.repeats)
        total = median_time(lambda: replay(read_telemetry(path, robot), robot), args.repeats)
        result = replay(trial, robot)
    print(f"log: {n} rows, {size_mb:.1f} MB ({args.hours:g} h at ~70 Hz); median of {args.repeats} repeats")
    print(f"  pandas.read_csv (baseline) : {baseline:.3f} s")
    print(f"  read_telemetry             : {load:.3f} s  ({load / baseline:.2f}x baseline)")
    print(f"  replay (filter + PID)      : {rep:.3f} s  ({rep / baseline:.2f}x baseline)")
    print(f"  load + replay              : {total:.3f} s  ({total / baseline:.2f}x baseline; target < 2 s)")
    print(
        f"  replay vs log: pitch_est max diff {result['pitch_est_max_diff_deg']:.2e} deg, "
        f"u max diff {result['u_max_diff']:.2e}"
    )


if __name__ == "__main__":
    main()
