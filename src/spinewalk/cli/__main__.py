"""``python -m spinewalk.cli``: the same command line as ``spinewalk``."""

from . import main

main(prog_name="spinewalk")
