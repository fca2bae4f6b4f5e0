"""The vdi_sim node in process: readings, lockstep, effort hold, bad input, reset, parameters."""

import math
import pathlib

from diagnostic_msgs.msg import DiagnosticStatus
import pytest
from rclpy.parameter import Parameter as RosParameter
from sim_probe import (DEFAULTS, make_sim, Probe, pure_run, spin_for, spin_until, stamp_ns,
                       truth_values, vector)
from vdi_msgs.msg import EffortCommand
from vdi_msgs.srv import ResetSim
from vdi_sim.parameters import DYNAMIC_PARAMETERS, SIM_SCHEMA
from vdi_sim.sim_node import SimNode
import yaml

CONFIG = pathlib.Path(__file__).resolve().parents[3] / 'config'
# Declared by rclpy itself, not by vdi_sim.
ROS_PARAMETERS = {'use_sim_time', 'start_type_description_service'}


def node_parameters(path):
    """Return the parameters a node named vdi_sim gets from a params file: '/**' and its own."""
    sections = yaml.safe_load(path.read_text())
    return dict(sections['/**']['ros__parameters'],
                **sections['/**/vdi_sim']['ros__parameters'])


def test_config_yaml_lists_every_declared_parameter_with_its_default(context, namespace):
    sim = make_sim(context, namespace)
    declared = set(sim.list_parameters([], 0).names) - ROS_PARAMETERS
    assert declared == set(SIM_SCHEMA.names)
    assert node_parameters(CONFIG / 'vdi.yaml') == DEFAULTS == \
        {name: sim.get_parameter(name).value for name in declared}
    sim.destroy_node()


@pytest.mark.parametrize('name,actuation,gains', [
    ('paper_torque.yaml', 'torque', (4.0, 2.0, [1e3] * 3, [0.0] * 3)),
    ('paper_acceleration.yaml', 'acceleration', (1.0, 4.0, [25.0] * 4, [0.0] * 4)),
])
def test_paper_configs_start_the_sim_with_table_one(context, namespace, name, actuation, gains):
    path = CONFIG / name
    controller = yaml.safe_load(path.read_text())['/**/vdi_controller']['ros__parameters']
    assert (controller['mode'], controller['alpha'], controller['k'], controller['gamma'],
            controller['theta_hat_initial']) == (actuation,) + gains
    sim = SimNode(context=context, cli_args=[
        '--ros-args', '-r', f'__ns:={namespace}', '--params-file', str(path)])
    expected = node_parameters(path)
    assert {name: sim.get_parameter(name).value for name in expected} == expected
    assert expected['actuation'] == actuation
    assert (expected['mass'], expected['com_distance'], expected['inertia_com'],
            expected['damping'], expected['sensor_distance'], expected['sensor_baseline'],
            expected['gravity']) == (85.0, 1.25, 22.95, 2.0, 2.0, 0.25, 9.81)  # I_C = m L^2 / 12
    sim.destroy_node()


def torque_pd(k, truth):
    return -2000.0 * truth.beta - 500.0 * truth.omega


def force_pd(k, truth):
    return 3000.0 * truth.beta + 800.0 * truth.omega


@pytest.mark.parametrize('respond,overrides', [
    (torque_pd, {'actuation': 'torque', 'base_profile': 'sine', 'base_amplitude': 1.5,
                 'base_period': 1.0, 'heave_amplitude': 0.5, 'heave_period': 0.7}),
    (force_pd, {'actuation': 'acceleration', 'heave_amplitude': 0.8, 'heave_period': 0.9,
                'initial_beta': 0.05}),
], ids=['torque', 'acceleration'])
def test_lockstep_readings_and_truth_equal_the_pure_modules(executor, context, namespace,
                                                            respond, overrides):
    overrides = dict(overrides, seed=7, gyro_bias=0.01, initial_omega=0.02, rate_hz=200.0,
                     substeps=3)
    samples = 300
    mode = ('torque', 'acceleration').index(overrides['actuation'])
    probe = Probe(context, namespace, respond=respond, mode=mode)
    sim = make_sim(context, namespace, lockstep=True, real_time_factor=0.0, **overrides)
    executor.add_node(probe.node)
    executor.add_node(sim)
    assert spin_until(executor, lambda: len(probe.truth) >= samples, 60.0)
    expected = pure_run(samples, respond, **overrides)
    by_stamp = {topic: {stamp_ns(msg): msg for msg in probe.messages[topic]}
                for topic in ('imu/front', 'imu/rear', 'gyro')}
    for k, (msg, (truth, readings)) in enumerate(zip(probe.truth, expected)):
        assert stamp_ns(msg) - stamp_ns(probe.truth[0]) == k * 5_000_000
        assert msg.mode == mode
        assert truth_values(msg) == truth_values(truth), f'truth of sample {k}'
        stamp = stamp_ns(msg)
        assert vector(by_stamp['imu/front'][stamp].linear_acceleration) == \
            tuple(readings.front), f'front of sample {k}'
        assert vector(by_stamp['imu/rear'][stamp].linear_acceleration) == \
            tuple(readings.rear), f'rear of sample {k}'
        assert vector(by_stamp['gyro'][stamp].angular_velocity) == \
            tuple(readings.gyro), f'gyro of sample {k}'
    assert any(msg.effort != 0.0 for msg in probe.truth)


