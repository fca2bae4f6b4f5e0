"""
The vdi_sim node's parameters and what they build (ROS-free).

`SIM_SCHEMA` is the one list of the sim's parameters: the node declares it, and the harness twin
of a ROS run (`vdi_bringup.reference`) resolves a parameter file against it. The builders turn
resolved values into the pure objects, the same for both.
"""

from dataclasses import replace
import math

from vdi_common.actuation import ACTUATIONS
from vdi_common.mounting import MOUNTED_SENSORS, mounting_parameters
from vdi_common.schema import Parameter, Schema, SHARED_PARAMETERS
from vdi_sim.mujoco_plant import MujocoPlant
from vdi_sim.plant import Plant, PlantParams
from vdi_sim.profiles import make_profile, PROFILE_KINDS
from vdi_sim.sensors import DEFAULT_ACCEL_NOISE_DENSITY, DEFAULT_GYRO_NOISE_DENSITY
from vdi_sim.sensors import Geometry, SensorSimulator, TWO_AXIS_SENSORS, TwoAxisSensorNoise

BACKENDS = ('builtin', 'mujoco')

# Set at run time through the parameter callback; the rest is read-only.
DYNAMIC_PARAMETERS = ('real_time_factor', 'lockstep', 'lockstep_timeout', 'effort_timeout',
                      'paused')

_PLANT = PlantParams()


def _row(name, default, description, **limits):
    return Parameter(name, default, description, read_only=name not in DYNAMIC_PARAMETERS,
                     **limits)


# What only the 3-D plant has: with the builtin backend these must keep their defaults.
MUJOCO_ONLY = ('model_file', 'sway_amplitude', 'initial_roll', 'initial_roll_rate')


def check_sim_parameters(values):
    """Return why the whole set cannot run together, or None."""
    if values['backend'] == 'builtin':
        for name in MUJOCO_ONLY:
            if values[name] != SIM_SCHEMA_DEFAULTS[name]:
                return (f"parameter '{name}': {values[name]!r} needs backend mujoco (the builtin "
                        f'plant is planar); must be {SIM_SCHEMA_DEFAULTS[name]!r}')
    elif values['actuation'] != 'torque':
        return ("parameter 'actuation': backend mujoco takes torques only (its base follows the "
                'prescribed profiles)')
    if values['actuation'] == 'acceleration' and values['base_profile'] != 'none':
        return ("parameter 'base_profile': must be none with actuation acceleration (a_h "
                'follows from the force; heave_amplitude may be set)')
    if abs(values['initial_beta']) >= values['fall_angle']:
        return (f"parameter 'initial_beta': |{values['initial_beta']}| is at or beyond "
                f"fall_angle {values['fall_angle']}")
    return None


