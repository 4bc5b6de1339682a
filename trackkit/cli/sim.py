"""``trackkit sim``: run a protocol on the simulated robot (sim2d), a sweep, or the paper table."""

from __future__ import annotations

from typing import Annotated

import typer

from trackkit.cli.common import JsonOpt, OutOpt, QuietOpt, RobotOpt, command, parse_sets, print_json, progress
from trackkit.errors import InputError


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
    from trackkit.report.sim import run_document, run_text

    if render and out is None:
        raise InputError("--render: expected --out DIR for the video, found no --out")
    proto, rob = load_run(protocol, case=case, robot_path=robot, sets=sets)
    result = simulate(proto, rob, seed=seed)
    if out is not None:
        write_outputs(result, out, render=render)
    if json:
        print_json(run_document(result, case))
        return
    typer.echo(run_text(result, case, out=out, render=render))


def _sweep(protocol, case, robot, sets, seed, spec, jobs, out, json, quiet) -> None:
    from sim2d.sweep import parse_sweep, run_sweep
    from trackkit.report.sim import sweep_document, sweep_failure, sweep_text, write_sweep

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
    doc = sweep_document(protocol, case, key, rows)
    if out is not None:
        write_sweep(doc, out)
    if json:
        print_json(doc)
    else:
        typer.echo(sweep_text(doc))
    failure = sweep_failure(doc)
    if failure:
        typer.echo(f"error: {failure}", err=True)
        raise typer.Exit(code=1)


def _paper(robot, sets, seed, out, json, quiet) -> None:
    from sim2d.paper import paper_table, write_paper
    from trackkit.report.sim import paper_text

    result = paper_table(robot_path=robot, sets=sets, seed=seed, quiet=quiet)
    if out is not None:
        write_paper(result, out)
    if json:
        print_json(result)
        return
    typer.echo(paper_text(result))
