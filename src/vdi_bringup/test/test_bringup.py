"""bringup: a system comes up, dead nodes are reported or respawned, Ctrl-C stops everything."""

import os
from pathlib import Path
import re
import signal
import sys
import time

from conftest import running, TEST_DIR, tool
import pytest
from rcl_interfaces.srv import GetParameters
import rclpy
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import parameter_value_to_python
import yaml

CONFIG = Path(__file__).resolve().parents[3] / 'config'
STARTED = re.compile(r'^\[bringup\] started (\w+) \(pid (\d+)\)', re.MULTILINE)
UP_TIMEOUT = 90
STOP_LIMIT = 5.0


def talker(name, topic='inclination', **settings):
    """Return a system-file node entry of the test talker."""
    return {'name': name, 'executable': sys.executable,
            'arguments': [str(TEST_DIR / 'talker.py'), '--topic', topic], 'namespace': '/vdi',
            **settings}


def stubborn(name):
    """Return a node entry of a program that ignores SIGINT and SIGTERM (not a ROS node)."""
    return {'name': name, 'executable': sys.executable,
            'arguments': [str(TEST_DIR / 'stubborn.py')], 'wait_for_graph': False}


def start_bringup(processes, tmp_path, nodes, *args):
    path = tmp_path / 'system.yaml'
    path.write_text(yaml.safe_dump({'system': {'startup_timeout': 60.0}, 'nodes': nodes}))
    return processes([tool('bringup'), str(path), *args], 'bringup')


def pids(process, processes):
    """Return {name: [pid, ...]} of the nodes bringup started, in start order."""
    started = {}
    for name, pid in STARTED.findall(process.output):
        started.setdefault(name, []).append(int(pid))
        processes.kill_later(int(pid))
    return started


def stop_within_limit(process):
    """Send SIGINT; return bringup's exit code, asserting it exits within the limit."""
    started = time.monotonic()
    code = process.interrupt(timeout=STOP_LIMIT + 10)
    elapsed = time.monotonic() - started
    print(f'\nbringup stopped in {elapsed:.2f} s')
    assert code is not None, process.output
    assert elapsed < STOP_LIMIT, process.output
    return code


def test_up_then_clean_stop_on_sigint(processes, tmp_path):
    bringup = start_bringup(processes, tmp_path, [talker('talker_a'), talker('talker_b', 'b')])
    bringup.wait_for_output('all 2 nodes up', timeout=UP_TIMEOUT)
    started = pids(bringup, processes)
    assert set(started) == {'talker_a', 'talker_b'}
    children = [pid for name in started for pid in started[name]]
    assert all(running(pid) for pid in children)
    # Output line-prefixed; the node got its name from -r __node.
    bringup.wait_for_output('[talker_a] [INFO]', timeout=30)
    assert '[vdi.talker_a]: publishing on /vdi/inclination' in bringup.output
    assert '[vdi.talker_b]: publishing on /vdi/b' in bringup.output
    assert stop_within_limit(bringup) == 0
    assert not any(running(pid) for pid in children)
    assert 'talker_a (pid' in bringup.output and 'stopped, exit code 0' in bringup.output
    assert bringup.output.rstrip().endswith('[bringup] all nodes stopped')


def test_node_ignoring_sigint_and_sigterm_is_killed_in_time(processes, tmp_path):
    bringup = start_bringup(processes, tmp_path, [talker('talker_a'), stubborn('stubborn')])
    bringup.wait_for_output('all 2 nodes up', timeout=UP_TIMEOUT)
    bringup.wait_for_output('[stubborn] stubborn: ignoring SIGINT and SIGTERM', timeout=30)
    started = pids(bringup, processes)
    assert stop_within_limit(bringup) == 0
    assert 'stubborn still running: SIGTERM' in bringup.output
    assert 'stubborn still running: SIGKILL' in bringup.output
    assert 'stubborn (pid %d) stopped, exit code -9 (killed by SIGKILL)' % started['stubborn'][0] \
        in bringup.output
    assert not any(running(pid) for pid in (started['stubborn'] + started['talker_a']))


def test_killed_node_is_reported_and_the_others_keep_running(processes, tmp_path):
    bringup = start_bringup(processes, tmp_path, [talker('talker_a'), talker('talker_b', 'b')])
    bringup.wait_for_output('all 2 nodes up', timeout=UP_TIMEOUT)
    started = pids(bringup, processes)
    victim = started['talker_b'][0]
    os.kill(victim, signal.SIGKILL)
    bringup.wait_for_output(
        f'talker_b (pid {victim}) exited with exit code -9 (killed by SIGKILL)', timeout=30)
    bringup.wait_for_output('talker_b stays down; 1 of 2 nodes still running', timeout=30)
    assert running(started['talker_a'][0]) and bringup.popen.poll() is None
    assert stop_within_limit(bringup) == 0
    assert not running(started['talker_a'][0])


