"""``python -m trackkit``: the same command line as the ``trackkit`` script."""

from trackkit.cli import app

if __name__ == "__main__":
    app(prog_name="trackkit")
