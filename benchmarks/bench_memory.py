"""Benchmark: peak memory of reading a long telemetry log, against the file's size.

Writes a long log (``--hours`` at the ≈70 Hz BLE rate, or ``--rate-hz``), then in a
fresh process per reader measures the peak resident memory the read adds (the
kernel's high-water mark ``VmHWM`` after the read minus the one after the imports),
for ``read_telemetry`` and, as the baseline in the same run, a plain
``pandas.read_csv`` of the same file. The target is a read that adds at most 4x
the file size.

Run: ``python benchmarks/bench_memory.py [--hours 1] [--rate-hz 500]``.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

_PROBE = """
import sys
sys.path.insert(0, {repo!r})
import numpy, pandas
from trackkit.config import load_robot
from trackkit.io.telemetry import read_telemetry

def hwm():
    for line in open("/proc/self/status"):
        if line.startswith("VmHWM:"):
            return int(line.split()[1]) * 1024

robot = load_robot()
base = hwm()
if {which!r} == "read_csv":
    frame = pandas.read_csv({path!r})
else:
    trial = read_telemetry({path!r}, robot=robot)
print(hwm() - base)
"""


def peak_bytes(path: Path, which: str) -> int:
    code = _PROBE.format(repo=str(Path(__file__).resolve().parent.parent), path=str(path), which=which)
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    return int(out.stdout.strip().splitlines()[-1])


def main() -> None:
    from bench_telemetry import make_log

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--hours", type=float, default=1.0)
    parser.add_argument("--rate-hz", type=float, default=70.0, help="log rate (the on-board log is ~25 Hz)")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "long.csv"
        rows = make_log(path, args.hours * args.rate_hz / 70.0)
        size = path.stat().st_size
        print(f"log: {rows} rows, {size / 1e6:.1f} MB")
        for which in ("read_csv", "read_telemetry"):
            peak = peak_bytes(path, which)
            print(f"{which:15s} adds {peak / 1e6:7.1f} MB peak = {peak / size:4.2f}x the file")


if __name__ == "__main__":
    main()
