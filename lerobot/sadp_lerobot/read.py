"""`sadp-lerobot read DIR --out WORK`: a LeRobot v3.0 dataset, loaded with `LeRobotDataset`, as
the intermediate `sadp-tui import lerobot` turns into episode files:

    WORK/episodes.json              format, repo_id, fps, robot_type, warnings, and per episode:
                                    index, task (its instruction), n_frames, file, segments
                                    ([{text, first, last}] from the subgoal columns, or null),
                                    sadp (its meta/sadp.json entry, or null)
    WORK/episode-NNNNNN.safetensors proprio F32 [n, 20], action F32 [n, 8], t F64 [n] (the frame's
                                    timestamp), source U8 [n], points F32 [n, P, 3] when the
                                    dataset has observation.points, rgb U8 [n, H, W, 3] when it
                                    has the image feature observation.images.rgb

A feature sadp needs that is missing or has the wrong dtype or shape refuses the dataset with one
line naming it; features sadp has no place for are left out and named in `warnings`."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from sadp_lerobot import features as F
from sadp_lerobot.errors import SadpLerobotError

FORMAT = "sadp-lerobot-read"
# Columns every LeRobot v3.0 dataset has (LeRobot's DEFAULT_FEATURES).
LEROBOT_COLUMNS = {"timestamp", "frame_index", "episode_index", "index", "task_index"}
OURS = {F.STATE, F.ACTION, F.POINTS, F.SUBGOAL_INDEX, F.SUBGOAL, F.CONTINUATION, F.SOURCE}
FLOATS = {"float32", "float64", "float16"}
INTS = {"int64", "int32", "int16", "int8", "uint8", "uint16", "uint32", "bool"}


def _shape(ft: dict) -> tuple:
    return tuple(ft.get("shape") or ())


def _need(features: dict, name: str, shape: tuple, what: str, dtypes=FLOATS) -> None:
    ft = features.get(name)
    if ft is None:
        raise SadpLerobotError(f"feature `{name}` is missing: sadp needs {what}, shape {shape}")
    if ft.get("dtype") not in dtypes:
        raise SadpLerobotError(f"feature `{name}` is {ft.get('dtype')}: sadp needs a number type ({what})")
    if _shape(ft) != shape:
        raise SadpLerobotError(f"feature `{name}` has shape {_shape(ft)}: sadp needs {shape} ({what})")


def check_features(features: dict) -> list[str]:
    """Refuses (SadpLerobotError) a dataset whose features sadp cannot map; returns the warnings
    for the features it leaves out."""
    _need(features, F.STATE, (20,), "the 20 proprio values: " + ", ".join(F.STATE_NAMES))
    _need(features, F.ACTION, (8,), "the commanded TCP pose and gripper: " + ", ".join(F.ACTION_NAMES))
    if F.POINTS in features:
        s = _shape(features[F.POINTS])
        if len(s) != 2 or s[1] != 3 or features[F.POINTS].get("dtype") not in FLOATS:
            raise SadpLerobotError(f"feature `{F.POINTS}` is {features[F.POINTS].get('dtype')} {s}: sadp needs float (P, 3) target points")
    for name in (F.SUBGOAL_INDEX, F.SOURCE):
        if name in features and (features[name].get("dtype") not in INTS or _shape(features[name]) not in ((1,), ())):
            raise SadpLerobotError(f"feature `{name}` is {features[name].get('dtype')} {_shape(features[name])}: sadp needs one integer per frame")
    if F.SUBGOAL in features and features[F.SUBGOAL].get("dtype") != "string":
        raise SadpLerobotError(f"feature `{F.SUBGOAL}` is {features[F.SUBGOAL].get('dtype')}: sadp needs the subgoal's text (string)")
    ours = OURS | ({F.IMAGE} if features.get(F.IMAGE, {}).get("dtype") == "image" else set())
    if F.IMAGE in ours and (len(_shape(features[F.IMAGE])) != 3 or 3 not in (_shape(features[F.IMAGE])[0], _shape(features[F.IMAGE])[2])):
        raise SadpLerobotError(f"feature `{F.IMAGE}` has shape {_shape(features[F.IMAGE])}: sadp needs an RGB image")
    left_out = sorted(set(features) - ours - LEROBOT_COLUMNS)
    return [f"feature `{name}` ({features[name].get('dtype')}) is not imported: sadp has no place for it" for name in left_out]


def _segments(sub_index, sub_text, n: int) -> list[dict] | None:
    """Runs of equal (subgoal_index, subgoal) as label segments; None without subgoal columns."""
    if sub_index is None and sub_text is None:
        return None
    keys = [
        (None if sub_index is None else int(sub_index[i]), None if sub_text is None else str(sub_text[i]))
        for i in range(n)
    ]
    segments = []
    for i, key in enumerate(keys):
        if segments and keys[i - 1] == key:
            segments[-1]["last"] = i
            continue
        text = key[1] if key[1] is not None else f"subgoal {key[0]}"
        if not text.strip():
            raise SadpLerobotError(f"frame {i}: empty `{F.SUBGOAL}` text")
        segments.append({"text": text, "first": i, "last": i})
    return segments


def _column(batch, name: str, dtype=None):
    """A column of an arrow table as a numpy array (one value per frame flattened), or None."""
    if name not in batch.column_names:
        return None
    a = np.asarray(batch.column(name).to_pylist(), dtype=dtype)
    return a.reshape(len(a)) if a.ndim == 2 and a.shape[1] == 1 else a


def _rgb(cell, episode: int) -> np.ndarray:
    """An image cell (datasets' Image: {bytes, path}) as (height, width, 3) uint8."""
    import io

    from PIL import Image

    data = cell.get("bytes") if isinstance(cell, dict) else None
    if data is None and isinstance(cell, dict) and cell.get("path"):
        data = Path(cell["path"]).read_bytes()
    if data is None:
        raise SadpLerobotError(f"episode {episode}: a frame without its `{F.IMAGE}` image")
    return np.asarray(Image.open(io.BytesIO(data)).convert("RGB"), np.uint8)


def read(root: Path, out: Path) -> dict:
    root, out = Path(root), Path(out)
    info_path = root / "meta" / "info.json"
    if not info_path.is_file():
        raise SadpLerobotError(f"{root}: not a LeRobot dataset (no meta/info.json)")
    try:
        info = json.loads(info_path.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise SadpLerobotError(f"{info_path}: not valid JSON ({exc})") from exc
    version = info.get("codebase_version")
    if version != F.CODEBASE_VERSION:
        raise SadpLerobotError(
            f"{root}: LeRobot format {version}, sadp reads {F.CODEBASE_VERSION} "
            "(convert it with LeRobot's convert_dataset_v21_to_v30)"
        )
    warnings = check_features(info.get("features") or {})
    from safetensors.numpy import save_file

    from ledataset.datasets.lerobot_dataset import LeRobotDataset

    sadp_meta_path = root / F.SADP_META
    sadp_meta = json.loads(sadp_meta_path.read_text()) if sadp_meta_path.is_file() else None
    ds = LeRobotDataset(repo_id=f"local/{root.name}", root=root)
    # The frames as arrow (datasets' numpy formatter needs torchvision's VideoReader, which the
    # pinned torchvision no longer has; LeRobot's own torch transform does not).
    frames = ds.hf_dataset.with_format("arrow")
    out.mkdir(parents=True, exist_ok=True)
    episodes = []
    for e in range(ds.meta.total_episodes):
        ep = ds.meta.episodes[e]
        start, stop = int(ep["dataset_from_index"]), int(ep["dataset_to_index"])
        b = frames[start:stop]
        n = stop - start
        tasks = sorted({ds.meta.tasks.iloc[int(i)].name for i in _column(b, "task_index")})
        if len(tasks) != 1:
            raise SadpLerobotError(f"episode {e}: {len(tasks)} tasks ({tasks}); sadp needs one instruction per episode")
        tensors = {
            "proprio": np.ascontiguousarray(_column(b, F.STATE, np.float32).reshape(n, 20)),
            "action": np.ascontiguousarray(_column(b, F.ACTION, np.float32).reshape(n, 8)),
            "t": np.ascontiguousarray(_column(b, "timestamp", np.float64)),
        }
        source = _column(b, F.SOURCE)
        if source is not None and (np.any(source < 0) or np.any(source >= len(F.SOURCES))):
            raise SadpLerobotError(f"episode {e}: `{F.SOURCE}` outside 0..{len(F.SOURCES) - 1} ({', '.join(F.SOURCES)})")
        # A dataset recorded elsewhere was driven by a person: teleop.
        tensors["source"] = (source if source is not None else np.ones(n)).astype(np.uint8)
        if F.POINTS in b.column_names:
            tensors["points"] = np.ascontiguousarray(_column(b, F.POINTS, np.float32))
        if F.IMAGE in b.column_names and ds.features[F.IMAGE]["dtype"] == "image":
            tensors["rgb"] = np.stack([_rgb(cell, e) for cell in b.column(F.IMAGE).to_pylist()])
        file = f"episode-{e:06d}.safetensors"
        save_file(tensors, str(out / file))
        sadp = None
        if sadp_meta and e < len(sadp_meta.get("episodes", [])):
            sadp = sadp_meta["episodes"][e]
        episodes.append(
            {
                "index": e,
                "task": tasks[0],
                "n_frames": n,
                "file": file,
                "segments": _segments(_column(b, F.SUBGOAL_INDEX), _column(b, F.SUBGOAL), n),
                "sadp": sadp,
            }
        )
    summary = {
        "format": FORMAT,
        "repo_id": info.get("repo_id"),
        "fps": ds.fps,
        "robot_type": info.get("robot_type"),
        "points": F.POINTS in ds.features,
        "warnings": warnings,
        "episodes": episodes,
    }
    (out / "episodes.json").write_text(json.dumps(summary, indent=1))
    return {"episodes": len(episodes), "frames": int(ds.num_frames), "warnings": warnings}
