"""
Each default exists once, in the schemas of the pure modules.

The nodes declare their schema, config/vdi.yaml repeats it exactly, and the ROS-free resolution
of a parameter file (the harness twin's) gives what rcl gives.

Every node is created in-process on a private domain with config/vdi.yaml as its parameter
file (rcl applies it), and its declared values and built objects are compared with the schema
and the pure builders applied to the same file.
"""

import contextlib
import math

import numpy as np
import pytest
import rclpy
from rclpy.context import Context
from rclpy.parameter import Parameter
from suite import CONFIG
from vdi_analysis.parameter_files import flatten_parameters, node_parameters
from vdi_common.testing import private_domain
from vdi_controller.controller_node import ControllerNode
from vdi_controller.parameters import build_controller, CONTROLLER_SCHEMA
from vdi_controller.presets import PRESETS
from vdi_estimator.estimator_node import EstimatorNode
from vdi_estimator.parameters import build_estimator, ESTIMATOR_SCHEMA
from vdi_sim.parameters import build_plant, build_sensors, SIM_SCHEMA
from vdi_sim.sim_node import SimNode
import yaml

NODES = {   # name: (node class, schema)
    'vdi_sim': (SimNode, SIM_SCHEMA),
    'vdi_estimator': (EstimatorNode, ESTIMATOR_SCHEMA),
    'vdi_controller': (ControllerNode, CONTROLLER_SCHEMA),
}
ROS_OWN = {'use_sim_time', 'start_type_description_service'}


@pytest.fixture(scope='module')
def context():
    with private_domain() as domain:
        context = Context()
        rclpy.init(context=context, domain_id=domain)
        yield context
        context.try_shutdown()


@pytest.fixture(params=NODES)
def node(request, context):
    node_class, schema = NODES[request.param]
    with started(node_class, context) as node:
        yield node, schema


def plain(value):
    return list(value) if hasattr(value, 'typecode') or isinstance(value, tuple) else value


def test_node_declares_its_schema_and_the_file_resolves_alike(node):
    node, schema = node
    assert set(node.list_parameters([], 0).names) - ROS_OWN == set(schema.names)
    declared = {name: plain(node.get_parameter(name).value) for name in schema.names}
    resolved = schema.resolve(node_parameters([CONFIG], node.get_fully_qualified_name()))
    assert declared == resolved
    for row in schema.rows:
        assert node.describe_parameter(row.name).description == row.description


@pytest.mark.parametrize('name', NODES)
def test_config_file_repeats_every_default_exactly(name):
    sections = yaml.safe_load(CONFIG.read_text())
    schema = NODES[name][1]
    shared = sections['/**']['ros__parameters']
    section = sections[f'/**/{name}']['ros__parameters']
    flat = {**{key: value for key, value in shared.items() if key in schema.by_name},
            **flatten_parameters(section)}
    defaults = schema.defaults()
    assert flat == defaults
    for row in schema.rows:
        assert type(flat[row.name]) is type(defaults[row.name]), row.name


def test_controller_presets_are_the_preset_table():
    defaults = CONTROLLER_SCHEMA.defaults()
    for mode, preset in PRESETS.items():
        assert {name: defaults[f'{mode}.{name}'] for name in preset} == preset
    assert {name: defaults[name] for name in PRESETS['torque']} == PRESETS['torque']


@contextlib.contextmanager
def started(node_class, context, **node_options):
    """Yield a node of node_class with config/vdi.yaml, destroyed afterwards."""
    node = node_class(context=context, cli_args=['--ros-args', '--params-file', str(CONFIG)],
                      **node_options)
    try:
        yield node
    finally:
        node.destroy_node()


def test_nodes_build_what_the_builders_build(context):
    values = {name: NODES[name][1].resolve(node_parameters([CONFIG], f'/vdi/{name}'))
              for name in NODES}
    # Paused, or it would publish (and draw the noise of) sample 0 at once.
    with started(SimNode, context, parameter_overrides=[Parameter('paused', value=True)]) as sim:
        plant, sensors = build_plant(values['vdi_sim']), build_sensors(values['vdi_sim'])
        assert sim._plant.params == plant.params
        assert sim._plant.truth(0.0) == plant.truth(0.0)
        # Same noise model and seed: the same readings of the same truth.
        for _ in range(3):
            a, b = sim._sensors.sample(plant.truth(0.0)), sensors.sample(plant.truth(0.0))
            assert np.array_equal(a.front, b.front) and np.array_equal(a.gyro, b.gyro)
    with started(EstimatorNode, context) as estimator:
        built = build_estimator(values['vdi_estimator'])
        assert type(estimator._estimator) is type(built)
        reading = ([0.3, 0.0, 9.7], [0.31, 0.0, 9.69], 0.02, 1.2e-4, 3.4e-6)
        for t in (0.0, 0.01, 0.02):
            assert estimator._estimator.update(t, *reading) == built.update(t, *reading)
    with started(ControllerNode, context) as controller:
        built = build_controller(values['vdi_controller'])
        assert type(controller._controller) is type(built)
        for attribute in ('alpha', 'k', 'effort_limit', 'max_inclination', 'gamma',
                          'theta_hat_initial', 'theta_hat_min', 'theta_hat_max'):
            assert np.array_equal(getattr(controller._controller, attribute),
                                  getattr(built, attribute)), attribute
        assert math.isfinite(built.effort_limit)
