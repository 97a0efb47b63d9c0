"""The quaternion rule and the rotation conversions (rotation.py, the Rust core::rotation's twin)."""

import numpy as np

from sadp_train.rotation import (apply_rotvec, canonical_quaternion, matrix_to_quat, quat_conjugate, quat_multiply,
                                 quat_normalise, quat_to_matrix, quat_to_rotvec, relative_rotvec, rotvec_to_quat)


def _random_quats(n, seed=0):
    return quat_normalise(np.random.default_rng(seed).normal(size=(n, 4)))


def test_canonical_hemisphere_is_continuous_through_w_zero():
    # Tool-down and tiny tilts either side of w = 0: a w >= 0 rule flips qx there; this one does not.
    for w in (-1e-9, 0.0, 1e-9, -0.05, 0.05):
        q = canonical_quaternion(np.array([-1.0, 0.0, 0.0, w]))
        assert q[0] > 0 and abs(q[3] + w) < 1e-15
    # |qx| <= 1e-12: the one with w >= 0.
    np.testing.assert_array_equal(canonical_quaternion(np.array([1e-13, 0.6, 0.0, -0.8])), [-1e-13, -0.6, -0.0, 0.8])
    np.testing.assert_array_equal(canonical_quaternion(np.array([0.0, 0.6, 0.0, 0.8])), [0.0, 0.6, 0.0, 0.8])
    q = _random_quats(1000)
    c = canonical_quaternion(q)
    assert ((c[:, 0] > 0) | ((np.abs(c[:, 0]) <= 1e-12) & (c[:, 3] >= 0))).all()
    assert np.allclose(np.abs((c * q).sum(1)), 1.0)  # the same rotation
    # Vectorised over any leading shape.
    assert canonical_quaternion(q.reshape(10, 100, 4)).shape == (10, 100, 4)


def test_multiply_conjugate_and_matrices_agree():
    a, b = _random_quats(50, 1), _random_quats(50, 2)
    ab = quat_multiply(a, b)
    np.testing.assert_allclose(quat_to_matrix(ab), quat_to_matrix(a) @ quat_to_matrix(b), atol=1e-12)
    np.testing.assert_allclose(quat_multiply(a, quat_conjugate(a)), np.tile([0, 0, 0, 1.0], (50, 1)), atol=1e-12)
    back = matrix_to_quat(quat_to_matrix(a))
    np.testing.assert_allclose(np.abs((back * a).sum(1)), 1.0, atol=1e-12)
    assert (back[:, 3] >= 0).all()


def test_exp_log_round_trip():
    rv = np.random.default_rng(3).normal(size=(200, 3))
    rv *= (np.random.default_rng(4).uniform(0, np.pi - 1e-3, 200) / np.linalg.norm(rv, axis=1))[:, None]
    np.testing.assert_allclose(quat_to_rotvec(rotvec_to_quat(rv)), rv, atol=1e-10)
    tiny = np.array([[1e-14, 0, 0], [0, 0, 0]])
    np.testing.assert_allclose(quat_to_rotvec(rotvec_to_quat(tiny)), tiny, atol=1e-20)
    # Log picks the short way: q and -q give the same rotation vector.
    q = _random_quats(20, 5)
    np.testing.assert_allclose(quat_to_rotvec(q), quat_to_rotvec(-q), atol=1e-12)
    # relative_rotvec / apply_rotvec are inverses (base frame, left-multiplied).
    a, b = _random_quats(20, 6), _random_quats(20, 7)
    got = apply_rotvec(relative_rotvec(a, b), b)
    np.testing.assert_allclose(np.abs((got * a).sum(1)), 1.0, atol=1e-12)
    assert (got[:, 0] > 0).all()
