"""Conventions shared by every command: errors, JSON, progress, options.

* Bad input (:class:`~trackkit.errors.InputError`) ends with one line on stderr
  and exit status 2, no traceback.
* An unexpected internal error prints a short message and a hint to rerun with
  ``--debug`` for the traceback (exit status 1).
* ``--json`` prints the machine-readable result to stdout.
* Progress bars go to stderr, only on a terminal and never with ``--quiet``.
* Ctrl-C (SIGINT) and SIGTERM end a command with one line saying what was kept,
  ``interrupted by SIGINT: ...``, and exit status 130 or 143. Outputs are atomic,
  so every file already written is complete and none is left half-written.
* A file the command cannot read or write (permissions, a folder where a file
  is expected, ...) is bad input: one line, exit status 2.
* Click's own usage errors (an unknown option, a missing argument) are folded to
  one line too (:class:`OneLineGroup`).
"""

from __future__ import annotations

import functools
import glob
import importlib
import inspect
import os
import signal
import sys
import traceback
from collections.abc import Callable, Iterable, Iterator
from pathlib import Path
from typing import Annotated, Any, TypeVar

import typer

from trackkit.atomic import to_json
from trackkit.errors import InputError, Interrupted

F = TypeVar("F", bound=Callable[..., Any])
T = TypeVar("T")

_STATE = {"debug": False}

# Reusable option annotations, so every command spells its options the same way.
JsonOpt = Annotated[bool, typer.Option("--json", help="Print the result as JSON on stdout.")]
OutOpt = Annotated[
    Path | None,
    typer.Option(
        "--out", help="Write result files (figures, report) to this folder.",
        callback=lambda v: check_out_dir(v)
    ),
]
QuietOpt = Annotated[bool, typer.Option("--quiet", "-q", help="No progress bar.")]
RobotOpt = Annotated[
    Path | None,
    typer.Option("--robot", help="Robot config TOML (default: the bundled paper robot)."),
]


def main_callback(
    debug: Annotated[
        bool, typer.Option("--debug", help="Show the full traceback of internal errors.")
    ] = False,
) -> None:
    """Experiment data and video tracking for the palm-scale swim-and-breach robot."""
    _STATE["debug"] = debug or os.environ.get("TRACKKIT_DEBUG") == "1"


def fail(message: str) -> typer.Exit:
    """Print a one-line input error to stderr and return the exit to raise."""
    typer.echo(f"error: {' '.join(str(message).split())}", err=True)
    return typer.Exit(code=2)


#: Library parameters that the commands' options spell differently (parameter -> option).
PARAM_OPTIONS: dict[str, str] = {
    "band_deg": "--band",
    "event": "--align",
    "freq_hz": "--freq",
    "hold_s": "--hold",
    "mapping": "--map",
    "overrides": "--set",
    "sets": "--set",
    "sync": "--no-sync",
    "which": "--motor",
}


def cli_message(exc: InputError, flags: dict[str, list[str]]) -> str:
    """The error line for the terminal: the option that set the bad value, in place of the parameter.

    The library names the parameter (:attr:`InputError.param`, e.g. ``event``); the
    command names its option for it (``--align``): the one :data:`PARAM_OPTIONS`
    gives, or the option of the same Python name. ``flags`` maps the command's
    parameters to their options (:func:`option_flags`). A parameter the command
    has no option for keeps its library name.

    Examples
    --------
    >>> exc = InputError("expected one of ['auto', 'start'], found 'x'", param="event")
    >>> cli_message(exc, {"align": ["--align"]})
    "--align: expected one of ['auto', 'start'], found 'x'"
    >>> cli_message(exc, {"out": ["--out"]})
    "event: expected one of ['auto', 'start'], found 'x'"
    """
    if exc.param is None:
        return str(exc)
    alias = PARAM_OPTIONS.get(exc.param)
    if any(alias in options for options in flags.values()):
        return exc.naming(str(alias))
    if exc.param in flags:
        return exc.naming(flags[exc.param][0])
    return str(exc)


