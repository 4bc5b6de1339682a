"""trackkit.batch: manifest validation, one results table, content-hash resume, local pool vs Dask."""

from __future__ import annotations

import json
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from trackkit.batch import KINDS, plan_batch, run_batch
from trackkit.errors import InputError
from trackkit.trial import make_trial, write_trial

REPO = Path(__file__).resolve().parent.parent


def _leap(path, t0_s: float, v_m_s: float = 1.0):
    t = np.arange(300) / 200.0
    tau = t - 0.8
    a = np.radians(50.0)
    vx, vz = v_m_s * np.cos(a), v_m_s * np.sin(a)
    z = np.where(tau < 0, 1000 * vz * tau, 1000 * (vz * tau - 4.905 * tau**2))
    vzt = np.where(tau < 0, vz, vz - 9.81 * tau)
    df = pd.DataFrame(
        {
            "t_s": t + t0_s,
            "x_mm": 1000 * vx * tau,
            "z_mm": z,
            "pitch_deg": np.degrees(np.arctan2(vzt, vx)),
            "speed_m_s": np.hypot(vx, vzt),
        }
    )
    write_trial(make_trial(df, view="side", body_length_mm=65.0), path)


@pytest.fixture
def manifest(tmp_path):
    data = tmp_path / "data"
    _leap(data / "measured.csv", 0.0)
    for i, v in enumerate((0.9, 1.0, 1.1)):
        _leap(data / f"sim{i}.csv", 0.2 + 0.1 * i, v)
    text = ['out = "out"', "", "[defaults]", 'align = "surface_up_crossing"', ""]
    for i in range(3):
        text += [
            "[[job]]",
            f'name = "cmp{i}"',
            'kind = "compare"',
            'a = "data/measured.csv"',
            f'b = "data/sim{i}.csv"',
            "",
        ]
    path = tmp_path / "batch.toml"
    path.write_text("\n".join(text))
    return path


def test_one_table_in_manifest_order(manifest):
    result = run_batch(manifest, workers=2)
    rows = result.rows
    assert [r["job"] for r in rows] == ["cmp0", "cmp1", "cmp2"]
    assert all(r["status"] == "ran" for r in rows)
    # the results are the library's: known offsets and height differences (h ~ v^2)
    assert [round(r["offset_s"], 6) for r in rows] == [0.2, 0.3, 0.4]
    assert rows[1]["metrics.leap_height_bl.pct"] == pytest.approx(0.0, abs=1e-6)
    assert rows[2]["metrics.leap_height_bl.pct"] == pytest.approx(21.0, abs=0.5)
    table = pd.read_csv(result.csv_path)
    assert list(table["job"]) == ["cmp0", "cmp1", "cmp2"]
    assert json.loads(result.json_path.read_text())["jobs"][2]["job"] == "cmp2"
    assert (manifest.parent / "out" / "jobs" / "cmp0" / "compare.json").is_file()


def test_unchanged_jobs_are_not_rerun(manifest):
    first = run_batch(manifest, workers=1)
    result_file = manifest.parent / "out" / "jobs" / "cmp1" / "result.json"
    stamp = result_file.stat().st_mtime_ns
    figure = manifest.parent / "out" / "jobs" / "cmp1" / "compare_pitch.png"
    fig_stamp = figure.stat().st_mtime_ns
    time.sleep(0.01)
    second = run_batch(manifest, workers=1)
    assert [r["status"] for r in second.rows] == ["cached"] * 3
    assert result_file.stat().st_mtime_ns == stamp and figure.stat().st_mtime_ns == fig_stamp
    strip = lambda rows: [{k: v for k, v in r.items() if k != "status"} for r in rows]  # noqa: E731
    assert strip(second.rows) == strip(first.rows)
    # change one input's content (same path): only the jobs that read it rerun
    _leap(manifest.parent / "data" / "sim2.csv", 0.4, 1.2)
    third = run_batch(manifest, workers=1)
    assert [r["status"] for r in third.rows] == ["cached", "cached", "ran"]
    assert third.rows[2]["metrics.leap_height_bl.pct"] == pytest.approx(44.0, abs=0.7)
    # change a parameter: that job reruns
    manifest.write_text(
        manifest.read_text().replace('b = "data/sim0.csv"', 'b = "data/sim0.csv"\nalign = "start"')
    )
    fourth = run_batch(manifest, workers=1)
    assert [r["status"] for r in fourth.rows] == ["ran", "cached", "cached"]


def test_failed_job_is_recorded_and_retried(manifest, tmp_path):
    flat = make_trial(
        pd.DataFrame(
            {"t_s": [0.0, 1.0, 2.0], "x_mm": [0.0, 1, 2], "z_mm": [-5.0, -5, -5], "pitch_deg": [0.0, 0, 0]}
        ),
        view="side",
    )
    write_trial(flat, tmp_path / "data" / "sim1.csv")
    result = run_batch(manifest, workers=1)
    assert [r["status"] for r in result.rows] == ["ran", "failed", "ran"]
    assert "expected the alignment event" in result.rows[1]["error"]
    assert result.failed == ["cmp1"]
    again = run_batch(manifest, workers=1)
    assert [r["status"] for r in again.rows] == ["cached", "failed", "cached"]


