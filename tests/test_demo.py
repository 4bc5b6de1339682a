"""The demo's one-page report: structure of index.html (not timing)."""

from __future__ import annotations

import json
from html.parser import HTMLParser
from pathlib import Path

import pytest

from trackkit.demo import SECTIONS, DemoSection, run_demo
from trackkit.report.html import markdown_to_html, write_index


class _Page(HTMLParser):
    """Collects section ids, image sources, summary-table rows and text."""

    def __init__(self):
        super().__init__()
        self.sections, self.images, self.rows, self.text = [], [], [], []
        self._in_tbody = 0
        self._row: list[str] | None = None

    def handle_starttag(self, tag, attrs):
        a = dict(attrs)
        if tag == "section":
            self.sections.append(a.get("id"))
        if tag == "img":
            self.images.append(a.get("src"))
        if tag == "tbody":
            self._in_tbody += 1
        if tag == "tr" and self._in_tbody and not self.sections:
            self._row = []

    def handle_endtag(self, tag):
        if tag == "tbody":
            self._in_tbody -= 1
        if tag == "tr" and self._row is not None:
            self.rows.append(self._row)
            self._row = None

    def handle_data(self, data):
        self.text.append(data)
        if self._row is not None and data.strip():
            self._row.append(data.strip())


def _parse(path: Path) -> _Page:
    page = _Page()
    page.feed(path.read_text(encoding="utf-8"))
    return page


@pytest.mark.slow
def test_demo_writes_one_html_report(demo_run):
    out, sections = demo_run
    assert len(sections) == len(SECTIONS)
    assert [s.error for s in sections] == [None] * len(sections), [s.error for s in sections]
    page = _parse(out / "index.html")
    text = " ".join(page.text)
    assert "synthetic" in text and '"measured" leap' in text
    # one summary row per section, in order, each ok with a time
    assert [r[0] for r in page.rows] == [s.title for s in sections]
    assert all(r[1] == "ok" for r in page.rows)
    assert all(float(r[2]) >= 0 for r in page.rows)
    # every section's content is on the page, every figure it references exists beside the page
    assert len(page.sections) == len(sections)
    for s in sections:
        assert s.title in text
    for src in page.images:
        assert not src.startswith(("/", "http")), src
        assert (out / src).is_file(), src
    for s in sections:
        for f in s.files:
            if str(f).endswith(".png"):
                assert Path(f).resolve().relative_to(out.resolve()).as_posix() in page.images
    summary = json.loads((out / "summary.json").read_text())
    assert set(summary["sections"]) == {s.title for s in sections} and summary["failed"] == {}
    assert (out / "report.md").read_text().startswith("# trackkit demo report")


def test_failed_section_is_reported_not_fatal(tmp_path, monkeypatch):
    import trackkit.demo as demo

    def broken(out_dir, *, robot_path=None, quiet=True):
        raise RuntimeError("boom")

    monkeypatch.setattr(demo, "SECTIONS", [demo.config_section, broken])
    sections = run_demo(tmp_path)
    assert sections[0].error is None and sections[1].error == "RuntimeError: boom"
    page = _parse(tmp_path / "index.html")
    assert [r[1] for r in page.rows] == ["ok", "failed"]
    assert json.loads((tmp_path / "summary.json").read_text())["failed"] == {"broken": "RuntimeError: boom"}


def test_index_links_figures_beside_it(tmp_path):
    fig = tmp_path / "figs" / "a.png"
    fig.parent.mkdir()
    fig.write_bytes(b"\x89PNG\r\n\x1a\n")
    shown = tmp_path / "b.png"
    shown.write_bytes(b"\x89PNG\r\n\x1a\n")
    table = tmp_path / "t.csv"
    table.write_text("a\n1\n")
    s = DemoSection(
        "Fig <test>",
        "Text with ![b](b.png) and `code`.\n\n| x | y |\n|---|---|\n| 1 | 2 |",
        "",
        {"n": 3, "nested": {"v": 1.5}},
        [fig, shown, table],
    )
    path = write_index(tmp_path, [s], timings_s={"Fig <test>": 0.26}, notice="synthetic data")
    page = _parse(path)
    assert sorted(page.images) == ["b.png", "figs/a.png"]
    assert page.rows[0][:3] == ["Fig <test>", "ok", "0.3"]
    assert "n = 3; nested.v = 1.5" in page.rows[0]
    s.summary["headline"] = "one line"
    page = _parse(write_index(tmp_path, [s], timings_s={"Fig <test>": 0.25}))
    assert page.rows[0][3] == "one line"
    raw = path.read_text()
    assert "Fig &lt;test&gt;" in raw and 'href="t.csv"' in raw and "<td>2</td>" in raw


def test_markdown_subset():
    html = markdown_to_html("# T\n\npara *em* **b**\nmore\n\n```\nx < 1\n```\n\n1. one\n2. two")
    assert html.splitlines() == [
        "<h1>T</h1>",
        "<p>para <em>em</em> <strong>b</strong> more</p>",
        "<pre><code>x &lt; 1</code></pre>",
        "<ol><li>one</li><li>two</li></ol>",
    ]


@pytest.mark.slow
def test_compare_fit_section_on_the_measured_leap(demo_run):
    out, sections = demo_run
    section = next(s for s in sections if s.title.startswith("Measured vs simulated leap"))
    assert "synthetic" in section.markdown
    summary = section.summary
    assert summary["rms_after"] < 0.5 * summary["rms_before"]
    assert set(summary["fit"]) == {"added_mass_scale", "thrust_scale", "drag_scale"}
    assert {"metrics", "rmse", "offset_s"} <= set(summary["compare"])
    from trackkit.config import load_robot

    fitted = load_robot(out / "compare_fit" / "robot_fitted.toml")
    assert fitted.hydro.thrust_scale == pytest.approx(summary["fit"]["thrust_scale"]["fitted"])


def test_measured_leap_generator_is_deterministic_and_labelled(tmp_path):
    import importlib.util

    from trackkit.trial import read_trial

    REPO_DIR = Path(__file__).resolve().parents[1]

    spec = importlib.util.spec_from_file_location(
        "make_measured_leap", REPO_DIR / "datasets" / "make_measured_leap.py"
    )
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    module.make(tmp_path / "a")
    module.make(tmp_path / "b")
    for name in ("track.csv", "metrics.json", "truth.json"):
        assert (tmp_path / "a" / name).read_bytes() == (tmp_path / "b" / name).read_bytes(), name
    bundled = read_trial(REPO_DIR / "datasets" / "measured_leap" / "track.csv")
    assert bundled.meta.protocol == "leap" and bundled.meta.extra["synthetic"] is True
    assert "SYNTHETIC" in (REPO_DIR / "datasets" / "measured_leap" / "README.md").read_text()


def test_demo_command_prints_where_the_report_is(tmp_path, monkeypatch):
    from typer.testing import CliRunner

    import trackkit.demo as demo
    from cli import app

    monkeypatch.setattr(demo, "SECTIONS", [demo.config_section])  # the structure, not the whole run
    result = CliRunner().invoke(app, ["demo", "--out", str(tmp_path / "out"), "--quiet"])
    assert result.exit_code == 0, result.output
    assert f"Report written to {(tmp_path / 'out' / 'index.html').resolve()}" in result.output
    assert (tmp_path / "out" / "index.html").is_file()
