"""trackkit batch under faults: aborting jobs, deleted outputs, hostile names, interrupts, orphans."""

from __future__ import annotations

import faulthandler
import json
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pandas as pd
import pytest

from trackkit.batch import KINDS, JobKind, plan_batch, run_batch

REPO = Path(__file__).resolve().parent.parent


def _fault(params, job_dir: Path) -> dict:
    """A job kind for these tests: writes a file, then behaves as ``how`` says."""
    (job_dir / "out.txt").write_text(params["how"])
    if params["how"] == "abort":
        faulthandler.disable()  # the test runner's dump of the abort is noise here
        os.abort()
    if params["how"] == "exit":
        os._exit(7)
    if params["how"] == "raise":
        raise RuntimeError("boom")
    if params["how"] == "sleep":
        time.sleep(60)
    return {"value": len(params["how"])}


@pytest.fixture
def fault_kind(monkeypatch):
    monkeypatch.setitem(
        KINDS, "fault", JobKind(_fault, required=("how",), optional={}, files=(), doc="test faults")
    )


def _manifest(tmp_path: Path, hows: list[str], names: list[str] | None = None) -> Path:
    lines = ['out = "out"']
    for i, how in enumerate(hows):
        name = names[i] if names else f"j{i}"
        lines += ["[[job]]", f"name = {json.dumps(name)}", 'kind = "fault"', f'how = "{how}"']
    path = tmp_path / "m.toml"
    path.write_text("\n".join(lines) + "\n")
    return path


@pytest.mark.parametrize("workers", [1, 2])
def test_a_job_that_kills_its_process_is_a_failed_row(tmp_path, fault_kind, workers):
    result = run_batch(_manifest(tmp_path, ["ok", "abort", "exit", "raise", "fine"]), workers=workers)
    status = {r["job"]: (r["status"], r["error"]) for r in result.rows}
    assert status["j0"] == ("ran", None) and status["j4"] == ("ran", None)
    assert status["j1"][0] == "failed" and "SIGABRT" in status["j1"][1]
    assert status["j2"][0] == "failed" and "exit status 7" in status["j2"][1]
    assert status["j3"] == ("failed", "internal error: RuntimeError: boom")
    table = pd.read_csv(result.csv_path)
    assert list(table["job"]) == ["j0", "j1", "j2", "j3", "j4"]


def test_a_deleted_output_is_not_cached(tmp_path, fault_kind):
    manifest = _manifest(tmp_path, ["ok", "fine"])
    run_batch(manifest, workers=1)
    again = run_batch(manifest, workers=1)
    assert [r["status"] for r in again.rows] == ["cached", "cached"]
    (tmp_path / "out" / "jobs" / "j1" / "out.txt").unlink()
    (tmp_path / "out" / "jobs" / "j0" / "out.txt").write_text("edited")
    third = run_batch(manifest, workers=1)
    assert [r["status"] for r in third.rows] == ["ran", "ran"]
    assert (tmp_path / "out" / "jobs" / "j1" / "out.txt").read_text() == "fine"


def test_hostile_job_names_stay_inside_the_jobs_folder(tmp_path, fault_kind):
    names = ["..", "../../escape", ".hidden"]
    plan = plan_batch(_manifest(tmp_path, ["a", "b", "c"], names))
    jobs_dir = (plan.out_dir / "jobs").resolve()
    for job in plan.jobs:
        target = (jobs_dir / job.folder).resolve()
        assert target.parent == jobs_dir and not job.folder.startswith(".")
    run_batch(plan.manifest, workers=1)
    assert sorted(p.name for p in (tmp_path / "out").iterdir()) == ["jobs", "results.csv", "results.json"]


