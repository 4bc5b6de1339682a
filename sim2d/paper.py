"""Reproduce the paper's figures with the simulator: default robot, bundled protocols, no tuning.

``trackkit sim paper [--out DIR] [--json]`` runs :func:`paper_table`: every
bundled protocol the paper reports on, simulated with the default robot and the
firmware in the loop, each figure computed by the same analyses that run on
measured data where one exists (:func:`trackkit.analysis.leap.side_metrics`,
:func:`trackkit.analysis.sine.sine_metrics` on the simulated telemetry), and set
against the published value with the % difference. Each row names the body
point and the instant its figure refers to:

* **Leap apex / length** (``leap``, Fig. 11–12): the body centre (reference
  point), apex above still water; length between its up- and down-crossings of
  the water line.
* **Pitch-up within 0.75 s** (``pitch_up`` up30/60/90): time from the step of
  the command to the first on-board estimate within 5 % of the step of the
  target (``reach_s``).
* **Pivot sine amplitude ratio** (``sine_pivot``, 0.2 and 0.33 Hz): the IEEE
  1057 fit of the estimate over the command (issue-3 definition); published band
  0.88–0.96, % difference to the nearest band edge (0 inside).
* **Sine RMSE**: pivot, worst case over 0.2–0.33 Hz (published: within 11 % of
  the amplitude) and at 1 Hz (30 %); free swimming A10 at 0.5 and 1 Hz
  (1.47 and 4.15 deg, measured with the earlier hull).
* **Taps** (``taps``): per scheduled tap the largest ``|θ̂ − θ̂ resting before
  the tap|`` until the next tap (``trackkit taps``' definition,
  :mod:`trackkit.analysis.taps`), mean over the three taps. The tap impulse is not in the paper: the
  protocol's 1.75 mN·m × 10 ms was calibrated once so the *uncontrolled* swing is
  the published ±12°; the *controlled* ±3° is then a prediction.
* **Tank water exit** (``water_exit``, 65° from rest): CoM apex above the
  surface (published 1.3 BL) and the published exit speed 0.78 m/s against the
  CoM speed at its own up-crossing. The two published numbers are inconsistent
  with free flight from that crossing (0.78²/2g = 0.48 BL even if vertical):
  thrust continues while the propellers are under water, so the CoM crossing
  speed is not the launch speed of a ballistic rise.
* **Field exit / the paper's estimate** (``water_exit`` case ``surface_start``:
  vertical, nose at the water line, at rest — the estimate's one-body-length
  run-up): simulated rise of the CoM against the measured 2.8 BL and the
  paper's 4 BL estimate (thrust-to-weight 4.7, no added mass, bollard thrust at
  every speed), then the same run with the estimate's assumptions and the
  effects added one at a time (added mass, thrust vs advance ratio,
  ventilation): what separates 4 BL from 2.8 BL.
* **Free-swimming speed at 24 %** (``sine_free``): peak body-centre speed over
  the SINE phase against the published 4–6 BL/s (measured with the earlier
  rectangular hull, so a reference, not scored).

Rows are ``prediction`` (scored against ±25 %), ``calibration`` (the tap
impulse) or ``reference``. ``details["sensitivity"]`` gives the leap apex and
length and the field exit height with each of the three fit scale factors
(thrust, drag, added mass) at 0.8 and 1.2.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from sim2d.runner import SimResult, simulate
from sim2d.sweep import load_run
from trackkit.errors import InputError


def _pct(sim: float, published: float) -> float:
    return 100.0 * (sim - published) / published if published else float("nan")


def reach_time_s(result: SimResult, phase: str = "PITCH_UP") -> float:
    """Seconds from the command's step at the start of ``phase`` to the estimate's first entry into ±5 %.

    The ``reach_time_s`` of :func:`trackkit.analysis.step.step_metrics` on the
    simulated telemetry from ``PRE_S`` before the phase (NaN if never reached).
    """
    from trackkit.analysis.step import PRE_S, step_metrics
    from trackkit.io.telemetry import telemetry_trial

    tel = result.telemetry
    start = next(s for n, s in result.events["phases"] if n == phase)
    keep = tel["t_ms"].to_numpy() / 1000.0 >= start - PRE_S - 1e-9
    reach = step_metrics(telemetry_trial(tel[keep].reset_index(drop=True), result.robot))["reach_time_s"]
    return float("nan") if reach is None else float(reach)


def tap_excursions_deg(result: SimResult) -> list[float]:
    """Per scheduled tap, ``max_excursion_deg`` of :func:`trackkit.analysis.taps.tap_metrics`.

    The definition of ``trackkit taps``: the largest ``|θ̂ − pre-tap resting θ̂|``
    until the next tap or the end of the tap phase, on the simulated telemetry
    with the run's protocol.
    """
    from trackkit.analysis.taps import tap_metrics
    from trackkit.io.telemetry import telemetry_trial

    trial = telemetry_trial(result.telemetry, result.robot)
    return tap_metrics(trial, protocol=result.protocol)["max_excursion_deg"]


def paper_table(
    *,
    robot_path: str | Path | None = None,
    sets: dict[str, Any] | None = None,
    seed: int = 0,
    quiet: bool = True,
) -> dict[str, Any]:
    """Simulate the paper's experiments and tabulate simulated vs published values.

    Returns
    -------
    dict
        ``rows`` (``figure, published, simulated, pct_diff, point_and_instant,
        protocol, kind``: ``prediction`` (scored against ±25 %), ``calibration`` or
        ``reference``), ``rows_text`` (formatted), ``details`` (per-run metrics) and
        ``notes`` (the remaining gaps and why).

    Notes
    -----
    About 20 simulations, ~3 s; tested in ``tests/test_sim_paper.py``.
    """
    from trackkit.analysis.sine import sine_metrics
    from trackkit.io.telemetry import telemetry_trial

    sets = sets or {}
    bad = [k for k in sets if k.split(".", 1)[0] in ("phase", "initial", "protocol")]
    if bad:
        raise InputError(f"paper: expected robot overrides only (bundled protocols), found {bad}")

    def run(name: str, case: str | None = None) -> SimResult:
        protocol, robot = load_run(name, case=case, robot_path=robot_path, sets=sets)
        return simulate(protocol, robot, seed=seed)

    rows: list[dict[str, Any]] = []
    details: dict[str, Any] = {}

    def row(figure, published, simulated, pct, point, protocol, published_text=None, kind="prediction"):
        rows.append(
            {
                "figure": figure,
                "published": published_text if published_text is not None else published,
                "simulated": simulated,
                "pct_diff": pct,
                "point_and_instant": point,
                "protocol": protocol,
                "kind": kind,
            }
        )

    leap = run("leap")
    m = leap.metrics
    details["leap"] = {"metrics": _clean(m), "truth": leap.truth, "events": leap.events}
    row(
        "leap apex (BL)", 1.6, m["leap_height_bl"], _pct(m["leap_height_bl"], 1.6),
        "body centre, highest point of the flight above still water", "leap",
    )  # fmt: skip
    row(
        "leap length (BL)", 3.7, m["leap_length_bl"], _pct(m["leap_length_bl"], 3.7),
        "body centre, water-line up-crossing to down-crossing", "leap",
    )  # fmt: skip

    for target in (30, 60, 90):
        res = run("pitch_up", f"up{target}")
        reach = reach_time_s(res)
        details[f"pitch_up_up{target}"] = {
            "reach_s": reach,
            "max_pitch_deg": float(res.track.column("pitch_deg").max()),
        }
        row(
            f"pitch-up to {target} deg (s)", 0.75, reach,
            0.0 if reach <= 0.75 else _pct(reach, 0.75),
            "on-board estimate, step of the command to first within 5 % of the step",
            f"pitch_up/up{target}", published_text="<= 0.75",
        )  # fmt: skip

    for case in ("A10_f0.33", "A20_f0.33", "A30_f0.33", "A20_f0.2"):
        res = run("sine_pivot", case)
        sm = sine_metrics(telemetry_trial(res.telemetry, res.robot), protocol=res.protocol)
        ratio = sm["amplitude_ratio"]
        edge = 0.88 if ratio < 0.88 else (0.96 if ratio > 0.96 else ratio)
        details[f"sine_pivot_{case}"] = {k: sm[k] for k in ("amplitude_ratio", "phase_deg", "rmse_pct")}
        row(
            f"pivot sine ratio {case}", "0.88-0.96", ratio, _pct(ratio, edge),
            "estimate vs command, IEEE 1057 fit after the first period", f"sine_pivot/{case}",
        )  # fmt: skip
    worst = max(
        details[f"sine_pivot_{c}"]["rmse_pct"] for c in ("A10_f0.33", "A20_f0.33", "A30_f0.33", "A20_f0.2")
    )
    row(
        "pivot sine RMSE, worst of 0.2-0.33 Hz (% of A)", 11.0, worst,
        0.0 if worst <= 11.0 else _pct(worst, 11.0),
        "estimate - command over the fit window", "sine_pivot", published_text="<= 11",
    )  # fmt: skip
    res = run("sine_pivot", "A20_f1")
    sm = sine_metrics(telemetry_trial(res.telemetry, res.robot), protocol=res.protocol)
    details["sine_pivot_A20_f1"] = {k: sm[k] for k in ("amplitude_ratio", "phase_deg", "rmse_pct")}
    row(
        "pivot sine RMSE at 1 Hz (% of A)", 30.0, sm["rmse_pct"], _pct(sm["rmse_pct"], 30.0),
        "estimate - command over the fit window", "sine_pivot/A20_f1",
    )  # fmt: skip
    for case, published in (("A10_f0.5", 1.47), ("A10_f1", 4.15)):
        res = run("sine_free", case)
        sm = sine_metrics(telemetry_trial(res.telemetry, res.robot), protocol=res.protocol)
        details[f"sine_free_{case}"] = {k: sm[k] for k in ("amplitude_ratio", "phase_deg", "rmse_deg")}
        row(
            f"free sine RMSE {case} (deg)", published, sm["rmse_deg"], _pct(sm["rmse_deg"], published),
            "estimate - command over the fit window (paper: earlier hull, mean of 5)", f"sine_free/{case}",
        )  # fmt: skip

    taps = {}
    for case in ("uncontrolled", "controlled"):
        res = run("taps", case)
        taps[case] = tap_excursions_deg(res)
        details[f"taps_{case}"] = {"excursions_deg": taps[case]}
    unc, ctl = float(np.mean(taps["uncontrolled"])), float(np.mean(taps["controlled"]))
    row(
        "tap swing uncontrolled (deg)", 12.0, unc, _pct(unc, 12.0),
        "estimate, max |change from pre-tap rest| to the next tap, mean of 3 (tap impulse calibrated here)",
        "taps/uncontrolled", kind="calibration",
    )  # fmt: skip
    row(
        "tap excursion controlled (deg)", 3.0, ctl, _pct(ctl, 3.0),
        "estimate, max |change from pre-tap rest| to the next tap, mean of 3 (prediction)", "taps/controlled",
    )  # fmt: skip

    exit_ = run("water_exit")
    t = exit_.truth
    details["water_exit"] = {"metrics": _clean(exit_.metrics), "truth": t, "events": exit_.events}
    row(
        "tank exit CoM rise (BL)", 1.3, t["com_apex_bl"], _pct(t["com_apex_bl"], 1.3),
        "CoM, apex above still water", "water_exit",
    )  # fmt: skip
    row(
        "tank exit speed (m/s)", 0.78, t["com_up_speed_m_s"], _pct(t["com_up_speed_m_s"], 0.78),
        "CoM, at its water-line up-crossing", "water_exit",
    )  # fmt: skip

    field = run("water_exit", "surface_start")
    f = field.truth
    details["water_exit_surface_start"] = {
        "metrics": _clean(field.metrics),
        "truth": f,
        "events": field.events,
    }
    row(
        "field exit height (BL)", 2.8, f["com_apex_bl"], _pct(f["com_apex_bl"], 2.8),
        "CoM apex; vertical launch, nose at the water line, from rest", "water_exit/surface_start",
    )  # fmt: skip
    row(
        "paper's estimate (BL)", 4.0, f["com_apex_bl"], _pct(f["com_apex_bl"], 4.0),
        "same run; the estimate: T/W 4.7, 1 BL run-up, no added mass, bollard thrust",
        "water_exit/surface_start", kind="reference",
    )  # fmt: skip
    # what separates the estimate from the measurement: the same run with the effects added one by one
    from sim2d.thrusters import ConstantThrust

    protocol, robot = load_run("water_exit", case="surface_start", robot_path=robot_path, sets=sets)
    # the estimate's thrust is the bench's (78.9 gf at ~4.8 V: T/W 4.7), not the robot's 16 V bus at full duty
    from trackkit.motor import DCMotor
    from trackkit.motor import bollard as bench_bollard
    from trackkit.propeller import G_M_S2
    from trackkit.report.propeller import PAPER_MEASURED_GF

    prop = robot.propeller
    bench_gf = PAPER_MEASURED_GF.get((prop.blades, prop.diameter_mm))
    if bench_gf is None:
        bench_gf = bench_bollard(prop, DCMotor.from_config(robot.motor), 4.8).thrust_gf
    bollard = bench_gf / 1000 * G_M_S2
    steps = [
        ("estimate's assumptions (bollard thrust, no added mass, no ventilation)",
         {"hydro.added_mass_scale": 0.0, "hydro.ventilation_depth_ratio": 0.0}, ConstantThrust(bollard)),
        ("+ added mass", {"hydro.ventilation_depth_ratio": 0.0}, ConstantThrust(bollard)),
        ("+ thrust falling with advance ratio (B-series)", {"hydro.ventilation_depth_ratio": 0.0}, None),
        ("+ ventilation near the surface (default robot)", {}, None),
    ]  # fmt: skip
    breakdown = []
    for label, extra, thrust in steps:
        _, rob = load_run("water_exit", case="surface_start", robot_path=robot_path, sets={**sets, **extra})
        res = simulate(protocol, rob, seed=seed, thrust=thrust)
        breakdown.append({"step": label, "com_apex_bl": res.truth["com_apex_bl"],
                          "com_up_speed_m_s": res.truth["com_up_speed_m_s"]})  # fmt: skip
    details["estimate_breakdown"] = breakdown
    for item in breakdown:
        row(
            f"  {item['step']}", 4.0 if item is breakdown[0] else 2.8, item["com_apex_bl"],
            _pct(item["com_apex_bl"], 4.0 if item is breakdown[0] else 2.8),
            "CoM apex, surface start (vs 4 BL for the first line, 2.8 BL for the others)",
            "water_exit/surface_start", kind="reference",
        )  # fmt: skip

    sw = run("sine_free", "A10_f0.5")
    d = sw.track.data
    peak = float(d.loc[d["phase"] == "SINE", "speed_bl_s"].max())
    edge = 4.0 if peak < 4.0 else (6.0 if peak > 6.0 else peak)
    details["sine_free_A10_f0.5"]["peak_speed_bl_s"] = peak
    row(
        "free sine peak speed at 24 % (BL/s)", "4-6", peak, _pct(peak, edge),
        "body centre speed, peak over the SINE phase (paper: earlier rectangular hull)",
        "sine_free/A10_f0.5", kind="reference",
    )  # fmt: skip

    from sim2d.yaw_report import yaw_rows  # turn rate, exit yaw with the loop on and off

    yaw_table, details["yaw"] = yaw_rows(robot_path=robot_path, sets=sets)
    rows.extend(yaw_table)

    sensitivity = []  # how the headline figures move with the fit's three scale factors
    for key in ("hydro.thrust_scale", "hydro.drag_scale", "hydro.added_mass_scale"):
        for factor in (0.8, 1.2):
            line: dict[str, Any] = {"parameter": key, "value": factor}
            for label, name, case, pick in (
                ("leap apex BL", "leap", None, lambda r: r.metrics["leap_height_bl"]),
                ("leap length BL", "leap", None, lambda r: r.metrics["leap_length_bl"]),
                ("field exit BL", "water_exit", "surface_start", lambda r: r.truth["com_apex_bl"]),
            ):
                protocol, rob = load_run(name, case=case, robot_path=robot_path, sets={**sets, key: factor})
                line[label] = pick(simulate(protocol, rob, seed=seed))
            sensitivity.append(line)
    details["sensitivity"] = sensitivity
    notes = _notes(rows, details)
    rows_text = [
        {
            "figure": r["figure"],
            "published": r["published"] if isinstance(r["published"], str) else f"{r['published']:g}",
            "simulated": f"{r['simulated']:.3g}",
            "diff %": "" if r["pct_diff"] != r["pct_diff"] else f"{r['pct_diff']:+.0f}",
            "kind": r["kind"],
            "point / instant": r["point_and_instant"],
        }
        for r in rows
    ]
    return {"rows": rows, "rows_text": rows_text, "details": details, "notes": notes}


def _clean(metrics: dict[str, Any]) -> dict[str, Any]:
    return {k: v for k, v in metrics.items() if k != "definitions"}


def _notes(rows: list[dict[str, Any]], details: dict[str, Any]) -> list[str]:
    scored = [r for r in rows if r["kind"] == "prediction"]

    def ok(r):  # a row's own target band when it has one (yaw rows), else ±25 %
        return r["within_target"] if "within_target" in r else abs(r["pct_diff"]) <= 25

    within = [r["figure"] for r in scored if ok(r)]
    outside = [f"{r['figure']} ({r['pct_diff']:+.0f} %)" for r in scored if not ok(r)]
    ex = details["water_exit"]["truth"]
    notes = [
        f"predictions within ±25 %: {', '.join(within) or 'none'}",
        f"predictions outside ±25 %: {', '.join(outside) or 'none'}",
        "not scored: the tap impulse calibration row and the reference rows (the paper's estimate, its "
        "breakdown, the free-swimming speed measured with the earlier hull)",
        (
            "tank exit: the simulated CoM crosses the water line at "
            f"{ex['com_up_speed_m_s']:.2f} m/s, free flight from there would rise "
            f"{ex['com_ballistic_rise_bl']:.2f} BL, the simulated apex is {ex['com_apex_bl']:.2f} BL: "
            "thrust keeps acting until the propellers leave the water "
            f"(body centre {ex['ref_z_at_full_exit_bl']:.2f} BL above the surface, "
            f"{ex['ref_speed_at_full_exit_m_s']:.2f} m/s), so no single crossing speed predicts the rise; "
            "the published 0.78 m/s (0.48 BL of free rise) and 1.3 BL cannot both refer to the CoM "
            "at its crossing."
        ),
    ]
    sens = details.get("sensitivity") or []
    if sens:
        apex = [line["leap apex BL"] for line in sens]
        field = [line["field exit BL"] for line in sens]
        notes.append(
            "the simulated leap is ill-conditioned: with any one scale factor at 0.8 or 1.2 its apex spans "
            f"{min(apex):.2f}-{max(apex):.2f} BL, not monotonically, because the pitch-up ends (pitch "
            "reached) at a depth that decides how much burst is left before the surface; the field exit "
            f"moves smoothly ({min(field):.2f}-{max(field):.2f} BL), so the leap apex agreement is the "
            "weaker evidence"
        )
    return notes


def markdown(result: dict[str, Any]) -> str:
    """The table and notes as Markdown."""
    from trackkit.report.tables import markdown_table

    parts = [markdown_table(result["rows_text"]), "\n".join(f"- {n}" for n in result["notes"])]
    if result["details"].get("sensitivity"):
        parts += [
            "Sensitivity of the headline figures to the fit's scale factors (default robot = 1):",
            markdown_table(result["details"]["sensitivity"]),
        ]
    return "\n\n".join(parts)


def write_paper(result: dict[str, Any], out_dir: str | Path) -> list[Path]:
    """Write ``paper.md``, ``paper.json`` and ``exit_yaw.png`` (atomically)."""
    from trackkit.atomic import write_json, write_text

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    write_text(out / "paper.md", "# sim2d vs the paper\n\n" + markdown(result) + "\n")
    write_json(out / "paper.json", {k: v for k, v in result.items() if k != "rows_text"})
    files = [out / "paper.md", out / "paper.json"]
    if "yaw" in result["details"]:  # the paper's Fig. exit (E): polar histogram of the exit yaw
        from sim2d.yaw_report import plot_exit_yaw

        files.append(plot_exit_yaw(result["details"]["yaw"]["exit_yaw_trials"], out / "exit_yaw.png"))
    return files
