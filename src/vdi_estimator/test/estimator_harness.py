"""Test harness of the estimator node: the node and a tester node in one process and domain."""

import math
import random
import time

from diagnostic_msgs.msg import DiagnosticArray
import numpy as np
import pytest
import rclpy
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import QoSProfile
from sensor_msgs.msg import Imu
from std_srvs.srv import Trigger
from vdi_estimator.estimator_node import EstimatorNode, TOPICS
from vdi_msgs.msg import Inclination
from vdi_sim.sensors import Geometry, specific_forces

FRAMES = {'front': 'vdi_front', 'rear': 'vdi_rear', 'gyro': 'vdi_gyro'}
ACCEL_SIGMA = 0.011    # m/s^2, ADXL213 at 100 Hz
GYRO_SIGMA = 1.85e-3   # rad/s, ADXRS450 at 100 Hz
PERIOD = 0.01          # s between samples
START = 1000.0         # s, the stamp of sample 0 (far in the past of the wall clock)


def stamp_seconds(stamp):
    """Return a builtin_interfaces/Time in seconds, computed as the node does."""
    return stamp.sec + stamp.nanosec * 1e-9


class Sample:
    """One sample of the sensor set: readings, variances (per axis) and frame ids."""

    def __init__(self, t, front, rear, gyro_rate, accel_variance=ACCEL_SIGMA ** 2,
                 gyro_variance=GYRO_SIGMA ** 2):
        self.t = t
        self.front = [float(v) for v in front]
        self.rear = [float(v) for v in rear]
        self.gyro_rate = float(gyro_rate)
        self.front_covariance = [accel_variance] * 3
        self.rear_covariance = [accel_variance] * 3
        self.gyro_covariance = [gyro_variance] * 3
        self.frames = dict(FRAMES)

    def stamp(self):
        """Return the header stamp of this sample's messages."""
        return rclpy.time.Time(nanoseconds=round(self.t * 1e9)).to_msg()

    def messages(self):
        """Return {source: Imu} for this sample, as a driver following ros-api.md sends them."""
        stamp = self.stamp()
        out = {}
        for source in ('front', 'rear', 'gyro'):
            msg = Imu()
            msg.header.stamp = stamp
            msg.header.frame_id = self.frames[source]
            msg.orientation_covariance[0] = -1.0
            if source == 'gyro':
                msg.angular_velocity.y = self.gyro_rate
                msg.angular_velocity_covariance = _diagonal_matrix(self.gyro_covariance)
                msg.linear_acceleration_covariance[0] = -1.0
            else:
                reading = self.front if source == 'front' else self.rear
                covariance = self.front_covariance if source == 'front' else self.rear_covariance
                (msg.linear_acceleration.x, msg.linear_acceleration.y,
                 msg.linear_acceleration.z) = reading
                msg.linear_acceleration_covariance = _diagonal_matrix(covariance)
                msg.angular_velocity_covariance[0] = -1.0
            out[source] = msg
        return out


def _diagonal_matrix(diagonal):
    matrix = np.zeros(9)
    matrix[[0, 4, 8]] = diagonal
    return matrix


def sway(n, rng, start=START, amplitude=0.1, frequency=0.5, tilt=0.0, gyro_bias=0.0,
         front_bias=(0.0, 0.0, 0.0), rear_bias=(0.0, 0.0, 0.0), base_acceleration=0.0):
    """Return n noisy samples of a body swaying beta = tilt + amplitude sin(2 pi f t), 100 Hz."""
    t = start + PERIOD * np.arange(n)
    w = 2.0 * math.pi * frequency
    phase = w * (t - START)   # continuous over successive calls
    beta = tilt + amplitude * np.sin(phase)
    omega = amplitude * w * np.cos(phase)
    omega_dot = -amplitude * w * w * np.sin(phase)
    front, rear = specific_forces(Geometry(), 9.81, beta, omega, omega_dot, base_acceleration,
                                  0.0)
    front = front + front_bias + ACCEL_SIGMA * rng.standard_normal((n, 3))
    rear = rear + rear_bias + ACCEL_SIGMA * rng.standard_normal((n, 3))
    gyro = omega + gyro_bias + GYRO_SIGMA * rng.standard_normal(n)
    return [Sample(*row) for row in zip(t, front, rear, gyro)]


