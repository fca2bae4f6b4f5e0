"""With the environment that ./vdi sets, no packet of the suite leaves the loopback interface."""

import json
import os
import pathlib
import subprocess
import time

from netns import UplinkHost
import pytest
from vdi_common.testing import executable_path

VDI = pathlib.Path(__file__).resolve().parents[1] / 'vdi'
NODES = [('vdi_sim', 'sim_node'), ('vdi_estimator', 'estimator_node'),
         ('vdi_controller', 'controller_node')]


@pytest.fixture
def uplink_host():
    host = UplinkHost()
    yield host
    host.remove()


def run_suite_and_sniff(uplink_host, processes, env, tmp_path, seconds=6.0):
    """Run the three nodes in the host for some seconds; return what left on uplink0."""
    capture = tmp_path / 'uplink.json'
    sniffer = processes(uplink_host.sniffer(capture), 'sniffer')
    sniffer.wait_for_output('sniffing', timeout=10)
    nodes = [processes(uplink_host.command([str(VDI), 'exec', str(executable_path(*node))]),
                       node[1], env=env) for node in NODES]
    time.sleep(seconds)
    for node in nodes:
        assert node.popen.poll() is None, f'{node.name} died:\n{node.output}'
        node.interrupt()
    assert sniffer.interrupt() == 0, sniffer.output
    return json.loads(capture.read_text())


def test_vdi_environment_sends_nothing_off_loopback(uplink_host, processes, ros_env, tmp_path):
    env = dict(ros_env)
    del env['ROS_AUTOMATIC_DISCOVERY_RANGE']   # ./vdi exec must set it by itself
    seen = run_suite_and_sniff(uplink_host, processes, env, tmp_path)
    assert seen == {'ipv4': {}, 'other': {}}


def test_check_sees_multicast_when_discovery_leaves_the_host(
        uplink_host, processes, ros_env, tmp_path):
    # The same run with the subnet range must show DDS multicast, or the check above is blind.
    env = dict(ros_env, ROS_AUTOMATIC_DISCOVERY_RANGE='SUBNET')
    seen = run_suite_and_sniff(uplink_host, processes, env, tmp_path, seconds=3.0)
    assert any(key.startswith('239.255.') for key in seen['ipv4']), seen


def test_vdi_exec_sets_localhost_range_and_a_domain(tmp_path):
    env = {key: value for key, value in os.environ.items()
           if key not in ('ROS_AUTOMATIC_DISCOVERY_RANGE', 'ROS_DOMAIN_ID')}
    result = subprocess.run([str(VDI), 'exec', 'env'], env=env, capture_output=True, text=True,
                            timeout=60)
    variables = dict(line.split('=', 1) for line in result.stdout.splitlines() if '=' in line)
    assert variables['ROS_AUTOMATIC_DISCOVERY_RANGE'] == 'LOCALHOST'
    assert 0 <= int(variables['ROS_DOMAIN_ID']) <= 101
