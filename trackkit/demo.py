"""The newcomer's demo: run every capability on the bundled sample data.

Each capability contributes a :class:`DemoSection`; :func:`run_demo` runs them
in order, writes ``report.md`` and ``summary.json`` into the output folder and
returns the sections.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from pathlib import Path

from sim2d import report as sim_report
from trackkit.atomic import write_json, write_text
from trackkit.config import bundled_protocols, load_robot
from trackkit.errors import InputError
from trackkit.report import compare as compare_report
from trackkit.report import dyno as dyno_report
from trackkit.report import telemetry as telemetry_report
from trackkit.report import track as track_report
from trackkit.report.html import write_index
from trackkit.report.section import DemoSection
from trackkit.report.tables import markdown_table, text_table
from trackkit.summary import protocol_summary, robot_summary


def config_section(out_dir: Path, *, robot_path: Path | None = None, quiet: bool = True) -> DemoSection:
    """Load and validate the bundled robot and every bundled protocol."""
    robot = load_robot(robot_path)
    rsum = robot_summary(robot)
    rows = [protocol_summary(p) for p in bundled_protocols()]
    robot_rows = [{"field": k, "value": v} for k, v in rsum.items() if k != "source"]
    md = (
        f"Robot config `{robot.name}` ({rsum['source']}) and {len(rows)} bundled protocols, "
        "all validated.\n\n" + markdown_table(robot_rows) + "\n\n" + markdown_table(rows)
    )
    console = (
        f"Robot: {robot.name} — {rsum['length_mm']:g} mm, {rsum['mass_g']:g} g, "
        f"{rsum['propeller']}\n\n" + text_table(rows)
    )
    return DemoSection("Robot and protocols", md, console, {"robot": rsum, "protocols": rows})


#: Said at the top of every demo report.
SYNTHETIC_NOTICE = (
    "All bundled sample data is synthetic, made by the generator scripts in `datasets/` with known "
    'ground truth — including the "measured" leap, which is a simulation with perturbed parameters '
    "and tracking noise, not a recording of the robot."
)

#: The demo's steps, in order. Each takes the output folder and keyword options.
SECTIONS: list[Callable[..., DemoSection]] = [
    config_section,
    telemetry_report.demo_section,
    dyno_report.demo_section,
    sim_report.demo_section,
    compare_report.demo_section,
    track_report.demo_section,
]


def run_demo(
    out_dir: str | Path = "demo-out",
    *,
    robot_path: Path | None = None,
    quiet: bool = True,
    echo: Callable[[str], None] | None = None,
) -> list[DemoSection]:
    """Run every demo section and write ``index.html``, ``report.md`` and ``summary.json``.

    A section that raises is reported as failed (its ``error`` set) and the
    others still run.

    Parameters
    ----------
    out_dir : path-like
        Output folder (created).
    robot_path : path-like, optional
        Robot config override.
    quiet : bool
        No progress bars.
    echo : callable, optional
        Receives each section's console text as it finishes.

    Examples
    --------
    The full demo takes a while; ``tests/test_demo.py`` runs it (``-m slow``).

    >>> import tempfile
    >>> sections = run_demo(tempfile.mkdtemp())  # doctest: +SKIP
    >>> sections[0].title  # doctest: +SKIP
    'Robot and protocols'
    """
    load_robot(robot_path)  # a bad --robot is the user's input error: fail before writing anything
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    sections = []
    timings = {}
    for step in SECTIONS:
        start = time.perf_counter()
        try:
            section = step(out, robot_path=robot_path, quiet=quiet)
        except InputError:
            raise
        except Exception as exc:  # one broken section must not hide the others' results
            first = str(exc).strip().splitlines()[0] if str(exc).strip() else ""
            error = f"{type(exc).__name__}: {first}"
            name = getattr(step, "__name__", str(step))
            section = DemoSection(name, f"**This section failed:** `{error}`", error, {"error": error})
            section.error = error
        timings[section.title] = round(time.perf_counter() - start, 3)
        sections.append(section)
        if echo is not None:
            echo(f"== {section.title} ==\n{section.console or section.markdown}\n")
    report = ["# trackkit demo report", "", SYNTHETIC_NOTICE, ""]
    for section in sections:
        report += [f"## {section.title}", "", section.markdown, ""]
    write_text(out / "report.md", "\n".join(report))
    failed = {s.title: s.error for s in sections if s.error}
    write_json(
        out / "summary.json",
        {
            "sections": {s.title: s.summary for s in sections},
            "timings_s": timings,
            "total_s": round(sum(timings.values()), 3),
            "failed": failed,
        },
    )
    write_index(out, sections, timings_s=timings, failed=failed, notice=SYNTHETIC_NOTICE)
    return sections