def test_respawn_with_delay_up_to_the_maximum(processes, tmp_path):
    bringup = start_bringup(processes, tmp_path, [
        talker('talker_a'),
        talker('talker_b', 'b', respawn=True, respawn_delay=0.5, respawn_max=1)])
    bringup.wait_for_output('all 2 nodes up', timeout=UP_TIMEOUT)
    first = pids(bringup, processes)['talker_b'][0]
    # Its first log line must be out before SIGKILL, which loses what is still buffered.
    bringup.wait_for_output('[vdi.talker_b]: publishing on /vdi/b', timeout=30)
    os.kill(first, signal.SIGKILL)
    bringup.wait_for_output('respawning talker_b in 0.5 s (restart 1 of 1)', timeout=30)
    bringup.wait_for_output('all 2 nodes up', timeout=UP_TIMEOUT, count=2)
    second = pids(bringup, processes)['talker_b'][1]
    assert second != first and running(second)
    # Up means the new process is in the graph (the dead one stays there for a while).
    bringup.wait_for_output('[vdi.talker_b]: publishing on /vdi/b', timeout=30, count=2)
    os.kill(second, signal.SIGTERM)
    bringup.wait_for_output(f'talker_b (pid {second}) exited with exit code 0', timeout=30)
    bringup.wait_for_output('talker_b stays down', timeout=30)
    assert stop_within_limit(bringup) == 0


def test_required_node_exit_stops_the_system(processes, tmp_path):
    bringup = start_bringup(processes, tmp_path, [
        talker('talker_a', required=True), talker('talker_b', 'b')])
    bringup.wait_for_output('all 2 nodes up', timeout=UP_TIMEOUT)
    started = pids(bringup, processes)
    os.kill(started['talker_a'][0], signal.SIGKILL)
    assert bringup.wait(timeout=30) == 1
    assert 'talker_a is required: stopping the system' in bringup.output
    assert not running(started['talker_b'][0])


def test_node_not_in_the_graph_fails_the_startup(processes, tmp_path):
    # stubborn is no ROS node: waiting for it in the graph must time out, not hang.
    entry = dict(stubborn('ghost'), wait_for_graph=True)
    bringup = start_bringup(processes, tmp_path, [entry], '--startup-timeout', '2')
    assert bringup.wait(timeout=60) == 1
    assert 'ghost not up within 2 s' in bringup.output
    assert not running(pids(bringup, processes)['ghost'][0])


def test_bad_system_file_exits_2_naming_the_problem(processes, tmp_path):
    path = tmp_path / 'system.yaml'
    path.write_text('nodes: [{name: a, package: vdi_sim, executable: nope}]')
    bringup = processes([tool('bringup'), str(path)], 'bringup')
    assert bringup.wait(timeout=30) == 2
    assert "node 'a': no executable 'nope' in package 'vdi_sim'" in bringup.output


def get_parameters(env, node_name, names, timeout=30.0):
    """Return the values of parameters of a running node, asked through its service."""
    context = Context()
    rclpy.init(context=context, domain_id=int(env['ROS_DOMAIN_ID']))
    try:
        node = Node('_vdi_test_parameters', context=context)
        executor = SingleThreadedExecutor(context=context)
        executor.add_node(node)
        client = node.create_client(GetParameters, f'{node_name}/get_parameters')
        assert client.wait_for_service(timeout_sec=timeout), \
            f'{node_name} offers no get_parameters service'
        future = client.call_async(GetParameters.Request(names=names))
        executor.spin_until_future_complete(future, timeout_sec=timeout)
        assert future.done(), f'{node_name} did not answer get_parameters'
        return dict(zip(names, map(parameter_value_to_python, future.result().values)))
    finally:
        context.try_shutdown()


@pytest.mark.parametrize('mode, layout', [('torque', 'separate'), ('acceleration', 'separate'),
                                          ('torque', 'composed')])
def test_demo_system_comes_up_with_its_parameters_and_stops(processes, ros_env, mode, layout):
    bringup = processes([tool('bringup'), str(CONFIG / f'{mode}_demo.yaml'),
                         '-p', 'vdi_sim:initial_beta:=0.05',
                         *(['--composed'] if layout == 'composed' else [])], 'bringup')
    bringup.wait_for_output('all 3 nodes up', timeout=UP_TIMEOUT)
    started = pids(bringup, processes)
    # Composed: one process, with every node's own name, namespace and parameters.
    assert set(started) == ({'container'} if layout == 'composed' else
                            {'vdi_sim', 'vdi_estimator', 'vdi_controller'})
    # The mappings win over config/vdi.yaml's /**/vdi_sim section, the paper file applies.
    assert get_parameters(ros_env, '/vdi/vdi_sim', [
        'lockstep', 'real_time_factor', 'publish_clock', 'actuation', 'initial_beta',
        'use_sim_time']) == {
        'lockstep': True, 'real_time_factor': 0.0, 'publish_clock': True, 'actuation': mode,
        'initial_beta': 0.05, 'use_sim_time': False}
    assert get_parameters(ros_env, '/vdi/vdi_controller', ['mode', 'use_sim_time']) == \
        {'mode': mode, 'use_sim_time': True}
    assert get_parameters(ros_env, '/vdi/vdi_estimator', ['use_sim_time', 'actuation']) == \
        {'use_sim_time': True, 'actuation': mode}
    assert stop_within_limit(bringup) == 0
    assert 'exited with' not in bringup.output, bringup.output
    assert not any(running(pid) for name in started for pid in started[name])
