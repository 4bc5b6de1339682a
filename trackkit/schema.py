"""Build typed, frozen dataclasses from parsed TOML, with one-line errors.

Every config file (robot, protocol, session) is validated once, at the edge, by
:func:`build`: a missing field, a wrong type, an unknown key or a number out of
its physical range (:mod:`trackkit.ranges`: never NaN or inf) raises
:class:`~trackkit.errors.InputError` naming the field and the file.
"""

from __future__ import annotations

import dataclasses
import tomllib
import types
import typing
from pathlib import Path
from typing import Any, Literal, TypeVar, get_args, get_origin, get_type_hints

from trackkit.errors import FieldError, InputError
from trackkit.ranges import check_number

T = TypeVar("T")


def read_toml(path: str | Path) -> dict[str, Any]:
    """Parse a TOML file, with one-line errors for missing or malformed files.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> p = pathlib.Path(tempfile.mkdtemp()) / "a.toml"
    >>> _ = p.write_text("x = 1")
    >>> read_toml(p)
    {'x': 1}
    """
    path = Path(path)
    if not path.is_file():
        raise InputError(f"{path}: expected a TOML file, found nothing there")
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(f"{path}: expected a readable UTF-8 TOML file, found {exc}") from None
    if not text.strip():
        raise InputError(f"{path}: expected TOML content, found an empty file")
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise InputError(f"{path}: expected valid TOML, found a syntax error ({exc})") from None


def build(cls: type[T], data: Any, *, origin: str, prefix: str = "") -> T:
    """Build dataclass ``cls`` from ``data``, checking every field's type.

    Parameters
    ----------
    cls : type
        A dataclass whose field annotations use float, int, bool, str,
        ``X | None``, ``Literal[...]``, ``tuple[X, ...]``, ``list[X]``,
        ``dict[str, X]`` or nested dataclasses.
    data : dict
        Parsed TOML.
    origin : str
        The file, for error messages.
    prefix : str
        Dotted path of ``data`` inside the file.

    Examples
    --------
    >>> from dataclasses import dataclass
    >>> @dataclass(frozen=True)
    ... class Motor:
    ...     stall_torque_mNm: float
    >>> build(Motor, {"stall_torque_mNm": 1.8}, origin="robot.toml")
    Motor(stall_torque_mNm=1.8)
    >>> build(Motor, {"stall_torque_mNm": "x"}, origin="robot.toml", prefix="motor")
    Traceback (most recent call last):
    ...
    trackkit.errors.InputError: robot.toml: field 'motor.stall_torque_mNm': expected a number, found 'x' (str)
    """
    return _convert(cls, data, origin, prefix, getattr(cls, "__name__", ""))


def _in_range(root: str, name: str, value: Any, origin: str) -> Any:
    problem = check_number(root, name, value)
    if problem:
        raise InputError(f"{origin}: field '{name}': {problem}")
    return value


def _field_name(prefix: str, name: str) -> str:
    return f"{prefix}.{name}" if prefix else name


def _fail(origin: str, name: str, expected: str, value: Any) -> InputError:
    label = f"field '{name}'" if name else "top level"
    return InputError(f"{origin}: {label}: expected {expected}, found {value!r} ({type(value).__name__})")


def _describe(tp: Any) -> str:
    if tp is float:
        return "a number"
    if tp is int:
        return "an integer"
    if tp is bool:
        return "true or false"
    if tp is str:
        return "a string"
    origin = get_origin(tp)
    if origin is Literal:
        return "one of " + ", ".join(repr(a) for a in get_args(tp))
    if origin in (list, tuple):
        return "an array"
    if origin is dict or dataclasses.is_dataclass(tp):
        return "a table"
    if origin in (typing.Union, types.UnionType):
        return " or ".join(_describe(a) for a in get_args(tp) if a is not type(None))
    return str(tp)


def _convert(tp: Any, value: Any, origin: str, name: str, root: str = "") -> Any:
    """``value`` checked against the annotation ``tp`` and converted: one step per kind of annotation.

    ``origin`` is the file and ``name`` the dotted field (for messages), ``root``
    the top-level class (for the range table of :mod:`trackkit.ranges`).
    """
    org = get_origin(tp)
    if isinstance(tp, type) and dataclasses.is_dataclass(tp):
        return _convert_dataclass(tp, value, origin, name, root)
    if org in (typing.Union, types.UnionType):
        return _convert_union(tp, value, origin, name, root)
    if org is Literal:
        if value not in get_args(tp):
            raise _fail(origin, name, _describe(tp), value)
        return value
    if tp in (bool, int, float, str):
        return _convert_scalar(tp, value, origin, name, root)
    if tp is Any:
        return value
    if org is tuple:
        return _convert_tuple(tp, value, origin, name, root)
    if org is list:
        (arg,) = get_args(tp)
        if not isinstance(value, list):
            raise _fail(origin, name, "an array", value)
        return [_convert(arg, v, origin, f"{name}[{i}]", root) for i, v in enumerate(value)]
    if org is dict:
        _, arg = get_args(tp)
        if not isinstance(value, dict):
            raise _fail(origin, name, "a table", value)
        return {k: _convert(arg, v, origin, _field_name(name, k), root) for k, v in value.items()}
    raise TypeError(f"schema: unsupported annotation {tp!r} for {name}")


