"""The node's per-reading steps as pure functions: inputs, flags, set estimates, restarts."""

import math

import numpy as np
import pytest
from vdi_common.mounting import Mounting
from vdi_estimator import make_estimator
from vdi_estimator.imu_wire import ANGULAR_VELOCITY, ANGULAR_VELOCITY_COVARIANCE
from vdi_estimator.imu_wire import LINEAR_ACCELERATION, LINEAR_ACCELERATION_COVARIANCE
from vdi_estimator.readings import accel_input, estimate_set, estimate_sets, gyro_input
from vdi_estimator.readings import RestartDetector
from vdi_estimator.sync import SampleSet

DEFAULT = 1.23e-4


def imu_fields(accel=(0.0, 0.0, 9.81), accel_diagonal=(1e-4, 2e-4, 3e-4), rate=(0.0, 0.0, 0.0),
               rate_diagonal=(1e-6, 2e-6, 3e-6)):
    """Return the 37 Imu fields with the given readings and covariance diagonals."""
    values = [0.0] * 37
    values[LINEAR_ACCELERATION:LINEAR_ACCELERATION + 3] = accel
    values[ANGULAR_VELOCITY:ANGULAR_VELOCITY + 3] = rate
    for i in range(3):
        values[LINEAR_ACCELERATION_COVARIANCE + 4 * i] = accel_diagonal[i]
        values[ANGULAR_VELOCITY_COVARIANCE + 4 * i] = rate_diagonal[i]
    return tuple(values)


def test_accel_input_keeps_readings_and_replaces_only_unknown_covariances():
    assert accel_input(imu_fields(accel=(1.0, 2.0, 3.0)), DEFAULT) == \
        (((1.0, 2.0, 3.0), (1e-4, 2e-4, 3e-4)), [])
    # REP-145: element 0 = -1, or all zero, means unknown.
    for unknown in ((-1.0, 0.0, 0.0), (0.0, 0.0, 0.0)):
        (_, variance), flags = accel_input(imu_fields(accel_diagonal=unknown), DEFAULT)
        assert variance == (DEFAULT,) * 3 and reasons(flags) == ['unknown_covariance']
    (reading, variance), flags = accel_input(
        imu_fields(accel=(math.nan, 0.0, 9.81), accel_diagonal=(1e-4, -1e-4, 1e-4)), DEFAULT)
    # Passed on as they are: the estimator answers INVALID with the reason.
    assert math.isnan(reading[0]) and variance[1] == -1e-4
    assert reasons(flags) == ['nonfinite_value', 'bad_covariance']


def test_gyro_input_uses_the_pitch_axis():
    rates = (0.5, 0.25, -0.5)
    assert gyro_input(imu_fields(rate=rates), DEFAULT) == \
        ((0.25, 2e-6, (rates, (1e-6, 2e-6, 3e-6))), [])
    (rate, variance, _), flags = gyro_input(imu_fields(rate_diagonal=(-1.0, 0.0, 0.0)), DEFAULT)
    assert (rate, variance) == (0.0, DEFAULT) and reasons(flags) == ['unknown_covariance']
    _, flags = gyro_input(
        imu_fields(rate=(0.0, math.inf, 0.0), rate_diagonal=(1.0, math.nan, 1.0)), DEFAULT)
    assert reasons(flags) == ['nonfinite_value', 'bad_covariance']


def test_readings_and_covariances_are_rotated_into_the_body_frame():
    rpy = (0.3, -0.7, 1.1)
    # R = Rz(yaw) Ry(pitch) Rx(roll), written out here independently of vdi_common.mounting.
    (cr, sr), (cp, sp), (cy, sy) = ((math.cos(a), math.sin(a)) for a in rpy)
    r = (np.array([[cy, -sy, 0], [sy, cy, 0], [0, 0, 1]])
         @ np.array([[cp, 0, sp], [0, 1, 0], [-sp, 0, cp]])
         @ np.array([[1, 0, 0], [0, cr, -sr], [0, sr, cr]]))
    accel, rate = np.array([1.0, -2.0, 9.0]), np.array([0.1, 0.2, -0.3])
    diagonal = np.array([1e-4, 2e-4, 3e-4])
    body_variance = np.diag(r @ np.diag(diagonal) @ r.T)
    (reading, variance), flags = accel_input(imu_fields(accel=accel, accel_diagonal=diagonal),
                                             DEFAULT, Mounting(rpy))
    np.testing.assert_allclose(reading, r @ accel, atol=1e-12)
    np.testing.assert_allclose(variance, body_variance, rtol=1e-12)
    (pitch_rate, pitch_variance, (rates, variances)), _ = gyro_input(
        imu_fields(rate=rate, rate_diagonal=diagonal), DEFAULT, Mounting(rpy))
    np.testing.assert_allclose(rates, r @ rate, atol=1e-12)
    assert pitch_rate == pytest.approx((r @ rate)[1], abs=1e-12)
    assert pitch_variance == pytest.approx(body_variance[1], rel=1e-12)
    # An unknown covariance becomes the default on every axis, in any frame.
    (_, variance), _ = accel_input(imu_fields(accel_diagonal=(-1.0, 0, 0)), DEFAULT,
                                   Mounting(rpy))
    assert variance == (DEFAULT,) * 3


def reasons(flags):
    return [reason for reason, _ in flags]


@pytest.mark.parametrize('mode', ['closed_form', 'fused'])
def test_batch_of_sets_equals_one_update_per_set(mode):
    rng = np.random.default_rng(3)
    sets = []
    for k in range(200):
        t = k / 100.0
        beta = 0.2 * math.sin(2.0 * t)
        front = (9.81 * math.sin(beta) + rng.normal(0, 0.01), 0.0, 9.81 * math.cos(beta))
        rear = (front[0] - 0.05, 0.0, front[2])
        variance = (1e-4,) * 3 if k % 7 else (1e-4, 2e-4, 3e-4)   # both variance paths
        gyro_valid = k % 11 != 5
        sets.append(SampleSet(t, ((0, 0), (front, variance)), ((0, 0), (rear, (1e-4,) * 3)),
                              ((0, 0), (0.4 * math.cos(2.0 * t), 3e-6)), gyro_valid, t))
    one_by_one = make_estimator(mode, geometry=(2.0, 0.25))
    expected = [estimate_set(one_by_one, sample_set) for sample_set in sets]
    batch = estimate_sets(make_estimator(mode, geometry=(2.0, 0.25)), sets)
    assert [e.status for e in expected] == batch['status'].tolist()
    assert [e.message for e in expected] == list(batch['message'])
    for name in ('theta', 'theta_dot', 'theta_ddot', 'g_tilde', 'theta_variance'):
        np.testing.assert_allclose(batch[name], [getattr(e, name) for e in expected], rtol=0,
                                   atol=1e-12, err_msg=name)


def test_restart_only_when_both_accelerometers_jump_back():
    detector = RestartDetector(max_future=1.0)
    assert not any(detector.jumped_back(s, t) for t in (10.0, 10.01) for s in ('front', 'rear'))
    assert not detector.jumped_back('gyro', 2.0)      # the gyro alone never restarts
    assert not detector.jumped_back('front', 9.5)     # within max_future: no jump
    assert not detector.jumped_back('front', 1.0)
    assert detector.jumped_back('rear', 1.0)
    assert detector.restarts == 1
    assert not detector.jumped_back('front', 1.01)    # the new time line is accepted
