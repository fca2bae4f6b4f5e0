"""
The pure-harness twin of a ROS run: the same parameter files, the same scenario, no ROS.

`scenario_from_system` reads a system file's parameter files the way rcl applies them to each
node (`vdi_analysis.parameter_files.node_parameters`) and turns what they give the sim, the
estimator and the controller into a `vdi_analysis.harness.Scenario`. The values are resolved
against the nodes' own schemas and turned into objects by the same builders the nodes use, so a
default or a range exists once.
The harness follows the same sampling convention and random stream as the lockstep ROS loop, so
its trajectory is the reference the demo and the system tests compare the ROS loop with.
"""

from vdi_analysis.harness import Scenario
from vdi_analysis.parameter_files import node_parameters
from vdi_controller.parameters import controller_arguments, CONTROLLER_SCHEMA
from vdi_estimator.parameters import estimator_arguments, ESTIMATOR_SCHEMA
from vdi_sim.parameters import base_profile, plant_params, sensor_geometry, SIM_SCHEMA


def scenario_from_system(system, duration, sim='vdi_sim', estimator='vdi_estimator',
                         controller='vdi_controller'):
    """Return the harness scenario that the system's three nodes (named so) would run."""
    def parameters(name):
        spec = system.node(name)
        fully_qualified = f"{spec.namespace or '/vdi'}/{name}".replace('//', '/')
        return node_parameters(spec.parameter_files, fully_qualified, spec.parameter_overrides)
    return scenario(parameters(sim), parameters(estimator), parameters(controller), duration)


def scenario(sim, estimator, controller, duration):
    """
    Return the harness scenario of the nodes' parameters (dicts of what files give, ROS names).

    Raise vdi_common.schema.ParameterError where a node would refuse to start, ValueError when
    the sim's actuation, or the estimator's (unless none), is not the controller's mode.
    """
    sim = SIM_SCHEMA.resolve(sim)
    estimator_mode, estimator_options = estimator_arguments(ESTIMATOR_SCHEMA.resolve(estimator))
    mode, gains = controller_arguments(CONTROLLER_SCHEMA.resolve(controller))
    if sim['actuation'] != mode:
        raise ValueError(f"the sim is actuated by {sim['actuation']!r} but the controller "
                         f'runs in {mode!r} mode')
    if estimator_options['actuation'] not in (None, mode):
        raise ValueError(f"the estimator models {estimator_options['actuation']!r} efforts but "
                         f'the controller runs in {mode!r} mode')
    return Scenario(
        mode=mode, initial_beta=sim['initial_beta'], initial_omega=sim['initial_omega'],
        duration=duration, rate_hz=sim['rate_hz'], substeps=sim['substeps'],
        plant=plant_params(sim), geometry=sensor_geometry(sim),
        accel_noise_density=sim['accel_noise_density'],
        gyro_noise_density=sim['gyro_noise_density'], gyro_bias=sim['gyro_bias'],
        seed=sim['seed'], base_profile=base_profile(sim), controller=gains,
        estimator_mode=estimator_mode, estimator=estimator_options)
