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
    assert b["points"].shape == (2, 2, 64, 3) and b["proprio"].shape == (2, 2, 20) and b["action"].shape == (2, 4, 7)
    assert TrainingSet(small_set, actions="absolute").batch(torch.tensor([first]))["action"].shape == (1, 4, 8)
    assert b["task_emb"].shape == (2, 384) and b["subgoal_emb"].shape == (2, 384)
    np.testing.assert_array_equal(b["task_emb"][0].numpy(), d.raw["text_emb"][d.raw["task_id"][first]])


def test_normalisers_map_to_unit_range(small_set):
    for kind in ("relative", "absolute"):
        d = TrainingSet(small_set, actions=kind)
        for t in (d.points, d.proprio, d.action):
            assert t.min() >= -1 - 1e-5 and t.max() <= 1 + 1e-5
        assert torch.isfinite(d.action).all()
        a = d.normaliser["action"]
        np.testing.assert_allclose(a.unnormalise(d.action.numpy()), d.chunks_raw, atol=1e-5)
    # Constant action dimensions (the quaternion, the relative rotation here) are widened to
    # centre +/- 5e-5 only: the normalised value is 0, and a unit of sampling noise is 5e-5.
    lo, hi = a.min, a.max
    np.testing.assert_allclose(hi[3:7] - lo[3:7], 1e-4, rtol=1e-3)
    np.testing.assert_allclose(d.action[..., 3].numpy(), 0.0, atol=1e-3)
    # Inputs keep the +/-1 widening (the proprio quaternion is constant too).
    p = d.normaliser["proprio"]
    np.testing.assert_allclose(p.max[15:19] - p.min[15:19], 2.0, rtol=1e-6)


def test_flat_dimension_rule():
    from sadp_train.normalizer import ACTION_FLAT_HALF_WIDTH, MinMax

    x = np.array([[0.5, 0.0, 1.0], [0.5, 2.0, 1.00005]], dtype=np.float32)
    inp, act = MinMax.fit(x), MinMax.fit(x, ACTION_FLAT_HALF_WIDTH)
    np.testing.assert_allclose(inp.min, [-0.5, 0.0, 0.000025], atol=1e-6)
    np.testing.assert_allclose(act.min, [0.5 - 5e-5, 0.0, 1.000025 - 5e-5], atol=1e-7)
    np.testing.assert_allclose(act.max, [0.5 + 5e-5, 2.0, 1.000025 + 5e-5], atol=1e-7)
    # A sampled value at the edge of the unit range is 5e-5 from the constant, not 1.
    assert abs(float(act.unnormalise(np.array([1.0, 0.0, 0.0]))[0]) - 0.5) <= 5.1e-5


def test_points_prefix_and_holdout(small_set):
    d = TrainingSet(small_set, points=16, holdout=None)
    assert d.dims["points"] == 16 and d.data_report["points"] == {"stored": 64, "used": 16}
    np.testing.assert_array_equal(d.raw["points"][0], TrainingSet(small_set).raw["points"][0][:16])
    # 12 episodes: 10 % -> 1 held out, the same one every time, excluded from the training rows.
    assert len(d.holdout) == 1 and d.holdout == TrainingSet(small_set, holdout=None).holdout
    assert set(d.raw["episode"][d.val_rows]) == set(d.holdout)
    assert not set(d.raw["episode"][d.train_rows]) & set(d.holdout)
    assert len(d.train_rows) + len(d.val_rows) == len(d)
    assert len(TrainingSet(small_set, holdout=3).holdout) == 3
    with pytest.raises(DatasetError, match="--points 65"):
        TrainingSet(small_set, points=65)
    with pytest.raises(DatasetError, match="--holdout 12"):
        TrainingSet(small_set, holdout=12)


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


def test_demonstration_scenes_are_seed_ranges_per_task_and_absent_for_older_manifests(small_set):
    from sadp_train.dataset import TrainingSet, demonstration_scenes

    ep = lambda task, seed: {"task": task, "seed": seed, "file": f"{task}-{seed}.mcap"}  # noqa: E731
    m = {"episodes": [ep("close_drawer", s) for s in (5, 0, 1, 2, 7, 6, 2)] + [ep("open_drawer", 100000)]}
    assert demonstration_scenes(m) == {"close_drawer": [[0, 2], [5, 7]], "open_drawer": [[100000, 100000]]}
    # One episode without a seed (exported before episodes named it): the set does not say.
    m["episodes"].append({"task": "close_drawer", "file": "old.mcap"})
    assert demonstration_scenes(m) is None
    assert demonstration_scenes(m, [0, 1, 7]) == {"close_drawer": [[0, 0], [5, 5]], "open_drawer": [[100000, 100000]]}
    # The training set reports the scenes it trains on (not the held-out ones) for the provenance.
    data = TrainingSet(small_set, holdout=2)
    manifest = json.loads((small_set / "manifest.json").read_text())
    trained = {(e["task"], e["seed"]) for i, e in enumerate(manifest["episodes"]) if i not in data.holdout}
    reported = {(task, s) for task, ranges in data.data_report["scenes"].items() for a, b in ranges for s in range(a, b + 1)}
    assert data.holdout and reported == trained and len(trained) == 12 - len(data.holdout)


def test_observed_objects_per_task_and_older_manifests():
    from sadp_train.dataset import observed_objects

    ep = lambda task, objects: {"task": task, "objects": objects, "file": f"{task}.mcap"}  # noqa: E731
    m = {"episodes": [ep("close_drawer", ["drawer", "handle", "cabinet"]), ep("open_drawer", ["drawer", "handle", "cabinet"]),
                      ep("close_drawer", ["drawer", "handle", "cabinet"])]}
    assert observed_objects(m) == {"close_drawer": ["drawer", "handle", "cabinet"], "open_drawer": ["drawer", "handle", "cabinet"]}
    # Exported before episodes named their objects: the bundle does not say.
    assert observed_objects({"episodes": [{"task": "close_drawer", "file": "a.mcap"}]}) is None
    m["episodes"].append(ep("close_drawer", ["drawer", "handle"]))
    with pytest.raises(DatasetError, match=r"close_drawer\.mcap: task close_drawer observes drawer, handle, an earlier episode drawer, handle, cabinet"):
        observed_objects(m)
