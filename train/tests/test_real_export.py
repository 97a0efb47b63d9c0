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
from sadp_train.errors import DatasetError
from sadp_train.fit import TrainConfig, fit
from sadp_train.model import ModelConfig


@pytest.fixture(scope="module")
def real_export(tmp_path_factory):
    root = tmp_path_factory.mktemp("real-export")
    subprocess.run([str(artifact("examples/export_fixture")), str(root)], cwd=ROOT, check=True, timeout=1800)
    return root / "export"


def _with_smooth_quaternions(src, dst):
    """The fixture's proprio and actions are random numbers, quaternions included (consecutive
    frames more than 180 degrees apart); give them a constant tool-down orientation, as every
    generated demonstration has, keeping everything else the exporter wrote."""
    import shutil

    import numpy as np
    from safetensors.numpy import load_file, save_file

    shutil.copytree(src, dst)
    t = load_file(str(dst / "dataset.safetensors"))
    t["proprio"][:, 15:19] = [1.0, 0.0, 0.0, 0.0]
    t["action"][:, 3:7] = [1.0, 0.0, 0.0, 0.0]
    save_file(t, str(dst / "dataset.safetensors"), metadata={"format": "sadp-training-set"})
    return dst


def test_refuses_the_random_quaternions_in_one_line(real_export):
    with pytest.raises(DatasetError, match=r"\.mcap: the (proprio TCP|action) quaternion changes sign between frames \d+ and \d+"):
        TrainingSet(real_export)


def test_reads_and_trains_on_the_rust_export(real_export, tmp_path):
    fixed = _with_smooth_quaternions(real_export, tmp_path / "export")
    data = TrainingSet(fixed)
    manifest = json.loads((fixed / "manifest.json").read_text())
    assert data.data_report["frames_in"] == manifest["n_frames"] and len(data.episodes) == len(manifest["episodes"])
    assert len(data) == manifest["n_frames"] - data.data_report["frames_dropped"]
    assert data.text_encoder.dim == manifest["text_encoder"]["dim"]
    # The exporter names each episode's scene seed; the set reports those it trains on.
    seeds = {(e["task"], e["seed"]) for i, e in enumerate(manifest["episodes"]) if i not in data.holdout}
    reported = {(task, s) for task, ranges in data.data_report["scenes"].items() for a, b in ranges for s in range(a, b + 1)}
    assert reported == seeds, (data.data_report["scenes"], seeds)
    assert data.dims["points"] == 512 and data.dims["proprio"] == 20 and data.dims["action"] == 7
    res = fit(fixed, tmp_path / "run", TrainConfig(epochs=1, batch_size=32, lr=1e-3), ModelConfig.tiny(),
              progress="none", threads=1)
    pj = json.loads((res.bundle / "policy.json").read_text())
    assert pj["text_encoder"]["id"] == manifest["text_encoder"]["id"]
    assert pj["provenance"]["dataset_manifest_sha256"] == data.manifest_sha256
    # The bundle says whose points it learned from: each task's plan objects, as exported.
    observed = {ep["task"]: ep["objects"] for ep in manifest["episodes"]}
    assert all(observed.values()) and pj["observes"] == observed == data.observes
    # And the observation contract its data were recorded under (docs/FORMATS.md).
    assert pj["observation"] == {"proprio": "sadp-proprio-1", "gripper": "position"}
