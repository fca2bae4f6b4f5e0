"""Every executable of ros-api.md is where 'ros2 run' looks, starts, and stops on SIGINT."""

import os
import subprocess
import threading
import time

import pytest
import rclpy
from rclpy.context import Context
from rclpy.node import Node
from vdi_common.testing import executable_path
from vdi_msgs.msg import EffortCommand

NODES = [
    ('vdi_sim', 'sim_node', 'vdi_sim'),
    ('vdi_estimator', 'estimator_node', 'vdi_estimator'),
    ('vdi_controller', 'controller_node', 'vdi_controller'),
]
ATTEMPTS = 8   # the race is one of timing: several stops, each while messages are taken
TOOLS = [
    ('vdi_bringup', 'bringup'), ('vdi_bringup', 'record'), ('vdi_bringup', 'play'),
    ('vdi_bringup', 'echo'), ('vdi_bringup', 'plot'), ('vdi_bringup', 'demo'),
    ('vdi_bringup', 'container'), ('vdi_analysis', 'sweep'), ('vdi_analysis', 'identify'),
    ('vdi_analysis', 'tune'), ('vdi_analysis', 'reprocess'),
    ('vdi_analysis', 'calibrate_mounting'),
]


@pytest.mark.parametrize('package,executable', [n[:2] for n in NODES] + TOOLS)
def test_installed_where_ros2_run_looks(package, executable):
    path = executable_path(package, executable)
    assert path.is_file(), path
    assert os.access(path, os.X_OK), f'{path} is not executable'


def wait_for_node(env, name, namespace, timeout):
    """Return True once a node of that name is in the graph of env's ROS domain."""
    context = Context()
    rclpy.init(context=context, domain_id=int(env['ROS_DOMAIN_ID']))
    try:
        observer = Node('vdi_test_observer', context=context)
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if (name, namespace) in observer.get_node_names_and_namespaces():
                return True
            time.sleep(0.1)
        return False
    finally:
        context.try_shutdown()


@pytest.mark.parametrize('package,executable,node_name', NODES)
def test_node_starts_and_stops_on_sigint(processes, ros_env, package, executable, node_name):
    node = processes([str(executable_path(package, executable))], executable)
    assert wait_for_node(ros_env, node_name, '/vdi', timeout=15.0), node.output
    started = time.monotonic()
    assert node.interrupt(timeout=5.0) == 0, node.output
    assert time.monotonic() - started < 5.0


def test_sim_stops_cleanly_on_sigint_while_flooded_with_efforts(processes, ros_env, probe):
    # Ctrl-C while messages are being taken must still exit 0, without a traceback.
    effort = probe.publisher('/vdi/effort', EffortCommand)
    flooding = threading.Event()

    def flood():
        while flooding.is_set():
            effort.publish(EffortCommand(mode=EffortCommand.MODE_TORQUE))
    for attempt in range(ATTEMPTS):
        sim = processes([str(executable_path('vdi_sim', 'sim_node'))], f'sim_{attempt}')
        assert probe.wait_until(lambda: effort.get_subscription_count() == 1, 15.0), sim.output
        flooding.set()
        flooder = threading.Thread(target=flood)
        flooder.start()
        try:
            time.sleep(0.5)
            assert sim.interrupt(timeout=5.0) == 0, sim.output
        finally:
            flooding.clear()
            flooder.join(5.0)
        assert 'Traceback' not in sim.output, sim.output
        assert probe.wait_until(lambda: effort.get_subscription_count() == 0, 15.0)


@pytest.mark.parametrize('package,executable', TOOLS)
def test_tool_has_help(ros_env, package, executable):
    result = subprocess.run(
        [str(executable_path(package, executable)), '--help'], env=ros_env,
        capture_output=True, text=True, timeout=30)
    assert result.returncode == 0, result.stderr
    assert 'usage:' in result.stdout
