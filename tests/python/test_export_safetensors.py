"""The training set written by `sadp_sessions::export_training_set` loads with Python's
`safetensors` (no sadp code) with the shapes and dtypes of DESIGN.md §4.5, follows the indexing
contract of docs/FORMATS.md, and its continuation labels match the store's label revisions.

The fixture (store with two accepted, relabelled, queued episodes, then exported) is made by the
Rust example `sessions/examples/export_fixture.rs`, which writes the labels it stored to
`expected.json`."""

import hashlib
import json
import subprocess
from pathlib import Path

import numpy as np
import pytest
from safetensors.numpy import load_file
from workspace_build import artifact

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def export(tmp_path_factory):
    root = tmp_path_factory.mktemp("export")
    subprocess.run(
        [str(artifact("examples/export_fixture")), str(root)],
        cwd=ROOT,
        check=True,
        timeout=1800,
    )
    tensors = load_file(str(root / "export" / "dataset.safetensors"))
    manifest = json.loads((root / "export" / "manifest.json").read_text())
    expected = json.loads((root / "expected.json").read_text())
    return root, tensors, manifest, expected


def test_shapes_and_dtypes_follow_the_contract(export):
    _, t, manifest, _ = export
    n = manifest["n_frames"]
    n_texts, dim = len(manifest["texts"]), manifest["text_encoder"]["dim"]
    want = {
        "points": ((n, 512, 3), np.float32),
        "proprio": ((n, 20), np.float32),
        "action": ((n, 8), np.float32),
        "continuation": ((n,), np.uint8),
        "episode": ((n,), np.int64),
        "frame": ((n,), np.int64),
        "task_id": ((n,), np.int64),
        "subgoal_id": ((n,), np.int64),
        "subgoal_pos": ((n,), np.int64),
        "text_emb": ((n_texts, dim), np.float32),
        "source": ((n,), np.uint8),
    }
    assert set(t) == set(want)
    for name, (shape, dtype) in want.items():
        assert t[name].shape == shape, name
        assert t[name].dtype == dtype, name
        assert manifest["tensors"][name]["shape"] == list(shape)
    assert n == 80
    for name in ("points", "proprio", "action", "text_emb"):
        assert np.isfinite(t[name]).all(), name


def test_manifest_names_encoder_revisions_and_hash(export):
    root, _, manifest, expected = export
    data = (root / "export" / "dataset.safetensors").read_bytes()
    assert manifest["dataset_sha256"] == hashlib.sha256(data).hexdigest()
    assert manifest["text_encoder"]["id"].startswith("test-hash-encoder")
    assert manifest["text_encoder"]["dim"] == 384
    assert manifest["created_at"].endswith("Z")
    assert len(set(manifest["texts"])) == len(manifest["texts"])
    for ep, want in zip(manifest["episodes"], expected["episodes"]):
        assert ep["store_id"] == want["store_id"]
        assert ep["label_revision"] == want["label_revision"]
        assert ep["label_revision_number"] == 2


def test_continuation_and_indices_match_the_label_revisions(export):
    _, t, manifest, expected = export
    texts = manifest["texts"]
    for k, (ep, want) in enumerate(zip(manifest["episodes"], expected["episodes"])):
        rows = slice(ep["first_row"], ep["last_row"] + 1)
        assert t["continuation"][rows].tolist() == want["continuation"]
        assert (t["episode"][rows] == k).all()
        # The fixture's frames cycle policy (0), teleop (1), script (2); the manifest counts them.
        assert t["source"][rows].tolist() == [i % 3 for i in range(ep["n_frames"])]
        assert ep["frames_by_source"] == {"policy": 14, "teleop": 13, "script": 13}
        assert t["frame"][rows].tolist() == list(range(ep["n_frames"]))
        assert {texts[i] for i in t["task_id"][rows]} == {ep["instruction"]}
        for pos, seg in enumerate(want["segments"]):
            seg_rows = slice(ep["first_row"] + seg["first"], ep["first_row"] + seg["last"] + 1)
            assert (t["subgoal_pos"][seg_rows] == pos).all()
            assert {texts[i] for i in t["subgoal_id"][seg_rows]} == {seg["text"]}
            # y = 0 exactly on the segment's last frame
            assert t["continuation"][ep["first_row"] + seg["last"]] == 0
    emb = t["text_emb"]
    assert np.allclose(np.linalg.norm(emb, axis=1), 1.0, atol=1e-5)
