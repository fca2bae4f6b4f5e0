"""vdi_common.mounting against REP-103 examples and an independent composition of rotations."""

import math

import numpy as np
import pytest
from vdi_common.mounting import (IDENTITY_RPY, Mounting, mounting_parameters, rotate_covariance,
                                 rotation_angle, rotation_matrix, rpy_from_matrix)

QUARTER = math.pi / 2


def axis_rotation(axis, angle):
    """Rotation about a unit axis by Rodrigues' formula: independent of the Euler composition."""
    k = np.asarray(axis, dtype=float)
    cross = np.array([[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]])
    return np.eye(3) + math.sin(angle) * cross + (1.0 - math.cos(angle)) * cross @ cross


def random_rpy(rng):
    return [rng.uniform(-math.pi, math.pi), rng.uniform(-QUARTER, QUARTER),
            rng.uniform(-math.pi, math.pi)]


@pytest.mark.parametrize('rpy,sensor,body', [
    ([0.0, 0.0, QUARTER], (1, 0, 0), (0, 1, 0)),     # yaw 90: sensor x is body y (left)
    ([0.0, 0.0, QUARTER], (0, 1, 0), (-1, 0, 0)),
    ([0.0, QUARTER, 0.0], (0, 0, 1), (1, 0, 0)),     # pitch 90: sensor z is body x
    ([QUARTER, 0.0, 0.0], (0, 1, 0), (0, 0, 1)),     # roll 90: sensor y is body z
    ([math.pi, 0.0, 0.0], (0, 0, 1), (0, 0, -1)),    # upside down
])
def test_rep103_examples(rpy, sensor, body):
    np.testing.assert_allclose(rotation_matrix(rpy) @ sensor, body, atol=1e-15)
    np.testing.assert_allclose(Mounting(rpy).to_body(sensor), body, atol=1e-15)
    np.testing.assert_allclose(Mounting(rpy).to_sensor(body), sensor, atol=1e-15)


def test_fixed_axes_xyz_is_yaw_of_pitch_of_roll():
    rng = np.random.default_rng(1)
    for _ in range(50):
        roll, pitch, yaw = random_rpy(rng)
        expected = (axis_rotation((0, 0, 1), yaw) @ axis_rotation((0, 1, 0), pitch)
                    @ axis_rotation((1, 0, 0), roll))
        np.testing.assert_allclose(rotation_matrix([roll, pitch, yaw]), expected, atol=1e-14)


def test_rpy_round_trip_including_gimbal_lock():
    rng = np.random.default_rng(2)
    cases = [random_rpy(rng) for _ in range(100)]
    cases += [[0.3, QUARTER, -1.1], [-2.0, -QUARTER, 0.4], [math.pi, 0.0, -math.pi]]
    for rpy in cases:
        matrix = rotation_matrix(rpy)
        again = rpy_from_matrix(matrix)
        assert all(-math.pi <= a <= math.pi for a in again)
        np.testing.assert_allclose(rotation_matrix(again), matrix, atol=1e-12)
        assert rotation_angle(matrix.T @ rotation_matrix(again)) < 1e-7


def test_vectors_and_covariances_rotate_as_frames_do():
    rng = np.random.default_rng(3)
    for _ in range(20):
        rpy = random_rpy(rng)
        mounting = Mounting(rpy)
        v = rng.standard_normal(3)
        np.testing.assert_allclose(mounting.to_body(v), mounting.matrix @ v, atol=1e-14)
        np.testing.assert_allclose(mounting.to_sensor(mounting.to_body(v)), v, atol=1e-14)
        a = rng.standard_normal((3, 3))
        covariance = a @ a.T
        # Independent: the covariance of R x for samples x of the sensor-frame distribution.
        samples = rng.multivariate_normal(np.zeros(3), covariance, 200000) @ mounting.matrix.T
        sampled = np.cov(samples.T)
        rotated = rotate_covariance(mounting.matrix, covariance)
        # Sampling error of a covariance element: about sqrt(2 / n) of the scale.
        np.testing.assert_allclose(rotated, sampled, atol=0.02 * np.abs(covariance).max())
        np.testing.assert_allclose(mounting.covariance_to_body(covariance.ravel().tolist()),
                                   rotated.ravel(), atol=1e-13)
    # Equal noise on every axis looks the same in any frame.
    np.testing.assert_allclose(Mounting([0.4, -1.0, 2.5]).covariance_to_body(
        (2.0, 0, 0, 0, 2.0, 0, 0, 0, 2.0)), np.diag([2.0] * 3).ravel(), atol=1e-15)


def test_identity_is_flagged_and_rows_have_range_and_length():
    assert Mounting(IDENTITY_RPY).identity and not Mounting([0.0, 1e-9, 0.0]).identity
    rows = mounting_parameters(read_only=True)
    assert [row.name for row in rows] == [
        'front_rotation', 'rear_rotation', 'gyro_rotation', 'left_rotation']
    for row in rows:
        assert row.read_only and row.default == [0.0, 0.0, 0.0]
        assert row.validate([math.pi, -QUARTER, -math.pi]) is None
        assert 'outside' in row.validate([0.0, 3.2, 0.0])
        assert 'needs 3' in row.validate([0.0, 0.0])
    assert not any(row.read_only for row in mounting_parameters(read_only=False))
