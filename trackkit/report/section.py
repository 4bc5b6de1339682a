"""One section of the demo report (:class:`DemoSection`), the type every report module returns.

It lives with the reports, below :mod:`trackkit.demo`, so the demo imports the
report modules and never the reverse.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any


@dataclass
class DemoSection:
    """One part of the demo report.

    Attributes
    ----------
    title : str
        Section heading.
    markdown : str
        Body of the section (tables, figure links).
    console : str
        What to print on the terminal.
    summary : dict
        Machine-readable results for ``summary.json``.
    files : list of Path
        Files the section wrote (figures, tables).
    error : str or None
        Set by :func:`trackkit.demo.run_demo` when the section failed.

    Examples
    --------
    >>> DemoSection("Robot", "all validated").console
    ''
    """

    title: str
    markdown: str
    console: str = ""
    summary: dict[str, Any] = field(default_factory=dict)
    files: list[Path] = field(default_factory=list)
    error: str | None = None
