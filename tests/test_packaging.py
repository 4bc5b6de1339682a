"""Packaging: outputs' file modes, bundled resources, the console entry points, quiet libraries."""

from __future__ import annotations

import os
import stat
import subprocess
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest

from trackkit.atomic import atomic_open, atomic_path, write_json, write_text

REPO_DIR = Path(__file__).resolve().parents[1]


def _mode(path: Path) -> int:
    return stat.S_IMODE(path.stat().st_mode)


@pytest.fixture
def umask():
    """Set the process umask for a test and restore it after."""
    old = os.umask(0o022)
    os.umask(old)

    def set_mask(mask: int) -> None:
        os.umask(mask)

    yield set_mask
    os.umask(old)


@pytest.mark.parametrize("mask, expected", [(0o022, 0o644), (0o077, 0o600), (0o002, 0o664)])
def test_new_outputs_get_the_mode_open_would_give(tmp_path, umask, mask, expected):
    umask(mask)
    with open(tmp_path / "plain.txt", "w") as f:  # what open() gives is the reference
        f.write("x")
    write_text(tmp_path / "a.txt", "hello")
    write_json(tmp_path / "b.json", {"a": 1})
    with atomic_open(tmp_path / "c.bin", "wb") as f:
        f.write(b"\x00")
    with atomic_path(tmp_path / "d.csv") as tmp:
        tmp.write_text("t_s\n0\n")
    assert _mode(tmp_path / "plain.txt") == expected
    for name in ("a.txt", "b.json", "c.bin", "d.csv"):
        assert _mode(tmp_path / name) == expected, name


def test_overwriting_keeps_the_old_files_mode(tmp_path, umask):
    umask(0o022)
    target = tmp_path / "report.md"
    write_text(target, "one")
    os.chmod(target, 0o640)
    write_text(target, "two")
    assert target.read_text() == "two"
    assert _mode(target) == 0o640
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".tmp-")]


def test_bundled_files_load_from_the_package_not_the_checkout():
    from trackkit.bundled import bundled_path
    from trackkit.config import BUNDLED_PROTOCOLS, load_protocol, load_robot

    package_dir = Path(__import__("trackkit").__file__).parent
    for name in BUNDLED_PROTOCOLS:
        assert load_protocol(name).name == name
    assert load_robot().source.startswith(str(package_dir))
    samples = ("dyno/session.toml", "telemetry/truth.json", "video/side_leap.mp4", "measured_leap/track.csv")
    for sample in samples:
        assert bundled_path("datasets", *sample.split("/")).is_file(), sample
    # the package's copies are the repository's top-level folders
    leap = (package_dir / "protocols" / "leap.toml").read_bytes()
    assert leap == (REPO_DIR / "protocols" / "leap.toml").read_bytes()
    from trackkit.errors import InputError

    with pytest.raises(InputError, match="bundled with trackkit"):
        bundled_path("datasets", "nothing-here.csv")


def test_pyproject_installs_no_top_level_cli_and_bundles_the_data():
    import tomllib

    conf = tomllib.loads((REPO_DIR / "pyproject.toml").read_text())
    assert conf["project"]["scripts"]["trackkit"] == "trackkit.cli:app"
    assert "py-modules" not in conf["tool"].get("setuptools", {})
    data = conf["tool"]["setuptools"]["package-data"]["trackkit"]
    for pattern in ("protocols/*.toml", "datasets/video/*", "datasets/dyno/*", "data/*.toml"):
        assert pattern in data


def test_every_data_file_in_the_packages_matches_a_package_data_glob():
    """A wheel carries only the files the globs name: a new data file without one is missing after
    ``pip install .`` (the generators ``datasets/make_*.py`` are the repository's, not the package's)."""
    import tomllib

    conf = tomllib.loads((REPO_DIR / "pyproject.toml").read_text())
    globs = conf["tool"]["setuptools"]["package-data"]
    assert "py.typed" in globs["trackkit"]  # PEP 561: the typed results type-check in a caller's code
    seen = {}
    for package in ("trackkit", "sim2d"):
        root = REPO_DIR / package
        files = {
            (Path(d) / f).relative_to(root).as_posix()
            for d, _, names in os.walk(root, followlinks=True)  # through the bundled folders' symlinks
            for f in names
            if "__pycache__" not in Path(d).parts and not f.endswith((".py", ".pyc"))
        }
        covered = {p.relative_to(root).as_posix() for g in globs.get(package, []) for p in root.glob(g)}
        assert files <= covered, f"{package}: not in any package-data glob: {sorted(files - covered)}"
        seen[package] = files
    control = {"protocols/leap.toml", "datasets/video/side_leap.mp4", "py.typed"}
    assert control <= seen["trackkit"]


def test_python_dash_m_trackkit_runs_the_cli(tmp_path):
    env = {**os.environ, "PYTHONPATH": str(REPO_DIR)}
    done = subprocess.run(
        [sys.executable, "-m", "trackkit", "info", "leap"], cwd=tmp_path, env=env,
        capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    assert "leap" in done.stdout
    assert done.stderr == ""


def test_quiet_hides_numpy_runtime_warnings_but_restores_the_callers_filters():
    from trackkit.quiet import quiet

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        with quiet():
            np.log(np.zeros(1))
            np.nanmean(np.array([np.nan]))
        assert caught == []
        np.log(np.zeros(1))  # outside: the caller's filters again
        assert [w.category for w in caught] == [RuntimeWarning]


def test_tracking_a_video_prints_no_opencv_log(tmp_path):
    video = REPO_DIR / "datasets" / "video" / "side_leap.mp4"
    env = {**os.environ, "PYTHONPATH": str(REPO_DIR)}
    for key in ("OPENCV_LOG_LEVEL", "OPENCV_FFMPEG_LOGLEVEL"):
        env.pop(key, None)
    code = "from trackkit.vision.source import VideoSource; print(sum(1 for _ in VideoSource(%r).frames()))"
    done = subprocess.run(
        [sys.executable, "-c", "import trackkit; " + code % str(video)], cwd=tmp_path, env=env,
        capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    assert int(done.stdout) > 10
    assert "WARN" not in done.stderr and done.stderr == ""


def test_the_cli_process_shows_no_numpy_runtime_warnings(tmp_path):
    env = {**os.environ, "PYTHONPATH": str(REPO_DIR)}
    env.pop("PYTHONWARNINGS", None)
    noisy = "import numpy as np; np.log(np.zeros(1))"

    def stderr_of(code: str) -> str:
        args = [sys.executable, "-c", code]
        done = subprocess.run(args, cwd=tmp_path, env=env, capture_output=True, text=True, timeout=120)
        assert done.returncode == 0, done.stderr
        return done.stderr

    assert "RuntimeWarning" in stderr_of(noisy)  # the control: numpy does warn
    assert stderr_of("import trackkit.cli as cli; cli.app; " + noisy) == ""
