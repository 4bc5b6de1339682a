"""Describe a file the toolkit understands: a trial, a robot config or a protocol."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from trackkit.config import load_protocol, load_robot, protocol_path
from trackkit.schema import read_toml
from trackkit.summary import protocol_summary, robot_summary
from trackkit.trial import read_trial


def guess_kind(path: Path) -> str:
    """``trial`` for tables, ``robot`` or ``protocol`` for TOML (by its keys)."""
    if path.suffix.lower() in (".csv", ".parquet"):
        return "trial"
    if path.suffix.lower() == ".toml" and path.is_file():
        return "protocol" if "phase" in read_toml(path) else "robot"
    if not path.exists() and not path.suffix:
        protocol_path(str(path))  # a bundled protocol name, or a clear error
        return "protocol"
    return "trial"


def describe(path: Path, *, kind: str = "auto") -> dict[str, Any]:
    """Validate ``path`` and return a summary dict.

    Examples
    --------
    >>> describe(Path("leap"))["protocol"]
    'leap'
    """
    kind = guess_kind(path) if kind == "auto" else kind
    if kind == "robot":
        return {"path": str(path), "kind": kind, **robot_summary(load_robot(path))}
    if kind == "protocol":
        return {"path": str(path), "kind": kind, **protocol_summary(load_protocol(path))}
    trial = read_trial(path)
    return {
        "path": str(path),
        "kind": "trial",
        "source": trial.meta.source,
        "view": trial.meta.view,
        "rows": len(trial.data),
        "duration_s": round(trial.duration_s, 6),
        "columns": ", ".join(trial.data.columns),
    }
