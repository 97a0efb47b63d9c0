"""Relative actions: the trainer's chained encoding composes back to the demonstrated absolute
commands; the row-0 clamp; the absolute kind goes through the same clamp."""

import numpy as np

from sadp_train.actions import action_space_json, compose, encode_chunks, first_step
from sadp_train.dataset import TrainingSet
from sadp_train.rotation import canonical_quaternion, quat_multiply, quat_normalise, rotvec_to_quat


def _pose_chunks(seed=0, n=64, h=4):
    rng = np.random.default_rng(seed)
    base = canonical_quaternion(quat_normalise(np.array([1.0, 0.05, -0.02, 0.01])))
    obs_q = canonical_quaternion(quat_normalise(base + rng.normal(0, 0.05, (n, 4))))
    observed = np.concatenate([rng.uniform(-0.3, 0.3, (n, 3)), obs_q], axis=1)
    absolute = np.empty((n, h, 8))
    pos, q = observed[:, :3].copy(), obs_q.copy()
    for j in range(h):
        pos = pos + rng.normal(0, 0.01, (n, 3))
        q = canonical_quaternion(quat_multiply(rotvec_to_quat(rng.normal(0, 0.02, (n, 3))), q))
        absolute[:, j, :3], absolute[:, j, 3:7], absolute[:, j, 7] = pos, q, rng.uniform(0, 1, n)
    return absolute, observed


def test_relative_encoding_composes_back_to_the_demonstrated_commands():
    absolute, observed = _pose_chunks()
    chunk = encode_chunks(absolute, observed, "relative")
    assert chunk.shape == (64, 4, 7)
    step, angle = first_step(absolute[:, 0], observed)
    space = action_space_json("relative", step.max(), angle.max())
    back = compose(chunk, observed, space)
    np.testing.assert_allclose(back[..., :3], absolute[..., :3], atol=1e-12)
    np.testing.assert_allclose(back[..., 3:7], absolute[..., 3:7], atol=1e-12)  # canonical both
    np.testing.assert_allclose(back[..., 7], absolute[..., 7])
    # The absolute kind is the identity through the same composition (no clamp acts at the max).
    space_abs = action_space_json("absolute", step.max(), angle.max())
    np.testing.assert_allclose(compose(encode_chunks(absolute, observed, "absolute"), observed, space_abs), absolute, atol=1e-12)


def test_round_trip_on_a_training_set(small_set):
    d = TrainingSet(small_set, actions="relative")
    back = compose(d.chunks_raw.astype(np.float64), d.observed_tcp, d.action_space)
    # f32 storage of the increments: micrometres after 4 chained rows.
    np.testing.assert_allclose(back[..., :3], d.absolute_chunks[..., :3], atol=2e-6)
    np.testing.assert_allclose(back[..., 3:7], d.absolute_chunks[..., 3:7], atol=1e-6)
    assert d.action_space["max_step_m"] > 0.01


def test_row0_clamp_scales_the_step_and_the_rotation_then_chains():
    observed = np.array([[0.1, 0.2, 0.3, 1.0, 0.0, 0.0, 0.0]])
    space = action_space_json("relative", max_step_m=0.02, max_rotation_rad=0.01)
    chunk = np.zeros((1, 2, 7))
    chunk[0, 0, :3] = [0.3, 0.0, 0.4]  # 0.5 m: clamped to 1.5 * 0.02 = 0.03 m along the same direction
    chunk[0, 0, 3:6] = [0.0, 0.0, 0.1]  # 0.1 rad: clamped to 0.015 rad
    chunk[0, 1, :3] = [0.0, 0.01, 0.0]  # rows after 0 are not clamped, they chain from the clamped row 0
    chunk[0, :, 6] = [1.7, -0.2]
    out = compose(chunk, observed, space)
    np.testing.assert_allclose(out[0, 0, :3], [0.1 + 0.018, 0.2, 0.3 + 0.024], atol=1e-12)
    np.testing.assert_allclose(out[0, 1, :3], [0.118, 0.21, 0.324], atol=1e-12)
    want_q = canonical_quaternion(_rot_z_times_tool_down(0.015))
    np.testing.assert_allclose(out[0, 0, 3:7], want_q, atol=1e-12)
    np.testing.assert_allclose(out[0, :, 7], [1.0, 0.0])  # gripper clamped to [0, 1]
    # Small steps pass unchanged.
    chunk[0, 0, :3], chunk[0, 0, 3:6] = [0.01, 0, 0], [0, 0, 0.005]
    out = compose(chunk, observed, space)
    np.testing.assert_allclose(out[0, 0, :3], [0.11, 0.2, 0.3], atol=1e-12)
    # The absolute kind: the same clamp on the step from the observed pose.
    space_abs = action_space_json("absolute", max_step_m=0.02, max_rotation_rad=0.01)
    far = np.array([[[0.6, 0.2, 0.3, 1, 0, 0, 0, 0.5]]])
    np.testing.assert_allclose(compose(far, observed, space_abs)[0, 0, :3], [0.13, 0.2, 0.3], atol=1e-12)


def _rot_z_times_tool_down(angle):
    return quat_multiply(rotvec_to_quat(np.array([0.0, 0.0, angle])), np.array([1.0, 0.0, 0.0, 0.0]))
