"""The simulator's part of ``trackkit demo``: bundled protocols simulated, and the paper table."""

from __future__ import annotations

from pathlib import Path

RUNS = (
    ("leap", None),
    ("water_exit", None),
    ("water_exit", "surface_start"),
    ("pitch_up", "up60"),
    ("taps", "controlled"),
    ("sine_pivot", "A20_f0.33"),
)


def demo_section(out_dir: Path, *, robot_path: Path | None = None, quiet: bool = True):
    """Simulate the bundled protocols (files in ``out_dir/sim/<run>``) and the paper-reproduction table.

    Run by ``trackkit demo`` (and tested there and in ``tests/test_sim_paper.py``).
    """
    from sim2d.paper import markdown, paper_table, write_paper
    from sim2d.render import plot_runs
    from sim2d.runner import simulate, write_outputs
    from sim2d.sweep import load_run
    from trackkit.report.section import DemoSection
    from trackkit.report.tables import markdown_table, text_table

    out = Path(out_dir) / "sim"
    results = {}
    rows = []
    files: list[Path] = []
    for name, case in RUNS:
        key = name if case is None else f"{name}/{case}"
        protocol, robot = load_run(name, case=case, robot_path=robot_path)
        res = simulate(protocol, robot, seed=0)
        files += list(write_outputs(res, out / key.replace("/", "_")).values())
        results[key] = res
        m, t = res.metrics, res.truth
        rows.append(
            {
                "run": key,
                "duration s": round(res.track.duration_s, 2),
                "leap height BL": m["leap_height_bl"],
                "leap length BL": m["leap_length_bl"],
                "exit speed m/s": m["exit_speed_m_s"],
                "CoM apex BL": t["com_apex_bl"],
                "max speed BL/s": t["max_speed_bl_s"],
            }
        )
    files.append(plot_runs({k: results[k] for k in ("leap", "water_exit", "water_exit/surface_start")},
                           out / "trajectories.png"))  # fmt: skip
    paper = paper_table(robot_path=robot_path, sensitivity=False)  # the ±10 % columns: `trackkit sim paper`
    files += write_paper(paper, out)
    md = "\n\n".join(
        [
            "The bundled protocols run on the simulated robot (`trackkit sim PROTOCOL`): the firmware's "
            "controller in the loop, a simulated MPU-6050, B-series thrust; each run writes `track.csv`, "
            "`telemetry.csv` and `metrics.json` under `sim/`.",
            markdown_table(rows),
            "![trajectories](sim/trajectories.png)",
            "### Simulated vs published (`trackkit sim paper`)",
            markdown(paper),
        ]
    )
    console = text_table(rows) + "\n\n" + text_table(paper["rows_text"])
    summary = {
        "runs": {r["run"]: {k: v for k, v in r.items() if k != "run"} for r in rows},
        "paper": [
            {k: r[k] for k in ("key", "figure", "published", "simulated", "pct_diff", "within_target")}
            for r in paper["rows"]
        ],
    }
    return DemoSection("Simulator (sim2d)", md, console, summary, files)
