"""The LeRobot round trip (docs/FORMATS.md, "LeRobot export and import"): `sadp-tui export
--lerobot` writes a dataset that LeRobot's own `LeRobotDataset` (in .venv-lerobot) loads with the
documented features; `sadp-tui import lerobot` brings its episodes into another store, labelled,
and exporting them again gives the same frames (proprio, actions, points, bit for bit) and the
same labels (subgoal boundaries and texts). A dataset with a state of the wrong width is refused
in one line naming the feature, and nothing is written."""

import json
import re
import sqlite3
import subprocess
import textwrap
from pathlib import Path

import numpy as np
import pytest
from safetensors.numpy import load_file
from workspace_build import artifact

ROOT = Path(__file__).resolve().parents[2]
LEROBOT_PY = ROOT / ".venv-lerobot" / "bin" / "python"


def lerobot_python(code: str, *args: str) -> subprocess.CompletedProcess:
    if not LEROBOT_PY.is_file():
        pytest.fail(f"{LEROBOT_PY} not found: run `make setup`")
    return subprocess.run(
        [str(LEROBOT_PY), "-c", textwrap.dedent(code), *args],
        capture_output=True, text=True, timeout=900, env={"HF_HUB_OFFLINE": "1", "PATH": "/usr/bin:/bin"},
    )


def tui(store: Path, *args: str, check: bool = True) -> subprocess.CompletedProcess:
    out = subprocess.run(
        [str(artifact("sadp-tui")), "--store", str(store), *args],
        capture_output=True, text=True, timeout=1800, cwd=ROOT, env={"PATH": "/usr/bin:/bin", "HOME": str(store)},
    )
    if check:
        assert out.returncode == 0, out.stderr
    return out


