"""`python -m experiments` (with scripts/ on the path), the same as scripts/experiments.py."""

import sys

from .cli import main

sys.exit(main(prog="python -m experiments"))
