"""Yaw against the paper: exit yaw with the loop on and off over seeded trials, the turn rate, Fig. exit (E).

* **Exit yaw** (paper Sec. exit, Fig. exit (E): "about 22 deg" with the yaw loop
  off against "about 3 deg" with it on, n = 5 trials each): ``water_exit`` cases
  ``rudder`` and ``no_rudder`` over seeds 0..n-1; each seed sets the IMU's noise
  and bias and a small initial yaw (normal, σ = :data:`YAW0_SIGMA_DEG`). The
  exit yaw of a trial is ``|ψ|`` at the **apex** of the flight (the paper: the
  uncontrolled exit "yawed away from the exit plane at the apex"); in flight
  nothing damps the yaw rate the body left the water with. ``ψ`` at full exit
  (hull out of the water) is kept in the details.
* **Turn rate** (paper: "swims at 13.9 BL/s and turns at 209 deg per second,
  corresponding to the upper limits reported": a peak capability, like the top
  speed): ``turn`` protocol case ``full`` (horizontal plane, full duty, rudder
  hard over by a yaw-target step), the top-view metric ``max_turn_rate_deg_s``
  of ``trackkit track --view top``. The 24 % duty turn (case ``cruise24``, the
  paper's free-swimming duty) is in the details: the rate scales about with the
  speed.

:func:`yaw_rows` gives the three rows of ``trackkit sim paper`` (``key``,
``published``, ``simulated``, ``pct_diff``, ``kind``, ...); :func:`plot_exit_yaw`
the polar histogram.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from sim2d.runner import SimResult, simulate
from sim2d.sweep import load_run

#: Standard deviation of the seeded initial yaw perturbation (deg).
YAW0_SIGMA_DEG = 1.0
TURN_PUBLISHED_DEG_S = 209.0
TOP_SPEED_BL_S = 13.9
EXIT_YAW_ON_DEG, EXIT_YAW_OFF_DEG = 3.0, 22.0


def initial_yaw_deg(seed: int) -> float:
    """The seeded initial yaw perturbation of a trial.

    Examples
    --------
    >>> initial_yaw_deg(0) == initial_yaw_deg(0)
    True
    """
    return float(np.random.default_rng(1000 + seed).normal(0.0, YAW0_SIGMA_DEG))


def exit_yaw(result: SimResult) -> dict[str, float]:
    """Yaw (deg, signed) at the apex of the flight and when the hull is fully out; NaN if never."""
    d = result.track.data
    t = d["t_s"].to_numpy()
    yaw = d["yaw_deg"].to_numpy()
    out = {}
    for key, event in (("apex", "apex_s"), ("full_exit", "fully_exited_s")):
        te = result.events.get(event)
        out[f"yaw_at_{key}_deg"] = float(np.interp(te, t, yaw)) if te is not None else math.nan
    return out


def exit_yaw_trials(
    *, n: int = 5, robot_path: str | Path | None = None, sets: dict[str, Any] | None = None
) -> dict[str, list[dict[str, float]]]:
    """Per case (``loop_on``: ``rudder``, ``loop_off``: ``no_rudder``) the exit yaw of ``n`` seeded trials.

    Examples
    --------
    >>> tr = exit_yaw_trials(n=1)
    >>> sorted(tr), sorted(tr["loop_on"][0])
    (['loop_off', 'loop_on'], ['initial_yaw_deg', 'seed', 'yaw_at_apex_deg', 'yaw_at_full_exit_deg'])
    """
    out: dict[str, list[dict[str, float]]] = {}
    for label, case in (("loop_on", "rudder"), ("loop_off", "no_rudder")):
        rows = []
        for seed in range(n):
            y0 = initial_yaw_deg(seed)
            protocol, robot = load_run(
                "water_exit", case=case, robot_path=robot_path, sets={**(sets or {}), "initial.yaw_deg": y0}
            )
            rows.append(
                {"seed": seed, "initial_yaw_deg": y0, **exit_yaw(simulate(protocol, robot, seed=seed))}
            )
        out[label] = rows
    return out


def yaw_rows(
    *, robot_path: str | Path | None = None, sets: dict[str, Any] | None = None, n: int = 5
) -> tuple[list[dict[str, Any]], dict[str, Any]]:
    """The paper-table rows ``turn_rate_deg_s``, ``exit_yaw_deg_loop_on``, ``exit_yaw_deg_loop_off``.

    Returns ``(rows, details)``; each row has ``key, figure, published, simulated,
    pct_diff, target, within_target, point_and_instant, protocol, kind`` (all
    ``prediction``: no yaw parameter is fitted). ``pct_diff`` is to the published
    value; ``target`` the issue's tolerance (turn 209 ± 25 %, on ≤ 6, off 11–33)
    and ``within_target`` whether the simulated value meets it.
    """
    turns = {}
    for case in ("full", "cruise24"):
        protocol, robot = load_run("turn", case=case, robot_path=robot_path, sets=sets)
        turns[case] = simulate(protocol, robot)
    rate = float(turns["full"].metrics["max_turn_rate_deg_s"])
    trials = exit_yaw_trials(n=n, robot_path=robot_path, sets=sets)
    on = float(np.mean([abs(r["yaw_at_apex_deg"]) for r in trials["loop_on"]]))
    off = float(np.mean([abs(r["yaw_at_apex_deg"]) for r in trials["loop_off"]]))

    def row(key, figure, published, simulated, lo, hi, target, point, protocol):
        return {
            "key": key, "figure": figure, "published": published, "simulated": simulated,
            "pct_diff": 100.0 * (simulated - published) / published, "target": target,
            "within_target": bool(lo <= simulated <= hi), "point_and_instant": point,
            "protocol": protocol, "kind": "prediction",
        }  # fmt: skip

    pub = TURN_PUBLISHED_DEG_S
    rows = [
        row("turn_rate_deg_s", "turn rate (deg/s)", pub, rate, 0.75 * pub, 1.25 * pub, "209 +- 25 %",
            "top-view reference point, max smoothed |d heading/dt|, full duty, rudder hard over",
            "turn/full"),
        row("exit_yaw_deg_loop_on", "exit yaw, loop on (deg)", EXIT_YAW_ON_DEG, on, 0.0, 6.0, "<= 6",
            f"|yaw| at the flight apex, mean of {n} seeded trials", "water_exit/rudder"),
        row("exit_yaw_deg_loop_off", "exit yaw, loop off (deg)", EXIT_YAW_OFF_DEG, off, 11.0, 33.0, "11-33",
            f"|yaw| at the flight apex, mean of {n} seeded trials", "water_exit/no_rudder"),
    ]  # fmt: skip
    full = turns["full"]
    details = {
        # degrees of heading per body length travelled at the speed before the turn: the rudder's
        # authority with the speed taken out (the paper's 209 deg/s beside its 13.9 BL/s: 15.0)
        "turn_deg_per_bl": rate / full.truth["speed_before_turn_bl_s"],
        "paper_turn_deg_per_bl": TURN_PUBLISHED_DEG_S / TOP_SPEED_BL_S,
        "turn": {
            case: {"metrics": {k: v for k, v in r.metrics.items() if k != "definitions"}, "truth": r.truth}
            for case, r in turns.items()
        },
        "exit_yaw_trials": trials,
    }
    return rows, details


def plot_exit_yaw(
    trials: dict[str, list[dict[str, float]]], path: str | Path, *, bin_deg: float = 5.0
) -> Path:
    """Polar histogram of the exit yaw (at the apex) with the loop on and off, like the paper's Fig. exit (E).

    Examples
    --------
    >>> import tempfile, pathlib
    >>> trials = {"loop_on": [{"yaw_at_apex_deg": 2.0}], "loop_off": [{"yaw_at_apex_deg": 20.0}]}
    >>> plot_exit_yaw(trials, pathlib.Path(tempfile.mkdtemp()) / "e.png").suffix
    '.png'
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.projections.polar import PolarAxes

    from trackkit.atomic import atomic_path

    fig = plt.figure(figsize=(4.2, 4.2))
    ax = fig.add_subplot(projection="polar")
    assert isinstance(ax, PolarAxes)  # the stubs type add_subplot as a plain Axes whatever the projection
    edges = np.radians(np.arange(-90.0, 90.0 + bin_deg, bin_deg))
    for label, color in (("loop_on", "tab:red"), ("loop_off", "tab:blue")):
        yaw = np.radians([r["yaw_at_apex_deg"] for r in trials.get(label, [])])
        counts, _ = np.histogram(yaw, bins=edges)
        ax.bar(edges[:-1], counts, width=np.diff(edges), align="edge", alpha=0.6, color=color,
               label=f"yaw loop {'on' if label == 'loop_on' else 'off'} (n={len(yaw)})")  # fmt: skip
    ax.set_thetamin(-90)
    ax.set_thetamax(90)
    ax.set_theta_zero_location("N")
    ax.set_title("exit yaw at the apex (deg)", fontsize=9)
    ax.legend(fontsize=7, loc="lower center", bbox_to_anchor=(0.5, -0.15))
    path = Path(path)
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png", dpi=90)
    plt.close(fig)
    return path
