"""The vdi_controller node with axes 2: two_axis_inclination -> two_axis_effort, safe states."""

import math
import time

from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
import pytest
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter as RosParameter
from std_msgs.msg import Float64MultiArray
from std_srvs.srv import Trigger
from vdi_common.parameters import ParameterError
from vdi_controller.controller_node import ControllerNode
from vdi_controller.presets import PRESETS
from vdi_controller.two_axis import TwoAxisTorqueController
from vdi_estimator.two_axis import TwoAxisEstimate
from vdi_msgs.msg import ControllerState, EffortCommand, TwoAxisEffort, TwoAxisInclination

WAIT = 15.0
T0 = 100.0
DT = 0.01
QUIET = ('input_timeout', 30.0)


def stamp_of(t):
    nanoseconds = round(t * 1e9)
    return Time(sec=nanoseconds // 10**9, nanosec=nanoseconds % 10**9)


def seconds(stamp):
    return stamp.sec + stamp.nanosec * 1e-9


def two_axis_inclination(t, roll, pitch, roll_rate=0.0, pitch_rate=0.0, g_tilde=9.81,
                         status=TwoAxisInclination.STATUS_OK, message=''):
    """Return a TwoAxisInclination at time t with a DEA that gives these angles."""
    msg = TwoAxisInclination(status=status, status_message=message, roll=roll, pitch=pitch,
                             roll_rate=roll_rate, pitch_rate=pitch_rate, g_tilde=g_tilde,
                             covariance=[1e-6, 0.0, 0.0, 1e-6])
    msg.dea.x = -math.sin(pitch)
    msg.dea.y = math.sin(roll) * math.cos(pitch)
    msg.dea.z = math.cos(roll) * math.cos(pitch)
    msg.header.stamp = stamp_of(t)
    msg.header.frame_id = 'vdi_body'
    return msg


def swaying(k):
    """Return the k-th sample of a decaying 3-D sway at 100 Hz from T0."""
    s = k * DT
    decay = math.exp(-s)
    return two_axis_inclination(T0 + s, 0.1 * decay * math.cos(3 * s),
                                0.14 * decay * math.sin(2 * s + 0.5),
                                0.1 * decay * (-math.cos(3 * s) - 3 * math.sin(3 * s)),
                                0.14 * decay * (2 * math.cos(2 * s + 0.5)
                                                - math.sin(2 * s + 0.5)), 9.81 + 0.3 * s)


def estimate_of(msg):
    """Return the TwoAxisEstimate the pure controller gets for msg."""
    return TwoAxisEstimate(msg.status, msg.status_message, (msg.dea.x, msg.dea.y, msg.dea.z),
                           msg.roll, msg.pitch, msg.roll_rate, msg.pitch_rate, msg.g_tilde,
                           tuple(msg.covariance))


class Rig:
    """The node with axes 2 and a probe that feeds two_axis_inclination and records."""

    def __init__(self, context, overrides=()):
        self.node = ControllerNode(context=context, parameter_overrides=[
            RosParameter(name, value=value) for name, value in (('axes', 2), *overrides)])
        self.probe = Node('controller_probe', context=context)
        self.publisher = self.probe.create_publisher(TwoAxisInclination,
                                                     '/vdi/two_axis_inclination', 10)
        self.efforts, self.planar, self.forwarded, self.diagnostics = [], [], [], []
        self.probe.create_subscription(TwoAxisEffort, '/vdi/two_axis_effort',
                                       self.efforts.append, 1000)
        self.probe.create_subscription(EffortCommand, '/vdi/effort', self.planar.append, 10)
        self.probe.create_subscription(ControllerState, '/vdi/controller/state',
                                       self.planar.append, 10)
        self.probe.create_subscription(Float64MultiArray, '/forward', self.forwarded.append,
                                       1000)
        self.probe.create_subscription(DiagnosticArray, '/diagnostics',
                                       self.diagnostics.append, 10)
        self.reset_client = self.probe.create_client(Trigger, '/vdi/controller/reset')
        self.executor = SingleThreadedExecutor(context=context)
        self.executor.add_node(self.node)
        self.executor.add_node(self.probe)
        assert self.spin_until(lambda: self.publisher.get_subscription_count() > 0)

    def spin_until(self, predicate, timeout=WAIT):
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline and not predicate():
            self.executor.spin_once(timeout_sec=0.02)
        return predicate()

    def send(self, msg):
        """Publish msg and wait for its answer; return the answering TwoAxisEffort."""
        count = len(self.efforts)
        self.publisher.publish(msg)
        assert self.spin_until(lambda: len(self.efforts) > count)
        return self.efforts[-1]

    def status(self):
        name = self.node.get_fully_qualified_name()
        for array in reversed(self.diagnostics):
            for status in array.status:
                if status.name == name:
                    return status, {v.key: v.value for v in status.values}
        return None

    def close(self):
        self.executor.remove_node(self.node)
        self.executor.remove_node(self.probe)
        self.node.destroy_node()
        self.probe.destroy_node()
        self.executor.shutdown()


@pytest.fixture
def rig_factory(context):
    rigs = []

    def make(overrides=()):
        rigs.append(Rig(context, overrides))
        return rigs[-1]
    yield make
    for rig in rigs:
        rig.close()


def test_answers_are_the_pure_two_axis_law(rig_factory):
    rig = rig_factory([QUIET, ('forward_command_topic', '/forward')])
    pure = TwoAxisTorqueController(**PRESETS['torque'])
    for k in range(120):
        msg = swaying(k)
        answer = rig.send(msg)
        expected = pure.update(seconds(msg.header.stamp), estimate_of(msg))
        assert answer.header.stamp == msg.header.stamp
        assert (answer.roll, answer.pitch) == expected.effort, f'sample {k}'
    assert rig.spin_until(lambda: len(rig.forwarded) >= 120)
    assert [tuple(m.data) for m in rig.forwarded[-3:]] == \
        [(e.roll, e.pitch) for e in rig.efforts[-3:]]
    # Both axes were driven, and the adaptation ran (theta_hat moved from 0).
    assert max(abs(e.roll) for e in rig.efforts) > 10.0
    assert max(abs(e.pitch) for e in rig.efforts) > 10.0
    assert any(v != 0.0 for v in pure.axes[0].theta_hat)
    # Nothing on the one-axis topics.
    rig.spin_until(lambda: False, 0.2)
    assert rig.planar == []


def test_invalid_input_repeats_the_last_effort_and_limits_hold(rig_factory):
    rig = rig_factory([QUIET, ('effort_limit', 50.0),
                       ('theta_hat_initial', [2.0, 100.0, 150.0])])
    first = rig.send(two_axis_inclination(T0, 0.3, -0.2))
    # The gravity term m r_C g~ sin(angle) alone is about 100 * 9.81 * 0.2 = 196 N m, beyond
    # 50 N m: each axis is limited.
    assert (first.roll, first.pitch) == (-50.0, 50.0)
    invalid = rig.send(two_axis_inclination(T0 + DT, math.nan, math.nan,
                                            status=TwoAxisInclination.STATUS_INVALID,
                                            message='free fall'))
    assert (invalid.roll, invalid.pitch) == (first.roll, first.pitch)
    assert invalid.header.stamp == stamp_of(T0 + DT)


def test_fallen_when_either_axis_is_beyond_max_inclination_until_reset(rig_factory):
    rig = rig_factory([QUIET])
    rig.send(two_axis_inclination(T0, 0.05, 0.02))
    fallen = rig.send(two_axis_inclination(T0 + DT, 1.25, 0.0))   # max_inclination 1.2
    assert (fallen.roll, fallen.pitch) == (0.0, 0.0)
    again = rig.send(two_axis_inclination(T0 + 2 * DT, 0.05, 0.02))
    assert (again.roll, again.pitch) == (0.0, 0.0)

    def fallen_reported():
        report = rig.status()
        return report is not None and report[0].level == DiagnosticStatus.ERROR and \
            report[1]['status'] == 'FALLEN'
    assert rig.spin_until(fallen_reported)
    future = rig.reset_client.call_async(Trigger.Request())
    assert rig.spin_until(future.done) and 'FALLEN cleared' in future.result().message
    back = rig.send(two_axis_inclination(T0 + 3 * DT, 0.05, 0.02))
    assert back.roll < 0.0 and back.pitch < 0.0


def test_watchdog_zeroes_the_effort_when_input_stops(rig_factory):
    rig = rig_factory([('input_timeout', 0.2)])
    active = rig.send(two_axis_inclination(T0, 0.05, 0.05))
    assert active.roll != 0.0
    assert rig.spin_until(lambda: (rig.efforts[-1].roll, rig.efforts[-1].pitch) == (0.0, 0.0))

    def stale():
        report = rig.status()
        return report is not None and report[1]['status'] == 'STALE_INPUT'
    assert rig.spin_until(stale)


def test_axes_two_needs_torque_mode(context):
    with pytest.raises(ParameterError, match='axes 2 runs the torque law only'):
        ControllerNode(context=context, parameter_overrides=[
            RosParameter('axes', value=2), RosParameter('mode', value='acceleration')])
