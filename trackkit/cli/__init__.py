"""Thin Typer commands: parse, call the library, print or write.

Each module here defines ``register(app)`` that adds its command(s) to the
``trackkit`` app; :func:`build_app` discovers them. No science lives here.
"""

from __future__ import annotations

import importlib
import pkgutil

import typer


def build_app() -> typer.Typer:
    """Create the ``trackkit`` Typer app with every command module registered."""
    from trackkit.cli import common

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