def test_lockstep_effort_held_then_dropped_after_effort_timeout(executor, context, namespace,
                                                                capfd):
    # The answers stop after sample 29; the sim steps on lockstep timeouts with the held
    # 50 N m while t_k - t_29 <= 0.095 s (k <= 38), then with 0.
    samples = 60
    probe = Probe(context, namespace, respond=lambda k, truth: 50.0 if k < 30 else None)
    sim = make_sim(context, namespace, lockstep=True, real_time_factor=0.0,
                   lockstep_timeout=0.05, effort_timeout=0.095)
    executor.add_node(probe.node)
    executor.add_node(sim)
    assert spin_until(executor, lambda: len(probe.truth) >= samples, 60.0)
    efforts = [msg.effort for msg in probe.truth[:samples]]
    assert efforts == [0.0] + [50.0] * 39 + [0.0] * (samples - 40)
    expected = pure_run(samples, lambda k, truth: 50.0 if k <= 38 else 0.0)
    assert [truth_values(msg) for msg in probe.truth[:samples]] == \
        [truth_values(truth) for truth, _ in expected]
    unforced = pure_run(samples, lambda k, truth: 0.0)
    assert probe.truth[samples - 1].beta != unforced[-1][0].beta

    def counted():
        report = probe.sim_status()
        return report is not None and int(report[1]['effort_timeouts']) == 1 and \
            int(report[1]['lockstep_timeouts']) >= 10
    assert spin_until(executor, counted, 10.0), probe.sim_status()
    log = capfd.readouterr().err
    assert 'effort set to 0' in log and 'lockstep: no effort answered' in log


def test_paced_effort_held_then_dropped_after_effort_timeout(executor, context, namespace):
    probe = Probe(context, namespace, topics=('truth',))
    sim = make_sim(context, namespace, effort_timeout=0.3)
    executor.add_node(probe.node)
    executor.add_node(sim)
    assert spin_until(executor, lambda: len(probe.truth) >= 5, 30.0)
    sent = len(probe.truth)
    probe.send(50.0, probe.truth[-1].header.stamp)
    assert spin_until(executor, lambda: len(probe.truth) >= sent + 60, 30.0)
    efforts = [msg.effort for msg in probe.truth[sent - 1:]]
    held = [k for k, effort in enumerate(efforts) if effort == 50.0]
    # Held from the next step while t_k - stamp <= effort_timeout (0.3 s = 30 samples).
    assert held and held == list(range(held[0], held[-1] + 1)) and len(held) <= 31
    assert set(efforts) == {0.0, 50.0} and efforts[held[-1] + 1:] == \
        [0.0] * (len(efforts) - held[-1] - 1)


def test_start_when_matched_holds_the_body_until_the_first_effort(executor, context, namespace):
    probe = Probe(context, namespace, topics=('imu/front', 'imu/rear', 'gyro', 'truth'))
    sim = make_sim(context, namespace, start_when_matched=True, initial_beta=0.1)
    executor.add_node(probe.node)
    executor.add_node(sim)
    assert spin_until(executor, lambda: len(probe.truth) >= 30, 30.0)
    # Time runs, the body does not: unheld, it would have fallen by several degrees in 0.3 s.
    assert {(msg.beta, msg.omega) for msg in probe.truth} == {(0.1, 0.0)}
    assert len({stamp_ns(msg) for msg in probe.truth}) == len(probe.truth)
    sent = len(probe.truth)
    probe.send(0.0, probe.truth[-1].header.stamp)
    assert spin_until(executor, lambda: len(probe.truth) >= sent + 30, 30.0)
    assert probe.truth[-1].beta > 0.1 and probe.truth[-1].omega > 0.0