def _convert_dataclass(tp: type, value: Any, origin: str, name: str, root: str) -> Any:
    """A table as the dataclass ``tp``: no unknown keys, every required field, then its ``__post_init__``."""
    if not isinstance(value, dict):
        raise _fail(origin, name, "a table", value)
    hints = get_type_hints(tp)
    fields = {f.name: f for f in dataclasses.fields(tp) if f.init}
    unknown = sorted(set(value) - set(fields))
    if unknown:
        where = f"field '{_field_name(name, unknown[0])}'"
        raise InputError(f"{origin}: {where}: unknown key (expected one of {sorted(fields)})")
    kwargs = {}
    for fname, fdef in fields.items():
        full = _field_name(name, fname)
        if fname in value:
            kwargs[fname] = _convert(hints[fname], value[fname], origin, full, root)
        elif fdef.default is dataclasses.MISSING and fdef.default_factory is dataclasses.MISSING:
            expected = _describe(hints[fname])
            raise InputError(f"{origin}: field '{full}': expected {expected}, found it missing")
    return _construct(tp, kwargs, origin, name)


def _construct(tp: Any, kwargs: dict[str, Any], origin: str, name: str) -> Any:
    """``tp(**kwargs)``; a refusal by its ``__post_init__`` gets the file and the field's full path."""
    try:
        return tp(**kwargs)
    except FieldError as exc:
        path = _field_name(name, exc.field) if exc.field else name
        raise InputError(f"{origin}: {f'field {path!r}: ' if path else ''}{exc.problem}") from None


def _convert_union(tp: Any, value: Any, origin: str, name: str, root: str) -> Any:
    """The first member of the union that takes ``value`` (``None`` for an optional field)."""
    args = get_args(tp)
    if value is None and type(None) in args:
        return None
    errors = []
    for arg in args:
        if arg is type(None):
            continue
        try:
            return _convert(arg, value, origin, name, root)
        except InputError as exc:
            errors.append(exc)
    if len(errors) == 1:  # ``X | None``: X's own message (e.g. a range) says more
        raise errors[0]
    raise _fail(origin, name, _describe(tp), value)


def _convert_scalar(tp: type, value: Any, origin: str, name: str, root: str) -> Any:
    """A bool, int, float or str; numbers within their range (a bool is no number, an int is a float)."""
    number = not isinstance(value, bool) and isinstance(value, int | float)
    accepted = {
        bool: isinstance(value, bool),
        int: number and isinstance(value, int),
        float: number,
        str: isinstance(value, str),
    }[tp]
    if not accepted:
        raise _fail(origin, name, _describe(tp), value)
    if tp is int:
        return _in_range(root, name, value, origin)
    if tp is float:
        return _in_range(root, name, float(value), origin)
    return value


def _convert_tuple(tp: Any, value: Any, origin: str, name: str, root: str) -> tuple[Any, ...]:
    """An array as ``tuple[X, ...]`` (any length) or ``tuple[X, Y]`` (that many values)."""
    args = get_args(tp)
    if not isinstance(value, list | tuple):
        raise _fail(origin, name, "an array", value)
    if len(args) == 2 and args[1] is Ellipsis:
        return tuple(_convert(args[0], v, origin, f"{name}[{i}]", root) for i, v in enumerate(value))
    if len(value) != len(args):
        raise _fail(origin, name, f"an array of {len(args)} values", value)
    return tuple(
        _convert(a, v, origin, f"{name}[{i}]", root) for i, (a, v) in enumerate(zip(args, value, strict=True))
    )


def set_dotted(
    data: dict[str, Any], key: str, value: Any, *, origin: str | None = None, param: str | None = "overrides"
) -> None:
    """Set ``data["a"]["b"] = value`` for ``key = "a.b"`` in parsed TOML, in place.

    Intermediate tables must exist, so a typo is an error rather than a new key.
    Errors name the file (``origin``) and the parameter the key came from (``param``).

    Examples
    --------
    >>> d = {"motor": {"stall_torque_mNm": 1.8}}
    >>> set_dotted(d, "motor.stall_torque_mNm", 2.0)
    >>> d
    {'motor': {'stall_torque_mNm': 2.0}}
    """
    parts = key.split(".")
    node: Any = data
    for i, part in enumerate(parts[:-1]):
        if isinstance(node, list):
            node = _list_item(node, part, key, origin, param)
            continue
        if not isinstance(node, dict) or part not in node:
            raise InputError(
                f"expected a key path into the config, found no table "
                f"{'.'.join(parts[: i + 1])!r} for {key!r}",
                param=param,
                where=origin,
            )
        node = node[part]
    if isinstance(node, list):
        raise InputError(
            f"expected a field name after {parts[-2]!r}, found a list", param=param, where=origin
        )
    node[parts[-1]] = value


def _list_item(items: list[Any], part: str, key: str, origin: str | None, param: str | None) -> Any:
    for item in items:
        if isinstance(item, dict) and item.get("name") == part:
            return item
    if part.isdigit() and int(part) < len(items):
        return items[int(part)]
    names = [item.get("name") for item in items if isinstance(item, dict)]
    raise InputError(f"expected one of {names} in {key!r}, found {part!r}", param=param, where=origin)


def parse_value(text: str) -> Any:
    """Parse a ``--set`` value as TOML (number, bool, string, array), else keep the string.

    Examples
    --------
    >>> parse_value("1.5"), parse_value("true"), parse_value("abc"), parse_value("[1, 2]")
    (1.5, True, 'abc', [1, 2])
    """
    try:
        return tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        return text