@pytest.fixture(scope="module")
def round_trip(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("lerobot")
    a, b = tmp / "a", tmp / "b"
    tui(a, "generate", "--task", "open_drawer", "--episodes", "2", "--quiet")
    tui(a, "review", "--accept-unreviewed", "--queue")
    tui(a, "export", "--out", str(tmp / "set"), "--test-encoder", "16", "--lerobot", str(tmp / "ds"))
    imported = tui(b, "import", "lerobot", str(tmp / "ds"))
    tui(b, "review", "--accept-unreviewed", "--queue")
    tui(b, "export", "--out", str(tmp / "set2"), "--test-encoder", "16")
    return tmp, imported


def manifest(folder: Path) -> dict:
    return json.loads((folder / "manifest.json").read_text())


def test_lerobot_dataset_loads_the_export_with_the_documented_features(round_trip):
    tmp, _ = round_trip
    out = lerobot_python(
        """
        import json, sys
        from ledataset.datasets.lerobot_dataset import LeRobotDataset
        ds = LeRobotDataset("sadp/ds", root=sys.argv[1])
        item = ds[0]
        print(json.dumps({
            "codebase_version": ds.meta.info["codebase_version"],
            "fps": ds.fps, "episodes": ds.num_episodes, "frames": ds.num_frames,
            "features": {k: [v["dtype"], list(v["shape"])] for k, v in ds.features.items()},
            "state_names": ds.features["observation.state"]["names"],
            "item": {k: list(v.shape) for k, v in item.items() if hasattr(v, "shape")},
            "task": item["task"], "subgoal": item["subgoal"],
            "tasks": list(ds.meta.tasks.index),
        }))
        """,
        str(tmp / "ds"),
    )
    assert out.returncode == 0, out.stderr
    got = json.loads(out.stdout.strip().splitlines()[-1])
    m = manifest(tmp / "set")
    assert got["codebase_version"] == "v3.0" and got["fps"] == 10
    assert got["episodes"] == 2 and got["frames"] == m["n_frames"]
    features = got["features"]
    assert features["observation.state"] == ["float32", [20]]
    assert features["action"] == ["float32", [8]]
    assert features["observation.points"] == ["float32", [512, 3]]
    assert features["subgoal_index"] == ["int64", [1]]
    assert features["subgoal"] == ["string", [1]]
    assert features["continuation"] == ["int64", [1]]
    assert features["source"] == ["int64", [1]]
    assert got["state_names"][:2] == ["joint_position_0", "joint_position_1"] and got["state_names"][-1] == "gripper_opening"
    assert got["item"]["observation.state"] == [20] and got["item"]["observation.points"] == [512, 3]
    assert got["task"] == "open the drawer" and got["tasks"] == ["open the drawer"]
    assert got["subgoal"] == m["episodes"][0]["segments"][0]["text"]
    assert (tmp / "ds" / "meta" / "sadp.json").is_file()


def test_imported_episodes_carry_the_same_frames_and_labels(round_trip):
    tmp, imported = round_trip
    assert re.search(r"imported 2 episodes \(\d+ frames, 2 labelled\)", imported.stdout), imported.stdout
    t1, t2 = load_file(str(tmp / "set" / "dataset.safetensors")), load_file(str(tmp / "set2" / "dataset.safetensors"))
    for name in ("proprio", "action", "points", "continuation", "subgoal_pos", "source", "frame"):
        assert t1[name].shape == t2[name].shape, name
        assert np.array_equal(t1[name], t2[name]), name
    m1, m2 = manifest(tmp / "set"), manifest(tmp / "set2")
    assert m1["texts"] == m2["texts"]
    for e1, e2 in zip(m1["episodes"], m2["episodes"], strict=True):
        assert e1["instruction"] == e2["instruction"] and e1["n_frames"] == e2["n_frames"]
        assert [(s["text"], s["first"], s["last"]) for s in e1["segments"]] == [
            (s["text"], s["first"], s["last"]) for s in e2["segments"]
        ]
        assert (e2["task"], e2["seed"], e2["objects"]) == (e1["task"], e1["seed"], e1["objects"])
    with sqlite3.connect(tmp / "b" / "store.sqlite") as db:
        authors = {r[0] for r in db.execute("select author from label_revisions")}
    assert authors == {"lerobot-import"}


def test_a_state_of_the_wrong_width_is_refused_in_one_line_and_nothing_is_written(tmp_path):
    made = lerobot_python(
        """
        import sys, numpy as np
        from ledataset.datasets.lerobot_dataset import LeRobotDataset
        ds = LeRobotDataset.create("other/arm", fps=30, root=sys.argv[1], use_videos=False, features={
            "observation.state": {"dtype": "float32", "shape": (14,), "names": None},
            "action": {"dtype": "float32", "shape": (8,), "names": None},
        })
        for i in range(3):
            ds.add_frame({"task": "wave", "observation.state": np.zeros(14, np.float32), "action": np.zeros(8, np.float32)})
        ds.save_episode()
        ds.finalize()
        """,
        str(tmp_path / "ds"),
    )
    assert made.returncode == 0, made.stderr
    store = tmp_path / "store"
    out = tui(store, "import", "lerobot", str(tmp_path / "ds"), check=False)
    assert out.returncode != 0
    last = out.stderr.strip().splitlines()[-1]
    assert last.startswith("sadp-tui: reading LeRobot dataset"), last
    assert "feature `observation.state` has shape (14,): sadp needs (20,)" in last, last
    episodes = list((store / "episodes").glob("*.mcap")) if (store / "episodes").exists() else []
    assert episodes == []


def test_the_lerobot_venv_shares_the_main_venvs_torch_version():
    def pins(path):
        return dict(re.findall(r"^([A-Za-z0-9_.-]+)==(\S+)$", path.read_text(), re.M))

    main, lerobot = pins(ROOT / "constraints.txt"), pins(ROOT / "lerobot" / "constraints.txt")
    # torch in .venv-lerobot loads the main venv's CUDA libraries (lerobot/constraints.txt).
    assert lerobot["torch"] == main["torch"]
    assert lerobot["lerobot-dataset"] == "0.4.4"


MAKE_FOREIGN = """
import sys, numpy as np
from ledataset.datasets.lerobot_dataset import LeRobotDataset
rng = np.random.default_rng(0)
ds = LeRobotDataset.create("other/cam", fps=10, root=sys.argv[1], use_videos=False, robot_type="ur5e", features={
    "observation.state": {"dtype": "float32", "shape": (20,), "names": None},
    "action": {"dtype": "float32", "shape": (8,), "names": None},
    "observation.points": {"dtype": "float32", "shape": (16, 3), "names": None},
    "observation.images.rgb": {"dtype": "image", "shape": (6, 8, 3), "names": ["height", "width", "channels"]},
    "observation.velocity": {"dtype": "float32", "shape": (3,), "names": None},
    "subgoal_index": {"dtype": "int64", "shape": (1,), "names": None},
    "subgoal": {"dtype": "string", "shape": (1,), "names": None},
})
n = 7
state = rng.normal(size=(n, 20)).astype(np.float32)
state[:, 15:19] = [1, 0, 0, 0]
action = rng.normal(size=(n, 8)).astype(np.float32)
points = rng.normal(size=(n, 16, 3)).astype(np.float32)
rgb = rng.integers(0, 256, size=(n, 6, 8, 3), dtype=np.uint8)
for i in range(n):
    k = int(i >= 4)
    ds.add_frame({"task": "open the drawer", "observation.state": state[i], "action": action[i],
                  "observation.points": points[i], "observation.images.rgb": rgb[i],
                  "observation.velocity": np.zeros(3, np.float32), "subgoal_index": np.array([k]),
                  "subgoal": ["grasp the drawer handle", "pull the drawer open"][k]})
ds.save_episode()
ds.finalize()
np.savez(sys.argv[2], state=state, action=action, rgb=rgb)
"""

READ_IMAGES = """
import io, json, sys, numpy as np
from PIL import Image
from ledataset.datasets.lerobot_dataset import LeRobotDataset
ds = LeRobotDataset("sadp/ds", root=sys.argv[1])
t = ds.hf_dataset.with_format("arrow")[:]
rgb = np.stack([np.asarray(Image.open(io.BytesIO(c["bytes"]))) for c in t.column("observation.images.rgb").to_pylist()])
state = np.asarray(t.column("observation.state").to_pylist(), np.float32)
want = np.load(sys.argv[2])
print(json.dumps({"feature": ds.features["observation.images.rgb"]["dtype"], "shape": list(rgb.shape),
                  "rgb": bool(np.array_equal(rgb, want["rgb"])), "state": bool(np.array_equal(state, want["state"]))}))
"""


def test_a_foreign_dataset_with_images_imports_and_exports_its_camera_images(tmp_path):
    made = lerobot_python(MAKE_FOREIGN, str(tmp_path / "cam"), str(tmp_path / "want.npz"))
    assert made.returncode == 0, made.stderr
    store = tmp_path / "store"
    out = tui(store, "import", "lerobot", str(tmp_path / "cam"), "--task", "open_drawer")
    assert "imported 1 episodes (7 frames, 1 labelled)" in out.stdout, out.stdout
    assert "feature `observation.velocity` (float32) is not imported" in out.stderr, out.stderr
    tui(store, "review", "--accept-unreviewed", "--queue")
    tui(store, "export", "--out", str(tmp_path / "set"), "--test-encoder", "8", "--lerobot", str(tmp_path / "ds"))
    m = manifest(tmp_path / "set")
    assert [(s["text"], s["first"], s["last"]) for s in m["episodes"][0]["segments"]] == [
        ("grasp the drawer handle", 0, 3), ("pull the drawer open", 4, 6)]
    assert m["episodes"][0]["task"] == "open_drawer"
    got = lerobot_python(READ_IMAGES, str(tmp_path / "ds"), str(tmp_path / "want.npz"))
    assert got.returncode == 0, got.stderr
    result = json.loads(got.stdout.strip().splitlines()[-1])
    assert result == {"feature": "image", "shape": [7, 6, 8, 3], "rgb": True, "state": True}
