"""``python cli.py …`` from a checkout: a shim for the ``trackkit`` command line.

The command line itself is :data:`trackkit.cli.app` (the installed ``trackkit``
script and ``python -m trackkit``); this file is not installed.
"""

from trackkit.cli import app

if __name__ == "__main__":
    app(prog_name="trackkit")
