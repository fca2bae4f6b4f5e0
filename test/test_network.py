"""
The three nodes on three hosts (network namespaces), unicast discovery only, then 10% loss.

Sim, estimator and controller each run in a namespace of their own, joined by a bridge, with
`ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST` and `ROS_STATIC_PEERS` naming the other two hosts.
A sniffer on the bridge checks that every packet is unicast between the hosts; the recorder on
the sim's host records the truth, from which the balance is judged. In the lossy variant a
user-space hub (lossy_hub.py) takes the bridge's place and drops 10% of the frames: the kernel
here has no netem, and the hub does the same on any kernel.
"""

import ipaddress
import json
import math
import os
import signal
import time

from netns import BridgedHosts
import numpy as np
import pytest
from rosbags.highlevel import AnyReader
from suite import node_command
from vdi_common.testing import executable_path

ROLES = ['sim', 'estimator', 'controller']
# Real time, the first sample only once the loop is connected (discovery across the hosts takes
# seconds, and the leaning body would fall meanwhile).
SIM = {'rate_hz': 100.0, 'real_time_factor': 1.0, 'lockstep': False, 'initial_beta': 0.05,
       'start_when_matched': True}
SETTLE_SECONDS, MEASURED_SECONDS = 6.0, 10.0
# What each loop node prints once it is up.
READY = {'estimator': 'inputs /vdi/imu/front', 'controller': 'waiting for inclination'}


@pytest.fixture
def network(request):
    hosts = BridgedHosts(len(ROLES), lossy=getattr(request, 'param', False))
    yield hosts
    hosts.remove()


def read_truth(bag):
    """Return (stamps in s, theta in rad) of the recorded truth."""
    stamps, theta = [], []
    with AnyReader([bag]) as reader:
        connections = [c for c in reader.connections if c.topic == '/vdi/truth']
        for connection, _, raw in reader.messages(connections=connections):
            message = reader.deserialize(raw, connection.msgtype)
            stamps.append(message.header.stamp.sec + 1e-9 * message.header.stamp.nanosec)
            theta.append(message.theta)
    return np.array(stamps), np.array(theta)


def run_loop_across_hosts(network, processes, ros_env, tmp_path, loss_percent=0):
    """Run the loop, loss from SETTLE_SECONDS on; return (theta RMS, max deg, hub counts)."""
    capture = tmp_path / 'hub.json'
    if network.lossy:
        sniffer = processes(network.lossy_hub_command(capture, loss_percent), 'lossy_hub')
        sniffer.wait_for_output('forwarding', timeout=10)
    else:
        sniffer = processes(network.sniffer(capture), 'sniffer')
        sniffer.wait_for_output('sniffing', timeout=10)
    # The sim last, once the others are up: it runs in real time and the body starts leaning,
    # so a loop still discovering its peers would let it fall before the test begins.
    started = {}
    for index, role in sorted(enumerate(ROLES), key=lambda item: item[1] == 'sim'):
        if role == 'sim':
            for other, ready in READY.items():
                started[other].wait_for_output(ready, timeout=30)
            time.sleep(1.0)
        command = node_command(role, SIM if role == 'sim' else None, directory=tmp_path)
        started[role] = processes(network.command(index, command), role,
                                  env=network.peers_env(index, ros_env))
    bag = tmp_path / 'truth_bag'
    recorder = processes(
        network.command(0, [str(executable_path('vdi_bringup', 'record')), '-o', str(bag),
                            '/vdi/truth', '--duration', str(SETTLE_SECONDS + MEASURED_SECONDS)]),
        'record', env=network.peers_env(0, ros_env))
    time.sleep(SETTLE_SECONDS)
    if network.lossy:
        os.kill(sniffer.popen.pid, signal.SIGUSR1)   # ip netns exec runs the hub in its place
    assert recorder.popen.wait(MEASURED_SECONDS + 30) == 0, recorder.output
    assert sniffer.interrupt() == 0, sniffer.output

    stamps, theta = read_truth(bag)
    assert len(stamps) > 0.8 * 100 * MEASURED_SECONDS, recorder.output
    measured = theta[stamps > stamps[-1] - MEASURED_SECONDS + 2.0]
    rms = math.degrees(float(np.sqrt(np.mean(measured ** 2))))
    return rms, math.degrees(float(np.max(np.abs(measured)))), json.loads(capture.read_text())


def assert_unicast_between_hosts(network, counted):
    seen = counted['ipv4']
    assert seen, 'the sniffer saw nothing: the check is blind'
    for key, count in seen.items():
        destination, protocol = key.split()
        assert not ipaddress.ip_address(destination).is_multicast, (key, count)
        # ICMP here is 'port unreachable' from a peer, still unicast between the hosts.
        assert destination in network.addresses and protocol in ('udp', 'icmp'), (key, count)


def test_loop_across_three_hosts_is_unicast_only_and_balances(
        network, processes, ros_env, tmp_path):
    rms, peak, counted = run_loop_across_hosts(network, processes, ros_env, tmp_path)
    print(f'theta across three hosts: RMS {rms:.3f} deg, max {peak:.3f} deg')
    assert rms < 0.5 and peak < 2.0
    assert_unicast_between_hosts(network, counted)


@pytest.mark.parametrize('network', [True], indirect=True, ids=['lossy_hub'])
def test_loop_across_three_hosts_balances_under_10_percent_loss(
        network, processes, ros_env, tmp_path):
    rms, peak, counted = run_loop_across_hosts(network, processes, ros_env, tmp_path,
                                               loss_percent=10)
    frames = counted['dropped'] + counted['forwarded']
    print(f'theta across three hosts, 10% loss: RMS {rms:.3f} deg, max {peak:.3f} deg; the hub '
          f'dropped {counted["dropped"]} of {frames} frames')
    assert 0.08 < counted['dropped'] / frames < 0.12   # thousands of frames: spread ~0.3%
    # Still balanced, if coarser: a tenth of the inclinations and a quarter of the sample sets
    # (one of three topics lost) are missing. Measured here: RMS 0.41-0.49, max 0.96-1.48 deg.
    assert rms < 1.0 and peak < 3.0
    assert_unicast_between_hosts(network, counted)
