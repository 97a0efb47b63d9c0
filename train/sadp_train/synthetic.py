"""A synthetic but structured training set in the §4.5 layout (tests, benchmarks).

Each episode: a target object at a random position (its points a blob around it), a plan of 3–4
subgoals (approach, grasp, lift, place), the TCP moving in straight segments to each subgoal's
waypoint, the gripper closing at the grasp, continuation labels 1…10 per segment. Actions are the
next TCP pose + gripper, so they are predictable from the observations and the active subgoal.
Text embeddings are fixed random unit vectors (one per distinct text).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

TASKS = {
    "put the block on the plate": ["approach the block", "grasp the block", "lift the block", "place the block on the plate"],
    "push the block to the target": ["approach the block", "push the block to the target", "retreat from the block"],
    "open the drawer": ["approach the drawer handle", "grasp the drawer handle", "pull the drawer open"],
}


def _segment(start: np.ndarray, end: np.ndarray, n: int) -> np.ndarray:
    s = np.linspace(0.0, 1.0, n + 1)[1:, None]
    return start[None] + s * (end - start)[None]


def write_synthetic(
    folder: Path,
    episodes: int = 12,
    points: int = 512,
    text_dim: int = 384,
    seed: int = 0,
    tasks: int | None = None,
    segment_len: tuple[int, int] = (6, 10),
    corrected: int | None = None,
) -> Path:
    """Write dataset.safetensors + manifest.json to `folder`; returns the folder. `corrected`: write
    the `source` tensor, the first `corrected` episodes as corrections (policy frames, then the
    operator's from the middle on), the others scripted; None: no `source` tensor (older sets)."""
    from safetensors.numpy import save_file

    rng = np.random.default_rng(seed)
    task_names = list(TASKS)[: tasks or len(TASKS)]
    texts: list[str] = []

    def text_id(s: str) -> int:
        if s not in texts:
            texts.append(s)
        return texts.index(s)

    cols: dict[str, list] = {k: [] for k in ("points", "proprio", "action", "continuation", "episode", "frame", "task_id", "subgoal_id", "subgoal_pos")}
    manifest_eps = []
    sources: list[list[int]] = []
    row = 0
    for e in range(episodes):
        task = task_names[e % len(task_names)]
        subgoals = TASKS[task]
        obj = rng.uniform([-0.3, 0.3, 0.0], [0.3, 0.6, 0.1]).astype(np.float32)
        tcp = np.array([0.0, 0.2, 0.4], dtype=np.float32) + rng.normal(0, 0.02, 3).astype(np.float32)
        gripper = 1.0
        tid = text_id(task)
        traj, grip, labels, sg_ids, sg_pos = [], [], [], [], []
        for k, sg in enumerate(subgoals):
            offset = np.array([0, 0, 0.12 - 0.1 * (k % 2) + 0.05 * k], dtype=np.float32)
            way = obj + offset + rng.normal(0, 0.005, 3).astype(np.float32)
            n = int(rng.integers(segment_len[0], segment_len[1] + 1))
            seg = _segment(tcp, way, n)
            if "grasp" in sg:
                gripper = 0.0
            if "place" in sg or "retreat" in sg:
                gripper = 1.0
            traj.append(seg)
            grip += [gripper] * n
            labels += [1] * (n - 1) + [0]
            sg_ids += [text_id(sg)] * n
            sg_pos += [k] * n
            tcp = way
        traj = np.concatenate(traj).astype(np.float32)
        length = traj.shape[0]
        start = np.concatenate([[traj[0]], traj[:-1]])
        quat = np.tile(np.array([0.0, 1.0, 0.0, 0.0], dtype=np.float32), (length, 1))
        blob = obj[None] + rng.normal(0, 0.03, (points, 3)).astype(np.float32)
        for t in range(length):
            jitter = rng.normal(0, 0.002, (points, 3)).astype(np.float32)
            cols["points"].append(blob + jitter)
            joints = np.concatenate([start[t], start[t] * 0.5]).astype(np.float32)
            vel = (traj[t] - start[t]).repeat(2).astype(np.float32)
            cols["proprio"].append(np.concatenate([joints, vel, start[t], quat[t], [grip[max(0, t - 1)]]]).astype(np.float32))
            cols["action"].append(np.concatenate([traj[t], quat[t], [grip[t]]]).astype(np.float32))
        cols["continuation"] += labels
        half = length // 2
        sources.append([0] * half + [1] * (length - half) if corrected and e < corrected else [2] * length)
        cols["episode"] += [e] * length
        cols["frame"] += list(range(length))
        cols["task_id"] += [tid] * length
        cols["subgoal_id"] += sg_ids
        cols["subgoal_pos"] += sg_pos
        manifest_eps.append({"index": e, "store_id": e + 1, "file": f"episodes/synthetic-{e:04d}.mcap", "label_revision": 1, "task": task, "seed": e, "first_row": row, "last_row": row + length - 1})
        row += length
    emb = rng.normal(0, 1, (len(texts), text_dim)).astype(np.float32)
    emb /= np.linalg.norm(emb, axis=1, keepdims=True)
    tensors = {
        "points": np.stack(cols["points"]).astype(np.float32),
        "proprio": np.stack(cols["proprio"]).astype(np.float32),
        "action": np.stack(cols["action"]).astype(np.float32),
        "continuation": np.asarray(cols["continuation"], dtype=np.uint8),
        "text_emb": emb,
    }
    for k in ("episode", "frame", "task_id", "subgoal_id", "subgoal_pos"):
        tensors[k] = np.asarray(cols[k], dtype=np.int64)
    if corrected is not None:
        tensors["source"] = np.asarray([v for ep in sources for v in ep], dtype=np.uint8)
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    save_file(tensors, str(folder / "dataset.safetensors"))
    manifest = {
        "format_version": 1,
        "texts": texts,
        "episodes": manifest_eps,
        "text_encoder": {"id": "synthetic-random", "dim": text_dim},
        "exported_at": "2026-12-13T00:00:00Z",
        "frames": int(tensors["points"].shape[0]),
    }
    (folder / "manifest.json").write_text(json.dumps(manifest, indent=1))
    return folder
