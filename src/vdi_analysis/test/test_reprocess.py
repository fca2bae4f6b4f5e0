"""reprocess: the estimator over a bag equals the estimator run here sample by sample."""

import csv
import math

import numpy as np
import pytest
from rclpy.serialization import serialize_message
from sensor_msgs.msg import Imu
from vdi_analysis.bag import BagWriter, read_messages
from vdi_analysis.reprocess import main
from vdi_estimator import make_estimator
from vdi_estimator.estimate import OUT_OF_PLANE_FLOOR, STATUS_DEGRADED
from vdi_estimator.mounting_check import ACCEL_PAIR_FLOOR, MSG_MOUNTING
from vdi_msgs.msg import PendulumState
from vdi_sim.sensors import Geometry, specific_forces
import yaml

RATE_HZ = 100.0
SAMPLES = 300
WRONG_FRAME = 40        # the front sample with another frame_id: rejected, its set is missing
UNKNOWN_COVARIANCE = 70  # the gyro sample without a covariance: the default variance is used
ACCEL_VARIANCE, GYRO_VARIANCE, DEFAULT_GYRO_VARIANCE = 1e-4, 2e-6, 3.43e-6


def motion(k):
    """Return (t, beta, omega, omega_dot) of a body swaying on a base at rest."""
    t = k / RATE_HZ
    return t, 0.2 * math.sin(3.0 * t), 0.6 * math.cos(3.0 * t), -1.8 * math.sin(3.0 * t)


def imu(k, frame_id, accel=None, rate=None, rate_variance=GYRO_VARIANCE):
    message = Imu()
    stamp = message.header.stamp
    stamp.sec, stamp.nanosec = divmod(round(k * 1e9 / RATE_HZ), 10**9)
    message.header.frame_id = frame_id
    if accel is not None:
        message.linear_acceleration.x, message.linear_acceleration.y, \
            message.linear_acceleration.z = (float(v) for v in accel)
        message.linear_acceleration_covariance[0::4] = [ACCEL_VARIANCE] * 3
    if rate is not None:
        message.angular_velocity.y = rate
        message.angular_velocity_covariance[0::4] = [rate_variance] * 3
    return serialize_message(message)


def write_bag(path, front_roll=0.0):
    """
    Write the sensor topics and the truth; return the (body-frame) readings per sample.

    front_roll: the front IMU's frame turned by this angle (rad) about x_b, so that it reads
    Rx(front_roll)^T f_body (written out here, independently of vdi_common.mounting).
    """
    rng = np.random.default_rng(7)
    readings = []
    with BagWriter(path) as bag:
        for topic in ('/vdi/imu/front', '/vdi/imu/rear', '/vdi/gyro'):
            bag.add_topic(topic, 'sensor_msgs/msg/Imu')
        bag.add_topic('/vdi/truth', 'vdi_msgs/msg/PendulumState')
        for k in range(SAMPLES):
            t, beta, omega, omega_dot = motion(k)
            front, rear = specific_forces(Geometry(2.0, 0.25), 9.81, beta, omega, omega_dot,
                                          0.0, 0.0)
            front = front + rng.normal(0.0, 0.01, 3)
            rear = rear + rng.normal(0.0, 0.01, 3)
            rate = omega + rng.normal(0.0, 0.001)
            stamp = round(t * 1e9)
            cos_r, sin_r = math.cos(front_roll), math.sin(front_roll)
            x, y, z = front
            bag.write('/vdi/imu/front', stamp + 1, imu(
                k, 'other' if k == WRONG_FRAME else 'vdi_front',
                accel=(x, cos_r * y + sin_r * z, cos_r * z - sin_r * y)))
            bag.write('/vdi/imu/rear', stamp + 2, imu(k, 'vdi_rear', accel=rear))
            bag.write('/vdi/gyro', stamp + 3, imu(
                k, 'vdi_gyro', rate=rate,
                rate_variance=0.0 if k == UNKNOWN_COVARIANCE else GYRO_VARIANCE))
            truth = PendulumState(beta=beta, theta=beta, omega=omega)
            truth.header.stamp.sec, truth.header.stamp.nanosec = divmod(stamp, 10**9)
            bag.write('/vdi/truth', stamp + 4, serialize_message(truth))
            readings.append((t, front, rear, rate))
    return readings


def expected_estimates(readings, mode):
    """Return [(k, Estimate)]: the estimator's update on each complete sample, run here."""
    estimator = make_estimator(mode, geometry=(2.0, 0.25))
    return [(k, estimator.update(
        t, front, rear, rate, ACCEL_VARIANCE,
        DEFAULT_GYRO_VARIANCE if k == UNKNOWN_COVARIANCE else GYRO_VARIANCE))
        for k, (t, front, rear, rate) in enumerate(readings) if k != WRONG_FRAME]