# The plant and the sensors are built once: the shared geometry is read-only here.
_MOUNTING_ROWS = mounting_parameters(read_only=True)
SIM_SCHEMA = Schema([replace(row, read_only=True) for row in SHARED_PARAMETERS] + [
    *_MOUNTING_ROWS,
    _row('backend', 'builtin', 'plant: the planar builtin one, or the 3-D MuJoCo model '
         '(roll and pitch, base moving in x, y, z)', choices=BACKENDS),
    _row('model_file', '', 'MJCF of the mujoco backend; empty: the packaged model, with the '
         'plant and geometry parameters written into it (a file of its own keeps its values)'),
    _row('rate_hz', 100.0, 'sensor sample rate, Hz', low=1.0, high=2000.0),
    _row('substeps', 4, 'RK4 steps per sample', low=1, high=1000),
    _row('mass', _PLANT.mass, 'm, kg', low=1e-3, high=1e5),
    _row('com_distance', _PLANT.com_distance, 'r_C, m: base O to the centre of mass', low=1e-3,
         high=100.0),
    _row('inertia_com', _PLANT.inertia_com, 'I_C, kg m^2: inertia about the centre of mass',
         low=1e-6, high=1e7),
    _row('damping', _PLANT.damping, 'K_d, N m s/rad: joint damping', low=0.0, high=1e5),
    _row('actuation', 'torque', 'effort: torque at the base, or force on a massless base',
         choices=ACTUATIONS),
    _row('initial_beta', 0.1745, 'rad: body pitch from gravity at start, |.| < fall_angle',
         low=-math.pi, high=math.pi),
    _row('initial_omega', 0.0, 'rad/s: body pitch rate at start', low=-100.0, high=100.0),
    _row('initial_roll', 0.0, 'rad: body roll at start (backend mujoco; hinge angle about x_b)',
         low=-math.pi, high=math.pi),
    _row('initial_roll_rate', 0.0, 'rad/s: body roll rate at start (backend mujoco)',
         low=-100.0, high=100.0),
    _row('accel_noise_density', DEFAULT_ACCEL_NOISE_DENSITY,
         'm/s^2/sqrt(Hz): accelerometer white noise', low=0.0, high=10.0),
    _row('gyro_noise_density', DEFAULT_GYRO_NOISE_DENSITY, 'rad/s/sqrt(Hz): gyro white noise',
         low=0.0, high=10.0),
    _row('gyro_bias', 0.0, 'rad/s: constant gyro bias', low=-10.0, high=10.0),
    _row('seed', 0, 'seed of the sensor noise generator', low=0, high=2 ** 31 - 1),
    _row('base_profile', 'none', 'horizontal base acceleration (torque actuation only)',
         choices=PROFILE_KINDS),
    _row('base_amplitude', 2.0, 'm/s^2: amplitude of base_profile', low=-100.0, high=100.0),
    _row('base_period', 4.0, 's: period of base_profile (step: at half of it)', low=1e-3,
         high=1e5),
    _row('heave_amplitude', 0.0, 'm/s^2: vertical sine acceleration of the base', low=-100.0,
         high=100.0),
    _row('heave_period', 4.0, 's: period of the heave sine', low=1e-3, high=1e5),
    _row('sway_amplitude', 0.0, 'm/s^2: sideways (world y) sine acceleration of the base '
         '(backend mujoco)', low=-100.0, high=100.0),
    _row('sway_period', 4.0, 's: period of the sway sine', low=1e-3, high=1e5),
    _row('real_time_factor', 1.0, 'sim time per wall time; 0 = as fast as possible', low=0.0,
         high=1000.0),
    _row('lockstep', False, 'wait for the effort answering each sample'),
    _row('paused', False, 'publish and step nothing until set false (e.g. until a recorder is '
         'matched)'),
    _row('start_when_matched', False, 'also without lockstep, publish sample 0 only once effort '
         'has a publisher, every known subscriber is matched and each sensor topic has one, and '
         'hold the body in its initial state until the first effort command arrives (a '
         'real-time loop that must not start before it is connected)'),
    _row('lockstep_timeout', 1.0, 's of wall time to wait for that effort', low=1e-3,
         high=3600.0),
    _row('effort_timeout', 0.1, 's of sim time after which a held effort drops to zero',
         low=1e-3, high=3600.0),
    _row('fall_angle', 1.5708, 'rad: |beta| at which the body lies on the ground', low=1e-3,
         high=math.pi),
    _row('publish_clock', False, 'publish /clock; stamps are then sim time from 0'),
], check_sim_parameters)
SIM_SCHEMA_DEFAULTS = {row.name: row.default for row in SIM_SCHEMA.rows}


def plant_params(values):
    """Return the PlantParams of resolved sim values."""
    return PlantParams(
        mass=values['mass'], com_distance=values['com_distance'],
        inertia_com=values['inertia_com'], damping=values['damping'],
        gravity=values['gravity'], fall_angle=values['fall_angle'])


def base_profile(values):
    """Return the base acceleration profile t -> (a_h, a_z), three_axis(t), of sim values."""
    return make_profile(values['base_profile'], values['base_amplitude'], values['base_period'],
                        values['heave_amplitude'], values['heave_period'],
                        sway_amplitude=values['sway_amplitude'],
                        sway_period=values['sway_period'])


def sensor_geometry(values):
    """Return the sensor Geometry of resolved values (sim or estimator: both have it)."""
    return Geometry(values['sensor_distance'], values['sensor_baseline'])


def build_plant(values):
    """
    Return the plant of resolved sim values at its initial state: Plant, or MujocoPlant.

    The packaged MJCF gets the plant and geometry parameters; a model_file keeps its own
    (only fall_angle applies to it). Raise ValueError on a model MujocoPlant cannot use.
    """
    if values['backend'] == 'builtin':
        return Plant(plant_params(values), values['actuation'], base_profile(values),
                     values['initial_beta'], values['initial_omega'])
    packaged = not values['model_file']
    return MujocoPlant(
        model_file=values['model_file'] or None, profile=base_profile(values),
        params=plant_params(values) if packaged else None,
        geometry=sensor_geometry(values) if packaged else None,
        left_offset=values['left_offset'] if packaged else None,
        roll=values['initial_roll'], pitch=values['initial_beta'],
        roll_rate=values['initial_roll_rate'], pitch_rate=values['initial_omega'],
        fall_angle=values['fall_angle'])


def build_sensors(values):
    """Return the noise of resolved sim values: SensorSimulator, or TwoAxisSensorNoise."""
    if values['backend'] == 'mujoco':
        return TwoAxisSensorNoise(
            values['rate_hz'], values['accel_noise_density'], values['gyro_noise_density'],
            (0.0, values['gyro_bias'], 0.0), values['seed'],
            {sensor: values[f'{sensor}_rotation'] for sensor in TWO_AXIS_SENSORS})
    return SensorSimulator(
        sensor_geometry(values), values['gravity'], values['rate_hz'],
        values['accel_noise_density'], values['gyro_noise_density'], values['gyro_bias'],
        values['seed'], {sensor: values[f'{sensor}_rotation'] for sensor in MOUNTED_SENSORS})
