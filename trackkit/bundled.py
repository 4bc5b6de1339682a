"""Files shipped inside the package: the robot, the protocols, the sample data, the B-series table.

Everything is found through :mod:`importlib.resources`, so the same code works
from a source checkout, an editable install and a wheel install, from any
working directory. In the repository the protocols and sample data keep their
top-level folders (``protocols/``, ``datasets/``); ``trackkit/protocols`` and
``trackkit/datasets`` link to them and the wheel carries copies.

Examples
--------
>>> bundled_path("protocols", "leap.toml").name
'leap.toml'
>>> bundled_path("datasets", "dyno", "session.toml").is_file()
True
"""

from __future__ import annotations

from importlib.resources import files
from pathlib import Path

from trackkit.errors import InputError


def bundled_path(*parts: str) -> Path:
    """Path of a file or folder bundled in the ``trackkit`` package.

    Parameters
    ----------
    *parts : str
        Path components below the package, e.g. ``("data", "robot.toml")``.

    Returns
    -------
    pathlib.Path
        A real filesystem path (pip always unpacks wheels, so the package's
        resources are plain files).

    Raises
    ------
    InputError
        If nothing is bundled there.

    Examples
    --------
    >>> bundled_path("data", "robot.toml").suffix
    '.toml'
    """
    path = Path(str(files("trackkit").joinpath(*parts)))
    if not path.exists():
        raise InputError(f"{'/'.join(parts)}: expected a file bundled with trackkit, found nothing there")
    return path


__all__ = ["bundled_path"]
