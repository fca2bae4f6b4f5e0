"""The vdi_controller node against ros-api.md: answers, safe states, parameters, config."""

import math
import os
import pathlib
import random
import signal
import statistics
import subprocess
import time

from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
import pytest
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter as RosParameter
from rclpy.parameter_client import AsyncParameterClient
from rosgraph_msgs.msg import Clock
from std_msgs.msg import Float64MultiArray
from std_srvs.srv import Trigger
from vdi_common.parameters import ParameterError
from vdi_controller.adaptive import make_controller
from vdi_controller.controller_node import ControllerNode
from vdi_estimator.estimate import Estimate
from vdi_msgs.msg import ControllerState, EffortCommand, Inclination
import yaml

CONFIG = pathlib.Path(__file__).resolve().parents[3] / 'config'
# Functional time-outs only (nothing is timed tightly): the machine is shared.
WAIT = 15.0
T0 = 100.0
DT = 0.01
# The presets as config/vdi.yaml documents them (written out: a change must change this too).
TORQUE_PRESET = {
    'alpha': 4.0, 'k': 2.0, 'gamma': [1000.0] * 3, 'theta_hat_initial': [0.0] * 3,
    'theta_hat_min': [0.0] * 3, 'theta_hat_max': [100.0, 1000.0, 2000.0],
    'effort_limit': 1000.0, 'max_inclination': 1.2,
}
ACCELERATION_PRESET = {
    'alpha': 1.0, 'k': 4.0, 'gamma': [25.0] * 4, 'theta_hat_initial': [0.0] * 4,
    'theta_hat_min': [0.0] * 4, 'theta_hat_max': [50.0, 500.0, 1000.0, 1000.0],
    'effort_limit': 5000.0, 'max_inclination': 1.3,
}
RCLPY_PARAMETERS = ('use_sim_time', 'start_type_description_service')
QUIET = ('input_timeout', 30.0)   # no STALE_INPUT in tests that are not about it


