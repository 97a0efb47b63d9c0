"""The migration every training set goes through: the identical-frame collapse (labels, counts),
canonical quaternions, and the refusal of a sign flip that survives them."""

import json
import shutil

import numpy as np
import pytest
from safetensors.numpy import load_file, save_file

from sadp_train.dataset import TrainingSet, migrate
from sadp_train.errors import DatasetError


def _episode(n, labels, quat=(1.0, 0.0, 0.0, 0.0), points=4):
    """One episode of n frames whose TCP moves 1 cm per frame along x."""
    x = np.arange(n, dtype=np.float32) * 0.01
    proprio = np.zeros((n, 20), np.float32)
    proprio[:, 12] = x
    proprio[:, 15:19] = quat
    action = np.zeros((n, 8), np.float32)
    action[:, 0] = x + 0.01
    action[:, 3:7] = quat
    pts = np.tile(np.arange(points * 3, dtype=np.float32).reshape(1, points, 3), (n, 1, 1))
    return {"points": pts, "proprio": proprio, "action": action, "continuation": np.asarray(labels, np.uint8),
            "episode": np.zeros(n, np.int64), "frame": np.arange(n, dtype=np.int64), "task_id": np.zeros(n, np.int64),
            "subgoal_id": np.asarray([1] * n, np.int64), "subgoal_pos": np.zeros(n, np.int64), "text_emb": np.eye(3, 8, dtype=np.float32)}


def _hold(t, frames):
    """Make each frame in `frames` identical to the previous one (a settle / hold step)."""
    for k in frames:
        for name in ("points", "proprio", "action"):
            t[name][k] = t[name][k - 1]
    return t


MANIFEST = {"episodes": [{"file": "episodes/e0.mcap"}]}


def test_collapse_keeps_the_first_frame_of_a_run_with_the_runs_zero():
    # Segment A = frames 0..5 (0 on frame 5), B = 6..9. Frames 3, 4, 5, 6 repeat frame 2: the
    # boundary (frame 5) sits inside the run 2..6, as in the generated demonstrations.
    labels = [1, 1, 1, 1, 1, 0, 1, 1, 1, 0]
    t = _hold(_episode(10, labels), [3, 4, 5, 6])
    t["subgoal_id"][6:] = 2
    t["subgoal_pos"][6:] = 1
    out, rep = migrate(t, MANIFEST)
    # The run collapses within A (2..5); frame 6 repeats the observation but starts B, so it is
    # kept: it is the frame that teaches p_t to return to 1 right after a switch.
    assert out["source_frame"].tolist() == [0, 1, 2, 6, 7, 8, 9]
    assert out["frame"].tolist() == [0, 1, 2, 3, 4, 5, 6]  # renumbered
    assert out["continuation"].tolist() == [1, 1, 0, 1, 1, 1, 0]  # the kept frame carries the run's 0
    assert out["subgoal_id"].tolist() == [1, 1, 1, 2, 2, 2, 2]  # the kept frame is A's last frame
    assert rep["frames_in"] == 10 and rep["frames"] == 7 and rep["frames_dropped"] == 3
    assert rep["identical_runs"] == 1 and rep["boundaries_in_identical_runs"] == 1 and rep["segments_lost"] == 0
    # A run that holds a whole segment (two 0s) keeps one boundary and reports the lost segment.
    t2 = _hold(_episode(8, [1, 0, 1, 0, 1, 1, 1, 0]), [2, 3])
    out2, rep2 = migrate(t2, MANIFEST)
    assert out2["continuation"].tolist() == [1, 0, 1, 1, 1, 0] and rep2["segments_lost"] == 1


def test_collapse_tolerances():
    t = _episode(5, [1, 1, 1, 1, 0])
    t = _hold(t, [2])
    t["proprio"][2, 0] += 5e-7  # below 1e-6: still identical
    t["points"][2, 0, 0] += 5e-6  # below 1e-5 m
    assert migrate(t, MANIFEST)[1]["frames_dropped"] == 1
    t["points"][2, 0, 0] += 2e-5  # a point moved 25 um: a different frame
    assert migrate(t, MANIFEST)[1]["frames_dropped"] == 0


def test_quaternions_are_canonicalised():
    t = _episode(6, [1, 1, 1, 1, 1, 0], quat=(0.9999, 0.0, 0.0, 0.01))
    # The recorder's w >= 0 rule flipped qx on frames 2 and 4 (w ~ 0 around tool-down).
    t["proprio"][2, 15:19] = [-0.9999, 0.0, 0.0, -0.01]
    t["action"][4, 3:7] = [-0.9999, 0.0, 0.0, -0.01]
    out, rep = migrate(t, MANIFEST)
    assert (out["proprio"][:, 15] > 0).all() and (out["action"][:, 3] > 0).all()
    assert rep["quaternions_sign_changed"] == 2 and rep["quaternion_flips_removed"] == 4


def test_a_flip_that_survives_is_one_clear_line():
    t = _episode(6, [1, 1, 1, 1, 1, 0], quat=(0.6, 0.0, 0.0, 0.8))
    t["action"][3, 3:7] = [0.6, 0.0, 0.0, -0.8]  # qx > 0 both, dot = 0.36 - 0.64 < 0: a jump of > 180 deg
    with pytest.raises(DatasetError, match=r"episodes/e0.mcap: the action quaternion changes sign between frames 2 and 3"):
        migrate(t, MANIFEST)


def test_training_set_applies_the_migration_and_reports_it(small_set, tmp_path):
    dst = tmp_path / "held"
    shutil.copytree(small_set, dst)
    t = load_file(str(dst / "dataset.safetensors"))
    ep0 = np.nonzero(t["episode"] == 0)[0]
    zero = int(ep0[np.nonzero(t["continuation"][ep0] == 0)[0][0]])
    for k in (zero, zero + 1):  # the boundary and the next frame repeat the frame before
        for name in ("points", "proprio", "action"):
            t[name][k] = t[name][zero - 1]
    save_file(t, str(dst / "dataset.safetensors"))
    d = TrainingSet(dst)
    # The boundary collapses into its predecessor; the next segment's first frame is kept.
    assert d.data_report["frames_dropped"] == 1 and d.data_report["boundaries_in_identical_runs"] == 1
    assert len(d) == len(t["episode"]) - 1
    assert d.raw["continuation"][zero - 1] == 0  # the run's first frame now ends the segment
    m = json.loads((dst / "manifest.json").read_text())
    assert m["episodes"][0]["file"] in json.dumps(d.data_report) or d.data_report["holdout_episodes"] == []
