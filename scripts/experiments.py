#!/usr/bin/env python3
"""The paper's experiments on our simulator: the entry point of `make experiments`.

    .venv/bin/python scripts/experiments.py --help

The runner is the package scripts/experiments/ (plan.py: the protocol; runner.py: running its
units resumably; render.py: docs/RESULTS.md and the figures; cli.py: these options). Run as a
script, this file's folder is first on sys.path, so `experiments` below is that package (a
package takes precedence over a module of the same name).
"""

import sys
from pathlib import Path

if __name__ == "__main__":
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    from experiments.cli import main

    sys.exit(main())
