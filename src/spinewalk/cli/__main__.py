"""``python -m spinewalk.cli``: the same command line as ``spinewalk``."""

from . import app

app(prog_name="spinewalk")