def test_sweep_expands_jobs(tmp_path):
    (tmp_path / "m.toml").write_text(
        '[[job]]\nname = "leap"\nkind = "sim"\nprotocol = "leap"\n'
        'sweep = { "hydro.thrust_scale" = [0.9, 1.1] }\n'
        'set = { "hydro.drag_scale" = 1.0 }\n'
    )
    plan = plan_batch(tmp_path / "m.toml")
    assert [j.name for j in plan.jobs] == ["leap[hydro.thrust_scale=0.9]", "leap[hydro.thrust_scale=1.1]"]
    assert plan.jobs[1].params["set"] == {"hydro.drag_scale": 1.0, "hydro.thrust_scale": 1.1}
    assert plan.jobs[0].hash != plan.jobs[1].hash
    assert plan_batch(tmp_path / "m.toml").jobs[0].hash == plan.jobs[0].hash  # deterministic


@pytest.mark.parametrize(
    "text,message",
    [
        ('[[job]]\nkind = "teleport"\n', "expected kind in"),
        ('[[job]]\nkind = "sim"\n', "expected ['protocol'], found them missing"),
        ('[[job]]\nkind = "sim"\nprotocol = "leap"\nspeed = 3\n', "found unknown ['speed']"),
        ('[[job]]\nkind = "compare"\na = "nope.csv"\nb = "nope.csv"\n', "expected an input file"),
        ('[[job]]\nkind = "sim"\nprotocol = "nosuch"\n', "bundled name"),
        (
            '[[job]]\nname = "x"\nkind = "sim"\nprotocol = "leap"\n' * 2,
            "duplicates",
        ),
        ('[[job]]\nkind = "sim"\nprotocol = "leap"\nsweep = { "a" = 3 }\n', "expected sweep"),
        ("title = 1\n", "found unknown ['title']"),
        ("out = 'x'\n", "at least one [[job]]"),
    ],
)
def test_bad_manifest_is_one_line_exit_2(tmp_path, text, message):
    from typer.testing import CliRunner

    from cli import app

    path = tmp_path / "bad.toml"
    path.write_text(text)
    with pytest.raises(InputError):
        plan_batch(path)
    result = CliRunner().invoke(app, ["batch", str(path)])
    assert result.exit_code == 2, result.output
    assert result.output.count("\n") == 1 and message in result.output, result.output
    assert not (tmp_path / "bad-out").exists()


def test_bad_manifest_error_is_one_line_on_stderr(tmp_path):
    path = tmp_path / "bad.toml"
    path.write_text('[[job]]\nkind = "teleport"\n')
    proc = subprocess.run(
        [sys.executable, "-m", "trackkit", "batch", str(path)], capture_output=True, text=True
    )
    assert proc.returncode == 2 and proc.stdout == ""
    assert (
        proc.stderr.count("\n") == 1 and "expected kind in" in proc.stderr and "Traceback" not in proc.stderr
    )


def test_batch_command(manifest):
    from typer.testing import CliRunner

    from cli import app

    result = CliRunner().invoke(app, ["batch", str(manifest), "--workers", "1", "--json"])
    assert result.exit_code == 0, result.output
    data = json.loads(result.output)
    assert [r["status"] for r in data["jobs"]] == ["ran"] * 3
    assert pd.read_csv(data["csv"]).shape[0] == 3
    again = CliRunner().invoke(app, ["batch", str(manifest), "--workers", "1"])
    assert again.exit_code == 0 and again.output.count("cached") == 3, again.output


def test_every_kind_is_documented():
    for name, kind in KINDS.items():
        assert kind.doc and callable(kind.run), name
        assert set(kind.files) <= kind.accepted, name


def test_bad_scheduler_address_is_an_input_error(manifest):
    pytest.importorskip("distributed")
    with pytest.raises(InputError, match="tcp://HOST:PORT"):
        run_batch(manifest, scheduler="localhost:8786")


@pytest.mark.slow  # a local Dask cluster end to end (CI runs it with -m slow)
def test_dask_cluster_gives_the_same_table(manifest, tmp_path):
    distributed = pytest.importorskip("distributed")
    tel = REPO / "datasets" / "telemetry"
    text = manifest.read_text().split("[[job]]")
    manifest.write_text(
        "[[job]]".join(text[:2])
    )  # keep one comparison, add a simulation sweep and an analysis
    with open(manifest, "a") as handle:
        handle.write(
            '[[job]]\nname = "exit"\nkind = "sim"\nprotocol = "water_exit"\ncase = "rudder"\n'
            'sweep = { "hydro.thrust_scale" = [0.9, 1.1] }\n\n'
            f'[[job]]\nname = "step"\nkind = "step"\ninput = "{tel}/pitchup_30.csv"\n'
        )
    local = run_batch(manifest, out_dir=tmp_path / "local", workers=2)
    with (
        distributed.LocalCluster(
            n_workers=2, threads_per_worker=1, processes=False, dashboard_address=None
        ) as cluster,
        distributed.Client(cluster) as client,
    ):
        remote = run_batch(manifest, out_dir=tmp_path / "dask", scheduler=client)
        by_address = run_batch(manifest, out_dir=tmp_path / "dask2", scheduler=cluster.scheduler_address)
    assert by_address.rows == local.rows
    assert len(local.rows) == 4 and all(r["status"] == "ran" for r in local.rows)
    assert remote.rows == local.rows
    assert (tmp_path / "dask" / "results.csv").read_text() == (tmp_path / "local" / "results.csv").read_text()


