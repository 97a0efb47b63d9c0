"""The training set of DESIGN.md §4.5 (dataset.safetensors + manifest.json) as SADP samples.

A sample at frame t of an episode: observations at t-1, t (N_obs = 2, the first frame repeated at
the episode start), the action chunk t … t+3 (H = 4, the last frame repeated at the episode end),
the continuation label of frame t, the task and subgoal embeddings and the subgoal ordinal of
frame t. Points, proprio and actions are min–max normalised to [-1, 1] (normaliser.py).

Loading migrates every set (old stores included, `migrate`): canonical quaternions, refused sign
flips, identical frames collapsed; then the action chunks are encoded (actions.py) and episodes
may be held out for the open-loop gate (gate.py).
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch

from sadp_train.actions import TCP, action_space_json, check_kind, encode_chunks, first_step
from sadp_train.corrections import DEFAULT_CORRECTION_WEIGHT, DEFAULT_PRE_INTERVENTION, correction_weights
from sadp_train.errors import DatasetError
from sadp_train.normalizer import ACTION_FLAT_HALF_WIDTH, MinMax
from sadp_train.rotation import canonical_quaternion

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
# Optional tensors (absent in sets exported before they existed): name -> (dtype, rank).
OPTIONAL_TENSORS = {"source": (np.uint8, 1)}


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


# Identical consecutive frames (the collapse rule): every proprio and action value within
# IDENTICAL_ATOL of the previous frame's, every stored point within IDENTICAL_POINTS_ATOL metres.
# Both are far below anything the robot does in a step (a demonstration moves 1.5-2.4 cm per step,
# the recorder's f32 rounding is ~1e-7 at 1 m) and above float noise of a repeated computation.
IDENTICAL_ATOL = 1e-6
IDENTICAL_POINTS_ATOL = 1e-5
PROPRIO_QUAT = slice(15, 19)
ACTION_QUAT = slice(3, 7)
GATE_DEFAULT_SHARE = 0.1


def _episode_label(manifest: dict, ep: int) -> str:
    names = manifest.get("episodes") or []
    if 0 <= ep < len(names) and isinstance(names[ep], dict) and names[ep].get("file"):
        return str(names[ep]["file"])
    return f"episode {ep}"


def observed_objects(manifest: dict) -> dict[str, list[str]] | None:
    """Task -> the plan objects whose points its episodes recorded (the bundle's `observes`);
    None for manifests exported before the episodes named them. Refuses a task whose episodes
    observed different objects: one bundle cannot have learned both."""
    out: dict[str, list[str]] = {}
    for i, ep in enumerate(manifest.get("episodes") or []):
        objects = ep.get("objects") if isinstance(ep, dict) else None
        if not objects:
            return None
        task = str(ep.get("task", ""))
        if out.setdefault(task, list(objects)) != list(objects):
            raise DatasetError(f"{_episode_label(manifest, i)}: task {task} observes {', '.join(objects)}, "
                               f"an earlier episode {', '.join(out[task])}: export them as separate training sets")
    return out or None


def demonstration_scenes(manifest: dict, episodes: list[int] | None = None) -> dict[str, list[list[int]]] | None:
    """Task -> the scene seeds of the manifest's episodes (only those at the indices `episodes`
    when given: the ones trained on), as sorted inclusive ranges `[[first, last], ...]`: the scenes
    the bundle has learned from, which `sadp-tui eval` and `metrics --predict` warn of. None for
    manifests exported before the episodes named their seed (any episode without one)."""
    seeds: dict[str, set[int]] = {}
    every = manifest.get("episodes") or []
    for i, ep in enumerate(every):
        if episodes is not None and i not in episodes:
            continue
        seed = ep.get("seed") if isinstance(ep, dict) else None
        if not isinstance(seed, int) or isinstance(seed, bool) or seed < 0:
            return None
        seeds.setdefault(str(ep.get("task", "")), set()).add(seed)
    out: dict[str, list[list[int]]] = {}
    for task, s in sorted(seeds.items()):
        ranges: list[list[int]] = []
        for v in sorted(s):
            if ranges and v == ranges[-1][1] + 1:
                ranges[-1][1] = v
            else:
                ranges.append([v, v])
        out[task] = ranges
    return out or None


def episode_rows(t: dict, manifest: dict) -> list[np.ndarray]:
    """Rows of each episode in frame order; refuses gaps and label sequences without a final 0."""
    episode, frame = t["episode"], t["frame"]
    out = []
    for ep in np.unique(episode):
        rows = np.nonzero(episode == ep)[0]
        rows = rows[np.argsort(frame[rows], kind="stable")]
        label = _episode_label(manifest, int(ep))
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
        out.append(rows)
    return out


def migrate(t: dict, manifest: dict) -> tuple[dict, dict]:
    """Make an exported set learnable (old stores included); returns (tensors, data_report).

    a. Canonical quaternion hemisphere (rotation.canonical_quaternion) for the TCP quaternion in
       proprio (cols 15..18) and the commanded quaternion in actions (cols 3..6).
    b. A sign flip between consecutive frames that survives (dot < 0) is refused: DatasetError
       naming the episode and the frame.
    c. Runs of consecutive identical frames (IDENTICAL_ATOL / IDENTICAL_POINTS_ATOL) collapse to
       the run's first frame, whose continuation label is 0 if any frame of the run had 0 (a model
       cannot tell n identical frames apart, so a 0 on the last of them is unlearnable); frames
       are renumbered 0, 1, … per episode. Rows come out episode by episode in frame order.
    """
    proprio = t["proprio"].astype(np.float64)
    action = t["action"].astype(np.float64)
    pq, aq = proprio[:, PROPRIO_QUAT].copy(), action[:, ACTION_QUAT].copy()
    cpq, caq = canonical_quaternion(pq), canonical_quaternion(aq)
    changed = int((np.sign(cpq) != np.sign(pq)).any(axis=1).sum() + (np.sign(caq) != np.sign(aq)).any(axis=1).sum())
    proprio[:, PROPRIO_QUAT], action[:, ACTION_QUAT] = cpq, caq
    proprio32, action32 = proprio.astype(np.float32), action.astype(np.float32)
    flips_fixed = 0
    keep: list[int] = []
    labels: list[int] = []
    frames: list[int] = []
    orig_frames: list[int] = []
    dropped = boundaries_in_runs = segments_lost = runs = 0
    for rows in episode_rows(t, manifest):
        label = _episode_label(manifest, int(t["episode"][rows[0]]))
        for name, raw_q, canon in (("proprio TCP", pq, cpq), ("action", aq, caq)):
            d_raw = (raw_q[rows[1:]] * raw_q[rows[:-1]]).sum(axis=1)
            d = (canon[rows[1:]] * canon[rows[:-1]]).sum(axis=1)
            flips_fixed += int(((d_raw < 0) & (d >= 0)).sum())
            bad = np.nonzero(d < 0)[0]
            if len(bad):
                k = int(bad[0])
                f0, f1 = int(t["frame"][rows[k]]), int(t["frame"][rows[k + 1]])
                raise DatasetError(
                    f"{label}: the {name} quaternion changes sign between frames {f0} and {f1} even in the canonical "
                    f"hemisphere (dot {d[k]:.3f} < 0; {int(len(bad))} such frame pairs in this episode): the orientation "
                    "jumps by more than 180 degrees, re-record or fix the episode"
                )
        p, a, pts = proprio32[rows], action32[rows], t["points"][rows]
        same = (
            (np.abs(np.diff(p, axis=0)) <= IDENTICAL_ATOL).all(axis=1)
            & (np.abs(np.diff(a, axis=0)) <= IDENTICAL_ATOL).all(axis=1)
            & (np.abs(np.diff(pts, axis=0)) <= IDENTICAL_POINTS_ATOL).reshape(len(rows) - 1, -1).all(axis=1)
            # Never across a subgoal boundary: the first frame of the next segment repeats the
            # boundary frame's observation, but its subgoal input differs and it teaches p_t to
            # return to 1 right after a switch.
            & (np.diff(t["subgoal_pos"][rows]) == 0)
        )
        cont = t["continuation"][rows]
        start = np.concatenate([[True], ~same])  # frame k starts a run
        run_id = np.cumsum(start) - 1
        n_runs = int(run_id[-1]) + 1
        run_label = np.ones(n_runs, dtype=np.int64)
        np.minimum.at(run_label, run_id, cont.astype(np.int64))
        run_len = np.bincount(run_id, minlength=n_runs)
        zeros_in_run = np.bincount(run_id, weights=(cont == 0), minlength=n_runs).astype(np.int64)
        long = run_len > 1
        runs += int(long.sum())
        boundaries_in_runs += int(zeros_in_run[long].sum())
        segments_lost += int(np.maximum(0, zeros_in_run - 1).sum())
        dropped += len(rows) - n_runs
        first = rows[start]
        keep += first.tolist()
        labels += run_label.tolist()
        frames += list(range(n_runs))
        orig_frames += t["frame"][first].tolist()
    idx = np.asarray(keep, dtype=np.int64)
    out = {k: v[idx] for k, v in t.items() if k != "text_emb"}
    out["text_emb"] = t["text_emb"]
    out["proprio"], out["action"] = proprio32[idx], action32[idx]
    out["continuation"] = np.asarray(labels, dtype=np.uint8)
    out["frame"] = np.asarray(frames, dtype=np.int64)
    out["source_frame"] = np.asarray(orig_frames, dtype=np.int64)
    out["source_row"] = idx
    report = {
        "frames_in": int(len(t["episode"])),
        "frames": int(len(idx)),
        "frames_dropped": int(dropped),
        "identical_runs": int(runs),
        "boundaries_in_identical_runs": int(boundaries_in_runs),
        "segments_lost": int(segments_lost),
        "quaternions_sign_changed": changed,
        "quaternion_flips_removed": int(flips_fixed),
        "identical_atol": IDENTICAL_ATOL,
        "identical_points_atol_m": IDENTICAL_POINTS_ATOL,
        "rule": "runs of identical consecutive frames within a segment collapse to their first frame (label 0 if any frame of the run had 0); "
                "quaternions in the tool-down hemisphere (qx > 0)",
    }
    return out, report


def _validate(t: dict, manifest: dict, path: Path) -> None:
    """Every tensor of TENSORS with its dtype, rank and row count; finite values; text indices and labels in range."""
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
    if t["proprio"].shape[1] != 20 or t["action"].shape[1] != 8:
        raise DatasetError(f"{path}: proprio has {t['proprio'].shape[1]} and action {t['action'].shape[1]} columns, expected 20 and 8")
    for name, (dtype, rank) in OPTIONAL_TENSORS.items():
        if name in t and (t[name].dtype != dtype or t[name].ndim != rank):
            raise DatasetError(f"{path}: tensor `{name}` has dtype {t[name].dtype} and rank {t[name].ndim}, expected {np.dtype(dtype)} rank {rank}")
    for name in [*TENSORS, *(k for k in OPTIONAL_TENSORS if k in t)]:
        if name != "text_emb" and t[name].shape[0] != n:
            raise DatasetError(f"{path}: tensor `{name}` has {t[name].shape[0]} rows, `points` has {n}")
    if "source" in t and not np.isin(t["source"], (0, 1, 2)).all():
        raise DatasetError(f"{path}: `source` must hold only 0 (policy), 1 (teleop) and 2 (script)")
    for name in ("points", "proprio", "action", "text_emb"):
        if not np.isfinite(t[name]).all():
            raise DatasetError(f"{path}: tensor `{name}` contains NaN or infinite values")
    texts = manifest.get("texts")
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


@dataclass
class StoredSet:
    """A training set as stored: its tensors (TENSORS, validated, not yet migrated) and manifest."""

    folder: Path
    tensors: dict
    manifest: dict
    manifest_sha256: str
    texts: list[str]
    text_encoder: TextEncoderInfo


def read_training_set(folder: Path) -> StoredSet:
    """Read and validate `folder`'s dataset.safetensors + manifest.json (the one reader of the
    format: TrainingSet, the zarr export); a missing or malformed file, tensor or field is a
    DatasetError naming it."""
    folder = Path(folder)
    tensors_path, manifest_path = folder / "dataset.safetensors", folder / "manifest.json"
    for path in (tensors_path, manifest_path):
        if not path.is_file():
            raise DatasetError(f"{path} not found (a training set is dataset.safetensors + manifest.json)")
    raw = manifest_path.read_bytes()
    try:
        manifest = json.loads(raw)
    except json.JSONDecodeError as exc:
        raise DatasetError(f"{manifest_path}: not valid JSON ({exc})") from exc
    if not isinstance(manifest, dict):
        raise DatasetError(f"{manifest_path}: expected a JSON object, found {type(manifest).__name__}")
    try:
        from safetensors.numpy import load_file

        t = load_file(str(tensors_path))
    except Exception as exc:  # safetensors raises several types
        raise DatasetError(f"{tensors_path}: cannot read safetensors ({exc})") from exc
    _validate(t, manifest, tensors_path)
    text_encoder = _text_encoder(manifest, t["text_emb"].shape[1])
    if text_encoder.dim != t["text_emb"].shape[1]:
        raise DatasetError(
            f"{manifest_path}: text encoder dim {text_encoder.dim} but text_emb has "
            f"{t['text_emb'].shape[1]} columns"
        )
    return StoredSet(folder, t, manifest, hashlib.sha256(raw).hexdigest(), list(manifest["texts"]), text_encoder)


def default_holdout(n_episodes: int) -> int:
    """max(1, 10 % of the episodes), but never every episode."""
    if n_episodes < 2:
        return 0
    return min(n_episodes - 1, max(1, int(round(GATE_DEFAULT_SHARE * n_episodes))))


def holdout_episodes(episode_ids: list[int], k: int) -> list[int]:
    """K episodes spread evenly over the set's episode order (deterministic, seed-independent)."""
    n = len(episode_ids)
    return sorted({episode_ids[min(n - 1, int((i + 0.5) * n / k))] for i in range(k)}) if k else []


