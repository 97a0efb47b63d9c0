"""The trainer on the real exporter's output (`sadp_sessions::export_training_set`, via the
sessions example that builds a store with queued, relabelled episodes and exports it)."""

import json
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "tests" / "python"))

from workspace_build import artifact  # noqa: E402, I001

from sadp_train.dataset import TrainingSet
from sadp_train.fit import TrainConfig, fit
from sadp_train.model import ModelConfig


@pytest.fixture(scope="module")
def real_export(tmp_path_factory):
    root = tmp_path_factory.mktemp("real-export")
    subprocess.run([str(artifact("examples/export_fixture")), str(root)], cwd=ROOT, check=True, timeout=1800)
    return root / "export"


def test_reads_and_trains_on_the_rust_export(real_export, tmp_path):
    data = TrainingSet(real_export)
    manifest = json.loads((real_export / "manifest.json").read_text())
    assert len(data) == manifest["n_frames"] and len(data.episodes) == len(manifest["episodes"])
    assert data.text_encoder.dim == manifest["text_encoder"]["dim"]
    assert data.dims["points"] == 512 and data.dims["proprio"] == 20 and data.dims["action"] == 8
    res = fit(real_export, tmp_path / "run", TrainConfig(epochs=1, batch_size=32, lr=1e-3), ModelConfig.tiny(),
              progress="none", threads=1)
    pj = json.loads((res.bundle / "policy.json").read_text())
    assert pj["text_encoder"]["id"] == manifest["text_encoder"]["id"]
    assert pj["provenance"]["dataset_manifest_sha256"] == data.manifest_sha256
