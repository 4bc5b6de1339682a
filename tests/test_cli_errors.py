"""The command line names its own options in library errors, and ends an abort with one line."""

from __future__ import annotations

import pickle
from typing import Annotated

import pytest
import typer
from typer.testing import CliRunner

from trackkit.cli.common import OneLineGroup, cli_message, command, option_flags
from trackkit.errors import InputError


def _app() -> typer.Typer:
    app = typer.Typer(cls=OneLineGroup)

    @app.command("align")
    @command
    def align_cmd(
        align: Annotated[str, typer.Option("--align", help="event")] = "auto",
        sync: Annotated[bool, typer.Option("--sync/--no-sync")] = True,
        gate: Annotated[float, typer.Option("--tilt-gate")] = 1.0,
    ) -> None:
        if not sync:
            raise InputError("expected files that share a clock, found none", param="sync", where="a vs b")
        if align == "x":
            raise InputError(f"expected one of ['auto'], found {align!r}", param="event")
        if align == "y":
            raise InputError("expected something, found nothing", param="window_s")
        raise typer.Abort()

    @app.command("other")
    def other() -> None: ...

    return app


@pytest.mark.parametrize(
    "args,line",
    [
        (["--align", "x"], "error: --align: expected one of ['auto'], found 'x'"),  # PARAM_OPTIONS: event
        (["--no-sync"], "error: a vs b: --no-sync: expected files that share a clock, found none"),
        (["--align", "y"], "error: window_s: expected something, found nothing"),  # no option: library name
        (["--tilt-gate", "nan"], "error: --tilt-gate:"),  # the numeric range check names the option too
    ],
)
def test_library_errors_show_the_commands_option(args, line):
    result = CliRunner().invoke(_app(), ["align", *args])
    assert result.exit_code == 2
    assert result.stderr.strip().splitlines()[0].startswith(line), result.stderr


def test_an_abort_is_one_line_and_exit_130():
    # typer's own copy of Click has no Abort: naming click's in the except clause raised AttributeError
    result = CliRunner().invoke(_app(), ["align"])
    assert result.exit_code == 130
    assert result.stderr.strip() == "interrupted by SIGINT: nothing was started", result.stderr


def test_option_flags_reads_the_typer_annotations():
    def cmd(
        rho_kg_m3: Annotated[float, typer.Option("--rho")] = 998.0,
        quiet: Annotated[bool, typer.Option("--quiet", "-q")] = False,
        plain: int = 0,
    ) -> None: ...

    assert option_flags(cmd) == {"rho_kg_m3": ["--rho"], "quiet": ["--quiet"]}


def test_library_message_keeps_its_parameter_name_and_survives_pickling():
    exc = InputError("expected a positive frame rate, found -1", param="fps", where="clip.mp4")
    assert str(exc) == "clip.mp4: fps: expected a positive frame rate, found -1"
    assert cli_message(exc, {"fps": ["--fps"]}) == "clip.mp4: --fps: expected a positive frame rate, found -1"
    back = pickle.loads(pickle.dumps(exc))  # batch jobs raise it in worker processes
    assert (str(back), back.param, back.where) == (str(exc), "fps", "clip.mp4")
    assert cli_message(InputError("plain message"), {"fps": ["--fps"]}) == "plain message"


def test_option_flags_survive_an_annotation_that_cannot_be_evaluated():
    def cmd(x: NotDefinedAnywhere = 1, y: Annotated[int, typer.Option("--why")] = 2) -> None: ...  # noqa: F821

    assert option_flags(cmd) == {}  # no flags known: the library's parameter names stay