@pytest.mark.parametrize('mode', ['closed_form', 'fused'])
def test_reprocess_equals_the_estimator_sample_by_sample(tmp_path, capsys, mode):
    readings = write_bag(tmp_path / 'in')
    assert main([str(tmp_path / 'in'), '-o', str(tmp_path / 'out'), '--mode', mode]) == 0
    printed = capsys.readouterr().out
    assert f'mode {mode}' in printed and 'rejected: front wrong_frame_id 1' in printed
    assert 'flagged: gyro unknown_covariance 1' in printed
    expected = expected_estimates(readings, mode)
    got = [message for _, _, _, message in read_messages(tmp_path / 'out', ['/vdi/inclination'])]
    assert [m.header.stamp.sec * 10**9 + m.header.stamp.nanosec for m in got] == \
        [round(k * 1e9 / RATE_HZ) for k, _ in expected]
    assert {m.header.frame_id for m in got} == {'vdi_body'}
    assert [m.status for m in got] == [e.status for _, e in expected]
    for name in ('theta', 'theta_dot', 'theta_ddot', 'g_tilde', 'theta_variance',
                 'theta_dot_variance', 'g_tilde_variance'):
        np.testing.assert_allclose([getattr(m, name) for m in got],
                                   [getattr(e, name) for _, e in expected], rtol=0, atol=1e-12,
                                   err_msg=name)
    # The truth is copied, so that `plot` compares; the CSV has it next to each estimate.
    assert len(list(read_messages(tmp_path / 'out', ['/vdi/truth']))) == SAMPLES
    with open(tmp_path / 'out' / 'inclination.csv') as stream:
        rows = list(csv.DictReader(stream))
    assert len(rows) == len(expected)
    for row, (k, estimate) in zip(rows, expected):
        assert float(row['theta']) == pytest.approx(estimate.theta, rel=0, abs=1e-12)
        assert float(row['truth_theta']) == motion(k)[1]


@pytest.mark.parametrize('mode', ['closed_form', 'fused'])
def test_a_front_imu_turned_but_configured_unrotated_is_degraded_as_by_the_node(
        tmp_path, capsys, mode):
    roll = math.radians(30.0)
    readings = write_bag(tmp_path / 'in', front_roll=roll)
    assert main([str(tmp_path / 'in'), '-o', str(tmp_path / 'wrong'), '--mode', mode]) == 0
    wrong = capsys.readouterr().out
    assert main([str(tmp_path / 'in'), '-o', str(tmp_path / 'right'), '--mode', mode,
                 '-p', f'front_rotation:=[{roll!r}, 0.0, 0.0]']) == 0
    right = capsys.readouterr().out
    expected = expected_estimates(readings, mode)
    # Configured right, the readings are the body's: the estimator's own statuses, no mounting
    # failure.
    got = [m for _, _, _, m in read_messages(tmp_path / 'right', ['/vdi/inclination'])]
    assert [(m.status, m.status_message) for m in got] == \
        [(e.status, e.message) for _, e in expected]
    assert 'mounting failed' not in right
    # Unconfigured, front y reads f_z sin 30 deg (the body's f_y is 0), at least 4.5 m/s^2 here:
    # zeta1_y (all of it) is above 10 times the lateral floor ACCEL_PAIR_FLOOR, zeta2_y (half of
    # it) above 4 times the out-of-plane one, the noise (0.01 m/s^2) is far below both. The
    # means give a verdict from MIN_SAMPLES sets (0.2 s) on, and such a residual exceeds its
    # limit from the first: flagged DEGRADED within 1 s, and from then on (it lasts).
    lateral = min(front[2] for _, front, _, _ in readings) * math.sin(roll)
    assert lateral > 10 * ACCEL_PAIR_FLOOR and 0.5 * lateral > 4 * OUT_OF_PLANE_FLOOR
    got = [m for _, _, _, m in read_messages(tmp_path / 'wrong', ['/vdi/inclination'])]
    flagged = [MSG_MOUNTING in m.status_message for m in got]
    first = flagged.index(True)
    assert got[first].header.stamp.sec + got[first].header.stamp.nanosec * 1e-9 < 1.0
    assert all(flagged[first:])
    assert {m.status for m in got[first:]} == {STATUS_DEGRADED}
    for m in got[first:]:
        checks = m.status_message.split('(')[1].split(')')[0].split(', ')
        assert {'lateral', 'sideways'} <= set(checks)
    # The node's counters: sets per failed check.
    line = next(line for line in wrong.splitlines() if 'mounting failed (sets)' in line)
    assert f'lateral {len(got) - first}' in line and f'sideways {len(got) - first}' in line
    with open(tmp_path / 'wrong' / 'inclination.csv') as stream:
        rows = list(csv.DictReader(stream))
    assert [row['status_message'] for row in rows] == [m.status_message for m in got]


def test_parameter_files_and_overrides_resolve_as_for_the_node(tmp_path, capsys):
    write_bag(tmp_path / 'in')
    params = tmp_path / 'params.yaml'
    params.write_text(yaml.safe_dump({'/**/vdi_estimator': {'ros__parameters': {
        'mode': 'fused', 'gyro_frame_id': 'elsewhere'}}}))
    # The file's gyro frame rejects every gyro sample; -p puts it back.
    assert main([str(tmp_path / 'in'), '-o', str(tmp_path / 'a'), '--params-file',
                 str(params), '-p', 'gyro_frame_id:=vdi_gyro']) == 0
    assert 'mode fused' in capsys.readouterr().out
    assert main([str(tmp_path / 'in'), '-o', str(tmp_path / 'b'), '--params-file',
                 str(params)]) == 0
    assert f'gyro wrong_frame_id {SAMPLES}' in capsys.readouterr().out
    assert main([str(tmp_path / 'in'), '-o', str(tmp_path / 'c'), '-p',
                 'min_g_tilde:=-1.0']) == 2
    assert "'min_g_tilde'" in capsys.readouterr().err


def test_unusable_bags_exit_2_and_write_nothing(tmp_path, capsys):
    assert main([str(tmp_path / 'missing'), '-o', str(tmp_path / 'out')]) == 2
    assert 'cannot read the bag' in capsys.readouterr().err
    with BagWriter(tmp_path / 'truth_only') as bag:
        bag.add_topic('/vdi/truth', 'vdi_msgs/msg/PendulumState')
    assert main([str(tmp_path / 'truth_only'), '-o', str(tmp_path / 'out')]) == 2
    assert 'no /vdi/imu/front in the bag' in capsys.readouterr().err
    assert not (tmp_path / 'out').exists()
