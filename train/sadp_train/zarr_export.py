"""`sadp-train export-zarr`: a training set (dataset.safetensors + manifest.json) as a zarr store in
the layout of DP3's `ReplayBuffer` (3D-Diffusion-Policy, also diffusion_policy's), so their
baselines train on our demonstrations unchanged (docs/FORMATS.md, "DP3 zarr export").

    OUT/                       zarr format 2 (DP3 pins zarr 2.12: `zarr.open(path, 'r')`)
      .zattrs                  texts, instructions, subgoals per episode, column names, provenance
      data/point_cloud         (T, P, 3) float32   the frame's target points
      data/state               (T, 20)  float32   proprio (DP3's `agent_pos`)
      data/action              (T, 8)   float32   commanded TCP pose xyz + quaternion xyzw, gripper
      data/continuation        (T,)     uint8     0 on the last frame of a subgoal segment, else 1
      data/subgoal_index       (T,)     int64     ordinal of the frame's subgoal in its episode
      data/subgoal_id          (T,)     int64     row in the `texts` attribute of that subgoal
      data/task_id             (T,)     int64     row in `texts` of the episode's instruction
      data/frame               (T,)     int64     the frame's step in its episode file
      meta/episode_ends        (E,)     int64     cumulative end (exclusive) of each episode
      meta/text_emb            (K, D)   float32   row i embeds texts[i] (the set's text encoder)

Every `data/` array is frame-major with T = episode_ends[-1] rows (ReplayBuffer asserts it),
chunked by 100 frames and Blosc zstd level 3 compressed, as DP3's data-generation scripts write.
The set is read by `dataset.read_training_set` (the trainer's one reader of the format); `frames`
"trained" writes the frames `sadp-train fit` trains on (`dataset.migrate`), "exported" the frames
as exported. OUT is written as OUT.partial and renamed when complete; an existing OUT is refused.
"""

from __future__ import annotations

import datetime as _dt
import json
import shutil
import sys
import time
from pathlib import Path

import numpy as np

from sadp_train.dataset import episode_rows, migrate, read_training_set
from sadp_train.errors import SadpTrainError

FORMAT = "sadp-dp3-zarr"
FORMAT_VERSION = 1
FRAMES = ("trained", "exported")
PROGRESS = ("tqdm", "jsonl", "none")
# DP3's generation scripts (e.g. third_party/Metaworld/gen_demonstration_expert.py): chunks of
# 100 frames along time, whole along the other axes; zarr.Blosc(cname='zstd', clevel=3, shuffle=1).
CHUNK_FRAMES = 100
WRITE_BLOCK = 10 * CHUNK_FRAMES
STATE_COLUMNS = (
    [f"joint_position_{i}" for i in range(6)]
    + [f"joint_velocity_{i}" for i in range(6)]
    + ["tcp_x", "tcp_y", "tcp_z", "tcp_qx", "tcp_qy", "tcp_qz", "tcp_qw", "gripper_opening"]
)
ACTION_COLUMNS = ["x", "y", "z", "qx", "qy", "qz", "qw", "gripper"]


class ZarrExportError(SadpTrainError):
    """The zarr store cannot be written (output exists, zarr missing); the message names it."""


def _compressor():
    import numcodecs

    return numcodecs.Blosc(cname="zstd", clevel=3, shuffle=numcodecs.Blosc.SHUFFLE)


def _frames(stored, frames: str) -> tuple[dict, dict | None]:
    """The rows to write, episode by episode in frame order, and the migration's data_report."""
    t, manifest = stored.tensors, stored.manifest
    if frames == "trained":
        out, report = migrate(t, manifest)
        return {**out, "frame": out["source_frame"]}, report
    rows = np.concatenate(episode_rows(t, manifest))  # checks consecutive steps and final labels
    return {k: v[rows] for k, v in t.items() if k != "text_emb"} | {"text_emb": t["text_emb"]}, None


def _episodes(t: dict, texts: list[str], manifest: dict) -> tuple[np.ndarray, list[dict]]:
    """meta/episode_ends and the per-episode attributes (rows are zarr rows; `end` exclusive)."""
    episode = t["episode"]
    starts = np.concatenate([[0], np.nonzero(np.diff(episode))[0] + 1])
    ends = np.concatenate([starts[1:], [len(episode)]]).astype(np.int64)
    listed = manifest.get("episodes") if isinstance(manifest.get("episodes"), list) else []
    out = []
    for first, end in zip(starts.tolist(), ends.tolist()):
        src = int(episode[first])
        info = listed[src] if 0 <= src < len(listed) and isinstance(listed[src], dict) else {}
        pos = t["subgoal_pos"][first:end]
        seg_starts = [first + int(i) for i in np.concatenate([[0], np.nonzero(np.diff(pos))[0] + 1])]
        subgoals = []
        for k, s in enumerate(seg_starts):
            e = seg_starts[k + 1] if k + 1 < len(seg_starts) else end
            sid = int(t["subgoal_id"][s])
            subgoals.append({"index": int(t["subgoal_pos"][s]), "text": texts[sid], "text_id": sid, "start": s, "end": e})
        task_id = int(t["task_id"][first])
        ep = {"source_index": src, "start": first, "end": end, "instruction": texts[task_id], "task_text_id": task_id,
              "subgoals": subgoals}
        for key in ("file", "task", "seed", "robot_kind", "objects", "label_revision"):
            if key in info:
                ep[key] = info[key]
        out.append(ep)
    return ends, out


