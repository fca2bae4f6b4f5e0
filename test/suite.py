"""
Pieces the system tests share: start vdi nodes as processes, and a probe node to watch them.

`RosProbe` is an rclpy node in its own context on the test's domain, spun in a background
thread: it records topics, publishes, calls services and sets parameters (ros2cli is not
installed here, so the tests do what `ros2 topic`, `ros2 service` and `ros2 param` would).
"""

import pathlib
import threading
import time

from rcl_interfaces.srv import SetParameters
import rclpy
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import QoSProfile, ReliabilityPolicy
from vdi_bringup.container import write_spec
from vdi_common import testing

ROOT = pathlib.Path(__file__).resolve().parents[1]
CONFIG = ROOT / 'config' / 'vdi.yaml'
RESEND_PERIOD = 2.0   # s before a service request is sent again
EXECUTABLES = {   # role: (package, executable, node name)
    'sim': ('vdi_sim', 'sim_node', 'vdi_sim'),
    'estimator': ('vdi_estimator', 'estimator_node', 'vdi_estimator'),
    'controller': ('vdi_controller', 'controller_node', 'vdi_controller'),
}


def node_command(role, parameters=None, namespace='/vdi', directory=None):
    """Return the command line of a vdi node: config/vdi.yaml, then overrides in directory."""
    package, executable, name = EXECUTABLES[role]
    return testing.node_command(package, executable, name, [CONFIG], parameters, namespace,
                                directory)


LAYOUTS = ('separate', 'composed')


def start_suite(processes, parameters=None, namespace='/vdi', roles=('sim', 'estimator',
                                                                     'controller'),
                layout='separate'):
    """
    Start nodes with per-role parameter overrides; return {role: ChildProcess}.

    layout 'composed' runs them all in one `container` process, with the ROS arguments their
    own processes would get (as `bringup --composed` does): every role maps to that process.
    """
    parameters = parameters or {}
    commands = {role: node_command(role, parameters.get(role), namespace, processes.directory)
                for role in roles}
    suffix = namespace.replace('/', '_')
    if layout == 'separate':
        return {role: processes(command, f'{role}{suffix}') for role, command in commands.items()}
    spec = processes.directory / f'composed{suffix}.json'
    write_spec(spec, [(*EXECUTABLES[role], command) for role, command in commands.items()])
    container = processes([str(testing.executable_path('vdi_bringup', 'container')), str(spec)],
                          f'container{suffix}')
    return dict.fromkeys(roles, container)


class Recording(list):
    """What RosProbe.record receives, with the subscription that receives it."""

    subscription = None


class RosProbe:
    """A test node on the given domain: record topics, publish, call services, set parameters."""

    def __init__(self, domain_id, name='vdi_test_probe'):
        self.context = Context()
        rclpy.init(context=self.context, domain_id=domain_id)
        self.node = Node(name, context=self.context)
        self._executor = SingleThreadedExecutor(context=self.context)
        self._executor.add_node(self.node)
        self._lock = threading.Lock()
        self._clients = {}
        self._thread = threading.Thread(target=self._spin, daemon=True)
        self._thread.start()

    def _spin(self):
        while self.context.ok():
            try:
                self._executor.spin_once(timeout_sec=0.05)
            except Exception:   # the context was shut down under us
                if self.context.ok():
                    raise

    def record(self, topic, message_type, depth=10000):
        """
        Return a list that receives (receive time, message) of topic from now on.

        Its `subscription` tells when a publisher is matched on the probe's side.
        """
        received = Recording()
        qos = QoSProfile(depth=depth, reliability=ReliabilityPolicy.RELIABLE)

        def on_message(message):
            with self._lock:
                received.append((time.monotonic(), message))
        received.subscription = self.node.create_subscription(message_type, topic, on_message,
                                                              qos)
        return received

    def publisher(self, topic, message_type, depth=10000):
        return self.node.create_publisher(message_type, topic, depth)

    def wait_until(self, predicate, timeout):
        """Return True as soon as predicate() is true, False after timeout seconds."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            with self._lock:
                if predicate():
                    return True
            time.sleep(0.02)
        with self._lock:
            return bool(predicate())

    def call(self, service, service_type, request, timeout=10.0):
        """Call a service; return the response, or fail with an AssertionError."""
        client = self._clients.get(service)
        if client is None:
            client = self._clients[service] = self.node.create_client(service_type, service)
        assert client.wait_for_service(timeout_sec=timeout), f'no service {service}'
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            # A request sent before the server's side of a new match is complete is lost
            # (a known race of ROS 2 services): ask again. The services here are idempotent.
            future = client.call_async(request)
            resend_at = min(deadline, time.monotonic() + RESEND_PERIOD)
            while not future.done() and time.monotonic() < resend_at:
                time.sleep(0.01)
            if future.done():
                return future.result()
            client.remove_pending_request(future)
        raise AssertionError(f'{service} did not answer within {timeout} s')

    def set_parameters(self, node_name, values, timeout=10.0):
        """Set parameters of a node (e.g. '/vdi/vdi_controller'); return the results."""
        request = SetParameters.Request(parameters=[
            Parameter(name, value=value).to_parameter_msg() for name, value in values.items()])
        return self.call(f'{node_name}/set_parameters', SetParameters, request,
                         timeout).results

    def close(self):
        self.context.try_shutdown()
        self._thread.join(5)
