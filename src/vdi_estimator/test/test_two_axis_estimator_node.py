"""The vdi_estimator node with axes 2, fed by the MuJoCo sim: two_axis_inclination and fallback."""

import math
import random
import time

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
import numpy as np
import pytest
import rclpy
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import QoSProfile
from sensor_msgs.msg import Imu
from vdi_estimator.estimator_node import EstimatorNode
from vdi_estimator.two_axis import MSG_NO_LEFT, TwoAxisClosedForm
from vdi_msgs.msg import Inclination, TwoAxisEffort, TwoAxisInclination
from vdi_sim.sim_node import SimNode

DEEP = QoSProfile(depth=100000)
IMU_TOPICS = ('imu/front', 'imu/rear', 'imu/left', 'gyro')
SHIP = {'base_profile': 'sine', 'base_amplitude': 1.5, 'base_period': 5.0,
        'heave_amplitude': 1.0, 'heave_period': 4.0, 'sway_amplitude': 1.0, 'sway_period': 7.0}
SAMPLES = 400
L, D, W = 2.0, 0.25, 0.25
SIGMA_A = 1.57e-3 * math.sqrt(50.0)   # m/s^2 per sample, the sim's default at 100 Hz


def stamp_ns(msg):
    return msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec


def vector(v):
    return (v.x, v.y, v.z)


class Loop:
    """SimNode, EstimatorNode (axes 2) and a recorder that holds the body up in lockstep."""

    def __init__(self, sim_parameters, estimator_parameters=()):
        self.context = Context()
        rclpy.init(context=self.context, domain_id=random.randint(150, 230))
        namespace = ['--ros-args', '-r', '__ns:=/two_axis_' + str(random.getrandbits(32))]
        self.sim = SimNode(context=self.context, cli_args=namespace, parameter_overrides=[
            Parameter(name, value=value) for name, value in sim_parameters.items()])
        self.estimator = EstimatorNode(
            context=self.context, cli_args=namespace, parameter_overrides=[
                Parameter(name, value=value)
                for name, value in dict(estimator_parameters, axes=2).items()])
        self.node = Node('recorder', context=self.context, cli_args=namespace)
        self.messages = {topic: [] for topic in (*IMU_TOPICS, 'two_axis_truth', 'truth',
                                                 'two_axis_inclination', 'inclination')}
        for topic in IMU_TOPICS:
            self.node.create_subscription(Imu, topic, self.messages[topic].append, DEEP)
        self.node.create_subscription(Inclination, 'inclination',
                                      self.messages['inclination'].append, DEEP)
        self.node.create_subscription(TwoAxisInclination, 'two_axis_inclination',
                                      self.messages['two_axis_inclination'].append, DEEP)
        self.node.create_subscription(TwoAxisInclination, 'two_axis_truth', self._on_truth,
                                      DEEP)
        self.diagnostics = []
        self.node.create_subscription(DiagnosticArray, '/diagnostics', self.diagnostics.append,
                                      100)
        self.effort = self.node.create_publisher(TwoAxisEffort, 'two_axis_effort', 10)
        self.executor = SingleThreadedExecutor(context=self.context)
        for node in (self.sim, self.estimator, self.node):
            self.executor.add_node(node)

    def _on_truth(self, msg):
        # A PD on the true angles (m r_C g = 1042 N m/rad): the body stays near upright.
        self.messages['two_axis_truth'].append(msg)
        answer = TwoAxisEffort(roll=-1500.0 * msg.roll - 400.0 * msg.roll_rate,
                               pitch=-1500.0 * msg.pitch - 400.0 * msg.pitch_rate)
        answer.header.stamp = msg.header.stamp
        self.effort.publish(answer)

    def spin_until(self, predicate, timeout):
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline and not predicate():
            self.executor.spin_once(timeout_sec=0.05)
        return predicate()

    def estimator_status(self):
        """Return the latest (DiagnosticStatus, {key: value}) of the estimator, or None."""
        name = self.estimator.get_fully_qualified_name()
        for array in reversed(self.diagnostics):
            for status in array.status:
                if status.name == name:
                    return status, {value.key: value.value for value in status.values}
        return None

    def close(self):
        for node in (self.sim, self.estimator, self.node):
            self.executor.remove_node(node)
            node.destroy_node()
        self.executor.shutdown()
        self.context.try_shutdown()


@pytest.fixture
def loops():
    made = []

    def make(*args):
        made.append(Loop(*args))
        return made[-1]
    yield make
    for loop in made:
        loop.close()


def pure_two_axis(loop, with_left=True):
    """Return the pure closed form's estimates of the recorded readings, by stamp."""
    by_stamp = {topic: {stamp_ns(m): m for m in loop.messages[topic]} for topic in IMU_TOPICS}
    estimator = TwoAxisClosedForm((L, D), W)
    out = {}
    for stamp in sorted(by_stamp['imu/front']):
        front = by_stamp['imu/front'][stamp]
        gyro = by_stamp['gyro'][stamp]
        left = vector(by_stamp['imu/left'][stamp].linear_acceleration) if with_left else None
        out[stamp] = estimator.update(
            front.header.stamp.sec + front.header.stamp.nanosec * 1e-9,   # as the node does
            vector(front.linear_acceleration),
            vector(by_stamp['imu/rear'][stamp].linear_acceleration), left,
            vector(gyro.angular_velocity), front.linear_acceleration_covariance[0],
            gyro.angular_velocity_covariance[0])
    return out


