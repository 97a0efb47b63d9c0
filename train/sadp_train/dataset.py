"""The training set of DESIGN.md §4.5 (dataset.safetensors + manifest.json) as SADP samples.

A sample at frame t of an episode: observations at t-1, t (N_obs = 2, the first frame repeated at
the episode start), the action chunk t … t+3 (H = 4, the last frame repeated at the episode end),
the continuation label of frame t, the task and subgoal embeddings and the subgoal ordinal of
frame t. Points, proprio and actions are min–max normalised to [-1, 1] (normaliser.py).
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch

from sadp_train.errors import DatasetError
from sadp_train.normalizer import MinMax

# name -> (numpy dtype, rank); the leading dimension is N frames (T texts for text_emb).
TENSORS = {
    "points": (np.float32, 3),
    "proprio": (np.float32, 2),
    "action": (np.float32, 2),
    "continuation": (np.uint8, 1),
    "episode": (np.int64, 1),
    "frame": (np.int64, 1),
    "task_id": (np.int64, 1),
    "subgoal_id": (np.int64, 1),
    "subgoal_pos": (np.int64, 1),
    "text_emb": (np.float32, 2),
}


@dataclass
class TextEncoderInfo:
    id: str
    dim: int


def _text_encoder(manifest: dict, dim: int) -> TextEncoderInfo:
    te = manifest.get("text_encoder")
    if isinstance(te, dict):
        return TextEncoderInfo(str(te.get("id", "unknown")), int(te.get("dim", dim)))
    if isinstance(te, str):
        return TextEncoderInfo(te, int(manifest.get("text_encoder_dim", dim)))
    if "text_encoder_id" in manifest:
        return TextEncoderInfo(str(manifest["text_encoder_id"]), int(manifest.get("text_encoder_dim", dim)))
    return TextEncoderInfo("unknown", dim)


class TrainingSet:
    """A validated, normalised training set held in memory as tensors."""

    def __init__(self, folder: Path, n_obs: int = 2, horizon: int = 4) -> None:
        folder = Path(folder)
        self.folder = folder
        tensors_path, manifest_path = folder / "dataset.safetensors", folder / "manifest.json"
        for path in (tensors_path, manifest_path):
            if not path.is_file():
                raise DatasetError(f"{path} not found (a training set is dataset.safetensors + manifest.json)")
        raw = manifest_path.read_bytes()
        self.manifest_sha256 = hashlib.sha256(raw).hexdigest()
        try:
            self.manifest = json.loads(raw)
        except json.JSONDecodeError as exc:
            raise DatasetError(f"{manifest_path}: not valid JSON ({exc})") from exc
        try:
            from safetensors.numpy import load_file

            t = load_file(str(tensors_path))
        except Exception as exc:  # safetensors raises several types
            raise DatasetError(f"{tensors_path}: cannot read safetensors ({exc})") from exc
        self._validate(t, tensors_path)
        self.n_obs, self.horizon = n_obs, horizon
        self.texts = list(self.manifest["texts"])
        self.text_encoder = _text_encoder(self.manifest, t["text_emb"].shape[1])
        if self.text_encoder.dim != t["text_emb"].shape[1]:
            raise DatasetError(
                f"{manifest_path}: text encoder dim {self.text_encoder.dim} but text_emb has "
                f"{t['text_emb'].shape[1]} columns"
            )
        self._index(t)
        self.raw = t
        self.normaliser = {
            "action": MinMax.fit(t["action"]),
            "proprio": MinMax.fit(t["proprio"]),
            "points": MinMax.fit(t["points"].reshape(-1, 3)),
        }
        self.points = torch.from_numpy(self.normaliser["points"].normalise(t["points"]))
        self.proprio = torch.from_numpy(self.normaliser["proprio"].normalise(t["proprio"]))
        self.action = torch.from_numpy(self.normaliser["action"].normalise(t["action"]))
        self.continuation = torch.from_numpy(t["continuation"].astype(np.float32))
        self.text_emb = torch.from_numpy(t["text_emb"])
        self.task_id = torch.from_numpy(t["task_id"])
        self.subgoal_id = torch.from_numpy(t["subgoal_id"])
        self.subgoal_pos = torch.from_numpy(t["subgoal_pos"])

    # ---- validation -------------------------------------------------------------------------
    def _validate(self, t: dict, path: Path) -> None:
        for name, (dtype, rank) in TENSORS.items():
            if name not in t:
                raise DatasetError(f"{path}: tensor `{name}` is missing (have: {', '.join(sorted(t))})")
            arr = t[name]
            if arr.dtype != dtype:
                raise DatasetError(f"{path}: tensor `{name}` has dtype {arr.dtype}, expected {np.dtype(dtype)}")
            if arr.ndim != rank:
                raise DatasetError(f"{path}: tensor `{name}` has shape {list(arr.shape)}, expected rank {rank}")
        n = t["points"].shape[0]
        if n == 0:
            raise DatasetError(f"{path}: the training set is empty (0 frames)")
        if t["points"].shape[2] != 3:
            raise DatasetError(f"{path}: tensor `points` has shape {list(t['points'].shape)}, expected [N,P,3]")
        for name in TENSORS:
            if name != "text_emb" and t[name].shape[0] != n:
                raise DatasetError(f"{path}: tensor `{name}` has {t[name].shape[0]} rows, `points` has {n}")
        for name in ("points", "proprio", "action", "text_emb"):
            if not np.isfinite(t[name]).all():
                raise DatasetError(f"{path}: tensor `{name}` contains NaN or infinite values")
        texts = self.manifest.get("texts")
        if not isinstance(texts, list) or not all(isinstance(s, str) for s in texts):
            raise DatasetError(f"{path.parent / 'manifest.json'}: `texts` must be a list of strings")
        n_text = t["text_emb"].shape[0]
        if len(texts) != n_text:
            raise DatasetError(f"manifest.json lists {len(texts)} texts but text_emb has {n_text} rows")
        for name in ("task_id", "subgoal_id"):
            bad = (t[name] < 0) | (t[name] >= n_text)
            if bad.any():
                row = int(np.argmax(bad))
                raise DatasetError(f"{path}: `{name}`[{row}] = {int(t[name][row])} is outside texts 0..{n_text - 1}")
        if (t["subgoal_pos"] < 0).any():
            raise DatasetError(f"{path}: `subgoal_pos` has a negative value")
        if not np.isin(t["continuation"], (0, 1)).all():
            raise DatasetError(f"{path}: `continuation` must hold only 0 and 1")

    def _index(self, t: dict) -> None:
        """Per frame: the rows of its observation window and of its action chunk."""
        episode, frame = t["episode"], t["frame"]
        n = episode.shape[0]
        self.obs_rows = np.zeros((n, self.n_obs), dtype=np.int64)
        self.act_rows = np.zeros((n, self.horizon), dtype=np.int64)
        self.episodes: list[tuple[int, int, int]] = []  # (episode, first row, last row)
        names = self.manifest.get("episodes") or []
        for ep in np.unique(episode):
            rows = np.nonzero(episode == ep)[0]
            rows = rows[np.argsort(frame[rows], kind="stable")]
            label = names[int(ep)].get("file", f"episode {ep}") if int(ep) < len(names) and isinstance(names[int(ep)], dict) else f"episode {ep}"
            steps = frame[rows]
            if np.any(np.diff(steps) != 1):
                raise DatasetError(f"{label}: frames are not consecutive (steps {steps[:8].tolist()}…)")
            if not (t["continuation"][rows] == 0).any():
                raise DatasetError(
                    f"{label}: its continuation labels have no 0 (every segment must end with a 0 "
                    "on its last frame; the labels are 1…10 1…10 …)"
                )
            if t["continuation"][rows[-1]] != 0:
                raise DatasetError(f"{label}: the last frame's continuation label is 1, expected 0 (end of the last segment)")
            first, last = 0, len(rows) - 1
            for k, row in enumerate(rows):
                self.obs_rows[row] = [rows[max(first, k - self.n_obs + 1 + j)] for j in range(self.n_obs)]
                self.act_rows[row] = [rows[min(last, k + j)] for j in range(self.horizon)]
            self.episodes.append((int(ep), int(rows[0]), int(rows[-1])))
        self.obs_rows_t = torch.from_numpy(self.obs_rows)
        self.act_rows_t = torch.from_numpy(self.act_rows)

    # ---- samples ------------------------------------------------------------------------------
    def __len__(self) -> int:
        return self.obs_rows.shape[0]

    @property
    def dims(self) -> dict:
        return {
            "points": int(self.points.shape[1]),
            "proprio": int(self.proprio.shape[1]),
            "action": int(self.action.shape[1]),
            "text": int(self.text_emb.shape[1]),
            "max_subgoal_pos": int(self.subgoal_pos.max()),
        }

    def batch(self, rows: torch.Tensor) -> dict:
        """Normalised tensors for the samples centred on `rows` (frame rows)."""
        obs = self.obs_rows_t[rows]
        return {
            "points": self.points[obs],  # [B,N_obs,P,3]
            "proprio": self.proprio[obs],  # [B,N_obs,20]
            "action": self.action[self.act_rows_t[rows]],  # [B,H,A]
            "continuation": self.continuation[rows],
            "task_emb": self.text_emb[self.task_id[rows]],
            "subgoal_emb": self.text_emb[self.subgoal_id[rows]],
            "subgoal_pos": self.subgoal_pos[rows],
        }

    def raw_batch(self, rows: np.ndarray) -> dict:
        """Un-normalised inputs (as the runtime sees them) for the samples at `rows`."""
        obs = self.obs_rows[rows]
        t = self.raw
        return {
            "points": t["points"][obs],
            "proprio": t["proprio"][obs],
            "task_emb": t["text_emb"][t["task_id"][rows]],
            "subgoal_emb": t["text_emb"][t["subgoal_id"][rows]],
            "subgoal_pos": t["subgoal_pos"][rows],
            "action": t["action"][self.act_rows[rows]],
        }
