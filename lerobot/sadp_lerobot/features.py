"""The LeRobot features sadp writes and reads (docs/FORMATS.md, "LeRobot export and import").
Plain constants: importing this module imports neither LeRobot nor torch."""

from __future__ import annotations

FORMAT = "sadp-lerobot"
FORMAT_VERSION = 1
CODEBASE_VERSION = "v3.0"
# The control step is 0.1 s (docs/DESIGN.md §3): 10 frames per second.
FPS = 10
# sadp's own metadata beside LeRobot's (meta/info.json etc.): per episode its plan, scene, seed,
# robot and points source, so an exported dataset imports back into the same episodes.
SADP_META = "meta/sadp.json"

STATE = "observation.state"
ACTION = "action"
POINTS = "observation.points"
IMAGE = "observation.images.rgb"
SUBGOAL_INDEX = "subgoal_index"
SUBGOAL = "subgoal"
CONTINUATION = "continuation"
SOURCE = "source"

# sadp.Frame.proprio (the observation contract, docs/FORMATS.md) and sadp.Frame.action; the same
# names as the zarr export's `columns` (train/sadp_train/zarr_export.py).
STATE_NAMES = (
    [f"joint_position_{i}" for i in range(6)]
    + [f"joint_velocity_{i}" for i in range(6)]
    + ["tcp_x", "tcp_y", "tcp_z", "tcp_qx", "tcp_qy", "tcp_qz", "tcp_qw", "gripper_opening"]
)
ACTION_NAMES = ["x", "y", "z", "qx", "qy", "qz", "qw", "gripper"]
# sadp.Frame.source: who drove the frame.
SOURCES = ["policy", "teleop", "script"]


def features(n_points: int, image_shape: tuple[int, int, int] | None = None) -> dict:
    """The `features` of `LeRobotDataset.create` for a training set of `n_points` points per frame
    (and an RGB image of (height, width, 3) when the episodes recorded one)."""
    f = {
        STATE: {"dtype": "float32", "shape": (len(STATE_NAMES),), "names": list(STATE_NAMES)},
        ACTION: {"dtype": "float32", "shape": (len(ACTION_NAMES),), "names": list(ACTION_NAMES)},
        POINTS: {"dtype": "float32", "shape": (n_points, 3), "names": ["point", "xyz"]},
        SUBGOAL_INDEX: {"dtype": "int64", "shape": (1,), "names": None},
        SUBGOAL: {"dtype": "string", "shape": (1,), "names": None},
        CONTINUATION: {"dtype": "int64", "shape": (1,), "names": None},
        SOURCE: {"dtype": "int64", "shape": (1,), "names": None},
    }
    if image_shape is not None:
        f[IMAGE] = {"dtype": "image", "shape": tuple(image_shape), "names": ["height", "width", "channels"]}
    return f
