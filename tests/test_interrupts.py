"""Signals during a long command: one line, exit 128+N, no orphan process, no /dev/shm leftovers."""

from __future__ import annotations

import signal
import subprocess
import sys
import time
from pathlib import Path

import cv2
import numpy as np
import pytest

REPO = Path(__file__).resolve().parent.parent
# real processes and signals, ~11 s: in the slow run (CI runs it too)
pytestmark = [
    pytest.mark.skipif(not sys.platform.startswith("linux"), reason="signals and /proc as on Linux"),
    pytest.mark.slow,
]


@pytest.fixture(scope="module")
def long_video(tmp_path_factory) -> Path:
    """A 1500-frame clip of a dark disc moving on a noisy grey floor (long enough to interrupt)."""
    path = tmp_path_factory.mktemp("video") / "long.avi"
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), 100.0, (320, 240))
    rng = np.random.default_rng(0)
    noise = rng.integers(0, 12, (8, 240, 320, 3), dtype=np.uint8)
    for k in range(1500):
        img = np.full((240, 320, 3), 150, np.uint8) + noise[k % 8]
        cv2.circle(img, (40 + (k % 240), 120), 10, (40, 40, 40), -1)
        writer.write(img)
    writer.release()
    return path


def _children(pid: int) -> set[int]:
    """All descendants of ``pid`` (from /proc)."""
    out: set[int] = set()
    todo = [pid]
    while todo:
        p = todo.pop()
        for task in Path(f"/proc/{p}/task").glob("*"):
            try:
                kids = {int(c) for c in (task / "children").read_text().split()}
            except OSError:
                continue
            todo.extend(kids - out)
            out |= kids
    return out


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().split()[2]
    except OSError:
        return False
    return state != "Z"


def _shm() -> set[str]:
    return {p.name for p in Path("/dev/shm").glob("psm_*")} if Path("/dev/shm").is_dir() else set()


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM, signal.SIGKILL], ids=lambda s: s.name)
def test_track_interrupted_leaves_nothing_behind(long_video, tmp_path, sig):
    before = _shm()
    out = tmp_path / "out"
    proc = subprocess.Popen(
        [
            sys.executable,
            str(REPO / "cli.py"),
            "track",
            str(long_video),
            "--target",
            "blob",
            "--view",
            "top",
            "--px-per-mm",
            "1",
            "--out",
            str(out),
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    deadline = time.monotonic() + 30
    kids: set[int] = set()
    while time.monotonic() < deadline and proc.poll() is None:
        kids |= _children(proc.pid)
        if any(_alive(k) for k in kids) and _shm() - before:
            break
        time.sleep(0.02)
    assert proc.poll() is None, "the track finished before it could be interrupted"
    time.sleep(0.3)
    kids |= _children(proc.pid)
    proc.send_signal(sig)
    _, err = proc.communicate(timeout=30)
    assert proc.returncode == (-sig if sig == signal.SIGKILL else 128 + sig)
    if sig != signal.SIGKILL:
        lines = err.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith(f"interrupted by {sig.name}"), err
    deadline = time.monotonic() + 10
    while time.monotonic() < deadline and ([k for k in kids if _alive(k)] or _shm() - before):
        time.sleep(0.05)
    assert not [k for k in kids if _alive(k)], "a child process outlived the command"
    assert not _shm() - before, "a shared-memory segment was left in /dev/shm"
    assert not out.exists() or not list(out.rglob("*.tmp*")), "a half-written output was left"


def test_a_signal_inside_a_pymunk_callback_stops_the_run():
    import os

    import pymunk

    from trackkit.errors import Interrupted
    from trackkit.procs import DeferredSignals

    space = pymunk.Space()
    body = pymunk.Body(1.0, 1.0)
    space.add(body, pymunk.Circle(body, 1.0))
    calls = []

    def velocity(b, gravity, damping, dt):
        calls.append(dt)
        if len(calls) == 3:
            os.kill(os.getpid(), signal.SIGINT)  # arrives inside the C callback
        pymunk.Body.update_velocity(b, gravity, damping, dt)

    body.velocity_func = velocity
    steps = 0
    with pytest.raises(Interrupted) as info:
        with DeferredSignals("the simulation was stopped") as signals:
            for steps in range(1, 100):
                space.step(0.01)
                signals.check(f"at step {steps}")
    assert steps == 3 and info.value.signum == signal.SIGINT
    assert "at step 3" in str(info.value)
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler


def test_sigint_during_a_simulation_stops_it_with_one_line(tmp_path):
    """The simulator's velocity function runs inside pymunk: the signal must still stop the run."""
    out = tmp_path / "sim"
    proc = subprocess.Popen(
        [sys.executable, str(REPO / "cli.py"), "sim", "sine_pivot", "--set", "phase.SINE.sine_cycles=39",
         "--set", "sim.substeps=20", "--out", str(out)],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip
    time.sleep(2.5)  # imports and the start of a 120 s simulated run (~10 s of compute)
    assert proc.poll() is None, proc.communicate()
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=30)
    assert proc.returncode == 130, err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "the simulation was stopped at t =" in lines[0], err
    assert not out.exists() or not any(out.iterdir())
