"""
The three nodes on three hosts (network namespaces), unicast discovery only, then 10% loss.

Sim, estimator and controller each run in a namespace of their own, joined by a bridge, with
`ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST` and `ROS_STATIC_PEERS` naming the other two hosts.
A sniffer on the bridge checks that every packet is unicast between the hosts; the recorder on
the sim's host records the truth, from which the balance is judged with and without loss.
"""

import ipaddress
import json
import math
import time

from conftest import executable_path
from netns import BridgedHosts
import numpy as np
import pytest
from rosbags.highlevel import AnyReader
from suite import node_command

ROLES = ['sim', 'estimator', 'controller']
SIM = {'rate_hz': 100.0, 'real_time_factor': 1.0, 'lockstep': False, 'initial_beta': 0.05}
CLEAN_SECONDS, LOSSY_SECONDS = 8.0, 12.0


@pytest.fixture
def network():
    hosts = BridgedHosts(len(ROLES))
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


def test_loop_across_three_hosts_unicast_only_and_under_loss(
        network, processes, ros_env, tmp_path):
    capture = tmp_path / 'bridge.json'
    sniffer = processes(network.sniffer(capture), 'sniffer')
    sniffer.wait_for_output('sniffing', timeout=10)
    for index, role in enumerate(ROLES):
        parameters = SIM if role == 'sim' else None
        command = node_command(role, parameters, directory=tmp_path)
        processes(network.command(index, command), role, env=network.peers_env(index, ros_env))
    bag = tmp_path / 'truth_bag'
    recorder = processes(
        network.command(0, [str(executable_path('vdi_bringup', 'record')), '-o', str(bag),
                            '/vdi/truth', '--duration', str(CLEAN_SECONDS + LOSSY_SECONDS + 4)]),
        'record', env=network.peers_env(0, ros_env))
    time.sleep(4.0 + CLEAN_SECONDS)
    network.set_loss(10)
    time.sleep(LOSSY_SECONDS)
    assert recorder.popen.wait(30) == 0, recorder.output
    assert sniffer.interrupt() == 0, sniffer.output

    stamps, theta = read_truth(bag)
    assert len(stamps) > 0.8 * 100 * (CLEAN_SECONDS + LOSSY_SECONDS), recorder.output
    lossy = stamps > stamps[-1] - LOSSY_SECONDS + 2.0
    clean = (stamps > stamps[0] + 3.0) & (stamps < stamps[-1] - LOSSY_SECONDS)
    rms = {name: math.degrees(float(np.sqrt(np.mean(theta[mask] ** 2))))
           for name, mask in (('clean', clean), ('10% loss', lossy))}
    print(f'theta RMS across three hosts: {rms}')
    assert rms['clean'] < 0.5 and rms['10% loss'] < 0.5, rms
    assert np.max(np.abs(theta[lossy])) < math.radians(2.0)

    seen = json.loads(capture.read_text())['ipv4']
    peers = set(network.addresses)
    assert seen, 'the sniffer saw nothing: the check is blind'
    for key, count in seen.items():
        destination, protocol = key.split()
        assert not ipaddress.ip_address(destination).is_multicast, (key, count)
        # ICMP here is 'port unreachable' from a peer, still unicast between the hosts.
        assert destination in peers and protocol in ('udp', 'icmp'), (key, count)
