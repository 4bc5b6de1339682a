"""Thin Typer commands: parse, call the library, print or write.

Each module here defines ``register(app)`` that adds its command(s) to the
``trackkit`` app; :func:`build_app` discovers them. No science lives here.
:data:`app` (the console script ``trackkit = "trackkit.cli:app"``) is built on
first use, so importing one command module does not build the whole app.
"""

from __future__ import annotations

import importlib
import pkgutil
from typing import Any

import typer

from trackkit.cli import common
from trackkit.quiet import quiet_process


def build_app() -> typer.Typer:
    """Create the ``trackkit`` Typer app with every command module registered."""
    quiet_process()  # the CLI owns the process: OpenCV's log and numpy's RuntimeWarnings off
    app = typer.Typer(
        name="trackkit",
        cls=common.OneLineGroup,
        help="Experiment data and video tracking for the palm-scale swim-and-breach robot.",
        no_args_is_help=True,
        add_completion=False,
        pretty_exceptions_enable=False,
        rich_markup_mode=None,
        context_settings={"help_option_names": ["-h", "--help"]},
    )
    app.callback()(common.main_callback)
    for info in sorted(pkgutil.iter_modules(__path__), key=lambda m: m.name):
        if info.name == "common":
            continue
        module = importlib.import_module(f"{__name__}.{info.name}")
        register = getattr(module, "register", None)
        if callable(register):
            register(app)
    return app


_APP: list[typer.Typer] = []


def __getattr__(name: str) -> Any:
    """``trackkit.cli.app``: the app, built once on first access."""
    if name == "app":
        if not _APP:
            _APP.append(build_app())
        return _APP[0]
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