def test_compare_sides_joined_with_plus_are_accepted(tmp_path):
    from tests.test_batch import _leap

    data = tmp_path / "data"
    _leap(data / "a.csv", 0.0)
    _leap(data / "b.csv", 0.1)
    _leap(data / "c.csv", 0.1)
    manifest = tmp_path / "m.toml"
    manifest.write_text('[[job]]\nkind = "compare"\na = "data/a.csv"\nb = "data/b.csv+data/c.csv"\n')
    plan = plan_batch(manifest)
    joined = plan.jobs[0].params["b"].split("+")
    assert len(joined) == 2 and all(Path(p).is_absolute() and Path(p).exists() for p in joined)


_RUNNER = textwrap.dedent(
    """
    import sys, time
    sys.path.insert(0, {repo!r})
    from trackkit.batch import KINDS, JobKind

    def sleep(params, job_dir):
        (job_dir / "pid").write_text(str(__import__("os").getpid()))
        time.sleep(float(params["how"]))
        return {{"slept": float(params["how"])}}

    KINDS["fault"] = JobKind(sleep, required=("how",), optional={{}}, files=(), doc="sleep")
    from trackkit.cli import build_app
    build_app()(["batch", sys.argv[1], "--workers", "2"])
    """
)


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    state = Path(f"/proc/{pid}/stat").read_text().split()[2] if Path(f"/proc/{pid}/stat").exists() else "X"
    return state != "Z"


def _start(tmp_path: Path, hows: list[str]) -> tuple[subprocess.Popen, Path]:
    runner = tmp_path / "runner.py"
    runner.write_text(_RUNNER.format(repo=str(REPO)))
    manifest = _manifest(tmp_path, hows)
    proc = subprocess.Popen(
        [sys.executable, str(runner), str(manifest)],
        stderr=subprocess.PIPE,
        stdout=subprocess.PIPE,
        text=True,
    )
    return proc, tmp_path / "out" / "jobs"


def _child_pids(jobs: Path, n: int, proc: subprocess.Popen) -> list[int]:
    deadline = time.monotonic() + 30
    while time.monotonic() < deadline and proc.poll() is None:
        pids = [int(p.read_text()) for p in jobs.glob("*/pid") if p.read_text()]
        if len(pids) >= n:
            return pids
        time.sleep(0.05)
    raise AssertionError("the jobs did not start")


@pytest.mark.slow
@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="signals and /proc as on Linux")
@pytest.mark.parametrize("sig, code", [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_a_signal_stops_the_batch_and_leaves_no_orphans(tmp_path, sig, code):
    proc, jobs = _start(tmp_path, ["0", "30", "30", "30", "30"])
    pids = _child_pids(jobs, 3, proc)
    time.sleep(0.2)
    proc.send_signal(sig)
    out, err = proc.communicate(timeout=20)
    assert proc.returncode == code
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"interrupted by {sig.name}: 1 of 5 jobs finished"), err
    assert "Traceback" not in err
    time.sleep(0.2)
    assert not [p for p in pids if _alive(p)]
    table = pd.read_csv(tmp_path / "out" / "results.csv")
    assert list(table["status"]) == ["ran", "cancelled", "cancelled", "cancelled", "cancelled"]


@pytest.mark.slow
@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="prctl(PR_SET_PDEATHSIG) is Linux")
def test_sigkill_of_the_batch_kills_its_jobs(tmp_path):
    proc, jobs = _start(tmp_path, ["30", "30"])
    pids = _child_pids(jobs, 2, proc)
    proc.kill()
    proc.communicate(timeout=10)
    deadline = time.monotonic() + 5
    while time.monotonic() < deadline and any(_alive(p) for p in pids):
        time.sleep(0.05)
    assert not [p for p in pids if _alive(p)]


def test_a_sweep_value_that_fails_is_a_failed_row_naming_it():
    from sim2d.sweep import run_sweep

    rows = run_sweep("water_exit", "phase.BURST.base_duty_pct", [100.0, 130.0], jobs=2)
    assert [r["status"] for r in rows] == ["ok", "failed"]
    assert rows[1]["phase.BURST.base_duty_pct"] == 130.0 and "[0, 100] %" in rows[1]["error"]
    assert rows[0]["leap_height_bl"] > 0
