"""
Mounting in the nodes, in process.

Rotated readings give the unrotated run's inclination, and a rotation left unconfigured is
flagged (status, counters, diagnostics) within 1 s.
"""

import copy
import math
import time

from diagnostic_msgs.msg import DiagnosticStatus
from estimator_harness import Bench, PERIOD, START
import numpy as np
import pytest
import rclpy
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import QoSProfile
from sensor_msgs.msg import Imu
from vdi_common.mounting import rotation_matrix
from vdi_common.testing import private_domain
from vdi_estimator.estimate import STATUS_DEGRADED
from vdi_estimator.estimator_node import EstimatorNode
from vdi_estimator.mounting_check import MSG_MOUNTING
from vdi_msgs.msg import Inclination
from vdi_sim.sensors import Geometry, specific_forces
from vdi_sim.sim_node import SimNode

SENSORS = ('front', 'rear', 'gyro')
FIELDS = ('theta', 'theta_dot', 'theta_ddot', 'g_tilde', 'theta_variance',
          'theta_dot_variance', 'g_tilde_variance')
# beta is a filter of the specific force: the rotation's rounding (1e-15 relative) stays at
# rounding level, the bound is that of the other fields times the filter's gain (below 1).
TILT_FIELDS = ('phi', 'beta', 'beta_variance')
TILT_TOLERANCE = 1e-9


def acceptance_sets(count=20, seed=13):
    """Return random rotations: roll, pitch within +-90 deg, yaw within +-180 deg."""
    rng = np.random.default_rng(seed)
    half = math.pi / 2
    return [{name: [rng.uniform(-half, half), rng.uniform(-half, half),
                    rng.uniform(-math.pi, math.pi)] for name in SENSORS} for _ in range(count)]


def body_stream(n, rng, start, noise, tilt=0.17, amplitude=0.1, frequency=0.5):
    """Return body-frame rows (t, front, rear, gyro xyz) of a swaying body, 100 Hz."""
    t = start + PERIOD * np.arange(n)
    w = 2.0 * math.pi * frequency
    phase = w * (t - START)
    beta = tilt + amplitude * np.sin(phase)
    omega = amplitude * w * np.cos(phase)
    front, rear = specific_forces(Geometry(), 9.81, beta, omega,
                                  -amplitude * w * w * np.sin(phase), 0.0, 0.0)
    gyro = np.stack((np.zeros(n), omega, np.zeros(n)), axis=-1)
    scale = 1.0 if noise else 0.0
    return (t, front + scale * 0.011 * rng.standard_normal((n, 3)),
            rear + scale * 0.011 * rng.standard_normal((n, 3)),
            gyro + scale * 1.85e-3 * rng.standard_normal((n, 3)))


def sensor_messages(bench, t, body, covariances, rotations):
    """Return {source: Imu} of one sample: body readings and covariances in the sensor frames."""
    stamp = rclpy.time.Time(nanoseconds=round(t * 1e9)).to_msg()
    out = {}
    for source, vector, covariance in zip(SENSORS, body, covariances):
        to_sensor = rotation_matrix(rotations.get(source, [0.0] * 3)).T
        msg = Imu()
        msg.header.stamp = stamp
        msg.header.frame_id = f'vdi_{source}'
        msg.orientation_covariance[0] = -1.0
        reading = to_sensor @ vector
        matrix = (to_sensor @ covariance @ to_sensor.T).ravel()
        if source == 'gyro':
            msg.angular_velocity.x, msg.angular_velocity.y, msg.angular_velocity.z = reading
            msg.angular_velocity_covariance = matrix
            msg.linear_acceleration_covariance[0] = -1.0
        else:
            (msg.linear_acceleration.x, msg.linear_acceleration.y,
             msg.linear_acceleration.z) = reading
            msg.linear_acceleration_covariance = matrix
            msg.angular_velocity_covariance[0] = -1.0
        out[source] = msg
    return out


@pytest.fixture(scope='module')
def bench():
    bench = Bench()
    yield bench
    bench.close()


def feed(bench, rows, covariances, rotations):
    """Publish rows in sensor frames; return the inclinations of their stamps."""
    first = len(bench.inclinations)
    for t, *body in zip(*rows):
        messages = sensor_messages(bench, t, body, covariances, rotations)
        for source in SENSORS:
            bench.publishers[source].publish(messages[source])
        stamp = messages['front'].header.stamp
        bench.spin_until(lambda: bench.inclinations and
                         bench.inclinations[-1].header.stamp == stamp, 10.0, f'sample {t}')
    return bench.inclinations[first:]


