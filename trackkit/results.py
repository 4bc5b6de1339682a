"""Typed analysis results: frozen dataclasses that read like the JSON they write.

Every analysis returns a frozen dataclass built on :class:`Result`. Its
``to_dict()`` is the JSON the CLI prints (the keys are contracts, checked by
independent data), and it can be read like that dict (``result["rmse_deg"]``,
``result.get(...)``, ``dict(result)``), so code written against the old dicts
keeps working. The fields are the JSON keys:

* a field whose ``metadata`` has ``json=False`` is data, not JSON (a replay's
  per-sample ``trace``): it is an attribute only;
* a field whose ``metadata`` has ``omit_none=True`` is left out of the JSON
  when it is None (keys that only appear with an option, e.g. ``baseline``);
* nested results and tuples are written as objects and lists.

The metric **definitions** live once per analysis (its module's
``DEFINITIONS``), reached through ``result.definitions``; they are not part of
``to_dict()``. The writers (the CLI's ``--json``, the report and
``metrics.json`` writers) attach them with :func:`with_definitions`.

Examples
--------
>>> from dataclasses import dataclass
>>> @dataclass(frozen=True)
... class Demo(Result):
...     definitions = {"speed_m_s": "mean speed"}
...     speed_m_s: float
...     samples: tuple[int, ...] = ()
>>> r = Demo(1.5, (1, 2))
>>> r["speed_m_s"], r.to_dict(), with_definitions(r)["definitions"]
(1.5, {'speed_m_s': 1.5, 'samples': [1, 2]}, {'speed_m_s': 'mean speed'})
"""

from __future__ import annotations

import dataclasses
from collections.abc import Iterator, Mapping
from typing import Any, ClassVar


def _json(value: Any) -> Any:
    """``value`` as JSON-ready Python: results as dicts, tuples as lists."""
    if isinstance(value, Result):
        return value.to_dict()
    if isinstance(value, list | tuple):
        return [_json(v) for v in value]
    if isinstance(value, dict):
        return {k: _json(v) for k, v in value.items()}
    return value


class Result(Mapping[str, Any]):
    """Base of the frozen result dataclasses: ``to_dict()`` and read-only dict access.

    Subclasses are ``@dataclass(frozen=True)`` and set ``definitions`` (the
    analysis' ``DEFINITIONS``) as a class attribute, or as a property when the
    wording depends on the run's settings.
    """

    definitions: ClassVar[Mapping[str, str]] = {}

    def _json_items(self) -> Iterator[tuple[str, Any]]:
        for f in dataclasses.fields(self):  # type: ignore[arg-type]
            if not f.metadata.get("json", True):
                continue
            value = getattr(self, f.name)
            if value is None and f.metadata.get("omit_none", False):
                continue
            yield f.name, value

    def to_dict(self) -> dict[str, Any]:
        """The JSON object (lists for tuples, objects for nested results), without definitions."""
        return {k: _json(v) for k, v in self._json_items()}

    def __getitem__(self, key: str) -> Any:
        for name, value in self._json_items():
            if name == key:
                return _json(value)
        raise KeyError(key)

    def __iter__(self) -> Iterator[str]:
        return (name for name, _ in self._json_items())

    def __len__(self) -> int:
        return sum(1 for _ in self._json_items())


def omit_none() -> Any:
    """A field that defaults to None and is left out of the JSON while it is None."""
    return dataclasses.field(default=None, metadata={"omit_none": True})


def not_json(**kwargs: Any) -> Any:
    """A field that is data, not JSON (an attribute only, e.g. per-sample arrays)."""
    return dataclasses.field(metadata={"json": False}, repr=False, compare=False, **kwargs)


def with_definitions(result: Mapping[str, Any]) -> dict[str, Any]:
    """The JSON of a result with its analysis' ``definitions`` attached (the writers' form).

    A plain dict is copied as it is (it carries its own definitions, if any).
    """
    if not isinstance(result, Result):
        return dict(result)
    out = result.to_dict()
    if result.definitions:
        out["definitions"] = dict(result.definitions)
    return out


__all__ = ["Result", "not_json", "omit_none", "with_definitions"]