def option_flags(func: Callable[..., Any]) -> dict[str, list[str]]:
    """A command's parameters and their long options, from its Typer annotations.

    Examples
    --------
    >>> def cmd(align: Annotated[str, typer.Option("--align", help="event")] = "auto",
    ...         sync: Annotated[bool, typer.Option("--sync/--no-sync")] = True): ...
    >>> option_flags(cmd)
    {'align': ['--align'], 'sync': ['--sync', '--no-sync']}
    """
    flags: dict[str, list[str]] = {}
    try:
        params = inspect.signature(func, eval_str=True).parameters
    except (NameError, TypeError, SyntaxError):  # an annotation only a type checker can read
        params = inspect.signature(func).parameters
    for name, param in params.items():
        found = [*getattr(param.annotation, "__metadata__", ()), param.default]
        info = next((m for m in found if isinstance(m, typer.models.OptionInfo)), None)
        if info is None:
            continue
        # In an Annotated option the first declaration sits where a default would (Typer's convention).
        given = [info.default] if isinstance(info.default, str) else []
        decls = [d.strip() for decl in [*given, *(info.param_decls or ())] for d in decl.split("/")]
        flags[name] = [d for d in decls if d.startswith("--")] or [f"--{name.replace('_', '-')}"]
    return flags


def _raise_interrupted(signum: int, frame: Any) -> None:
    raise Interrupted(signum=signum)


def interrupted_exit(exc: KeyboardInterrupt) -> typer.Exit:
    """Print the one line for an interrupt and return the exit (128 + the signal number)."""
    signum = getattr(exc, "signum", signal.SIGINT)
    kept = str(exc) or "every file already written is complete; nothing half-written was left"
    typer.echo(f"interrupted by {signal.Signals(signum).name}: {kept}", err=True)
    return typer.Exit(code=128 + signum)


def command(func: F) -> F:
    """Wrap a command so bad input, interrupts and internal errors end the way the CLI promises."""

    @functools.wraps(func)
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        previous = signal.getsignal(signal.SIGTERM)
        try:
            signal.signal(signal.SIGTERM, _raise_interrupted)  # SIGTERM unwinds like Ctrl-C
        except ValueError:  # not the main thread (e.g. a test runner's worker): leave it
            previous = None
        try:
            _check_numeric_options(kwargs)
            return func(*args, **kwargs)
        except (typer.Exit, typer.Abort):
            raise
        except KeyboardInterrupt as exc:
            raise interrupted_exit(exc) from None
        except InputError as exc:
            raise fail(cli_message(exc, option_flags(func))) from None
        except BrokenPipeError:  # the reader went away (`trackkit info x | head`): stop quietly
            devnull = os.open(os.devnull, os.O_WRONLY)
            os.dup2(devnull, sys.stdout.fileno())
            raise typer.Exit(code=128 + signal.SIGPIPE) from None
        except OSError as exc:
            if exc.filename is None:
                raise _internal(exc) from None
            raise fail(f"{exc.filename}: expected a file or folder this user can use, found: "
                       f"{exc.strerror or type(exc).__name__}") from None
        except Exception as exc:
            raise _internal(exc) from None
        finally:
            if previous is not None:
                signal.signal(signal.SIGTERM, previous)

    return wrapper  # type: ignore[return-value]


def _check_numeric_options(kwargs: dict[str, Any]) -> None:
    """Every numeric option finite and in its range (:data:`trackkit.ranges.OPTION_RANGES`)."""
    from trackkit.ranges import check_option

    for name, value in kwargs.items():
        if isinstance(value, bool) or not isinstance(value, int | float):
            continue
        problem = check_option(name, float(value))
        if problem:
            raise InputError(problem, param=name)


def _internal(exc: BaseException) -> typer.Exit:
    """Internal error: a short message (the traceback with --debug), exit status 1."""
    if _STATE["debug"]:
        traceback.print_exception(exc)
    else:
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else ""
        typer.echo(
            f"internal error: {type(exc).__name__}: {first} "
            "(rerun with 'trackkit --debug ...' for the traceback)",
            err=True,
        )
    return typer.Exit(code=1)


def _click_exceptions() -> Any:
    """The exceptions module of the Click that typer runs on."""
    try:  # typer >= 0.24 carries its own copy of Click
        return importlib.import_module("typer._click.exceptions")
    except ImportError:  # pragma: no cover - older typer on the click package
        return importlib.import_module("click.exceptions")


