"""``trackkit sim``: run a protocol on the simulated robot (sim2d), a sweep, or the paper table."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from trackkit.atomic import atomic_path, write_json
from trackkit.cli.common import JsonOpt, OutOpt, QuietOpt, RobotOpt, command, parse_sets, print_json, progress
from trackkit.errors import InputError

ROW_KEYS = (
    "leap_height_bl",
    "leap_length_bl",
    "exit_speed_m_s",
    "exit_angle_deg",
    "flight_time_s",
    "max_speed_bl_s",
    "pitch_at_exit_deg",
)


def register(app: typer.Typer) -> None:
    app.command("sim")(sim)


@command
def sim(
    protocol: Annotated[
        str,
        typer.Argument(help="Bundled protocol name or TOML file; 'paper' runs the paper-reproduction table."),
    ],
    case: Annotated[str | None, typer.Option("--case", help="Named case of the protocol.")] = None,
    robot: RobotOpt = None,
    set_: Annotated[
        list[str] | None,
        typer.Option(
            "--set",
            help="KEY=VALUE; phase./initial./protocol. keys go to the protocol, others to the robot.",
        ),
    ] = None,
    seed: Annotated[int, typer.Option("--seed", min=0, help="IMU noise/bias seed (>= 0).")] = 0,
    sweep: Annotated[
        str | None, typer.Option("--sweep", help="KEY=START:STOP:STEP: one run per value, in parallel.")
    ] = None,
    jobs: Annotated[int | None, typer.Option("--jobs", help="Worker processes for --sweep.")] = None,
    render: Annotated[bool, typer.Option("--render", help="Also write side.mp4.")] = False,
    out: OutOpt = None,
    json: JsonOpt = False,
    quiet: QuietOpt = False,
) -> None:
    """Simulate a protocol: track.csv, telemetry.csv (14-field log), metrics.json [, side.mp4].

    Without ``--out`` the metrics are printed. ``--sweep`` writes ``sweep.csv`` and
    ``sweep.json`` (one row per value) into ``--out``. ``trackkit sim paper``
    simulates the bundled protocols with the default robot and writes the
    simulated-vs-published table (``paper.md``, ``paper.json``) into ``--out``.
    """
    from sim2d.sweep import load_run

    sets = parse_sets(set_)
    if protocol == "paper":
        if sweep or case or render:
            raise InputError("paper: expected no --sweep, --case or --render with the paper table")
        return _paper(robot, sets, seed, out, json, quiet)
    if sweep:
        if render:
            raise InputError("--sweep: expected no --render (one video per run is not written in sweeps)")
        return _sweep(protocol, case, robot, sets, seed, sweep, jobs, out, json, quiet)
    from sim2d.runner import simulate, write_outputs
    from trackkit.results import with_definitions

    if render and out is None:
        raise InputError("--render: expected --out DIR for the video, found no --out")
    proto, rob = load_run(protocol, case=case, robot_path=robot, sets=sets)
    result = simulate(proto, rob, seed=seed)
    if out is not None:
        write_outputs(result, out, render=render)
    doc = {
        "protocol": proto.name,
        "case": case,
        "metrics": with_definitions(result.metrics) if result.metrics is not None else {},
        "events": result.events,
        "truth": result.truth,
    }
    if json:
        print_json(doc)
        return
    from trackkit.report.tables import text_table

    rows = [{"metric": k, "value": _fmt(v)} for k, v in (result.metrics or {}).items()]
    rows += [{"metric": f"truth.{k}", "value": _fmt(v)} for k, v in result.truth.items()]
    typer.echo(f"sim {proto.name}" + (f" [{case}]" if case else "") + f", {result.track.duration_s:.2f} s")
    typer.echo(text_table(rows))
    phases = ", ".join(f"{n}@{t:.2f}s" for n, t in result.events["phases"])
    typer.echo(f"phases: {phases}")
    if out is not None:
        video = f", {result.track.meta.view}.mp4" if render else ""
        typer.echo(f"wrote {out}/track.csv, telemetry.csv, metrics.json{video}")


def _fmt(value: object) -> str:
    if isinstance(value, float):
        return "nan" if value != value else f"{value:.4g}"
    return str(value)


def _sweep(protocol, case, robot, sets, seed, spec, jobs, out, json, quiet) -> None:
    from sim2d.sweep import parse_sweep, run_sweep
    from trackkit.report.tables import text_table

    key, values = parse_sweep(spec)
    if jobs is not None and jobs < 1:
        raise InputError(f"--jobs: expected >= 1, found {jobs}")
    bar = progress(iter(range(len(values))), total=len(values), label="sweep", quiet=quiet)

    def tick() -> None:
        next(bar, None)

    rows = run_sweep(
        protocol, key, values, case=case, robot_path=robot, sets=sets, seed=seed, jobs=jobs, on_done=tick,
    )  # fmt: skip
    for _ in bar:  # close the bar
        pass
    if out is not None:
        import pandas as pd

        Path(out).mkdir(parents=True, exist_ok=True)
        with atomic_path(Path(out) / "sweep.csv") as tmp:
            pd.DataFrame(rows).to_csv(tmp, index=False)
    doc = {"protocol": str(protocol), "case": case, "key": key, "rows": rows}
    if out is not None:
        write_json(Path(out) / "sweep.json", doc)
    if json:
        print_json(doc)
    else:
        ok = next((r for r in rows if r.get("status") != "failed"), {})
        if "leap_height_bl" in ok or not ok:
            shown = list(ROW_KEYS)
        else:  # a top-view (horizontal-plane) run: its own metrics
            skip = {key, "status", "error"}
            shown = [k for k in ok if k not in skip and not k.startswith("truth_")]
        cols = (key, *shown, "status")
        typer.echo(text_table([{c: _fmt(r.get(c)) for c in cols} for r in rows]))
    failed = [r for r in rows if r.get("status") == "failed"]
    if failed:
        first = failed[0]
        typer.echo(
            f"error: {len(failed)} of {len(rows)} sweep values failed ({key} = "
            f"{', '.join(_fmt(r[key]) for r in failed)}); the first: {first['error']}",
            err=True,
        )
        raise typer.Exit(code=1)


def _paper(robot, sets, seed, out, json, quiet) -> None:
    from sim2d.paper import paper_table, write_paper

    result = paper_table(robot_path=robot, sets=sets, seed=seed, quiet=quiet)
    if out is not None:
        write_paper(result, out)
    if json:
        print_json(result)
        return
    from trackkit.report.tables import text_table

    typer.echo(text_table(result["rows_text"]))
    for note in result["notes"]:
        typer.echo(f"- {note}")
