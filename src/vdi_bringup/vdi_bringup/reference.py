"""
The pure-harness twin of a ROS run: the same parameter files, the same scenario, no ROS.

`node_parameters` reads ROS 2 parameter files the way rcl applies them to one node (later files
and more specific keys win; nested mappings become dotted names), and `scenario_from_system`
turns the parameters a system file gives the sim, the estimator and the controller into a
`vdi_controller.harness.Scenario`. The
harness follows the same sampling convention and random stream as the lockstep ROS loop, so its
trajectory is the reference the demo and the system tests compare the ROS loop with.
"""

import fnmatch

from vdi_controller.harness import Scenario
from vdi_sim.plant import PlantParams
from vdi_sim.profiles import make_profile
from vdi_sim.sensors import Geometry
import yaml

CONTROLLER_PARAMETERS = ('alpha', 'k', 'gamma', 'theta_hat_initial', 'theta_hat_min',
                         'theta_hat_max', 'effort_limit', 'max_inclination')


def _flatten(mapping, prefix=''):
    flat = {}
    for key, value in mapping.items():
        if isinstance(value, dict):
            flat.update(_flatten(value, f'{prefix}{key}.'))
        else:
            flat[f'{prefix}{key}'] = value
    return flat


def _matches(pattern, node):
    # rcl: '/**' is any namespace depth, '/*' one token; a bare name is in the root namespace.
    pattern = pattern if pattern.startswith('/') else '/' + pattern
    if pattern.startswith('/**/'):
        return pattern == '/**/' + node.rsplit('/', 1)[-1] or fnmatch.fnmatchcase(node, pattern)
    return pattern == '/**' or fnmatch.fnmatchcase(node, pattern)


def node_parameters(files, node, overrides=None):
    """Return the parameters files give the node (fully qualified, e.g. /vdi/vdi_sim)."""
    values = {}
    for path in files:
        with open(path) as stream:
            document = yaml.safe_load(stream) or {}
        # Within a file a wildcard entry applies before the node's own entry.
        for pattern in sorted(document, key=lambda p: '*' not in p):
            if _matches(pattern, node):
                values.update(_flatten(document[pattern].get('ros__parameters', {})))
    values.update(overrides or {})
    return values


def scenario_from_system(system, duration, sim='vdi_sim', estimator='vdi_estimator',
                         controller='vdi_controller'):
    """Return the harness scenario that the system's three nodes (named so) would run."""
    def parameters(name):
        spec = system.node(name)
        fully_qualified = f"{spec.namespace or '/vdi'}/{name}".replace('//', '/')
        return node_parameters(spec.parameter_files, fully_qualified, spec.parameter_overrides)
    return scenario(parameters(sim), parameters(estimator), parameters(controller), duration)


def scenario(sim, estimator, controller, duration):
    """Return the harness scenario of the nodes' parameters (dicts, ROS names)."""
    mode = controller.get('mode', 'torque')
    if sim.get('actuation', 'torque') != mode:
        raise ValueError(f"the sim is actuated by {sim.get('actuation')!r} but the controller "
                         f'runs in {mode!r} mode')
    plant = PlantParams(**{field: sim[name] for field, name in (
        ('mass', 'mass'), ('com_distance', 'com_distance'), ('inertia_com', 'inertia_com'),
        ('damping', 'damping'), ('gravity', 'gravity'), ('fall_angle', 'fall_angle'))
        if name in sim})
    profile = make_profile(sim.get('base_profile', 'none'), sim.get('base_amplitude', 0.0),
                           sim.get('base_period', 1.0), sim.get('heave_amplitude', 0.0),
                           sim.get('heave_period', 1.0))
    gains = {name: controller.get(name, controller.get(f'{mode}.{name}'))
             for name in CONTROLLER_PARAMETERS}
    if mode == 'acceleration':
        gains.update(acceleration_target=controller.get('acceleration_target', 'dea'),
                     gravity=plant.gravity)
    estimator_options = {name: estimator[name] for name in (
        'centripetal_source', 'min_g_tilde', 'gyro_bias') if name in estimator}
    return Scenario(
        mode=mode, initial_beta=sim.get('initial_beta', 0.0),
        initial_omega=sim.get('initial_omega', 0.0), duration=duration,
        rate_hz=sim.get('rate_hz', 100.0), substeps=sim.get('substeps', 4), plant=plant,
        geometry=Geometry(sim.get('sensor_distance', 2.0), sim.get('sensor_baseline', 0.25)),
        accel_noise_density=sim['accel_noise_density'],
        gyro_noise_density=sim['gyro_noise_density'], gyro_bias=sim.get('gyro_bias', 0.0),
        seed=sim.get('seed', 0), base_profile=profile, controller=gains,
        estimator_mode=estimator.get('mode', 'closed_form'), estimator=estimator_options)