@pytest.mark.parametrize('noise', [False, True], ids=['noise-free', 'datasheet noise'])
def test_rotated_readings_give_the_unrotated_inclination(bench, noise):
    rng = np.random.default_rng(4)
    # Unequal axis noise in vdi_body, so that the rotated covariances have off-diagonal terms.
    covariances = [np.diag([1.1e-4, 1.3e-4, 1.2e-4])] * 2 + [np.diag([3.0e-6, 3.4e-6, 3.8e-6])]
    bench.feed(bench.samples(3))
    # The reference starts from the node's own state (beta is filtered: it remembers).
    expected = copy.deepcopy(bench.node._estimator)
    for rotations in acceptance_sets():
        # Set at run time: applies from the next message.
        assert bench.node.set_parameters([
            Parameter(f'{source}_rotation', value=rotations[source])
            for source in SENSORS])[0].successful
        rows = body_stream(20, rng, bench.next_stamp, noise)
        bench.next_stamp += 20 * PERIOD
        messages = feed(bench, rows, covariances, rotations)
        variances = [np.diag(c) for c in covariances[:2]]
        for msg, (t, front, rear, gyro) in zip(messages, zip(*rows)):
            estimate = expected.update(t, front, rear, gyro[1], variances,
                                       covariances[2][1, 1])
            assert msg.status_message == estimate.message
            np.testing.assert_allclose([getattr(msg, name) for name in FIELDS],
                                       [getattr(estimate, name) for name in FIELDS],
                                       rtol=1e-9, atol=1e-12)
            np.testing.assert_allclose([getattr(msg, name) for name in TILT_FIELDS],
                                       [getattr(estimate, name) for name in TILT_FIELDS],
                                       atol=TILT_TOLERANCE)
    bench.node.set_parameters([Parameter(f'{source}_rotation', value=[0.0] * 3)
                               for source in SENSORS])


def test_unconfigured_rotation_is_flagged_within_one_second(bench):
    rotations = acceptance_sets()[0]
    covariances = [np.eye(3) * 1.2e-4] * 2 + [np.eye(3) * 3.4e-6]
    bench.next_stamp += 10.0
    start = bench.next_stamp
    rows = body_stream(100, np.random.default_rng(5), start, True)
    bench.next_stamp += 1.0
    before = bench.node._report()[2]
    messages = feed(bench, rows, covariances, rotations)
    flagged = [m for m in messages if m.status == STATUS_DEGRADED and
               MSG_MOUNTING in m.status_message]
    assert flagged, [m.status_message for m in messages[-3:]]
    first = flagged[0].header.stamp
    assert first.sec + first.nanosec * 1e-9 - start < 1.0
    assert messages[-1] in flagged   # still flagged at the end: not a transient
    level, message, values = bench.node._report()
    assert level == DiagnosticStatus.WARN and MSG_MOUNTING in message
    assert values['mounting'] != 'consistent'
    grown = [key for key in values if key.startswith('mounting ') and key.endswith('(sets)')
             and values[key] > before[key]]
    assert grown, values


def run_nodes(rotations, samples=300):
    """Run SimNode and EstimatorNode in one process; return {stamp ns: Inclination}."""
    rotation_parameters = [Parameter(f'{source}_rotation', value=rotations.get(source, [0.0] * 3))
                           for source in SENSORS]
    with private_domain() as domain:
        context = Context()
        rclpy.init(context=context, domain_id=domain)
        executor = SingleThreadedExecutor(context=context)
        try:
            estimator = EstimatorNode(context=context, parameter_overrides=rotation_parameters)
            listener = Node('listener', namespace='vdi', context=context)
            received = []
            listener.create_subscription(Inclination, 'inclination', received.append,
                                         QoSProfile(depth=10000))
            # Paused until matched, so that both runs start with sample 0.
            sim = SimNode(context=context, parameter_overrides=rotation_parameters + [
                Parameter('publish_clock', value=True), Parameter('real_time_factor', value=1.0),
                Parameter('seed', value=3), Parameter('paused', value=True)])
            for node in (estimator, listener, sim):
                executor.add_node(node)
            subscriptions = estimator._subscriptions_by_source.values()
            spin_until(executor, lambda: all(s.get_publisher_count() for s in subscriptions)
                       and estimator._publisher.get_subscription_count(), 15.0)
            assert sim.set_parameters([Parameter('paused', value=False)])[0].successful
            assert spin_until(executor, lambda: len(received) >= samples, 60.0)
        finally:
            for node in executor.get_nodes():
                node.destroy_node()
            executor.shutdown()
            context.try_shutdown()
    return {m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec: m for m in received}


def spin_until(executor, condition, timeout):
    """Spin until condition() holds; return whether it did within timeout s."""
    deadline = time.monotonic() + timeout
    while not condition():
        if time.monotonic() > deadline:
            return False
        executor.spin_once(timeout_sec=0.01)
    return True


def test_sim_and_estimator_with_the_same_rotations_equal_the_unrotated_run():
    plain = run_nodes({})
    for rotations in acceptance_sets(3, seed=21):
        rotated = run_nodes(rotations)
        common = sorted(set(plain) & set(rotated))
        assert len(common) >= 300 and min(common) == min(plain) == min(rotated)
        for stamp in common:
            np.testing.assert_allclose(
                [getattr(rotated[stamp], name) for name in FIELDS],
                [getattr(plain[stamp], name) for name in FIELDS], rtol=1e-9, atol=1e-11)
            np.testing.assert_allclose(
                [getattr(rotated[stamp], name) for name in TILT_FIELDS],
                [getattr(plain[stamp], name) for name in TILT_FIELDS], atol=TILT_TOLERANCE)
            assert rotated[stamp].status == plain[stamp].status