def _water_exit_measured(path):
    """A measured water exit made by the simulator with a known thrust factor."""
    import sim2d
    from trackkit.config import load_protocol, load_robot

    run = sim2d.simulate(
        load_protocol("water_exit").with_case("rudder"),
        load_robot(overrides={"hydro.thrust_scale": 0.9}),
        seed=1,
        metrics=False,
    )
    data = run.track.data[["t_s", "x_mm", "z_mm", "pitch_deg"]]
    write_trial(make_trial(data, view="side", protocol="water_exit", extra={"case": "rudder"}), path)


def test_every_kind_runs_on_the_bundled_data(tmp_path):
    """One job per kind, dispatched to the library; the table holds the library's own numbers."""
    from trackkit.analysis.sine import sine_metrics
    from trackkit.analysis.step import step_metrics
    from trackkit.io.telemetry import read_telemetry

    tel = REPO / "datasets" / "telemetry"
    _water_exit_measured(tmp_path / "exit.csv")
    jobs = {
        "sim": 'protocol = "water_exit"\ncase = "rudder"\nset = { "hydro.drag_scale" = 1.1 }',
        "compare": f'a = "{REPO}/datasets/measured_leap"\nb = "{REPO}/datasets/measured_leap"',
        "fit": 'measured = ["exit.csv"]\nparams = ["thrust_scale"]',
        "track": f'input = "{REPO}/datasets/video/side_leap.mp4"\nview = "side"',
        "sine": f'input = "{tel}/sine_A20_f0.33.csv"\nprotocol = "sine_pivot"',
        "taps": f'input = "{tel}/taps_controlled.csv"\nbaseline = "{tel}/taps_uncontrolled.csv"',
        "step": f'input = "{tel}/pitchup_60.csv"',
        "dyno": f'session = "{REPO}/datasets/dyno/session.toml"',
    }
    assert set(jobs) == set(KINDS)  # a new kind gets a job here too
    text = "".join(f'[[job]]\nname = "{k}"\nkind = "{k}"\n{v}\n\n' for k, v in jobs.items())
    (tmp_path / "all.toml").write_text(text)
    rows = {r["job"]: r for r in run_batch(tmp_path / "all.toml", workers=2).rows}
    assert {k: r["status"] for k, r in rows.items()} == dict.fromkeys(jobs, "ran"), [
        r["error"] for r in rows.values()
    ]
    sine = sine_metrics(read_telemetry(tel / "sine_A20_f0.33.csv"), freq_hz=0.33)
    assert rows["sine"]["amplitude_ratio"] == pytest.approx(sine["amplitude_ratio"], rel=1e-9)
    assert rows["step"]["rise_time_s"] == pytest.approx(
        step_metrics(read_telemetry(tel / "pitchup_60.csv"))["rise_time_s"]
    )
    assert rows["taps"]["reduction_factor"] > 1
    assert rows["fit"]["thrust_scale"] == pytest.approx(0.9, rel=0.05)
    assert rows["compare"]["offset_s"] == 0.0 and rows["compare"]["metrics.leap_height_bl.pct"] == 0.0
    assert rows["track"]["leap_height_bl"] > 0.5 and rows["sim"]["leap_height_bl"] > 0.5
    assert rows["dyno"]["runs.B3_D20.thrust_gf"] > 0
    assert (tmp_path / "all-out" / "jobs" / "fit" / "robot_fitted.toml").is_file()
    assert (tmp_path / "all-out" / "jobs" / "sim" / "telemetry.csv").is_file()
    assert (tmp_path / "all-out" / "jobs" / "track" / "trajectory.png").is_file()


def test_dyno_job_reruns_when_a_log_it_reads_changes(tmp_path):
    import shutil

    shutil.copytree(REPO / "datasets" / "dyno", tmp_path / "dyno")
    (tmp_path / "m.toml").write_text('[[job]]\nname = "d"\nkind = "dyno"\nsession = "dyno/session.toml"\n')
    first = plan_batch(tmp_path / "m.toml").jobs[0].hash
    log = tmp_path / "dyno" / "B2_D15.csv"
    log.write_text(log.read_text() + "\n")
    assert plan_batch(tmp_path / "m.toml").jobs[0].hash != first