class OneLineGroup(typer.core.TyperGroup):
    """The app's command group: Click's usage errors become one line on stderr, exit status 2."""

    def main(self, *args: Any, **kwargs: Any) -> Any:
        click_exc = _click_exceptions()
        # typer's copy of Click has no Abort of its own (typer.Abort is it); older Click has one
        aborts = tuple({getattr(click_exc, "Abort", typer.Abort), typer.Abort})

        kwargs["standalone_mode"] = False
        try:
            code = super().main(*args, **kwargs)
        except click_exc.UsageError as exc:
            name = exc.ctx.command_path if exc.ctx is not None else "trackkit"
            typer.echo(f"error: {' '.join(exc.format_message().split())} (see '{name} --help')", err=True)
            sys.exit(2)
        except click_exc.ClickException as exc:
            typer.echo(f"error: {' '.join(exc.format_message().split())}", err=True)
            sys.exit(exc.exit_code)
        except aborts:
            typer.echo("interrupted by SIGINT: nothing was started", err=True)
            sys.exit(130)
        except KeyboardInterrupt as exc:  # outside a command (e.g. while parsing)
            raise SystemExit(interrupted_exit(exc).exit_code) from None
        sys.exit(code if isinstance(code, int) else 0)


def check_out_dir(out: Path | None) -> Path | None:
    """``--out``: a folder, or a path to create; an existing file is refused before any work starts.

    Examples
    --------
    >>> check_out_dir(None) is None
    True
    """
    if out is not None and out.exists() and not out.is_dir():
        raise typer.BadParameter(f"expected a folder, found a file at {out}", param_hint="--out")
    return out


def print_json(result: Any) -> None:
    """Print a result as JSON (NaN -> null) on stdout."""
    typer.echo(to_json(result))


def show_progress(quiet: bool) -> bool:
    """Whether to draw a progress bar: on a terminal and not ``--quiet``."""
    return not quiet and sys.stderr.isatty()


def progress(
    items: Iterable[T], *, total: int | None = None, label: str = "", quiet: bool = False
) -> Iterator[T]:
    """Iterate ``items`` with a progress bar on stderr when :func:`show_progress` allows."""
    if not show_progress(quiet):
        yield from items
        return
    with typer.progressbar(items, length=total, label=label, file=sys.stderr) as bar:
        yield from bar


def expand_inputs(patterns: list[str], *, what: str = "input file") -> list[Path]:
    """Expand file arguments and globs, in order; a pattern that matches nothing is an error.

    Examples
    --------
    >>> expand_inputs(["/nonexistent/*.csv"])
    Traceback (most recent call last):
    ...
    trackkit.errors.InputError: /nonexistent/*.csv: expected an input file, found nothing there
    """
    paths: list[Path] = []
    for pattern in patterns:
        if any(ch in pattern for ch in "*?["):
            found = sorted(glob.glob(pattern))
            if not found:
                raise InputError(f"{pattern}: expected an {what}, found nothing there")
            paths.extend(Path(p) for p in found)
        else:
            path = Path(pattern)
            if not path.exists():
                raise InputError(f"{pattern}: expected an {what}, found nothing there")
            paths.append(path)
    return paths


def unique_labels(paths: list[Path]) -> list[str]:
    """One file-name-safe label per input, never the same twice, for output folders and figure names.

    The file's stem where stems differ; else its path below the inputs' common
    folder (parts joined with ``_``); a number is added if even that repeats.

    Examples
    --------
    >>> unique_labels([Path("a/clip.mp4"), Path("b/clip.mp4"), Path("b/other.mp4")])
    ['a_clip', 'b_clip', 'other']
    >>> unique_labels([Path("x.csv"), Path("x.csv")])
    ['x', 'x-2']
    """
    stems = [p.stem for p in paths]
    resolved = [p.resolve() for p in paths]
    root = Path(os.path.commonpath([str(r.parent) for r in resolved])) if resolved else Path()
    labels = []
    for stem, full in zip(stems, resolved, strict=True):
        if stems.count(stem) == 1:
            labels.append(stem)
        else:
            labels.append("_".join(full.relative_to(root).with_suffix("").parts))
    seen: dict[str, int] = {}
    out = []
    for label in labels:
        seen[label] = seen.get(label, 0) + 1
        out.append(label if seen[label] == 1 else f"{label}-{seen[label]}")
    return out


def parse_sets(values: list[str] | None) -> dict[str, Any]:
    """Parse ``KEY=VALUE`` options; values are TOML literals or plain strings.

    Examples
    --------
    >>> parse_sets(["controller.kp=8", "name=x"])
    {'controller.kp': 8, 'name': 'x'}
    """
    from trackkit.schema import parse_value

    out: dict[str, Any] = {}
    for item in values or []:
        key, sep, value = item.partition("=")
        if not sep or not key.strip():
            raise InputError(f"--set: expected KEY=VALUE, found {item!r}")
        out[key.strip()] = parse_value(value.strip())
    return out
