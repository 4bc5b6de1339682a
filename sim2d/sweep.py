"""Configs for one run from the command line, and parameter sweeps in parallel processes.

``--set KEY=VALUE`` keys starting with ``phase.``, ``initial.`` or ``protocol.``
go to the protocol (``protocol.mount=pivot`` sets ``mount``); every other key to
the robot (``hydro.thrust_scale=1.1``, ``controller.kp=8``).
``--sweep KEY=START:STOP:STEP`` runs one simulation per value, STOP included
(within half a step), each in a worker process, and returns one table row per
run: the swept value, the side-view metrics and the simulator truth figures.
"""

from __future__ import annotations

import math
import os
from collections.abc import Callable
from pathlib import Path
from typing import Any

from trackkit.config import Protocol, Robot, load_protocol, load_robot
from trackkit.errors import InputError
from trackkit.procs import run_isolated

PROTOCOL_HEADS = ("phase", "initial", "protocol")


def split_overrides(values: dict[str, Any]) -> tuple[dict[str, Any], dict[str, Any]]:
    """Split dotted overrides (``sets``) into (robot, protocol) dicts.

    Examples
    --------
    >>> split_overrides({"controller.kp": 8, "phase.BURST.base_duty_pct": 80, "protocol.mount": "pivot"})
    ({'controller.kp': 8}, {'phase.BURST.base_duty_pct': 80, 'mount': 'pivot'})
    """
    robot: dict[str, Any] = {}
    protocol: dict[str, Any] = {}
    for key, value in values.items():
        head, _, rest = key.partition(".")
        if head == "protocol":
            if not rest:
                raise InputError(f"expected protocol.FIELD=VALUE, found {key!r}", param="sets")
            protocol[rest] = value
        elif head in PROTOCOL_HEADS:
            protocol[key] = value
        else:
            robot[key] = value
    return robot, protocol


def case_overrides(protocol: Protocol, case: str) -> dict[str, Any]:
    """The dotted protocol overrides of a named case (``"SINE.x"`` -> ``"phase.SINE.x"``)."""
    found = next((c for c in protocol.cases if c.name == case), None)
    if found is None:
        raise InputError(
            f"expected one of {[c.name for c in protocol.cases]}, found {case!r}",
            param="case",
            where=protocol.source,
        )
    out = {}
    for key, value in found.set.items():
        head = key.split(".", 1)[0]
        out[key if head in ("initial", "phase", "mount", "name") else f"phase.{key}"] = value
    return out


def load_run(
    protocol: str | Path,
    *,
    case: str | None = None,
    robot_path: str | Path | None = None,
    sets: dict[str, Any] | None = None,
) -> tuple[Protocol, Robot]:
    """Load the protocol (with its case and protocol overrides) and the robot (with robot overrides).

    Examples
    --------
    >>> p, r = load_run("pitch_up", case="up30", sets={"hydro.drag_scale": 1.2})
    >>> p.find_phase("PITCH_UP").pitch_target_deg, r.hydro.drag_scale
    (30.0, 1.2)
    """
    robot_sets, protocol_sets = split_overrides(sets or {})
    robot = load_robot(robot_path, overrides=robot_sets)
    base = load_protocol(protocol)
    keys = case_overrides(base, case) if case else {}
    keys.update(protocol_sets)
    return (load_protocol(protocol, overrides=keys) if keys else base), robot


def parse_sweep(spec: str) -> tuple[str, list[float]]:
    """Parse ``KEY=START:STOP:STEP`` into the key and its values (STOP included).

    Examples
    --------
    >>> parse_sweep("hydro.thrust_scale=0.8:1.2:0.2")
    ('hydro.thrust_scale', [0.8, 1.0, 1.2])
    """
    key, sep, rng = spec.partition("=")
    parts = rng.split(":")
    if not sep or not key.strip() or len(parts) != 3:
        raise InputError(f"expected KEY=START:STOP:STEP, found {spec!r}", param="sweep")
    try:
        start, stop, step = (float(p) for p in parts)
    except ValueError:
        raise InputError(f"expected numbers in START:STOP:STEP, found {rng!r}", param="sweep") from None
    if not (step > 0 and stop >= start and math.isfinite(start) and math.isfinite(stop)):
        raise InputError(f"expected STEP > 0 and STOP >= START, found {rng!r}", param="sweep")
    n = int(math.floor((stop - start) / step + 0.5)) + 1
    if n > 100000:
        raise InputError(f"expected at most 100000 values, found {n}", param="sweep")
    return key.strip(), [round(start + i * step, 12) for i in range(n)]


def run_one(job: dict[str, Any]) -> dict[str, Any]:
    """Run one sweep point (in a worker process) and return its table row."""
    from sim2d.runner import simulate

    sets = dict(job.get("sets") or {})
    sets[job["key"]] = job["value"]
    protocol, robot = load_run(job["protocol"], case=job.get("case"), robot_path=job.get("robot"), sets=sets)
    res = simulate(protocol, robot, seed=int(job.get("seed", 0)))
    row: dict[str, Any] = {job["key"]: job["value"]}
    row.update({k: v for k, v in res.metrics.items() if k != "definitions"})
    row.update({f"truth_{k}": v for k, v in res.truth.items()})
    return row


def run_sweep(
    protocol: str | Path,
    key: str,
    values: list[float],
    *,
    case: str | None = None,
    robot_path: str | Path | None = None,
    sets: dict[str, Any] | None = None,
    seed: int = 0,
    jobs: int | None = None,
    on_done: Callable[[], None] | None = None,
) -> list[dict[str, Any]]:
    """Simulate one run per value of ``key``, in ``jobs`` processes (default: the CPU count).

    Rows come back in the order of ``values``, each with ``status`` (``ok`` or
    ``failed``) and ``error``: a value whose run fails (an input error, a diverged
    simulation, a crashed process) is a ``failed`` row naming the error while the
    other values complete. Each run has a process of its own
    (:func:`trackkit.procs.run_isolated`). The configs are validated once in this
    process first, so a bad key fails before any worker starts.

    Examples
    --------
    >>> rows = run_sweep("water_exit", "hydro.thrust_scale", [0.9, 1.1], jobs=1)
    >>> rows[0]["leap_height_bl"] < rows[1]["leap_height_bl"]
    True
    """
    load_run(protocol, case=case, robot_path=robot_path, sets={**(sets or {}), key: values[0]})
    base = {"protocol": str(protocol), "case": case, "robot": robot_path, "sets": sets or {}, "seed": seed}
    batch = [{**base, "key": key, "value": v} for v in values]
    jobs = max(1, min(jobs or os.cpu_count() or 1, len(batch)))
    rows: list[dict[str, Any] | None] = [None] * len(batch)
    for index, ok, value in run_isolated(run_one, batch, jobs):
        if ok:
            rows[index] = {**value, "status": "ok", "error": None}
        else:
            how = f"the run's process died ({value[1]})" if value[0] == "died" else value[1]
            rows[index] = {key: batch[index]["value"], "status": "failed", "error": how}
        if on_done:
            on_done()
    return [r for r in rows if r is not None]
