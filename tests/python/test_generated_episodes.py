"""Demonstrations written by `sadp-tui generate` open in Python with `mcap` +
`mcap-protobuf-support` alone, and their label revisions in the store reproduce the 1…10 pattern
with one 0 per subgoal, matching the recorded active-subgoal index of every frame.

The test builds and runs the real binary (`sadp-tui generate`, built by `workspace_build`) into a temporary
store."""

import json
import sqlite3
import subprocess
from pathlib import Path

import pytest
from mcap.reader import make_reader
from workspace_build import artifact
from mcap_protobuf.decoder import DecoderFactory

ROOT = Path(__file__).resolve().parents[2]
TASKS = ["put_rubbish_in_bin", "put_item_in_drawer"]


@pytest.fixture(scope="module")
def store(tmp_path_factory):
    data = tmp_path_factory.mktemp("generated")
    for task in TASKS:
        out = subprocess.run(
            [str(artifact("sadp-tui")), "--store", str(data),
             "generate", "--task", task, "--episodes", "3", "--seed", "100", "--quiet"],
            cwd=ROOT, check=True, timeout=3600, capture_output=True, text=True,
        )
        assert f"generate {task}: kept" in out.stdout, out.stdout + out.stderr
    return data


def rows(store):
    db = sqlite3.connect(store / "store.sqlite")
    try:
        return db.execute(
            "SELECT e.id, e.path, e.n_frames, e.meta_json, l.labels_json, l.author, l.revision "
            "FROM episodes e JOIN label_revisions l ON l.episode_id = e.id ORDER BY e.id"
        ).fetchall()
    finally:
        db.close()


def frames(path):
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        return [msg for _, _, _, msg in reader.iter_decoded_messages(topics=["/sadp/frame"])]


def test_episodes_are_registered_with_generator_labels(store):
    got = rows(store)
    assert len(got) >= 4, "at least two kept episodes per task"
    for _, path, n_frames, meta_json, labels_json, author, revision in got:
        assert author == "generator" and revision == 1
        meta = json.loads(meta_json)
        assert meta["success"] is True and meta["robot_kind"] == "sim"
        labels = json.loads(labels_json)
        assert labels["n_frames"] == n_frames
        assert len(labels["segments"]) == len(meta["plan"]["subgoals"])
        assert [s["text"] for s in labels["segments"]] == [s["text"] for s in meta["plan"]["subgoals"]]


def test_mcap_frames_decode_and_labels_follow_the_one_to_zero_pattern(store):
    for _, path, n_frames, meta_json, labels_json, _, _ in rows(store):
        path = Path(path) if Path(path).is_absolute() else store / path
        msgs = frames(path)
        assert len(msgs) == n_frames
        assert [m.step for m in msgs] == list(range(n_frames))
        assert all(len(m.proprio) == 20 and len(m.action) == 8 for m in msgs)
        segments = json.loads(labels_json)["segments"]
        continuation = [1] * n_frames
        for s in segments:
            continuation[s["last"]] = 0
        # One 0 per subgoal, the last frame a 0, and ones everywhere else (1…10 1…10 …).
        assert continuation.count(0) == len(segments)
        assert continuation[-1] == 0
        first = 0
        for k, s in enumerate(segments):
            assert s["first"] == first and s["last"] >= s["first"]
            assert continuation[s["first"]:s["last"] + 1] == [1] * (s["last"] - s["first"]) + [0]
            assert {m.subgoal_index for m in msgs[s["first"]:s["last"] + 1]} == {k}
            first = s["last"] + 1
        assert first == n_frames