def test_bad_efforts_are_rejected_and_the_sim_keeps_publishing(executor, context, namespace,
                                                               capfd):
    probe = Probe(context, namespace, topics=('truth', '/diagnostics'))
    sim = make_sim(context, namespace, effort_timeout=0.5)
    executor.add_node(probe.node)
    executor.add_node(sim)
    assert spin_until(executor, lambda: len(probe.truth) >= 5, 30.0)
    stamp = probe.truth[-1].header.stamp
    probe.send(math.nan, stamp)
    probe.send(math.inf, stamp)
    probe.send(123.0, stamp, mode=EffortCommand.MODE_ACCELERATION)
    future = type(stamp)(sec=stamp.sec + 5, nanosec=stamp.nanosec)
    probe.send(77.0, future)
    probe.send(66.0, type(stamp)())  # unstamped
    sent = len(probe.truth)
    assert spin_until(executor, lambda: len(probe.truth) >= sent + 30, 30.0)
    assert {msg.effort for msg in probe.truth} == {0.0}
    probe.send(5.0, probe.truth[-1].header.stamp)
    assert spin_until(executor, lambda: probe.truth[-1].effort == 5.0, 10.0)

    def counted():
        report = probe.sim_status()
        return report is not None and report[1]['efforts_rejected_non_finite'] == '2' and \
            report[1]['efforts_rejected_mode'] == '1' and \
            report[1]['efforts_rejected_stamp'] == '2'
    assert spin_until(executor, counted, 10.0), probe.sim_status()
    assert any(status.level == DiagnosticStatus.WARN and 'efforts_rejected' in status.message
               for array in probe.messages['/diagnostics'] for status in array.status
               if status.name == probe.sim_name)
    log = capfd.readouterr().err
    assert 'effort rejected: mode 1, but the plant is actuated in torque mode' in log
    assert 'effort rejected: nan is not finite' in log
    assert 'beyond effort_timeout' in log and 'use_sim_time' in log


def call(executor, client, request, timeout=10.0):
    future = client.call_async(request)
    assert spin_until(executor, future.done, timeout)
    return future.result()


def test_reset_restarts_from_the_requested_state_and_rejects_bad_ones(executor, context,
                                                                      namespace):
    probe = Probe(context, namespace, topics=('truth',))
    client = probe.node.create_client(ResetSim, 'sim/reset')
    sim = make_sim(context, namespace, base_profile='step', base_period=0.1)
    executor.add_node(probe.node)
    executor.add_node(sim)
    assert client.wait_for_service(timeout_sec=10.0)
    assert spin_until(executor, lambda: len(probe.truth) >= 20, 30.0)
    for beta, omega, words in ((math.nan, 0.0, 'beta must be finite'),
                               (0.1, math.inf, 'omega must be finite'),
                               (1.6, 0.0, 'fall_angle')):
        response = call(executor, client, ResetSim.Request(beta=beta, omega=omega))
        assert not response.success and words in response.message
    assert probe.truth[-1].base_velocity != 0.0
    response = call(executor, client, ResetSim.Request(beta=0.3, omega=-0.2))
    assert response.success, response.message
    after = len(probe.truth)
    assert spin_until(executor, lambda: len(probe.truth) >= after + 10, 10.0)
    first = next(msg for msg in probe.truth[after - 2:] if msg.beta == 0.3)
    assert (first.omega, first.base_position, first.base_velocity, first.effort,
            first.base_acceleration, first.fallen) == (-0.2, 0.0, 0.0, 0.0, 0.0, False)
    stamps = [stamp_ns(msg) for msg in probe.truth]
    assert all(b - a == 10_000_000 for a, b in zip(stamps, stamps[1:]))


def test_fallen_body_keeps_publishing_truth_and_logs_once(executor, context, namespace, capfd):
    probe = Probe(context, namespace, topics=('truth', 'imu/front'))
    client = probe.node.create_client(ResetSim, 'sim/reset')
    sim = make_sim(context, namespace, initial_beta=1.5, real_time_factor=5.0)
    executor.add_node(probe.node)
    executor.add_node(sim)
    assert spin_until(executor, lambda: sum(msg.fallen for msg in probe.truth) >= 30, 30.0)
    fallen = [msg for msg in probe.truth if msg.fallen]
    assert abs(fallen[0].beta) >= 1.5708
    assert {(msg.beta, msg.omega, msg.base_velocity) for msg in fallen} == \
        {(fallen[0].beta, 0.0, 0.0)}
    assert len(probe.messages['imu/front']) >= len(probe.truth) - 10  # the readings go on
    # Upright and unforced, the body stays up.
    assert call(executor, client, ResetSim.Request(beta=0.0, omega=0.0)).success
    after = len(probe.truth)  # samples from before the reset may still be on their way

    def restarted():
        return any((msg.beta, msg.fallen) == (0.0, False) for msg in probe.truth[after:])
    assert spin_until(executor, restarted, 10.0)
    assert capfd.readouterr().err.count('the body fell') == 1