def stamp_of(t):
    """Return the stamp of time t (s)."""
    nanoseconds = round(t * 1e9)
    return Time(sec=nanoseconds // 10**9, nanosec=nanoseconds % 10**9)


def seconds(stamp):
    """Return a stamp in seconds, as the node converts it."""
    return stamp.sec + stamp.nanosec * 1e-9


def inclination(t, theta=0.05, theta_dot=0.0, phi=0.0, status=Inclination.STATUS_OK,
                message='', beta=None):
    """Return an Inclination at time t; g_tilde and beta follow from phi unless beta is given."""
    msg = Inclination(status=status, status_message=message, theta=theta, theta_dot=theta_dot,
                      theta_ddot=0.0, g_tilde=9.81 / math.cos(phi), phi=phi,
                      beta=theta + phi if beta is None else beta, theta_variance=1e-6,
                      theta_dot_variance=1e-6, g_tilde_variance=1e-4)
    msg.header.stamp = stamp_of(t)
    msg.header.frame_id = 'vdi_body'
    return msg


def estimate_of(msg):
    """Return the Estimate the pure controller gets for msg."""
    return Estimate(msg.status, msg.status_message, msg.theta, msg.theta_dot, msg.theta_ddot,
                    msg.g_tilde, msg.phi, msg.beta, msg.theta_variance,
                    msg.theta_dot_variance, msg.g_tilde_variance, msg.beta_variance)


def swaying(k, phi=0.0):
    """Return the k-th inclination of a decaying sway sampled at 100 Hz from T0."""
    s = k * DT
    theta = 0.2 * math.exp(-s) * math.cos(3 * s)
    theta_dot = 0.2 * math.exp(-s) * (-math.cos(3 * s) - 3 * math.sin(3 * s))
    return inclination(T0 + s, theta, theta_dot, phi)


class Rig:
    """The node under test and a probe node that feeds it and records what it publishes."""

    def __init__(self, context, overrides=(), cli_args=None, forward_topic=None):
        self.node = ControllerNode(
            context=context, cli_args=cli_args,
            parameter_overrides=[RosParameter(name, value=value) for name, value in overrides])
        self.probe = Node('controller_probe', context=context)
        self.publisher = self.probe.create_publisher(Inclination, '/vdi/inclination', 10)
        self.clock = self.probe.create_publisher(Clock, '/clock', 10)
        self.efforts, self.states, self.forwarded, self.diagnostics = [], [], [], []
        self.probe.create_subscription(EffortCommand, '/vdi/effort', self.efforts.append, 100)
        self.probe.create_subscription(ControllerState, '/vdi/controller/state',
                                       self.states.append, 100)
        self.probe.create_subscription(DiagnosticArray, '/diagnostics',
                                       self.diagnostics.append, 10)
        if forward_topic:
            self.probe.create_subscription(Float64MultiArray, forward_topic,
                                           self.forwarded.append, 100)
        self.reset_client = self.probe.create_client(Trigger, '/vdi/controller/reset')
        self.executor = SingleThreadedExecutor(context=context)
        self.executor.add_node(self.node)
        self.executor.add_node(self.probe)

    def close(self):
        self.executor.shutdown()
        self.node.destroy_node()
        self.probe.destroy_node()

    def spin_until(self, condition, what, timeout=WAIT):
        deadline = time.monotonic() + timeout
        while not condition():
            if time.monotonic() > deadline:
                pytest.fail(f'no {what} within {timeout} s')
            self.executor.spin_once(timeout_sec=0.01)

    def spin_for(self, duration):
        deadline = time.monotonic() + duration
        while time.monotonic() < deadline:
            self.executor.spin_once(timeout_sec=0.01)

    def connect(self):
        """Wait for discovery, get one answer through, then reset the controller."""
        self.spin_until(lambda: self.probe.count_subscribers('/vdi/inclination') and
                        self.probe.count_publishers('/vdi/effort') and
                        self.probe.count_publishers('/vdi/controller/state') and
                        self.reset_client.service_is_ready(), 'discovery')
        deadline = time.monotonic() + WAIT
        # The first messages can be lost before best-effort endpoints have matched.
        while not (self.efforts and self.states):
            if time.monotonic() > deadline:
                pytest.fail('the controller answered no inclination')
            self.publisher.publish(inclination(T0 - 1.0, theta=0.0))
            self.spin_for(0.2)
        self.reset()
        self.spin_for(0.2)
        self.clear()

    def clear(self):
        for received in (self.efforts, self.states, self.forwarded, self.diagnostics):
            received.clear()

    def send(self, msg):
        self.publisher.publish(msg)

    def answer(self, msg):
        """Send msg and return the (effort, state) stamped with its stamp."""
        stamp = msg.header.stamp
        efforts, states = len(self.efforts), len(self.states)

        def answers():
            return ([e for e in self.efforts[efforts:] if e.header.stamp == stamp],
                    [s for s in self.states[states:] if s.header.stamp == stamp])

        self.send(msg)
        self.spin_until(lambda: all(answers()), f'answer to the inclination at {seconds(stamp)}')
        (effort,), (state,) = answers()
        return effort, state

    def reset(self):
        future = self.reset_client.call_async(Trigger.Request())
        self.spin_until(future.done, 'controller/reset response')
        return future.result()

    def set_remotely(self, parameters):
        """Set parameters through the parameter service, as 'ros2 param set' does."""
        client = AsyncParameterClient(self.probe, '/vdi/vdi_controller')
        self.spin_until(client.services_are_ready, 'parameter services')
        future = client.set_parameters(parameters)
        self.spin_until(future.done, 'set_parameters response')
        return future.result().results

    def parameter(self, name):
        return self.node.get_parameter(name).value


@pytest.fixture
def make_rig(context):
    rigs = []

    def make(*args, **kwargs):
        rigs.append(Rig(context, *args, **kwargs))
        return rigs[-1]

    yield make
    for rig in rigs:
        rig.close()


def assert_answer_equals(effort, state, output, mode_code):
    assert effort.mode == state.mode == mode_code
    assert effort.effort == state.effort == output.effort
    assert state.status == output.status
    assert state.error == output.error
    assert state.filtered_error == output.filtered_error
    assert list(state.theta_hat) == list(output.theta_hat)
    assert state.effort_unsaturated == output.effort_unsaturated
    assert state.saturated == output.saturated


# Answers.

@pytest.mark.parametrize('mode,overrides,phi', [
    ('torque', {'effort_limit': 150.0}, 0.0),
    ('acceleration', {'acceleration_target': 'dea'}, 0.1),
    ('acceleration', {'acceleration_target': 'upright', 'effort_limit': 1.0}, 0.1),
])
def test_efforts_equal_the_pure_controller_with_the_inclination_stamps(
        make_rig, mode, overrides, phi):
    rig = make_rig([('mode', mode), QUIET, *overrides.items()])
    rig.connect()
    preset = TORQUE_PRESET if mode == 'torque' else ACCELERATION_PRESET
    pure = make_controller(mode, **{**preset, **overrides},
                           **({'gravity': 9.81} if mode == 'acceleration' else {}))
    sequence = [swaying(k, phi) for k in range(60)]
    sequence[10].status = Inclination.STATUS_DEGRADED     # acted on
    sequence[20] = inclination(seconds(sequence[20].header.stamp), theta=math.nan,
                               status=Inclination.STATUS_INVALID, message='free fall')
    answered = []
    for msg in sequence:
        output = pure.update(seconds(msg.header.stamp), estimate_of(msg))
        if msg.status == Inclination.STATUS_INVALID:
            # Answered with the effort last sent, on effort only: a lockstep sim steps on.
            sent = len(rig.efforts)
            rig.send(msg)
            rig.spin_until(lambda: len(rig.efforts) > sent, 'the answer to INVALID')
            assert rig.efforts[-1].header.stamp == msg.header.stamp
            assert rig.efforts[-1].effort == rig.efforts[-2].effort
            answered.append(msg.header.stamp)
            continue
        effort, state = rig.answer(msg)
        assert_answer_equals(effort, state, output, 0 if mode == 'torque' else 1)
        answered.append(msg.header.stamp)
    assert [effort.header.stamp for effort in rig.efforts] == answered
    assert len(rig.states) == len(answered) - 1
    assert any(state.saturated for state in rig.states) == ('effort_limit' in overrides)
    assert rig.node._activity.counts['invalid'] == 1


def test_invalid_inclination_changes_no_effort_and_the_stale_timer_runs(make_rig):
    rig = make_rig([('input_timeout', 2.0)])
    rig.connect()
    effort, _ = rig.answer(inclination(T0, theta=0.1))
    assert effort.effort != 0.0
    rig.send(inclination(T0 + DT, math.nan, status=Inclination.STATUS_INVALID,
                         message='non-finite accelerometer reading'))
    rig.spin_until(lambda: rig.node._activity.counts['invalid'] == 1,
                   'the INVALID inclination counted')
    rig.spin_for(0.1)
    # The same effort again, stamped with the INVALID sample; no state for it.
    assert [e.effort for e in rig.efforts] == [effort.effort] * 2 and len(rig.states) == 1
    # A stream of INVALID inclinations is no input: STALE_INPUT follows.
    t = T0 + 2 * DT
    deadline = time.monotonic() + WAIT
    while not any(s.status == ControllerState.STATUS_STALE_INPUT for s in rig.states):
        assert time.monotonic() < deadline, 'no STALE_INPUT under INVALID input'
        rig.send(inclination(t, status=Inclination.STATUS_INVALID, message='free fall'))
        t += DT
        rig.spin_for(0.05)
    # The last effort answered each INVALID one until the input went stale: then 0.
    first_zero = next(k for k, e in enumerate(rig.efforts) if e.effort == 0.0)
    assert all(e.effort == effort.effort for e in rig.efforts[:first_zero])
    assert rig.efforts[first_zero].effort == 0.0

    def stale_reports():
        return [{v.key: v.value for v in d.status[0].values} for d in rig.diagnostics
                if d.status[0].name == '/vdi/vdi_controller' and
                d.status[0].level == DiagnosticStatus.ERROR]

    rig.spin_until(stale_reports, 'diagnostics reporting STALE_INPUT')
    values = stale_reports()[-1]
    assert values['status'] == 'STALE_INPUT' and int(values['invalid']) > 1
    assert 'free fall' in values['last ignored inclination']


def test_unusable_fields_are_not_acted_on(make_rig):
    rig = make_rig([('mode', 'acceleration'), QUIET])
    rig.connect()
    rig.answer(inclination(T0, theta=0.1, phi=0.1))
    # DEGRADED with beta unknown: the acceleration law cannot run on it.
    rig.send(inclination(T0 + DT, theta=0.1, beta=math.nan,
                         status=Inclination.STATUS_DEGRADED))
    rig.spin_until(lambda: rig.node._activity.counts['unusable'] == 1,
                   'the unusable inclination counted')
    rig.spin_for(0.1)
    # Answered with the effort last sent, no state: the law did not run.
    assert len(rig.efforts) == 2 and rig.efforts[1].effort == rig.efforts[0].effort
    assert len(rig.states) == 1
    _, state = rig.answer(inclination(T0 + 2 * DT, theta=0.1, phi=0.1))
    assert state.status == ControllerState.STATUS_ACTIVE


# Safe states.

def test_stale_input_on_the_node_clock_at_the_timeout(make_rig):
    timeout, step_ns = 0.2, 1_000_000
    rig = make_rig([('use_sim_time', True), ('input_timeout', timeout)])
    now_ns = round(T0 * 1e9)

    def advance_to(nanoseconds):
        rig.clock.publish(Clock(clock=Time(sec=nanoseconds // 10**9,
                                           nanosec=nanoseconds % 10**9)))
        rig.spin_until(lambda: rig.node.get_clock().now().nanoseconds == nanoseconds,
                       'the node clock following /clock')
        rig.spin_for(0.005)   # let a timer that became due run at this time

    rig.spin_until(lambda: rig.probe.count_subscribers('/clock') > 0, '/clock subscription')
    advance_to(now_ns)
    rig.connect()
    _, state = rig.answer(inclination(T0, theta=0.1))
    assert state.status == ControllerState.STATUS_ACTIVE
    rig.spin_for(2 * timeout + 0.5)   # wall time passes, node time does not
    assert rig.states[-1].status == ControllerState.STATUS_ACTIVE
    stale = []
    while not stale:
        now_ns += step_ns
        assert now_ns - round(T0 * 1e9) < 10**9, 'no STALE_INPUT within 1 s of node time'
        advance_to(now_ns)
        stale = [s for s in rig.states if s.status == ControllerState.STATUS_STALE_INPUT]
    delay = seconds(stale[0].header.stamp) - T0
    print(f'STALE_INPUT {delay * 1e3:.1f} ms of node time after the last inclination '
          f'(input_timeout {timeout * 1e3:.0f} ms)')
    # The watchdog's period is the timeout, restarted by each inclination: it fires on the
    # first node time step at or past it.
    assert timeout - 1e-9 <= delay <= timeout + step_ns * 1e-9 + 1e-9
    assert rig.efforts[-1].effort == 0.0
    assert rig.efforts[-1].header.stamp == stale[0].header.stamp
    _, state = rig.answer(inclination(seconds(stale[0].header.stamp), theta=0.1))
    assert state.status == ControllerState.STATUS_ACTIVE


def test_stale_input_on_the_wall_clock(make_rig):
    timeout = 0.3
    rig = make_rig([('input_timeout', timeout)])
    rig.connect()
    sent = rig.probe.get_clock().now()
    rig.answer(inclination(sent.nanoseconds * 1e-9, theta=0.1))
    rig.spin_until(lambda: rig.states[-1].status == ControllerState.STATUS_STALE_INPUT,
                   'STALE_INPUT')
    delay = seconds(rig.states[-1].header.stamp) - sent.nanoseconds * 1e-9
    print(f'STALE_INPUT {delay * 1e3:.1f} ms after the last inclination was sent '
          f'(input_timeout {timeout * 1e3:.0f} ms)')
    assert delay > timeout
    assert rig.efforts[-1].effort == 0.0
    assert rig.efforts[-1].header.stamp == rig.states[-1].header.stamp


def test_fallen_latches_until_controller_reset(make_rig):
    rig = make_rig([QUIET])
    rig.connect()
    effort, state = rig.answer(inclination(T0, theta=1.25))
    assert state.status == ControllerState.STATUS_FALLEN and effort.effort == 0.0
    assert state.error == -1.25
    for k, change in enumerate([None, ('alpha', 3.0), ('enabled', False), ('enabled', True)]):
        if change:
            name, value = change
            assert rig.node.set_parameters([RosParameter(name, value=value)])[0].successful
        effort, state = rig.answer(inclination(T0 + (k + 1) * DT, theta=0.05))
        assert state.status == ControllerState.STATUS_FALLEN and effort.effort == 0.0
    response = rig.reset()
    assert response.success and 'FALLEN cleared' in response.message
    msg = inclination(T0 + 10 * DT, theta=0.05)
    effort, state = rig.answer(msg)
    expected = make_controller('torque', **{**TORQUE_PRESET, 'alpha': 3.0}).update(
        seconds(msg.header.stamp), estimate_of(msg))
    assert_answer_equals(effort, state, expected, EffortCommand.MODE_TORQUE)
    assert state.status == ControllerState.STATUS_ACTIVE and effort.effort != 0.0


def test_reset_restores_theta_hat_initial(make_rig):
    rig = make_rig([QUIET])
    rig.connect()
    for k in range(5):
        _, state = rig.answer(swaying(k))
    assert any(state.theta_hat)
    response = rig.reset()
    assert response.success and 'FALLEN' not in response.message
    rig.spin_until(lambda: rig.states[-1].status == ControllerState.STATUS_HOLD, 'HOLD')
    assert list(rig.states[-1].theta_hat) == [0.0, 0.0, 0.0]
    assert rig.efforts[-1].effort == 0.0


def test_save_learned_writes_theta_hat_and_the_next_run_starts_from_it(make_rig, tmp_path):
    path = tmp_path / 'learned.yaml'
    rig = make_rig([QUIET, ('learned_file', str(path))])
    rig.connect()
    for k in range(30):
        rig.answer(swaying(k))
    learned = list(rig.node._controller.theta_hat)
    assert any(learned)   # the adaptation moved
    client = rig.probe.create_client(Trigger, '/vdi/controller/save_learned')
    future = client.call_async(Trigger.Request())
    rig.spin_until(future.done, 'controller/save_learned response')
    assert future.result().success, future.result().message
    # A new controller started with config/vdi.yaml and that file starts from it.
    second = make_rig(cli_args=['--ros-args', '--params-file', str(CONFIG / 'vdi.yaml'),
                                '--params-file', str(path)])
    assert second.parameter('theta_hat_initial') == learned
    assert list(second.node._controller.theta_hat) == learned


def test_save_learned_without_a_file_is_refused(make_rig):
    rig = make_rig([QUIET])
    client = rig.probe.create_client(Trigger, '/vdi/controller/save_learned')
    rig.spin_until(client.service_is_ready, 'controller/save_learned')
    future = client.call_async(Trigger.Request())
    rig.spin_until(future.done, 'controller/save_learned response')
    assert not future.result().success and 'learned_file' in future.result().message


def test_disabled_holds_zero_effort(make_rig):
    rig = make_rig([QUIET])
    rig.connect()
    rig.answer(inclination(T0, theta=0.1))
    assert rig.node.set_parameters([RosParameter('enabled', value=False)])[0].successful
    rig.spin_until(lambda: rig.states[-1].status == ControllerState.STATUS_HOLD, 'HOLD')
    assert rig.efforts[-1].effort == 0.0
    effort, state = rig.answer(inclination(T0 + DT, theta=0.1))
    assert state.status == ControllerState.STATUS_HOLD and effort.effort == 0.0
    assert math.isnan(state.error)
    assert rig.node.set_parameters([RosParameter('enabled', value=True)])[0].successful
    effort, state = rig.answer(inclination(T0 + 2 * DT, theta=0.1))
    assert state.status == ControllerState.STATUS_ACTIVE and effort.effort != 0.0


# Parameters at run time.

def test_invalid_mode_is_rejected_and_nothing_changes(make_rig):
    rig = make_rig([QUIET])
    rig.connect()
    pure = make_controller('torque', **TORQUE_PRESET)
    sequence = [swaying(k) for k in range(6)]
    for msg in sequence[:3]:
        output = pure.update(seconds(msg.header.stamp), estimate_of(msg))
        rig.answer(msg)
    before = {name: rig.parameter(name) for name in rig.node._table.values}
    published = len(rig.efforts)
    result = rig.set_remotely([RosParameter('mode', value='hover')])[0]
    assert not result.successful and "'hover' is not one of torque, acceleration" in result.reason
    for wrong_type in ([1, 2], 3, ''):
        assert not rig.node.set_parameters([RosParameter('mode', value=wrong_type)])[0] \
            .successful
    result = rig.node.set_parameters_atomically([
        RosParameter('mode', value='acceleration'), RosParameter('gamma', value=[1.0, 2.0, 3.0])])
    assert not result.successful and 'gamma must have 4 elements' in result.reason
    result = rig.node.set_parameters([RosParameter('acceleration.gamma', value=[1.0, 2.0])])[0]
    assert not result.successful and 'acceleration.gamma' in result.reason
    rig.spin_for(0.2)
    assert {name: rig.parameter(name) for name in before} == before
    assert len(rig.efforts) == published
    for msg in sequence[3:]:     # the adaptation went on undisturbed
        output = pure.update(seconds(msg.header.stamp), estimate_of(msg))
        effort, state = rig.answer(msg)
        assert_answer_equals(effort, state, output, EffortCommand.MODE_TORQUE)


def test_mode_switch_loads_the_preset_resets_and_starts_from_zero_effort(make_rig):
    rig = make_rig([QUIET])
    rig.connect()
    for k in range(3):
        rig.answer(swaying(k, 0.1))
    assert rig.set_remotely([RosParameter('mode', value='acceleration')])[0].successful
    rig.spin_until(lambda: rig.efforts[-1].mode == EffortCommand.MODE_ACCELERATION,
                   'effort in acceleration mode')
    assert rig.efforts[-1].effort == 0.0
    assert rig.states[-1].status == ControllerState.STATUS_HOLD
    assert list(rig.states[-1].theta_hat) == [0.0] * 4
    assert {name: rig.parameter(name) for name in ACCELERATION_PRESET} == ACCELERATION_PRESET
    msg = swaying(3, 0.1)
    effort, state = rig.answer(msg)
    expected = make_controller('acceleration', gravity=9.81, **ACCELERATION_PRESET).update(
        seconds(msg.header.stamp), estimate_of(msg))
    assert_answer_equals(effort, state, expected, EffortCommand.MODE_ACCELERATION)
    assert state.status == ControllerState.STATUS_ACTIVE
    # Values given in the same set win over the preset.
    result = rig.node.set_parameters_atomically([RosParameter('mode', value='torque'),
                                                 RosParameter('alpha', value=5.0)])
    assert result.successful
    assert rig.parameter('alpha') == 5.0 and rig.parameter('k') == 2.0
    assert rig.parameter('gamma') == TORQUE_PRESET['gamma']


def test_preset_change_takes_effect_at_the_next_switch(make_rig):
    rig = make_rig([QUIET])
    assert rig.node.set_parameters([RosParameter('acceleration.k', value=6.0)])[0].successful
    assert rig.parameter('k') == 2.0
    assert rig.node.set_parameters([RosParameter('mode', value='acceleration')])[0].successful
    assert rig.parameter('k') == 6.0


def test_forward_command_topic_publishes_the_same_effort(make_rig):
    topic = '/test_forward/commands'
    rig = make_rig([QUIET, ('forward_command_topic', topic)], forward_topic=topic)
    rig.spin_until(lambda: rig.probe.count_publishers(topic), 'forward publisher')
    rig.connect()
    for k in range(5):
        rig.answer(swaying(k))
    rig.spin_until(lambda: len(rig.forwarded) == 5, 'forwarded efforts')
    assert [list(f.data) for f in rig.forwarded] == [[e.effort] for e in rig.efforts]
    result = rig.node.set_parameters([RosParameter('forward_command_topic',
                                                   value='bad topic!')])[0]
    assert not result.successful and 'forward_command_topic' in result.reason
    assert rig.node.set_parameters([RosParameter('forward_command_topic', value='')])[0] \
        .successful
    rig.answer(swaying(5))
    rig.spin_for(0.3)
    assert len(rig.forwarded) == 5


# Start-up and configuration.

def flatten(section, prefix=''):
    flat = {}
    for key, value in section.items():
        if isinstance(value, dict):
            flat.update(flatten(value, f'{prefix}{key}.'))
        else:
            flat[prefix + key] = value
    return flat


def controller_section(path):
    return flatten(yaml.safe_load(path.read_text())['/**/vdi_controller']['ros__parameters'])


def test_config_keys_equal_the_declared_parameters_and_defaults(make_rig):
    config = yaml.safe_load((CONFIG / 'vdi.yaml').read_text())
    expected = controller_section(CONFIG / 'vdi.yaml')
    shared = config['/**']['ros__parameters']
    rig = make_rig()
    declared = {name: rig.parameter(name) for name in rig.node.list_parameters([], 0).names
                if name not in RCLPY_PARAMETERS}
    expected.update({name: shared[name] for name in declared if name in shared})
    assert {name: list(value) if isinstance(value, (list, tuple)) else value
            for name, value in declared.items()} == expected
    for name in declared:
        assert rig.node.describe_parameter(name).description, name


@pytest.mark.parametrize('files', [
    ['paper_torque.yaml'], ['vdi.yaml', 'paper_torque.yaml'],
    ['paper_acceleration.yaml'], ['vdi.yaml', 'paper_acceleration.yaml'],
])
def test_paper_configs_start_with_their_mode_preset(make_rig, files):
    arguments = ['--ros-args']
    for name in files:
        arguments += ['--params-file', str(CONFIG / name)]
    section = controller_section(CONFIG / files[-1])
    rig = make_rig(cli_args=arguments)
    mode = section['mode']
    assert rig.parameter('mode') == mode
    preset = controller_section(CONFIG / 'vdi.yaml')
    for name, value in section.items():
        assert rig.parameter(name) == value
        if f'{mode}.{name}' in preset:
            assert value == preset[f'{mode}.{name}'], name


def test_start_up_mode_takes_its_preset_unless_given(make_rig):
    rig = make_rig([('mode', 'acceleration'), ('alpha', 2.0)])
    assert rig.parameter('alpha') == 2.0
    assert rig.parameter('gamma') == ACCELERATION_PRESET['gamma']
    assert rig.parameter('effort_limit') == ACCELERATION_PRESET['effort_limit']


@pytest.mark.parametrize('overrides,words', [
    ([('mode', 'hover')], "parameter 'mode': 'hover' is not one of"),
    ([('mode', 'acceleration'), ('gamma', [1.0, 1.0, 1.0])], 'gamma must have 4 elements'),
    ([('alpha', 0.5)], 'alpha must be > 0.5'),
    ([('max_inclination', 2.0)], "parameter 'max_inclination'"),
    ([('theta_hat_initial', [0.0, 0.0, 5000.0])], 'theta_hat_initial must be <= theta_hat_max'),
])
def test_bad_start_up_value_is_refused_naming_it(context, overrides, words):
    with pytest.raises(ParameterError, match=words):
        ControllerNode(context=context, parameter_overrides=[
            RosParameter(name, value=value) for name, value in overrides])


def test_namespace_remap(make_rig):
    rig = make_rig(cli_args=['--ros-args', '-r', '__ns:=/robot1'])
    assert rig.node.get_fully_qualified_name() == '/robot1/vdi_controller'
    assert rig.node._effort_publisher.topic_name == '/robot1/effort'


def test_executable_exits_2_naming_a_bad_parameter():
    from ament_index_python.packages import get_package_prefix
    executable = pathlib.Path(get_package_prefix('vdi_controller'), 'lib', 'vdi_controller',
                              'controller_node')
    env = dict(os.environ, ROS_DOMAIN_ID=str(random.randint(150, 230)),
               ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
    process = subprocess.Popen([str(executable), '--ros-args', '-p', 'mode:=hover'], env=env,
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                               start_new_session=True)
    try:
        _, stderr = process.communicate(timeout=60)
    finally:
        if process.poll() is None:
            os.killpg(process.pid, signal.SIGKILL)
            process.wait(5)
    assert process.returncode == 2, stderr
    assert "parameter 'mode': 'hover' is not one of" in stderr


# Benchmark (printed, not asserted: the machine is shared).

def test_benchmark_inclination_callback(make_rig):
    rig = make_rig([QUIET, ('forward_command_topic', '/bench/commands')])
    messages = [swaying(k % 300) for k in range(3000)]
    for k, msg in enumerate(messages):
        msg.header.stamp = stamp_of(T0 + k * 1e-3)
    durations = []
    for msg in messages:
        started = time.perf_counter()
        rig.node._on_inclination(msg)
        durations.append(time.perf_counter() - started)
    durations.sort()
    print(f'inclination callback (convert, control, publish 3 messages): '
          f'p50 {statistics.median(durations) * 1e6:.1f} us, '
          f'p99 {durations[int(0.99 * len(durations))] * 1e6:.1f} us')
    assert rig.node._activity.counts['acted_on'] == len(messages)


def test_benchmark_round_trip(make_rig):
    rig = make_rig([QUIET])
    rig.connect()
    durations = []
    for k in range(1000):
        started = time.perf_counter()
        rig.answer(swaying(k % 300))
        durations.append(time.perf_counter() - started)
    durations.sort()
    print(f'inclination -> effort and state through DDS, one executor for both nodes: '
          f'p50 {statistics.median(durations) * 1e3:.2f} ms, '
          f'p99 {durations[int(0.99 * len(durations))] * 1e3:.2f} ms')
