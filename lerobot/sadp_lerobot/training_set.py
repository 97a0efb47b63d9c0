"""A sadp training set (dataset.safetensors + manifest.json, docs/FORMATS.md "Training set") read
and checked for the LeRobot export: the tensors the export needs, their shapes, and every
manifest episode's rows and segments. (The trainer's reader, `sadp_train.dataset`, lives in the
main venv; this venv has no sadp_train.) Every problem is a SadpLerobotError naming the file and
the field."""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from sadp_lerobot.errors import SadpLerobotError

# name: (dtype, trailing shape; None = any)
NEEDED = {
    "points": (np.float32, None),
    "proprio": (np.float32, (20,)),
    "action": (np.float32, (8,)),
    "continuation": (np.uint8, ()),
    "episode": (np.int64, ()),
    "frame": (np.int64, ()),
    "subgoal_id": (np.int64, ()),
    "subgoal_pos": (np.int64, ()),
}


@dataclass
class TrainingSet:
    folder: Path
    tensors: dict
    manifest: dict

    @property
    def texts(self) -> list[str]:
        return list(self.manifest["texts"])

    @property
    def episodes(self) -> list[dict]:
        return list(self.manifest["episodes"])


def read(folder: Path) -> TrainingSet:
    folder = Path(folder)
    tensors_path, manifest_path = folder / "dataset.safetensors", folder / "manifest.json"
    for path in (tensors_path, manifest_path):
        if not path.is_file():
            raise SadpLerobotError(f"{path} not found (a training set is dataset.safetensors + manifest.json)")
    try:
        manifest = json.loads(manifest_path.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise SadpLerobotError(f"{manifest_path}: not valid JSON ({exc})") from exc
    if not isinstance(manifest, dict) or manifest.get("format") != "sadp-training-set":
        raise SadpLerobotError(f"{manifest_path}: not a sadp training set (format is not sadp-training-set)")
    for key in ("texts", "episodes"):
        if not isinstance(manifest.get(key), list):
            raise SadpLerobotError(f"{manifest_path}: `{key}` is missing or not a list")
    try:
        from safetensors.numpy import load_file

        t = load_file(str(tensors_path))
    except Exception as exc:  # safetensors raises several types
        raise SadpLerobotError(f"{tensors_path}: cannot read safetensors ({exc})") from exc
    n = None
    for name, (dtype, trailing) in NEEDED.items():
        if name not in t:
            raise SadpLerobotError(f"{tensors_path}: no tensor `{name}`")
        a = t[name]
        if a.dtype != dtype:
            raise SadpLerobotError(f"{tensors_path}: `{name}` is {a.dtype}, expected {np.dtype(dtype)}")
        if trailing is not None and a.shape[1:] != trailing:
            raise SadpLerobotError(f"{tensors_path}: `{name}` has shape {list(a.shape)}, expected [N, {', '.join(map(str, trailing))}]")
        n = a.shape[0] if n is None else n
        if a.shape[0] != n:
            raise SadpLerobotError(f"{tensors_path}: `{name}` has {a.shape[0]} rows, `points` {n}")
    if t["points"].ndim != 3 or t["points"].shape[2] != 3:
        raise SadpLerobotError(f"{tensors_path}: `points` has shape {list(t['points'].shape)}, expected [N, P, 3]")
    texts = manifest["texts"]
    for ep in manifest["episodes"]:
        first, last = ep.get("first_row"), ep.get("last_row")
        if not (isinstance(first, int) and isinstance(last, int) and 0 <= first <= last < n):
            raise SadpLerobotError(f"{manifest_path}: episode {ep.get('index')}: rows {first}..{last} outside the {n} frames")
        if not isinstance(ep.get("instruction"), str) or not ep["instruction"]:
            raise SadpLerobotError(f"{manifest_path}: episode {ep.get('index')}: no instruction")
    bad = t["subgoal_id"][(t["subgoal_id"] < 0) | (t["subgoal_id"] >= len(texts))]
    if bad.size:
        raise SadpLerobotError(f"{tensors_path}: `subgoal_id` {int(bad[0])} is not a row of the manifest's {len(texts)} texts")
    return TrainingSet(folder, t, manifest)
