"""Rotation conversions in float64 numpy, vectorised over leading axes (quaternions `[x, y, z, w]`).

The same functions as `core/src/rotation.rs` (the Rust runtime), so the trainer's relative-action
encoding and the runtime's composition agree to rounding:

- `canonical_quaternion`: the quaternion hemisphere every proprio and action quaternion follows —
  `q` or `-q`, whichever has a positive dot product with tool-down `[1, 0, 0, 0]` (i.e. `qx > 0`);
  when `|qx| <= 1e-12`, the one with `w >= 0`. Continuous for every orientation less than 180°
  from tool-down (a `w >= 0` rule flips exactly where a tool pointing down sits, `w ≈ 0`).
- `quat_multiply(a, b)` is the Hamilton product (apply `b` first); `quat_conjugate` the inverse of a
  unit quaternion.
- `quat_to_matrix` / `matrix_to_quat`; `rotvec_to_quat` (Exp: axis × angle in radians) and
  `quat_to_rotvec` (Log: angle in [0, π], taking the `w >= 0` representative first).
"""

from __future__ import annotations

import numpy as np

TOOL_DOWN = np.array([1.0, 0.0, 0.0, 0.0])
FLIP_EPS = 1e-12


def canonical_quaternion(q: np.ndarray) -> np.ndarray:
    """`q` or `-q` (per row), in the tool-down hemisphere (see the module doc)."""
    q = np.asarray(q, dtype=np.float64)
    d = q @ TOOL_DOWN
    flip = np.where(np.abs(d) > FLIP_EPS, d < 0.0, q[..., 3] < 0.0)
    return np.where(flip[..., None], -q, q)


def quat_normalise(q: np.ndarray) -> np.ndarray:
    """Unit quaternions; a zero (or non-finite) quaternion becomes the identity."""
    q = np.asarray(q, dtype=np.float64)
    n = np.linalg.norm(q, axis=-1, keepdims=True)
    ok = np.isfinite(n) & (n > 1e-12)
    ident = np.broadcast_to(np.array([0.0, 0.0, 0.0, 1.0]), q.shape)
    return np.where(ok, q / np.where(ok, n, 1.0), ident)


def quat_multiply(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The Hamilton product `a * b` (apply `b` first)."""
    a, b = np.asarray(a, dtype=np.float64), np.asarray(b, dtype=np.float64)
    ax, ay, az, aw = np.moveaxis(a, -1, 0)
    bx, by, bz, bw = np.moveaxis(b, -1, 0)
    return np.stack(
        [
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
            aw * bw - ax * bx - ay * by - az * bz,
        ],
        axis=-1,
    )


def quat_conjugate(q: np.ndarray) -> np.ndarray:
    """The inverse of a unit quaternion."""
    q = np.asarray(q, dtype=np.float64)
    return np.concatenate([-q[..., :3], q[..., 3:]], axis=-1)


def quat_to_matrix(q: np.ndarray) -> np.ndarray:
    """Rotation matrices [..., 3, 3] (the quaternion is normalised first)."""
    x, y, z, w = np.moveaxis(quat_normalise(q), -1, 0)
    return np.stack(
        [
            np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)], axis=-1),
            np.stack([2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)], axis=-1),
            np.stack([2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)], axis=-1),
        ],
        axis=-2,
    )


def matrix_to_quat(m: np.ndarray) -> np.ndarray:
    """Unit quaternions (`w >= 0`) of rotation matrices [..., 3, 3] (Shepperd's method)."""
    m = np.asarray(m, dtype=np.float64)
    shape = m.shape[:-2]
    m = m.reshape(-1, 3, 3)
    out = np.empty((m.shape[0], 4))
    for i, r in enumerate(m):
        tr = r[0, 0] + r[1, 1] + r[2, 2]
        if tr > 0:
            s = np.sqrt(tr + 1.0) * 2
            q = [(r[2, 1] - r[1, 2]) / s, (r[0, 2] - r[2, 0]) / s, (r[1, 0] - r[0, 1]) / s, 0.25 * s]
        elif r[0, 0] > r[1, 1] and r[0, 0] > r[2, 2]:
            s = np.sqrt(max(0.0, 1.0 + r[0, 0] - r[1, 1] - r[2, 2])) * 2
            q = [0.25 * s, (r[0, 1] + r[1, 0]) / s, (r[0, 2] + r[2, 0]) / s, (r[2, 1] - r[1, 2]) / s]
        elif r[1, 1] > r[2, 2]:
            s = np.sqrt(max(0.0, 1.0 + r[1, 1] - r[0, 0] - r[2, 2])) * 2
            q = [(r[0, 1] + r[1, 0]) / s, 0.25 * s, (r[1, 2] + r[2, 1]) / s, (r[0, 2] - r[2, 0]) / s]
        else:
            s = np.sqrt(max(0.0, 1.0 + r[2, 2] - r[0, 0] - r[1, 1])) * 2
            q = [(r[0, 2] + r[2, 0]) / s, (r[1, 2] + r[2, 1]) / s, 0.25 * s, (r[1, 0] - r[0, 1]) / s]
        q = quat_normalise(np.asarray(q))
        out[i] = -q if q[3] < 0 else q
    return out.reshape(*shape, 4)


def rotvec_to_quat(rv: np.ndarray) -> np.ndarray:
    """Exp: the unit quaternion of a rotation vector (axis × angle, radians)."""
    rv = np.asarray(rv, dtype=np.float64)
    angle = np.linalg.norm(rv, axis=-1, keepdims=True)
    small = angle < 1e-12
    safe = np.where(small, 1.0, angle)
    # sin(a/2)/a with its Taylor series near 0, so tiny rotations stay exact.
    k = np.where(small, 0.5 - angle**2 / 48.0, np.sin(safe / 2) / safe)
    return np.concatenate([rv * k, np.cos(angle / 2)], axis=-1)


def quat_to_rotvec(q: np.ndarray) -> np.ndarray:
    """Log: the rotation vector (angle in [0, π]) of a quaternion (normalised, `w >= 0` taken)."""
    q = quat_normalise(q)
    q = np.where(q[..., 3:] < 0, -q, q)
    v, w = q[..., :3], q[..., 3:]
    s = np.linalg.norm(v, axis=-1, keepdims=True)
    small = s < 1e-12
    angle = 2.0 * np.arctan2(s, w)
    # angle / s -> 2 / w as s -> 0
    k = np.where(small, 2.0 / np.where(w > 0, w, 1.0), angle / np.where(small, 1.0, s))
    return v * k


def rotation_angle(rv: np.ndarray) -> np.ndarray:
    """The angle (radians) of rotation vectors."""
    return np.linalg.norm(np.asarray(rv, dtype=np.float64), axis=-1)


def relative_rotvec(q_to: np.ndarray, q_from: np.ndarray) -> np.ndarray:
    """Log(R(q_to) R(q_from)^T): the base-frame rotation vector taking `q_from` to `q_to`."""
    return quat_to_rotvec(quat_multiply(quat_normalise(q_to), quat_conjugate(quat_normalise(q_from))))


def apply_rotvec(rv: np.ndarray, q: np.ndarray) -> np.ndarray:
    """canonical(Exp(rv) * q): `q` rotated by `rv` in the base frame (left-multiplied)."""
    return canonical_quaternion(quat_normalise(quat_multiply(rotvec_to_quat(rv), quat_normalise(q))))
