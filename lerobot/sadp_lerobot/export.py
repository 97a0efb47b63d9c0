"""`sadp-lerobot export SET --out DIR`: a sadp training set as a LeRobot v3.0 dataset, written by
LeRobot's own API (`LeRobotDataset.create`, `add_frame`, `save_episode`, `finalize`).

One LeRobot episode per training-set episode, its frames as exported (every frame, in order):
the task is the episode's instruction; `observation.state` (20), `action` (8),
`observation.points` (P, 3) and the extra columns `subgoal_index`, `subgoal` (the labelled
subgoal's text), `continuation` (0 on a segment's last frame) and `source` (0 policy, 1 teleop,
2 script). meta/sadp.json keeps what LeRobot has no place for (each episode's plan, scene, seed,
robot, points source, source file). `observation.images.rgb` (an image feature, PNG in the parquet
rows) holds the camera images when every exported frame's episode file has one of one size. DIR is written as DIR.partial and renamed when complete; an
existing DIR is refused."""

from __future__ import annotations

import datetime as _dt
import json
import shutil
import sys
from pathlib import Path

import numpy as np

from sadp_lerobot import episode_file
from sadp_lerobot import features as F
from sadp_lerobot.errors import SadpLerobotError
from sadp_lerobot.progress import Progress
from sadp_lerobot.training_set import TrainingSet, read


def _image_shape(ts: TrainingSet) -> tuple[tuple[int, int, int] | None, str | None]:
    """The (height, width, 3) of the episodes' camera images when every exported frame has one of
    that size, else None and why not (then no image feature is written)."""
    shapes, without = set(), []
    for ep in ts.episodes:
        by_step = episode_file.images(ep.get("file"))
        if not by_step:
            without.append(ep.get("index"))
            continue
        frames = ts.tensors["frame"][ep["first_row"] : ep["last_row"] + 1]
        missing = [int(f) for f in frames if int(f) not in by_step]
        if missing:
            return None, f"episode {ep.get('index')} has no image at step {missing[0]}"
        shapes |= {by_step[int(f)].shape for f in frames}
    if shapes and without:
        return None, f"episode {without[0]} has no camera images"
    if len(shapes) > 1:
        return None, f"the images differ in size ({sorted(shapes)})"
    return (shapes.pop() if shapes else None), None


def _episode_meta(ep: dict) -> dict:
    keep = ("task", "seed", "robot_kind", "points_source", "objects", "file", "label_revision")
    meta = {k: ep[k] for k in keep if k in ep}
    meta["instruction"] = ep["instruction"]
    meta["source_index"] = ep.get("index")
    meta["plan"] = episode_file.plan(ep.get("file"))
    return meta


def export(set_dir: Path, out: Path, repo_id: str | None = None, progress: str = "none") -> dict:
    set_dir, out = Path(set_dir), Path(out)
    if out.exists():
        raise SadpLerobotError(f"--out {out}: already exists (a LeRobot export is never overwritten)")
    if not out.parent.is_dir():
        raise SadpLerobotError(f"--out {out}: no folder {out.parent}")
    ts = read(set_dir)
    t = ts.tensors
    n_points = int(t["points"].shape[1])
    partial = out.with_name(out.name + ".partial")
    if partial.exists():
        shutil.rmtree(partial)
    image_shape, no_images = _image_shape(ts)
    if no_images:
        print(f"sadp-lerobot: note: no {F.IMAGE} feature: {no_images}", file=sys.stderr)
    kinds = sorted({ep.get("robot_kind", "unknown") for ep in ts.episodes})
    from ledataset.datasets.lerobot_dataset import LeRobotDataset

    ds = LeRobotDataset.create(
        repo_id=repo_id or f"sadp/{out.name}",
        fps=F.FPS,
        features=F.features(n_points, image_shape),
        root=partial,
        robot_type=kinds[0] if len(kinds) == 1 else "mixed",
        use_videos=False,
    )
    bar = Progress(progress, sum(ep["last_row"] - ep["first_row"] + 1 for ep in ts.episodes))
    texts = ts.texts
    try:
        for i, ep in enumerate(ts.episodes):
            first, last = ep["first_row"], ep["last_row"]
            source = t["source"] if "source" in t else np.full(len(t["episode"]), 2, np.uint8)
            by_step = episode_file.images(ep.get("file")) if image_shape else {}
            for r in range(first, last + 1):
                image = {F.IMAGE: by_step[int(t["frame"][r])]} if image_shape else {}
                ds.add_frame(
                    {
                        **image,
                        "task": ep["instruction"],
                        F.STATE: t["proprio"][r],
                        F.ACTION: t["action"][r],
                        F.POINTS: t["points"][r],
                        F.SUBGOAL_INDEX: np.array([t["subgoal_pos"][r]], np.int64),
                        F.SUBGOAL: texts[int(t["subgoal_id"][r])],
                        F.CONTINUATION: np.array([t["continuation"][r]], np.int64),
                        F.SOURCE: np.array([source[r]], np.int64),
                    }
                )
            ds.save_episode()
            bar.update(last - first + 1, f"episode {i + 1}/{len(ts.episodes)}")
        ds.finalize()
        sadp_meta = {
            "format": F.FORMAT,
            "format_version": F.FORMAT_VERSION,
            "created_at": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"),
            "source": {"training_set": str(set_dir.resolve()), "dataset_sha256": ts.manifest.get("dataset_sha256")},
            "episodes": [_episode_meta(ep) for ep in ts.episodes],
        }
        (partial / F.SADP_META).write_text(json.dumps(sadp_meta, indent=1))
        partial.rename(out)
    except BaseException:
        shutil.rmtree(partial, ignore_errors=True)
        raise
    finally:
        bar.close()
    return {
        "out": str(out),
        "episodes": len(ts.episodes),
        "frames": ds.meta.total_frames,
        "points": n_points,
        "image": list(image_shape) if image_shape else None,
    }
