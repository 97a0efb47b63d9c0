"""The workspace's Rust binaries and examples for the Python tests, built once per test session
with the command the Rust end-to-end tests use (`BUILD_ALL` in tests/src/lib.rs): the Rust test
command itself without running the tests, so cargo resolves the same features and finds that
build's artifacts fresh, instead of compiling the dependency tree again (`cargo run -p X` would).
It builds the binaries (for their crates' integration tests) and the examples."""

import os
import shutil
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
BUILD_ALL = ["test", "-q", "--workspace", "--no-run"]
_built = False


def target_dir() -> Path:
    return Path(os.environ.get("CARGO_TARGET_DIR", ROOT / "target"))


def artifact(relative: str) -> Path:
    """`target/debug/<relative>` (a binary, or `examples/<name>`), built first if cargo is here."""
    global _built
    cargo = shutil.which("cargo")
    if cargo is not None and not _built:
        subprocess.run([cargo, *BUILD_ALL], cwd=ROOT, check=True, timeout=3600)
        _built = True
    path = target_dir() / "debug" / relative
    if not path.exists():
        pytest.skip(f"{path} is not built and cargo is not installed")
    return path