class _Progress:
    """A tqdm bar on stderr, JSON lines on stdout (for `sadp-tui export --zarr`), or nothing."""

    def __init__(self, mode: str, total: int) -> None:
        self.mode, self.total, self.done, self.bar = mode, total, 0, None
        if mode == "tqdm":
            from tqdm import tqdm

            self.bar = tqdm(total=total, unit="frame", desc="zarr", dynamic_ncols=True, file=sys.stderr)

    def update(self, n: int, message: str) -> None:
        self.done += n
        if self.bar is not None:
            self.bar.update(n)
        elif self.mode == "jsonl":
            print(json.dumps({"event": "step", "step": self.done, "total": self.total, "message": message}), flush=True)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


def _json_safe(value):
    """Manifest values as plain JSON (attributes are JSON)."""
    return json.loads(json.dumps(value, default=lambda v: v.item() if hasattr(v, "item") else str(v)))


def export_zarr(dataset: Path, out: Path, frames: str = "trained", progress: str = "tqdm") -> dict:
    """Write the training set `dataset` to the zarr store `out`; returns a summary
    (episodes, frames, bytes, seconds). Refuses an existing `out` and any input the trainer refuses."""
    if frames not in FRAMES:
        raise ZarrExportError(f"--frames {frames}: expected one of {', '.join(FRAMES)}")
    if progress not in PROGRESS:
        raise ZarrExportError(f"--progress {progress}: expected one of {', '.join(PROGRESS)}")
    dataset, out = Path(dataset), Path(out)
    if out.exists():
        raise ZarrExportError(f"{out} already exists (the zarr export never overwrites one; remove it or choose another --out)")
    if not out.parent.is_dir():
        raise ZarrExportError(f"{out.parent}: no such folder for --out {out}")
    try:
        import zarr
    except ImportError as exc:
        raise ZarrExportError(f"the zarr package is not installed ({exc}); run `make setup`") from exc
    started = time.monotonic()
    stored = read_training_set(dataset)
    t, report = _frames(stored, frames)
    texts = stored.texts
    episode_ends, episodes = _episodes(t, texts, stored.manifest)
    arrays = {
        "point_cloud": t["points"].astype(np.float32, copy=False),
        "state": t["proprio"].astype(np.float32, copy=False),
        "action": t["action"].astype(np.float32, copy=False),
        "continuation": t["continuation"].astype(np.uint8, copy=False),
        "subgoal_index": t["subgoal_pos"].astype(np.int64, copy=False),
        "subgoal_id": t["subgoal_id"].astype(np.int64, copy=False),
        "task_id": t["task_id"].astype(np.int64, copy=False),
        "frame": t["frame"].astype(np.int64, copy=False),
    }
    n = int(episode_ends[-1])
    manifest = stored.manifest
    attrs = {
        "format": FORMAT,
        "format_version": FORMAT_VERSION,
        "created_at": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"),
        "layout": "DP3 / diffusion_policy ReplayBuffer: data/<key> (T, ...) frame-major, meta/episode_ends (E,) int64",
        "frames": frames,
        "source": {"folder": str(dataset.resolve()), "manifest_sha256": stored.manifest_sha256,
                   "dataset_sha256": manifest.get("dataset_sha256"), "n_frames": int(stored.tensors["episode"].shape[0])},
        "data_report": report,
        "text_encoder": {"id": stored.text_encoder.id, "dim": stored.text_encoder.dim},
        "texts": texts,
        "instructions": [ep["instruction"] for ep in episodes],
        "columns": {"state": STATE_COLUMNS, "action": ACTION_COLUMNS},
        "episodes": episodes,
    }
    tmp = out.with_name(out.name + ".partial")
    if tmp.exists():  # an interrupted export's scratch folder (this function's own name for it)
        shutil.rmtree(tmp)
    bar = _Progress(progress, n)
    try:
        root = zarr.open_group(str(tmp), mode="w-", zarr_format=2)
        data, meta = root.create_group("data"), root.create_group("meta")
        compressor = _compressor()
        targets = {
            name: data.create_array(name, shape=a.shape, dtype=a.dtype, chunks=(CHUNK_FRAMES,) + a.shape[1:], compressors=compressor)
            for name, a in arrays.items()
        }
        for start in range(0, n, WRITE_BLOCK):
            stop = min(n, start + WRITE_BLOCK)
            for name, a in arrays.items():
                targets[name][start:stop] = a[start:stop]
            bar.update(stop - start, f"frames {stop}/{n}")
        ends = meta.create_array("episode_ends", shape=episode_ends.shape, dtype=np.int64, chunks=episode_ends.shape, compressors=compressor)
        ends[:] = episode_ends
        emb = t["text_emb"].astype(np.float32, copy=False)
        text_emb = meta.create_array("text_emb", shape=emb.shape, dtype=np.float32, chunks=emb.shape, compressors=compressor)
        text_emb[:] = emb
        root.attrs.update(_json_safe(attrs))
        tmp.rename(out)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    finally:
        bar.close()
    size = sum(p.stat().st_size for p in out.rglob("*") if p.is_file())
    return {"episodes": len(episodes), "frames": n, "points": int(arrays["point_cloud"].shape[1]), "bytes": size,
            "seconds": time.monotonic() - started, "frames_mode": frames}