class Bench:
    """EstimatorNode plus a tester node that feeds it and records what it publishes."""

    def __init__(self, overrides=()):
        self.context = Context()
        rclpy.init(context=self.context, domain_id=random.randint(150, 230))
        self.node = EstimatorNode(context=self.context, parameter_overrides=[
            Parameter(name, value=value) for name, value in overrides])
        self.tester = Node('estimator_tester', namespace='vdi', context=self.context)
        self.publishers = {source: self.tester.create_publisher(Imu, topic, 10)
                           for source, topic in TOPICS.items()}
        self.rng = np.random.default_rng(6)
        self.next_stamp = START
        self.inclinations = []
        self.diagnostics = []
        self.tester.create_subscription(Inclination, 'inclination', self.inclinations.append,
                                        QoSProfile(depth=100000))
        self.tester.create_subscription(DiagnosticArray, '/diagnostics',
                                        self._on_diagnostics, 100)
        self.clients = {kind: self.tester.create_client(Trigger, f'estimator/calibrate_{kind}')
                        for kind in ('gyro', 'accelerometers')}
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.executor.add_node(self.tester)
        self.spin_until(self._connected, 15.0, 'discovery')

    def _connected(self):
        return (all(p.get_subscription_count() for p in self.publishers.values())
                and self.node._publisher.get_subscription_count()
                and all(c.service_is_ready() for c in self.clients.values()))

    def _on_diagnostics(self, array):
        for status in array.status:
            if status.name == '/vdi/vdi_estimator':
                self.diagnostics.append(status)

    def close(self):
        self.executor.shutdown()
        self.node.destroy_node()
        self.tester.destroy_node()
        self.context.try_shutdown()

    def spin_until(self, condition, timeout, what):
        """Spin until condition() is true; fail the test after timeout s."""
        deadline = time.monotonic() + timeout
        while not condition():
            if time.monotonic() > deadline:
                pytest.fail(f'timed out after {timeout} s waiting for {what}')
            self.executor.spin_once(timeout_sec=0.01)

    def spin_for(self, duration):
        deadline = time.monotonic() + duration
        while time.monotonic() < deadline:
            self.executor.spin_once(timeout_sec=0.01)

    def samples(self, n, **sway_options):
        """Return the next n samples of a swaying body, stamped after the previous ones."""
        out = sway(n, self.rng, start=self.next_stamp, **sway_options)
        self.next_stamp += n * PERIOD
        return out

    def publish(self, sample, sources=('front', 'rear', 'gyro')):
        messages = sample.messages()
        for source in sources:
            self.publishers[source].publish(messages[source])

    def feed(self, samples, sources=('front', 'rear', 'gyro'), lagging=False, timeout=10.0):
        """
        Publish samples one at a time, waiting for the inclination of each.

        With lagging, inclinations may come later than their sample (a set waiting for its
        gyro): wait for the node to receive each sample, and for the last inclination at the end.
        """
        for sample in samples:
            if lagging:
                self.deliver(sample, sources, timeout)
            else:
                self.publish(sample, sources)
                self.wait_for_inclination(sample, timeout)
        if lagging and samples:
            self.wait_for_inclination(samples[-1], timeout)

    def deliver(self, sample, sources=('front', 'rear', 'gyro'), timeout=10.0):
        """Publish a sample and wait until the node has received it."""
        received = self.received() + len(sources)
        self.publish(sample, sources)
        self.spin_until(lambda: self.received() >= received, timeout,
                        f'the node to receive the sample at {sample.t}')

    def received(self):
        """Return how many input messages the node has received."""
        return sum(self.node._activity.counts['received', source] for source in TOPICS)

    def wait_for_inclination(self, sample, timeout=10.0):
        stamp = sample.stamp()
        self.spin_until(lambda: self.inclinations and self.inclinations[-1].header.stamp == stamp,
                        timeout, f'the inclination of the sample at {sample.t}')

    def next_diagnostics(self, timeout=5.0):
        """Return the first /diagnostics status of the node published from now on."""
        count = len(self.diagnostics)
        self.spin_until(lambda: len(self.diagnostics) > count, timeout, '/diagnostics')
        status = self.diagnostics[-1]
        return status, {kv.key: kv.value for kv in status.values}

    def call(self, kind, samples=None, sources=('front', 'rear', 'gyro'), timeout=30.0):
        """Call a calibration service, feeding samples (an iterator) until it answers."""
        future = self.clients[kind].call_async(Trigger.Request())
        deadline = time.monotonic() + timeout
        while not future.done():
            if time.monotonic() > deadline:
                pytest.fail(f'calibrate_{kind} did not answer within {timeout} s')
            if samples is None or self.node._calibration is None:
                self.executor.spin_once(timeout_sec=0.01)
            else:
                self.deliver(next(samples), sources)
        return future.result()
