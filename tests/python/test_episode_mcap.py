"""The episode file decodes with Python's `mcap` + `mcap-protobuf-support` alone (no sadp code):
every channel names its protobuf schema, every message decodes, and the values are those the
recorder was given (DESIGN.md §4.3, docs/FORMATS.md).

The fixture is written by the Rust example `sessions/examples/episode_fixture.rs`, which also
writes `<file>.expected.json` computed from the source values."""

import hashlib
import json
import struct
import subprocess
from pathlib import Path

import pytest
from mcap.reader import make_reader
from workspace_build import artifact
from mcap_protobuf.decoder import DecoderFactory

ROOT = Path(__file__).resolve().parents[2]

SCHEMAS = {
    "/sadp/frame": "sadp.Frame",
    "/sadp/target_points": "foxglove.PointCloud",
    "/sadp/tcp": "foxglove.PoseInFrame",
    "/sadp/camera/rgb": "foxglove.RawImage",
    "/sadp/events": "foxglove.Log",
}


@pytest.fixture(scope="module")
def episode(tmp_path_factory):
    path = tmp_path_factory.mktemp("episode") / "fixture.mcap"
    subprocess.run(
        [str(artifact("examples/episode_fixture")), str(path)],
        cwd=ROOT,
        check=True,
        timeout=1800,
    )
    expected = json.loads(Path(str(path) + ".expected.json").read_text())
    return path, expected


def f32(x):
    """The float32 value of x (the JSON holds the f32 values widened to f64)."""
    return struct.unpack("<f", struct.pack("<f", x))[0]


def test_every_channel_names_its_protobuf_schema(episode):
    path, _ = episode
    with open(path, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        assert summary is not None, "the file must have a summary section"
        assert summary.chunk_indexes, "the file must be chunked and indexed"
        topics = {}
        for channel in summary.channels.values():
            schema = summary.schemas[channel.schema_id]
            assert schema.encoding == "protobuf"
            assert channel.message_encoding == "protobuf"
            assert len(schema.data) > 0, f"{channel.topic}: empty FileDescriptorSet"
            topics[channel.topic] = schema.name
        assert topics == SCHEMAS
        assert all(c.compression == "zstd" for c in summary.chunk_indexes)


def test_metadata_record_carries_the_episode(episode):
    path, expected = episode
    with open(path, "rb") as f:
        records = [m for m in make_reader(f).iter_metadata() if m.name == "sadp.episode"]
    assert len(records) == 2, "one record at the start, one at finish"
    first, last = records[0].metadata, records[-1].metadata
    assert first["success"] == "unknown"
    for key, value in expected["metadata"].items():
        assert last[key] == value, key
    assert last["n_frames"] == str(expected["n_frames"])
    plan = json.loads(last["plan"])
    assert plan["instruction"] == last["instruction"]


def test_messages_decode_to_the_recorded_values(episode):
    path, expected = episode
    frames, clouds, poses, images, logs = [], [], [], [], []
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        for schema, channel, message, proto in reader.iter_decoded_messages():
            {
                "/sadp/frame": frames,
                "/sadp/target_points": clouds,
                "/sadp/tcp": poses,
                "/sadp/camera/rgb": images,
                "/sadp/events": logs,
            }[channel.topic].append((message, proto))
    n = expected["n_frames"]
    assert len(frames) == len(clouds) == len(poses) == n
    assert len(images) == expected["n_rgb"]
    assert len(logs) == expected["n_events"]

    digest = hashlib.sha256()
    for _, cloud in clouds:
        assert cloud.frame_id == "world"
        assert cloud.point_stride == 12
        assert [(fl.name, fl.offset, fl.type) for fl in cloud.fields] == [
            ("x", 0, 7), ("y", 4, 7), ("z", 8, 7)  # FLOAT32
        ]
        assert len(cloud.data) == expected["n_points"] * 12
        digest.update(cloud.data)
    assert digest.hexdigest() == expected["points_sha256"], "point clouds are bit-exact"

    by_step = {s["step"]: s for s in expected["steps"]}
    sources = {1: "policy", 2: "teleop", 3: "script"}
    for message, frame in frames:
        assert abs(message.log_time - frame.t * 1e9) <= 1
        want = by_step.get(frame.step)
        if want is None:
            continue
        assert frame.t == want["t"]
        assert list(frame.proprio) == [f32(v) for v in want["proprio"]]
        assert list(frame.action) == [f32(v) for v in want["action"]]
        assert frame.subgoal_index == want["subgoal_index"]
        assert sources[frame.source] == want["source"]
        if want["p_t"] is None:
            assert not frame.HasField("p_t")
        else:
            assert frame.p_t == f32(want["p_t"])
        _, pose = poses[frame.step]
        p = pose.pose
        got = [p.position.x, p.position.y, p.position.z,
               p.orientation.x, p.orientation.y, p.orientation.z, p.orientation.w]
        assert got == want["tcp"]
        assert pose.frame_id == "world"

    _, image = images[0]
    assert image.encoding == "rgb8"
    assert image.step == image.width * 3
    assert len(image.data) == image.width * image.height * 3
    assert logs[1][1].message == "subgoal 1"
    assert logs[1][1].level == 2  # INFO
