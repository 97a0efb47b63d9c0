"""The workspace's Rust binaries and examples for the Python tests, built once by the test command
(`make test`: `cargo test --workspace` builds every binary and example, then the Python tests
run). No test builds anything: the folder comes from `SADP_TEST_BINS` (`target/debug`, set by
`make test`), and a missing variable or file is a failure that names the command to run."""

import os
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
BINS_VAR = "SADP_TEST_BINS"
HOW = ("run `make test` (or `cargo test --workspace --no-run` and then "
       "SADP_TEST_BINS=target/debug python -m pytest ...)")


def artifact(relative: str) -> Path:
    """`$SADP_TEST_BINS/<relative>` (a binary, or `examples/<name>`)."""
    folder = os.environ.get(BINS_VAR)
    if not folder:
        pytest.fail(f"{BINS_VAR} is not set: these tests run the built binaries; {HOW}")
    base = Path(folder)
    if not base.is_absolute():
        base = ROOT / base
    path = base / relative
    if not path.is_file():
        pytest.fail(f"{path} is not built: {HOW}")
    return path
