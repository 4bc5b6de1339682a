"""Shared fixtures: paths to the real data in ../shared (tests skip when absent), expensive runs once.

Expensive results are session-scoped fixtures so that each runs at most once per
``pytest`` session. The slow end-to-end cases carry ``@pytest.mark.slow``: the
default run (``python -m pytest -q``) skips them, ``python -m pytest -q -m slow``
runs only them (``.ci/run`` runs both).
"""

from __future__ import annotations

from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parent.parent
SHARED = REPO.parent / "shared"


@pytest.fixture
def shared_dir() -> Path:
    """The ../shared folder; skip the test when it is absent."""
    if not SHARED.is_dir():
        pytest.skip("../shared is absent (real data and reference tables)")
    return SHARED


def shared_file(*parts: str) -> Path:
    """A file under ../shared, or skip the calling test when it is absent."""
    path = SHARED.joinpath(*parts)
    if not path.is_file():
        pytest.skip(f"{path} is absent")
    return path


@pytest.fixture(scope="session")
def demo_run(tmp_path_factory):
    """The full demo, run once per session: ``(out_dir, sections)``."""
    from trackkit.demo import run_demo

    out = tmp_path_factory.mktemp("demo")
    return out, run_demo(out)


@pytest.fixture(scope="session")
def paper(tmp_path_factory):
    """``sim2d.paper.paper_table()`` with the bundled robot, computed once per session."""
    from sim2d.paper import paper_table

    return paper_table()


@pytest.fixture(scope="session")
def dyno_report(tmp_path_factory):
    """``trackkit dyno datasets/dyno/session.toml --out DIR``, run once per session: ``(result, out_dir)``.

    The tests read the folder; none may write into it.
    """
    from typer.testing import CliRunner

    from trackkit.cli import app

    out = tmp_path_factory.mktemp("dyno_report")
    session = REPO / "datasets" / "dyno" / "session.toml"
    return CliRunner().invoke(app, ["dyno", str(session), "--out", str(out)]), out
