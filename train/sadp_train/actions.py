"""The action space of a bundle (policy.json `action_space`, format_version 2; /work/notes/contract.md).

The training set stores absolute commands `[x, y, z, qx, qy, qz, qw, gripper]` per frame. The
network predicts a chunk of H rows for the observation at frame t, either

- `absolute` (8 dims): the commands of frames t … t+H-1 (quaternions canonical), or
- `relative` (7 dims, the default): `[dx, dy, dz, rx, ry, rz, gripper]`, chained — row 0 relative to
  the observed TCP pose p of frame t (proprio cols 12..18), row j > 0 relative to row j-1:
  `d_j = a_j.pos - prev.pos`, `r_j = Log(R(a_j.q) R(prev.q)^T)` (rotation vector, base frame,
  left-multiplied), gripper absolute.

`compose` is the runtime's inverse (Rust `sadp-policy`; the Python copy writes the parity fixtures'
`composed` and runs the open-loop gate): `pos_j = prev.pos + d_j`,
`q_j = canonical(Exp(r_j) prev.q)`, gripper clamped to [0, 1], with row 0's step clamped to
`step_limit_factor × max_step_m` / `× max_rotation_rad` before chaining. The absolute kind is
turned into the same row-0 step first (`d_0 = a_0.pos - p.pos`, `r_0 = Log(R(a_0.q) R(p.q)^T)`),
clamped the same way; its rows j > 0 are taken as they are (quaternion normalised, canonical).
"""

from __future__ import annotations

import numpy as np

from sadp_train.errors import SadpTrainError
from sadp_train.rotation import apply_rotvec, canonical_quaternion, quat_normalise, relative_rotvec, rotation_angle

KINDS = ("relative", "absolute")
RELATIVE_NAMES = ["dx", "dy", "dz", "rx", "ry", "rz", "gripper"]
ABSOLUTE_NAMES = ["x", "y", "z", "qx", "qy", "qz", "qw", "gripper"]
STEP_LIMIT_FACTOR = 1.5
TCP = slice(12, 19)  # proprio: tcp x, y, z, qx, qy, qz, qw (col 19 is the gripper)


def action_dim(kind: str) -> int:
    return {"relative": 7, "absolute": 8}[check_kind(kind)]


def action_names(kind: str) -> list[str]:
    return list(RELATIVE_NAMES if check_kind(kind) == "relative" else ABSOLUTE_NAMES)


def check_kind(kind: str) -> str:
    if kind not in KINDS:
        raise SadpTrainError(f"--actions must be one of {', '.join(KINDS)} (got {kind!r})")
    return kind


def encode_chunks(absolute: np.ndarray, observed: np.ndarray, kind: str) -> np.ndarray:
    """Chunks the network learns: `absolute` [N, H, 8] commands (canonical quaternions),
    `observed` [N, 7] the observed TCP pose (x, y, z, qx, qy, qz, qw) of each chunk's frame t."""
    absolute = np.asarray(absolute, dtype=np.float64)
    if check_kind(kind) == "absolute":
        return absolute.copy()
    observed = np.asarray(observed, dtype=np.float64)
    prev_pos = np.concatenate([observed[:, None, :3], absolute[:, :-1, :3]], axis=1)
    prev_q = np.concatenate([observed[:, None, 3:7], absolute[:, :-1, 3:7]], axis=1)
    d = absolute[..., :3] - prev_pos
    r = relative_rotvec(absolute[..., 3:7], prev_q)
    return np.concatenate([d, r, absolute[..., 7:8]], axis=-1)


def first_step(absolute0: np.ndarray, observed: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(||a_0.pos - p.pos|| in m, angle of Log(R(a_0.q) R(p.q)^T) in rad) per frame."""
    absolute0, observed = np.asarray(absolute0, np.float64), np.asarray(observed, np.float64)
    step = np.linalg.norm(absolute0[..., :3] - observed[..., :3], axis=-1)
    angle = rotation_angle(relative_rotvec(absolute0[..., 3:7], observed[..., 3:7]))
    return step, angle


def action_space_json(kind: str, max_step_m: float, max_rotation_rad: float) -> dict:
    block = {"kind": check_kind(kind), "names": action_names(kind)}
    if kind == "relative":
        block.update({"rotation": "rotvec_base", "reference": "chained"})
    block.update({"max_step_m": float(max_step_m), "max_rotation_rad": float(max_rotation_rad), "step_limit_factor": STEP_LIMIT_FACTOR})
    return block


def _clamp(v: np.ndarray, limit: float) -> np.ndarray:
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    scale = np.where(n > limit, limit / np.where(n > 0, n, 1.0), 1.0)
    return v * scale


def compose(chunk: np.ndarray, observed: np.ndarray, space: dict) -> np.ndarray:
    """Absolute poses [..., H, 8] (x, y, z, qx, qy, qz, qw, gripper) from a network chunk
    [..., H, A] (un-normalised) and the observed TCP [..., 7+] (proprio cols 12..18), with the
    row-0 clamp of `space` (policy.json `action_space`)."""
    chunk = np.asarray(chunk, dtype=np.float64)
    observed = np.asarray(observed, dtype=np.float64)
    p_pos, p_q = observed[..., :3], quat_normalise(observed[..., 3:7])
    kind = space["kind"]
    max_d = space["step_limit_factor"] * space["max_step_m"]
    max_r = space["step_limit_factor"] * space["max_rotation_rad"]
    horizon = chunk.shape[-2]
    out = np.empty(chunk.shape[:-1] + (8,))
    if kind == "relative":
        d0, r0 = chunk[..., 0, :3], chunk[..., 0, 3:6]
    else:
        d0 = chunk[..., 0, :3] - p_pos
        r0 = relative_rotvec(chunk[..., 0, 3:7], p_q)
    d0, r0 = _clamp(d0, max_d), _clamp(r0, max_r)
    pos, q = p_pos + d0, apply_rotvec(r0, p_q)
    out[..., 0, :3], out[..., 0, 3:7] = pos, q
    for j in range(1, horizon):
        if kind == "relative":
            pos = pos + chunk[..., j, :3]
            q = apply_rotvec(chunk[..., j, 3:6], q)
        else:
            pos = chunk[..., j, :3]
            q = canonical_quaternion(quat_normalise(chunk[..., j, 3:7]))
        out[..., j, :3], out[..., j, 3:7] = pos, q
    out[..., 7] = np.clip(chunk[..., -1], 0.0, 1.0)
    return out
