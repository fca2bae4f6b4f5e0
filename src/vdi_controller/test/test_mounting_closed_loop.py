"""
MountingMonitor in closed loop: no false alarm in any scenario, wrong mountings within 1 s.

The loop is the harness's (docs/architecture.md sampling), with the sim's readings in rotated
sensor frames and the estimator node's first step, the rotation into vdi_body, in front.
"""

import math

import numpy as np
import pytest
from vdi_common.mounting import Mounting
from vdi_controller.parameters import build_controller, CONTROLLER_SCHEMA
from vdi_estimator import make_estimator
from vdi_estimator.mounting_check import MountingMonitor
from vdi_sim.plant import Plant, PlantParams
from vdi_sim.profiles import make_profile
from vdi_sim.sensors import Geometry, SensorSimulator

SENSORS = ('front', 'rear', 'gyro')


def balance(true_rotations, configured, duration, mode='torque', profile=None,
            beta0=math.radians(10.0), rate_hz=100.0, seed=0, controller=()):
    """Return the first (t, failed checks) of the monitor in a closed-loop run, or None."""
    plant = Plant(PlantParams(), mode, profile, beta0, 0.0)
    sensors = SensorSimulator(Geometry(), 9.81, rate_hz, seed=seed, rotations=true_rotations)
    mountings = {name: Mounting(configured.get(name, [0.0] * 3)) for name in SENSORS}
    estimator = make_estimator('closed_form', geometry=Geometry())
    # The node's controller: the schema's defaults (effort limit, projection bounds).
    control = build_controller(CONTROLLER_SCHEMA.resolve(dict(controller, mode=mode)))
    monitor = MountingMonitor(Geometry())
    accel, gyro = (sensors.accel_sigma ** 2,) * 3, (sensors.gyro_sigma ** 2,) * 3
    dt = 1.0 / rate_hz
    effort = 0.0
    for k in range(int(round(duration * rate_hz))):
        t = k * dt
        truth = plant.truth(effort)
        readings = sensors.sample(truth)
        body = {name: mountings[name].to_body(getattr(readings, name)) for name in SENSORS}
        estimate = estimator.update(t, body['front'], body['rear'], body['gyro'][1],
                                    accel[0], gyro[0])
        failed = monitor.update(t, body['front'], body['rear'], accel, accel,
                                (body['gyro'], gyro))
        if failed:
            return t, failed, monitor.details
        if truth.fallen:
            return None
        effort = control.update(t, estimate).effort
        plant.step(effort, dt, 4)
    return None


SCENARIOS = {
    'torque from 10 deg': {},
    'torque from 30 deg': {'beta0': math.radians(30.0)},
    'square wave +-2 m/s^2': {'profile': make_profile('square', 2.0, 4.0, 0.0, 4.0)},
    'step 2 m/s^2': {'profile': make_profile('step', 2.0, 4.0, 0.0, 4.0)},
    'ship (sine and heave)': {'profile': make_profile('sine', 1.5, 6.0, 1.0, 3.0)},
    'acceleration, dea target': {'mode': 'acceleration', 'beta0': math.radians(20.0)},
    'acceleration, upright target': {'mode': 'acceleration', 'beta0': math.radians(20.0),
                                     'controller': {'acceleration_target': 'upright'}},
    '10 Hz': {'rate_hz': 10.0, 'controller': {'torque.gamma': [300.0] * 3}},
    '1 kHz': {'rate_hz': 1000.0, 'duration': 3.0},
}


@pytest.mark.parametrize('seed', range(2))
@pytest.mark.parametrize('name', SCENARIOS)
def test_no_false_alarm_in_any_scenario(name, seed):
    options = dict({'duration': 10.0}, **SCENARIOS[name])
    assert balance({}, {}, seed=seed, **options) is None
    rotations = acceptance_sets(1, 50 + seed)[0]
    assert balance(rotations, rotations, seed=seed, **options) is None


def acceptance_sets(count=20, seed=13):
    """Random rotations: roll, pitch within +-90 deg, yaw within +-180 deg, per sensor."""
    rng = np.random.default_rng(seed)
    return [{name: [rng.uniform(-math.pi / 2, math.pi / 2), rng.uniform(-math.pi / 2, math.pi / 2),
                    rng.uniform(-math.pi, math.pi)] for name in SENSORS} for _ in range(count)]


@pytest.mark.parametrize('index', range(20))
def test_unconfigured_rotation_flagged_within_one_second_of_balancing(index):
    rotations = acceptance_sets()[index]
    cases = {left: {n: r for n, r in rotations.items() if n != left} for left in SENSORS}
    cases['all'] = {}
    for left, configured in cases.items():
        assert balance(rotations, configured, 1.0, seed=index) is not None, left
    alike = {name: rotations['front'] for name in SENSORS}
    assert balance(alike, {}, 1.0, seed=index) is not None, 'alike'
