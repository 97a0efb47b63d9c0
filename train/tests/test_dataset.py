"""Reading the §4.5 training set: windows, padding, normalisers, and clear errors on bad input."""

import json
import shutil

import numpy as np
import pytest
import torch
from safetensors.numpy import load_file, save_file

from sadp_train.dataset import TrainingSet
from sadp_train.errors import DatasetError


def test_windows_and_edge_padding(small_set):
    d = TrainingSet(small_set)
    assert len(d) == d.raw["points"].shape[0]
    ep, first, last = d.episodes[1]
    # First frame of an episode: the observation window repeats it.
    assert d.obs_rows[first].tolist() == [first, first]
    assert d.obs_rows[first + 3].tolist() == [first + 2, first + 3]
    # Action chunk from t, the last frame repeated at the end.
    assert d.act_rows[first].tolist() == [first, first + 1, first + 2, first + 3]
    assert d.act_rows[last - 1].tolist() == [last - 1, last, last, last]
    assert d.act_rows[last].tolist() == [last] * 4
    b = d.batch(torch.tensor([first, last]))
    assert b["points"].shape == (2, 2, 64, 3) and b["proprio"].shape == (2, 2, 20) and b["action"].shape == (2, 4, 8)
    assert b["task_emb"].shape == (2, 384) and b["subgoal_emb"].shape == (2, 384)
    np.testing.assert_array_equal(b["task_emb"][0].numpy(), d.raw["text_emb"][d.raw["task_id"][first]])


def test_normalisers_map_to_unit_range(small_set):
    d = TrainingSet(small_set)
    for t in (d.points, d.proprio, d.action):
        assert t.min() >= -1 - 1e-5 and t.max() <= 1 + 1e-5
    # Constant dimensions (the quaternion here) stay finite and map to 0.
    assert torch.isfinite(d.action).all()
    np.testing.assert_allclose(d.action[:, 3].numpy(), 0.0, atol=1e-6)
    a = d.normaliser["action"]
    np.testing.assert_allclose(a.unnormalise(d.action.numpy()), d.raw["action"], atol=1e-5)


def _rewrite(src, dst, edit_tensors=None, edit_manifest=None):
    shutil.copytree(src, dst)
    t = load_file(str(dst / "dataset.safetensors"))
    if edit_tensors:
        t = edit_tensors(t)
    save_file(t, str(dst / "dataset.safetensors"))
    if edit_manifest:
        m = json.loads((dst / "manifest.json").read_text())
        (dst / "manifest.json").write_text(json.dumps(edit_manifest(m)))
    return dst


def test_missing_tensor(small_set, tmp_path):
    bad = _rewrite(small_set, tmp_path / "d", lambda t: {k: v for k, v in t.items() if k != "subgoal_pos"})
    with pytest.raises(DatasetError, match="`subgoal_pos` is missing"):
        TrainingSet(bad)


def test_wrong_dtype(small_set, tmp_path):
    bad = _rewrite(small_set, tmp_path / "d", lambda t: {**t, "action": t["action"].astype(np.float64)})
    with pytest.raises(DatasetError, match="`action` has dtype float64, expected float32"):
        TrainingSet(bad)


def test_empty_dataset(small_set, tmp_path):
    def empty(t):
        return {k: (v if k == "text_emb" else v[:0]) for k, v in t.items()}

    with pytest.raises(DatasetError, match="empty"):
        TrainingSet(_rewrite(small_set, tmp_path / "d", empty))


def test_labels_without_a_zero(small_set, tmp_path):
    def no_zero(t):
        c = t["continuation"].copy()
        c[t["episode"] == 2] = 1
        return {**t, "continuation": c}

    with pytest.raises(DatasetError, match="synthetic-0002.mcap: its continuation labels have no 0"):
        TrainingSet(_rewrite(small_set, tmp_path / "d", no_zero))


def test_text_index_out_of_range_and_missing_files(small_set, tmp_path):
    def bad_sg(t):
        s = t["subgoal_id"].copy()
        s[5] = 999
        return {**t, "subgoal_id": s}

    with pytest.raises(DatasetError, match=r"`subgoal_id`\[5\] = 999"):
        TrainingSet(_rewrite(small_set, tmp_path / "a", bad_sg))
    with pytest.raises(DatasetError, match="lists 3 texts"):
        TrainingSet(_rewrite(small_set, tmp_path / "b", edit_manifest=lambda m: {**m, "texts": m["texts"][:3]}))
    with pytest.raises(DatasetError, match="nowhere/dataset.safetensors not found"):
        TrainingSet(tmp_path / "nowhere")
