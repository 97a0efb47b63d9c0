"""What the LeRobot export reads from a training-set episode's MCAP file (docs/FORMATS.md,
"Episode file"): its plan (the last `sadp.episode` record) and its camera images by step. The two
messages needed are decoded from the protobuf wire format here (sadp.Frame's `step`, field 2;
foxglove.RawImage's width 2, height 3, encoding 4, data 6), so the venv needs no protobuf."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

FRAME_TOPIC = "/sadp/frame"
RGB_TOPIC = "/sadp/camera/rgb"


def _varint(buf: bytes, i: int) -> tuple[int, int]:
    value, shift = 0, 0
    while True:
        b = buf[i]
        i += 1
        value |= (b & 0x7F) << shift
        if b < 0x80:
            return value, i
        shift += 7


def fields(buf: bytes) -> dict[int, object]:
    """Top-level fields of a protobuf message: number -> int (varint, fixed32, fixed64) or bytes
    (length-delimited); the last occurrence wins."""
    out, i = {}, 0
    while i < len(buf):
        key, i = _varint(buf, i)
        number, wire = key >> 3, key & 7
        if wire == 0:
            out[number], i = _varint(buf, i)
        elif wire == 1:
            out[number], i = int.from_bytes(buf[i : i + 8], "little"), i + 8
        elif wire == 2:
            n, i = _varint(buf, i)
            out[number], i = bytes(buf[i : i + n]), i + n
        elif wire == 5:
            out[number], i = int.from_bytes(buf[i : i + 4], "little"), i + 4
        else:
            raise ValueError(f"protobuf wire type {wire} not supported")
    return out


def plan(path: Path) -> dict | None:
    """The plan of the file's last `sadp.episode` record, or None (no file, damaged, none)."""
    if not path or not Path(path).is_file():
        return None
    try:
        from mcap.reader import make_reader

        with open(path, "rb") as f:
            records = [m for m in make_reader(f).iter_metadata() if m.name == "sadp.episode"]
        return json.loads(records[-1].metadata["plan"]) if records else None
    except Exception:  # a damaged file: the plan is optional
        return None


def images(path: Path) -> dict[int, np.ndarray]:
    """The file's rgb8 images by step (an image and its frame share the step's log time);
    empty when the file has no camera channel or is gone."""
    if not path or not Path(path).is_file():
        return {}
    from mcap.reader import make_reader

    steps, by_time = {}, {}
    with open(path, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        if summary is None or not any(c.topic == RGB_TOPIC for c in summary.channels.values()):
            return {}
        for _, channel, message in reader.iter_messages(topics=[FRAME_TOPIC, RGB_TOPIC]):
            if channel.topic == FRAME_TOPIC:
                steps[message.log_time] = int(fields(message.data).get(2, 0))
            else:
                by_time[message.log_time] = message.data
    out = {}
    for t, data in by_time.items():
        if t not in steps:
            continue
        f = fields(data)
        width, height, encoding = int(f.get(2, 0)), int(f.get(3, 0)), f.get(4, b"").decode()
        pixels = f.get(6, b"")
        if encoding != "rgb8" or len(pixels) != width * height * 3:
            raise ValueError(f"{path}: image at step {steps[t]} is {encoding} {width}x{height}, {len(pixels)} bytes")
        out[steps[t]] = np.frombuffer(pixels, np.uint8).reshape(height, width, 3)
    return out
