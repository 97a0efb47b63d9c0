"""`python -m sadp_experiments`, the same as the `sadp-experiments` command."""

import sys

from .cli import main

sys.exit(main(prog="python -m sadp_experiments"))
