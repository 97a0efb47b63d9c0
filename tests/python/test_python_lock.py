"""The Python environment is the locked one: constraints.txt (the lock `make setup` installs with
`pip install -r requirements.txt -c constraints.txt`) pins every requirement of requirements.txt
at a version that requirement allows, and the venv running the tests holds exactly those versions.

That the exporter's ONNX graphs load in this onnxruntime is train/tests/test_export.py
(`test_bundle_parity`, `test_graph_inputs_are_static_except_batch`: every graph of a fresh bundle
in `onnxruntime.InferenceSession`); here, that this onnxruntime is the pinned one."""

import importlib.metadata
import re
from pathlib import Path

import pytest
from packaging.requirements import Requirement
from packaging.utils import canonicalize_name

ROOT = Path(__file__).resolve().parents[2]
# Installed without a pin on purpose: the venv's own tools, our editable trainer and experiments runner.
UNPINNED = {"pip", "setuptools", "wheel", "sadp-train", "sadp-experiments"}


def requirements() -> list[Requirement]:
    out = []
    for line in (ROOT / "requirements.txt").read_text().splitlines():
        line = re.sub(r"\s+#.*$", "", line).strip()
        if line and not line.startswith("#"):
            out.append(Requirement(line))
    return out


def constraints() -> dict[str, str]:
    pins = {}
    for n, line in enumerate((ROOT / "constraints.txt").read_text().splitlines(), 1):
        line = line.strip()
        if not line or line.startswith("#"):
            continue
        name, sep, version = line.partition("==")
        assert sep and version and not re.search(r"[;@\s]", version), (
            f"constraints.txt line {n}: {line!r} is not NAME==VERSION (refresh it with `make lock`)"
        )
        pins[canonicalize_name(name)] = version
    return pins


def test_every_requirement_is_pinned_at_a_version_it_allows():
    pins = constraints()
    for req in requirements():
        name = canonicalize_name(req.name)
        assert name in pins, f"requirements.txt: {req.name} has no pin in constraints.txt (run `make lock`)"
        assert req.specifier.contains(pins[name], prereleases=True), (
            f"requirements.txt: {req} does not allow constraints.txt's {req.name}=={pins[name]} (run `make lock`)"
        )


def test_the_venv_holds_the_locked_versions_and_nothing_else():
    pins = constraints()
    installed = {canonicalize_name(d.metadata["Name"]): d.version for d in importlib.metadata.distributions()}
    wrong = [f"{n} {v} (constraints.txt: {pins[n]})" for n, v in sorted(installed.items()) if n in pins and v != pins[n]]
    stray = [f"{n} {v}" for n, v in sorted(installed.items()) if n not in pins and n not in UNPINNED]
    assert not wrong, "the venv is not the locked one: " + ", ".join(wrong) + " (`make setup` installs the lock; `make lock` refreshes it)"
    assert not stray, "installed but not in constraints.txt: " + ", ".join(stray) + " (add it to requirements.txt and run `make lock`)"


def test_onnxruntime_is_the_pinned_one():
    ort = pytest.importorskip("onnxruntime")
    pinned = [str(r.specifier) for r in requirements() if canonicalize_name(r.name) == "onnxruntime"]
    assert pinned and pinned[0].startswith("=="), "requirements.txt pins onnxruntime exactly (the Rust runtime loads its library)"
    assert ort.__version__ == pinned[0][2:] == constraints()["onnxruntime"]
