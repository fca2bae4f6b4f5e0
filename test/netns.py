"""
Test hosts in network namespaces: a bridged network of hosts, or one host with a dead-end uplink.

Nothing is created in the host's own namespace. In `BridgedHosts` each host namespace has its
loopback and one veth end with an address from 198.18.0.0/15 (RFC 2544, benchmarking); the
other veth ends sit on a bridge inside a hub namespace, or, for packet loss without the kernel's
netem, on nothing: lossy_hub.py forwards between them. `UplinkHost` is one namespace whose
default route leads into a dead-end veth, so anything not sent to loopback shows up there.
`remove()` deletes the namespaces, and with them every interface the test made.
"""

import pathlib
import subprocess
import sys
import time
import uuid

SUBNET = '198.18.{}.{}'
SNIFFER = pathlib.Path(__file__).with_name('sniff.py')
LOSSY_HUB = pathlib.Path(__file__).with_name('lossy_hub.py')


def _ip(*args, namespace=None):
    command = ['ip'] + (['netns', 'exec', namespace, 'ip'] if namespace else []) + list(args)
    subprocess.run(command, check=True, capture_output=True, text=True, timeout=10)


def _add_namespace(namespace, created):
    _ip('netns', 'add', namespace)
    created.append(namespace)
    # No IPv6 (neighbour discovery) and IGMPv2 (no reports for 224.0.0.1): the kernel itself
    # puts no multicast on the links, so anything seen there is the test processes' own.
    subprocess.run(['ip', 'netns', 'exec', namespace, 'sysctl', '-qw',
                    'net.ipv6.conf.all.disable_ipv6=1', 'net.ipv6.conf.default.disable_ipv6=1',
                    'net.ipv4.conf.all.force_igmp_version=2'],
                   check=True, capture_output=True, timeout=10)
    _ip('link', 'set', 'lo', 'up', namespace=namespace)


def _wait_until_running(namespace, interface, timeout=10.0):
    """
    Wait until the interface's operational state is up.

    A process started before that (its carrier comes a moment after 'link set up') sees no
    usable interface: Fast DDS would then announce only its loopback address.
    """
    deadline = time.monotonic() + timeout
    while True:
        state = subprocess.run(['ip', 'netns', 'exec', namespace, 'cat',
                                f'/sys/class/net/{interface}/operstate'],
                               capture_output=True, text=True, timeout=10).stdout.strip()
        if state == 'up':
            return
        if time.monotonic() > deadline:
            raise RuntimeError(f'{interface} in {namespace} still {state!r} after {timeout} s')
        time.sleep(0.05)


def _remove_namespaces(created):
    for namespace in reversed(created):
        subprocess.run(['ip', 'netns', 'del', namespace], capture_output=True, timeout=10)
    created.clear()


def sniffer_command(namespace, interface, output_path):
    """Return the command that records every IPv4 destination seen on an interface."""
    return ['ip', 'netns', 'exec', namespace, sys.executable, str(SNIFFER), interface,
            str(output_path)]


class BridgedHosts:
    """
    Hosts h0..h(n-1) at 198.18.<net>.1..n on one bridge, removed by remove().

    With lossy=True there is no bridge: the process of lossy_hub_command() joins the hosts.
    """

    def __init__(self, hosts, net=7, lossy=False):
        self.lossy = lossy
        tag = uuid.uuid4().hex[:6]
        self.hub = f'vdi-hub-{tag}'
        self.hosts = [f'vdi-h{i}-{tag}' for i in range(hosts)]
        self.addresses = [SUBNET.format(net, i + 1) for i in range(hosts)]
        self._created = []
        try:
            self._create(tag)
        except Exception:
            self.remove()
            raise

    def _create(self, tag):
        for namespace in [self.hub] + self.hosts:
            _add_namespace(namespace, self._created)
        if not self.lossy:
            # No multicast snooping: its router discovery would be multicast of the bridge's.
            _ip('link', 'add', 'br0', 'type', 'bridge', 'mcast_snooping', '0',
                namespace=self.hub)
            # Promiscuous, so that the sniffer on br0 sees the frames bridged between hosts.
            _ip('link', 'set', 'br0', 'promisc', 'on', 'up', namespace=self.hub)
        for index, (host, address) in enumerate(zip(self.hosts, self.addresses)):
            # Created inside the hub so that no interface ever appears in the host namespace.
            _ip('link', 'add', f'p{index}', 'type', 'veth', 'peer', 'name', 'eth0',
                'netns', host, namespace=self.hub)
            hub_side = ['promisc', 'on'] if self.lossy else ['master', 'br0']
            _ip('link', 'set', f'p{index}', *hub_side, 'up', namespace=self.hub)
            _ip('addr', 'add', f'{address}/24', 'dev', 'eth0', namespace=host)
            _ip('link', 'set', 'eth0', 'up', namespace=host)
        for host in self.hosts:
            _wait_until_running(host, 'eth0')

    def command(self, host_index, args):
        """Return args wrapped to run inside host host_index."""
        return ['ip', 'netns', 'exec', self.hosts[host_index]] + list(args)

    def peers_env(self, host_index, env):
        """Return env for a ROS process on host host_index: unicast to the other hosts only."""
        env = dict(env)
        env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
        env['ROS_STATIC_PEERS'] = ';'.join(
            address for index, address in enumerate(self.addresses) if index != host_index)
        # UDP only: shared memory would bypass the links, and their loss, between namespaces.
        env['FASTDDS_BUILTIN_TRANSPORTS'] = 'UDPv4'
        return env

    def sniffer(self, output_path):
        """Return the command that records every IPv4 destination seen on the bridge."""
        assert not self.lossy, 'the lossy hub counts the frames itself'
        return sniffer_command(self.hub, 'br0', output_path)

    def lossy_hub_command(self, output_path, loss_percent, seed=1):
        """Return the command of the hub that joins the hosts and, after SIGUSR1, drops frames."""
        assert self.lossy, 'the hosts are on a bridge'
        return ['ip', 'netns', 'exec', self.hub, sys.executable, str(LOSSY_HUB),
                str(output_path), str(loss_percent), str(seed),
                *(f'p{index}' for index in range(len(self.hosts)))]

    def remove(self):
        _remove_namespaces(self._created)


class UplinkHost:
    """One namespace with loopback and a default route into a dead-end interface, uplink0."""

    ADDRESS = '198.18.9.1'

    def __init__(self):
        self.namespace = f'vdi-up-{uuid.uuid4().hex[:6]}'
        self._created = []
        try:
            _add_namespace(self.namespace, self._created)
            # A veth pair whose far end leads nowhere: the kernel here has no dummy devices.
            _ip('link', 'add', 'uplink0', 'type', 'veth', 'peer', 'name', 'sink0',
                namespace=self.namespace)
            _ip('link', 'set', 'sink0', 'up', namespace=self.namespace)
            _ip('addr', 'add', f'{self.ADDRESS}/24', 'dev', 'uplink0', namespace=self.namespace)
            _ip('link', 'set', 'uplink0', 'up', namespace=self.namespace)
            _ip('route', 'add', 'default', 'dev', 'uplink0', namespace=self.namespace)
            _wait_until_running(self.namespace, 'uplink0')
        except Exception:
            self.remove()
            raise

    def command(self, args):
        return ['ip', 'netns', 'exec', self.namespace] + list(args)

    def sniffer(self, output_path):
        return sniffer_command(self.namespace, 'uplink0', output_path)

    def remove(self):
        _remove_namespaces(self._created)
