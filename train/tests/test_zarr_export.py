"""`sadp-train export-zarr`: a training set as DP3's zarr layout, read back the way DP3's
`ReplayBuffer.copy_from_path` reads it (zarr.open, meta/episode_ends, data/*), frame for frame."""

import json
import subprocess
import sys

import numpy as np
import pytest
from safetensors.numpy import load_file, save_file

from sadp_train.dataset import TrainingSet
from sadp_train.errors import DatasetError
from sadp_train.synthetic import TASKS, write_synthetic
from sadp_train.zarr_export import ZarrExportError, export_zarr

zarr = pytest.importorskip("zarr")

PER_FRAME = ("points", "proprio", "action", "continuation", "episode", "frame", "task_id", "subgoal_id", "subgoal_pos")


def copy_from_path(path):
    """DP3's ReplayBuffer.copy_from_path with the numpy backend (diffusion_policy_3d/common/
    replay_buffer.py): open the group read-only, load meta/* and data/* into memory, and the
    constructor's checks (data, meta, meta/episode_ends; every data array has episode_ends[-1] rows)."""
    root = zarr.open(str(path), mode="r")
    assert "data" in root and "meta" in root and "episode_ends" in root["meta"]
    meta = {key: value[:] for key, value in root["meta"].arrays()}
    data = {key: root["data"][key][:] for key in root["data"].array_keys()}
    for key, value in data.items():
        assert value.shape[0] == meta["episode_ends"][-1], key
    return {"meta": meta, "data": data, "attrs": dict(root.attrs)}


def _set(tmp_path, name, edit=None):
    folder = write_synthetic(tmp_path / name, episodes=5, points=32, seed=3)
    if edit:
        t = load_file(str(folder / "dataset.safetensors"))
        save_file(edit(t), str(folder / "dataset.safetensors"))
    return folder


def _shuffled(t):
    """The same frames in another row order (the export restores episode and frame order)."""
    order = np.random.default_rng(0).permutation(t["episode"].shape[0])
    return {k: (v if k == "text_emb" else np.ascontiguousarray(v[order])) for k, v in t.items()}


def _held(t):
    """Frames 3 and 4 of episode 1 repeat frame 2 (a settle step): `fit` trains on one of them."""
    rows = np.nonzero(t["episode"] == 1)[0]
    for k in (3, 4):
        for name in ("points", "proprio", "action"):
            t[name][rows[k]] = t[name][rows[2]]
    return t


def test_the_layout_is_dp3s_zarr_format_2(tmp_path):
    out = tmp_path / "set.zarr"
    export_zarr(_set(tmp_path, "set"), out, progress="none")
    assert json.loads((out / ".zgroup").read_text()) == {"zarr_format": 2}
    pc = json.loads((out / "data" / "point_cloud" / ".zarray").read_text())
    assert pc["dtype"] == "<f4" and pc["chunks"] == [100, 32, 3]
    assert pc["compressor"]["id"] == "blosc" and pc["compressor"]["cname"] == "zstd" and pc["compressor"]["clevel"] == 3
    ends = json.loads((out / "meta" / "episode_ends" / ".zarray").read_text())
    assert ends["dtype"] == "<i8"
    rb = copy_from_path(out)
    expected = {"point_cloud": np.float32, "state": np.float32, "action": np.float32, "continuation": np.uint8,
                "subgoal_index": np.int64, "subgoal_id": np.int64, "task_id": np.int64, "frame": np.int64}
    assert {k: v.dtype for k, v in rb["data"].items()} == {k: np.dtype(v) for k, v in expected.items()}
    n = int(rb["meta"]["episode_ends"][-1])
    assert rb["data"]["point_cloud"].shape == (n, 32, 3)
    assert rb["data"]["state"].shape == (n, 20) and rb["data"]["action"].shape == (n, 8)
    assert rb["attrs"]["format"] == "sadp-dp3-zarr" and len(rb["attrs"]["columns"]["state"]) == 20
    assert not (tmp_path / "set.zarr.partial").exists()