def test_two_axis_inclination_is_the_closed_form_and_meets_its_noise(loops):
    # Faster than real time: stamps are sim time, which the estimator's clock follows (with
    # wall-clock stamps it would reject each one more than max_future ahead of its clock).
    loop = loops({**SHIP, 'backend': 'mujoco', 'lockstep': True, 'real_time_factor': 0.0,
                  'publish_clock': True, 'initial_roll': math.radians(6.0),
                  'initial_beta': math.radians(8.0), 'seed': 11},
                 {'actuation': 'none', 'use_sim_time': True})
    assert loop.spin_until(lambda: len(loop.messages['two_axis_inclination']) >= SAMPLES, 90.0)
    loop.sim.set_parameters([Parameter('paused', value=True)])
    assert loop.spin_until(lambda: all(len(loop.messages[topic]) >= SAMPLES
                                       for topic in IMU_TOPICS), 10.0)
    expected = pure_two_axis(loop)
    truth = {stamp_ns(m): m for m in loop.messages['two_axis_truth']}
    inclination_stamps = [stamp_ns(m) for m in loop.messages['inclination']]
    messages = loop.messages['two_axis_inclination'][:SAMPLES]
    assert [stamp_ns(m) for m in messages] == inclination_stamps[:SAMPLES]
    errors = []
    for msg in messages:
        estimate = expected[stamp_ns(msg)]
        assert (msg.status, msg.status_message) == (TwoAxisInclination.STATUS_OK, '')
        assert (msg.roll, msg.pitch, msg.roll_rate, msg.pitch_rate, msg.g_tilde) == (
            estimate.roll, estimate.pitch, estimate.roll_rate, estimate.pitch_rate,
            estimate.g_tilde)
        assert vector(msg.dea) == estimate.dea and tuple(msg.covariance) == estimate.covariance
        assert msg.header.frame_id == 'vdi_body'
        true = truth[stamp_ns(msg)]
        errors.append((msg.roll - true.roll, msg.pitch - true.pitch))
    # Against the truth: section 9's noise near upright, sigma_a sqrt(1/2 + 3/2 (l/w)^2) / g~
    # for roll and section 3's sigma_a sqrt(1/2 + 2 (l/d)^2) / g~ for pitch (g~ ~ 9.81: the
    # heave of 1 m/s^2 moves it by 10 %, the RMS of 1/g~ by 0.3 %); the RMS of 400 samples is
    # within 1/sqrt(800) = 3.5 % of sigma (1 sd): 15 % is 4 sd.
    rms = np.sqrt(np.mean(np.square(errors), axis=0))
    sigma_roll = SIGMA_A * math.sqrt(0.5 + 1.5 * (L / W) ** 2) / 9.81
    sigma_pitch = SIGMA_A * math.sqrt(0.5 + 2.0 * (L / D) ** 2) / 9.81
    assert rms == pytest.approx((sigma_roll, sigma_pitch), rel=0.15)
    # The body moved in both axes on a base moving in 3-D.
    rolls = [m.roll for m in loop.messages['two_axis_truth'][:SAMPLES]]
    assert max(rolls) - min(rolls) > math.radians(4.0)


def test_without_imu_left_the_roll_acceleration_comes_from_the_gyro_and_is_reported(loops):
    # The builtin (planar) sim publishes no imu/left: sets are not held back, DEGRADED.
    loop = loops({'lockstep': False, 'real_time_factor': 1.0, 'initial_beta': 0.0},
                 {'actuation': 'none'})

    def warned():
        report = loop.estimator_status()
        return report is not None and report[0].level == DiagnosticStatus.WARN and \
            int(report[1]['two-axis sets without LEFT']) > 0
    assert loop.spin_until(warned, 30.0)
    status, values = loop.estimator_status()
    assert status.message == f'two-axis DEGRADED: {MSG_NO_LEFT}'
    assert values['two-axis status'] == 'DEGRADED' and values['imu/left publishers'] == '0'
    loop.sim.set_parameters([Parameter('paused', value=True)])
    time.sleep(0.2)
    loop.spin_until(lambda: False, 0.5)
    messages = loop.messages['two_axis_inclination']
    assert len(messages) >= 50
    # Every set that has its inclination has its two-axis inclination: none waits for LEFT.
    stamps = [stamp_ns(m) for m in messages]
    assert stamps == [stamp_ns(m) for m in loop.messages['inclination']][:len(stamps)]
    assert len(loop.messages['inclination']) - len(stamps) <= 1
    expected = pure_two_axis(loop, with_left=False)
    for msg in messages:
        estimate = expected[stamp_ns(msg)]
        assert (msg.status, msg.status_message) == (estimate.status, estimate.message)
        if msg.status != TwoAxisInclination.STATUS_INVALID:
            assert (msg.roll, msg.pitch) == (estimate.roll, estimate.pitch)
    assert {m.status for m in messages[1:]} == {TwoAxisInclination.STATUS_DEGRADED}
