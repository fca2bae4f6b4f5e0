"""Test side of the vdi_sim node tests: a probe node that records and answers, a pure replay."""

import time

from diagnostic_msgs.msg import DiagnosticArray
from rclpy.node import Node
from rclpy.parameter import Parameter as RosParameter
from rclpy.qos import QoSProfile
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Imu
from vdi_msgs.msg import EffortCommand, PendulumState
from vdi_sim.parameters import SIM_SCHEMA
from vdi_sim.plant import Plant, PlantParams
from vdi_sim.profiles import make_profile
from vdi_sim.sensors import Geometry, SensorSimulator
from vdi_sim.sim_node import SimNode

DEFAULTS = SIM_SCHEMA.defaults()
# The PendulumState fields that PlantTruth has too (all but header and mode).
TRUTH_FIELDS = ('beta', 'omega', 'omega_dot', 'theta', 'phi', 'g_tilde', 'base_position',
                'base_velocity', 'base_acceleration', 'base_vertical_acceleration', 'effort',
                'fallen')
# Deep reliable queues: a lost message must be the sim's doing, never the probe's.
RELIABLE_DEEP = QoSProfile(depth=5000)


def stamp_ns(msg):
    """Return the header stamp of msg in integer nanoseconds."""
    return msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec


def make_sim(context, namespace, **parameters):
    """Return a SimNode in namespace with these parameter overrides."""
    return SimNode(context=context, cli_args=['--ros-args', '-r', f'__ns:={namespace}'],
                   parameter_overrides=[RosParameter(name, value=value)
                                        for name, value in parameters.items()])


class Probe:
    """
    Record what the sim publishes; answer each truth with respond(k, truth) unless it is None.

    k is the index of the truth in arrival order. The answer is an EffortCommand stamped with
    the truth's stamp, in `mode`.
    """

    def __init__(self, context, namespace, respond=None, mode=EffortCommand.MODE_TORQUE,
                 topics=('imu/front', 'imu/rear', 'gyro', 'truth', '/clock', '/diagnostics')):
        self.node = Node('sim_probe', namespace=namespace, context=context)
        self.respond = respond
        self.mode = mode
        self.messages = {topic: [] for topic in topics}
        self.received_at = []  # monotonic time of each truth
        types = {'imu/front': Imu, 'imu/rear': Imu, 'imu/left': Imu, 'gyro': Imu,
                 'truth': PendulumState, '/clock': Clock, '/diagnostics': DiagnosticArray}
        for topic in topics:
            callback = self._on_truth if topic == 'truth' else self.messages[topic].append
            self.node.create_subscription(types[topic], topic, callback, RELIABLE_DEEP)
        self.effort = self.node.create_publisher(EffortCommand, 'effort', 10)
        self.sim_name = namespace + '/vdi_sim'

    @property
    def truth(self):
        return self.messages['truth']

    def send(self, effort, stamp, mode=None):
        """Publish an effort with this header stamp (a builtin_interfaces/Time)."""
        msg = EffortCommand(mode=self.mode if mode is None else mode, effort=effort)
        msg.header.stamp = stamp
        self.effort.publish(msg)

    def _on_truth(self, msg):
        self.received_at.append(time.monotonic())
        self.truth.append(msg)
        if self.respond is not None:
            effort = self.respond(len(self.truth) - 1, msg)
            if effort is not None:
                self.send(effort, msg.header.stamp)

    def sim_status(self):
        """Return the latest DiagnosticStatus of the sim as (status, {key: value}), or None."""
        for array in reversed(self.messages['/diagnostics']):
            for status in array.status:
                if status.name == self.sim_name:
                    return status, {value.key: value.value for value in status.values}
        return None


def spin_until(executor, predicate, timeout):
    """Spin until predicate() is true; return whether it became true within timeout s."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if predicate():
            return True
        executor.spin_once(timeout_sec=0.05)
    return predicate()


def spin_for(executor, duration):
    """Spin for duration s of wall time."""
    spin_until(executor, lambda: False, duration)


def pure_run(samples, effort_of, **overrides):
    """
    Run plant and sensors without ROS in the node's sampling order.

    effort_of(k, truth) is the effort held over [t_k, t_k+1). Return [(truth, readings)].
    """
    values = dict(DEFAULTS, **overrides)
    params = PlantParams(values['mass'], values['com_distance'], values['inertia_com'],
                         values['damping'], values['gravity'], values['fall_angle'])
    profile = make_profile(values['base_profile'], values['base_amplitude'],
                           values['base_period'], values['heave_amplitude'],
                           values['heave_period'])
    plant = Plant(params, values['actuation'], profile, values['initial_beta'],
                  values['initial_omega'])
    sensors = SensorSimulator(
        Geometry(values['sensor_distance'], values['sensor_baseline']), values['gravity'],
        values['rate_hz'], values['accel_noise_density'], values['gyro_noise_density'],
        values['gyro_bias'], values['seed'])
    dt = 1.0 / values['rate_hz']
    effort = 0.0
    run = []
    for k in range(samples):
        truth = plant.truth(effort)
        run.append((truth, sensors.sample(truth)))
        effort = effort_of(k, truth)
        plant.step(effort, dt, values['substeps'])
    return run


def truth_values(truth):
    """Return the TRUTH_FIELDS of a PendulumState or a PlantTruth."""
    return tuple(getattr(truth, name) for name in TRUTH_FIELDS)


def vector(msg_vector):
    """Return a geometry_msgs/Vector3 as a tuple."""
    return (msg_vector.x, msg_vector.y, msg_vector.z)