class TrainingSet:
    """A validated, migrated, normalised training set held in memory as tensors.

    actions: "relative" (7-dim chained increments) or "absolute" (8-dim poses) — actions.py.
    points: use the first N stored points of each frame (the stored clouds are FPS from index 0,
    so the prefix is FPS-N); None keeps all (at most `points_cap` when that is given).
    holdout: episodes kept out of training for the open-loop gate (None: `default_holdout`).
    fit_from: another TrainingSet whose normalisers and action-space limits this one uses (a
    validation set); then no episode is held out.
    """

    def __init__(
        self,
        folder: Path,
        n_obs: int = 2,
        horizon: int = 4,
        actions: str = "relative",
        points: int | None = None,
        points_cap: int | None = None,
        holdout: int | None = 0,
        fit_from: "TrainingSet | None" = None,
        correction_weight: float = DEFAULT_CORRECTION_WEIGHT,
        pre_intervention: int = DEFAULT_PRE_INTERVENTION,
    ) -> None:
        folder = Path(folder)
        self.folder = folder
        stored = read_training_set(folder)
        t, self.manifest, self.manifest_sha256 = stored.tensors, stored.manifest, stored.manifest_sha256
        self.n_obs, self.horizon = n_obs, horizon
        self.actions = check_kind(actions)
        self.texts, self.text_encoder = stored.texts, stored.text_encoder
        t, self.data_report = migrate(t, self.manifest)
        try:
            weight, self.data_report["corrections"] = correction_weights(t, correction_weight, pre_intervention)
        except ValueError as exc:
            raise DatasetError(str(exc)) from exc
        self.correction_options = {"correction_weight": float(correction_weight), "pre_intervention": int(pre_intervention)}
        self.observes = observed_objects(self.manifest)
        stored = t["points"].shape[1]
        if points is None and points_cap is not None and stored > points_cap:
            points = points_cap
        if points is not None:
            if not 1 <= points <= stored:
                raise DatasetError(f"--points {points}: the training set stores {stored} points per frame (use 1..{stored})")
            t["points"] = np.ascontiguousarray(t["points"][:, :points])
        self.data_report["points"] = {"stored": int(stored), "used": int(t["points"].shape[1])}
        self._index(t)
        self.raw = t
        # Holdout episodes (the open-loop gate) and the rows the trainer samples.
        ids = [ep for ep, _, _ in self.episodes]
        if fit_from is not None:
            holdout = 0
        k = default_holdout(len(ids)) if holdout is None else int(holdout)
        if not 0 <= k < max(1, len(ids)) or (k and k >= len(ids)):
            raise DatasetError(f"--holdout {k}: the training set has {len(ids)} episodes (hold out 0..{max(0, len(ids) - 1)})")
        self.holdout = holdout_episodes(ids, k)
        held = np.isin(t["episode"], self.holdout)
        self.train_rows = np.nonzero(~held)[0]
        self.val_rows = np.nonzero(held)[0]
        self.data_report["holdout_episodes"] = [_episode_label(self.manifest, e) for e in self.holdout]
        trained = set(ids) - set(self.holdout)
        self.data_report["scenes"] = demonstration_scenes(self.manifest, sorted(trained))
        self.data_report["training_frames"] = int(len(self.train_rows))
        # Action chunks in the network's space (relative to the observed TCP of frame t, or absolute).
        self.observed_tcp = t["proprio"][:, TCP].astype(np.float64)
        self.absolute_chunks = t["action"][self.act_rows].astype(np.float64)  # [N,H,8]
        self.chunks_raw = encode_chunks(self.absolute_chunks, self.observed_tcp, self.actions).astype(np.float32)
        if fit_from is not None:
            if fit_from.actions != self.actions:
                raise DatasetError(f"{folder}: validation set with --actions {self.actions} but the training set uses {fit_from.actions}")
            self.normaliser, self.max_step_m, self.max_rotation_rad = fit_from.normaliser, fit_from.max_step_m, fit_from.max_rotation_rad
        else:
            fr = self.train_rows
            obs_frames = np.unique(self.obs_rows[fr])
            self.normaliser = {
                "action": MinMax.fit(self.chunks_raw[fr].reshape(-1, self.chunks_raw.shape[-1]), ACTION_FLAT_HALF_WIDTH),
                "proprio": MinMax.fit(t["proprio"][obs_frames]),
                "points": MinMax.fit(t["points"][obs_frames].reshape(-1, 3)),
            }
            step, angle = first_step(self.absolute_chunks[fr, 0], self.observed_tcp[fr])
            self.max_step_m, self.max_rotation_rad = float(step.max()), float(angle.max())
        self.action_space = action_space_json(self.actions, self.max_step_m, self.max_rotation_rad)
        self.points = torch.from_numpy(self.normaliser["points"].normalise(t["points"]))
        self.proprio = torch.from_numpy(self.normaliser["proprio"].normalise(t["proprio"]))
        self.action = torch.from_numpy(self.normaliser["action"].normalise(self.chunks_raw))  # [N,H,A]
        self.continuation = torch.from_numpy(t["continuation"].astype(np.float32))
        self.weight = torch.from_numpy(weight)
        self.text_emb = torch.from_numpy(t["text_emb"])
        self.task_id = torch.from_numpy(t["task_id"])
        self.subgoal_id = torch.from_numpy(t["subgoal_id"])
        self.subgoal_pos = torch.from_numpy(t["subgoal_pos"])

    def _index(self, t: dict) -> None:
        """Per frame: the rows of its observation window and of its action chunk (rows are
        episode by episode in frame order after `migrate`)."""
        episode = t["episode"]
        n = episode.shape[0]
        self.obs_rows = np.zeros((n, self.n_obs), dtype=np.int64)
        self.act_rows = np.zeros((n, self.horizon), dtype=np.int64)
        self.episodes: list[tuple[int, int, int]] = []  # (episode, first row, last row)
        bounds = np.nonzero(np.diff(episode))[0] + 1
        for rows in np.split(np.arange(n), bounds):
            first, last = int(rows[0]), int(rows[-1])
            k = np.arange(len(rows))
            self.obs_rows[rows] = np.stack([rows[np.maximum(0, k - self.n_obs + 1 + j)] for j in range(self.n_obs)], axis=1)
            self.act_rows[rows] = np.stack([rows[np.minimum(len(rows) - 1, k + j)] for j in range(self.horizon)], axis=1)
            self.episodes.append((int(episode[first]), first, last))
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
            "action": int(self.action.shape[-1]),
            "text": int(self.text_emb.shape[1]),
            "max_subgoal_pos": int(self.subgoal_pos.max()),
        }

    def options(self) -> dict:
        """What a checkpoint stores to rebuild this set (export, fit-head)."""
        return {"actions": self.actions, "points": int(self.points.shape[1]), "holdout": len(self.holdout), **self.correction_options}

    def batch(self, rows: torch.Tensor) -> dict:
        """Normalised tensors for the samples centred on `rows` (frame rows)."""
        obs = self.obs_rows_t[rows]
        return {
            "points": self.points[obs],  # [B,N_obs,P,3]
            "proprio": self.proprio[obs],  # [B,N_obs,20]
            "action": self.action[rows],  # [B,H,A]
            "continuation": self.continuation[rows],
            "weight": self.weight[rows],
            "task_emb": self.text_emb[self.task_id[rows]],
            "subgoal_emb": self.text_emb[self.subgoal_id[rows]],
            "subgoal_pos": self.subgoal_pos[rows],
        }

    def raw_batch(self, rows: np.ndarray) -> dict:
        """Un-normalised inputs (as the runtime sees them) for the samples at `rows`; `action` is
        the chunk in the network's space, `absolute` the demonstrated commands [B,H,8]."""
        obs = self.obs_rows[rows]
        t = self.raw
        return {
            "points": t["points"][obs],
            "proprio": t["proprio"][obs],
            "task_emb": t["text_emb"][t["task_id"][rows]],
            "subgoal_emb": t["text_emb"][t["subgoal_id"][rows]],
            "subgoal_pos": t["subgoal_pos"][rows],
            "action": self.chunks_raw[rows],
            "absolute": self.absolute_chunks[rows],
            "observed_tcp": self.observed_tcp[rows],
        }
