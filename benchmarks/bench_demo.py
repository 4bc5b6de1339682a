"""Wall time of ``trackkit demo`` (the whole command, a fresh process) against its 2-minute budget.

Runs ``python -m trackkit demo --out <tmp> --quiet`` ``REPEATS`` times, prints the
median wall time, its ratio to the budget, and the median time of every section
(from ``summary.json``). The baseline measured in the same run is the bare
start-up of the command (``python -m trackkit --help``), so the ratio of the two shows
what the demo itself costs.

Run: ``python benchmarks/bench_demo.py`` (about a minute).
"""

from __future__ import annotations

import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
REPEATS = 3
BUDGET_S = 120.0


def wall(args: list[str]) -> float:
    start = time.perf_counter()
    subprocess.run([sys.executable, "-m", "trackkit", *args], cwd=REPO, check=True, capture_output=True)
    return time.perf_counter() - start


def main() -> None:
    startup = statistics.median(wall(["--help"]) for _ in range(REPEATS))
    totals, sections = [], {}
    for _ in range(REPEATS):
        with tempfile.TemporaryDirectory() as tmp:
            totals.append(wall(["demo", "--out", tmp, "--quiet"]))
            summary = json.loads((Path(tmp) / "summary.json").read_text())
            for title, seconds in summary["timings_s"].items():
                sections.setdefault(title, []).append(seconds)
    total = statistics.median(totals)
    print(f"trackkit demo, median of {REPEATS}, {os.cpu_count()} CPUs")
    print(f"  start-up (trackkit --help)  {startup:6.2f} s")
    print(
        f"  demo, whole command         {total:6.2f} s   {total / startup:5.1f}x start-up, "
        f"{total / BUDGET_S:.2f} of the {BUDGET_S:.0f} s budget"
    )
    for title, values in sections.items():
        print(f"    {title:45s} {statistics.median(values):6.2f} s")


if __name__ == "__main__":
    main()