def test_run_time_parameters(executor, context, namespace):
    probe = Probe(context, namespace, topics=('truth',))
    sim = make_sim(context, namespace, lockstep_timeout=0.2)
    executor.add_node(probe.node)
    executor.add_node(sim)
    assert spin_until(executor, lambda: len(probe.truth) >= 5, 30.0)
    for name, value, words in (('real_time_factor', -1.0, 'real_time_factor'),
                               ('lockstep_timeout', 0.0, 'lockstep_timeout'),
                               ('effort_timeout', 'long', 'Wrong parameter type'),
                               ('rate_hz', 50.0, 'read-only'),
                               ('actuation', 'acceleration', 'read-only')):
        result = sim.set_parameters([RosParameter(name, value=value)])[0]
        assert not result.successful and words in result.reason, (name, result.reason)
    assert sim.get_parameter('real_time_factor').value == 1.0
    assert {row.name for row in SIM_SCHEMA.rows if not row.read_only} == set(DYNAMIC_PARAMETERS)

    def sim_per_wall_time(duration):
        start = len(probe.truth)
        spin_for(executor, duration)
        window = probe.truth[start:]
        wall = probe.received_at[-1] - probe.received_at[start]
        return (stamp_ns(window[-1]) - stamp_ns(window[0])) * 1e-9 / wall
    # Slower, not faster: a loaded machine cannot make a paced sim run ahead of its schedule.
    assert sim.set_parameters([RosParameter('real_time_factor', value=0.25)])[0].successful
    spin_for(executor, 0.3)  # samples paced before the change may still be queued
    assert sim_per_wall_time(1.5) < 0.5
    # Lockstep without a responder: one sample per lockstep_timeout.
    assert sim.set_parameters([RosParameter('lockstep', value=True)])[0].successful
    spin_for(executor, 0.3)
    start = len(probe.truth)
    spin_for(executor, 1.0)
    assert 1 <= len(probe.truth) - start <= 7
    assert sim.set_parameters([RosParameter('lockstep', value=False),
                               RosParameter('real_time_factor', value=1.0)])[0].successful
    start = len(probe.truth)
    spin_for(executor, 1.0)
    assert len(probe.truth) - start >= 50


def test_clock_published_from_zero_with_the_sample_stamps(executor, context, namespace):
    probe = Probe(context, namespace, topics=('truth', '/clock'))
    sim = make_sim(context, namespace, publish_clock=True, real_time_factor=4.0)
    executor.add_node(probe.node)
    executor.add_node(sim)
    assert spin_until(executor, lambda: len(probe.truth) >= 100, 30.0)
    clock = [msg.clock.sec * 1_000_000_000 + msg.clock.nanosec
             for msg in probe.messages['/clock']]
    assert all(b > a for a, b in zip(clock, clock[1:]))
    assert clock[0] < 1_000_000_000 and all(t % 10_000_000 == 0 for t in clock)
    # The executor may take the latest truth before its /clock.
    truth = [stamp_ns(msg) for msg in probe.truth[:-2]]
    assert set(truth) <= set(clock)


def test_effort_that_breaks_the_integration_is_replaced_by_zero(executor, context, namespace,
                                                                capfd):
    probe = Probe(context, namespace, mode=EffortCommand.MODE_ACCELERATION,
                  topics=('truth', '/diagnostics'))
    sim = make_sim(context, namespace, actuation='acceleration', initial_beta=0.0)
    executor.add_node(probe.node)
    executor.add_node(sim)
    assert spin_until(executor, lambda: len(probe.truth) >= 5, 30.0)
    probe.send(1.7e308, probe.truth[-1].header.stamp)  # finite, but r_C F overflows

    def counted():
        report = probe.sim_status()
        return report is not None and report[1]['integration_errors'] == '1'
    assert spin_until(executor, counted, 10.0), probe.sim_status()
    sent = len(probe.truth)
    assert spin_until(executor, lambda: len(probe.truth) >= sent + 10, 10.0)
    assert all(msg.effort == 0.0 and math.isfinite(msg.beta) for msg in probe.truth)
    assert 'stepping with effort 0 instead' in capfd.readouterr().err