def test_exported_frames_equal_the_source_frames_episode_by_episode(tmp_path):
    src = _set(tmp_path, "set", _shuffled)
    out = tmp_path / "set.zarr"
    summary = export_zarr(src, out, frames="exported", progress="none")
    t = load_file(str(src / "dataset.safetensors"))
    manifest = json.loads((src / "manifest.json").read_text())
    rb = copy_from_path(out)
    data, ends, attrs = rb["data"], rb["meta"]["episode_ends"], rb["attrs"]
    assert ends.dtype == np.int64 and len(ends) == 5 and summary["frames"] == ends[-1] == t["episode"].shape[0]
    np.testing.assert_array_equal(rb["meta"]["text_emb"], t["text_emb"])
    assert attrs["texts"] == manifest["texts"] and attrs["frames"] == "exported"
    start = 0
    for e, end in enumerate(ends.tolist()):
        rows = np.nonzero(t["episode"] == e)[0]
        rows = rows[np.argsort(t["frame"][rows])]
        assert end - start == len(rows)
        got = slice(start, end)
        for ours, theirs in (("point_cloud", "points"), ("state", "proprio"), ("action", "action"), ("continuation", "continuation"),
                             ("subgoal_index", "subgoal_pos"), ("subgoal_id", "subgoal_id"), ("task_id", "task_id"), ("frame", "frame")):
            np.testing.assert_array_equal(data[ours][got], t[theirs][rows], err_msg=f"episode {e} {ours}")
        assert data["continuation"][end - 1] == 0  # every episode ends a segment
        ep = attrs["episodes"][e]
        assert (ep["start"], ep["end"], ep["source_index"]) == (start, end, e)
        assert ep["file"] == manifest["episodes"][e]["file"] and ep["seed"] == manifest["episodes"][e]["seed"]
        assert ep["instruction"] == manifest["texts"][int(t["task_id"][rows[0]])] == attrs["instructions"][e]
        assert [s["text"] for s in ep["subgoals"]] == TASKS[ep["instruction"]]
        for s in ep["subgoals"]:
            assert (data["subgoal_index"][s["start"]:s["end"]] == s["index"]).all()
            assert (data["subgoal_id"][s["start"]:s["end"]] == s["text_id"]).all()
            assert attrs["texts"][s["text_id"]] == s["text"]
            assert data["continuation"][s["end"] - 1] == 0 and (data["continuation"][s["start"]:s["end"] - 1] == 1).all()
        start = end


def test_trained_frames_are_the_frames_fit_trains_on(tmp_path):
    src = _set(tmp_path, "set", _held)
    out = tmp_path / "set.zarr"
    export_zarr(src, out, progress="none")  # the default: --frames trained
    rb = copy_from_path(out)
    raw = TrainingSet(src).raw
    data, ends = rb["data"], rb["meta"]["episode_ends"]
    assert rb["attrs"]["frames"] == "trained" and rb["attrs"]["data_report"]["frames_dropped"] == 2
    assert data["state"].shape[0] == raw["proprio"].shape[0] == load_file(str(src / "dataset.safetensors"))["episode"].shape[0] - 2
    for ours, theirs in (("point_cloud", "points"), ("state", "proprio"), ("action", "action"), ("continuation", "continuation"),
                         ("subgoal_index", "subgoal_pos"), ("subgoal_id", "subgoal_id"), ("frame", "source_frame")):
        np.testing.assert_array_equal(data[ours], raw[theirs], err_msg=ours)
    np.testing.assert_array_equal(ends, np.nonzero(np.diff(np.append(raw["episode"], -1)))[0] + 1)
    assert data["frame"][ends[0]:ends[1]][:4].tolist() == [0, 1, 2, 5]  # frames 3, 4 collapsed into 2


def test_a_missing_or_malformed_set_and_an_existing_output_are_refused(tmp_path):
    with pytest.raises(DatasetError, match="nowhere/dataset.safetensors not found"):
        export_zarr(tmp_path / "nowhere", tmp_path / "a.zarr", progress="none")
    bad = _set(tmp_path, "bad", lambda t: {k: v for k, v in t.items() if k != "subgoal_pos"})
    with pytest.raises(DatasetError, match="tensor `subgoal_pos` is missing"):
        export_zarr(bad, tmp_path / "b.zarr", progress="none")
    (tmp_path / "taken.zarr").mkdir()
    with pytest.raises(ZarrExportError, match="taken.zarr already exists"):
        export_zarr(_set(tmp_path, "ok"), tmp_path / "taken.zarr", progress="none")
    with pytest.raises(ZarrExportError, match="no such folder"):
        export_zarr(tmp_path / "ok", tmp_path / "missing" / "c.zarr", progress="none")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bad", "ok", "taken.zarr"]  # nothing half-written


def test_the_command_line_reports_one_line(tmp_path):
    (tmp_path / "set").mkdir()
    (tmp_path / "set" / "manifest.json").write_text("{not json")
    (tmp_path / "set" / "dataset.safetensors").write_bytes(b"")
    p = subprocess.run([sys.executable, "-m", "sadp_train", "export-zarr", str(tmp_path / "set"), "--out", str(tmp_path / "o.zarr")],
                       capture_output=True, text=True, timeout=120)
    lines = [line for line in p.stderr.splitlines() if line.strip()]
    assert p.returncode == 1 and len(lines) == 1, p.stderr
    assert lines[0].startswith("sadp-train: DatasetError:") and "manifest.json: not valid JSON" in lines[0]
    assert not (tmp_path / "o.zarr").exists()
